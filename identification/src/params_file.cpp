#include "qm/identification/params_file.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "qm/common/config.hpp"
#include "qm/common/fitted_params.hpp"

namespace qm::ident {

namespace {

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out + "\"";
}

std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.9g", v);
  std::string s = b;
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // TOML float, not integer
  return s;
}

}  // namespace

void write_params(const std::string& path, const FitMeta& m, const std::vector<JointFit>& fits) {
  std::ostringstream o;
  o << "# Joint friction and actuator torque gain fitted by qm_fit (docs/identification.md).\n"
       "# Model per joint: gain * tau_measured + offset - coulomb * sign(qd) - viscous * qd = [M qdd + n]_joint.\n"
       "# *_sigma: one standard deviation (Ceres covariance x residual variance x autocorrelation factor).\n";
  o << "[meta]\n";
  o << "created_by = " << quoted(m.created_by) << "\n";
  o << "log = " << quoted(m.log_path) << "\n";
  o << "log_sha256 = " << quoted(m.log_sha256) << "\n";
  o << "model = " << quoted(m.model_path) << "\n";
  o << "window_s = [" << num(m.t0) << ", " << num(m.t1) << "]\n";
  o << "window_seq = [" << m.seq0 << ", " << m.seq1 << "]\n";
  o << "samples = " << m.samples << "\n";
  o << "filter_hz = " << num(m.filter_hz) << "\n";
  o << "v_min = " << num(m.v_min) << "\n";
  o << "total_cost = " << num(m.total_cost) << "\n";
  o << "fit_time_s = " << num(m.fit_time_s) << "\n";
  o << "model_time_s = " << num(m.model_time_s) << "\n";
  bool any_missing = false;
  for (const JointFit& f : fits) {
    if (!f.excited) {
      any_missing = true;
      continue;
    }
    o << "\n[joint." << kJointNames[f.joint] << "]\n";
    const auto p = f.p.as_array(), s = f.sigma.as_array();
    for (int i = 0; i < kNumParams; ++i) {
      o << kParamNames[i] << " = " << num(p[i]) << "\n" << kParamNames[i] << "_sigma = " << num(s[i]) << "\n";
    }
    o << "samples = " << f.samples << "\n";
    o << "cost = " << num(f.cost) << "\n";
    o << "residual_rms = " << num(f.residual_rms) << "\n";
    o << "noise_sigma = " << num(f.noise_sigma) << "\n";
    o << "condition_number = " << num(f.condition) << "\n";
    o << "autocorrelation_factor = " << num(f.autocorrelation_factor) << "\n";
    o << "termination = " << quoted(f.termination) << "\n";
    o << "iterations = " << f.iterations << "\n";
    o << "fit_time_s = " << num(f.fit_time_s) << "\n";
    std::string bounds;
    for (int i = 0; i < kNumParams; ++i) {
      if (f.at_bound[i]) bounds += std::string(bounds.empty() ? "" : ", ") + quoted(kParamNames[i]);
    }
    o << "at_bound = [" << bounds << "]\n";
  }
  if (any_missing) {
    o << "\n# Joints the data could not identify: no numbers, only why.\n[not_identified]\n";
    for (const JointFit& f : fits) {
      if (!f.excited) o << kJointNames[f.joint] << " = " << quoted(f.reason) << "\n";
    }
  }
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out) throw std::runtime_error(path + ": cannot write");
    out << o.str();
    if (!out) throw std::runtime_error(path + ": write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw std::runtime_error(path + ": cannot rename " + tmp);
}

std::array<FittedJoint, kNumJoints> read_params(const std::string& path) {
  std::array<FittedJoint, kNumJoints> out{};
  const auto file = read_fitted_params(path);
  for (int j = 0; j < kNumJoints; ++j) {
    const FittedJointParams& f = file[j];
    out[j].present = f.present;
    out[j].p = {f.gain, f.offset, f.coulomb, f.viscous};
    out[j].sigma = {f.gain_sigma, f.offset_sigma, f.coulomb_sigma, f.viscous_sigma};
  }
  return out;
}

}  // namespace qm::ident
