// lpbf-cool: step 4 of Leclerc & Chams (2022) — the laser is off and conduction goes on until every particle is
// at or below the target temperature (default 473 K, the paper's pre-set value), or for a given dwell time.
// The same conduction network and latent-heat model as lpbf-scan (lib/stages/scan.*); long steps by the implicit
// (backward Euler) scheme, whose steps grow while the temperatures change slowly. Interrupted (SIGINT, SIGTERM),
// it saves the loop's state in OUTPUT.checkpoint and exits 128 + signal; --resume continues (docs/tools/lpbf-cool.md).
#include <filesystem>
#include <sstream>

#include "cli/checkpoint.hpp"
#include "cli/fidelity.hpp"
#include "cli/thermal_options.hpp"
#include "cli/tool.hpp"
#include "core/error.hpp"
#include "io/stage_file.hpp"
#include "physics/material.hpp"
#include "stages/scan.hpp"

namespace fs = std::filesystem;
using namespace lpbf;

int main(int argc, char** argv) {
  cli::Tool tool("cool", "Let a scanned bed cool with the laser off: until every particle is at or below a target "
                         "temperature, or for a dwell time");
  auto& app = tool.app();
  std::string bed_path, out_path, scheme = "implicit";
  double target = 473.0, tolerance = 1.0, dwell = 0.0, max_time = 60.0, time_step = 0.0;
  double max_step_change = 50.0, step_error = 0.0, max_step_growth = 2.0, observe_every = 0.0;
  bool resume = false;
  app.add_option("bed", bed_path, "Scanned (or cooled) bed, .vtkhdf")->required()->type_name("BED");
  app.add_option("-o,--output", out_path, "Cooled bed, .vtkhdf")->required()->type_name("FILE");
  cli::add_quantity(app, "--target", target, units::temperature,
                    "Cool until every particle is at or below this temperature");
  cli::add_quantity(app, "--tolerance", tolerance, units::temperature, "Tolerance on the target");
  cli::add_quantity(app, "--dwell", dwell, units::duration,
                    "Cool for exactly this time instead (inter-layer time; 0: until the target)");
  cli::add_quantity(app, "--max-time", max_time, units::duration,
                    "Give up (error) if the target is not reached within this simulated time");
  app.add_option("--scheme", scheme, "Time integration: implicit (long steps) | explicit")
      ->check(CLI::IsMember({"explicit", "implicit"}))
      ->capture_default_str();
  cli::add_quantity(app, "--time-step", time_step, units::duration,
                    "Fixed time step (default: implicit steps that grow while temperatures change slowly)");
  cli::add_quantity(app, "--max-step-change", max_step_change, units::temperature,
                    "Implicit steps shrink when one changes a temperature by more than this");
  cli::add_quantity(app, "--step-error", step_error, units::temperature,
                    "Local error bound of an implicit step (0: steps limited by --max-step-change only)");
  app.add_option("--max-step-growth", max_step_growth, "With --step-error: steps grow by at most this factor")
      ->capture_default_str();
  stages::LumpOptions lump;
  cli::add_quantity(app, "--lump-cell", lump.cell, units::length,
                    "Lump the cold powder and plate away from the part into cubic cells of this edge, one unknown "
                    "each (0: none; docs/benchmarks/cooling.md)");
  cli::add_quantity(app, "--lump-tolerance", lump.tolerance, units::temperature,
                    "Lump only cells whose particles' temperatures lie within this of each other");
  cli::ThermalOptions thermal_options;
  thermal_options.declare(app);
  cli::add_resume_flag(app, resume, "between two time steps");
  cli::add_quantity(app, "--observe-every", observe_every, units::duration,
                    "Interval of the observables (default: every step)");
  // The presets' figures: the test column of ScanFindings.cooling_steps_land_on_the_target_and_their_error_
  // bound_converges (6 x 6 x 12 cells, 1000 K on a 303 K plate, to 473 K; against a 0.01 K-bounded reference),
  // which asserts them, and the print's layer 2 (docs/benchmarks/cooling.md).
  cli::Fidelity fidelity({
      {"fast",
       {{"--scheme", "implicit"}, {"--max-step-change", "200K"}, {"--step-error", "0K"}},
       "12 steps, time to the target +8.6 %; the print's layer 2: 100 steps, 29 s"},
      {"balanced",
       {{"--scheme", "implicit"}, {"--max-step-change", "200K"}, {"--step-error", "3K"}},
       "23 steps, time to the target +4.1 %; the print's layer 2: 1,056 steps, 131 s (4.5x fast)"},
      {"reference",
       {{"--scheme", "implicit"}, {"--max-step-change", "200K"}, {"--step-error", "0.1K"}},
       "93 steps, time to the target +0.6 % (not measured on the print: more steps than balanced)"},
  });
  fidelity.declare(app);

  return tool.run(argc, argv, [&](cli::Tool& t) {
    const std::string preset = fidelity.apply(t.app());
    if (!(target > 0.0)) throw UsageError("--target must be positive");
    if (dwell < 0.0 || !(max_time > 0.0)) throw UsageError("--dwell must be >= 0 and --max-time positive");
    if (!(max_step_growth >= 1.25 && max_step_growth <= 10.0))
      throw UsageError("--max-step-growth must lie in [1.25, 10]");
    if (!(step_error >= 0.0)) throw UsageError("--step-error must be >= 0");
    t.check_outputs({bed_path}, {out_path});
    stages::ScanOptions o;
    thermal_options.apply(o);
    o.laser_off = true;
    o.max_time = dwell > 0.0 ? dwell : max_time;
    o.stop_temperature = dwell > 0.0 ? 0.0 : target;
    o.stop_tolerance = tolerance;
    o.max_step_change = max_step_change;
    o.max_step_growth = max_step_growth;
    o.step_error = step_error;
    o.scheme = scheme == "explicit" ? thermal::Scheme::explicit_euler : thermal::Scheme::implicit_euler;
    o.time_step = time_step;
    if (lump.cell < 0.0) throw UsageError("--lump-cell must be >= 0");
    if (lump.tolerance < 0.0) throw UsageError("--lump-tolerance must be >= 0");
    if (lump.cell > 0.0 && o.scheme != thermal::Scheme::implicit_euler)
      throw UsageError("--lump-cell needs --scheme implicit (the lumped far field is a part of the implicit solve)");
    o.lump = lump;
    // Cooling takes few (growing) steps: observe every step unless told otherwise.
    o.observe_every = observe_every > 0.0 ? observe_every : 1e-12;

    const io::StageFile bed = io::read_stage_file(bed_path);
    if (bed.stage != "scan" && bed.stage != "cool")
      throw Error(bed_path + " was written by stage '" + bed.stage +
                  "'; lpbf-cool needs a scanned (or cooled) bed (run lpbf-scan first)");
    const auto material = thermal_options.find_material(bed);
    const auto sm = thermal_options.scan_material(material);

    // Checkpoint and resume between two time steps (docs/HARDENING.md): the same command on the same bed only.
    cli::Resumable resumable(t, out_path, {bed_path}, resume, "the cooling");
    o.checkpoint = resumable.checkpointing();
    cli::Progress progress("cool", 1.0, t.quiet());
    o.progress = [&](double done, double total) { progress.update(total > 0 ? done / total : 1.0); };
    auto res = resumable.run([&] { return stages::scan(bed, io::LaserPath{}, sm, o); });
    progress.finish();
    double hottest = 0.0;
    for (double T : res.bed.particles.temperature) hottest = std::max(hottest, T);
    if (o.stop_temperature > 0.0 && !res.reached_stop_temperature) {
      std::ostringstream m;
      m << "the bed did not cool to " << target << " K within --max-time " << max_time << " s (hottest particle "
        << hottest << " K); is every face adiabatic? give the plate a --bc, or raise --max-time";
      throw Error(m.str());
    }
    res.bed.provenance = t.provenance({bed_path});
    res.bed.parameters = t.effective_config();
    res.bed.material = material.name;
    io::write_stage_file(out_path, res.bed);
    resumable.completed();

    const auto& L = res.ledger;
    auto& r = t.report();
    r["simulated_time_s"] = res.simulated_time;
    r["resumed"] = resumable.resumed();
    r["reached_target"] = res.reached_stop_temperature;
    if (res.reached_stop_temperature) r["time_to_target_s"] = res.time_to_stop_temperature;
    r["target_K"] = target;
    r["final_max_temperature_K"] = hottest;
    r["steps"] = res.steps;
    r["fidelity"] = preset;
    r["step_control"] = {{"max_step_change_K", max_step_change}, {"step_error_K", step_error}};
    r["particles"] = res.bed.particles.size();
    r["links"] = res.links;
    r["energy_J"] = {{"stored_sensible", L.stored_sensible}, {"stored_latent", L.stored_latent},
                     {"boundary_loss", L.boundary_loss},     {"radiation", L.radiation},
                     {"evaporation", L.evaporation}};
    r["energy_balance_relative_error"] = L.relative_error();
    r["warnings"] = res.warnings;
    for (const auto& w : res.warnings) t.warn(w);
    r["integration_wall_time_s"] = res.integration_wall_time;
    const auto& w = res.implicit;
    r["implicit"] = {{"steps", w.steps},
                     {"passes", w.passes},
                     {"cg_iterations", w.cg_iterations},
                     {"unconverged_steps", w.unconverged_steps},
                     {"worst_unconverged_change_K", w.worst_unconverged_change},
                     {"cg_iterations_per_step", w.steps > 0 ? double(w.cg_iterations) / double(w.steps) : 0.0},
                     {"unknowns", res.implicit_unknowns}};
    r["lumped"] = {{"cell_m", lump.cell}, {"tolerance_K", lump.tolerance}, {"groups", res.lumped_groups},
                   {"particles", res.lumped_particles}};
    std::ostringstream msg;
    msg.precision(4);
    msg << res.bed.particles.size() << " particles cooled for " << res.simulated_time << " s in " << res.steps
        << " steps; hottest now " << hottest << " K";
    t.info(msg.str());
  });
}
