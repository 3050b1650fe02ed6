// Fuzz target: the TOML config loader (qm::Config) and every loader of a shipped config file,
// on mutations of the shipped files themselves (config/**.toml, the seeds).
// Properties: parsing and loading either return or throw the documented error (ConfigError,
// the supervisor's LaunchError), whatever the text; never another exception, never a crash.
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz_target.hpp"
#include "qm/admittance/admittance_bank.hpp"
#include "qm/can/layout.hpp"
#include "qm/common/config.hpp"
#include "qm/common/robot_config.hpp"
#include "qm/estimator/base_estimator.hpp"
#include "qm/hal/can_backend.hpp"
#include "qm/hal/hal_config.hpp"
#include "qm/operator/schedule.hpp"
#include "qm/sim/disturbance_schedule.hpp"
#include "qm/sim/sim_backend.hpp"
#include "qm/sim/virtual_robot_config.hpp"
#include "qm/wbc/whole_body_controller.hpp"
#include "qm_supervisor/launch.hpp"

using qm::fuzz::fuzz_fail;

namespace {

// Runs one loader: its documented error is fine, anything else is a finding.
template <class F>
void load(const char* what, F&& f) {
  try {
    f();
  } catch (const qm::ConfigError&) {
  } catch (const qm::supervisor::LaunchError&) {
  } catch (const std::exception& e) {
    fuzz_fail(std::string(what) + " threw something else than its documented error: " + e.what());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  load("parse_launch",
       [&] { qm::supervisor::parse_launch(text, "fuzz.toml", qm::supervisor::default_vars("fuzz.toml")); });
  std::optional<qm::Config> parsed;
  try {
    parsed = qm::Config::parse(text, "fuzz.toml");
  } catch (const qm::ConfigError&) {
    return 0;
  } catch (const std::exception& e) {
    fuzz_fail(std::string("Config::parse threw something else than ConfigError: ") + e.what());
  }
  const qm::Config& c = *parsed;
  std::array<double, qm::kNumJoints> limits;
  limits.fill(30.0);
  load("load_nominal_pose", [&] { qm::load_nominal_pose(c); });
  load("load_hal_loop_config", [&] { qm::hal::load_hal_loop_config(c); });
  load("load_sim_hal_config", [&] { qm::sim::load_sim_hal_config(c); });
  load("load_can_backend_config", [&] { qm::hal::load_can_backend_config(c, qm::hal::HalConfig{}); });
  load("load_can_layout", [&] { qm::can::load_can_layout(c); });
  load("load_estimator_config", [&] { qm::estimator::load_estimator_config(c); });
  load("load_admittance_config", [&] { qm::admittance::load_admittance_config(c); });
  load("load_wbc_config", [&] { qm::wbc::load_wbc_config(c, c, limits); });
  load("load_virtual_robot_config", [&] { qm::sim::load_virtual_robot_config(c); });
  load("load_disturbances", [&] { qm::sim::load_disturbances(c); });
  load("load_schedule", [&] { qm::op::load_schedule(c); });
  return 0;
}

std::vector<std::string> qm::fuzz::seeds() {
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::recursive_directory_iterator(std::string(QM_SOURCE_DIR) + "/config"))
    if (e.is_regular_file() && e.path().extension() == ".toml") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::vector<std::string> out;
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    out.push_back(s.str());
  }
  return out;
}
