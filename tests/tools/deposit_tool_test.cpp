// lpbf-deposit and lpbf-scrape run as a user would: exit codes, reports, and no output file on failure.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <nlohmann/json.hpp>

#include "io/stage_file.hpp"
#include "physics/material.hpp"
#include "support/test_support.hpp"

using lpbf::test::run_tool;
namespace fs = std::filesystem;

namespace {
nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}
const std::string psd = std::string(LPBF_SOURCE_DIR) + "/data/powders/316L-15-45.csv";
std::string q(const fs::path& p) { return "'" + p.string() + "'"; }
// Every value of a report is a finite number, a string, a bool, or made of those (nlohmann writes NaN as null).
void expect_no_null_or_nan(const nlohmann::json& j, const std::string& where) {
  if (j.is_null()) {
    ADD_FAILURE() << where << " is null";
  } else if (j.is_number_float()) {
    EXPECT_TRUE(std::isfinite(j.get<double>())) << where;
  } else if (j.is_object()) {
    for (const auto& [k, v] : j.items()) expect_no_null_or_nan(v, where + "." + k);
  } else if (j.is_array()) {
    for (std::size_t i = 0; i < j.size(); ++i) expect_no_null_or_nan(j[i], where + "[" + std::to_string(i) + "]");
  }
}
}  // namespace

TEST(LpbfDeposit, geometric_layer_meets_packing_overlap_and_size_targets) {
  lpbf::test::TempDir dir;
  const auto bed = dir / "bed.vtkhdf", report = dir / "r.json";
  const auto r = run_tool("lpbf-deposit", "-o '" + bed.string() + "' --psd '" + psd +
                                              "' --extent 0.6mm,0.6mm --layer-thickness 0.1mm --count 10000 --seed 4 "
                                              "--report '" + report.string() + "' -q");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = read_json(report);
  EXPECT_EQ(j["deposited"].get<int>(), 10000);
  EXPECT_GE(j["packing_fraction_bulk"].get<double>(), 0.55);
  EXPECT_LE(j["max_overlap_over_diameter"].get<double>(), 1e-3);
  EXPECT_LE(j["size_distribution"]["ks_distance_number"].get<double>(), 0.02);
  const auto f = lpbf::io::read_stage_file(bed);
  EXPECT_EQ(f.stage, "deposit");
  EXPECT_EQ(f.layer.index, 1);
  EXPECT_DOUBLE_EQ(f.layer.top, 1e-4);
  EXPECT_DOUBLE_EQ(f.layer.thickness, 1e-4);
  EXPECT_EQ(f.material, "316L");

  // Scrape it: every centroid above the top goes, the report says how many.
  const auto scraped = dir / "scraped.vtkhdf", sreport = dir / "s.json";
  const auto s = run_tool("lpbf-scrape",
                          "'" + bed.string() + "' -o '" + scraped.string() + "' --report '" + sreport.string() + "' -q");
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const auto sj = read_json(sreport);
  const auto g = lpbf::io::read_stage_file(scraped);
  std::size_t above = 0;
  for (const auto& x : f.particles.position) above += x.z() > 1e-4;
  EXPECT_EQ(sj["removed"].get<std::size_t>(), above);
  EXPECT_EQ(g.particles.size(), f.particles.size() - above);
  EXPECT_GT(sj["packing_fraction_layer"].get<double>(), 0.5);

  // A scraped file is not a deposited bed: refused, nothing written.
  const auto again = dir / "again.vtkhdf";
  const auto a = run_tool("lpbf-scrape", "'" + scraped.string() + "' -o '" + again.string() + "'");
  EXPECT_EQ(a.exit_code, 1);
  EXPECT_NE(a.err.find("not a deposited bed"), std::string::npos) << a.err;
  EXPECT_FALSE(fs::exists(again));

  // Layer 2 on the scraped bed.
  const auto l2 = dir / "l2.vtkhdf";
  const auto d2 = run_tool("lpbf-deposit", "'" + scraped.string() + "' -o '" + l2.string() + "' --psd '" + psd + "' -q");
  ASSERT_EQ(d2.exit_code, 0) << d2.err;
  EXPECT_EQ(lpbf::io::read_stage_file(l2).layer.index, 2);
}

TEST(LpbfDeposit, usage_errors_exit_2_and_write_nothing) {
  lpbf::test::TempDir dir;
  const auto bed = dir / "bed.vtkhdf";
  const std::string out = " -o '" + bed.string() + "'";
  for (const std::string args : {"--layer-thickness 0.1W", "--method magic", "--psd no-such-powder",
                                 "--extent 1mm", "--psd lognormal:30um,20um,40um"}) {
    const auto r = run_tool("lpbf-deposit", args + out + " --psd-basis mass");
    EXPECT_EQ(r.exit_code, 2) << args << ": " << r.err;
    EXPECT_NE(r.err.find("lpbf-deposit: error:"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(bed)) << args;
  }
}

TEST(LpbfDeposit, dem_time_step_above_the_rayleigh_limit_is_refused_with_the_limit) {
  lpbf::test::TempDir dir;
  const auto bed = dir / "bed.vtkhdf";
  const auto r = run_tool("lpbf-deposit", "-o '" + bed.string() + "' --psd '" + psd +
                                              "' --method dem --extent 0.2mm,0.2mm --count 50 --dt 1us");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("Rayleigh"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("limit"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(bed));
}

TEST(LpbfDeposit, forced_dem_run_that_blows_up_exits_1_and_writes_nothing) {
  lpbf::test::TempDir dir;
  const auto bed = dir / "bed.vtkhdf";
  const auto r = run_tool("lpbf-deposit", "-o '" + bed.string() + "' --psd '" + psd +
                                              "' --method dem --extent 0.2mm,0.2mm --count 200 --dt 20us --force "
                                              "--substrate-thickness 0.03mm --max-steps 20000 -q");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("lpbf-deposit: error:"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(bed));
}

TEST(LpbfScrape, missing_input_and_output_over_input_are_refused) {
  lpbf::test::TempDir dir;
  const auto m = run_tool("lpbf-scrape", "'" + (dir / "missing.vtkhdf").string() + "' -o '" +
                                             (dir / "out.vtkhdf").string() + "'");
  EXPECT_EQ(m.exit_code, 1) << m.err;
  EXPECT_FALSE(fs::exists(dir / "out.vtkhdf"));
  const auto same = run_tool("lpbf-scrape", "'" + (dir / "a.vtkhdf").string() + "' -o '" + (dir / "a.vtkhdf").string() + "'");
  EXPECT_EQ(same.exit_code, 2) << same.err;
}

TEST(LpbfDeposit, powder_none_writes_the_fresh_substrate_alone_as_layer_one_of_thickness_zero) {
  lpbf::test::TempDir dir;
  const auto bed = dir / "plate.vtkhdf", report = dir / "r.json";
  const auto r = run_tool("lpbf-deposit", "--powder none -o " + q(bed) + " --psd " + q(psd) +
                                              " --extent 0.3mm,0.25mm --substrate-thickness 0.05mm "
                                              "--substrate-spacing 5um --report " + q(report) + " -q");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto f = lpbf::io::read_stage_file(bed);
  EXPECT_EQ(f.stage, "deposit");
  EXPECT_EQ(f.layer.index, 1);
  EXPECT_EQ(f.layer.thickness, 0.0);
  EXPECT_EQ(f.layer.top, 0.0);
  EXPECT_EQ(f.layer.substrate_top, 0.0);
  ASSERT_EQ(f.particles.size(), 60u * 50u * 10u);
  double top = -1.0;
  for (std::size_t i = 0; i < f.particles.size(); ++i) {
    EXPECT_EQ(f.particles.state[i], lpbf::State::substrate);
    EXPECT_DOUBLE_EQ(f.particles.radius[i], 2.5e-6);
    top = std::max(top, f.particles.position[i].z() + f.particles.radius[i]);
  }
  EXPECT_NEAR(top, 0.0, 1e-18);
  const auto j = read_json(report);
  expect_no_null_or_nan(j, "report");
  EXPECT_EQ(j["powder"], "none");
  EXPECT_EQ(j["particles"].get<std::size_t>(), f.particles.size());
  EXPECT_EQ(j["deposited"].get<std::size_t>(), 0u);
  EXPECT_EQ(j["substrate"]["particles"].get<std::size_t>(), f.particles.size());
  EXPECT_DOUBLE_EQ(j["substrate"]["spacing_m"].get<double>(), 5e-6);
  EXPECT_EQ(j["layer"]["index"].get<int>(), 1);
  EXPECT_EQ(j["layer"]["thickness_m"].get<double>(), 0.0);
  EXPECT_EQ(j["layer"]["top_m"].get<double>(), 0.0);
  EXPECT_FALSE(j.contains("packing_fraction_layer"));  // no powder layer to measure
  EXPECT_FALSE(j.contains("size_distribution"));

  // On a previous bed it is a usage error; a powder layer on the plate is layer 2.
  const auto again = dir / "again.vtkhdf";
  const auto a = run_tool("lpbf-deposit", q(bed) + " --powder none -o " + q(again) + " --psd " + q(psd));
  EXPECT_EQ(a.exit_code, 2) << a.err;
  EXPECT_NE(a.err.find("--powder none"), std::string::npos) << a.err;
  EXPECT_FALSE(fs::exists(again));
  const auto l2 = dir / "l2.vtkhdf", l2r = dir / "l2.json";
  const auto d = run_tool("lpbf-deposit", q(bed) + " -o " + q(l2) + " --psd " + q(psd) + " --report " + q(l2r) + " -q");
  ASSERT_EQ(d.exit_code, 0) << d.err;
  const auto g = lpbf::io::read_stage_file(l2);
  EXPECT_EQ(g.layer.index, 2);
  EXPECT_NEAR(g.layer.top, 1e-4, 1e-18);
  expect_no_null_or_nan(read_json(l2r), "layer 2 report");

  // Without a spacing: the powder's; without a substrate: nothing to write.
  const auto d50 = dir / "d50.vtkhdf", d50r = dir / "d50.json";
  const auto e = run_tool("lpbf-deposit", "--powder none -o " + q(d50) + " --psd " + q(psd) +
                                              " --extent 0.3mm,0.3mm --report " + q(d50r) + " -q");
  ASSERT_EQ(e.exit_code, 0) << e.err;
  EXPECT_NEAR(read_json(d50r)["substrate"]["spacing_m"].get<double>(), 30e-6, 1.5e-6);
  const auto none = dir / "none.vtkhdf";
  const auto n = run_tool("lpbf-deposit", "--powder none --substrate-thickness 0 -o " + q(none) + " --psd " + q(psd));
  EXPECT_EQ(n.exit_code, 2) << n.err;
  EXPECT_FALSE(fs::exists(none));
}

TEST(LpbfDeposit, substrate_spacing_sets_a_fine_lattice_under_the_powder_and_is_checked) {
  lpbf::test::TempDir dir;
  const auto bed = dir / "bed.vtkhdf", report = dir / "r.json";
  const std::string scene = " --psd " + q(psd) + " --extent 0.3mm,0.3mm --substrate-thickness 0.03mm --seed 2";
  const auto r = run_tool("lpbf-deposit", "-o " + q(bed) + scene + " --substrate-spacing 5um --report " +
                                              q(report) + " -q");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto f = lpbf::io::read_stage_file(bed);
  const auto j = read_json(report);
  expect_no_null_or_nan(j, "report");
  const double rho = j["density_kg_m3"].get<double>();
  std::size_t substrate = 0;
  for (std::size_t i = 0; i < f.particles.size(); ++i) {
    if (f.particles.state[i] != lpbf::State::substrate) continue;
    ++substrate;
    EXPECT_DOUBLE_EQ(f.particles.radius[i], 2.5e-6);
    EXPECT_NEAR(f.particles.mass[i], rho * std::pow(5e-6, 3), 1e-9 * rho * std::pow(5e-6, 3));  // its cell
  }
  EXPECT_EQ(substrate, 60u * 60u * 6u);
  EXPECT_EQ(j["substrate"]["particles"].get<std::size_t>(), substrate);
  EXPECT_GT(j["deposited"].get<std::size_t>(), 500u);
  EXPECT_LE(j["max_overlap_over_diameter"].get<double>(), 1e-3);

  // Refused: so coarse the 14 um fines slip through, not positive, deeper than the substrate.
  for (const std::string bad : {"--substrate-spacing 40um", "--substrate-spacing=-5um", "--substrate-spacing 50um"}) {
    const auto out = dir / "bad.vtkhdf";
    const auto b = run_tool("lpbf-deposit", "-o " + q(out) + scene + " " + bad);
    EXPECT_EQ(b.exit_code, 2) << bad << ": " << b.err;
    EXPECT_NE(b.err.find("--substrate-spacing"), std::string::npos) << bad << ": " << b.err;
    EXPECT_FALSE(fs::exists(out)) << bad;
  }
}

TEST(LpbfDeposit, material_gives_the_density_unless_density_is_given) {
  lpbf::test::TempDir dir;
  auto density_of = [&](const std::string& args, const std::string& name) {
    const auto bed = dir / (name + ".vtkhdf"), report = dir / (name + ".json");
    const auto r = run_tool("lpbf-deposit", "-o " + q(bed) + " --psd " + q(psd) +
                                                " --extent 0.3mm,0.3mm --count 200 --report " + q(report) + " -q " + args);
    EXPECT_EQ(r.exit_code, 0) << args << ": " << r.err;
    if (r.exit_code != 0) return 0.0;
    const auto f = lpbf::io::read_stage_file(bed);
    const double rho = read_json(report)["density_kg_m3"].get<double>();
    for (std::size_t i = 0; i < f.particles.size(); ++i) {  // every particle, powder and substrate, has it
      const double d = 2.0 * f.particles.radius[i];
      if (f.particles.state[i] == lpbf::State::powder)
        EXPECT_NEAR(f.particles.mass[i], rho * std::numbers::pi / 6.0 * d * d * d, 1e-9 * f.particles.mass[i]);
    }
    return rho;
  };
  const double ti = lpbf::physics::find_material("Ti6Al4V").density(300.0);
  EXPECT_GT(ti, 4300.0);
  EXPECT_LT(ti, 4500.0);
  EXPECT_NEAR(density_of("--material Ti6Al4V", "ti"), ti, 1e-9 * ti);
  EXPECT_NEAR(density_of("--material Ti6Al4V --temperature 1000K", "ti-hot"),
              lpbf::physics::find_material("Ti6Al4V").density(1000.0), 1e-6 * ti);
  EXPECT_EQ(lpbf::io::read_stage_file(dir / "ti.vtkhdf").material, "Ti6Al4V");
  // 316L (the default): its file's density, within 0.1 % of the former fixed 7950 kg/m^3.
  const double steel = lpbf::physics::find_material("316L").density(300.0);
  EXPECT_NEAR(density_of("", "steel"), steel, 1e-9 * steel);
  EXPECT_NEAR(steel, 7950.0, 8.0);
  // An explicit --density wins, on the command line or in the config.
  EXPECT_DOUBLE_EQ(density_of("--material Ti6Al4V --density 4.5g/cm^3", "explicit"), 4500.0);
  {
    std::ofstream(dir / "c.toml") << "material = \"Ti6Al4V\"\n[deposit]\ndensity = \"4000kg/m^3\"\n";
  }
  EXPECT_DOUBLE_EQ(density_of("--config " + q(dir / "c.toml"), "config"), 4000.0);
  // The stored parameters repeat the run with the density used.
  const auto& ti_params = lpbf::io::read_stage_file(dir / "ti.vtkhdf").parameters;
  EXPECT_NE(ti_params.find("density="), std::string::npos) << ti_params;
  {
    std::ofstream(dir / "again.toml") << ti_params;
  }
  const auto again = dir / "again.vtkhdf";
  const auto a = run_tool("lpbf-deposit", "--config " + q(dir / "again.toml") + " -o " + q(again) + " --report - -q");
  ASSERT_EQ(a.exit_code, 0) << a.err;
  EXPECT_NEAR(nlohmann::json::parse(a.out)["density_kg_m3"].get<double>(), ti, 1e-5 * ti);

  // A later layer takes the previous bed's material; another --material is refused.
  const auto l2 = dir / "l2.vtkhdf", l2r = dir / "l2.json";
  const auto d = run_tool("lpbf-deposit", q(dir / "ti.vtkhdf") + " -o " + q(l2) + " --psd " + q(psd) +
                                              " --report " + q(l2r) + " -q");
  ASSERT_EQ(d.exit_code, 0) << d.err;
  EXPECT_NEAR(read_json(l2r)["density_kg_m3"].get<double>(), ti, 1e-9 * ti);
  EXPECT_EQ(lpbf::io::read_stage_file(l2).material, "Ti6Al4V");
  const auto mixed = dir / "mixed.vtkhdf";
  const auto m = run_tool("lpbf-deposit", q(dir / "ti.vtkhdf") + " -o " + q(mixed) + " --psd " + q(psd) +
                                              " --material 316L");
  EXPECT_EQ(m.exit_code, 2) << m.err;
  EXPECT_NE(m.err.find("--material"), std::string::npos) << m.err;
  EXPECT_FALSE(fs::exists(mixed));
  // An unknown material without --density is a usage error.
  const auto unknown = dir / "unknown.vtkhdf";
  const auto u = run_tool("lpbf-deposit", "-o " + q(unknown) + " --psd " + q(psd) + " --material unobtainium");
  EXPECT_EQ(u.exit_code, 2) << u.err;
  EXPECT_FALSE(fs::exists(unknown));
}

// --fidelity on lpbf-deposit: fast is the geometric method, balanced and reference the DEM (the report names the
// method and the preset); an explicit --method overrides the preset. (Their stated figures are re-measured by the
// deposition chart of `make -f Makefile.workflow tradeoff`.)
TEST(LpbfDeposit, fidelity_presets_choose_the_method_and_explicit_options_override_them) {
  lpbf::test::TempDir dir;
  const auto bed = dir / "bed.vtkhdf", report = dir / "r.json";
  auto run = [&](const std::string& extra) {
    fs::remove(bed);
    const auto r = run_tool("lpbf-deposit", "-o '" + bed.string() + "' --report '" + report.string() +
                                                "' --extent 0.2mm,0.2mm --count 20 --substrate-thickness 0 -q " + extra);
    EXPECT_EQ(r.exit_code, 0) << extra << ": " << r.err;
    return nlohmann::json::parse(std::ifstream(report));
  };
  auto j = run("--fidelity fast");
  EXPECT_EQ(j["fidelity"], "fast");
  EXPECT_EQ(j["method"], "geometric");
  j = run("--fidelity balanced");
  EXPECT_EQ(j["method"], "dem");
  j = run("--fidelity reference --method geometric");
  EXPECT_EQ(j["fidelity"], "reference");
  EXPECT_EQ(j["method"], "geometric");
  j = run("");
  EXPECT_EQ(j["fidelity"], "none");
}
