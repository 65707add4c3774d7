// lpbf-slice: a part's STL -> the laser's path layer by layer: laser G-code (-o), Common Layer Interface
// (--cli), a VTKHDF file of the scan vectors for ParaView (--scan) and a JSON report (--report).
// The mesh is checked (empty, open, non-manifold, inconsistently oriented, self-intersecting, inside out)
// and refused with the defect named unless --repair fixes it. docs/tools/lpbf-slice.md.
#include <chrono>
#include <cmath>
#include <iostream>
#include <numbers>
#include <sstream>

#include "cli/tool.hpp"
#include "core/error.hpp"
#include "geometry/mesh.hpp"
#include "io/cli_format.hpp"
#include "io/gcode.hpp"
#include "io/scan_vtkhdf.hpp"
#include "stages/slice.hpp"

namespace {

using lpbf::units::Dimension;
namespace units = lpbf::units;
namespace geometry = lpbf::geometry;

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string fmt(double v, int precision = 6) {
  std::ostringstream s;
  s.precision(precision);
  s << v;
  return s.str();
}

}  // namespace

int main(int argc, char** argv) {
  lpbf::cli::Tool tool("slice",
                       "Slice a part's STL into layers and write the laser path: G-code, CLI, VTKHDF scan vectors");
  auto& app = tool.app();

  std::string input, output, cli_path, scan_path;
  std::string stl_units = "mm", place = "origin", strategy = "meander";
  bool cli_binary = false, repair = false, contours_after = false, no_self_check = false, scan_no_jumps = false;
  double cli_units_mm = 0.001;
  double snap_tolerance = 1e-9;
  std::vector<double> offset{0.0, 0.0};
  lpbf::stages::SliceOptions o;
  o.layer_thickness = 40e-6;
  o.contours.passes = 1;
  o.contours.beam_offset = 0.0;
  o.contours.spacing = 0.1e-3;
  double power = 200.0, speed = 1.0;

  app.add_option("PART", input, "Part mesh (STL, ASCII or binary; several bodies allowed)")->required();
  app.add_option("-o,--output", output, "Laser G-code to write ('-' for stdout)")->required();
  app.add_option("--cli", cli_path, "Also write the layers as a Common Layer Interface file");
  app.add_flag("--cli-binary", cli_binary, "Write the CLI file in binary form (default ASCII)");
  app.add_option("--cli-units", cli_units_mm, "CLI $$UNITS: length of one CLI unit in mm")->capture_default_str();
  app.add_option("--scan", scan_path, "Also write the scan vectors as a VTKHDF UnstructuredGrid (LINE cells)");
  app.add_flag("--scan-no-jumps", scan_no_jumps, "Leave jumps out of the --scan file");
  app.add_option("--stl-units", stl_units, "Length unit of the STL coordinates: mm, m, um or in")
      ->capture_default_str();
  app.add_flag("--repair", repair,
               "Repair the mesh: snap near-duplicate vertices, drop degenerate/duplicate faces, orient outward");
  lpbf::cli::add_quantity(app, "--snap-tolerance", snap_tolerance, units::length,
                          "Vertices closer than this are merged by --repair");
  app.add_flag("--no-self-intersection-check", no_self_check,
               "Skip the (costly on huge meshes) self-intersection check");
  app.add_option("--place", place, "Placement on the plate: origin (min corner at 0,0), center, keep")
      ->capture_default_str();
  lpbf::cli::add_quantity_list(app, "--offset", offset, units::length, 2, "x,y shift after placement");
  lpbf::cli::add_quantity(app, "--layer-thickness", o.layer_thickness, units::length, "Layer thickness")
      ->check(lpbf::cli::ranges::layer_thickness());
  lpbf::cli::add_quantity(app, "--simplify", o.simplify_tolerance, units::length,
                          "Douglas-Peucker tolerance on the slice contours (0: exact slices)");
  app.add_option("--strategy", strategy, "Scan strategy: meander, stripes or chessboard")->capture_default_str();
  lpbf::cli::add_quantity(app, "--hatch-spacing", o.hatch.spacing, units::length, "Distance between hatch lines");
  lpbf::cli::add_quantity(app, "--hatch-angle", o.hatch.angle, units::angle, "Hatch direction of layer 1");
  lpbf::cli::add_quantity(app, "--rotation", o.hatch.rotation, units::angle, "Hatch rotation per layer");
  lpbf::cli::add_quantity(app, "--stripe-width", o.hatch.stripe_width, units::length, "Stripe width (stripes)");
  lpbf::cli::add_quantity(app, "--stripe-overlap", o.hatch.stripe_overlap, units::length,
                          "Overlap of neighbouring stripes");
  lpbf::cli::add_quantity(app, "--island-size", o.hatch.island_size, units::length, "Island side (chessboard)");
  lpbf::cli::add_quantity(app, "--island-overlap", o.hatch.island_overlap, units::length,
                          "Overlap of neighbouring islands along the hatches");
  lpbf::cli::add_quantity(app, "--island-shift", o.hatch.island_shift, units::length,
                          "Shift of the island grid per layer (x and y)");
  lpbf::cli::add_quantity(app, "--min-hatch-length", o.hatch.min_length, units::length,
                          "Hatch vectors shorter than this are dropped");
  app.add_option("--contours", o.contours.passes, "Contour passes per layer (0: none)")->capture_default_str();
  lpbf::cli::add_quantity(app, "--contour-spacing", o.contours.spacing, units::length,
                          "Distance between contour passes, and from the last pass to the hatches");
  lpbf::cli::add_quantity(app, "--beam-offset", o.contours.beam_offset, units::length,
                          "Beam compensation: the first contour pass is the slice offset inward by this");
  app.add_flag("--contours-after-hatch", contours_after, "Expose the contours after the hatches");
  lpbf::cli::add_quantity(app, "--power", power, units::power, "Laser power (contours and hatches)")
      ->check(lpbf::cli::ranges::laser_power());
  lpbf::cli::add_quantity(app, "--speed", speed, units::speed, "Scan speed (contours and hatches)")
      ->check(lpbf::cli::ranges::scan_speed());
  auto* cpower = lpbf::cli::add_quantity(app, "--contour-power", o.styles.contour_power, units::power,
                                         "Contour laser power (default --power)")
                     ->check(lpbf::cli::ranges::laser_power());
  auto* cspeed = lpbf::cli::add_quantity(app, "--contour-speed", o.styles.contour_speed, units::speed,
                                         "Contour scan speed (default --speed)")
                     ->check(lpbf::cli::ranges::scan_speed());
  auto* hpower = lpbf::cli::add_quantity(app, "--hatch-power", o.styles.hatch_power, units::power,
                                         "Hatch laser power (default --power)")
                     ->check(lpbf::cli::ranges::laser_power());
  auto* hspeed = lpbf::cli::add_quantity(app, "--hatch-speed", o.styles.hatch_speed, units::speed,
                                         "Hatch scan speed (default --speed)")
                     ->check(lpbf::cli::ranges::scan_speed());
  lpbf::cli::add_quantity(app, "--jump-speed", o.styles.jump_speed, units::speed, "Jump (G0) speed");
  o.recoat_time = 10.0;
  lpbf::cli::add_quantity(app, "--recoat-time", o.recoat_time, units::duration,
                          "Time per layer for recoating, in the build-time estimate");

  return tool.run(argc, argv, [&](lpbf::cli::Tool& t) {
    // options
    const auto units = geometry::parse_stl_units(stl_units);
    const auto placement = geometry::parse_placement(place);
    o.hatch.strategy = geometry::parse_strategy(strategy);
    o.contours_after_hatch = contours_after;
    // --power/--speed set both build styles; --contour-*/--hatch-* override them
    if (cpower->empty()) o.styles.contour_power = power;
    if (hpower->empty()) o.styles.hatch_power = power;
    if (cspeed->empty()) o.styles.contour_speed = speed;
    if (hspeed->empty()) o.styles.hatch_speed = speed;
    if (o.contours.passes < 0)
      throw lpbf::UsageError("--contours must be >= 0 (" + std::to_string(o.contours.passes) + ")");
    if (o.contours.beam_offset < 0) throw lpbf::UsageError("--beam-offset must be >= 0");
    if (!(cli_units_mm > 0)) throw lpbf::UsageError("--cli-units must be positive");
    std::vector<std::filesystem::path> outputs{output};
    if (!cli_path.empty()) outputs.push_back(cli_path);
    if (!scan_path.empty()) outputs.push_back(scan_path);
    t.check_outputs({input}, outputs);
    {
      const auto* report_opt = app.get_option("--report");
      const int to_stdout =
          (output == "-") + (cli_path == "-") + (report_opt->count() > 0 && report_opt->as<std::string>() == "-");
      if (to_stdout > 1) throw lpbf::UsageError("only one of -o, --cli and --report can write to stdout ('-')");
      if (scan_path == "-") throw lpbf::UsageError("--scan needs a file (HDF5 cannot stream to stdout)");
    }

    // mesh
    double t0 = now();
    geometry::StlInfo info;
    auto mesh = geometry::read_stl(input, units, &info);
    auto& report = t.report();
    report["input"] = {{"file", input},
                       {"format", info.binary ? "binary STL" : "ASCII STL"},
                       {"triangles", info.triangles},
                       {"solids", info.solids},
                       {"units", stl_units}};
    const double t_read = now() - t0;
    t0 = now();
    geometry::CheckOptions check;
    check.self_intersection = !no_self_check;
    auto defects = geometry::check_mesh(mesh, check);
    if (mesh.empty()) throw lpbf::Error(input + ": empty mesh (no triangles)");
    if (!defects.ok() && repair) {
      const auto r = geometry::repair_mesh(mesh, {snap_tolerance});
      t.info("repair: " + r.describe());
      report["repair"] = {{"changed", r.changed()},
                          {"summary", r.describe()},
                          {"snapped_vertices", r.snapped_vertices},
                          {"removed_degenerate_faces", r.removed_degenerate},
                          {"removed_duplicate_faces", r.removed_duplicates},
                          {"flipped_faces", r.flipped_faces},
                          {"border_edges_before", r.border_edges_before},
                          {"border_edges_after", r.border_edges_after}};
      const std::string before = defects.describe();
      defects = geometry::check_mesh(mesh, check);
      if (!defects.ok())
        throw lpbf::Error(input + ": " + defects.describe() + " (after --repair: " + r.describe() + "; was: " + before +
                          ")");
    }
    if (!defects.ok()) throw lpbf::Error(input + ": " + defects.describe() + " (try --repair)");
    const double t_check = now() - t0;
    geometry::place_mesh(mesh, placement, geometry::Vec2(offset[0], offset[1]));
    const auto box = geometry::bounds(mesh);
    report["mesh"] = {
        {"faces", mesh.faces.size()},
        {"vertices", mesh.vertices.size()},
        {"components", defects.components},
        {"volume_m3", defects.volume},
        {"self_intersection_checked", defects.self_intersection_checked},
        {"bounds_m", {{"min", {box.lo.x(), box.lo.y(), box.lo.z()}}, {"max", {box.hi.x(), box.hi.y(), box.hi.z()}}}}};

    // slice and hatch
    // progress only for runs long enough to need it (big meshes or many layers)
    const bool long_run = mesh.faces.size() > 200000 || (box.hi.z() - box.lo.z()) / o.layer_thickness > 2000;
    lpbf::cli::Progress progress("slicing and hatching", 1.0, t.quiet() || !long_run);
    o.progress = [&](std::size_t done, std::size_t total) {
      progress.update(static_cast<double>(done) / static_cast<double>(total));
    };
    const auto result = lpbf::stages::slice(mesh, o);
    progress.finish();

    // outputs
    t0 = now();
    std::ostringstream header;
    header << "lpbf-slice " << input << ": " << result.layers.size() << " layers of " << fmt(o.layer_thickness * 1e3)
           << " mm, strategy " << strategy << ", hatch spacing " << fmt(o.hatch.spacing * 1e3) << " mm, rotation "
           << fmt(o.hatch.rotation * 180 / std::numbers::pi) << " deg, " << o.contours.passes
           << " contour pass(es), beam offset " << fmt(o.contours.beam_offset * 1e3) << " mm; contour "
           << fmt(o.styles.contour_power) << " W " << fmt(o.styles.contour_speed * 1e3) << " mm/s, hatch "
           << fmt(o.styles.hatch_power) << " W " << fmt(o.styles.hatch_speed * 1e3) << " mm/s, jump "
           << fmt(o.styles.jump_speed * 1e3) << " mm/s";
    lpbf::io::write_gcode(output, result.path, header.str());
    if (!cli_path.empty()) lpbf::io::write_cli(cli_path, result.geometry, {cli_binary, cli_units_mm});
    if (!scan_path.empty()) lpbf::io::write_scan_vtkhdf(scan_path, result.path, {!scan_no_jumps});

    const double t_write = now() - t0;

    // report
    nlohmann::json layers = nlohmann::json::array();
    double hatch_total = 0, contour_total = 0, jump_total = 0;
    for (const auto& l : result.layers) {
      layers.push_back({{"index", l.index},
                        {"z_m", l.z},
                        {"slice_z_m", l.slice_z},
                        {"area_m2", l.area},
                        {"polygons", l.polygons},
                        {"contours", l.contours},
                        {"contour_rings", l.contour_rings},
                        {"contour_length_m", l.contour_length},
                        {"hatched_area_m2", l.hatched_area},
                        {"hatch_length_m", l.hatch_length},
                        {"hatch_vectors", l.hatch_vectors},
                        {"jump_length_m", l.jump_length},
                        {"exposure_time_s", l.exposure_time},
                        {"jump_time_s", l.jump_time}});
      hatch_total += l.hatch_length;
      contour_total += l.contour_length;
      jump_total += l.jump_length;
    }
    report["layers"] = layers;
    report["totals"] = {{"layers", result.layers.size()},
                        {"layer_thickness_m", o.layer_thickness},
                        {"sliced_volume_m3", result.sliced_volume},
                        {"mesh_volume_m3", defects.volume},
                        {"hatch_length_m", hatch_total},
                        {"contour_length_m", contour_total},
                        {"jump_length_m", jump_total},
                        {"exposure_time_s", result.exposure_time},
                        {"jump_time_s", result.jump_time},
                        {"recoat_time_per_layer_s", o.recoat_time},
                        {"estimated_build_time_s", result.build_time}};
    report["timing_s"] = {{"read", t_read},
                          {"check_and_repair", t_check},
                          {"slicing", result.slicing_seconds},
                          {"hatching", result.hatching_seconds},
                          {"writing", t_write}};
    t.info(std::to_string(result.layers.size()) + " layers, volume " + fmt(result.sliced_volume * 1e9) +
           " mm^3 (mesh " + fmt(defects.volume * 1e9) + "), hatch " + fmt(hatch_total, 4) +
           " m, estimated build time " + fmt(result.build_time / 3600.0, 4) + " h");
  });
}
