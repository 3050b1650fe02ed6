// qm_excite: drives every joint through the excitation trajectory of an identification scenario
// (the node: qm/identification/excite_node.hpp; docs/identification.md).
#include <cstdio>

#include <CLI/CLI.hpp>

#include "qm/identification/excite_node.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "qm_excite: answers every ROBOT_STATE with a JOINT_CMD tracking the identification excitation "
      "(Fourier series, then constant-velocity sweeps) with joint PD and inverse-dynamics feed-forward"};
  qm::ident::ExciteNodeOptions o;
  qm::StandardFlags flags{"excite"};
  qm::add_standard_flags(app, flags);
  qm::add_config_option(app, "--scenario", o.scenario_paths, "identification scenario ([excitation] table)")
      ->required();
  app.add_option("--model", o.model_path, "MJCF of the rigid-body model (robots/scene.xml)")->required();
  bool print_duration = false;
  app.add_flag("--print-duration", print_duration, "print the trajectory's duration [s] and exit (no LCM)");
  CLI11_PARSE(app, argc, argv);
  if (print_duration) {
    try {
      qm::model::RobotModel model(o.model_path);
      const qm::ident::ExcitationTrajectory t(qm::ident::load_excitation_for(o, model));
      std::printf("%.3f\n", t.duration());
      return 0;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "qm_excite: %s\n", e.what());
      return 2;
    }
  }
  return qm::run_node_main("qm_excite", flags, [&](qm::NodeContext& ctx) {
    qm::ident::ExciteNode node(o, ctx);
    return node.run();
  });
}
