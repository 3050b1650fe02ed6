#include "qm/sim/disturbance_schedule.hpp"

namespace qm::sim {

std::vector<Disturbance> load_disturbances(const Config& scenario) {
  // A scenario file is read by the experiment tools too: only [[disturbance]] is this loader's;
  // the other top-level tables ([scenario], [metrics], ...) are theirs.
  for (const std::string& key : scenario.keys()) {
    if (key != "disturbance") scenario.tolerate(key);
  }
  std::vector<Disturbance> out;
  std::vector<Config> tables = scenario.get_tables("disturbance");
  for (std::size_t i = 0; i < tables.size(); ++i) {
    const Config& t = tables[i];
    Disturbance d;
    d.id = int(t.get_int("id", int64_t(i + 1)));  // default: its position in the file
    d.body = t.get_string("body");
    d.site = t.get_string("site", d.site);
    d.force = t.get_array<3>("force");
    if (t.has("torque")) d.torque = t.get_array<3>("torque");
    std::string frame = t.get_string("frame", d.body_frame ? "body" : "world");
    if (frame != "world" && frame != "body") t.fail("frame", "must be \"world\" or \"body\", got \"" + frame + "\"");
    d.body_frame = frame == "body";
    d.start = t.get_double("start");
    d.duration = t.get_double("duration");
    if (d.start < 0) t.fail("start", "must not be negative");
    if (d.duration < 0) t.fail("duration", "must not be negative");
    out.push_back(d);
  }
  scenario.reject_unknown_keys();
  return out;
}

}  // namespace qm::sim
