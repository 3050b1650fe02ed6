// qm_controller: the estimator, admittance and WBC in one process (the node:
// qm/controller/controller_node.hpp). Takes the options of qm_estimator, qm_admittance and
// qm_wbc, each under its process's prefix.
#include <CLI/CLI.hpp>

#include "qm/common/lcm_url.hpp"
#include "qm/controller/controller_node.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_controller: estimator + admittance + WBC composed in one process (JOINT_CMD per ROBOT_STATE)"};
  qm::controller::ControllerNodeOptions o;
  qm::StandardFlags flags{"controller"};
  flags.receive_buffer_bytes = qm::estimator::kEstimatorReceiveBufferBytes;
  qm::add_standard_flags(app, flags);
  qm::add_config_option(app, "--estimator-config", o.estimator.config_paths, "config/estimator.toml")->required();
  app.add_flag("--truth", o.estimator.truth, "the estimator forwards SIM_TRUTH as BASE_STATE (debugging)");
  qm::add_config_option(app, "--admittance-config", o.admittance.config_paths, "config/admittance.toml")->required();
  qm::add_config_option(app, "--wbc-config", o.wbc.config_paths, "config/wbc.toml")->required();
  qm::add_config_option(app, "--robot", o.admittance.robot_paths, "nominal pose (config/robot.toml)")->required();
  app.add_option("--model", o.admittance.model_path, "MJCF of the robot model (robots/scene.xml)")->required();
  app.add_option("--mode", o.wbc.mode, "WBC mode ours | ci, overrides the config")
      ->check(CLI::IsMember({"ours", "ci"}));
  std::string telemetry_url;
  app.add_option(
      "--telemetry-url", telemetry_url,
      "LCM URL for BASE_STATE, PROXY, WBC_DEBUG and HEARTBEAT (default: $QM_TELEMETRY_URL, else the control bus)");
  CLI11_PARSE(app, argc, argv);
  // The WBC reads the admittance's tracking gains and impedance, like qm_wbc --admittance.
  o.wbc.admittance_paths = o.admittance.config_paths;
  o.wbc.robot_paths = o.admittance.robot_paths;
  o.wbc.model_path = o.admittance.model_path;
  if (telemetry_url.empty()) telemetry_url = qm::telemetry_url_from_environment();
  return qm::run_node_main("qm_controller", flags, [&](qm::NodeContext& ctx) {
    std::unique_ptr<lcm::LCM> own;
    if (!telemetry_url.empty()) own = qm::open_lcm(telemetry_url);
    qm::controller::ControllerNode node(o, ctx, own ? *own : ctx.lcm);
    return node.run();
  });
}
