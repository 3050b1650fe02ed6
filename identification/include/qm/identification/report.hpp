#pragma once
// What qm_fit prints and writes besides the fitted file: the per-joint table, the recovery
// table against a simulated run's truth, the held-out evaluation, the JSON summary and the
// report folder (report.md + per-joint CSV data that python/qmtools/identify_report.py plots).
#include <array>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "qm/identification/friction_fit.hpp"
#include "qm/identification/params_file.hpp"
#include "qm/sim/actuator_truth.hpp"

namespace qm::ident {

using ActuatorTruthTable = sim::ActuatorTruth;
ActuatorTruthTable read_truth_table(const std::string& path);

// The torque the drives report, predicted from the model: nominal (gain 1, no friction) and
// with the fitted file; RMS errors over the moving samples of the window.
struct Evaluation {
  std::array<bool, kNumJoints> fitted{};
  std::array<int, kNumJoints> samples{};
  std::array<double, kNumJoints> rms_nominal{}, rms_fitted{};
  double rms_nominal_all = 0, rms_fitted_all = 0;  // over the fitted joints' samples together
  int samples_all = 0;
};
Evaluation evaluate(const Prepared& data, const std::array<FittedJoint, kNumJoints>& fitted, const FitOptions& o);
void print_evaluation(const Evaluation& e, std::FILE* out);
void write_evaluation_json(const std::string& path, const Evaluation& e);

// Joint tracking of a run: q_des of the command answering state k-1 (applied over [t_{k-1}, t_k])
// against q of state k, RMS and max per joint, over the states in [start, end] (< 0: all).
struct Tracking {
  int samples = 0;
  std::array<double, kNumJoints> rms{}, max{};
  double rms_all = 0;  // over all joints together
};
Tracking tracking_errors(const LogData& log, double start, double end);
void print_tracking(const Tracking& t, std::FILE* out);
void write_tracking_json(const std::string& path, const Tracking& t);

void print_fits(const std::vector<JointFit>& fits, const FitMeta& meta, std::FILE* out);
// True, fitted, sigma, relative error and whether the 2-sigma interval covers the truth.
void print_recovery(const std::vector<JointFit>& fits, const ActuatorTruthTable& truth, std::FILE* out);
void write_fit_json(const std::string& path, const FitMeta& meta, const std::vector<JointFit>& fits,
                    const std::optional<ActuatorTruthTable>& truth);
void write_report(const std::string& dir, const Prepared& data, const std::vector<JointFit>& fits, const FitMeta& meta,
                  const std::optional<ActuatorTruthTable>& truth);

}  // namespace qm::ident
