// The command-line behaviour every lpbf tool shares (docs/CLI.md):
//  -h/--help, --version, --config FILE.toml (CLI11 config: any option), --report FILE.json ("-": stdout),
//  --quiet; exit 0 ok, 2 usage error, 1 failure; messages "lpbf-<tool>: error: <what>" on stderr;
//  quantities with units (add_quantity); outputs written atomically and never over an input (OutputGuard).
// A tool's main is: make a Tool, declare options, call run() with the body.
#pragma once
#include <CLI/CLI.hpp>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/units.hpp"
#include "io/stage_file.hpp"

namespace lpbf::cli {

class Tool {
 public:
  // name without the "lpbf-" prefix, e.g. "scan".
  Tool(std::string name, std::string description);

  CLI::App& app() { return app_; }
  const std::string& name() const { return name_; }  // "lpbf-scan"
  bool quiet() const { return quiet_; }

  // Parses argv, runs body, writes the report, maps exceptions to exit codes. Returns the exit code.
  int run(int argc, char** argv, const std::function<void(Tool&)>& body);

  // The JSON report; the body fills it, run() writes it to --report (if given) after the body succeeds.
  nlohmann::json& report() { return report_; }
  // Writes `report` to `path` ('-': stdout) stamped as run() stamps --report's: the tool, its version, the wall time
  // since run() began (unless the report has its own) and the process's peak memory. For a tool's second output
  // (lpbf-stress --part's report).
  void write_report(const std::string& path, nlohmann::json report) const;

  // Provenance for the stage file: tool, version, git sha, time, command line, sha256 of the inputs, seed.
  io::Provenance provenance(const std::vector<std::filesystem::path>& inputs, std::uint64_t seed = 0) const;

  // The effective configuration (all options with their values) as TOML, for /parameters.
  std::string effective_config() const;

  // Refuses (lpbf::UsageError) an output path that is one of the inputs or that the report also uses.
  void check_outputs(const std::vector<std::filesystem::path>& inputs,
                     const std::vector<std::filesystem::path>& outputs) const;

  // Prints "lpbf-<tool>: <message>" on stderr unless --quiet.
  void info(const std::string& message) const;
  void warn(const std::string& message) const;  // always printed, "lpbf-<tool>: warning: ..."

 private:
  std::string name_;
  CLI::App app_;
  std::string config_path_;
  std::string report_path_;
  bool quiet_ = false;
  std::string command_line_;
  nlohmann::json report_ = nlohmann::json::object();
  double start_ = 0.0;  // s, when run() began (the reports' wall time)
};

// A quantity option: "--power 45W" / "--power 0.045kW" / "--power 45" (SI) into `target` (SI). A value of
// the wrong dimension is a usage error naming the option. The default shown in --help is the current target.
CLI::Option* add_quantity(CLI::App& app, const std::string& name, double& target, units::Dimension dimension,
                          const std::string& description);

// A plausibility check for a quantity option, `->check(cli::plausible(units::length, 1e-6, 5e-3, "a laser spot
// diameter"))`: a value outside [lo, hi] (SI) is a usage error that says what range was expected and, for a number
// given without a unit, that it was read in SI ("--spot-diameter 60" is 60 m). Malformed text passes through to the
// option's own parser, which names the problem.
// `range_text` says the range in the units users think in ("1 um to 5 mm"; default: SI).
CLI::Validator plausible(units::Dimension dimension, double lo, double hi, const std::string& what,
                         const std::string& range_text = "");

// The ranges the tools share (one place, so the slicer and the scan agree on what a laser power is).
namespace ranges {
CLI::Validator laser_power();    // 1 mW to 10 kW
CLI::Validator scan_speed();     // 0.1 mm/s to 50 m/s
CLI::Validator spot_diameter();  // 1 um to 5 mm
CLI::Validator layer_thickness();  // 1 um to 2 mm
}  // namespace ranges

// A comma-separated list of quantities: "--extent 1mm,1mm". `count` = 0 accepts any length.
CLI::Option* add_quantity_list(CLI::App& app, const std::string& name, std::vector<double>& target,
                               units::Dimension dimension, std::size_t count, const std::string& description);

// A repeatable point option: "--probe 0.3mm,0.15mm,0.2mm" (three lengths) every time it is given.
CLI::Option* add_point_option(CLI::App& app, const std::string& name, std::vector<Vec3>& target,
                              const std::string& description);

// Reports progress on stderr: a bar with ETA on a terminal, a line every 10 % otherwise; silent with --quiet.
class Progress {
 public:
  Progress(std::string label, double total, bool quiet);
  void update(double done);
  void finish();
  ~Progress();

 private:
  std::string label_;
  double total_;
  bool quiet_;
  bool tty_;
  bool finished_ = false;
  int last_decile_ = -1;
  double start_;
  double last_draw_ = -1.0;
};

}  // namespace lpbf::cli
