// lpbf-eagar-tsai: the analytic melt pool of Eagar & Tsai (1983) — a Gaussian surface source travelling over a
// half-space of constant properties — for one case, or for every row of a CSV of tracks, with an optional fit of the
// absorptivity to measured widths (docs/tools/lpbf-eagar-tsai.md; kernel lib/physics/eagar_tsai.hpp).
#include <charconv>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cli/tool.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/units.hpp"
#include "physics/beam.hpp"
#include "physics/eagar_tsai.hpp"
#include "physics/material.hpp"

namespace fs = std::filesystem;
using namespace lpbf;

namespace {

std::string fmt(double v, int precision = 6) {
  std::ostringstream s;
  s.precision(precision);
  s << v;
  return s.str();
}

// ---- a small CSV reader (RFC 4180 fields, one record per line): keeps each field's text as written, to copy it
// through unchanged, and its unquoted, trimmed value.

struct CsvRow {
  int line = 0;                     // 1-based line number in the file
  std::vector<std::string> raw;     // the fields as written
  std::vector<std::string> values;  // unquoted and trimmed
};

struct Csv {
  std::string name;  // for messages
  CsvRow header;
  std::vector<CsvRow> rows;
};

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t");
  return s.substr(a, b - a + 1);
}

CsvRow split_record(const std::string& line, int number, const std::string& name) {
  CsvRow row;
  row.line = number;
  std::size_t i = 0;
  while (true) {
    const std::size_t start = i;
    std::string value;
    std::size_t j = i;
    while (j < line.size() && (line[j] == ' ' || line[j] == '\t')) ++j;
    if (j < line.size() && line[j] == '"') {  // quoted field: "" is a quote
      ++j;
      bool closed = false;
      while (j < line.size()) {
        if (line[j] == '"') {
          if (j + 1 < line.size() && line[j + 1] == '"') {
            value += '"';
            j += 2;
            continue;
          }
          closed = true;
          ++j;
          break;
        }
        value += line[j++];
      }
      if (!closed) throw Error(name + ":" + std::to_string(number) + ": unterminated quoted field");
      while (j < line.size() && (line[j] == ' ' || line[j] == '\t')) ++j;
      if (j < line.size() && line[j] != ',')
        throw Error(name + ":" + std::to_string(number) + ": text after a quoted field");
      i = j;
    } else {
      i = line.find(',', start);
      if (i == std::string::npos) i = line.size();
      value = trim(line.substr(start, i - start));
    }
    row.raw.push_back(line.substr(start, i - start));
    row.values.push_back(value);
    if (i >= line.size()) break;
    ++i;  // the comma
  }
  return row;
}

Csv parse_csv(const std::string& text, const std::string& name) {
  Csv csv;
  csv.name = name;
  std::istringstream in(text);
  std::string line;
  bool have_header = false;
  for (int number = 1; std::getline(in, line); ++number) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (trim(line).empty()) continue;
    CsvRow row = split_record(line, number, name);
    if (!have_header) {
      csv.header = std::move(row);
      have_header = true;
      continue;
    }
    if (row.values.size() != csv.header.values.size())
      throw Error(name + ":" + std::to_string(number) + ": " + std::to_string(row.values.size()) +
                  " fields, the header has " + std::to_string(csv.header.values.size()));
    csv.rows.push_back(std::move(row));
  }
  if (!have_header) throw Error(name + ": empty CSV file (no header line)");
  for (std::size_t i = 0; i < csv.header.values.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (csv.header.values[i] == csv.header.values[j])
        throw Error(name + ":" + std::to_string(csv.header.line) + ": column '" + csv.header.values[i] +
                    "' appears twice in the header");
  return csv;
}

std::optional<std::size_t> column(const Csv& csv, const std::string& label) {
  for (std::size_t i = 0; i < csv.header.values.size(); ++i)
    if (csv.header.values[i] == label) return i;
  return std::nullopt;
}

std::size_t required_column(const Csv& csv, const std::string& label) {
  if (auto c = column(csv, label)) return *c;
  std::string have;
  for (const auto& h : csv.header.values) have += (have.empty() ? "" : ", ") + h;
  throw Error(csv.name + ":" + std::to_string(csv.header.line) + ": no column '" + label +
              "' in the header (columns: " + have + ")");
}

// The whole text as a finite number, or nullopt.
std::optional<double> to_number(const std::string& text) {
  std::string_view s = text;
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || ec != std::errc() || end != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

// A required numeric cell; `positive`: > 0, else ≥ 0. Errors name file, line and column.
double number_cell(const Csv& csv, const CsvRow& row, std::size_t col, bool positive) {
  const std::string where = csv.name + ":" + std::to_string(row.line) + ": column '" + csv.header.values[col] + "'";
  const std::string& text = row.values[col];
  const auto v = to_number(text);
  if (!v) throw Error(where + ": '" + text + "' is not a number");
  if (positive ? !(*v > 0) : !(*v >= 0))
    throw Error(where + ": " + text + (positive ? " must be positive" : " must not be negative"));
  return *v;
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("eagar-tsai",
                 "Analytic melt pool of a travelling Gaussian source on a half-space (Eagar & Tsai 1983): width, "
                 "depth and length for one case or every row of a CSV; fits the absorptivity to measured widths");
  auto& app = tool.app();
  std::string csv_path, out_path, material_name = "316L", spot_definition = "1/e2";
  bool fit = false;
  double power = 0, speed = 0, spot_diameter = 0, absorptivity = 0, initial_temperature = 303.0;
  double property_temperature = 0, melt_temperature = 0, conductivity = 0, density = 0, specific_heat = 0;

  app.add_option("--csv", csv_path,
                 "Batch: tracks to compute, CSV with columns power_W, speed_m_s, laser_diameter_um (optional "
                 "spot_definition, width_um, depth_um); '-': stdin")
      ->type_name("FILE");
  app.add_option("-o,--output", out_path,
                 "Batch: the CSV with eagar_tsai_width_um, eagar_tsai_depth_um, eagar_tsai_length_um appended "
                 "('-': stdout)")
      ->type_name("FILE");
  app.add_flag("--fit-absorptivity", fit,
               "Batch: fit the absorptivity to the rows' width_um (least mean absolute percentage error) and use it");
  auto* power_opt = cli::add_quantity(app, "--power", power, units::power, "One case: laser power");
  auto* speed_opt = cli::add_quantity(app, "--speed", speed, units::speed, "One case: scan speed");
  auto* spot_opt = cli::add_quantity(app, "--spot-diameter", spot_diameter, units::length,
                                     "One case: laser spot diameter, read by --spot-definition");
  power_opt->default_str("")->check(cli::ranges::laser_power());
  // A stationary source (0) is a case the closed form takes.
  speed_opt->default_str("")->check(cli::plausible(units::speed, 0.0, 50.0, "scan speed", "0 (stationary) to 50 m/s"));
  spot_opt->default_str("")->check(cli::ranges::spot_diameter());
  app.add_option("--spot-definition", spot_definition,
                 "What the spot diameter measures: 1/e2 | d4sigma (both 2w) | fwhm | support (Gusarov's 2R, same "
                 "second moment); in a batch, the default for rows without a spot_definition")
      ->check(CLI::IsMember({"1/e2", "d4sigma", "fwhm", "support"}))
      ->capture_default_str();
  auto* absorptivity_opt = app.add_option("--absorptivity", absorptivity,
                                          "Absorbed fraction A of the power, in (0, 1] (default: the material's)");
  app.add_option("--material", material_name, "Material name (data/materials/NAME.toml) or TOML file")
      ->capture_default_str();
  cli::add_quantity(app, "--initial-temperature", initial_temperature, units::temperature,
                    "Temperature T0 of the body far from the beam");
  auto* property_opt = cli::add_quantity(app, "--property-temperature", property_temperature, units::temperature,
                                         "Temperature at which k and c are taken from the material");
  property_opt->default_str("(T0 + solidus)/2");
  auto* melt_opt = cli::add_quantity(app, "--melt-temperature", melt_temperature, units::temperature,
                                     "Isotherm bounding the melt pool");
  melt_opt->default_str("liquidus");
  auto* k_opt = cli::add_quantity(app, "--conductivity", conductivity, units::thermal_conductivity,
                                  "Thermal conductivity k (overrides the material's)");
  auto* rho_opt =
      cli::add_quantity(app, "--density", density, units::density, "Density (overrides the material's at 298.15 K)");
  auto* c_opt = cli::add_quantity(app, "--specific-heat", specific_heat, units::specific_heat,
                                  "Specific heat c (overrides the material's)");
  for (auto* o : {k_opt, rho_opt, c_opt}) o->default_str("material");

  return tool.run(argc, argv, [&](cli::Tool& t) {
    const bool batch = !csv_path.empty();
    const auto definition = *physics::parse_spot_definition(spot_definition);
    if (batch) {
      for (auto* o : {power_opt, speed_opt, spot_opt})
        if (o->count() > 0)
          throw UsageError(o->get_name() +
                           " is for one case; with --csv every row gives its own (power_W, "
                           "speed_m_s, laser_diameter_um)");
      if (out_path.empty()) throw UsageError("--csv needs -o FILE ('-': stdout)");
      if (fit && absorptivity_opt->count() > 0)
        throw UsageError("--fit-absorptivity and --absorptivity exclude each other");
      const auto* report_opt = app.get_option("--report");
      if (out_path == "-" && report_opt->count() > 0 && report_opt->as<std::string>() == "-")
        throw UsageError("only one of -o and --report can write to stdout ('-')");
      t.check_outputs({csv_path}, {out_path});
    } else {
      if (power_opt->count() == 0 || speed_opt->count() == 0 || spot_opt->count() == 0)
        throw UsageError("one case needs --power, --speed and --spot-diameter (or --csv FILE for a batch)");
      if (!out_path.empty()) throw UsageError("-o is for a --csv batch");
      if (fit) throw UsageError("--fit-absorptivity needs a --csv batch with a width_um column");
    }
    if (absorptivity_opt->count() > 0 && !(absorptivity > 0 && absorptivity <= 1))
      throw UsageError("--absorptivity must lie in (0, 1] (got " + fmt(absorptivity) + ")");
    if (!(initial_temperature > 0)) throw UsageError("--initial-temperature must be positive");
    for (auto* o : {k_opt, rho_opt, c_opt})
      if (o->count() > 0 && !((o == k_opt ? conductivity : o == rho_opt ? density : specific_heat) > 0))
        throw UsageError(o->get_name() + " must be positive");

    // material and constant properties
    const physics::Material material = physics::find_material(material_name);
    const auto props = physics::eagar_tsai_properties(
        material, initial_temperature,
        property_opt->count() > 0 ? std::optional<double>(property_temperature) : std::nullopt);
    physics::EagarTsaiInput base;
    base.conductivity = k_opt->count() > 0 ? conductivity : props.conductivity;
    base.density = rho_opt->count() > 0 ? density : props.density;
    base.specific_heat = c_opt->count() > 0 ? specific_heat : props.specific_heat;
    base.initial_temperature = initial_temperature;
    base.melt_temperature = melt_opt->count() > 0 ? melt_temperature : material.liquidus;
    if (!(base.melt_temperature > base.initial_temperature))
      throw UsageError("--melt-temperature (" + fmt(base.melt_temperature) + " K) must exceed --initial-temperature (" +
                       fmt(base.initial_temperature) + " K)");
    base.absorptivity = absorptivity_opt->count() > 0 ? absorptivity : material.absorptivity;
    std::string absorptivity_source = absorptivity_opt->count() > 0 ? "option" : "material";

    auto& report = t.report();
    report["material"] = material.name;
    report["properties"] = {{"conductivity_W_m_K", base.conductivity},
                            {"density_kg_m3", base.density},
                            {"specific_heat_J_kg_K", base.specific_heat},
                            {"diffusivity_m2_s", base.conductivity / (base.density * base.specific_heat)},
                            {"property_temperature_K", props.property_temperature},
                            {"density_temperature_K", props.density_temperature},
                            {"conductivity_from", k_opt->count() > 0 ? "option" : "material"},
                            {"density_from", rho_opt->count() > 0 ? "option" : "material"},
                            {"specific_heat_from", c_opt->count() > 0 ? "option" : "material"}};
    report["initial_temperature_K"] = base.initial_temperature;
    report["melt_temperature_K"] = base.melt_temperature;
    t.info(material.name + ": k " + fmt(base.conductivity) + " W/m/K, c " + fmt(base.specific_heat) + " J/kg/K (at " +
           fmt(props.property_temperature) + " K), rho " + fmt(base.density) + " kg/m3; T0 " +
           fmt(base.initial_temperature) + " K, melt isotherm " + fmt(base.melt_temperature) + " K");

    if (!batch) {
      physics::EagarTsaiInput in = base;
      in.power = power;
      in.speed = speed;
      in.beam_radius = physics::gaussian_radius(spot_diameter, definition);
      const auto pool = physics::eagar_tsai_melt_pool(in);
      report["power_W"] = power;
      report["speed_m_s"] = speed;
      report["spot_diameter_m"] = spot_diameter;
      report["spot_definition"] = spot_definition;
      report["beam_radius_1e2_m"] = in.beam_radius;
      report["absorptivity"] = in.absorptivity;
      report["absorptivity_from"] = absorptivity_source;
      report["width_m"] = pool.width;
      report["depth_m"] = pool.depth;
      report["length_m"] = pool.length;
      const auto* report_opt = app.get_option("--report");
      if (!(report_opt->count() > 0 && report_opt->as<std::string>() == "-")) {
        std::cout << "width  " << fmt(pool.width * 1e6) << " um\n"
                  << "depth  " << fmt(pool.depth * 1e6) << " um\n"
                  << "length " << fmt(pool.length * 1e6) << " um\n";
      }
      if (pool.width == 0) t.warn("nothing reaches the melt temperature");
      return;
    }

    // batch
    const std::string name = csv_path == "-" ? "<stdin>" : csv_path;
    const Csv csv = parse_csv(read_text_file(csv_path), name);
    for (const char* appended : {"eagar_tsai_width_um", "eagar_tsai_depth_um", "eagar_tsai_length_um"})
      if (column(csv, appended))
        throw Error(name + ":" + std::to_string(csv.header.line) + ": the input already has a column '" + appended +
                    "'");
    const std::size_t c_power = required_column(csv, "power_W"), c_speed = required_column(csv, "speed_m_s"),
                      c_diameter = required_column(csv, "laser_diameter_um");
    const auto c_definition = column(csv, "spot_definition"), c_width = column(csv, "width_um"),
               c_depth = column(csv, "depth_um");
    if (fit && !c_width) required_column(csv, "width_um");  // throws, naming the columns there are

    // every row's input (checked before any computation)
    std::vector<physics::EagarTsaiInput> inputs;
    std::vector<std::optional<double>> widths, depths;  // measured, m (numeric and > 0 only)
    for (const auto& row : csv.rows) {
      physics::EagarTsaiInput in = base;
      in.power = number_cell(csv, row, c_power, true);
      in.speed = number_cell(csv, row, c_speed, false);
      const double diameter = number_cell(csv, row, c_diameter, true) * 1e-6;
      auto row_definition = definition;
      if (c_definition && !row.values[*c_definition].empty()) {
        const auto d = physics::parse_spot_definition(row.values[*c_definition]);
        if (!d)
          throw Error(name + ":" + std::to_string(row.line) + ": column 'spot_definition': '" +
                      row.values[*c_definition] + "' is not one of 1/e2, d4sigma, fwhm, support");
        row_definition = *d;
      }
      in.beam_radius = physics::gaussian_radius(diameter, row_definition);
      inputs.push_back(in);
      auto measured = [&](std::optional<std::size_t> c) -> std::optional<double> {
        if (!c) return std::nullopt;
        const auto v = to_number(row.values[*c]);
        return v && *v > 0 ? std::optional<double>(*v * 1e-6) : std::nullopt;
      };
      widths.push_back(measured(c_width));
      depths.push_back(measured(c_depth));
    }

    if (fit) {
      std::vector<physics::WidthSample> samples;
      for (std::size_t i = 0; i < inputs.size(); ++i)
        if (widths[i]) samples.push_back({inputs[i], *widths[i]});
      if (samples.empty()) throw Error(name + ": --fit-absorptivity: no row has a numeric, positive width_um");
      cli::Progress progress("fitting the absorptivity", 1.0, t.quiet());
      const auto f = physics::fit_absorptivity(samples, [&](double done) { progress.update(done); });
      progress.finish();
      base.absorptivity = f.absorptivity;
      absorptivity_source = "fit";
      t.info("fitted absorptivity " + fmt(f.absorptivity, 5) + ": width MAPE " + fmt(100 * f.width_mape, 4) +
             " % over " + std::to_string(f.rows) + " rows");
      for (auto& in : inputs) in.absorptivity = f.absorptivity;
    }

    std::ostringstream out;
    out.precision(10);
    for (std::size_t i = 0; i < csv.header.raw.size(); ++i) out << (i ? "," : "") << csv.header.raw[i];
    out << ",eagar_tsai_width_um,eagar_tsai_depth_um,eagar_tsai_length_um\n";
    double width_error = 0, depth_error = 0;
    std::size_t width_rows = 0, depth_rows = 0;
    cli::Progress progress("melt pools", static_cast<double>(csv.rows.size()), t.quiet());
    for (std::size_t r = 0; r < csv.rows.size(); ++r) {
      const auto pool = physics::eagar_tsai_melt_pool(inputs[r]);
      const auto& row = csv.rows[r];
      for (std::size_t i = 0; i < row.raw.size(); ++i) out << (i ? "," : "") << row.raw[i];
      out << "," << pool.width * 1e6 << "," << pool.depth * 1e6 << "," << pool.length * 1e6 << "\n";
      if (widths[r]) {
        width_error += std::abs(pool.width - *widths[r]) / *widths[r];
        ++width_rows;
      }
      if (depths[r]) {
        depth_error += std::abs(pool.depth - *depths[r]) / *depths[r];
        ++depth_rows;
      }
      progress.update(static_cast<double>(r + 1));
    }
    progress.finish();
    write_text_file(out_path, out.str());

    report["input"] = csv_path;
    report["output"] = out_path;
    report["rows"] = csv.rows.size();
    report["spot_definition_default"] = spot_definition;
    report["absorptivity"] = base.absorptivity;
    report["absorptivity_from"] = absorptivity_source;
    report["width_rows"] = width_rows;
    if (width_rows > 0) report["width_mape"] = width_error / static_cast<double>(width_rows);
    report["depth_rows"] = depth_rows;
    if (depth_rows > 0) report["depth_mape"] = depth_error / static_cast<double>(depth_rows);
    if (width_rows > 0 && !fit)
      t.info("width MAPE " + fmt(100 * width_error / static_cast<double>(width_rows), 4) + " % over " +
             std::to_string(width_rows) + " rows");
    if (depth_rows > 0)
      t.info("depth MAPE " + fmt(100 * depth_error / static_cast<double>(depth_rows), 4) + " % over " +
             std::to_string(depth_rows) + " rows");
  });
}
