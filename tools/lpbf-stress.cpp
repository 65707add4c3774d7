// lpbf-stress: residual stress, distortion and stiffness of the printed part from its bonded particles
// (lib/stages/stress.hpp; the model in lib/mechanics, docs/stress.md). Any stage file with bonds is input;
// in a print it runs after each layer's cooling with --previous the layer before's stress file.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>

#include "cli/checkpoint.hpp"
#include "cli/tool.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "io/stage_file.hpp"
#include "physics/material.hpp"
#include "stages/stress.hpp"

namespace fs = std::filesystem;
using namespace lpbf;

namespace {

std::string default_cache_dir() {
  if (const char* d = std::getenv("LPBF_CACHE_DIR"); d && *d) return d;
  if (const char* d = std::getenv("XDG_CACHE_HOME"); d && *d) return std::string(d) + "/lpbf";
  if (const char* d = std::getenv("HOME"); d && *d) return std::string(d) + "/.cache/lpbf";
  return {};
}

// The run's figures (the report's body; the tool adds its name, version and peak memory).
void fill_report(nlohmann::json& r, const stages::StressResult& res, const stages::StressOptions& o) {
  r["youngs_modulus_Pa"] = o.material.youngs_modulus;
  r["poisson_ratio"] = o.material.poisson_ratio;
  r["thermal_expansion_per_K"] = o.material.thermal_expansion;
  r["plasticity"] = o.plasticity && !o.material.yield_table.empty();
  if (!o.material.yield_table.empty()) r["yield_stress_293K_Pa"] = o.material.yield_stress(293.0);
  r["calibration"] = nlohmann::json::parse(stages::calibration_json(res.calibration));
  r["calibrated_here"] = res.calibrated_here;
  r["model_youngs_modulus_Pa"] = res.calibration.youngs_modulus;
  r["model_poisson_ratio"] = res.calibration.poisson_ratio;
  r["body_particles"] = res.body_particles;
  r["part_particles"] = res.part_particles;
  r["substrate_particles"] = res.substrate_particles;
  r["clamped_particles"] = res.clamped_particles;
  r["bonds"] = res.bonds;
  r["springs"] = res.springs;
  r["dropped_particles"] = res.dropped_particles;
  r["floating_pieces"] = res.floating_pieces;
  r["born_particles"] = res.born_particles;
  r["born_springs"] = res.born_springs;
  r["yielding_springs"] = res.yielding_springs;
  r["cell_packing"] = res.cell_packing;
  r["substrate_spring_factor"] = res.substrate_spring_factor;
  r["solver"] = {{"increments", res.increments},
                 {"method", "nonlinear conjugate gradients (Polak-Ribiere+)"},
                 {"preconditioner", res.preconditioner},
                 {"iterations", res.iterations},
                 {"residual_evaluations", res.residual_evaluations},
                 {"line_search_evaluations", res.line_search_evaluations},
                 {"relative_residual", res.residual},
                 {"tolerance", o.tolerance},
                 {"converged", res.converged},
                 {"factorisation_s", res.factorisation_time},
                 {"solve_s", res.solve_time}};
  r["max_von_mises_Pa"] = res.max_von_mises;
  r["mean_von_mises_Pa"] = res.mean_von_mises;
  r["mean_stress_Pa"] = res.mean_stress;
  r["max_plastic_strain"] = res.max_plastic_strain;
  r["max_displacement_m"] = res.max_displacement;
  r["p99_von_mises_Pa"] = res.p99_von_mises;
  r["shape_distortion_m"] = res.shape_distortion;
  r["rms_shape_distortion_m"] = res.rms_shape_distortion;
  if (res.distortion_after_release) {
    r["distortion_after_release_m"] = *res.distortion_after_release;
    r["rms_distortion_after_release_m"] = *res.rms_distortion_after_release;
    r["dropped_at_release"] = res.dropped_at_release;
  }
  r["wall_time_s"] = res.wall_time;
}

// The part's stress against height, as CSV, into a file that appears only when committed.
void write_profile(const std::string& path, const stages::StressResult& res, std::optional<AtomicFile>& csv) {
  if (path.empty()) return;
  csv.emplace(path);
  std::ofstream f(csv->temp_path());
  f << "# lpbf-stress: the part's mean stress against height (bins of one median diameter)\n"
       "z_m,particles,sxx_Pa,syy_Pa,szz_Pa,syz_Pa,sxz_Pa,sxy_Pa,von_mises_Pa\n";
  f.precision(9);
  for (const auto& row : res.profile) {
    f << row.z << "," << row.particles;
    for (double c : row.stress) f << "," << c;
    f << "," << row.von_mises << "\n";
  }
  if (!f) throw Error(path + ": cannot write");
}

std::string summary(const stages::StressResult& res) {
  return std::to_string(res.part_particles) + " part particles, max von Mises " +
         std::to_string(res.max_von_mises / 1e6) + " MPa, mean " + std::to_string(res.mean_von_mises / 1e6) + " MPa" +
         (res.distortion_after_release
              ? ", distortion after release " + std::to_string(*res.distortion_after_release * 1e6) + " um"
              : std::string());
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("stress", "Residual stress, distortion and stiffness of the printed part from its bonded particles");
  auto& app = tool.app();
  std::string input, output, previous_path, material_name, clamp = "bottom", plasticity = "perfect", calibration_path,
                                                         profile_path, cache_dir = default_cache_dir(), part_path,
                                                         part_report_path, part_profile_path;
  double temperature = 0.0, margin = 0.05e-3, substrate_T = 0.0, max_increment = 500.0, tolerance = 1e-5,
         part_temperature = 293.0;
  bool release = false, no_cache = false, resume = false;
  app.add_option("BED", input, "A stage file with bonds (in a print: the cooled bed of the layer)")->required();
  app.add_option("-o,--output", output, "The stress file (.vtkhdf, stage 'stress')")->required();
  app.add_option("--previous", previous_path,
                 "The previous layer's stress file: its displacements, springs and plastic state carry on");
  cli::add_quantity(app, "--temperature", temperature, units::temperature,
                    "Every particle at this uniform temperature (default: the bed's temperatures)");
  app.add_option("--clamp", clamp, "bottom: the body's lowest particles fixed; none: a free body")
      ->check(CLI::IsMember({"bottom", "none"}))
      ->capture_default_str();
  app.add_flag("--release", release, "Then cut the part from the plate, let it spring back, report the distortion");
  app.add_option("--plasticity", plasticity, "perfect: elastic-perfectly-plastic springs; none: elastic")
      ->check(CLI::IsMember({"perfect", "none"}))
      ->capture_default_str();
  app.add_option("--material", material_name, "Material name or TOML file (default: the bed's)");
  app.add_option("--calibration", calibration_path,
                 "Use this calibration (JSON, as a report's 'calibration' or the cache writes) instead of making one");
  app.add_option("--cache-dir", cache_dir, "Where calibrations are cached ($LPBF_CACHE_DIR, else ~/.cache/lpbf)")
      ->capture_default_str();
  app.add_flag("--no-cache", no_cache, "Neither read nor write the calibration cache");
  app.add_option("--profile", profile_path, "Also write the part's stress against height (CSV)");
  cli::add_quantity(app, "--substrate-margin", margin, units::length,
                    "Substrate kept beyond the part's footprint on each side");
  cli::add_quantity(app, "--substrate-temperature", substrate_T, units::temperature,
                    "Stress-free temperature of the plate (default: its coldest particle in the first layer)");
  cli::add_quantity(app, "--max-increment", max_increment, units::temperature,
                    "Largest temperature change of one load increment (plasticity)");
  app.add_option("--tolerance", tolerance, "Equilibrium: residual force over internal force")->capture_default_str();
  cli::add_resume_flag(app, resume, "between two load increments");
  app.add_option("--part", part_path,
                 "Also the finished part: this run's state cooled on the plate to --part-temperature, then released "
                 "from it, into FILE (what a second run with --previous OUTPUT --temperature T --release gives; the "
                 "clamped stiffness is factorised once for both)")
      ->type_name("FILE");
  app.add_option("--part-report", part_report_path, "The finished part's report (JSON), with --part")->type_name("FILE");
  app.add_option("--part-profile", part_profile_path, "The finished part's stress against height (CSV), with --part")
      ->type_name("FILE");
  cli::add_quantity(app, "--part-temperature", part_temperature, units::temperature,
                    "Temperature the finished part (--part) is cooled to before its release");

  return tool.run(argc, argv, [&](cli::Tool& t) {
    std::vector<fs::path> inputs{input};
    if (!previous_path.empty()) inputs.push_back(previous_path);
    if (!calibration_path.empty()) inputs.push_back(calibration_path);
    std::vector<fs::path> outputs{output};
    for (const std::string* path : {&profile_path, &part_path, &part_report_path, &part_profile_path})
      if (!path->empty()) outputs.push_back(*path);
    t.check_outputs(inputs, outputs);
    if (part_path.empty() && (!part_report_path.empty() || !part_profile_path.empty()))
      throw UsageError("--part-report and --part-profile describe the finished part: they need --part FILE");
    if (!part_path.empty() && release)
      throw UsageError("--part releases the part after this run's clamped state: it cannot follow --release");
    if (!part_path.empty() && clamp != "bottom")
      throw UsageError("--part cuts the part from the plate it is clamped to: it needs --clamp bottom");
    if (!(part_temperature > 0.0)) throw UsageError("--part-temperature must be positive");
    if (!(max_increment > 0.0)) throw UsageError("--max-increment must be positive");
    if (!(tolerance > 0.0 && tolerance < 1e-2)) throw UsageError("--tolerance must lie in (0, 0.01)");
    if (temperature < 0.0) throw UsageError("--temperature must be positive");

    const auto bed = io::read_stage_file(input);
    std::optional<io::StageFile> previous;
    if (!previous_path.empty()) {
      previous = io::read_stage_file(previous_path);
      if (previous->stage != "stress")
        throw Error(previous_path + ": is a '" + previous->stage + "' file; --previous wants a stress file");
    }
    stages::StressOptions o;
    o.material = physics::find_material(!material_name.empty() ? material_name
                                                               : (bed.material.empty() ? "316L" : bed.material));
    if (temperature > 0.0) o.temperature = temperature;
    o.clamp = clamp == "none" ? stages::Clamp::none : stages::Clamp::bottom;
    o.release = release;
    o.plasticity = plasticity == "perfect";
    o.substrate_margin = margin;
    if (substrate_T > 0.0) o.substrate_reference = substrate_T;
    o.max_increment = max_increment;
    o.tolerance = tolerance;
    o.cache_dir = no_cache ? std::string() : cache_dir;
    if (!calibration_path.empty()) {
      std::ifstream in(calibration_path);
      if (!in) throw Error(calibration_path + ": cannot read");
      std::stringstream text;
      text << in.rdbuf();
      auto j = nlohmann::json::parse(text.str(), nullptr, false);
      if (j.is_object() && j.contains("calibration")) j = j["calibration"];
      if (j.is_discarded()) throw Error(calibration_path + ": not JSON");
      o.calibration = stages::calibration_from_json(j.dump(), calibration_path);
    }
    if (o.plasticity && o.material.yield_table.empty())
      t.warn("material " + o.material.name + " has no yield_stress table: the answer is elastic");
    // Checkpoint and resume between load increments (docs/HARDENING.md): the same command on the same inputs only.
    cli::Resumable resumable(t, output, inputs, resume, "the stress solve");
    o.checkpoint = resumable.checkpointing();
    cli::Progress progress("stress", 1.0, t.quiet());
    o.progress = [&](double f) { progress.update(f); };
    mechanics::FactorCache factors;
    o.factor_cache = &factors;
    auto res = resumable.run([&] { return stages::stress(bed, previous ? &*previous : nullptr, o); });
    res.bed.provenance = t.provenance(inputs);
    res.bed.parameters = t.effective_config();
    res.bed.material = o.material.name;
    // The finished part: a second stage on this one's state, in memory, with the clamped factor kept.
    std::optional<stages::StressResult> part;
    std::size_t part_factors_reused = 0;
    stages::StressOptions po = o;
    po.temperature = part_temperature;
    po.release = true;
    po.checkpoint = {};
    if (!part_path.empty()) {
      const std::size_t before = factors.reused();
      part = stages::stress(bed, &res.bed, po);
      part_factors_reused = factors.reused() - before;
      part->bed.provenance = res.bed.provenance;
      part->bed.parameters = res.bed.parameters;
      part->bed.material = o.material.name;
    }
    progress.finish();

    auto& r = t.report();
    r["resumed"] = resumable.resumed();
    fill_report(r, res, o);

    std::optional<AtomicFile> csv, part_csv;
    write_profile(profile_path, res, csv);
    if (part) write_profile(part_profile_path, *part, part_csv);
    io::write_stage_file(output, res.bed);
    if (part) {
      io::write_stage_file(part_path, part->bed);
      if (!part_report_path.empty()) {
        nlohmann::json pr = nlohmann::json::object();
        pr["resumed"] = false;
        fill_report(pr, *part, po);
        pr["part_temperature_K"] = part_temperature;
        pr["solver"]["factorisations_reused"] = part_factors_reused;
        t.write_report(part_report_path, std::move(pr));
      }
    }
    if (csv) csv->commit();
    if (part_csv) part_csv->commit();
    resumable.completed();
    t.info("stress: " + summary(res));
    if (part) t.info("finished part: " + summary(*part));
  });
}
