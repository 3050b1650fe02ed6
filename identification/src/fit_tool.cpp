#include "qm/identification/fit_tool.hpp"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "qm/can/layout.hpp"
#include "qm/identification/log_data.hpp"
#include "qm/identification/params_file.hpp"
#include "qm/identification/report.hpp"

namespace qm::ident {
namespace {

using Clock = std::chrono::steady_clock;

void resolve_joints(FitToolOptions& o) {
  o.fit.joints.clear();
  if (o.joint_names.empty()) {
    for (int i = 0; i < kNumJoints; ++i) o.fit.joints.push_back(i);
    return;
  }
  for (const std::string& n : o.joint_names) {
    const int j = joint_index(n);
    if (j < 0) throw InputError("--joints: no joint named '" + n + "'");
    o.fit.joints.push_back(j);
  }
}

int run_tracking(const FitToolOptions& o, const LogData& log) {
  const Tracking t = tracking_errors(log, o.fit.start, o.fit.end);
  print_tracking(t, stdout);
  if (!o.json_path.empty()) write_tracking_json(o.json_path, t);
  return 0;
}

int run_drive_pd(FitToolOptions& o, const LogData& log) {
  if (!o.can_layout_path.empty()) {
    o.fit.leg_command_as_sent = leg_command_through_codec(can::load_can_layout(Config::load(o.can_layout_path)));
  } else {
    std::fprintf(stderr,
                 "qm_fit: no --can-layout: the gains are fitted against the logged command, not the rounded one "
                 "the drives ran (kp scales then come out up to 0.3 %% high)\n");
  }
  int missing = 0;
  std::printf("%-18s %8s %18s %18s %8s\n", "joint", "ticks", "kp scale", "kd scale", "cond");
  for (int j : o.fit.joints) {
    if (j >= kNumLegJoints) continue;  // the arm takes torques: no drive PD
    const DrivePdFit f = fit_drive_pd(log, j, o.fit);
    if (!f.identified) {
      ++missing;
      std::fprintf(stderr, "qm_fit: %s\n", f.reason.c_str());
      continue;
    }
    std::printf("%-18s %8d %9.4f+-%-7.4f %9.4f+-%-7.4f %8.3g\n", std::string(kJointNames[j]).c_str(), f.samples,
                f.kp_scale, f.kp_scale_sigma, f.kd_scale, f.kd_scale_sigma, f.condition);
  }
  return missing ? 3 : 0;
}

int run_evaluation(const FitToolOptions& o, const Prepared& data) {
  const auto fitted = read_params(o.evaluate_path);
  const Evaluation e = evaluate(data, fitted, o.fit);
  print_evaluation(e, stdout);
  if (!o.json_path.empty()) write_evaluation_json(o.json_path, e);
  return 0;
}

FitMeta fit_meta(const FitToolOptions& o, const LogData& log, const Prepared& data, const std::vector<JointFit>& fits,
                 Clock::time_point started) {
  FitMeta meta;
  meta.log_path = std::filesystem::absolute(o.log_path).string();
  meta.log_sha256 = log.sha256;
  meta.model_path = o.fit.model_path;
  meta.t0 = data.t0;
  meta.t1 = data.t1;
  meta.seq0 = data.seq0;
  meta.seq1 = data.seq1;
  meta.samples = int64_t(data.t.size());
  meta.filter_hz = o.fit.filter_hz;
  meta.v_min = o.fit.v_min;
  meta.model_time_s = data.model_time_s;
  for (const JointFit& f : fits) meta.total_cost += f.excited ? f.cost : 0;
  meta.fit_time_s = std::chrono::duration<double>(Clock::now() - started).count();
  return meta;
}

int run_fit(FitToolOptions& o, const LogData& log, const Prepared& data, Clock::time_point started) {
  std::vector<JointFit> fits;
  int missing = 0;
  for (int j : o.fit.joints) {
    fits.push_back(fit_joint(data, j, o.fit));
    if (!fits.back().excited) {
      ++missing;
      std::fprintf(stderr, "qm_fit: %s\n", fits.back().reason.c_str());
    }
  }
  const FitMeta meta = fit_meta(o, log, data, fits, started);
  print_fits(fits, meta, stdout);
  std::optional<ActuatorTruthTable> truth;
  if (!o.truth_path.empty()) {
    truth = read_truth_table(o.truth_path);
    print_recovery(fits, *truth, stdout);
  }
  if (!o.json_path.empty()) write_fit_json(o.json_path, meta, fits, truth);
  if (missing == int(fits.size())) {
    std::fprintf(stderr, "qm_fit: no joint could be identified: nothing written\n");
    return 3;
  }
  if (o.out_path.empty()) o.out_path = o.log_path + ".params.toml";
  write_params(o.out_path, meta, fits);
  std::fprintf(stderr, "qm_fit: wrote %s (%zu of %zu joints)\n", o.out_path.c_str(), fits.size() - missing,
               fits.size());
  if (!o.report_dir.empty()) {
    write_report(o.report_dir, data, fits, meta, truth);
    std::fprintf(stderr, "qm_fit: report data in %s (plots: python -m qmtools.experiments.identify_report %s)\n",
                 o.report_dir.c_str(), o.report_dir.c_str());
  }
  return missing ? 3 : 0;
}

}  // namespace

int run_fit_tool(FitToolOptions& o) {
  resolve_joints(o);
  const auto started = Clock::now();
  const LogData log = read_log(o.log_path);
  if (o.tracking) return run_tracking(o, log);
  if (o.drive_pd) return run_drive_pd(o, log);
  model::RobotModel model(o.fit.model_path);
  // A prediction is judged against the torque the drives reported, not a filtered one.
  if (!o.evaluate_path.empty()) o.fit.filter_torque = false;
  const Prepared data = prepare(log, o.fit, model);
  if (!o.evaluate_path.empty()) return run_evaluation(o, data);
  return run_fit(o, log, data, started);
}

}  // namespace qm::ident
