#include "qm/hal/hal_node.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "qm/common/channels.hpp"
#include "qm/common/clock.hpp"
#include "qm/common/loop_trace.hpp"
#include "qm/common/robot_config.hpp"
#include "qm/hal/can_backend.hpp"
#include "qm/sim/sim_backend.hpp"
#include "qm/sim/disturbance_schedule.hpp"
#include "qm/sim/sim_messages.hpp"

namespace qm::hal {
namespace {

JointCommand from_message(const qm::joint_command_t& m) {
  JointCommand c;
  switch (m.mode) {
    case qm::joint_command_t::MODE_TORQUE: c.mode = CommandMode::kTorque; break;
    case qm::joint_command_t::MODE_OFF: c.mode = CommandMode::kOff; break;
    default: c.mode = CommandMode::kDamping; break;
  }
  for (int i = 0; i < kNumJoints; ++i) {
    c.tau_ff[i] = m.tau_ff[i];
    c.q_des[i] = m.q_des[i];
    c.qd_des[i] = m.qd_des[i];
    c.kp[i] = m.kp[i];
    c.kd[i] = m.kd[i];
  }
  return c;
}

void to_message(const RobotSample& s, int64_t seq, uint32_t clamped, HalState state, qm::robot_state_t& m) {
  m.seq = seq;
  m.utime = std::llround(s.time * 1e6);
  for (int i = 0; i < kNumJoints; ++i) {
    m.q[i] = s.q[i];
    m.qd[i] = s.qd[i];
    m.tau[i] = s.tau[i];
  }
  for (int i = 0; i < 4; ++i) m.imu_orientation_wxyz[i] = s.imu_orientation_wxyz[i];
  for (int i = 0; i < 3; ++i) {
    m.imu_angular_velocity[i] = s.imu_angular_velocity[i];
    m.imu_linear_acceleration[i] = s.imu_linear_acceleration[i];
    m.wrist_force[i] = s.wrist_force[i];
    m.wrist_torque[i] = s.wrist_torque[i];
  }
  m.clamped_mask = int32_t(clamped);
  m.hal_state = int8_t(state);
}

HalRun make_can_backend(const HalNodeOptions& o, const Config& cfg) {
  // The physics lives in the virtual robot (or the real one): simulation options belong there.
  if (o.friction > 0 || !o.scene.empty() || !o.disturbances.empty() || !o.robot_paths.empty()) {
    throw std::runtime_error(
        "--friction, --scene, --robot and --disturbances are options of the simulated robot; "
        "with --backend can give them to qm_virtual_robot");
  }
  HalRun r;
  r.config = load_hal_loop_config(cfg);
  if (!o.mode.empty()) r.config.mode = parse_loop_mode(o.mode);
  if (o.command_delay_ticks >= 0) r.config.command_delay_ticks = o.command_delay_ticks;
  r.backend = std::make_unique<CanBackend>(load_can_backend_config(cfg, r.config));
  return r;
}

HalRun make_sim_backend(const HalNodeOptions& o, const Config& cfg) {
  sim::SimHalConfig c = sim::load_sim_hal_config(cfg);
  if (!o.mode.empty()) c.loop.mode = parse_loop_mode(o.mode);
  if (o.command_delay_ticks >= 0) c.loop.command_delay_ticks = o.command_delay_ticks;
  sim::SimConfig& s = c.backend.sim;
  if (o.friction > 0) s.floor_friction = o.friction;
  if (!o.scene.empty()) s.scene_path = o.scene;
  if (!o.robot_paths.empty()) sim::set_start_pose(s, load_nominal_pose(Config::load_layers(o.robot_paths)));
  if (!o.disturbances.empty()) c.backend.scheduled_disturbances = sim::load_disturbances(Config::load(o.disturbances));
  HalRun r;
  r.config = c.loop;
  r.backend = std::make_unique<sim::SimBackend>(c.backend);
  return r;
}

}  // namespace

HalRun make_backend(const HalNodeOptions& options) {
  const Config cfg = Config::load_layers(options.config_paths);
  if (options.backend == "can") return make_can_backend(options, cfg);
  if (options.backend == "sim") return make_sim_backend(options, cfg);
  throw std::runtime_error("unknown backend '" + options.backend + "' (sim | can)");
}

HalNode::HalNode(const HalConfig& config, std::unique_ptr<HardwareBackend> backend, const HalRunLimits& limits,
                 const NodeContext& ctx)
    : ctx_(ctx),
      config_(config),
      stats_path_(limits.stats_path),
      controller_(limits.controller),
      backend_(std::move(backend)),
      heartbeat_(ctx.lcm, ctx.name),
      subscriber_(heartbeat_, "qm_hal"),
      arbiter_(std::max<int64_t>(1, std::llround(config.watchdog_stale_ms * 1e-3 / config.control_period))),
      duration_ticks_(limits.duration_s > 0 ? std::llround(limits.duration_s / config.control_period) : -1),
      latency_run_(1 << 17) {
  c_missed_ = heartbeat_.add_counter("missed_ticks");
  c_clamped_ = heartbeat_.add_counter("clamped_ticks");
  c_rejected_ = heartbeat_.add_counter("rejected_commands");
  c_foreign_ = heartbeat_.add_counter("foreign_commands");
  c_watchdog_ = heartbeat_.add_counter("watchdog_trips");
  c_dist_ok_ = heartbeat_.add_counter("disturbances");
  c_dist_bad_ = heartbeat_.add_counter("rejected_disturbances");
  c_faults_ = heartbeat_.add_counter("backend_faults");
  c_falls_ = heartbeat_.add_counter("falls");
  for (auto& [counter_name, value] : backend_->counters())
    backend_counters_.push_back(heartbeat_.add_counter(counter_name));
  subscriber_.subscribe(ctx.lcm, channel::kJointCommand, &HalNode::on_command, this);
  if (backend_->simulation()) subscriber_.subscribe(ctx.lcm, channel::kDisturbance, &HalNode::on_disturbance, this);
}

int HalNode::run() {
  if (controller_.empty()) {
    std::fprintf(stderr, "qm_hal: no --controller named: JOINT_CMD is taken from any source\n");
  }
  backend_->activate();
  seq_ = 0;
  publish_state(0);
  if (!wait_for_first_command()) return stop(3);
  const int64_t period_ns = std::llround(config_.control_period * 1e9);
  loop_start_ns_ = ctx_.clock.now_ns();
  int64_t deadline = loop_start_ns_ + period_ns;
  heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");
  while (!ctx_.stop_requested()) {
    if (config_.mode == LoopMode::kLockstep) {
      wait_lockstep(applied_seq());
    } else {
      wait_realtime(deadline);
    }
    if (ctx_.stop_requested()) break;
    const int64_t work_start = ctx_.clock.now_ns();
    trace::record(trace::Event::kHalTickStart, applied_seq());
    if (!tick()) return stop(4);
    const int64_t work_end = ctx_.clock.now_ns();
    heartbeat_.record_loop_time_us((work_end - work_start) * 1e-3);
    if (config_.mode == LoopMode::kRealtime) count_realtime_overrun(work_end, period_ns, deadline);
    // The backend's counters (named, built on each call) only travel in heartbeats.
    if (heartbeat_.due()) update_backend_counters();
    heartbeat_.maybe_publish();
    if (duration_ticks_ >= 0 && seq_ >= duration_ticks_) {
      // The last state gets its answer into the log like every other (a timeout is counted if
      // it does not come). Without this wait the run ended while the controller was still
      // answering, and whether that answer was logged was a race with the supervisor's stop.
      if (config_.mode == LoopMode::kLockstep) wait_lockstep(seq_);
      break;
    }
  }
  return stop(0);
}

bool HalNode::answered_for_tick() const {
  return arbiter_.have_command() && arbiter_.last_seq() >= applied_seq();
}

bool HalNode::tick() {
  // A tick without the answer it should apply holds the last command (the watchdog bounds how long).
  if (seq_ > 0 && !answered_for_tick()) heartbeat_.increment_counter(c_missed_);
  const CommandArbiter::Selection sel = arbiter_.select(applied_seq());
  if (sel.tripped_now) {
    heartbeat_.increment_counter(c_watchdog_);
    report("watchdog: no fresh JOINT_CMD for " + std::to_string(config_.watchdog_stale_ms) + " ms (last answered seq " +
               std::to_string(arbiter_.last_seq()) + ", now " + std::to_string(seq_) + "), damping until restart",
           qm::heartbeat_t::STATE_DEGRADED);
  }
  if (sel.state != hal_state_ && !sel.tripped_now && !arbiter_.watchdog_tripped() && fault_.empty() && !fallen_) {
    // The controller's own choice (a WBC that gave up asks for damping): named, and undone when
    // it sends torques again.
    if (sel.state == HalState::kDamping)
      report("damping: the controller asked for it", qm::heartbeat_t::STATE_DEGRADED);
    if (sel.state == HalState::kRunning && seq_ > 0) heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");
  }
  hal_state_ = sel.state;
  // Identified friction and torque gains (off unless configured): the same correction for every backend.
  const JointCommand* cmd = sel.command;
  if (config_.friction_compensation.enabled) {
    JointArray qd;
    for (int i = 0; i < kNumJoints; ++i) qd[i] = state_msg_.qd[i];  // the state this tick answers
    compensate(config_.friction_compensation, *sel.command, qd, compensated_);
    cmd = &compensated_;
  }
  const WriteResult w = backend_->write(*cmd);
  trace::record(trace::Event::kHalPhysicsDone, applied_seq());
  if (!w.ok) {
    report("backend write failed: " + w.error, qm::heartbeat_t::STATE_FAULT);
    return false;
  }
  if (!w.fault.empty()) {
    hal_state_ = HalState::kDamping;  // the backend latched its safe state
    if (w.fault != fault_) {
      fault_ = w.fault;
      heartbeat_.increment_counter(c_faults_);
      report(fault_, qm::heartbeat_t::STATE_DEGRADED);
    }
  }
  clamped_ = w.clamped_mask;
  if (clamped_) heartbeat_.increment_counter(c_clamped_);
  ++seq_;
  publish_state(seq_);
  heartbeat_.add_tick();
  return true;
}

void HalNode::count_realtime_overrun(int64_t work_end, int64_t period_ns, int64_t& deadline) {
  deadline += period_ns;
  if (work_end <= deadline) return;
  heartbeat_.add_overrun();
  // Late by more than a whole period (a stall): skip the missed ticks rather than run them
  // back to back, which would age the command by ticks nobody could answer.
  if (work_end > deadline + period_ns) deadline = work_end + period_ns;
}

void HalNode::report(const std::string& what, int8_t state) {
  std::fprintf(stderr, "qm_hal: %s\n", what.c_str());
  heartbeat_.set_state(state, what);
}

void HalNode::update_backend_counters() {
  if (backend_counters_.empty()) return;
  const auto values = backend_->counters();
  for (std::size_t i = 0; i < values.size() && i < backend_counters_.size(); ++i) {
    heartbeat_.set_counter(backend_counters_[i], values[i].second);
  }
}

void HalNode::publish_state(int64_t seq) {
  RobotSample sample;
  if (!backend_->read(sample)) {
    report("backend read failed", qm::heartbeat_t::STATE_FAULT);
    ctx_.request_stop();
    return;
  }
  to_message(sample, seq, clamped_, hal_state_, state_msg_);
  // On LCM's receive clock (wall, us), so that an answer's receive stamp can be subtracted from
  // it. Measurement only: the loop itself runs on ctx_.clock.
  state_published_us_[std::size_t(seq) % state_published_us_.size()] = wall_clock_us();
  trace::record(trace::Event::kHalStatePublished, seq);
  ctx_.lcm.publish(channel::kRobotState, &state_msg_);
  if (sim::SimulationAccess* s = backend_->simulation()) {
    s->read_truth(truth_);
    sim::to_message(truth_, seq, truth_msg_);
    ctx_.lcm.publish(channel::kSimTruth, &truth_msg_);
    check_for_fall(seq);
  }
}

// Simulated only (the truth is known): a trunk origin below half its height at the start has
// fallen, whatever the controller believes. Reported once and latched, like damping.
void HalNode::check_for_fall(int64_t seq) {
  const double z = truth_.base_position[2];
  if (seq == 0) start_height_ = z;
  if (fallen_ || !(start_height_ > 0) || z >= kFallHeightFraction * start_height_) return;
  fallen_ = true;
  heartbeat_.increment_counter(c_falls_);
  char what[160];
  std::snprintf(what, sizeof what,
                "fall: the trunk origin is at z = %.3f m, below %.0f %% of its start height %.3f m (seq %lld)", z,
                100 * kFallHeightFraction, start_height_, (long long)seq);
  report(what, qm::heartbeat_t::STATE_DEGRADED);
}

// The controller may subscribe after our first state went out: repeat state 0 until it answers.
bool HalNode::wait_for_first_command() {
  heartbeat_.set_state(qm::heartbeat_t::STATE_STARTING, "waiting for the first JOINT_CMD");
  const int64_t give_up = ctx_.clock.now_ns() + std::llround(config_.lockstep_startup_timeout_s * 1e9);
  int64_t next_repeat = ctx_.clock.now_ns() + 20000000;
  while (!arbiter_.answered(0)) {
    if (ctx_.stop_requested()) return false;
    if (ctx_.clock.now_ns() > give_up) {
      report(
          "no JOINT_CMD answered ROBOT_STATE seq 0 within " + std::to_string(config_.lockstep_startup_timeout_s) + " s",
          qm::heartbeat_t::STATE_FAULT);
      return false;
    }
    handle_lcm_for(ctx_.lcm, 5);
    if (ctx_.clock.now_ns() >= next_repeat) {
      ctx_.lcm.publish(channel::kRobotState, &state_msg_);
      next_repeat += 20000000;
    }
    heartbeat_.maybe_publish();
  }
  return true;
}

void HalNode::wait_lockstep(int64_t seq) {
  const int64_t give_up = ctx_.clock.now_ns() + int64_t(config_.lockstep_timeout_ms) * 1000000;
  while (!(arbiter_.have_command() && arbiter_.last_seq() >= seq) && !ctx_.stop_requested()) {
    const int64_t left_ms = (give_up - ctx_.clock.now_ns()) / 1000000;
    if (left_ms < 0) {
      heartbeat_.add_timeout();
      return;
    }
    handle_lcm_for(ctx_.lcm, int(std::min<int64_t>(left_ms + 1, 20)));
    heartbeat_.maybe_publish();
  }
}

void HalNode::wait_realtime(int64_t deadline) {
  while (!ctx_.stop_requested() && ctx_.clock.now_ns() < deadline) {
    if (answered_for_tick()) {
      ctx_.clock.sleep_until_ns(deadline);  // answered: nothing else to wait for this tick
      break;
    }
    handle_lcm_until_ns(ctx_.lcm, deadline);
  }
  // Whatever arrived meanwhile (late answers, disturbances) is taken now, without blocking.
  while (handle_lcm_until_ns(ctx_.lcm, 0)) {
  }
}

// What no controller may send, whatever its seq: a mode the HAL does not know (it used to act as
// damping), or a negative gain (a joint PD that pushes away from its target).
static const char* invalid_command(const qm::joint_command_t& m) {
  if (m.mode != qm::joint_command_t::MODE_TORQUE && m.mode != qm::joint_command_t::MODE_DAMPING &&
      m.mode != qm::joint_command_t::MODE_OFF) {
    return "unknown mode";
  }
  for (int i = 0; i < kNumJoints; ++i) {
    if (m.kp[i] < 0 || m.kd[i] < 0) return "negative kp or kd";
  }
  return nullptr;
}

void HalNode::on_command(const lcm::ReceiveBuffer* rbuf, const std::string&, const qm::joint_command_t* m) {
  if (!controller_.empty() && m->source != controller_) {
    heartbeat_.increment_counter(c_foreign_);
    if (heartbeat_.counter(c_foreign_) <= 10) {
      std::fprintf(stderr, "qm_hal: refused JOINT_CMD seq %lld from '%s': only '%s' commands this robot%s\n",
                   (long long)m->seq, m->source.c_str(), controller_.c_str(),
                   heartbeat_.counter(c_foreign_) == 10 ? " (further ones only counted: foreign_commands)" : "");
    }
    return;
  }
  if (const char* invalid = invalid_command(*m)) {
    heartbeat_.increment_counter(c_rejected_);
    if (heartbeat_.counter(c_rejected_) <= 10) {
      std::fprintf(stderr, "qm_hal: rejected JOINT_CMD seq %lld from '%s': %s (mode %d)\n", (long long)m->seq,
                   m->source.c_str(), invalid, int(m->mode));
    }
    return;
  }
  const CommandArbiter::Offer o = arbiter_.offer(m->seq, from_message(*m), seq_);
  if (o == CommandArbiter::Offer::kAccepted) {
    // In time: before the tick that applies it (the declared delay after its state).
    if (m->seq + config_.command_delay_ticks >= seq_) {
      trace::record(trace::Event::kHalCommandIn, m->seq);
      // The latency is the answer's arrival: LCM stamps each message when it is received (its
      // receive thread, on the wall clock), not when this thread handles it. With the declared
      // delay this thread sleeps once the tick's own answer is in, and handles the next one at
      // the deadline; that time measured the rest of the period, not the loop (docs/performance.md).
      const double lat_us =
          double(rbuf->recv_utime - state_published_us_[std::size_t(m->seq) % state_published_us_.size()]);
      heartbeat_.record_latency_us(lat_us);
      latency_run_.add(lat_us);
    }
    return;
  }
  heartbeat_.increment_counter(c_rejected_);
  const char* why = o == CommandArbiter::Offer::kNotFinite     ? "non-finite values"
                    : o == CommandArbiter::Offer::kDuplicate   ? "seq already answered"
                    : o == CommandArbiter::Offer::kNegativeSeq ? "negative seq"
                                                               : "seq from the future";
  if (heartbeat_.counter(c_rejected_) <= 10) {
    std::fprintf(stderr, "qm_hal: rejected JOINT_CMD seq %lld from '%s': %s\n", (long long)m->seq, m->source.c_str(),
                 why);
  }
}

void HalNode::on_disturbance(const lcm::ReceiveBuffer*, const std::string&, const qm::disturbance_t* m) {
  if (m->frame != qm::disturbance_t::FRAME_WORLD && m->frame != qm::disturbance_t::FRAME_BODY) {
    heartbeat_.increment_counter(c_dist_bad_);
    std::fprintf(stderr, "qm_hal: rejected DISTURBANCE %d: unknown frame %d (FRAME_WORLD 0, FRAME_BODY 1)\n", m->id,
                 int(m->frame));
    return;
  }
  const sim::Disturbance d = sim::from_message(*m);
  try {
    backend_->simulation()->add_disturbance(d);
    heartbeat_.increment_counter(c_dist_ok_);
  } catch (const sim::SimError& e) {
    heartbeat_.increment_counter(c_dist_bad_);
    std::fprintf(stderr, "qm_hal: rejected DISTURBANCE: %s\n", e.what());
  }
}

int HalNode::stop(int code) {
  heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, code != 0        ? "stopping after an error"
                                                        : fault_.empty() ? "stopping"
                                                                         : "stopping: " + fault_);
  backend_->deactivate();
  update_backend_counters();
  heartbeat_.publish_now();
  const Percentiles lat = latency_run_.summarize();
  std::fprintf(
      stderr,
      "qm_hal: %lld ticks (command delay %d), %lld missed, %lld lockstep timeouts, %lld overruns, %lld clamped ticks, "
      "%lld rejected commands, watchdog %s; state-to-command latency [us] "
      "p50 %.1f p99 %.1f max %.1f (n=%zu)\n",
      (long long)heartbeat_.ticks(), config_.command_delay_ticks, (long long)heartbeat_.counter(c_missed_),
      (long long)heartbeat_.timeouts(), (long long)heartbeat_.overruns(), (long long)heartbeat_.counter(c_clamped_),
      (long long)heartbeat_.counter(c_rejected_), arbiter_.watchdog_tripped() ? "TRIPPED" : "ok", lat.p50, lat.p99,
      lat.max, lat.count);
  if (!stats_path_.empty()) write_stats(lat);
  return code;
}

// Run-wide figures for benchmarks, as one JSON object.
void HalNode::write_stats(const Percentiles& lat) {
  const std::string backend_json = backend_->stats_json();
  FILE* f = std::fopen(stats_path_.c_str(), "w");
  if (!f) {
    std::fprintf(stderr, "qm_hal: cannot write stats to %s\n", stats_path_.c_str());
    return;
  }
  std::fprintf(f,
               "{\"mode\": \"%s\", \"command_delay_ticks\": %d, \"ticks\": %lld, \"missed_ticks\": %lld, "
               "\"timeouts\": %lld, \"overruns\": %lld, "
               "\"clamped_ticks\": %lld, \"rejected_commands\": %lld, \"watchdog_tripped\": %s, "
               "\"wall_time_s\": %.6f, \"latency_us\": {\"p50\": %.3f, \"p99\": %.3f, "
               "\"max\": %.3f, \"count\": %zu}%s%s}\n",
               config_.mode == LoopMode::kLockstep ? "lockstep" : "realtime", config_.command_delay_ticks,
               (long long)heartbeat_.ticks(), (long long)heartbeat_.counter(c_missed_),
               (long long)heartbeat_.timeouts(), (long long)heartbeat_.overruns(),
               (long long)heartbeat_.counter(c_clamped_), (long long)heartbeat_.counter(c_rejected_),
               arbiter_.watchdog_tripped() ? "true" : "false", (ctx_.clock.now_ns() - loop_start_ns_) * 1e-9, lat.p50,
               lat.p99, lat.max, lat.count, backend_json.empty() ? "" : ", \"backend\": ", backend_json.c_str());
  std::fclose(f);
}

}  // namespace qm::hal
