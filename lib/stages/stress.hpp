// Stage "stress": residual stress, distortion and stiffness of the printed part from its bonded particles (the
// paper's next step, Leclerc & Chams 2022 §5: "determine the residual stresses and mechanical properties of the
// consolidated part"). The model is lib/mechanics (springs over the bond graph, a volumetric term, thermal
// strain from each particle's solidification temperature, perfect plasticity); this stage
//  1. picks the body: every bonded particle, and the substrate under and around them (bonded to itself and to
//     the consolidated particles it touches, as the thermal stages link them);
//  2. calibrates the model (or takes the calibration it is given or the previous layer's) by virtual tensile
//     tests on a bonded block of the bed's own powder deposited by lpbf's geometric method;
//  3. carries the previous layer's state (displacements, springs' offsets and plastic elongations): what is new
//     is born stress-free in the state where it joined the part, at its solidification temperature;
//  4. loads the thermal strain from the state at birth to the bed's temperatures (or a uniform one) in
//     increments, each an equilibrium (clamped bottom, or free);
//  5. optionally releases the part from the plate and measures the distortion;
//  6. writes the per-particle stress, von Mises stress, displacement and plastic strain.
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "io/stage_file.hpp"
#include "mechanics/body.hpp"
#include "mechanics/calibration.hpp"
#include "physics/material.hpp"
#include "physics/psd.hpp"
#include "stages/checkpointing.hpp"

namespace lpbf::stages {

enum class Clamp { bottom, none };

struct StressOptions {
  physics::Material material;
  std::optional<double> temperature;     // K: every particle at this uniform temperature (else the bed's)
  Clamp clamp = Clamp::bottom;           // bottom: the body's lowest particles fixed; none: free (3-2-1 supports)
  bool release = false;                  // then cut the part from the substrate and let it spring back
  bool plasticity = true;                // elastic-perfectly-plastic springs (the material's yield table)
  std::optional<mechanics::Calibration> calibration;  // use this (else the previous layer's, else calibrate)
  double substrate_margin = 0.05e-3;     // m: substrate kept beyond the part's footprint on each side
  std::optional<double> substrate_reference;  // K, stress-free temperature of the plate (else its coldest particle)
  double max_increment = 500.0;          // K: largest temperature change of one load increment (plasticity)
  double tolerance = 1e-5;               // equilibrium: residual force / internal force
  std::uint64_t calibration_seed = 1;
  std::string cache_dir;                 // calibrations cached here (empty: none)
  std::function<void(double)> progress;  // fraction done
  Checkpointing checkpoint;  // interrupted between two load increments: the state handed over / taken back
  // Factorisations kept between runs in one process (not owned): a stiffness equal to the bit to the last one
  // factorised takes its factor (mechanics::FactorCache; lpbf-stress --part).
  mechanics::FactorCache* factor_cache = nullptr;
};

struct StressProfileRow {
  double z = 0.0;                      // m, bin centre
  std::size_t particles = 0;
  std::array<double, 6> stress{};      // Pa, mean Voigt components
  double von_mises = 0.0;              // Pa, mean
};

struct StressResult {
  io::StageFile bed;  // stage "stress"
  std::size_t body_particles = 0, part_particles = 0, substrate_particles = 0, clamped_particles = 0;
  std::size_t springs = 0, bonds = 0, born_particles = 0, born_springs = 0, yielding_springs = 0;
  std::size_t floating_pieces = 0;  // pieces not joined to the clamped bottom: supported freely (3-2-1)
  std::size_t dropped_particles = 0;  // bonded but loose (held by < 3 springs) or in a piece joined to no support
  mechanics::Calibration calibration;
  bool calibrated_here = false;
  int increments = 0, iterations = 0;  // load increments; nonlinear CG steps over all of them
  long residual_evaluations = 0, line_search_evaluations = 0;
  std::string preconditioner;
  double residual = 0.0;  // final relative residual
  bool converged = true;
  double factorisation_time = 0.0;  // s: the elastic stiffness assembled and factorised (the preconditioner)
  double solve_time = 0.0;          // s: the equilibrium iterations of every increment and of the release
  double substrate_spring_factor = 1.0;  // the plate lattice's springs scaled by this to its E along z
  double cell_packing = 0.0;  // packing fraction used for the cell volumes of the powder-born particles
  // Part (non-substrate body particles): von Mises stress and plastic strain.
  double max_von_mises = 0.0, mean_von_mises = 0.0, max_plastic_strain = 0.0;
  std::array<double, 6> mean_stress{};
  double max_displacement = 0.0;  // m
  double p99_von_mises = 0.0;     // Pa, 99th percentile over the part's particles
  double shape_distortion = 0.0, rms_shape_distortion = 0.0;  // m: the part's displacements, rigid motion removed
  std::optional<double> distortion_after_release, rms_distortion_after_release;  // m, rigid motion removed
  std::size_t dropped_at_release = 0;  // part particles only the plate held (loose once it is cut away)
  std::vector<StressProfileRow> profile;  // part's stress against height
  double wall_time = 0.0;
};

// The stress analysis of a bed (any stage file with bonds). `previous` is the previous layer's stress file
// (nullptr: the first). Throws lpbf::Error for a bed with no bonds, a previous file that is not a stress file, or
// an equilibrium that fails.
StressResult stress(const io::StageFile& bed, const io::StageFile* previous, const StressOptions& options);

// A bonded block of a powder: geometric deposit between walls, the particles whose centres lie in `size` (well
// inside the walls and below the top), every touching pair bonded (gap below 1e-3 d50: the fully consolidated
// limit of a part's bond network). Cell volumes: sphere / packing fraction of the block.
struct BondedBlock {
  std::vector<Vec3> position;
  std::vector<double> radius, volume;
  std::vector<std::array<std::uint32_t, 2>> bonds;
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();
  double packing = 0.0;
};
BondedBlock bonded_block(const physics::SizeDistribution& psd, const Vec3& size, std::uint64_t seed);

// The block as a calibration / test sample with the model's parameters.
mechanics::Sample block_sample(const BondedBlock& block, const mechanics::ModelParameters& parameters);

// Calibrates the model for a powder (its diameters) and material on a bonded block of 14 × 10 × 10 median
// diameters; cached in `cache_dir` (empty: no cache) under a key of the inputs.
mechanics::Calibration calibrate_for_powder(const std::vector<double>& diameters, const physics::Material& material,
                                            std::uint64_t seed, const std::string& cache_dir, bool* from_cache);

// The calibration as JSON text (the stress file's /mechanics/calibration) and back; throws lpbf::Error.
std::string calibration_json(const mechanics::Calibration& c);
mechanics::Calibration calibration_from_json(const std::string& text, const std::string& where);

}  // namespace lpbf::stages
