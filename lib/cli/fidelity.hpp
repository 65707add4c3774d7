// Fidelity presets (--fidelity NAME): named points of the trade-off atlas (docs/validation/tradeoff.md), each a
// set of option values with its measured cost and error. A preset sets only the options the user gave neither on
// the command line nor in --config: explicit options override it. Without --fidelity the tool's own defaults hold.
#pragma once
#include <CLI/CLI.hpp>
#include <string>
#include <utility>
#include <vector>

namespace lpbf::cli {

struct Preset {
  std::string name;
  std::vector<std::pair<std::string, std::string>> options;  // option name ("--active-margin") and value
  std::string measured;                                      // its cost and error, and where they are measured
};

class Fidelity {
 public:
  explicit Fidelity(std::vector<Preset> presets) : presets_(std::move(presets)) {}
  // Adds --fidelity, its help listing every preset's options and measured figures.
  void declare(CLI::App& app);
  // After parsing: the chosen preset's values into the options the user left alone (each through the option's own
  // parser and checks). Returns the preset's name, "none" without one (the tool's report records it).
  std::string apply(CLI::App& app) const;

 private:
  std::vector<Preset> presets_;
  std::string choice_ = "none";
};

}  // namespace lpbf::cli
