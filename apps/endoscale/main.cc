// The `endoscale` command: a table of subcommands, each a thin layer over the library.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>

#include "cli_vocabulary.h"
#include "commands.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/nearest_name.h"

namespace {

constexpr const char* kExitCodes =
    "Exit codes: 0 done; 1 run finished, but some frames failed (summary.csv says which and "
    "why); 2 bad input (the message names it); 3 internal error (a bug); 105-109 the command "
    "line could not be parsed.\n";

// "--radius: unknown option; did you mean --radius-mm?" for each unknown long option of `sub`
// among the arguments, the nearest known one when it is close (a prefix of it, or a few edits).
void SuggestOptions(const CLI::App& sub, int argc, char** argv) {
  std::vector<std::string> known;
  for (const CLI::Option* option : sub.get_options()) {
    for (const std::string& name : option->get_lnames()) known.push_back("--" + name);
  }
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg.rfind("--", 0) != 0) continue;
    arg = arg.substr(0, arg.find('='));
    if (std::find(known.begin(), known.end(), arg) != known.end()) continue;
    const std::string best = endoscale::NearestName(arg, known);
    std::cerr << "endoscale " << sub.get_name() << ": " << arg << ": unknown option"
              << (best.empty() ? "" : "; did you mean " + best + "?") << "\n";
  }
}

// Whether the process may leave without running its static destructors. Not under a sanitizer,
// whose leak check runs at a normal exit.
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kLeaveWithoutTeardown = false;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kLeaveWithoutTeardown = false;
#else
constexpr bool kLeaveWithoutTeardown = true;
#endif
#else
constexpr bool kLeaveWithoutTeardown = true;
#endif

// Ends the process once the command is done: its files are written and closed, its threads
// joined, and only static objects are left. Their teardown is skipped, because LibTorch's
// deregisters its thousands of operators one by one: 220 ms of a one-frame `run`, more than
// its frame's network passes (docs/results.md, "Start and exit"). The standard streams are
// flushed first.
[[noreturn]] void Leave(int code) {
  std::cout.flush();
  std::cerr.flush();
  std::fflush(nullptr);
  if (kLeaveWithoutTeardown) std::_Exit(code);
  std::exit(code);
}

int RunCommandLine(int argc, char** argv) {
  CLI::App app{"endoscale: metric depth and instrument pose for monocular endoscopy"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("endoscale 0.1.0"));
  app.footer(kExitCodes);
  const std::vector<endoscale::app::Command> commands = {
      endoscale::app::PoseCommand(),  endoscale::app::SegmentCommand(),
      endoscale::app::DepthCommand(), endoscale::app::RunCommand(),
      endoscale::app::SynthCommand(), endoscale::app::EvalCommand(),
      endoscale::app::TrainCommand(), endoscale::app::DemoCommand()};
  std::map<std::string, std::function<int()>> runners;
  for (const auto& command : commands) {
    CLI::App* sub = app.add_subcommand(command.name, command.description);
    sub->footer(kExitCodes);
    runners[command.name] = command.setup(*sub);
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (dynamic_cast<const CLI::ExtrasError*>(&e) != nullptr) {
      for (const CLI::App* sub : app.get_subcommands()) SuggestOptions(*sub, argc, argv);
    }
    return app.exit(e);
  }
  for (const auto* sub : app.get_subcommands()) {
    try {
      return runners.at(sub->get_name())();
    } catch (const endoscale::OptionError& e) {
      std::cerr << "endoscale " << sub->get_name()
                << ": error: " << endoscale::app::CommandLineMessage(sub->get_name(), e) << "\n";
      return 2;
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

}  // namespace

int main(int argc, char** argv) { Leave(RunCommandLine(argc, argv)); }
