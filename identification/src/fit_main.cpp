// qm_fit: offline identification of joint friction and actuator torque gain from an LCM log of an
// identification run (docs/identification.md). Reads ROBOT_STATE, filters and differentiates
// without phase lag, builds per-sample residuals of the joint-space dynamics with robot_model's
// M and n, fits every joint with Ceres (bounds, Huber loss), and writes the fitted values with
// standard deviations and metadata. Exit codes: 0 every requested joint identified; 2 bad input
// (nothing written); 3 some joints not identified (named; the file holds only the others, or
// nothing when none was).
#include <cstdio>
#include <exception>
#include <string>

#include <CLI/CLI.hpp>

#include "qm/identification/fit_tool.hpp"

using namespace qm::ident;

int main(int argc, char** argv) {
  CLI::App app{
      "qm_fit: fits joint friction (Coulomb, viscous), torque gain and offset per joint from an LCM log of an "
      "identification run (trunk held, joints excited), with Ceres; writes the values with standard deviations"};
  FitToolOptions t;
  FitOptions& o = t.fit;
  o.model_path = std::string(QM_SOURCE_DIR) + "/robots/scene.xml";
  t.can_layout_path = std::string(QM_SOURCE_DIR) + "/config/can_vcan.toml";
  app.add_option("log", t.log_path, "LCM log of the run (ROBOT_STATE at every tick)")->required();
  app.add_option("--out", t.out_path, "fitted parameters (TOML); default: <log>.params.toml");
  app.add_option("--model", o.model_path, "MJCF of the rigid-body model (robot_model's M, n)");
  app.add_option("--start", o.start, "window start, robot time [s]");
  app.add_option("--end", o.end, "window end, robot time [s]");
  app.add_option("--filter-hz", o.filter_hz, "zero-phase low-pass cutoff of q and qd, and of both torques [Hz]");
  app.add_flag("!--no-torque-filter", o.filter_torque,
               "filter only q and qd (the model torque from the filtered states, the measured torque raw)");
  app.add_option("--v-min", o.v_min, "samples slower than this are not used [rad/s]");
  app.add_option("--min-samples", o.min_samples, "moving samples a joint needs");
  app.add_option("--max-condition", o.max_condition, "largest condition number of a joint's scaled regressor");
  app.add_option("--max-gain-rel-sigma", o.max_gain_rel_sigma,
                 "largest standard deviation of a joint's torque gain, as a fraction of it");
  app.add_option("--joints", t.joint_names, "joints to fit (names of robots/README.md); default: all");
  app.add_flag("!--no-autocorrelation", o.autocorrelation,
               "do not inflate the standard deviations by the residuals' autocorrelation");
  app.add_option("--report", t.report_dir, "write a markdown report and its plot data into this folder");
  app.add_option("--evaluate", t.evaluate_path,
                 "instead of fitting: predict the measured torque of this log, as reported (unfiltered, noise "
                 "included), with the fitted file given here and with the nominal model, print both RMS errors");
  app.add_flag("--drive-pd", t.drive_pd,
               "instead of friction: fit the leg drives' effective on-board PD gains (kp, kd scales against the "
               "commanded ones) from JOINT_CMD and ROBOT_STATE (a CAN-path run)");
  app.add_option("--can-layout", t.can_layout_path,
                 "with --drive-pd: the CAN layout of the run, whose field ranges and zero pose turn each logged "
                 "command into the one the drive ran (\"\": regress on the logged command, unrounded)");
  app.add_flag("--tracking", t.tracking,
               "instead of fitting: print the joint tracking error (q_des of the command before each state - q)");
  app.add_option("--truth", t.truth_path, "actuator truth file of the simulated run: print true/fitted/sigma");
  app.add_option("--json", t.json_path, "also write a JSON summary (per-joint values, sigmas, times) here");
  CLI11_PARSE(app, argc, argv);
  try {
    return run_fit_tool(t);
  } catch (const std::exception& e) {  // InputError included: bad input, nothing written
    std::fprintf(stderr, "qm_fit: %s\n", e.what());
    return 2;
  }
}
