// lpbf-scan from the command line: a run writes the scanned bed, the report (required keys), snapshots with a
// ParaView .series file and the PNG; `--gcode -` reads stdin; a bed of the wrong stage is refused (exit 1, no
// output); a wrong unit and an explicit step above the stability bound are usage errors (exit 2, no output);
// the slice | scan pipeline runs when lpbf-slice is built.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>

#include "io/cli_format.hpp"
#include "io/stage_file.hpp"
#include "support/test_support.hpp"

using namespace lpbf;
namespace fs = std::filesystem;

namespace {

// 16 x 8 columns of 10 µm: 4 rows of substrate, 3 of powder (simple cubic lattices).
// `powder_radius` other than 5 µm overlaps (or thins) the powder lattice.
void write_bed(const fs::path& path, const std::string& stage = "scrape", double powder_radius = 5e-6) {
  io::StageFile f;
  f.stage = stage;
  f.material = "316L";
  const double d = 10e-6, r = 0.5 * d;
  const int nx = 16, ny = 8, ns = 4, np = 3;
  f.box.lo = Vec3(0, 0, -ns * d);
  f.box.hi = Vec3(nx * d, ny * d, np * d);
  f.layer = {1, np * d, np * d, 0.0};
  std::int64_t id = 0;
  for (int k = -ns; k < np; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        f.particles.add(Vec3((i + 0.5) * d, (j + 0.5) * d, (k + 0.5) * d), k < 0 ? r : powder_radius,
                        7950 * 4.0 / 3.0 * std::numbers::pi * std::pow(k < 0 ? r : powder_radius, 3), 303.0,
                        k < 0 ? State::substrate : State::powder, id++, k < 0 ? 0 : 1);
  io::write_stage_file(path, f);
}

const char* gcode =
    "; test track\nG21 G90\n;LAYER:1 Z:0.03\nG0 X0.02 Y0.04\nM3 S10\nG1 X0.14 Y0.04 F30000\nM5\n";
const char* spot_gcode = "; test track\nG21 G90\n;LAYER:1 Z:0.03\nG0 X0.04 Y0.04\nM3 S5\nG1 X0.12 Y0.04 F30000\nM5\n";

// Runs lpbf-scan on dir/bed.vtkhdf and dir/track.gcode with `extra` and returns its report (null on failure, with
// the exit code in *exit_code and the message printed).
nlohmann::json scan_report(const test::TempDir& dir, const std::string& extra, int* exit_code = nullptr) {
  const auto r = test::run_tool("lpbf-scan", (dir / "bed.vtkhdf").string() + " --gcode " +
                                                 (dir / "track.gcode").string() + " -o " + (dir / "out.vtkhdf").string() +
                                                 " --report " + (dir / "r.json").string() + " -q " + extra);
  if (exit_code) *exit_code = r.exit_code;
  if (r.exit_code != 0) {
    std::printf("lpbf-scan %s: exit %d: %s\n", extra.c_str(), r.exit_code, r.err.c_str());
    return nullptr;
  }
  std::ifstream in(dir / "r.json");
  return nlohmann::json::parse(in);
}

// ... its spot.model_radius_m (NaN on failure).
double model_radius(const test::TempDir& dir, const std::string& extra, int* exit_code = nullptr) {
  const auto j = scan_report(dir, extra, exit_code);
  return j.is_null() ? std::nan("") : j["spot"]["model_radius_m"].get<double>();
}

}  // namespace

TEST(ScanTool, run_writes_bed_report_snapshots_series_and_png) {
  test::TempDir dir;
  write_bed(dir / "bed.vtkhdf");
  std::ofstream(dir / "track.gcode") << gcode;
  const auto r = test::run_tool(
      "lpbf-scan", (dir / "bed.vtkhdf").string() + " --gcode " + (dir / "track.gcode").string() + " -o " +
                       (dir / "out.vtkhdf").string() + " --report " + (dir / "r.json").string() + " --png " +
                       (dir / "s.png").string() + " --snapshot-every 100us --probe 0.08mm,0.04mm,0.025mm --bc +x=fixed:303K -q");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "out.vtkhdf"));
  EXPECT_TRUE(fs::exists(dir / "s.png"));
  EXPECT_TRUE(fs::exists(dir / "out.vtkhdf.series"));
  EXPECT_TRUE(fs::exists(dir / "out.0000.vtkhdf"));
  std::ifstream in(dir / "r.json");
  const auto j = nlohmann::json::parse(in);
  for (const char* key : {"max_temperature_K", "melt_pool_length_m", "melt_pool_width_m", "melt_pool_depth_m",
                          "absorbed_fraction", "energy_balance_relative_error", "particles", "wall_time_s"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_LT(j["energy_balance_relative_error"].get<double>(), 1e-6);
  EXPECT_EQ(j["particles"].get<std::size_t>(), 16u * 8u * 7u);
  const auto out = io::read_stage_file(dir / "out.vtkhdf");
  EXPECT_EQ(out.stage, "scan");
  EXPECT_TRUE(out.observables.count("probe_temperature"));
  std::ifstream sin(dir / "out.vtkhdf.series");
  const auto series = nlohmann::json::parse(sin);
  EXPECT_GE(series["files"].size(), 2u);
}

TEST(ScanTool, gcode_from_stdin) {
  test::TempDir dir;
  write_bed(dir / "bed.vtkhdf");
  const auto r = test::run_tool("lpbf-scan", (dir / "bed.vtkhdf").string() + " --gcode - -o " +
                                                 (dir / "out.vtkhdf").string() + " -q",
                                gcode);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "out.vtkhdf"));
}

TEST(ScanTool, refuses_a_bed_that_is_not_scraped_and_writes_nothing) {
  test::TempDir dir;
  write_bed(dir / "bed.vtkhdf", "deposit");
  const auto r = test::run_tool("lpbf-scan", (dir / "bed.vtkhdf").string() + " --gcode - -o " +
                                                 (dir / "out.vtkhdf").string(),
                                gcode);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("lpbf-scan: error:"), std::string::npos);
  EXPECT_NE(r.err.find("deposit"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "out.vtkhdf"));
}

TEST(ScanTool, wrong_unit_and_step_above_stability_bound_are_usage_errors) {
  test::TempDir dir;
  write_bed(dir / "bed.vtkhdf");
  auto r = test::run_tool("lpbf-scan", (dir / "bed.vtkhdf").string() + " --gcode - -o " +
                                           (dir / "out.vtkhdf").string() + " --power 45m/s",
                          gcode);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--power"), std::string::npos);
  r = test::run_tool("lpbf-scan", (dir / "bed.vtkhdf").string() + " --gcode - -o " + (dir / "out.vtkhdf").string() +
                                      " --time-step 1ms",
                     gcode);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("stability"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "out.vtkhdf"));
  // The far field without the active region it divides, or with the implicit scheme, and far tiers without the far
  // field's steps that set them: refused, not ignored.
  for (const std::string extra : {" --active-far-steps 8", " --active-region --active-far-steps 8 --scheme implicit",
                                  " --active-region --active-far-tiers 3"}) {
    r = test::run_tool("lpbf-scan", (dir / "bed.vtkhdf").string() + " --gcode - -o " + (dir / "out.vtkhdf").string() +
                                        extra,
                       gcode);
    EXPECT_EQ(r.exit_code, 2) << extra;
    EXPECT_NE(r.err.find("--active-far-"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir / "out.vtkhdf"));
  }
}

TEST(ScanTool, slice_pipes_gcode_into_scan) {
  if (!fs::exists(fs::path(LPBF_BIN_DIR) / "lpbf-slice")) GTEST_SKIP() << "lpbf-slice is not built";
  const fs::path stl = fs::path(LPBF_SOURCE_DIR) / "data" / "parts" / "cube-1x1x0.6mm.stl";
  if (!fs::exists(stl)) GTEST_SKIP() << "no data/parts/cube-1x1x0.6mm.stl";
  test::TempDir dir;
  // A coarse bed (50 µm lattices) over [-0.2, 1.2] mm around the 1 x 1 mm part placed at the origin.
  {
    io::StageFile f;
    f.stage = "scrape";
    f.material = "316L";
    const double d = 50e-6, r = 0.5 * d, x0 = -0.2e-3;
    const int n = 28;
    f.box.lo = Vec3(x0, x0, -2 * d);
    f.box.hi = Vec3(x0 + n * d, x0 + n * d, 2 * d);
    f.layer = {1, 2 * d, 2 * d, 0.0};
    std::int64_t id = 0;
    for (int k = -2; k < 2; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i)
          f.particles.add(Vec3(x0 + (i + 0.5) * d, x0 + (j + 0.5) * d, (k + 0.5) * d), r,
                          7950 * 4.0 / 3.0 * std::numbers::pi * r * r * r, 303.0,
                          k < 0 ? State::substrate : State::powder, id++, k < 0 ? 0 : 1);
    io::write_stage_file(dir / "bed.vtkhdf", f);
  }
  const std::string bin = LPBF_BIN_DIR;
  const std::string cmd = "'" + bin + "/lpbf-slice' '" + stl.string() +
                          "' -o - --layer-thickness 100um --hatch-spacing 0.25mm --power 100W --speed 2m/s -q | '" +
                          bin + "/lpbf-scan' '" + (dir / "bed.vtkhdf").string() + "' --gcode - -o '" +
                          (dir / "out.vtkhdf").string() + "' --spot-diameter 150um -q 2>'" + (dir / "err").string() + "'";
  const int status = std::system(cmd.c_str());
  std::ifstream e(dir / "err");
  const std::string err((std::istreambuf_iterator<char>(e)), std::istreambuf_iterator<char>());
  EXPECT_EQ(WEXITSTATUS(status), 0) << err;
  EXPECT_TRUE(fs::exists(dir / "out.vtkhdf"));
}

// --spot-definition (lib/physics/beam.hpp): the report's spot.model_radius_m is the profile radius the
// scan used, the same beam by its second moment for either source: Gusarov's support R = √2 w for a Gaussian of
// 1/e² radius w, D/2 when the diameter is read as Gusarov's support, the FWHM read through w = FWHM/√(2 ln 2).
// Old code (befa00c): there was no --spot-definition (CLI11 refused the option: exit 2) and --spot-diameter D gave
// radius D/2 to either source: 40 µm for 80 µm where √2 × 40 µm = 56.57 µm is the Gusarov profile of the same D4σ.
TEST(ScanSpotTool, spot_definition_sets_the_model_radius_in_the_report) {
  test::TempDir dir;
  write_bed(dir / "bed.vtkhdf");
  std::ofstream(dir / "track.gcode") << spot_gcode;
  const double support = model_radius(dir, "--spot-definition support --spot-diameter 120um");
  const double e2 = model_radius(dir, "--spot-diameter 80um");  // default: 1/e2, gusarov
  const double d4 = model_radius(dir, "--spot-definition d4sigma --spot-diameter 80um");
  const double gauss = model_radius(dir, "--source surface-gaussian --spot-diameter 80um");
  const double fwhm = model_radius(dir, "--source surface-gaussian --spot-definition fwhm --spot-diameter 80um");
  std::printf("model radius: support 120 um -> %.6f um (60); 1/e2 80 um, gusarov -> %.6f um (sqrt2 x 40 = %.6f); "
              "d4sigma -> %.6f um; gaussian 1/e2 -> %.6f um (40); gaussian fwhm -> %.6f um (%.6f)\n",
              support * 1e6, e2 * 1e6, std::numbers::sqrt2 * 40, d4 * 1e6, gauss * 1e6, fwhm * 1e6,
              80 / std::sqrt(2 * std::log(2.0)));
  EXPECT_NEAR(support, 60e-6, 1e-15);
  EXPECT_NEAR(e2, std::numbers::sqrt2 * 40e-6, 1e-15);
  EXPECT_NEAR(d4, std::numbers::sqrt2 * 40e-6, 1e-15);
  EXPECT_NEAR(gauss, 40e-6, 1e-15);
  EXPECT_NEAR(fwhm, 80e-6 / std::sqrt(2 * std::log(2.0)), 1e-15);
  int code = 0;
  model_radius(dir, "--spot-definition 1/e^2 --spot-diameter 80um", &code);
  EXPECT_EQ(code, 2);  // a usage error
}

// --fidelity: a preset sets the options the user left alone; an option on the command line or in --config
// overrides it; an unknown preset is a usage error (exit 2, no output); without --fidelity the defaults hold.
TEST(ScanTool, fidelity_presets_set_what_the_user_left_and_explicit_options_override_them) {
  test::TempDir dir;
  write_bed(dir / "bed.vtkhdf");
  std::ofstream(dir / "track.gcode") << gcode;
  auto run = [&](const std::string& extra) {
    int code = 0;
    auto j = scan_report(dir, extra, &code);
    EXPECT_EQ(code, 0) << extra;
    return j;
  };
  auto j = run("");
  EXPECT_EQ(j["fidelity"], "none");
  EXPECT_FALSE(j["active_region"]["on"].get<bool>());
  j = run("--fidelity fast");
  EXPECT_EQ(j["fidelity"], "fast");
  EXPECT_TRUE(j["active_region"]["on"].get<bool>());
  EXPECT_NEAR(j["active_region"]["margin_m"].get<double>(), 10e-6, 1e-12);
  EXPECT_NEAR(j["active_region"]["threshold_K"].get<double>(), 300.0, 1e-9);
  EXPECT_EQ(j["explicit_bound"], "local");
  j = run("--fidelity fast --active-threshold 5K --explicit-bound table");  // the command line wins
  EXPECT_NEAR(j["active_region"]["threshold_K"].get<double>(), 5.0, 1e-9);
  EXPECT_NEAR(j["active_region"]["margin_m"].get<double>(), 10e-6, 1e-12);
  EXPECT_EQ(j["explicit_bound"], "table");
  std::ofstream(dir / "c.toml") << "fidelity = \"balanced\"\n[scan]\nactive-margin = \"20um\"\n";
  j = run("--config " + (dir / "c.toml").string());  // the preset from --config, and the config's option wins
  EXPECT_EQ(j["fidelity"], "balanced");
  EXPECT_NEAR(j["active_region"]["margin_m"].get<double>(), 20e-6, 1e-12);
  EXPECT_NEAR(j["active_region"]["threshold_K"].get<double>(), 100.0, 1e-9);
  j = run("--fidelity reference --config " + (dir / "c.toml").string());
  EXPECT_EQ(j["fidelity"], "reference");
  EXPECT_FALSE(j["active_region"]["on"].get<bool>());
  fs::remove(dir / "out.vtkhdf");
  const auto r = test::run_tool("lpbf-scan", (dir / "bed.vtkhdf").string() + " --gcode " +
                                                 (dir / "track.gcode").string() + " -o " +
                                                 (dir / "out.vtkhdf").string() + " --fidelity fastest -q");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--fidelity"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out.vtkhdf"));
}

// --explicit-bound local: fewer steps than the table bound on a melting track, the same peak within 2 % (its steps
// also heat no particle by more than 50 K from the source beyond the table bound's), the ledger closed.
TEST(ScanTool, local_explicit_bound_takes_fewer_steps_for_the_same_peak) {
  test::TempDir dir;
  write_bed(dir / "bed.vtkhdf");
  std::ofstream(dir / "track.gcode") << gcode;
  auto run = [&](const std::string& bound) {
    int code = 0;
    auto j = scan_report(dir, "--spot-diameter 60um --explicit-bound " + bound, &code);
    EXPECT_EQ(code, 0) << bound;
    return j;
  };
  const auto table = run("table"), local = run("local");
  EXPECT_EQ(local["explicit_bound"], "local");
  EXPECT_GT(table["max_temperature_K"].get<double>(), 1708.0);  // it melts
  EXPECT_NEAR(local["max_temperature_K"].get<double>(), table["max_temperature_K"].get<double>(),
              0.02 * table["max_temperature_K"].get<double>());
  EXPECT_LT(local["steps"].get<double>(), 0.8 * table["steps"].get<double>())
      << local["steps"] << " vs " << table["steps"];
  EXPECT_LT(local["energy_conservation_error"].get<double>(), 1e-9);
}

// Implausible parameters, found as a new user would try them (issue 14), are refused with the option named, exit 2
// and no output; the plausible neighbour of each runs, so the refusal is the range's, not the option's.
TEST(ScanTool, implausible_fractions_powers_speeds_and_unitless_spots_are_refused) {
  test::TempDir dir;
  write_bed(dir / "bed.vtkhdf");
  std::ofstream(dir / "track.gcode") << gcode;
  const std::pair<const char*, const char*> refused[] = {
      {"--absorptivity 1.2", "--absorptivity"},   {"--absorptivity -0.5", "--absorptivity"},
      {"--reflectivity 1", "--reflectivity"},     {"--reflectivity 1.5", "--reflectivity"},
      {"--powder-absorptivity 2", "--powder-absorptivity"},
      {"--power 0", "--power"},                   {"--power 0W", "--power"},
      {"--speed 0", "--speed"},                   {"--speed 0m/s", "--speed"},
      {"--spot-diameter 60", "60um"},             {"--spot-diameter 0.06", "--spot-diameter"},
  };
  for (const auto& [extra, named] : refused) {
    int code = 0;
    EXPECT_TRUE(scan_report(dir, extra, &code).is_null()) << extra;
    EXPECT_EQ(code, 2) << extra;
    const auto r = test::run_tool("lpbf-scan", (dir / "bed.vtkhdf").string() + " --gcode " +
                                                   (dir / "track.gcode").string() + " -o " +
                                                   (dir / "out.vtkhdf").string() + " " + extra);
    EXPECT_NE(r.err.find(named), std::string::npos) << extra << ": " << r.err;
    EXPECT_FALSE(fs::exists(dir / "out.vtkhdf")) << extra;
  }
  for (const char* extra : {"--absorptivity 0.35", "--reflectivity 0.7", "--power 5W", "--speed 0.5m/s",
                            "--spot-diameter 60um"})
    EXPECT_FALSE(scan_report(dir, extra).is_null()) << extra;
}

// A layer whose particles fill more than 0.95 of its declared volume (here overlapping 16 µm spheres on a 10 µm
// lattice: 2.1) cannot be Gusarov's porous medium; the scan warns instead of clamping in silence.
TEST(ScanTool, a_layer_denser_than_the_source_model_takes_is_warned_of) {
  test::TempDir dir;
  std::ofstream(dir / "track.gcode") << gcode;
  write_bed(dir / "bed.vtkhdf");
  auto j = scan_report(dir, "");
  ASSERT_FALSE(j.is_null());
  for (const auto& w : j["warnings"]) EXPECT_EQ(w.get<std::string>().find("fill"), std::string::npos) << w;
  write_bed(dir / "bed.vtkhdf", "scrape", 8e-6);
  j = scan_report(dir, "");
  ASSERT_FALSE(j.is_null());
  bool warned = false;
  for (const auto& w : j["warnings"]) warned = warned || w.get<std::string>().find("fill 2.1") != std::string::npos;
  EXPECT_TRUE(warned) << j["warnings"];
}

// G4 P counts milliseconds (Marlin, what lpbf-slice writes) unless --dwell-p s says seconds (RS274/NGC).
TEST(ScanTool, dwell_p_reads_milliseconds_or_seconds) {
  test::TempDir dir;
  write_bed(dir / "bed.vtkhdf");
  std::ofstream(dir / "track.gcode") << "G21 G90\n;LAYER:1 Z:0.03\nG0 X0.02 Y0.04\nM3 S5\nG1 X0.14 Y0.04 "
                                        "F30000\nM5\nG4 P0.5\n";
  const auto ms = scan_report(dir, "");
  const auto s = scan_report(dir, "--dwell-p s");
  ASSERT_FALSE(ms.is_null());
  ASSERT_FALSE(s.is_null());
  // The track takes 0.12 mm / 0.5 m/s = 240 µs; the dwell adds 0.5 ms or 0.5 s.
  EXPECT_NEAR(ms["simulated_time_s"].get<double>(), 240e-6 + 0.5e-3, 1e-5);
  EXPECT_NEAR(s["simulated_time_s"].get<double>(), 240e-6 + 0.5, 1e-3);
  int code = 0;
  EXPECT_TRUE(scan_report(dir, "--dwell-p minutes", &code).is_null());
  EXPECT_EQ(code, 2);
}

// A CLI file as the laser path (--cli, with --power and --speed): the same track as G-code gives the same scan (to
// the float32 precision of binary CLI); a CLI file without --power/--speed, both paths, neither path and a truncated
// binary CLI are refused (exit 2, 2, 2, 1) with nothing written.
TEST(ScanTool, a_cli_file_scans_as_the_same_gcode_and_bad_cli_input_is_refused) {
  test::TempDir dir;
  write_bed(dir / "bed.vtkhdf");
  std::ofstream(dir / "track.gcode") << "G21 G90\n;LAYER:1 Z:0.03\nG0 X0.02 Y0.04\nM3 S10\nG1 X0.14 Y0.04 F30000\nM5\n";
  io::LayerGeometry g;
  g.layers.push_back({0.03e-3, {}, {io::Hatches{1, {io::Vec2(0.02e-3, 0.04e-3), io::Vec2(0.14e-3, 0.04e-3)}}}});
  io::CliWriteOptions binary;
  binary.binary = true;
  io::write_cli(dir / "track.cli", g, binary);
  const auto by_gcode = scan_report(dir, "");
  ASSERT_FALSE(by_gcode.is_null());
  const std::string base = (dir / "bed.vtkhdf").string() + " -o " + (dir / "out.vtkhdf").string() + " -q ";
  const auto r = test::run_tool("lpbf-scan", base + "--cli " + (dir / "track.cli").string() +
                                                 " --power 10W --speed 0.5m/s --report " + (dir / "c.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(dir / "c.json");
  const auto by_cli = nlohmann::json::parse(in);
  // Binary CLI holds float32 coordinates (G-code 1 nm): the same scan to 1e-6.
  for (const char* key : {"max_temperature_K", "absorbed_fraction", "scan_time_s"})
    EXPECT_NEAR(by_cli[key].get<double>(), by_gcode[key].get<double>(), 1e-6 * by_gcode[key].get<double>()) << key;
  EXPECT_EQ(by_cli["melted_particles"], by_gcode["melted_particles"]);
  EXPECT_GT(by_cli["max_temperature_K"].get<double>(), 400.0);
  fs::remove(dir / "out.vtkhdf");
  const std::string truncated = test::slurp(dir / "track.cli");
  std::ofstream(dir / "cut.cli", std::ios::binary) << truncated.substr(0, truncated.size() - 5);
  const std::pair<std::string, int> refused[] = {
      {"--cli " + (dir / "track.cli").string(), 2},
      {"--cli " + (dir / "track.cli").string() + " --gcode " + (dir / "track.gcode").string() + " --power 10W --speed 1", 2},
      {"--power 10W", 2},
      {"--cli " + (dir / "cut.cli").string() + " --power 10W --speed 0.5m/s", 1},
  };
  for (const auto& [extra, code] : refused) {
    const auto bad = test::run_tool("lpbf-scan", base + extra);
    EXPECT_EQ(bad.exit_code, code) << extra << ": " << bad.err;
    EXPECT_NE(bad.err.find("lpbf-scan: error:"), std::string::npos) << bad.err;
    EXPECT_FALSE(fs::exists(dir / "out.vtkhdf")) << extra;
  }
  EXPECT_NE(test::run_tool("lpbf-scan", base + "--cli " + (dir / "cut.cli").string() + " --power 10W --speed 1")
                .err.find("cut.cli"),
            std::string::npos);
}
