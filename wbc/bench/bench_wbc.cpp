// qm_bench_wbc: the whole-body controller alone, both modes, on the states of a recorded run
// (ROBOT_STATE, BASE_STATE and PROXY of an LCM log, e.g. from sim_wbc_ours_lockstep). Prints the
// per-tick time of WholeBodyController::compute (tasks + hierarchy), median / p99 / max, and the
// heap allocations it makes per tick (this binary counts them; the 1 kHz path should make none).
// --dump writes every output so that a change to the controller can be checked against the
// outputs before it with --compare (bit-identical is the aim of a change that only moves memory).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>

#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>

#include "qm/common/lcm_decode.hpp"
#include "qm/common/log_reader.hpp"
#include "qm/common/allocation_counter.hpp"
#include "qm/common/joint_velocity_filter.hpp"
#include "qm/common/robot_config.hpp"
#include "qm/wbc/message_inputs.hpp"

using namespace qm;

int main(int argc, char** argv) {
  CLI::App app{"qm_bench_wbc: time the WBC on the states of a recorded run"};
  std::string log_path, config_path, admittance_path, model_path;
  app.add_option("--log", log_path, "LCM log with ROBOT_STATE, BASE_STATE, PROXY")->required();
  app.add_option("--config", config_path, "config/wbc.toml")->required();
  app.add_option("--admittance", admittance_path, "config/admittance.toml")->required();
  app.add_option("--model", model_path, "robots/scene.xml")->required();
  std::string dump_path, compare_path;
  app.add_option("--dump", dump_path, "write every tick's outputs (raw doubles) to this file");
  app.add_option("--compare", compare_path, "a --dump file of the same log: print the largest differences");
  CLI11_PARSE(app, argc, argv);

  struct Tick {
    qm::robot_state_t state;
    qm::base_state_t base;
    qm::proxy_state_t proxy;
    int have = 0;
  };
  std::map<int64_t, Tick> ticks;
  qm::LogReader log(log_path);  // not lcm::LogFile, which crashes on some corrupt logs
  if (!log.good()) {
    std::fprintf(stderr, "qm_bench_wbc: cannot read %s\n", log_path.c_str());
    return 2;
  }
  while (const qm::LogEventView* ev = log.next()) {
    if (ev->channel == "ROBOT_STATE") {
      qm::robot_state_t m;
      if (!qm::try_decode(m, ev->data, ev->datalen)) continue;
      Tick& t = ticks[m.seq];
      if (!(t.have & 1)) t.state = m, t.have |= 1;
    } else if (ev->channel == "BASE_STATE") {
      qm::base_state_t m;
      if (!qm::try_decode(m, ev->data, ev->datalen)) continue;
      Tick& t = ticks[m.seq];
      if (!(t.have & 2)) t.base = m, t.have |= 2;
    } else if (ev->channel == "PROXY") {
      qm::proxy_state_t m;
      if (!qm::try_decode(m, ev->data, ev->datalen)) continue;
      Tick& t = ticks[m.seq];
      if (!(t.have & 4)) t.proxy = m, t.have |= 4;
    }
  }
  std::vector<const Tick*> usable;
  for (const auto& [seq, t] : ticks)
    if (t.have == 7) usable.push_back(&t);
  if (usable.empty()) {
    std::fprintf(stderr, "qm_bench_wbc: no tick with ROBOT_STATE, BASE_STATE and PROXY in %s\n", log_path.c_str());
    return 2;
  }
  // One record per tick and mode: ok, tau, vdot, foot forces, stance wrench.
  constexpr std::size_t kRecord = 1 + kNumJoints + model::kNv + 3 * kNumFeet + 6;
  auto record = [](const wbc::WbcOutput& o, double* r) {
    *r++ = o.ok ? 1.0 : 0.0;
    for (double t : o.tau) *r++ = t;
    for (int i = 0; i < model::kNv; ++i) *r++ = o.vdot[i];
    for (const auto& f : o.foot_force)
      for (int i = 0; i < 3; ++i) *r++ = f[i];
    for (int i = 0; i < 6; ++i) *r++ = o.stance_wrench[i];
  };
  std::vector<double> dumped, reference;
  if (!compare_path.empty()) {
    FILE* f = std::fopen(compare_path.c_str(), "rb");
    if (!f) {
      std::fprintf(stderr, "qm_bench_wbc: cannot read %s\n", compare_path.c_str());
      return 2;
    }
    double buf[kRecord];
    while (std::fread(buf, sizeof(double), kRecord, f) == kRecord)
      reference.insert(reference.end(), buf, buf + kRecord);
    std::fclose(f);
  }
  try {
    model::RobotModel m(model_path);
    std::array<double, kNumJoints> effort{};
    for (int i = 0; i < kNumJoints; ++i) effort[i] = i < kFirstArmJoint ? (i % 3 == 2 ? 44.4 : 35.278) : 40.0;
    for (wbc::Mode mode : {wbc::Mode::kOurs, wbc::Mode::kCi}) {
      wbc::WbcConfig c = wbc::load_wbc_config(Config::load(config_path), Config::load(admittance_path), effort);
      c.mode = mode;
      wbc::WholeBodyController controller(c);
      const Eigen::Isometry3d ft = model::relative_site_pose(m, "wrist_ft", "end_effector");
      wbc::WbcInputs in;
      m.update_kinematics([&] {
        model::GeneralizedState g;
        wbc::to_generalized_state(usable.front()->state, usable.front()->base, g);
        return g;
      }());
      in.ee_target.position = m.ee_position();
      in.ee_target.orientation = Eigen::Quaterniond(m.ee_rotation());
      for (int i = 0; i < 6; ++i) in.q0[i] = m.admittance_position()[i];
      std::vector<double> us;
      std::vector<long> allocations;
      int failures = 0, hot = 0, cold = 0, closed_form = 0, last_solution = 0;
      std::vector<std::vector<double>> level_us;  // per level, per tick
      std::vector<int> level_qp_ticks;            // ticks on which the level needed a QP
      const std::size_t first_record = dumped.size() / kRecord;
      // The arm's velocities as qm_wbc filters them (WbcNode::solve), every tick in log order.
      JointVelocityFilter<kNumArmJoints> arm_velocity_filter(c.arm_velocity_cutoff_hz(), c.velocity_filter_period);
      for (const Tick* t : usable) {
        model::GeneralizedState g;
        const bool finite = wbc::to_generalized_state(t->state, t->base, g);
        arm_velocity_filter.apply(g.qd, kFirstArmJoint);
        if (!finite) continue;
        wbc::copy_proxy(t->proxy, in);
        m.update(g);
        in.ee_wrench_world = wbc::end_effector_wrench(m, ft, t->state);
        long allocated = 0;
        const auto t0 = std::chrono::steady_clock::now();
        wbc::WbcOutput out = [&] {
          AllocationCounter counter;
          wbc::WbcOutput o = controller.compute(m, in);
          allocated = counter.count();
          return o;
        }();
        us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
        allocations.push_back(allocated);
        dumped.resize(dumped.size() + kRecord);
        record(out, dumped.data() + dumped.size() - kRecord);
        failures += out.ok ? 0 : 1;
        const auto& reports = controller.hqp().reports();
        if (level_us.size() < reports.size()) level_us.resize(reports.size()), level_qp_ticks.resize(reports.size());
        for (std::size_t k = 0; k < reports.size(); ++k) {
          const auto& r = reports[k];
          hot += r.hot_starts;
          cold += r.cold_starts;
          closed_form += r.status == wbc::LevelReport::kClosedForm;
          last_solution += r.status == wbc::LevelReport::kLastSolution;
          level_us[k].push_back(r.time_us);
          level_qp_ticks[k] += r.hot_starts + r.cold_starts > 0;
        }
      }
      std::vector<double> s = us;
      std::sort(s.begin(), s.end());
      auto pct = [&](double q) { return s[std::size_t(q * double(s.size() - 1) + 0.5)]; };
      std::sort(allocations.begin(), allocations.end());
      std::printf(
          "WBC mode %-4s on %zu recorded ticks: solve time median %.1f us, p99 %.1f us, max %.1f us; "
          "QP failures %d; qpOASES hot starts %d, cold starts %d; levels solved in closed form %d, "
          "by the last solution %d; "
          "heap allocations per tick median %ld, max %ld\n",
          wbc::mode_name(mode), s.size(), pct(0.5), pct(0.99), s.back(), failures, hot, cold, closed_form,
          last_solution, allocations[allocations.size() / 2], allocations.back());
      for (std::size_t k = 0; k < level_us.size(); ++k) {
        std::vector<double>& l = level_us[k];
        std::sort(l.begin(), l.end());
        std::printf("  level %zu (%s): median %.1f us, p99 %.1f us; a QP on %d of %zu ticks\n", k,
                    controller.levels()[k].tasks.empty() ? "-" : controller.levels()[k].tasks[0].name.c_str(),
                    l[l.size() / 2], l[std::size_t(0.99 * double(l.size() - 1) + 0.5)], level_qp_ticks[k], l.size());
      }
      if (!reference.empty()) {
        // Largest |difference| per quantity over this mode's ticks, and how many ticks differ at all.
        const std::size_t n_ticks = dumped.size() / kRecord - first_record;
        if (reference.size() < dumped.size()) {
          std::fprintf(stderr, "qm_bench_wbc: %s has fewer ticks than this replay\n", compare_path.c_str());
          return 2;
        }
        double d_tau = 0, d_vdot = 0, d_force = 0, d_ok = 0;
        long differing = 0;
        for (std::size_t t = first_record; t < first_record + n_ticks; ++t) {
          const double* a = dumped.data() + t * kRecord;
          const double* b = reference.data() + t * kRecord;
          if (std::memcmp(a, b, kRecord * sizeof(double)) != 0) ++differing;
          auto upd = [&](double& mx, std::size_t from, std::size_t count) {
            for (std::size_t i = from; i < from + count; ++i) mx = std::max(mx, std::abs(a[i] - b[i]));
          };
          upd(d_ok, 0, 1);
          upd(d_tau, 1, kNumJoints);
          upd(d_vdot, 1 + kNumJoints, model::kNv);
          upd(d_force, 1 + kNumJoints + model::kNv, 3 * kNumFeet + 6);
        }
        std::printf(
            "  vs %s: ticks not bit-identical %ld of %zu; max |diff| tau %.3g, vdot %.3g, forces %.3g, ok %.0f\n",
            compare_path.c_str(), differing, n_ticks, d_tau, d_vdot, d_force, d_ok);
      }
    }
    if (!dump_path.empty()) {
      FILE* f = std::fopen(dump_path.c_str(), "wb");
      if (!f || std::fwrite(dumped.data(), sizeof(double), dumped.size(), f) != dumped.size()) {
        std::fprintf(stderr, "qm_bench_wbc: cannot write %s\n", dump_path.c_str());
        return 2;
      }
      std::fclose(f);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qm_bench_wbc: %s\n", e.what());
    return 2;
  }
  return 0;
}
