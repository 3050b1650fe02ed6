#include "qm/operator/schedule.hpp"

#include <cmath>

#include "qm/gait/operator_command.hpp"
#include "qm/gait/trunk_reference.hpp"

namespace qm::op {

std::vector<ScheduleEntry> load_schedule(const Config& c) {
  std::vector<ScheduleEntry> out;
  ScheduleEntry e;
  const std::vector<Config> tables = c.get_tables("command");
  if (tables.empty()) c.fail("command", "no [[command]] entries");
  for (const Config& t : tables) {
    e.t = t.get_double("t");
    if (!out.empty() && e.t < out.back().t) t.fail("t", "commands must be in time order");
    if (!(e.t >= 0)) t.fail("t", "must not be negative");
    e.gait = t.get_string("gait", e.gait);
    if (e.gait != "stand" && e.gait != "trot") t.fail("gait", "must be \"stand\" or \"trot\"");
    e.period = t.get_double("period", e.period);
    e.duty = t.get_double("duty", e.duty);
    e.forward = t.get_double("forward", e.forward);
    e.lateral = t.get_double("lateral", e.lateral);
    e.yaw_rate = t.get_double("yaw_rate", e.yaw_rate);
    e.height = t.get_double("height", e.height);
    out.push_back(e);
  }
  c.reject_unknown_keys();
  return out;
}

std::vector<qm::operator_command_t> build_commands(const std::vector<ScheduleEntry>& schedule,
                                                   const NominalPose3& nominal) {
  std::vector<qm::operator_command_t> out;
  gait::TrunkCommand trunk;
  trunk.position = nominal.trunk_position;
  trunk.rpy = Eigen::Vector3d(0, 0, nominal.trunk_yaw);
  for (std::size_t i = 0; i < schedule.size(); ++i) {
    const ScheduleEntry& e = schedule[i];
    const int64_t utime = int64_t(std::llround(e.t * 1e6));
    trunk = gait::continue_with(trunk, utime, Eigen::Vector2d(e.forward, e.lateral), e.yaw_rate);
    trunk.position.z() = e.height > 0 ? e.height : nominal.trunk_position.z();
    qm::operator_command_t m{};
    m.utime = utime;
    for (int k = 0; k < 3; ++k) {
      m.ee_target_position[k] = nominal.ee_in_trunk[k];
      m.base_target_position[k] = trunk.position[k];
      m.base_target_rpy[k] = trunk.rpy[k];
    }
    m.ee_target_orientation_wxyz[0] = nominal.ee_orientation_in_trunk.w();
    m.ee_target_orientation_wxyz[1] = nominal.ee_orientation_in_trunk.x();
    m.ee_target_orientation_wxyz[2] = nominal.ee_orientation_in_trunk.y();
    m.ee_target_orientation_wxyz[3] = nominal.ee_orientation_in_trunk.z();
    m.ee_frame = qm::operator_command_t::EE_FRAME_TRUNK_REFERENCE;
    m.base_velocity[0] = e.forward;
    m.base_velocity[1] = e.lateral;
    m.yaw_rate = e.yaw_rate;
    m.gait = e.gait == "trot" ? qm::operator_command_t::GAIT_TROT : qm::operator_command_t::GAIT_STAND;
    m.gait_period = e.period;
    m.gait_duty = e.duty;
    gait::OperatorCommand check_out;
    const gait::CommandCheck check = gait::from_message(m, check_out);
    const std::string where = "command " + std::to_string(i + 1) + " (t = " + std::to_string(e.t) + " s)";
    if (check.refused) throw ConfigError(where + ": " + check.refused);
    if (check.clamped) throw ConfigError(where + ": " + check.clamped + " beyond the receivers' limit");
    out.push_back(m);
  }
  return out;
}

}  // namespace qm::op
