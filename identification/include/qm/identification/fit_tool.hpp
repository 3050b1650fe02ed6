#pragma once
// What qm_fit does (docs/identification.md), one function per mode, so that its main only parses
// the command line. Each returns qm_fit's exit code: 0 every requested joint identified, 3 some
// not (named on stderr). Bad input throws InputError (qm_fit: exit 2, nothing written).
#include <string>
#include <vector>

#include "qm/identification/friction_fit.hpp"

namespace qm::ident {

struct FitToolOptions {
  std::string log_path;                  // the LCM log of the run
  std::string out_path;                  // fitted parameters (TOML); empty: <log>.params.toml
  std::string report_dir;                // markdown report and plot data; empty: none
  std::string evaluate_path;             // a fitted file to predict the log's torques with instead of fitting
  std::string truth_path;                // actuator truth file of a simulated run: print true/fitted/sigma
  std::string json_path;                 // also a JSON summary here
  std::string can_layout_path;           // --drive-pd: the run's CAN layout ("": the logged command, unrounded)
  std::vector<std::string> joint_names;  // empty: all
  bool drive_pd = false;                 // fit the leg drives' on-board PD gains instead of friction
  bool tracking = false;                 // print the joint tracking error instead of fitting
  FitOptions fit;
};

// The mode `o` asks for, on its log. o.fit.joints is filled from o.joint_names.
int run_fit_tool(FitToolOptions& o);

}  // namespace qm::ident
