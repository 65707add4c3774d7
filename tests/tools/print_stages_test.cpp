// The end of a layer and of a print, run as a user would: lpbf-cool, lpbf-extract, a user's own scraper
// (pipelines/examples/scrape.py) in place of lpbf-scrape, and stages refusing files from the wrong point.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "io/stage_file.hpp"
#include "support/test_support.hpp"

using lpbf::test::run_tool;
namespace fs = std::filesystem;

namespace {

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

nlohmann::json read_json(const fs::path& p) { return nlohmann::json::parse(std::ifstream(p)); }

// A small scene: 0.4 x 0.4 mm, a 50 um layer on a 0.1 mm substrate, one 0.3 mm track at 60 W, 0.5 m/s.
struct SmallPrint {
  lpbf::test::TempDir dir;
  fs::path deposited = dir / "L1.deposited.vtkhdf", scraped = dir / "L1.scraped.vtkhdf",
           scanned = dir / "L1.scanned.vtkhdf", gcode = dir / "track.gcode";
  SmallPrint() {
    std::ofstream(gcode) << "G21 G90\n;LAYER:1 Z:0.05\nG0 X0.05 Y0.2\nM3 S60\nG1 X0.35 Y0.2 F30000\nM5\n";
    auto r = run_tool("lpbf-deposit", "-o " + q(deposited) +
                                          " --extent 0.4mm,0.4mm --layer-thickness 50um --substrate-thickness 0.1mm "
                                          "--temperature 303K --seed 3 --quiet");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    r = run_tool("lpbf-scrape", q(deposited) + " -o " + q(scraped) + " --quiet");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    r = run_tool("lpbf-scan", q(scraped) + " --gcode " + q(gcode) +
                                  " --spot-diameter 80um --bc=-z=fixed:303K -o " + q(scanned) + " --quiet");
    EXPECT_EQ(r.exit_code, 0) << r.err;
  }
};

}  // namespace

TEST(PrintStages, cool_reaches_the_target_and_conserves_energy) {
  SmallPrint s;
  const auto cooled = s.dir / "L1.cooled.vtkhdf", report = s.dir / "cool.json";
  const auto r = run_tool("lpbf-cool", q(s.scanned) + " -o " + q(cooled) + " --target 473K --bc=-z=fixed:303K --report " +
                                           q(report) + " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = read_json(report);
  EXPECT_TRUE(j["reached_target"].get<bool>());
  EXPECT_LE(j["final_max_temperature_K"].get<double>(), 473.0 + 1.0);
  EXPECT_GE(j["final_max_temperature_K"].get<double>(), 473.0);  // the last steps land on the target, not below
  EXPECT_GT(j["time_to_target_s"].get<double>(), 0.0);
  EXPECT_LE(j["time_to_target_s"].get<double>(), j["simulated_time_s"].get<double>());
  // Energy: what the bed lost is what left through the plate (closed to round-off, stated 1e-9).
  EXPECT_LT(j["energy_balance_relative_error"].get<double>(), 1e-9);
  const auto bed = lpbf::io::read_stage_file(cooled);
  EXPECT_EQ(bed.stage, "cool");
  for (double T : bed.particles.temperature) EXPECT_LE(T, 474.0);
}

// --fidelity on lpbf-cool: each preset's step control in the report (its figures are asserted on the test column by
// ScanFindings.cooling_steps_land_on_the_target_and_their_error_bound_converges), explicit options override it, and
// a finer preset takes more steps on the same bed.
TEST(PrintStages, cool_fidelity_presets_set_the_step_control) {
  SmallPrint s;
  const auto cooled = s.dir / "L1.cooled.vtkhdf", report = s.dir / "cool.json";
  auto run = [&](const std::string& extra) {
    const auto r = run_tool("lpbf-cool", q(s.scanned) + " -o " + q(cooled) + " --target 473K --bc=-z=fixed:303K --report " +
                                             q(report) + " --quiet " + extra);
    EXPECT_EQ(r.exit_code, 0) << extra << ": " << r.err;
    fs::remove(cooled);
    return read_json(report);
  };
  const auto fast = run("--fidelity fast"), balanced = run("--fidelity balanced"),
             own = run("--fidelity balanced --step-error 10K");
  EXPECT_EQ(fast["fidelity"], "fast");
  EXPECT_NEAR(fast["step_control"]["max_step_change_K"].get<double>(), 200.0, 1e-9);
  EXPECT_EQ(fast["step_control"]["step_error_K"].get<double>(), 0.0);
  EXPECT_NEAR(balanced["step_control"]["step_error_K"].get<double>(), 3.0, 1e-9);
  EXPECT_NEAR(own["step_control"]["step_error_K"].get<double>(), 10.0, 1e-9);
  EXPECT_GT(balanced["steps"].get<int>(), fast["steps"].get<int>());
  for (const auto* j : {&fast, &balanced, &own}) EXPECT_TRUE((*j)["reached_target"].get<bool>());
}

TEST(PrintStages, cool_for_a_dwell_integrates_exactly_that_time) {
  SmallPrint s;
  const auto cooled = s.dir / "dwell.vtkhdf", report = s.dir / "dwell.json";
  const auto r = run_tool("lpbf-cool", q(s.scanned) + " -o " + q(cooled) + " --dwell 2ms --report " + q(report) +
                                           " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = read_json(report);
  EXPECT_NEAR(j["simulated_time_s"].get<double>(), 2e-3, 1e-12);
  // Adiabatic everywhere: nothing leaves.
  EXPECT_NEAR(j["energy_J"]["boundary_loss"].get<double>(), 0.0, 1e-15);
}

TEST(PrintStages, cool_without_a_heat_sink_fails_cleanly) {
  SmallPrint s;
  const auto cooled = s.dir / "never.vtkhdf";
  const auto r = run_tool("lpbf-cool", q(s.scanned) + " -o " + q(cooled) + " --target 304K --max-time 1ms --quiet");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("did not cool to 304 K"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(cooled));
}

TEST(PrintStages, cool_refuses_solver_options_out_of_range_without_output) {
  SmallPrint s;
  const auto cooled = s.dir / "bad.vtkhdf";
  for (const std::string bad : {"--cg-tolerance 0", "--cg-tolerance 0.5", "--step-error -1K", "--max-step-growth 1",
                                "--max-step-growth 20"}) {
    const auto r = run_tool("lpbf-cool", q(s.scanned) + " -o " + q(cooled) + " " + bad + " --quiet");
    EXPECT_EQ(r.exit_code, 2) << bad << ": " << r.err;
    EXPECT_NE(r.err.find(bad.substr(0, bad.find(' '))), std::string::npos) << bad << ": " << r.err;
    EXPECT_FALSE(fs::exists(cooled)) << bad;
  }
}

TEST(PrintStages, stages_refuse_files_from_the_wrong_point_of_the_workflow) {
  SmallPrint s;
  auto r = run_tool("lpbf-scan", q(s.deposited) + " --gcode " + q(s.gcode) + " -o " + q(s.dir / "x.vtkhdf"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("run lpbf-scrape first"), std::string::npos) << r.err;
  r = run_tool("lpbf-cool", q(s.scraped) + " -o " + q(s.dir / "x.vtkhdf"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("needs a scanned"), std::string::npos) << r.err;
  r = run_tool("lpbf-extract", q(s.deposited) + " -o " + q(s.dir / "x.vtkhdf"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("'deposit' file"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(s.dir / "x.vtkhdf"));
}

TEST(PrintStages, extract_keeps_the_consolidated_particles_and_their_bonds) {
  SmallPrint s;
  const auto part = s.dir / "part.vtkhdf", report = s.dir / "part.json";
  const auto r = run_tool("lpbf-extract", q(s.scanned) + " -o " + q(part) + " --report " + q(report) + " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto bed = lpbf::io::read_stage_file(s.scanned);
  const auto p = lpbf::io::read_stage_file(part);
  std::size_t fused = 0, powder = 0;
  for (auto st : bed.particles.state) {
    fused += st == lpbf::State::molten || st == lpbf::State::consolidated;
    powder += st != lpbf::State::substrate;
  }
  ASSERT_GT(fused, 0u);
  EXPECT_EQ(p.particles.size(), fused);
  for (auto st : p.particles.state) EXPECT_TRUE(st == lpbf::State::molten || st == lpbf::State::consolidated);
  const auto j = read_json(report);
  EXPECT_DOUBLE_EQ(j["consolidated_fraction"].get<double>(), static_cast<double>(fused) / static_cast<double>(powder));
  std::set<std::int64_t> ids(p.particles.id.begin(), p.particles.id.end());
  for (const auto& b : p.bonds.pairs) {
    EXPECT_TRUE(ids.count(b[0]) && ids.count(b[1]));
  }
  EXPECT_EQ(p.stage, "extract");
}

TEST(PrintStages, a_python_scraper_replaces_lpbf_scrape) {
  if (std::system("/usr/bin/python3 -c 'import h5py' 2>/dev/null") != 0) GTEST_SKIP() << "no h5py";
  SmallPrint s;
  const auto mine = s.dir / "L1.python.vtkhdf";
  const std::string script = std::string(LPBF_SOURCE_DIR) + "/pipelines/examples/scrape.py";
  const int rc = std::system(("/usr/bin/python3 '" + script + "' " + q(s.deposited) + " -o " + q(mine) +
                              " --quiet --report " + q(s.dir / "py.json"))
                                 .c_str());
  ASSERT_EQ(rc, 0);
  const auto ours = lpbf::io::read_stage_file(s.scraped);
  const auto theirs = lpbf::io::read_stage_file(mine);  // the schema reader accepts it
  EXPECT_EQ(theirs.stage, "scrape");
  EXPECT_EQ(theirs.particles.size(), ours.particles.size());
  EXPECT_DOUBLE_EQ(theirs.layer.top, ours.layer.top);
  // ...and the next stage runs on it.
  const auto r = run_tool("lpbf-scan", q(mine) + " --gcode " + q(s.gcode) + " --spot-diameter 80um -o " +
                                           q(s.dir / "py.scanned.vtkhdf") + " --quiet");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  // lpbf-info reads it too (a VTKHDF view of hard links was rebuilt).
  const auto info = run_tool("lpbf-info", "--json " + q(mine));
  ASSERT_EQ(info.exit_code, 0) << info.err;
  EXPECT_EQ(nlohmann::json::parse(info.out)["stage"], "scrape");
}

TEST(PrintStages, cooling_below_the_solidus_consolidates_what_was_still_molten) {
  SmallPrint s;
  auto scanned = lpbf::io::read_stage_file(s.scanned);
  // Make a few particles molten and hot, as a scan that ended with the beam on them leaves them.
  std::size_t marked = 0;
  for (std::size_t i = 0; i < scanned.particles.size() && marked < 5; ++i)
    if (scanned.particles.state[i] == lpbf::State::powder) {
      scanned.particles.state[i] = lpbf::State::molten;
      scanned.particles.temperature[i] = 1800.0;
      ++marked;
    }
  const auto hot = s.dir / "hot.vtkhdf", cooled = s.dir / "hot.cooled.vtkhdf";
  lpbf::io::write_stage_file(hot, scanned);
  const auto r = run_tool("lpbf-cool", q(hot) + " -o " + q(cooled) + " --bc=-z=fixed:303K --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (auto st : lpbf::io::read_stage_file(cooled).particles.state) EXPECT_NE(st, lpbf::State::molten);
}
