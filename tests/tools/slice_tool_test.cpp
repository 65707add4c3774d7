// lpbf-slice from the command line: G-code, CLI (ASCII and binary) and the VTKHDF scan file written by the
// tool read back to the stage's vectors; --contours 1 --beam-offset 0mm gives the exact slices as CLI
// polylines; broken meshes exit 1 naming the defect and leave no output, or are repaired with --repair
// saying what changed; empty files are refused; bad options exit 2; the report holds per-layer figures.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "geometry/mesh.hpp"
#include "geometry/slicer.hpp"
#include "geometry/testdata.hpp"
#include "io/cli_format.hpp"
#include "io/gcode.hpp"
#include "stages/slice.hpp"
#include "support/test_support.hpp"

using namespace lpbf;
namespace fs = std::filesystem;
using Vec2 = Eigen::Vector2d;

namespace {

struct Segment {
  Vec2 a, b;
  double power;
};

// Exposed segments of a laser path in order.
std::vector<Segment> exposures(const io::LaserPath& path) {
  std::vector<Segment> s;
  for (const auto& l : path.layers) {
    Vec2 at = l.start;
    for (const auto& m : l.moves) {
      if (m.kind == io::MoveKind::expose) s.push_back({at, m.to, m.power});
      if (m.kind != io::MoveKind::dwell) at = m.to;
    }
  }
  return s;
}

// Exposed segments of CLI geometry: polylines then hatches per layer (lpbf-slice's default order).
std::vector<Segment> exposures(const io::LayerGeometry& g) {
  std::vector<Segment> s;
  for (const auto& l : g.layers) {
    for (const auto& p : l.polylines)
      for (std::size_t i = 1; i < p.points.size(); ++i) s.push_back({p.points[i - 1], p.points[i], 0.0});
    for (const auto& h : l.hatches)
      for (std::size_t i = 0; i + 1 < h.ends.size(); i += 2) s.push_back({h.ends[i], h.ends[i + 1], 0.0});
  }
  return s;
}

std::string q(const fs::path& p) {
  return "'" + p.string() + "'";
}

nlohmann::json read_json(const fs::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

}  // namespace

TEST(SliceTool, gcode_and_cli_read_back_to_the_stage_vectors) {
  if (!testdata::available()) GTEST_SKIP() << "no ../shared/testdata";
  test::TempDir dir;
  const fs::path stl = testdata::file("pyslm/frameGuide.stl");
  const std::string opts =
      " --layer-thickness 1mm --hatch-spacing 0.5mm --contours 2 --contour-spacing 0.2mm --beam-offset 0.05mm"
      " --contour-power 120W --power 200W --speed 1m/s --quiet";
  const auto r =
      test::run_tool("lpbf-slice", q(stl) + " -o " + q(dir / "p.gcode") + " --cli " + q(dir / "p.cli") + opts);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto r2 = test::run_tool(
      "lpbf-slice", q(stl) + " -o " + q(dir / "b.gcode") + " --cli " + q(dir / "b.cli") + " --cli-binary" + opts);
  ASSERT_EQ(r2.exit_code, 0) << r2.err;

  // the same slice in-process
  auto mesh = geometry::read_stl(stl, geometry::StlUnits::mm);
  geometry::place_mesh(mesh, geometry::Placement::origin, Vec2::Zero());
  stages::SliceOptions o;
  o.layer_thickness = 1e-3;
  o.hatch.spacing = 0.5e-3;
  o.contours = {2, 0.05e-3, 0.2e-3};
  o.styles.contour_power = 120;
  o.styles.hatch_power = 200;
  const auto expected = exposures(stages::slice(mesh, o).path);
  ASSERT_GT(expected.size(), 1000u);

  const auto gcode = exposures(io::read_gcode(dir / "p.gcode", {}));
  ASSERT_EQ(gcode.size(), expected.size());
  for (std::size_t i = 0; i < gcode.size(); ++i) {
    ASSERT_LT((gcode[i].a - expected[i].a).norm(), 1e-7) << i;  // G-code coordinates to 1e-4 mm or finer
    ASSERT_LT((gcode[i].b - expected[i].b).norm(), 1e-7) << i;
    ASSERT_EQ(gcode[i].power, expected[i].power) << i;
  }
  for (const char* name : {"p.cli", "b.cli"}) {
    const auto cli = exposures(io::read_cli(dir / name));
    ASSERT_EQ(cli.size(), expected.size()) << name;
    for (std::size_t i = 0; i < cli.size(); ++i) {
      ASSERT_LT((cli[i].a - expected[i].a).norm(), 1e-6) << name << " " << i;  // CLI units: 1 um
      ASSERT_LT((cli[i].b - expected[i].b).norm(), 1e-6) << name << " " << i;
    }
  }
}

TEST(SliceTool, one_contour_without_offset_gives_the_exact_slices_as_cli_polylines) {
  if (!testdata::available()) GTEST_SKIP() << "no ../shared/testdata";
  test::TempDir dir;
  const fs::path stl = testdata::file("cura/cylinder1000.stl");
  const auto r = test::run_tool(
      "lpbf-slice", q(stl) + " -o " + q(dir / "c.gcode") + " --cli " + q(dir / "c.cli") +
                        " --cli-units 0.00001 --layer-thickness 1mm --contours 1 --beam-offset 0mm --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto cli = io::read_cli(dir / "c.cli");
  auto mesh = geometry::read_stl(stl, geometry::StlUnits::mm);
  geometry::place_mesh(mesh, geometry::Placement::origin, Vec2::Zero());
  geometry::Slicer slicer(mesh);
  ASSERT_EQ(cli.layers.size(), 10u);
  for (std::size_t k = 0; k < cli.layers.size(); ++k) {
    const auto polys = geometry::assemble_polygons(slicer.next((k + 0.5) * 1e-3).loops, 0.0);
    ASSERT_EQ(cli.layers[k].polylines.size(), 1u);
    const auto& p = cli.layers[k].polylines[0];
    EXPECT_EQ(p.dir, io::PolylineDir::counter_clockwise);
    ASSERT_EQ(p.points.size(), polys[0].outer.size() + 1);
    // same ring up to the starting vertex
    const auto& ring = polys[0].outer;
    std::size_t start = 0;
    for (std::size_t i = 0; i < ring.size(); ++i)
      if ((ring[i] - p.points[0]).norm() < (ring[start] - p.points[0]).norm()) start = i;
    for (std::size_t i = 0; i < ring.size(); ++i)
      EXPECT_LT((p.points[i] - ring[(start + i) % ring.size()]).norm(), 1e-8);
  }
}

TEST(SliceTool, broken_meshes_exit_1_naming_the_defect_and_leave_no_output) {
  if (!testdata::available()) GTEST_SKIP() << "no ../shared/testdata";
  test::TempDir dir;
  const std::vector<std::pair<std::string, std::string>> cases{
      {"trimesh/shared.STL", "non-manifold: 1 edge"},       {"trimesh/soup.stl", "open: 300 border edges"},
      {"trimesh/teapot.stl", "open: 64 border edges"},      {"trimesh/featuretype.STL", "open: 576 border edges"},
      {"trimesh/multibody.stl", "inconsistently oriented"}, {"trimesh/empty.stl", "empty mesh"},
      {"trimesh/stl_empty_ascii.stl", "empty mesh"},        {"trimesh/stl_empty_bin.stl", "empty mesh"}};
  for (const auto& [name, defect] : cases) {
    const auto r = test::run_tool("lpbf-slice", q(testdata::file(name)) + " -o " + q(dir / "x.gcode"));
    EXPECT_EQ(r.exit_code, 1) << name;
    EXPECT_NE(r.err.find("lpbf-slice: error: "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(defect), std::string::npos) << name << ": " << r.err;
    EXPECT_FALSE(fs::exists(dir / "x.gcode")) << name;
  }
}

TEST(SliceTool, repair_fixes_what_it_can_and_says_what_changed) {
  if (!testdata::available()) GTEST_SKIP() << "no ../shared/testdata";
  test::TempDir dir;
  for (const auto& [name, change] : std::vector<std::pair<std::string, std::string>>{
           {"trimesh/featuretype.STL", "snapped 288 near-duplicate vertices"},
           {"trimesh/angle_block.STL", "snapped"},
           {"trimesh/idler_riser.STL", "snapped"},
           {"trimesh/multibody.stl", "flipped"}}) {
    const auto r = test::run_tool("lpbf-slice", q(testdata::file(name)) + " -o " + q(dir / "x.gcode") +
                                                    " --repair --layer-thickness 0.01mm --report " + q(dir / "r.json"));
    EXPECT_EQ(r.exit_code, 0) << name << ": " << r.err;
    EXPECT_NE(r.err.find("repair: " + change), std::string::npos) << name << ": " << r.err;
    const auto j = read_json(dir / "r.json");
    EXPECT_TRUE(j["repair"]["changed"].get<bool>()) << name;
    EXPECT_NEAR(j["totals"]["sliced_volume_m3"].get<double>() / j["mesh"]["volume_m3"].get<double>(), 1.0, 0.01)
        << name;
  }
  const auto r =
      test::run_tool("lpbf-slice", q(testdata::file("trimesh/teapot.stl")) + " -o " + q(dir / "t.gcode") + " --repair");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("open: 64 border edges"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "t.gcode"));
}

TEST(SliceTool, report_has_per_layer_figures_and_totals) {
  if (!testdata::available()) GTEST_SKIP() << "no ../shared/testdata";
  test::TempDir dir;
  const auto r =
      test::run_tool("lpbf-slice", q(testdata::file("cura/cube.stl")) + " -o - --layer-thickness 0.1mm --report " +
                                       q(dir / "r.json") + " --recoat-time 5s --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find(";LAYER:100 Z:10"), std::string::npos);  // G-code on stdout
  const auto j = read_json(dir / "r.json");
  ASSERT_EQ(j["layers"].size(), 100u);
  for (const auto& l : j["layers"]) {
    EXPECT_NEAR(l["area_m2"].get<double>(), 1e-4, 1e-15);
    EXPECT_EQ(l["contours"].get<int>(), 1);
    EXPECT_GT(l["hatch_length_m"].get<double>(), 0.9);
    EXPECT_GT(l["exposure_time_s"].get<double>(), 0.9);
  }
  EXPECT_NEAR(j["totals"]["sliced_volume_m3"].get<double>(), 1e-6, 1e-15);
  const double build = j["totals"]["estimated_build_time_s"].get<double>();
  EXPECT_NEAR(build, j["totals"]["exposure_time_s"].get<double>() + j["totals"]["jump_time_s"].get<double>() + 500.0,
              1e-6);
}

TEST(SliceTool, scan_file_is_a_vtkhdf_grid_of_line_cells) {
  if (!testdata::available()) GTEST_SKIP() << "no ../shared/testdata";
  test::TempDir dir;
  const auto r = test::run_tool("lpbf-slice", q(testdata::file("cura/cube.stl")) + " -o " + q(dir / "c.gcode") +
                                                  " --scan " + q(dir / "s.vtkhdf") + " --layer-thickness 2mm --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto path = io::read_gcode(dir / "c.gcode", {});
  std::size_t moves = 0;
  for (const auto& l : path.layers)
    for (const auto& m : l.moves) moves += m.kind != io::MoveKind::dwell;
  const hid_t f = H5Fopen((dir / "s.vtkhdf").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  std::int64_t cells = 0;
  const hid_t d = H5Dopen2(f, "/VTKHDF/NumberOfCells", H5P_DEFAULT);
  H5Dread(d, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, &cells);
  H5Dclose(d);
  std::vector<std::uint8_t> types(static_cast<std::size_t>(cells));
  const hid_t t = H5Dopen2(f, "/VTKHDF/Types", H5P_DEFAULT);
  H5Dread(t, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, types.data());
  H5Dclose(t);
  H5Fclose(f);
  EXPECT_EQ(static_cast<std::size_t>(cells), moves);
  for (auto ty : types) EXPECT_EQ(ty, 3);  // VTK_LINE
}

TEST(SliceTool, bad_options_are_usage_errors) {
  if (!testdata::available()) GTEST_SKIP() << "no ../shared/testdata";
  test::TempDir dir;
  const std::string in = q(testdata::file("cura/cube.stl")) + " -o " + q(dir / "x.gcode");
  for (const char* bad : {" --strategy spiral", " --layer-thickness 5W", " --stl-units furlong", " --place corner",
                          " --contours -1", " --rotation 3mm"}) {
    const auto r = test::run_tool("lpbf-slice", in + bad);
    EXPECT_EQ(r.exit_code, 2) << bad << ": " << r.err;
    EXPECT_FALSE(fs::exists(dir / "x.gcode")) << bad;
  }
  const auto r =
      test::run_tool("lpbf-slice", q(testdata::file("cura/cube.stl")) + " -o " + q(testdata::file("cura/cube.stl")));
  EXPECT_EQ(r.exit_code, 2) << r.err;  // never over the input
}

TEST(SliceTool, stripes_and_chessboard_run_and_keep_the_area) {
  if (!testdata::available()) GTEST_SKIP() << "no ../shared/testdata";
  test::TempDir dir;
  for (const char* s : {"stripes --stripe-width 3mm", "chessboard --island-size 2.5mm"}) {
    const auto r =
        test::run_tool("lpbf-slice", q(testdata::file("cura/cube.stl")) + " -o " + q(dir / "x.gcode") +
                                         " --layer-thickness 1mm --contours 0 --stripe-overlap 0 --strategy " + s +
                                         " --report " + q(dir / "r.json") + " --quiet");
    ASSERT_EQ(r.exit_code, 0) << s << ": " << r.err;
    const auto report = read_json(dir / "r.json");  // kept alive: a range-for over a temporary's member dangles
    for (const auto& l : report["layers"])
      EXPECT_NEAR(l["hatch_length_m"].get<double>() * 1e-4 / l["area_m2"].get<double>(), 1.0, 0.02) << s;
  }
}

TEST(SliceTool, stl_units_and_placement_set_the_part_on_the_plate) {
  if (!testdata::available()) GTEST_SKIP() << "no ../shared/testdata";
  test::TempDir dir;
  // unit_cube.STL is 1 x 1 x 1 in its own units
  auto run = [&](const std::string& extra) {
    const auto r =
        test::run_tool("lpbf-slice", q(testdata::file("trimesh/unit_cube.STL")) + " -o " + q(dir / "x.gcode") +
                                         " --report " + q(dir / "r.json") + " --quiet --contours 0 " + extra);
    EXPECT_EQ(r.exit_code, 0) << extra << ": " << r.err;
    return read_json(dir / "r.json");
  };
  auto j = run("--stl-units in --layer-thickness 1mm");
  EXPECT_NEAR(j["mesh"]["volume_m3"].get<double>(), std::pow(0.0254, 3), 1e-12);
  EXPECT_EQ(j["layers"].size(), 25u);  // 25.4 mm / 1 mm, the last mid-height below the top
  j = run("--stl-units mm --layer-thickness 0.1mm --place center --offset 2mm,-3mm");
  const auto& b = j["mesh"]["bounds_m"];
  EXPECT_NEAR(b["min"][0].get<double>() + b["max"][0].get<double>(), 2 * 2e-3, 1e-12);
  EXPECT_NEAR(b["min"][1].get<double>() + b["max"][1].get<double>(), 2 * -3e-3, 1e-12);
  EXPECT_NEAR(b["min"][2].get<double>(), 0.0, 1e-15);
  j = run("--layer-thickness 0.1mm --place origin");
  EXPECT_NEAR(j["mesh"]["bounds_m"]["min"][0].get<double>(), 0.0, 1e-15);
  EXPECT_NEAR(j["mesh"]["bounds_m"]["min"][1].get<double>(), 0.0, 1e-15);
}

TEST(SliceTool, only_one_output_may_go_to_stdout) {
  if (!testdata::available()) GTEST_SKIP() << "no ../shared/testdata";
  const auto r = test::run_tool("lpbf-slice", q(testdata::file("cura/cube.stl")) + " -o - --report -");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("stdout"), std::string::npos) << r.err;
}
