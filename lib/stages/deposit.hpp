// Stage "deposit": one powder layer (steps 1 of Leclerc & Chams 2022: sedimentation of spherical particles whose
// sizes follow the real granulometry) on a fresh substrate (layer 1) or on the previous bed (layer k > 1).
//
// Two interchangeable methods (table `deposit_methods` in deposit.cpp):
//  - geometric: sequential drop-and-roll (Visscher & Bolsterli 1972, Nature 239:504; Jodrey & Tory 1979,
//    Simulation 32:1): each sphere is dropped at a random (x, y), falls, rolls down on the spheres it touches
//    (one, then two) until it rests on three (or on the floor) in a statically stable position. No overlaps
//    by construction; no dynamics.
//  - dem: Hertz–Mindlin DEM sedimentation (physics/contact_hertz_mindlin.hpp), velocity Verlet, from a loose
//    non-overlapping cloud above the bed until the kinetic energy per particle falls below a threshold.
//
// Substrate (layer 1): particles with State::substrate on a simple-cubic lattice of spacing `substrate_spacing`,
// by default the powder's D50 by mass (reduced if the smallest powder particle could slip through a lattice hole,
// d_min < (√2−1)·spacing; an explicit spacing that coarse is refused), touching (radius = half the widest of the
// three pitches that fit the box: the narrower overlap slightly), top of the top row at z = 0, `substrate_thickness` deep (rows = round(thickness / spacing), at least one). Each substrate
// particle carries the mass of its lattice cell (density × spacing³), not of its sphere: it stands for a piece of
// the dense plate (so a thermal stage gets the plate's heat capacity). A substrate thickness of 0 gives a bare
// plane at z = 0 instead (the LIGGGHTS comparison scene). `powder = false` writes the fresh substrate alone
// (no powder; layer 1 of thickness 0, top = substrate top = 0): a bare plate for single tracks. Later layers:
// every particle of the input bed is a fixed floor; only the new particles move.
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "io/stage_file.hpp"
#include "physics/contact_hertz_mindlin.hpp"
#include "physics/psd.hpp"
#include "stages/checkpointing.hpp"

namespace lpbf::stages {

struct DemOptions {
  physics::ContactParameters contact;  // softened Young's modulus by default (see contact_hertz_mindlin.hpp)
  double dt = 0.0;                      // s; 0: dt_fraction × Rayleigh time
  double dt_fraction = 0.2;             // default step as a fraction of the Rayleigh time
  double dt_limit_fraction = 0.3;       // a user dt above this fraction of the Rayleigh time is refused...
  bool force = false;                   // ...unless forced (then blow-ups are detected and abort the run)
  double gravity = 9.81;                // m/s², along −z
  double insert_velocity = 0.2;         // m/s, downward, of the inserted cloud
  double insert_packing = 0.1;          // solid fraction of the loose insertion cloud (sets its height)...
  double insert_height = 0.0;           // ...unless this is > 0 (m)
  double insert_gap = 0.0;              // m between the floor's top and the cloud (at least half a diameter)
  double ke_threshold = 1e-15;          // J per particle: settled below this (after the cloud has landed)
  std::int64_t steps = 0;               // > 0: run exactly this many steps (benchmarks), ignore settling
  std::int64_t max_steps = 5'000'000;   // give up (error) if not settled by then
  std::int64_t history_every = 1000;    // KE sample interval, steps
  double skin = 0.0;                    // Verlet skin, m; 0: 0.3 × smallest diameter
  double max_overlap = 0.05;            // abort when an overlap exceeds this fraction of the smaller diameter
  // Sleeping (as rigid-body engines do): a moving particle whose speed and spin speed r|w| stay below sleep_speed,
  // resting on sleep_contacts touching partners, for sleep_checks checks in a row, sleep_every steps apart, is frozen
  // (velocity zero, not integrated; the pairs of two sleepers are not evaluated) until a contact partner moves
  // against it faster than wake_factor x sleep_speed. 0: never (every particle integrated every step).
  double sleep_speed = 0.0;             // m/s
  int sleep_checks = 8;
  int sleep_contacts = 3;               // touching partners a sleeper rests on (the plane counts)
  int sleep_every = 64;                 // steps
  double wake_factor = 10.0;
  std::function<void(double)> progress;  // called now and then with the fraction done (estimate)
};

enum class DepositMethod { geometric, dem };

struct DepositOptions {
  DepositMethod method = DepositMethod::geometric;
  physics::SizeDistribution psd;
  double extent_x = 1e-3, extent_y = 1e-3;  // m, lateral size of a fresh scene
  bool periodic = true;                     // lateral boundaries: periodic, or walls
  double layer_thickness = 1e-4;            // m
  double substrate_thickness = 1e-4;        // m (layer 1 only); 0: bare plane at z = 0
  double substrate_spacing = 0.0;           // m, lattice spacing (layer 1 only); 0: substrate_spacing(psd)
  bool powder = true;                       // false: no powder, the fresh substrate alone (layer 1 only)
  std::uint64_t seed = 1;
  std::size_t count = 0;         // particles to deposit; 0: enough to fill the layer plus `overfill`
  double overfill = 0.5;         // powder above the layer top, as a fraction of the layer thickness
  double fill_packing = 0.58;    // packing fraction assumed when estimating the count
  double density = 7950.0;       // kg/m³ (316L near room temperature; lpbf-deposit takes it from --material)
  double temperature = 300.0;    // K, of new particles
  std::int32_t species = 0;
  double contact_tolerance = 1e-3;  // gap / mean diameter below which two particles count as touching
  std::array<double, 2> bulk_band{0.0, 0.0};  // z range for the bulk packing fraction; {0,0}: automatic
  DemOptions dem;
  Checkpointing checkpoint;  // an interrupted loop's state handed over / taken back (stages/checkpointing.hpp)
};

// Figures of a bed (reported by deposit and scrape).
struct BedMetrics {
  std::size_t count = 0;       // particles in the bed
  std::size_t layer_count = 0; // particles of the current layer
  double layer_packing = 0.0;  // solid fraction of all particles in [layer bottom, layer top]
  double bulk_packing = 0.0;   // solid fraction in bulk_band
  std::array<double, 2> bulk_band{0.0, 0.0};
  double coordination = 0.0;   // mean number of contacts of the current layer's particles
  double max_overlap = 0.0;    // largest overlap / smaller diameter over all pairs involving the current layer
  double surface = 0.0;        // powder surface: top of the highest D50/4 bin with solid fraction >= 0.3
  std::vector<std::array<double, 2>> profile;  // (z centre of bin, solid fraction)
};

struct DemHistory {
  std::vector<std::int64_t> step;
  std::vector<double> time;              // s
  std::vector<double> kinetic_energy;    // J, total of the moving particles
};

struct DepositResult {
  io::StageFile bed;
  BedMetrics metrics;
  std::size_t deposited = 0;
  std::size_t substrate_particles = 0;  // of a fresh substrate (layer 1), 0 otherwise
  double substrate_spacing = 0.0;       // m, lattice spacing used for a fresh substrate (0: none made)
  double wall_time = 0.0;      // s, of the deposition itself
  double cpu_time = 0.0;       // s, processor time of the deposition (the machine may be shared)
  double dt = 0.0;             // DEM time step used, s
  double rayleigh_time = 0.0;  // s
  std::int64_t steps = 0;      // DEM steps run
  bool settled = false;
  double bytes_per_particle = 0.0;  // DEM state
  std::size_t asleep = 0;           // DEM sleeping: asleep at the end, fell asleep, woken (DemOutcome)
  std::int64_t sleeps = 0, wakes = 0;
  std::size_t stuck = 0;       // geometric: spheres placed after the event limit (still non-overlapping)
  DemHistory history;
  std::vector<double> diameters;  // of the deposited particles
};

// Deposits one layer. `previous` may be null (fresh substrate, layer 1). Throws lpbf::UsageError for a
// refused option (a dt above the limit, a substrate spacing the powder slips through or the thickness cannot
// hold, no powder on a previous bed), lpbf::Error for a run that blew up or did not settle.
DepositResult deposit(const io::StageFile* previous, const DepositOptions& options);

// Building blocks, exposed for tests and for scrape.
// Substrate lattice (see the header comment): nx × ny × nz cells (the lateral spacing adjusted to fit the box
// exactly), one particle of the cell's mass (density × cell volume) at each cell centre.
Particles make_substrate(const io::Box& box, double thickness, double spacing, double density, double temperature);
// Default lattice spacing: D50 by mass, reduced so the smallest particle cannot slip through a lattice hole.
double substrate_spacing(const physics::SizeDistribution& psd);
// The slip-through rule: a sphere of diameter d passes between four touching lattice spheres of spacing s when
// d < (√2 − 1) s.
bool slips_through(double d, double spacing);

// Solid fraction of all particles in the slab z0 <= z <= z1 (exact sphere–slab volumes; lateral area of the box).
double slab_packing(const Particles& p, const io::Box& box, double z0, double z1);

// Mean coordination of the selected particles and the largest overlap / smaller diameter of pairs involving them.
struct ContactFigures {
  double coordination = 0.0;
  double max_overlap = 0.0;
};
ContactFigures contact_figures(const Particles& p, const io::Box& box, const std::vector<char>& selected,
                               double tolerance);

// All metrics of a bed; `layer_bottom` is the bottom of the current layer (substrate top for layer 1).
BedMetrics bed_metrics(const Particles& p, const io::Box& box, const io::LayerInfo& layer, double layer_bottom,
                       std::array<double, 2> bulk_band, double contact_tolerance, double bulk_margin);

// The geometric method alone: drops `diameters` (in order) onto `floor`; returns the new particles' centres.
struct GeometricStats {
  std::size_t stuck = 0;
};
std::vector<Vec3> drop_and_roll(const Particles& floor, const io::Box& box, double floor_z,
                                const std::vector<double>& diameters, std::uint64_t seed, GeometricStats* stats,
                                const Checkpointing* checkpoint = nullptr);

// The DEM method alone: sediments `diameters` onto `floor` (fixed) from a loose cloud; returns the new particles.
struct DemOutcome {
  std::vector<Vec3> position, velocity;
  double dt = 0.0, rayleigh_time = 0.0;
  std::int64_t steps = 0;
  bool settled = false;
  double bytes_per_particle = 0.0;
  // Sleeping (DemOptions::sleep_speed): particles asleep at the end, times a particle fell asleep, was woken.
  std::size_t asleep = 0;
  std::int64_t sleeps = 0, wakes = 0;
  DemHistory history;
};
DemOutcome sediment(const Particles& floor, const io::Box& box, double floor_z, const std::vector<double>& diameters,
                    double density, const DemOptions& options, std::uint64_t seed,
                    const Checkpointing* checkpoint = nullptr);

}  // namespace lpbf::stages
