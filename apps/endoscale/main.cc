// The `endoscale` command: a table of subcommands, each a thin layer over the library.
#include <CLI/CLI.hpp>
#include <iostream>
#include <map>

#include "commands.h"
#include "endoscale/core/errors.h"

int main(int argc, char** argv) {
  CLI::App app{"endoscale: metric depth and instrument pose for monocular endoscopy"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("endoscale 0.1.0"));
  const std::vector<endoscale::app::Command> commands = {
      endoscale::app::PoseCommand(),  endoscale::app::SegmentCommand(),
      endoscale::app::DepthCommand(), endoscale::app::RunCommand(),
      endoscale::app::SynthCommand(), endoscale::app::EvalCommand(),
      endoscale::app::TrainCommand(), endoscale::app::DemoCommand()};
  std::map<std::string, std::function<int()>> runners;
  for (const auto& command : commands) {
    CLI::App* sub = app.add_subcommand(command.name, command.description);
    runners[command.name] = command.setup(*sub);
  }
  CLI11_PARSE(app, argc, argv);
  for (const auto* sub : app.get_subcommands()) {
    try {
      return runners.at(sub->get_name())();
    } catch (const endoscale::InputError& e) {
      std::cerr << "endoscale " << sub->get_name() << ": error: " << e.what() << "\n";
      return 2;
    } catch (const std::exception& e) {
      std::cerr << "endoscale " << sub->get_name() << ": internal error: " << e.what() << "\n";
      return 3;
    }
  }
  return 1;
}
