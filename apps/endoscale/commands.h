#pragma once

#include <functional>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace endoscale::app {

// One entry of the command table: `setup` declares the subcommand's options on `sub` and
// returns the function that runs it (its exit code).
struct Command {
  std::string name;
  std::string description;
  std::function<std::function<int()>(CLI::App& sub)> setup;
};

Command PoseCommand();
Command DepthCommand();
Command RunCommand();
Command SegmentCommand();
Command DemoCommand();
Command SynthCommand();
Command EvalCommand();
Command TrainCommand();

}  // namespace endoscale::app
