// Determinism (issue 14): the same inputs and seed give bit-identical outputs, stage by stage, on one thread (the
// tools have no threads of their own; OPENBLAS_NUM_THREADS=1 is set for CHOLMOD's BLAS). A small print's chain --
// slice, deposit (geometric, then DEM on top), scrape, scan, cool, stress, extract -- runs twice under the same file
// names; every stage file's content (particles, bonds, springs, extra arrays, observables, layer, box, the tool's
// effective parameters) must agree bit for bit; only the provenance's creation time may differ. A different seed
// must change the deposited bed (so the comparison can fail).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "io/stage_file.hpp"
#include "support/stage_differences.hpp"
#include "support/test_support.hpp"

using namespace lpbf;
namespace fs = std::filesystem;

namespace {

const char* stage_files[] = {"L1.dep.vtkhdf", "L1.scr.vtkhdf", "L1.scan.vtkhdf", "L1.cool.vtkhdf",
                             "L1.stress.vtkhdf", "L2.dem.vtkhdf", "part.vtkhdf"};

// An ASCII STL of a box sx x sy x sz (mm) with its corner at the origin: 12 facets, outward normals.
void write_box_stl(const std::string& path, double sx, double sy, double sz) {
  std::ofstream out(path);
  out << "solid box\n";
  auto facet = [&](const double (&a)[3], const double (&b)[3], const double (&c)[3]) {
    out << " facet normal 0 0 0\n  outer loop\n";
    for (const auto* v : {a, b, c}) out << "   vertex " << v[0] << " " << v[1] << " " << v[2] << "\n";
    out << "  endloop\n endfacet\n";
  };
  double v[8][3];
  for (int i = 0; i < 8; ++i) {
    v[i][0] = (i & 1) ? sx : 0.0;
    v[i][1] = (i & 2) ? sy : 0.0;
    v[i][2] = (i & 4) ? sz : 0.0;
  }
  // Faces as corner quadruples, counter-clockwise seen from outside.
  const int faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : faces) {
    facet(v[f[0]], v[f[1]], v[f[2]]);
    facet(v[f[0]], v[f[2]], v[f[3]]);
  }
  out << "endsolid box\n";
}

// The chain in `dir`, with the deposits' seed; returns false (with the failing step printed) on an error.
bool run_chain(const fs::path& dir, int seed) {
  const std::string d = dir.string() + "/";
  const std::string stl = d + "box.stl";
  write_box_stl(stl, 0.2, 0.2, 0.1);
  const std::string steps[][2] = {
      {"lpbf-slice", stl + " -o " + d + "part.gcode --layer-thickness 50um --place center --offset 0.15mm,0.15mm " +
                         "--hatch-spacing 60um --power 60W --speed 1m/s"},
      {"lpbf-deposit", "-o " + d + "L1.dep.vtkhdf --extent 0.3mm,0.3mm --layer-thickness 50um --seed " +
                           std::to_string(seed) + " --substrate-thickness 40um"},
      {"lpbf-scrape", d + "L1.dep.vtkhdf -o " + d + "L1.scr.vtkhdf"},
      {"lpbf-scan", d + "L1.scr.vtkhdf --gcode " + d + "part.gcode --layer 1 --spot-diameter 60um -o " + d +
                        "L1.scan.vtkhdf --bc=-z=fixed:303K"},
      {"lpbf-cool", d + "L1.scan.vtkhdf -o " + d + "L1.cool.vtkhdf --target 473K --bc=-z=fixed:303K"},
      {"lpbf-stress", d + "L1.cool.vtkhdf -o " + d + "L1.stress.vtkhdf"},
      {"lpbf-deposit", d + "L1.cool.vtkhdf -o " + d + "L2.dem.vtkhdf --layer-thickness 50um --method dem --seed " +
                           std::to_string(seed)},
      {"lpbf-extract", d + "L1.cool.vtkhdf -o " + d + "part.vtkhdf"},
  };
  for (const auto& [tool, args] : steps) {
    const auto r = test::run_tool(tool, args + " -q");
    if (r.exit_code != 0) {
      std::printf("%s %s: exit %d: %s\n", tool.c_str(), args.c_str(), r.exit_code, r.err.c_str());
      return false;
    }
  }
  return true;
}

}  // namespace

TEST(Determinism, the_same_inputs_and_seed_give_bit_identical_stage_files_at_every_stage) {
  ::setenv("OPENBLAS_NUM_THREADS", "1", 1);
  test::TempDir dir;
  const fs::path work = dir / "run";
  fs::create_directories(work);
  ASSERT_TRUE(run_chain(work, 7));
  fs::rename(work, dir / "first");
  fs::create_directories(work);
  ASSERT_TRUE(run_chain(work, 7));
  for (const char* name : stage_files) {
    const auto a = io::read_stage_file(dir / "first" / name);
    const auto b = io::read_stage_file(work / name);
    EXPECT_GT(a.particles.size(), 0u) << name;
    EXPECT_EQ(test::differences(a, b), "") << name;
  }
  // The G-code text too.
  std::ifstream ga(dir / "first" / "part.gcode"), gb(work / "part.gcode");
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(ga), {}), std::string(std::istreambuf_iterator<char>(gb), {}));
  // Another seed gives another bed: the comparison sees a difference when there is one.
  fs::remove_all(work);
  fs::create_directories(work);
  ASSERT_TRUE(run_chain(work, 8));
  EXPECT_NE(test::differences(io::read_stage_file(dir / "first" / "L1.dep.vtkhdf"),
                              io::read_stage_file(work / "L1.dep.vtkhdf")),
            "");
}
