#include "cli/tool.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <iostream>
#include <system_error>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/interrupt.hpp"
#include "core/version.hpp"

namespace fs = std::filesystem;

namespace lpbf::cli {
namespace {

std::string shell_quote(const std::string& arg) {
  if (!arg.empty() && arg.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_./=,:+%@") ==
                          std::string::npos)
    return arg;
  std::string out = "'";
  for (char c : arg) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string utc_now_iso8601() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buffer[32];
  std::strftime(buffer, sizeof buffer, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buffer;
}

// "-p,--power" -> "--power": the name used in messages.
std::string option_label(const std::string& names) {
  auto comma = names.rfind(',');
  return comma == std::string::npos ? names : names.substr(comma + 1);
}

double now_seconds() {
  using clock = std::chrono::steady_clock;
  return std::chrono::duration<double>(clock::now().time_since_epoch()).count();
}

// The TOML config of a print is shared by all its tools: a tool reads the top-level keys it knows (others are
// other tools' options and are ignored) and every key of its own section [<stage>], which overrides the top level;
// an unknown key in its own section is an error (a typo there would silently do nothing).
class SectionedConfig : public CLI::ConfigTOML {
 public:
  SectionedConfig(std::string section, const CLI::App* app) : section_(std::move(section)), app_(app) {}

  std::vector<CLI::ConfigItem> from_config(std::istream& input) const override {
    std::vector<CLI::ConfigItem> top, own;
    for (auto& item : CLI::ConfigTOML::from_config(input)) {
      if (item.name == "++" || item.name == "--") continue;  // CLI11's section markers
      if (item.parents.empty()) {
        top.push_back(std::move(item));
      } else if (item.parents.size() == 1 && item.parents[0] == section_) {
        if (!app_->get_option_no_throw("--" + item.name))
          throw CLI::ConfigError("unknown option '" + item.name + "' in section [" + section_ + "] of the config file");
        item.parents.clear();
        own.push_back(std::move(item));
      }
    }
    std::vector<CLI::ConfigItem> merged;
    for (auto& item : top) {
      const bool overridden =
          std::any_of(own.begin(), own.end(), [&](const CLI::ConfigItem& o) { return o.name == item.name; });
      if (!overridden) merged.push_back(std::move(item));
    }
    for (auto& item : own) merged.push_back(std::move(item));
    return merged;
  }

 private:
  std::string section_;
  const CLI::App* app_;
};

bool same_file(const fs::path& a, const fs::path& b) {
  std::error_code ec;
  if (fs::exists(a, ec) && fs::exists(b, ec)) return fs::equivalent(a, b, ec);
  return fs::weakly_canonical(a, ec) == fs::weakly_canonical(b, ec);
}

// The process's peak resident set size so far (getrusage: kilobytes on Linux).
std::int64_t peak_resident_bytes() {
  rusage u{};
  if (getrusage(RUSAGE_SELF, &u) != 0) return -1;
  return static_cast<std::int64_t>(u.ru_maxrss) * 1024;
}

}  // namespace

Tool::Tool(std::string name, std::string description) : name_("lpbf-" + name), app_(std::move(description), name_) {
  app_.set_version_flag("--version", std::string(name_) + " " + lpbf::version + " (git " + lpbf::git_sha + ")");
  app_.set_config("--config", "",
                  "Read options from a TOML file: top-level keys this tool knows, and section [" + name + "]");
  app_.config_formatter(std::make_shared<SectionedConfig>(name, &app_));
  app_.add_option("--report", report_path_, "Write the run's figures as JSON to FILE ('-': stdout)")
      ->type_name("FILE");
  app_.add_flag("-q,--quiet", quiet_, "No progress or information on stderr (errors still go there)");
  app_.get_formatter()->column_width(34);
}

int Tool::run(int argc, char** argv, const std::function<void(Tool&)>& body) {
  for (int i = 0; i < argc; ++i) command_line_ += (i ? " " : "") + shell_quote(argv[i]);
  try {
    try {
      app_.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
      if (e.get_exit_code() == 0) return app_.exit(e);  // --help, --version
      throw UsageError(e.what());
    }
    if (!report_path_.empty() && report_path_ != "-") {
      AtomicFile probe(report_path_);  // fails early if the report's directory does not exist
    }
    start_ = now_seconds();
    interrupt::install_handlers();
    body(*this);
    if (!report_path_.empty()) write_report(report_path_, std::move(report_));
    return 0;
  } catch (const UsageError& e) {
    std::cerr << name_ << ": error: " << e.what() << "\n" << "Run with --help for more information.\n";
    return 2;
  } catch (const Interrupted& e) {
    std::cerr << name_ << ": " << e.what() << "\n";
    return 128 + e.signal;
  } catch (const Error& e) {
    std::cerr << name_ << ": error: " << e.what() << "\n";
    return 1;
  } catch (const std::bad_alloc&) {
    std::cerr << name_ << ": error: out of memory\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << name_ << ": error: internal error: " << e.what() << "\n";
    return 1;
  }
}

void Tool::write_report(const std::string& path, nlohmann::json report) const {
  report["tool"] = name_;
  report["tool_version"] = lpbf::version;
  if (!report.contains("wall_time_s")) report["wall_time_s"] = now_seconds() - start_;
  report["peak_rss_bytes"] = peak_resident_bytes();
  write_text_file(path, report.dump(2) + "\n");
}

io::Provenance Tool::provenance(const std::vector<fs::path>& inputs, std::uint64_t seed) const {
  io::Provenance p;
  p.tool = name_;
  p.tool_version = lpbf::version;
  p.git_sha = lpbf::git_sha;
  p.created = utc_now_iso8601();
  p.command_line = command_line_;
  p.seed = seed;
  for (const auto& input : inputs) {
    if (input == "-") {
      p.inputs.push_back("-  <stdin>");
      continue;
    }
    p.inputs.push_back(sha256_file(input) + "  " + input.string());
  }
  return p;
}

std::string Tool::effective_config() const { return app_.config_to_str(true, false); }

void Tool::check_outputs(const std::vector<fs::path>& inputs, const std::vector<fs::path>& outputs) const {
  std::vector<fs::path> all = outputs;
  if (!report_path_.empty() && report_path_ != "-") all.push_back(report_path_);
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (all[i].empty() || all[i] == "-") continue;
    for (const auto& input : inputs)
      if (!input.empty() && input != "-" && same_file(all[i], input))
        throw UsageError("output " + all[i].string() + " is also an input; refusing to overwrite it");
    for (std::size_t j = i + 1; j < all.size(); ++j)
      if (same_file(all[i], all[j])) throw UsageError("two outputs are the same file: " + all[i].string());
  }
}

void Tool::info(const std::string& message) const {
  if (!quiet_) std::cerr << name_ << ": " << message << "\n";
}

void Tool::warn(const std::string& message) const { std::cerr << name_ << ": warning: " << message << "\n"; }

CLI::Option* add_quantity(CLI::App& app, const std::string& name, double& target, units::Dimension dimension,
                          const std::string& description) {
  const std::string label = option_label(name);
  auto* option = app.add_option_function<std::string>(
      name, [&target, dimension, label](const std::string& text) { target = units::parse_as(text, dimension, label); },
      description);
  option->default_str(units::format_si(target, dimension));
  option->type_name("QTY[" + units::si_unit(dimension) + "]");
  return option;
}

CLI::Validator plausible(units::Dimension dimension, double lo, double hi, const std::string& what,
                         const std::string& range_text) {
  const std::string range =
      range_text.empty() ? units::format_si(lo, dimension) + " to " + units::format_si(hi, dimension) : range_text;
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        units::Quantity q;
        try {
          q = units::parse(text);
        } catch (const UsageError&) {
          return "";  // the option's own parser names the problem
        }
        if (!q.bare && q.dimension != dimension) return "";
        if (q.value >= lo && q.value <= hi) return "";
        std::string message = text + " is not a plausible " + what + " (expected " + range + ")";
        if (q.bare && dimension != units::dimensionless) {
          message += "; a number without a unit is read in " + units::si_unit(dimension);
          if (dimension == units::length) message += " (did you mean " + text + "um or " + text + "mm?)";
        }
        return message;
      },
      range, "plausible " + what);
}

namespace ranges {
CLI::Validator laser_power() { return plausible(units::power, 1e-3, 1e4, "laser power", "1 mW to 10 kW"); }
CLI::Validator scan_speed() { return plausible(units::speed, 1e-4, 50.0, "scan speed", "0.1 mm/s to 50 m/s"); }
CLI::Validator spot_diameter() {
  return plausible(units::length, 1e-6, 5e-3, "laser spot diameter", "1 um to 5 mm");
}
CLI::Validator layer_thickness() { return plausible(units::length, 1e-6, 2e-3, "layer thickness", "1 um to 2 mm"); }
}  // namespace ranges

CLI::Option* add_quantity_list(CLI::App& app, const std::string& name, std::vector<double>& target,
                               units::Dimension dimension, std::size_t count, const std::string& description) {
  const std::string label = option_label(name);
  auto* option = app.add_option_function<std::string>(
      name,
      [&target, dimension, label, count](const std::string& text) {
        auto values = units::parse_list_as(text, dimension, label);
        if (count != 0 && values.size() != count)
          throw UsageError(label + ": expected " + std::to_string(count) + " comma-separated values, got " +
                           std::to_string(values.size()) + " ('" + text + "')");
        target = std::move(values);
      },
      description);
  std::string shown;
  for (std::size_t i = 0; i < target.size(); ++i) shown += (i ? "," : "") + units::format_si(target[i], dimension);
  option->default_str(shown);
  option->type_name("QTY,...[" + units::si_unit(dimension) + "]");
  return option;
}

CLI::Option* add_point_option(CLI::App& app, const std::string& name, std::vector<Vec3>& target,
                              const std::string& description) {
  const std::string label = option_label(name);
  auto* option = app.add_option_function<std::vector<std::string>>(
      name,
      [&target, label](const std::vector<std::string>& texts) {
        for (const auto& text : texts) {
          auto v = units::parse_list_as(text, units::length, label);
          if (v.size() != 3) throw UsageError(label + ": expected x,y,z (three lengths), got '" + text + "'");
          target.emplace_back(v[0], v[1], v[2]);
        }
      },
      description);
  option->type_name("X,Y,Z");
  option->allow_extra_args(false);
  return option;
}

Progress::Progress(std::string label, double total, bool quiet)
    : label_(std::move(label)), total_(total), quiet_(quiet), tty_(::isatty(2) == 1), start_(now_seconds()) {}

void Progress::update(double done) {
  if (quiet_ || finished_ || !(total_ > 0.0)) return;
  const double fraction = std::clamp(done / total_, 0.0, 1.0);
  const double t = now_seconds();
  const double elapsed = t - start_;
  const double eta = fraction > 1e-6 ? elapsed * (1.0 - fraction) / fraction : 0.0;
  if (tty_) {
    if (t - last_draw_ < 0.1 && fraction < 1.0) return;
    last_draw_ = t;
    constexpr int width = 30;
    const int filled = static_cast<int>(std::round(fraction * width));
    std::cerr << '\r' << label_ << " [" << std::string(filled, '#') << std::string(width - filled, ' ') << "] "
              << static_cast<int>(fraction * 100.0) << "%  ETA " << static_cast<int>(std::ceil(eta)) << " s   "
              << std::flush;
  } else {
    const int decile = static_cast<int>(fraction * 10.0);
    if (decile <= last_decile_) return;
    last_decile_ = decile;
    std::cerr << label_ << ": " << decile * 10 << "% (" << static_cast<int>(elapsed) << " s elapsed, ETA "
              << static_cast<int>(std::ceil(eta)) << " s)\n";
  }
}

void Progress::finish() {
  if (finished_) return;
  update(total_);
  finished_ = true;
  if (!quiet_ && tty_ && total_ > 0.0) std::cerr << "\n";
}

Progress::~Progress() {
  if (!finished_ && !quiet_ && tty_ && last_draw_ >= 0.0) std::cerr << "\n";
}

}  // namespace lpbf::cli
