// lpbf-deposit: one powder layer with the real size distribution, on a fresh substrate (no input: layer 1) or on
// the previous bed, by the geometric drop-and-roll method (default) or by DEM sedimentation (lib/stages/deposit.hpp);
// --powder none writes the fresh substrate alone. The density comes from --material unless --density is given.
// Interrupted (SIGINT, SIGTERM), it saves the deposition loop's state in OUTPUT.checkpoint and exits 128 + signal;
// --resume continues from there to the bed an uninterrupted run writes (docs/tools/lpbf-deposit.md).
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>

#include "cli/checkpoint.hpp"
#include "cli/fidelity.hpp"
#include "cli/tool.hpp"
#include "core/atomic_file.hpp"
#include "core/data_dir.hpp"
#include "core/error.hpp"
#include "core/interrupt.hpp"
#include "io/stage_file.hpp"
#include "physics/material.hpp"
#include "stages/deposit.hpp"

namespace fs = std::filesystem;
using namespace lpbf;
using physics::SizeBasis;
using physics::SizeDistribution;

namespace {

// "lognormal:19um,30um,46um", a CSV path, or a name in data/powders ("316L-15-45").
std::pair<SizeDistribution, std::vector<fs::path>> load_psd(const std::string& spec, SizeBasis basis) {
  if (spec.rfind("lognormal:", 0) == 0) {
    const auto d = units::parse_list_as(spec.substr(10), units::length, "--psd");
    if (d.size() != 3) throw UsageError("--psd lognormal: expected D10,D50,D90 ('" + spec + "')");
    try {
      return {SizeDistribution::log_normal(d[0], d[1], d[2], basis), {}};
    } catch (const Error& e) {
      throw UsageError(std::string("--psd: ") + e.what());
    }
  }
  fs::path path = spec;
  std::error_code ec;
  if (!fs::exists(path, ec) && path.extension().empty()) {
    path = data_dir().path / "powders" / (spec + ".csv");
  }
  if (!fs::exists(path, ec)) throw UsageError("--psd: no such file or powder name (" + spec + ")");
  return {SizeDistribution::parse_csv(read_text_file(path), path.string()), {path}};
}

nlohmann::json distribution_figures(const std::vector<double>& d) {
  nlohmann::json j;
  for (auto [basis, name] : {std::pair{SizeBasis::number, "by_number"}, std::pair{SizeBasis::mass, "by_mass"}})
    j[name] = {{"D10_m", physics::sample_quantile(d, 0.1, basis)},
               {"D50_m", physics::sample_quantile(d, 0.5, basis)},
               {"D90_m", physics::sample_quantile(d, 0.9, basis)}};
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("deposit",
                 "Deposit one powder layer (geometric drop-and-roll or DEM sedimentation) on a fresh substrate or on "
                 "the previous bed");
  auto& app = tool.app();
  std::string input, output, psd_spec = "316L-15-45", basis_name = "mass", method_name = "geometric",
                         boundary = "periodic", material = "316L", powder = "psd";
  std::vector<double> extent{1e-3, 1e-3}, bulk_band;
  stages::DepositOptions o;
  std::size_t count = 0;
  bool resume = false;
  app.add_option("PREVIOUS", input, "Previous bed (.vtkhdf); none: a fresh substrate and layer 1");
  app.add_option("-o,--output", output, "Output bed (.vtkhdf)")->required();
  cli::add_resume_flag(app, resume, "");
  app.add_option("--powder", powder,
                 "psd: a layer of the --psd powder; none: no powder, the fresh substrate alone (layer 1 of "
                 "thickness 0; no PREVIOUS)")
      ->check(CLI::IsMember({"psd", "none"}))
      ->capture_default_str();
  app.add_option("--psd", psd_spec,
                 "Powder size distribution: a CSV file, a name in data/powders, or lognormal:D10,D50,D90")
      ->capture_default_str();
  app.add_option("--psd-basis", basis_name, "Basis of the lognormal D-values: mass or number")
      ->check(CLI::IsMember({"mass", "number"}))
      ->capture_default_str();
  cli::add_quantity_list(app, "--extent", extent, units::length, 2, "Lateral size X,Y of a fresh scene");
  app.add_option("--boundary", boundary, "Lateral boundaries: periodic or walls")
      ->check(CLI::IsMember({"periodic", "walls"}))
      ->capture_default_str();
  cli::add_quantity(app, "--layer-thickness", o.layer_thickness, units::length, "Layer thickness")
      ->check(cli::ranges::layer_thickness());
  cli::add_quantity(app, "--substrate-thickness", o.substrate_thickness, units::length,
                    "Substrate lattice depth for layer 1 (0: a bare plane at z = 0)");
  cli::add_quantity(app, "--substrate-spacing", o.substrate_spacing, units::length,
                    "Substrate lattice spacing for layer 1 (0: the powder's D50 by mass, reduced so its finest "
                    "particles cannot slip through)");
  app.add_option("--method", method_name, "geometric (drop-and-roll) or dem (Hertz-Mindlin sedimentation)")
      ->check(CLI::IsMember({"geometric", "dem"}))
      ->capture_default_str();
  app.add_option("--seed", o.seed, "Random seed")->capture_default_str();
  app.add_option("--count", count, "Particles to deposit (0: fill the layer plus the overfill)")->capture_default_str();
  app.add_option("--overfill", o.overfill, "Powder above the layer top, as a fraction of the layer thickness")
      ->capture_default_str();
  auto* density_option = cli::add_quantity(app, "--density", o.density, units::density,
                                           "Particle material density (default: the --material file's at "
                                           "--temperature)");
  density_option->default_str("");  // set to the density used once it is known (see below)
  cli::add_quantity(app, "--temperature", o.temperature, units::temperature, "Temperature of the new particles");
  app.add_option("--material", material,
                 "Material (data/materials name or TOML path): stored in the file, gives the density")
      ->capture_default_str();
  cli::add_quantity_list(app, "--bulk-band", bulk_band, units::length, 2,
                         "z range ZLO,ZHI of the bulk packing fraction (default: 1.5 D50 inside the powder)");
  app.add_option("--contact-tolerance", o.contact_tolerance,
                 "Gap / mean diameter below which two particles count as touching (coordination)")
      ->capture_default_str();
  auto& dem = o.dem;
  cli::add_quantity(app, "--youngs-modulus", dem.contact.youngs_modulus, units::pressure,
                    "DEM: Young's modulus (softened; 316L is 193 GPa)");
  app.add_option("--poisson-ratio", dem.contact.poisson_ratio, "DEM: Poisson's ratio")->capture_default_str();
  app.add_option("--restitution", dem.contact.restitution, "DEM: coefficient of restitution")->capture_default_str();
  app.add_option("--friction", dem.contact.friction, "DEM: Coulomb sliding friction")->capture_default_str();
  app.add_option("--rolling-friction", dem.contact.rolling_friction, "DEM: rolling friction (CDT model)")
      ->capture_default_str();
  cli::add_quantity(app, "--dt", dem.dt, units::duration, "DEM: time step (0: --dt-fraction x Rayleigh time)");
  app.add_option("--dt-fraction", dem.dt_fraction, "DEM: default step as a fraction of the Rayleigh time")
      ->capture_default_str();
  app.add_flag("--force", dem.force, "DEM: accept a --dt above 0.3 x the Rayleigh time (blow-ups still abort)");
  app.add_option("--steps", dem.steps, "DEM: run exactly this many steps (0: until settled)")->capture_default_str();
  app.add_option("--max-steps", dem.max_steps, "DEM: fail if not settled after this many steps")
      ->capture_default_str();
  cli::add_quantity(app, "--ke-threshold", dem.ke_threshold, units::energy,
                    "DEM: settled when the kinetic energy per particle is below this");
  cli::add_quantity(app, "--insert-velocity", dem.insert_velocity, units::speed,
                    "DEM: downward speed of the inserted cloud");
  app.add_option("--history-every", dem.history_every, "DEM: kinetic-energy sample interval, steps")
      ->capture_default_str();
  app.add_option("--insert-packing", dem.insert_packing, "DEM: solid fraction of the inserted cloud")
      ->capture_default_str();
  cli::add_quantity(app, "--insert-height", dem.insert_height, units::length,
                    "DEM: height of the inserted cloud (0: from --insert-packing)");
  cli::add_quantity(app, "--insert-gap", dem.insert_gap, units::length,
                    "DEM: gap between the floor's top and the cloud");
  cli::add_quantity(app, "--skin", dem.skin, units::length, "DEM: Verlet list skin (0: 0.3 x smallest diameter)");
  cli::add_quantity(app, "--sleep-speed", dem.sleep_speed, units::speed,
                    "DEM: a particle slower than this (and spinning slower, r|w|), resting on --sleep-contacts "
                    "partners, for 8 checks 64 steps apart sleeps until a contact partner moves against it 10x faster "
                    "(0: never)");
  app.add_option("--sleep-contacts", dem.sleep_contacts, "DEM: touching partners (the plane counts) a sleeper rests on")
      ->capture_default_str();
  cli::add_quantity(app, "--gravity", dem.gravity, units::acceleration, "DEM: gravity along -z");
  // The presets' figures: the deposition chart of docs/validation/tradeoff.md (the 15-45 um powder, 0.6 x 0.3 mm,
  // a 50 um layer scraped; seed 1), which `make -f Makefile.workflow tradeoff` re-measures and checks.
  cli::Fidelity fidelity({
      {"fast",
       {{"--method", "geometric"}},
       "0.01 s CPU for ~1,300 particles; bulk packing 0.60-0.61, the scraped layer 0.51-0.52 (0.04-0.06 looser than "
       "the DEM's), coordination 3.9-4.0"},
      {"balanced",
       {{"--method", "dem"}, {"--youngs-modulus", "5e7Pa"}, {"--dt-fraction", "0.2"}},
       "3 s CPU; bulk 0.617, the scraped layer 0.561, coordination 3.3"},
      {"reference",
       {{"--method", "dem"}, {"--youngs-modulus", "5e8Pa"}, {"--dt-fraction", "0.1"}},
       "19 s CPU (6x balanced); bulk 0.627, the scraped layer 0.560, coordination 3.5"},
  });
  fidelity.declare(app);

  return tool.run(argc, argv, [&](cli::Tool& t) {
    const std::string preset = fidelity.apply(t.app());
    std::vector<fs::path> inputs;
    if (!input.empty()) inputs.push_back(input);
    const SizeBasis basis = basis_name == "number" ? SizeBasis::number : SizeBasis::mass;
    auto [psd, psd_files] = load_psd(psd_spec, basis);
    for (const auto& f : psd_files) inputs.push_back(f);
    t.check_outputs(inputs, {output});
    o.psd = std::move(psd);
    o.method = method_name == "dem" ? stages::DepositMethod::dem : stages::DepositMethod::geometric;
    o.extent_x = extent[0];
    o.extent_y = extent[1];
    o.periodic = boundary == "periodic";
    o.count = count;
    o.powder = powder != "none";
    if (!bulk_band.empty()) o.bulk_band = {bulk_band[0], bulk_band[1]};
    if (!o.powder && !input.empty())
      throw UsageError("--powder none makes a fresh substrate (layer 1) and takes no PREVIOUS bed (" + input + ")");

    io::StageFile previous;
    const io::StageFile* prev = nullptr;
    if (!input.empty()) {
      previous = io::read_stage_file(input);
      prev = &previous;
      // A bed: a layer is laid on a bed (cooled, scanned, or powder only), not on a stress or part file.
      if (previous.stage == "stress" || previous.stage == "extract")
        throw Error(input + ": is a '" + previous.stage + "' file; lpbf-deposit lays a layer on a bed (a cooled bed, "
                    "from lpbf-cool)");
      // A print's shared config gives --extent to every layer: accept it when it is the previous bed's.
      const Vec3 size = previous.box.hi - previous.box.lo;
      if (app.count("--extent") &&
          (std::abs(extent[0] - size.x()) > 1e-9 * size.x() || std::abs(extent[1] - size.y()) > 1e-9 * size.y()))
        throw UsageError("--extent " + std::to_string(extent[0]) + "," + std::to_string(extent[1]) +
                         " m differs from the previous bed's " + std::to_string(size.x()) + "," +
                         std::to_string(size.y()) + " m (" + input + "); the extent is the previous bed's");
      // Likewise the material: one per bed.
      if (!previous.material.empty()) {
        if (app.count("--material") && material != previous.material)
          throw UsageError("--material " + material + " differs from the previous bed's " + previous.material +
                           " (" + input + "); the material is the previous bed's");
        material = previous.material;
      }
    }
    // The density: --density if given (command line or config), else the material's at the new particles'
    // temperature. Recorded as the option's value, so the stored parameters repeat the run.
    if (density_option->count() == 0) {
      try {
        o.density = physics::find_material(material).density(o.temperature);
      } catch (const UsageError&) {
        throw;
      } catch (const Error& e) {
        throw UsageError("--material " + material + ": " + e.what() + " (or give --density)");
      }
      density_option->default_str(units::format_si(o.density, units::density));
    }
    // Checkpoint and resume: the run's fingerprint (every option that shapes the bed, the inputs' sha256) goes
    // with the state, so --resume takes only a checkpoint of the same command on the same inputs.
    cli::Resumable resumable(t, output, inputs, resume, "the deposition");
    o.checkpoint = resumable.checkpointing();

    std::unique_ptr<cli::Progress> progress;
    if (o.method == stages::DepositMethod::dem) {
      progress = std::make_unique<cli::Progress>("sedimentation", 1.0, t.quiet());
      o.dem.progress = [&](double f) { progress->update(f); };
    }
    stages::DepositResult res = resumable.run([&] { return stages::deposit(prev, o); });
    if (progress) progress->finish();

    auto& bed = res.bed;
    bed.provenance = t.provenance(inputs, o.seed);
    bed.parameters = t.effective_config();
    bed.material = material;
    io::write_stage_file(output, bed);
    resumable.completed();

    const auto& m = res.metrics;
    auto& r = t.report();
    r["method"] = method_name;
    r["resumed"] = resumable.resumed();
    r["fidelity"] = preset;
    r["layer"] = {{"index", bed.layer.index},
                  {"thickness_m", bed.layer.thickness},
                  {"top_m", bed.layer.top},
                  {"substrate_top_m", bed.layer.substrate_top}};
    r["powder"] = powder;
    r["material"] = material;
    r["density_kg_m3"] = o.density;
    r["particles"] = m.count;
    r["deposited"] = res.deposited;
    if (input.empty())
      r["substrate"] = {{"particles", res.substrate_particles},
                        {"spacing_m", res.substrate_spacing},
                        {"thickness_m", o.substrate_thickness}};
    r["deposition_wall_time_s"] = res.wall_time;
    r["deposition_cpu_time_s"] = res.cpu_time;
    if (!o.powder) {
      std::ostringstream s;
      s << "layer 1: the substrate alone, " << res.substrate_particles << " particles at spacing "
        << res.substrate_spacing << " m, density " << o.density << " kg/m^3";
      t.info(s.str());
      return;
    }
    r["packing_fraction_layer"] = m.layer_packing;
    r["packing_fraction_bulk"] = m.bulk_packing;
    r["bulk_band_m"] = m.bulk_band;
    r["surface_height_m"] = m.surface;
    r["coordination_number"] = m.coordination;
    r["contact_tolerance"] = o.contact_tolerance;
    r["max_overlap_over_diameter"] = m.max_overlap;
    r["particles_per_second"] = res.wall_time > 0 ? double(res.deposited) / res.wall_time : 0.0;
    r["particles_per_cpu_second"] = res.cpu_time > 0 ? double(res.deposited) / res.cpu_time : 0.0;
    nlohmann::json psd_report;
    psd_report["target"] = {
        {"by_number",
         {{"D10_m", o.psd.quantile(0.1, SizeBasis::number)},
          {"D50_m", o.psd.quantile(0.5, SizeBasis::number)},
          {"D90_m", o.psd.quantile(0.9, SizeBasis::number)}}},
        {"by_mass",
         {{"D10_m", o.psd.quantile(0.1, SizeBasis::mass)},
          {"D50_m", o.psd.quantile(0.5, SizeBasis::mass)},
          {"D90_m", o.psd.quantile(0.9, SizeBasis::mass)}}}};
    psd_report["deposited"] = distribution_figures(res.diameters);
    psd_report["ks_distance_number"] = physics::ks_distance(res.diameters, o.psd, SizeBasis::number);
    psd_report["ks_distance_mass"] = physics::ks_distance(res.diameters, o.psd, SizeBasis::mass);
    r["size_distribution"] = psd_report;
    nlohmann::json profile = nlohmann::json::array();
    for (const auto& [z, phi] : m.profile) profile.push_back({z, phi});
    r["packing_profile_z_m_fraction"] = profile;
    if (o.method == stages::DepositMethod::geometric) {
      r["geometric"] = {{"stuck_after_event_limit", res.stuck}};
    } else {
      nlohmann::json ke = nlohmann::json::array();
      for (std::size_t i = 0; i < res.history.step.size(); ++i)
        ke.push_back({res.history.step[i], res.history.time[i], res.history.kinetic_energy[i]});
      r["dem"] = {{"dt_s", res.dt},
                  {"rayleigh_time_s", res.rayleigh_time},
                  {"steps", res.steps},
                  {"settled", res.settled},
                  {"ke_threshold_per_particle_J", o.dem.ke_threshold},
                  {"youngs_modulus_Pa", o.dem.contact.youngs_modulus},
                  {"state_bytes_per_particle", res.bytes_per_particle},
                  {"sleep", {{"speed_m_s", o.dem.sleep_speed},
                             {"wake_speed_m_s", o.dem.wake_factor * o.dem.sleep_speed},
                             {"contacts", o.dem.sleep_contacts},
                             {"asleep_at_end", res.asleep},
                             {"fell_asleep", res.sleeps},
                             {"woken", res.wakes}}},
                  {"kinetic_energy_history_step_time_J", ke}};
    }
    std::ostringstream s;
    s << "layer " << bed.layer.index << ": " << res.deposited << " particles by " << method_name << " in "
      << res.wall_time << " s; packing " << m.layer_packing << " in the layer, " << m.bulk_packing
      << " bulk; coordination " << m.coordination << "; max overlap " << m.max_overlap << " d; KS(number) "
      << psd_report["ks_distance_number"].get<double>();
    t.info(s.str());
  });
}
