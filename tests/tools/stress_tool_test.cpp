// lpbf-stress as users run it: a bed they bonded themselves, free and clamped, the state carried to a next run,
// ParaView's reader seeing the stress fields, and bad input refused by name with no output written.
#include <gtest/gtest.h>
#include <vtkHDFReader.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkUnstructuredGrid.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "io/stage_file.hpp"
#include "stages/stress.hpp"
#include "support/stress_fixtures.hpp"
#include "support/test_support.hpp"

using namespace lpbf;

namespace {

nlohmann::json read_json(const std::filesystem::path& p) {
  nlohmann::json j;
  std::ifstream(p) >> j;
  return j;
}

}  // namespace

TEST(StressTool, FreeBlockContractsWithoutStressAndClampedOneCarriesIt) {
  test::TempDir dir;
  test::write_bonded_bed(dir / "bed.vtkhdf");
  test::write_stress_calibration(dir / "cal.json");
  const auto common = " --calibration " + (dir / "cal.json").string() + " --quiet --plasticity none";
  auto r = test::run_tool("lpbf-stress", (dir / "bed.vtkhdf").string() + " -o " + (dir / "free.vtkhdf").string() +
                                             " --report " + (dir / "free.json").string() + " --clamp none" + common);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto free = read_json(dir / "free.json");
  const double scale = 193e9 * 15.9e-6 * 100.0;  // E α ΔT
  EXPECT_LT(free["max_von_mises_Pa"].get<double>(), 1e-6 * scale);
  EXPECT_EQ(free["solver"]["converged"], true);
  EXPECT_DOUBLE_EQ(free["youngs_modulus_Pa"].get<double>(), 193e9);
  // Every particle shrank by α ΔT about the supports: the displacement grows linearly with the distance.
  const auto f = io::read_stage_file(dir / "free.vtkhdf");
  EXPECT_EQ(f.stage, "stress");
  ASSERT_TRUE(f.point_data.count("displacement"));
  // Clamped at the bottom: the bottom layer cannot shrink, the block is stressed (of order E α ΔT near the clamp).
  r = test::run_tool("lpbf-stress", (dir / "bed.vtkhdf").string() + " -o " + (dir / "clamped.vtkhdf").string() +
                                        " --report " + (dir / "clamped.json").string() + common);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto clamped = read_json(dir / "clamped.json");
  EXPECT_GT(clamped["max_von_mises_Pa"].get<double>(), 0.3 * scale);
  EXPECT_LT(clamped["mean_von_mises_Pa"].get<double>(), 2.0 * scale);
  // ParaView's reader sees the stress fields.
  vtkNew<vtkHDFReader> reader;
  reader->SetFileName((dir / "clamped.vtkhdf").c_str());
  reader->Update();
  auto* grid = vtkUnstructuredGrid::SafeDownCast(reader->GetOutput());
  ASSERT_NE(grid, nullptr);
  for (const char* name : {"stress", "von_mises", "displacement", "plastic_strain"})
    EXPECT_NE(grid->GetPointData()->GetArray(name), nullptr) << name;
  EXPECT_EQ(grid->GetPointData()->GetArray("stress")->GetNumberOfComponents(), 6);
}

TEST(StressTool, ThePreviousStateCarriesOnAndNothingIsBornTwice) {
  test::TempDir dir;
  test::write_bonded_bed(dir / "bed.vtkhdf");
  test::write_stress_calibration(dir / "cal.json");
  const auto common = " --calibration " + (dir / "cal.json").string() + " --quiet";
  ASSERT_EQ(test::run_tool("lpbf-stress", (dir / "bed.vtkhdf").string() + " -o " + (dir / "a.vtkhdf").string() +
                                              " --report " + (dir / "a.json").string() + common)
                .exit_code,
            0);
  // The same bed again on top of its own state: nothing new, the same equilibrium.
  const auto r = test::run_tool("lpbf-stress", (dir / "bed.vtkhdf").string() + " --previous " + (dir / "a.vtkhdf").string() +
                                                   " -o " + (dir / "b.vtkhdf").string() + " --report " +
                                                   (dir / "b.json").string() + " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto a = read_json(dir / "a.json"), b = read_json(dir / "b.json");
  EXPECT_EQ(b["born_particles"].get<int>(), 0);
  EXPECT_EQ(b["born_springs"].get<int>(), 0);
  EXPECT_NEAR(b["max_von_mises_Pa"].get<double>(), a["max_von_mises_Pa"].get<double>(),
              1e-3 * a["max_von_mises_Pa"].get<double>());
  EXPECT_DOUBLE_EQ(b["calibration"]["spring_factor"].get<double>(), 1.16);  // the previous layer's calibration
}

TEST(StressTool, ReleasedFromThePlateThePartSpringsBack) {
  test::TempDir dir;
  test::write_bonded_bed(dir / "bed.vtkhdf", true);
  test::write_stress_calibration(dir / "cal.json");
  const auto r = test::run_tool("lpbf-stress", (dir / "bed.vtkhdf").string() + " -o " + (dir / "part.vtkhdf").string() +
                                                   " --report " + (dir / "part.json").string() + " --release --calibration " +
                                                   (dir / "cal.json").string() + " --plasticity none --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = read_json(dir / "part.json");
  // The part shrank 100 K × α on a plate that did not: cut free, it bends back. Its size: about α ΔT × the block's
  // 0.3 mm (0.48 µm) is the scale of the free contraction; the distortion is a fraction of it, and not zero.
  const double free_contraction = 15.9e-6 * 100.0 * 0.3e-3;
  EXPECT_GT(j["distortion_after_release_m"].get<double>(), 0.02 * free_contraction);
  EXPECT_LT(j["distortion_after_release_m"].get<double>(), 2.0 * free_contraction);
  // The output is the part alone, off the plate.
  const auto f = io::read_stage_file(dir / "part.vtkhdf");
  for (auto s : f.particles.state) EXPECT_NE(s, State::substrate);
  EXPECT_EQ(j["substrate_particles"].get<int>(), 0);
}

// A particle of the part that only the plate held is loose once the plate is cut away: it is dropped from the
// released part, which springs back as the part without it does. (Before: it stayed in the part body with no
// spring to the part.)
TEST(StressTool, WhatOnlyThePlateHeldIsDroppedAtRelease) {
  test::TempDir dir;
  test::write_stress_calibration(dir / "cal.json");
  auto release = [&](const std::string& name, bool loose) {
    test::write_bonded_bed(dir / (name + ".vtkhdf"), true, loose);
    const auto r = test::run_tool("lpbf-stress", (dir / (name + ".vtkhdf")).string() + " -o " +
                                                     (dir / (name + ".part.vtkhdf")).string() + " --report " +
                                                     (dir / (name + ".json")).string() + " --release --calibration " +
                                                     (dir / "cal.json").string() + " --plasticity none --quiet");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return read_json(dir / (name + ".json"));
  };
  const auto plain = release("plain", false), loose = release("loose", true);
  // The block's own chain ends that hung on the plate (3 here), and the plate-only particle besides.
  EXPECT_EQ(loose["dropped_at_release"].get<int>(), plain["dropped_at_release"].get<int>() + 1);
  const double free_contraction = 15.9e-6 * 100.0 * 0.3e-3;
  for (const auto* j : {&plain, &loose}) {
    EXPECT_GT((*j)["distortion_after_release_m"].get<double>(), 0.02 * free_contraction);
    EXPECT_LT((*j)["distortion_after_release_m"].get<double>(), 2.0 * free_contraction);
  }
  EXPECT_EQ(io::read_stage_file(dir / "loose.part.vtkhdf").particles.size(), loose["part_particles"].get<std::size_t>());
}

// --part: the finished part from this run's state, in the same process, is what a second run on the written state
// gives (--previous OUT --temperature T --release), to the last digit, and its clamped cooling takes the layer's
// factor (the same stiffness on the same supports) instead of factorising again.
TEST(StressTool, ThePartFromTheSameRunIsTheSecondRunsAndReusesTheClampedFactor) {
  test::TempDir dir;
  test::write_bonded_bed(dir / "bed.vtkhdf", true);
  test::write_stress_calibration(dir / "cal.json");
  const auto bed = (dir / "bed.vtkhdf").string(), cal = " --calibration " + (dir / "cal.json").string() + " --quiet";
  auto r = test::run_tool("lpbf-stress", bed + " -o " + (dir / "a.vtkhdf").string() + " --report " +
                                             (dir / "a.json").string() + " --temperature 500K" + cal);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_tool("lpbf-stress", bed + " --previous " + (dir / "a.vtkhdf").string() + " -o " +
                                        (dir / "p.vtkhdf").string() + " --report " + (dir / "p.json").string() +
                                        " --profile " + (dir / "p.csv").string() + " --temperature 293K --release" + cal);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_tool("lpbf-stress", bed + " -o " + (dir / "b.vtkhdf").string() + " --report " +
                                        (dir / "b.json").string() + " --temperature 500K --part " +
                                        (dir / "q.vtkhdf").string() + " --part-report " + (dir / "q.json").string() +
                                        " --part-profile " + (dir / "q.csv").string() + " --part-temperature 293K" + cal);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto a = read_json(dir / "a.json"), b = read_json(dir / "b.json");
  const auto p = read_json(dir / "p.json"), q = read_json(dir / "q.json");
  EXPECT_EQ(b["max_von_mises_Pa"], a["max_von_mises_Pa"]);  // the layer's own answer unchanged
  for (const char* key : {"max_von_mises_Pa", "mean_von_mises_Pa", "distortion_after_release_m", "max_plastic_strain",
                          "part_particles", "dropped_at_release"})
    EXPECT_EQ(q[key], p[key]) << key;
  EXPECT_GT(q["distortion_after_release_m"].get<double>(), 0.0);
  EXPECT_EQ(q["solver"]["factorisations_reused"].get<int>(), 1);
  EXPECT_EQ(q["tool"], "lpbf-stress");
  std::ifstream pc(dir / "p.csv"), qc(dir / "q.csv");
  const std::string ptext((std::istreambuf_iterator<char>(pc)), {}), qtext((std::istreambuf_iterator<char>(qc)), {});
  EXPECT_EQ(qtext, ptext);
  const auto pf = io::read_stage_file(dir / "p.vtkhdf"), qf = io::read_stage_file(dir / "q.vtkhdf");
  EXPECT_EQ(qf.particles.position, pf.particles.position);
  ASSERT_TRUE(qf.point_data.count("von_mises"));
  EXPECT_EQ(qf.point_data.at("von_mises").values, pf.point_data.at("von_mises").values);
  // --part with --release, or its report without it, is refused before anything is written.
  r = test::run_tool("lpbf-stress", bed + " -o " + (dir / "c.vtkhdf").string() + " --release --part " +
                                        (dir / "d.vtkhdf").string() + cal);
  EXPECT_EQ(r.exit_code, 2);
  r = test::run_tool("lpbf-stress", bed + " -o " + (dir / "c.vtkhdf").string() + " --part-report " +
                                        (dir / "d.json").string() + cal);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_FALSE(std::filesystem::exists(dir / "c.vtkhdf"));
  EXPECT_FALSE(std::filesystem::exists(dir / "d.vtkhdf"));
}

TEST(StressTool, BadInputIsRefusedByNameWithoutOutput) {
  test::TempDir dir;
  test::write_bonded_bed(dir / "bed.vtkhdf");
  // A bed without bonds.
  auto f = io::read_stage_file(dir / "bed.vtkhdf");
  f.bonds = {};
  io::write_stage_file(dir / "loose.vtkhdf", f);
  auto r = test::run_tool("lpbf-stress", (dir / "loose.vtkhdf").string() + " -o " + (dir / "out.vtkhdf").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no bonds"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out.vtkhdf"));
  // --previous that is not a stress file.
  r = test::run_tool("lpbf-stress", (dir / "bed.vtkhdf").string() + " --previous " + (dir / "bed.vtkhdf").string() +
                                        " -o " + (dir / "out.vtkhdf").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("bed.vtkhdf"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out.vtkhdf"));
  // A calibration that is not one.
  std::ofstream(dir / "bad.json") << R"({"version": 2, "spring_factor": -1})";
  r = test::run_tool("lpbf-stress", (dir / "bed.vtkhdf").string() + " --calibration " + (dir / "bad.json").string() +
                                        " -o " + (dir / "out.vtkhdf").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.json"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out.vtkhdf"));
  // Options out of range are usage errors.
  r = test::run_tool("lpbf-stress", (dir / "bed.vtkhdf").string() + " -o " + (dir / "out.vtkhdf").string() +
                                        " --tolerance 0.5");
  EXPECT_EQ(r.exit_code, 2);
}
