// lpbf-eagar-tsai run as a user would: a CSV batch keeps every input column (quoted fields too) and appends the
// kernel's width, depth and length; one case prints and reports them; a malformed row is an error naming the file,
// line and column and writes nothing; --fit-absorptivity recovers A from widths the model made; stdin/stdout;
// usage errors exit 2.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "physics/beam.hpp"
#include "physics/eagar_tsai.hpp"
#include "physics/material.hpp"
#include "support/test_support.hpp"

using lpbf::test::run_tool;
using lpbf::test::slurp;
using namespace lpbf::physics;
namespace fs = std::filesystem;

namespace {

std::string q(const fs::path& p) {
  return "'" + p.string() + "'";
}

void write(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

nlohmann::json read_json(const fs::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

// The last n comma-separated numbers of a line.
std::vector<double> tail_numbers(const std::string& line, int n) {
  std::vector<double> v;
  std::size_t end = line.size();
  for (int i = 0; i < n; ++i) {
    const std::size_t comma = line.rfind(',', end - 1);
    v.insert(v.begin(), std::stod(line.substr(comma + 1, end - comma - 1)));
    end = comma;
  }
  return v;
}

// The tool's defaults: 316L, T0 = 303 K, k and c at (T0 + solidus)/2, ρ at 298.15 K, melt at the liquidus.
EagarTsaiInput tool_defaults(double A) {
  const Material m = find_material("316L");
  const auto p = eagar_tsai_properties(m, 303.0);
  EagarTsaiInput in;
  in.absorptivity = A;
  in.conductivity = p.conductivity;
  in.density = p.density;
  in.specific_heat = p.specific_heat;
  in.initial_temperature = 303.0;
  in.melt_temperature = m.liquidus;
  return in;
}

EagarTsaiInput track(double A, double P, double v, double d_um, SpotDefinition def = SpotDefinition::one_over_e2) {
  EagarTsaiInput in = tool_defaults(A);
  in.power = P;
  in.speed = v;
  in.beam_radius = gaussian_radius(d_um * 1e-6, def);
  return in;
}

}  // namespace

TEST(EagarTsaiTool, batch_keeps_the_columns_and_appends_the_kernel_values) {
  lpbf::test::TempDir dir;
  const std::vector<std::string> input = {
      "track,power_W,speed_m_s,laser_diameter_um,spot_definition,note",
      "1,200,1.0,80,,\"plain, with a comma\"",
      "2, 150 ,0.5,60.0,fwhm,x",
      "3,300,1.5,100,1/e2,\"say \"\"hi\"\"\"",
  };
  std::string text;
  for (const auto& l : input) text += l + "\r\n";  // CRLF in, LF out
  write(dir / "rows.csv", text);
  const auto r = run_tool("lpbf-eagar-tsai", "--csv " + q(dir / "rows.csv") + " -o " + q(dir / "out.csv") +
                                                 " --absorptivity 0.4 --report " + q(dir / "r.json") + " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  const auto out = lines(slurp(dir / "out.csv"));
  ASSERT_EQ(out.size(), 4u);
  EXPECT_EQ(out[0], input[0] + ",eagar_tsai_width_um,eagar_tsai_depth_um,eagar_tsai_length_um");
  const EagarTsaiInput expected[] = {track(0.4, 200, 1.0, 80), track(0.4, 150, 0.5, 60, SpotDefinition::fwhm),
                                     track(0.4, 300, 1.5, 100)};
  for (int i = 0; i < 3; ++i) {
    const std::string& line = out[i + 1];
    EXPECT_EQ(line.substr(0, input[i + 1].size() + 1), input[i + 1] + ",") << line;
    const auto v = tail_numbers(line, 3);
    const MeltPoolSize m = eagar_tsai_melt_pool(expected[i]);
    EXPECT_NEAR(v[0], m.width * 1e6, 1e-8 * m.width * 1e6) << line;
    EXPECT_NEAR(v[1], m.depth * 1e6, 1e-8 * m.depth * 1e6) << line;
    EXPECT_NEAR(v[2], m.length * 1e6, 1e-8 * m.length * 1e6) << line;
    EXPECT_GT(m.width, 0);
  }
  const auto j = read_json(dir / "r.json");
  EXPECT_EQ(j["rows"], 3);
  EXPECT_EQ(j["width_rows"], 0);
  EXPECT_DOUBLE_EQ(j["absorptivity"].get<double>(), 0.4);
  EXPECT_DOUBLE_EQ(j["properties"]["conductivity_W_m_K"].get<double>(), expected[0].conductivity);
  EXPECT_DOUBLE_EQ(j["properties"]["property_temperature_K"].get<double>(), 0.5 * (303.0 + 1675.0));
  EXPECT_DOUBLE_EQ(j["melt_temperature_K"].get<double>(), 1708.0);
}

TEST(EagarTsaiTool, one_case_prints_and_reports_width_depth_length) {
  lpbf::test::TempDir dir;
  const auto r = run_tool("lpbf-eagar-tsai",
                          "--power 200W --speed 1000mm/s --spot-diameter 80um --spot-definition d4sigma "
                          "--absorptivity 0.35 --material 316L --initial-temperature 303K --report " +
                              q(dir / "r.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const MeltPoolSize m = eagar_tsai_melt_pool(track(0.35, 200, 1.0, 80, SpotDefinition::d4sigma));
  const auto j = read_json(dir / "r.json");
  EXPECT_NEAR(j["width_m"].get<double>(), m.width, 1e-12 * m.width);
  EXPECT_NEAR(j["depth_m"].get<double>(), m.depth, 1e-12 * m.depth);
  EXPECT_NEAR(j["length_m"].get<double>(), m.length, 1e-12 * m.length);
  EXPECT_DOUBLE_EQ(j["beam_radius_1e2_m"].get<double>(), 40e-6);
  EXPECT_TRUE(j["properties"].contains("density_kg_m3"));
  char line[64];
  std::snprintf(line, sizeof line, "width  %.6g um", m.width * 1e6);
  EXPECT_NE(r.out.find(line), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("depth "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("length "), std::string::npos) << r.out;
  // the property temperature and the melt isotherm are options; k and c follow the property temperature
  const auto r2 = run_tool("lpbf-eagar-tsai",
                           "--power 200W --speed 1m/s --spot-diameter 80um --absorptivity 0.35 "
                           "--property-temperature 1200K --melt-temperature 1675K --report -");
  ASSERT_EQ(r2.exit_code, 0) << r2.err;
  const auto j2 = nlohmann::json::parse(r2.out);
  EagarTsaiInput in = track(0.35, 200, 1.0, 80);
  const Material mat = find_material("316L");
  in.conductivity = mat.conductivity(1200.0);
  in.specific_heat = mat.specific_heat(1200.0);
  in.melt_temperature = 1675.0;
  EXPECT_NEAR(j2["width_m"].get<double>(), eagar_tsai_width(in), 1e-12);
}

TEST(EagarTsaiTool, a_malformed_row_is_an_error_naming_the_line_and_writes_nothing) {
  lpbf::test::TempDir dir;
  auto run = [&](const std::string& csv) {
    write(dir / "rows.csv", csv);
    return run_tool("lpbf-eagar-tsai", "--csv " + q(dir / "rows.csv") + " -o " + q(dir / "out.csv"));
  };
  const std::string header = "power_W,speed_m_s,laser_diameter_um\n";
  auto r = run(header + "200,1,80\n200 W,1,80\n");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("rows.csv:3: column 'power_W': '200 W' is not a number"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out.csv"));
  r = run(header + "200,1,80\n\n200,1\n");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("rows.csv:4: 2 fields, the header has 3"), std::string::npos) << r.err;
  r = run(header + "200,-1,80\n");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("rows.csv:2: column 'speed_m_s'"), std::string::npos) << r.err;
  r = run("power_W,speed_m_s,laser_diameter_um,spot_definition\n200,1,80,1/e\n");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("rows.csv:2: column 'spot_definition': '1/e'"), std::string::npos) << r.err;
  r = run("power_W,speed,laser_diameter_um\n200,1,80\n");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no column 'speed_m_s'"), std::string::npos) << r.err;
  r = run(header + "200,1,\"80\n");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("rows.csv:2: unterminated quoted field"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out.csv"));
  // an existing output survives a failed run
  write(dir / "out.csv", "keep\n");
  r = run(header + "x,1,80\n");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(slurp(dir / "out.csv"), "keep\n");
}

TEST(EagarTsaiTool, fit_absorptivity_recovers_a_from_synthetic_widths) {
  lpbf::test::TempDir dir;
  const double A = 0.37;
  const double rows[][3] = {{120, 0.5, 60}, {200, 1.0, 80}, {260, 0.8, 100}, {180, 1.4, 50}, {320, 1.2, 120}};
  std::string csv = "power_W,speed_m_s,laser_diameter_um,width_um\n";
  for (const auto& row : rows) {
    char line[160];
    std::snprintf(line, sizeof line, "%g,%g,%g,%.12g\n", row[0], row[1], row[2],
                  eagar_tsai_width(track(A, row[0], row[1], row[2])) * 1e6);
    csv += line;
  }
  csv += "150,1,80,NA\n";  // no measured width: computed, not fitted
  const auto r =
      run_tool("lpbf-eagar-tsai", "--csv - -o - --fit-absorptivity --quiet --report " + q(dir / "r.json"), csv);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = read_json(dir / "r.json");
  EXPECT_NEAR(j["absorptivity"].get<double>(), A, 1e-3);
  EXPECT_EQ(j["absorptivity_from"], "fit");
  EXPECT_LT(j["width_mape"].get<double>(), 1e-3);
  EXPECT_EQ(j["width_rows"], 5);
  EXPECT_EQ(j["rows"], 6);
  const auto out = lines(r.out);
  ASSERT_EQ(out.size(), 7u) << r.out;
  for (int i = 1; i <= 5; ++i) {
    const auto v = tail_numbers(out[i], 4);  // width_um, then the three computed
    EXPECT_NEAR(v[1] / v[0], 1.0, 1e-3) << out[i];
  }
  EXPECT_GT(tail_numbers(out[6], 3)[0], 0.0);
  // the fit needs a width_um column
  const auto r2 = run_tool("lpbf-eagar-tsai", "--csv - -o - --fit-absorptivity",
                           "power_W,speed_m_s,laser_diameter_um\n"
                           "200,1,80\n");
  EXPECT_EQ(r2.exit_code, 1);
  EXPECT_NE(r2.err.find("no column 'width_um'"), std::string::npos) << r2.err;
}

TEST(EagarTsaiTool, usage_errors_exit_two) {
  lpbf::test::TempDir dir;
  write(dir / "rows.csv", "power_W,speed_m_s,laser_diameter_um\n200,1,80\n");
  const std::string csv = " --csv " + q(dir / "rows.csv");
  for (const std::string& args : {
           csv + " -o " + q(dir / "o.csv") + " --power 200W",  // one-case option in a batch
           csv,                                                // batch without -o
           std::string("--power 200W --spot-diameter 80um"),   // one case without --speed
           std::string("--power 200W --speed 1m/s --spot-diameter 80um --fit-absorptivity"),
           std::string("--power 200W --speed 1m/s --spot-diameter 80um --absorptivity 1.5"),
           std::string("--power 200m/s --speed 1m/s --spot-diameter 80um"),  // wrong unit
           std::string("--power 200W --speed 1m/s --spot-diameter 80um --spot-definition radius"),
           std::string("--power 0W --speed 1m/s --spot-diameter 80um"),     // implausible (cli::ranges)
           std::string("--power 200W --speed -1m/s --spot-diameter 80um"),  // negative speed
           std::string("--power 200W --speed 1m/s --spot-diameter 80"),     // 80 m: no unit
           csv + " -o " + q(dir / "rows.csv"),  // output over the input
           csv + " -o - --report -",
       }) {
    const auto r = run_tool("lpbf-eagar-tsai", args);
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.err;
  }
  EXPECT_EQ(slurp(dir / "rows.csv"), "power_W,speed_m_s,laser_diameter_um\n200,1,80\n");
  // A stationary source is a case of the closed form, not a usage error.
  const auto stationary = run_tool("lpbf-eagar-tsai", "--power 100W --speed 0 --spot-diameter 80um -q");
  EXPECT_EQ(stationary.exit_code, 0) << stationary.err;
}
