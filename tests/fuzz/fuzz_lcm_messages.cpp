// Fuzz target: what the nodes do with the LCM messages they take in. The first input byte picks
// the message, the rest is its payload as it would arrive on the bus:
//   0  JOINT_CMD      -> the HAL node (a real HalNode in lockstep over in-process LCM, a backend
//                        that records what it is told): each state is answered first with the
//                        input, then with a valid command;
//   1  OPERATOR_CMD   -> gait::OperatorInbox (the check, the queue, the step check);
//   2  DISTURBANCE    -> the HAL's frame check and the simulator's add_disturbance (MuJoCo);
//   3  ROBOT_STATE    -> the estimator node (its seq renumbered to continue, so that the content
//                        is judged, not only the seq).
// Properties: nothing the backend is told is non-finite, of an unknown mode or with a negative
// gain, and every tick gets a command; an operator command that passes is finite and inside the
// limits; a disturbance that passes is finite and bounded and the pending list stays bounded;
// every BASE_STATE the estimator publishes is finite. Any other exception than the documented
// error types fails too.
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <qm/base_state_t.hpp>
#include <qm/disturbance_t.hpp>
#include <qm/joint_command_t.hpp>
#include <qm/operator_command_t.hpp>
#include <qm/robot_state_t.hpp>

#include "fuzz_target.hpp"
#include "qm/common/channels.hpp"
#include "qm/common/lcm_decode.hpp"
#include "qm/estimator/estimator_node.hpp"
#include "qm/gait/operator_inbox.hpp"
#include "qm/hal/hal_node.hpp"
#include "qm/sim/sim_messages.hpp"
#include "qm/testing/memq_bus.hpp"
#include "qm/testing/standing_messages.hpp"

using qm::fuzz::fuzz_fail;

namespace {

const std::string kSource = QM_SOURCE_DIR;

template <class M>
std::string encode(const M& m) {
  std::string s(std::size_t(m.getEncodedSize()), '\0');
  m.encode(s.data(), 0, int(s.size()));
  return s;
}

template <class M>
bool decode(const std::string& payload, M& m) {
  return qm::try_decode(m, payload.data(), int(payload.size()));
}

bool finite(const double* x, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(x[i])) return false;
  return true;
}

// ---- 0: JOINT_CMD into the HAL ---------------------------------------------------------------

class RecordingBackend : public qm::hal::HardwareBackend {
 public:
  explicit RecordingBackend(std::vector<qm::hal::JointCommand>& writes) : writes_(writes) {}
  std::string name() const override { return "recording"; }
  double control_period() const override { return 0.001; }
  const qm::hal::JointArray& effort_limits() const override { return limits_; }
  void activate() override {}
  bool read(qm::hal::RobotSample& out) override {
    out = qm::hal::RobotSample{};
    out.time = double(writes_.size()) * 0.001;
    return true;
  }
  qm::hal::WriteResult write(const qm::hal::JointCommand& c) override {
    writes_.push_back(c);
    return {};
  }
  void deactivate() override {}

 private:
  std::vector<qm::hal::JointCommand>& writes_;
  qm::hal::JointArray limits_{};
};

// Answers each ROBOT_STATE with the fuzz input first, then with a valid torque command.
class Answerer {
 public:
  Answerer(lcm::LCM& lcm, const std::string& payload) : lcm_(lcm), payload_(payload) {
    lcm.subscribe(qm::channel::kRobotState, &Answerer::on, this);
  }

 private:
  void on(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* s) {
    lcm_.publish(qm::channel::kJointCommand, payload_.data(), unsigned(payload_.size()));
    qm::joint_command_t c{};
    c.seq = s->seq;
    c.utime = s->utime;
    c.mode = qm::joint_command_t::MODE_TORQUE;
    c.source = "fuzz";
    lcm_.publish(qm::channel::kJointCommand, &c);
  }
  lcm::LCM& lcm_;
  const std::string& payload_;
};

void joint_command(const std::string& payload) {
  constexpr int kTicks = 3;
  qm::testing::MemqBus bus("hal");
  Answerer answerer(bus.lcm(), payload);
  std::vector<qm::hal::JointCommand> writes;
  qm::hal::HalConfig config;
  config.mode = qm::hal::LoopMode::kLockstep;
  // Every state is answered at once by the valid command (memq delivers on this thread), so
  // the waits end when it is in: the timeouts only have to outlast a descheduled test on a loaded
  // machine (5 ms did not: the HAL timed out a tick and the property failed, 1 run in ~30).
  config.lockstep_timeout_ms = 2000;
  config.lockstep_startup_timeout_s = 5;
  for (double& kd : config.damping_kd) kd = 1.0;
  qm::hal::HalNode node(config, std::make_unique<RecordingBackend>(writes), {kTicks * 1e-3, "", ""}, bus.context());
  const int rc = node.run();
  if (rc != 0) fuzz_fail("the HAL ended with code " + std::to_string(rc));
  if (writes.size() != std::size_t(kTicks)) {
    fuzz_fail("the HAL wrote " + std::to_string(writes.size()) + " commands in " + std::to_string(kTicks) + " ticks");
  }
  for (const qm::hal::JointCommand& w : writes) {
    if (w.mode != qm::hal::CommandMode::kTorque && w.mode != qm::hal::CommandMode::kDamping &&
        w.mode != qm::hal::CommandMode::kOff) {
      fuzz_fail("the backend was told an unknown mode " + std::to_string(int(w.mode)));
    }
    if (!finite(w.tau_ff.data(), qm::kNumJoints) || !finite(w.q_des.data(), qm::kNumJoints) ||
        !finite(w.qd_des.data(), qm::kNumJoints) || !finite(w.kp.data(), qm::kNumJoints) ||
        !finite(w.kd.data(), qm::kNumJoints)) {
      fuzz_fail("the backend was told a non-finite command");
    }
    for (int i = 0; i < qm::kNumJoints; ++i) {
      if (w.kp[i] < 0 || w.kd[i] < 0) fuzz_fail("the backend was told a negative gain");
    }
  }
}

// ---- 1: OPERATOR_CMD into the inbox ----------------------------------------------------------

struct OperatorHarness {
  qm::testing::MemqBus bus{"operator"};
  qm::HeartbeatPublisher heartbeat{bus.lcm(), "fuzz"};
  qm::gait::OperatorInbox inbox{heartbeat, "fuzz"};
};

void check_command(const qm::gait::OperatorCommand& c) {
  namespace g = qm::gait;
  if (!c.trunk.position.allFinite() || !c.trunk.rpy.allFinite() || !c.trunk.velocity.allFinite() ||
      !std::isfinite(c.trunk.yaw_rate) || !c.ee_position.allFinite() || !c.ee_orientation.coeffs().allFinite()) {
    fuzz_fail("an operator command passed with a non-finite value");
  }
  if (std::abs(c.trunk.velocity.x()) > g::kLimits.max_forward ||
      std::abs(c.trunk.velocity.y()) > g::kLimits.max_lateral || std::abs(c.trunk.yaw_rate) > g::kLimits.max_yaw_rate) {
    fuzz_fail("an operator command passed with a velocity beyond the limits");
  }
  if (c.trunk.position.z() < g::kLimits.min_height || c.trunk.position.z() > g::kLimits.max_height) {
    fuzz_fail("an operator command passed with a trunk height outside the limits");
  }
  if (std::abs(c.ee_orientation.norm() - 1) > 1e-9)
    fuzz_fail("an operator command passed with an unnormalized quaternion");
}

void operator_command(const std::string& payload) {
  static OperatorHarness h;
  static int64_t utime = 0;
  qm::operator_command_t m;
  if (!decode(payload, m)) return;  // the node's DecodingSubscriber counts it (decoding_subscriber_test)
  qm::gait::OperatorCommand c;
  const qm::gait::CommandCheck check = qm::gait::from_message(m, c);
  if (!check.refused) check_command(c);
  h.inbox.receive(m);
  utime += 1000;
  h.inbox.apply_due(std::max(utime, m.utime), [](const qm::gait::OperatorCommand& applied) { check_command(applied); });
}

// ---- 2: DISTURBANCE into the HAL's check and the simulator -------------------------------------

qm::sim::SimConfig nominal_sim() {
  qm::sim::SimConfig c;
  c.scene_path = kSource + "/robots/scene.xml";
  const qm::NominalPose p = qm::load_nominal_pose(qm::Config::load(kSource + "/config/robot.toml"));
  c.base_position = p.base_position;
  c.base_orientation_wxyz = p.base_orientation_wxyz;
  c.joint_positions = p.joint_positions;
  return c;
}

void disturbance(const std::string& payload) {
  static qm::sim::MujocoSim sim(nominal_sim());
  static int count = 0;
  qm::disturbance_t m;
  if (!decode(payload, m)) return;
  if (m.frame != qm::disturbance_t::FRAME_WORLD && m.frame != qm::disturbance_t::FRAME_BODY) return;  // the HAL refuses
  const qm::sim::Disturbance d = qm::sim::from_message(m);
  try {
    sim.add_disturbance(d);
    if (!finite(d.force.data(), 3) || !finite(d.torque.data(), 3) || !std::isfinite(d.start) ||
        !std::isfinite(d.duration) || d.duration < 0) {
      fuzz_fail("a disturbance with non-finite numbers or a negative duration was taken");
    }
    if (std::hypot(d.force[0], d.force[1], d.force[2]) > 100 * 9.81 * 30)
      fuzz_fail("a disturbance beyond 100 g was taken");
  } catch (const qm::sim::SimError&) {
    // refused with a named reason: what the HAL counts in rejected_disturbances
  }
  if (sim.num_disturbances() > qm::sim::MujocoSim::kMaxDisturbances)
    fuzz_fail("the pending disturbances grew unbounded");
  if (++count % 16 == 0) sim.step();  // the disturbances act
  if (count % 1024 == 0) sim.reset();
}

// ---- 3: ROBOT_STATE into the estimator -----------------------------------------------------------

struct EstimatorHarness {
  qm::testing::MemqBus bus{"estimator"};
  qm::testing::Recorder<qm::base_state_t> out{bus.lcm(), qm::channel::kBaseState};
  std::unique_ptr<qm::estimator::EstimatorNode> node;
  int64_t seq = 0;
  EstimatorHarness() {
    qm::estimator::EstimatorNodeOptions o;
    o.config_paths = {kSource + "/config/estimator.toml"};
    node = std::make_unique<qm::estimator::EstimatorNode>(o, bus.context());
  }
};

void robot_state(const std::string& payload) {
  static EstimatorHarness h;
  h.out.clear();
  qm::robot_state_t m;
  if (decode(payload, m)) {
    m.seq = ++h.seq;
    m.utime = h.seq * 1000;
    h.bus.publish(qm::channel::kRobotState, m);
  } else {
    h.bus.lcm().publish(qm::channel::kRobotState, payload.data(), unsigned(payload.size()));
  }
  h.bus.drain();
  for (const qm::base_state_t& b : h.out.messages()) {
    if (!finite(b.position, 3) || !finite(b.orientation_wxyz, 4) || !finite(b.linear_velocity, 3) ||
        !finite(b.angular_velocity, 3)) {
      fuzz_fail("the estimator published a non-finite BASE_STATE");
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string payload(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    switch (data[0] % 4) {
      case 0: joint_command(payload); break;
      case 1: operator_command(payload); break;
      case 2: disturbance(payload); break;
      case 3: robot_state(payload); break;
    }
  } catch (const std::exception& e) {
    fuzz_fail(std::string("an exception escaped: ") + e.what());
  }
  return 0;
}

std::vector<std::string> qm::fuzz::seeds() {
  const NominalPose pose = qm::testing::shipped_nominal_pose();
  std::vector<std::string> out;
  qm::joint_command_t c{};
  c.seq = 1;
  c.mode = qm::joint_command_t::MODE_TORQUE;
  for (int i = 0; i < qm::kNumJoints; ++i) {
    c.tau_ff[i] = 0.5 * i;
    c.q_des[i] = pose.joint_positions[i];
    c.kp[i] = 20;
    c.kd[i] = 1;
  }
  c.source = "fuzz";
  out.push_back(std::string(1, '\0') + encode(c));
  c.mode = qm::joint_command_t::MODE_DAMPING;
  c.seq = 0;
  out.push_back(std::string(1, '\0') + encode(c));
  qm::operator_command_t o{};
  o.utime = 2'000'000;
  o.ee_target_position[0] = 0.5;
  o.ee_target_position[2] = 0.3;
  o.ee_target_orientation_wxyz[0] = 1;
  o.ee_frame = qm::operator_command_t::EE_FRAME_TRUNK_REFERENCE;
  o.base_target_position[2] = 0.375;
  o.base_velocity[0] = 0.3;
  o.gait = qm::operator_command_t::GAIT_TROT;
  o.gait_period = 0.5;
  o.gait_duty = 0.6;
  out.push_back(std::string(1, '\1') + encode(o));
  qm::disturbance_t d{};
  d.id = 1;
  d.body = "base";
  d.force[0] = 50;
  d.start_time = 0.001;
  d.duration = 0.01;
  out.push_back(std::string(1, '\2') + encode(d));
  d.body = "j2n6s300_end_effector";
  d.frame = qm::disturbance_t::FRAME_BODY;
  out.push_back(std::string(1, '\2') + encode(d));
  out.push_back(std::string(1, '\3') + encode(qm::testing::standing_state(pose, 1)));
  return out;
}
