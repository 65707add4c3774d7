// lpbf-scan: the laser scans one layer of a G-code (or CLI) path over a scraped (or cooled) bed — Gusarov volumetric
// source, conduction through the particle network, latent heat, consolidation (docs/tools/lpbf-scan.md). Interrupted
// (SIGINT, SIGTERM), it saves the loop's state in OUTPUT.checkpoint and exits 128 + signal; --resume continues.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>

#include "cli/checkpoint.hpp"
#include "cli/fidelity.hpp"
#include "cli/thermal_options.hpp"
#include "cli/tool.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/units.hpp"
#include "io/cli_format.hpp"
#include "io/gcode.hpp"
#include "io/stage_file.hpp"
#include "physics/beam.hpp"
#include "physics/material.hpp"
#include "render/surface_png.hpp"
#include "stages/scan.hpp"

namespace fs = std::filesystem;
using namespace lpbf;

namespace {

// OUT.vtkhdf -> OUT.0003.vtkhdf
fs::path snapshot_path(const fs::path& out, std::size_t index) {
  char buf[16];
  std::snprintf(buf, sizeof buf, ".%04zu", index);
  fs::path p = out;
  p.replace_extension();
  return fs::path(p.string() + buf + out.extension().string());
}

// The layer's laser path: G-code as written, or a CLI file's contours then hatches at one power and speed.
io::LaserPath read_laser_path(const std::string& gcode_path, const std::string& cli_path, double jump_speed,
                              const std::string& dwell_p, double power, double speed) {
  if (!cli_path.empty()) {
    io::BuildStyles styles;
    styles.contour_power = styles.hatch_power = power;
    styles.contour_speed = styles.hatch_speed = speed;
    styles.jump_speed = jump_speed;
    return io::to_laser_path(io::read_cli(cli_path), styles);
  }
  io::GcodeReadOptions gopt;
  gopt.jump_speed = jump_speed;
  gopt.dwell_p = dwell_p == "s" ? io::GcodeReadOptions::DwellP::seconds : io::GcodeReadOptions::DwellP::milliseconds;
  gopt.source_name = gcode_path == "-" ? "<stdin>" : gcode_path;
  return io::read_gcode(gcode_path, gopt);
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("scan",
                 "Scan one layer of a laser path over a scraped bed: Gusarov volumetric source, conduction through the "
                 "particle network, latent heat, consolidation");
  auto& app = tool.app();
  std::string bed_path, gcode_path, out_path, png_path;
  int layer = 0;
  double power = 0, speed = 0, spot_diameter = 60e-6, extinction = 0, reflectivity = -1, absorptivity = -1;
  double powder_absorptivity = -1, min_track_length = 0;
  std::string spot_definition = "1/e2", melt_surface = "collapsed", melt_reflection = "lost";
  double time_step = 0, snapshot_every = 0, observe_every = 0, cool_time = 0, jump_speed = 5.0;
  double safety = 0.9, active_margin = 0, active_threshold = 1.0, active_depth = 0;
  int active_far_steps = 1, active_far_tiers = 1, active_rebuild_steps = 10;
  std::string source = "gusarov", scheme = "explicit";
  bool active = false, resume = false;
  app.add_option("bed", bed_path, "Scraped (or cooled) bed, .vtkhdf")->required()->type_name("BED");
  std::string cli_path;
  auto* gcode_option = app.add_option("--gcode", gcode_path, "Laser path, G-code ('-': stdin)")->type_name("FILE");
  app.add_option("--cli", cli_path,
                 "Laser path, a Common Layer Interface file (ASCII or binary; '-': stdin): its contours, then its "
                 "hatches, at --power and --speed (both required: CLI holds geometry only)")
      ->type_name("FILE")
      ->excludes(gcode_option);
  app.add_option("-o,--output", out_path, "Scanned bed, .vtkhdf")->required()->type_name("FILE");
  app.add_option("--layer", layer, "Layer of the path to scan (default: the bed's layer index)");
  cli::add_quantity(app, "--power", power, units::power, "Override the exposure power (default: the G-code's S)")
      ->check(cli::ranges::laser_power());
  cli::add_quantity(app, "--speed", speed, units::speed, "Override the exposure speed (default: the G-code's F)")
      ->check(cli::ranges::scan_speed());
  cli::add_quantity(app, "--jump-speed", jump_speed, units::speed, "Speed of G0 jumps");
  std::string dwell_p = "ms";
  app.add_option("--dwell-p", dwell_p,
                 "What the G-code's G4 P counts: ms (Marlin and what lpbf-slice writes) | s (RS274/NGC, LinuxCNC)")
      ->check(CLI::IsMember({"ms", "s"}))
      ->capture_default_str();
  cli::add_quantity(app, "--spot-diameter", spot_diameter, units::length,
                    "Laser spot diameter, read by --spot-definition")
      ->check(cli::ranges::spot_diameter());
  app.add_option("--spot-definition", spot_definition,
                 "What --spot-diameter measures: 1/e2 | d4sigma (both 2w of a Gaussian) | fwhm | support (Gusarov's "
                 "2R); either source then has the beam's second moment")
      ->check(CLI::IsMember({"1/e2", "d4sigma", "fwhm", "support"}))
      ->capture_default_str();
  app.add_option("--source", source, "Heat source: gusarov | surface-gaussian")
      ->check(CLI::IsMember({"gusarov", "surface-gaussian"}))
      ->capture_default_str();
  app.add_option("--scheme", scheme, "Time integration: explicit | implicit")
      ->check(CLI::IsMember({"explicit", "implicit"}))
      ->capture_default_str();
  cli::add_quantity(app, "--time-step", time_step, units::duration,
                    "Time step (default: automatic; explicit steps above the stability bound are refused)");
  cli::add_quantity(app, "--extinction-coefficient", extinction, units::inverse_length,
                    "Gusarov extinction coefficient beta (default: 1.5(1-eps)/(eps d32) from the bed)");
  // Fractions of the incident power; a reflectivity of 1 reflects everything (Gusarov's solution divides by 1 - rho).
  const auto fraction = [](const std::string& what) {
    return cli::plausible(units::dimensionless, 0.0, 1.0, what, "0 to 1");
  };
  app.add_option("--reflectivity", reflectivity, "Particle surface reflectivity rho (default: the material's)")
      ->check(cli::plausible(units::dimensionless, 0.0, std::nextafter(1.0, 0.0), "particle surface reflectivity",
                             "0 to below 1"));
  app.add_option("--absorptivity", absorptivity,
                 "Absorptivity of dense solid and melt, where the beam meets no powder (default: the material's "
                 "calibrated model.absorptivity, else its optical.absorptivity)")
      ->check(fraction("absorptivity"));
  app.add_option("--powder-absorptivity", powder_absorptivity,
                 "Surface-Gaussian absorptivity on powder (default: Gusarov q(0) of the layer)")
      ->check(fraction("powder absorptivity"));
  app.add_option("--melt-surface", melt_surface,
                 "Where the beam meets molten powder: in-place (the molten particle) | collapsed (the dense surface "
                 "under the layer, where the melt flows)")
      ->check(CLI::IsMember({"in-place", "collapsed"}))
      ->capture_default_str();
  app.add_option("--melt-reflection", melt_reflection,
                 "What the melt reflects under a powder layer: captured (the powder walls around the pool catch "
                 "their view factor's share and absorb q(0) of it; about 3x the scan's cost on powder) | lost (it leaves the "
                 "bed)")
      ->check(CLI::IsMember({"captured", "lost"}))
      ->capture_default_str();
  cli::add_quantity(app, "--min-track-length", min_track_length, units::length,
                    "Exposures at least this long are measured as tracks (default: 2R)");
  app.add_option("--safety", safety, "Fraction of the explicit stability bound")->capture_default_str();
  cli::ThermalOptions thermal_options;
  thermal_options.declare(app);
  app.add_flag("--active-region", active, "Integrate only particles near the laser and those still hot");
  cli::add_quantity(app, "--active-margin", active_margin, units::length,
                    "Active window beyond the beam radius (default 2R + 3 d50)");
  cli::add_quantity(app, "--active-threshold", active_threshold, units::temperature,
                    "A particle stays active while |T - T0| exceeds this");
  cli::add_quantity(app, "--active-depth", active_depth, units::length,
                    "The beam's window reaches this far below the layer's bottom (deeper particles join once hot; "
                    "default: the whole depth)")
      ->check(cli::plausible(units::length, 0.0, std::numeric_limits<double>::infinity(), "active-region depth",
                             "0 or more"));
  app.add_option("--active-far-steps", active_far_steps,
                 "Multirate far field: active particles without a source whose own explicit bound is at least N "
                 "steps are integrated together, before their pending time passes that bound (their links to the "
                 "beam's particles still every step); 1: every active particle every step (explicit scheme only)")
      ->check(CLI::Range(1, 1000));
  app.add_option("--active-far-tiers", active_far_tiers,
                 "Far tiers of the multirate far field: tier t holds the far particles whose own bound is at least "
                 "N^t steps (N: --active-far-steps), each tier integrated before its pending time passes its bound")
      ->check(CLI::Range(1, 8));
  app.add_option("--active-rebuild-steps", active_rebuild_steps,
                 "The active region is rebuilt at least every N steps (a particle that became hot at its edge joins "
                 "then; the beam's moves and switches rebuild it too)")
      ->check(CLI::Range(1, 100000));
  cli::add_quantity(app, "--cool-time", cool_time, units::duration, "Time integrated after the path ends");
  cli::add_resume_flag(app, resume, "between two time steps");
  cli::add_quantity(app, "--observe-every", observe_every, units::duration,
                    "Interval of the observables (default: 1/400 of the run)");
  cli::add_quantity(app, "--snapshot-every", snapshot_every, units::duration,
                    "Write OUT.NNNN.vtkhdf snapshots and OUT.vtkhdf.series (ParaView time series)");
  app.add_option("--png", png_path, "Top-view surface temperature map with colour bar at the end")->type_name("FILE");
  // The presets' figures: docs/validation/tradeoff.md (`make -f Makefile.workflow tradeoff` re-measures them and
  // fails when they move). The particle resolution, the largest lever, is lpbf-deposit's substrate spacing.
  cli::Fidelity fidelity({
      {"fast",
       {{"--active-region", "true"}, {"--active-margin", "10um"}, {"--active-threshold", "300K"},
        {"--explicit-bound", "local"}},
       "0.14x the reference's time on two measured tracks at the same resolution (the reference's table bound pays "
       "for the recoil conductivity factor at every step); Tmax and width within 0.03 %, depth 0.12 %, length "
       "1.3 % (the local bound alone: the default print's scans 1.7x faster)"},
      {"balanced",
       {{"--active-region", "true"}, {"--active-margin", "30um"}, {"--active-threshold", "100K"}},
       "0.55-0.58x the reference's time; Tmax, width, depth, length unchanged to 4 digits"},
      {"reference",
       {{"--active-region", "false"}, {"--scheme", "explicit"}, {"--explicit-bound", "table"}, {"--latent", "enthalpy"},
        {"--source", "gusarov"}, {"--evaporation", "on"}, {"--radiation", "on"}},
       "the atlas' reference model: every particle integrated (cost 1x)"},
  });
  fidelity.declare(app);

  return tool.run(argc, argv, [&](cli::Tool& t) {
    const std::string preset = fidelity.apply(t.app());
    if (safety <= 0 || safety > 1) throw UsageError("--safety must be in (0, 1]");
    if (gcode_path.empty() == cli_path.empty()) throw UsageError("give the laser path: --gcode FILE or --cli FILE");
    if (!cli_path.empty() && (t.app().count("--power") == 0 || t.app().count("--speed") == 0))
      throw UsageError("--cli " + cli_path + ": give --power and --speed (a CLI file holds the geometry only)");
    const std::string path_file = cli_path.empty() ? gcode_path : cli_path;
    std::vector<fs::path> inputs{bed_path};
    if (path_file != "-") inputs.push_back(path_file);
    std::vector<fs::path> outputs{out_path};
    if (!png_path.empty()) outputs.push_back(png_path);
    t.check_outputs(inputs, outputs);
    if (resume && path_file == "-") throw UsageError("--resume needs the laser path in a file, not on stdin");
    if (resume && snapshot_every > 0) throw UsageError("--resume does not continue a run with --snapshot-every");
    stages::ScanOptions o;
    thermal_options.apply(o);
    o.layer = layer;
    if (power > 0) o.power = power;
    if (speed > 0) o.speed = speed;
    o.source = source == "gusarov" ? stages::SourceModel::gusarov : stages::SourceModel::surface_gaussian;
    o.scheme = scheme == "explicit" ? thermal::Scheme::explicit_euler : thermal::Scheme::implicit_euler;
    const auto definition = *physics::parse_spot_definition(spot_definition);
    const double w = physics::gaussian_radius(spot_diameter, definition);
    o.spot_radius = o.source == stages::SourceModel::gusarov
                        ? (definition == physics::SpotDefinition::support ? 0.5 * spot_diameter
                                                                           : physics::gusarov_radius_from_gaussian(w))
                        : w;
    o.min_track_length = min_track_length;
    o.collapse_melt = melt_surface == "collapsed";
    o.capture_reflection = melt_reflection == "captured";
    if (powder_absorptivity >= 0) o.powder_absorptivity = powder_absorptivity;
    if (extinction > 0) o.extinction = extinction;
    if (reflectivity >= 0) o.reflectivity = reflectivity;
    if (absorptivity >= 0) o.absorptivity = absorptivity;
    o.time_step = time_step;
    o.safety = safety;
    o.cool_time = cool_time;
    o.active_region = active;
    o.active_margin = active_margin;
    o.active_threshold = active_threshold;
    o.active_depth = active_depth;
    o.active_far_steps = active_far_steps;
    o.active_far_tiers = active_far_tiers;
    o.active_rebuild_steps = active_rebuild_steps;
    o.observe_every = observe_every;
    o.snapshot_every = snapshot_every;

    const io::StageFile bed = io::read_stage_file(bed_path);
    if (!stages::scannable(bed))
      throw Error(bed_path + " was written by stage '" + bed.stage +
                  "'; lpbf-scan needs a scraped or cooled bed, or a bare plate (run lpbf-scrape first)");
    const io::LaserPath path = read_laser_path(gcode_path, cli_path, jump_speed, dwell_p, power, speed);
    const auto material = thermal_options.find_material(bed);
    const auto sm = thermal_options.scan_material(material);

    // Snapshots: written as the run goes, removed again if it fails.
    std::vector<std::pair<fs::path, double>> snapshots;
    const auto provenance = t.provenance(inputs);
    const std::string config = t.effective_config();
    struct Cleanup {
      std::vector<std::pair<fs::path, double>>* s;
      bool done = false;
      ~Cleanup() {
        if (done) return;
        std::error_code ec;
        for (auto& [p, time] : *s) fs::remove(p, ec);
      }
    } cleanup{&snapshots};
    if (snapshot_every > 0) {
      o.on_snapshot = [&](const stages::Snapshot& s) {
        io::StageFile f = *s.bed;
        f.provenance = provenance;
        f.parameters = config;
        f.material = material.name;
        const fs::path p = snapshot_path(out_path, s.index);
        io::write_stage_file(p, f);
        snapshots.emplace_back(p, s.time);
      };
    }
    // Checkpoint and resume between two time steps (docs/HARDENING.md): the same command on the same inputs only;
    // not with a path from stdin (no checksum to check it by) or snapshots (written as the run goes).
    cli::Resumable resumable(t, out_path, inputs, resume, "the scan");
    if (path_file != "-" && snapshot_every <= 0) o.checkpoint = resumable.checkpointing();
    cli::Progress progress("scan", 1.0, t.quiet());
    o.progress = [&](double done, double total) { progress.update(total > 0 ? done / total : 1.0); };

    auto res = resumable.run([&] { return stages::scan(bed, path, sm, o); });
    progress.finish();

    res.bed.provenance = provenance;
    res.bed.parameters = config;
    res.bed.material = material.name;
    io::write_stage_file(out_path, res.bed);
    resumable.completed();
    if (!snapshots.empty()) {
      nlohmann::json series;
      series["file-series-version"] = "1.0";
      series["files"] = nlohmann::json::array();
      for (auto& [p, time] : snapshots) series["files"].push_back({{"name", p.filename().string()}, {"time", time}});
      write_text_file(fs::path(out_path + ".series"), series.dump(2) + "\n");
    }
    cleanup.done = true;
    if (!png_path.empty()) {
      render::SurfacePngOptions po;
      po.melt_contour = material.liquidus;
      Vec3 lo = bed.box.lo, hi = bed.box.hi;
      render::write_surface_temperature_png(png_path, res.bed.particles, lo, hi, po);
    }

    const auto& L = res.ledger;
    auto& r = t.report();
    r["max_temperature_K"] = res.max_temperature;
    r["resumed"] = resumable.resumed();
    r["fidelity"] = preset;
    r["active_region"] = {
        {"on", active},         {"margin_m", active_margin},          {"threshold_K", active_threshold},
        {"depth_m", active_depth}, {"far_steps", active_far_steps}, {"far_tiers", active_far_tiers},    {"far_catch_ups", res.far_catch_ups},
        {"far_steps_taken", res.far_steps_taken},
        {"rebuild_steps", active_rebuild_steps}, {"rebuilds", res.active_rebuilds},
        {"mean_far_particles", res.mean_far_particles}};
    r["explicit_bound"] = o.local_bound ? "local" : "table";
    auto track_json = [](const stages::TrackMeasure& m) {
      return nlohmann::json{{"width_m", m.width},     {"depth_m", m.depth},
                            {"length_m", m.length},   {"sections", m.sections},
                            {"length_samples", m.length_samples}, {"depth_reaches_bottom", m.depth_reaches_bottom}};
    };
    r["melt_pool"] = track_json(res.track_median);
    r["melt_pool"]["tracks"] = res.tracks.size();
    r["melt_pool"]["reference_z_m"] = res.reference_plane;
    r["tracks"] = nlohmann::json::array();
    for (const auto& m : res.tracks) {
      auto j = track_json(m);
      j["from_m"] = {m.from.x(), m.from.y()};
      j["to_m"] = {m.to.x(), m.to.y()};
      r["tracks"].push_back(j);
    }
    r["melt_pool_length_m"] = res.melt_pool_length;
    r["melt_pool_width_m"] = res.melt_pool_width;
    r["melt_pool_depth_m"] = res.melt_pool_depth;
    r["final_melt_pool_m"] = {res.final_melt_pool_length, res.final_melt_pool_width, res.final_melt_pool_depth};
    r["spot"] = {{"diameter_m", spot_diameter}, {"definition", spot_definition}, {"model_radius_m", o.spot_radius}};
    r["absorbed_fraction"] = L.delivered > 0 ? L.absorbed() / L.delivered : 0.0;
    r["absorptance_model"] = res.absorptance_model;
    r["dense_absorptivity"] = res.dense_absorptivity;
    r["melt_conductivity_factor"] = sm.melt_conductivity_factor;
    r["melt_anisotropy"] = sm.melt_anisotropy;
    r["recoil_conductivity_factor"] = sm.recoil_conductivity_factor;
    r["melt_surface"] = o.collapse_melt ? "collapsed" : "in-place";
    r["melt_reflection"] = o.capture_reflection ? "captured" : "lost";
    r["substrate_share_model"] = res.substrate_share_model;
    r["powder_share"] = res.powder_share;
    r["absorbed_power_scatter"] = res.absorbed_power_scatter;
    r["energy_balance_relative_error"] = L.relative_error();
    r["energy_conservation_error"] = L.conservation_error();
    r["energy_source_error"] = L.source_error();
    r["energy_J"] = {{"delivered", L.delivered},          {"absorbed_powder", L.absorbed_powder},
                     {"absorbed_substrate", L.absorbed_substrate}, {"absorbed_dense", L.absorbed_dense},
                     {"captured_reflection", L.captured_reflection},
                     {"integrated", L.integrated},        {"stored_sensible", L.stored_sensible},
                     {"stored_latent", L.stored_latent},  {"boundary_loss", L.boundary_loss},
                     {"radiation", L.radiation},          {"evaporation", L.evaporation}};
    r["evaporation"] = o.evaporation;
    r["radiation"] = o.radiation;
    r["property_limit_K"] = res.property_limit;
    r["warnings"] = res.warnings;
    for (const auto& w : res.warnings) t.warn(w);
    r["particles"] = res.bed.particles.size();
    r["links"] = res.links;
    r["melted_particles"] = res.melted;
    r["bonds_formed"] = res.bonds_formed;
    r["porosity"] = res.porosity;
    r["extinction_coefficient_per_m"] = res.extinction;
    r["optical_thickness"] = res.optical_thickness;
    r["time_step_s"] = res.time_step;
    r["steps"] = res.steps;
    r["scan_time_s"] = res.scan_time;
    r["simulated_time_s"] = res.simulated_time;
    r["scanned_length_m"] = res.scanned_length;
    r["mean_active_particles"] = res.mean_active_particles;
    r["integration_wall_time_s"] = res.integration_wall_time;
    r["snapshots"] = snapshots.size();
    std::ostringstream msg;
    msg.precision(4);
    msg << res.bed.particles.size() << " particles, " << res.steps << " steps: Tmax " << res.max_temperature
        << " K, melt pool (track median) " << res.track_median.length * 1e6 << " x " << res.track_median.width * 1e6
        << " x " << res.track_median.depth * 1e6 << " um, absorbed " << (L.delivered > 0 ? L.absorbed() / L.delivered : 0)
        << ", energy error " << L.relative_error();
    t.info(msg.str());
  });
}
