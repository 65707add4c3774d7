// Fidelity presets: see fidelity.hpp.
#include "cli/fidelity.hpp"

#include "core/error.hpp"

namespace lpbf::cli {

void Fidelity::declare(CLI::App& app) {
  std::string help = "A named point of the trade-off atlas (docs/validation/tradeoff.md); explicit options override it:";
  std::vector<std::string> names{"none"};  // none: the tool's defaults (what a stage file's parameters record)
  for (const auto& p : presets_) {
    names.push_back(p.name);
    help += "\n  " + p.name + ":";
    for (const auto& [option, value] : p.options) help += " " + option + " " + value;
    help += "\n    measured: " + p.measured;
  }
  app.add_option("--fidelity", choice_, help)->check(CLI::IsMember(names))->type_name("NAME")->capture_default_str();
}

std::string Fidelity::apply(CLI::App& app) const {
  if (choice_ == "none") return choice_;
  for (const auto& p : presets_) {
    if (p.name != choice_) continue;
    for (const auto& [name, value] : p.options) {
      CLI::Option* option = app.get_option_no_throw(name);
      if (option == nullptr) throw Error("fidelity preset " + p.name + ": no option " + name);  // a defect here
      if (option->count() > 0) continue;  // given by the user
      option->run_callback_for_default(true);
      option->default_val(value);
    }
    return p.name;
  }
  throw UsageError("--fidelity: no preset " + choice_);
}

}  // namespace lpbf::cli
