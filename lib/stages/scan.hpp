// lpbf-scan's stage: the laser follows one layer of the scan path over a scraped (or cooled) bed; its energy
// enters through the Gusarov 2009 volumetric source on powder and a surface absorptivity on dense or molten
// material (lib/stages/heat_source.*); heat is conducted through the particle network (lib/stages/thermal.*,
// Haddad et al. 2021); latent heat by enthalpy or apparent heat capacity; the exposed surface radiates and
// evaporates (lib/physics/surface_loss.hpp); a particle that reaches the liquidus is molten and bonds with its
// molten or dense neighbours (contacts only, not rattler links); a molten particle below the solidus is
// consolidated; melt pools are measured as experiments measure them (lib/stages/melt_pool.*).
// No I/O: snapshots and progress go through callbacks.
//
// Modelling choices (docs/tools/lpbf-scan.md, with the measurements behind them):
//  - contact radius of touching powder a = contact_radius_ratio · min(R_i, R_j) (geometric beds have zero
//    overlap; an overlap gives a² = R* δ when larger), default 0.02;
//  - substrate particles (State::substrate) sit on a simple cubic lattice of spacing d: heat mass ρ d³, pipes
//    G = k d (k_eff = G/d exactly);
//  - bonds and substrate–consolidated links: pipes G = s k (r_i + r_j)²/ℓ, s = c π/z, so the consolidated packing
//    (which keeps its spheres' heat capacity φρc) conducts φ k: the bulk's diffusivity;
//  - absorption: Gusarov's q(0) − q(λ) in unmelted powder, q(λ) under it, A (dense) where the powder has melted.
#pragma once
#include <algorithm>
#include <array>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "io/scan_path.hpp"
#include "io/stage_file.hpp"
#include "physics/material.hpp"
#include "stages/checkpointing.hpp"
#include "stages/heat_source.hpp"
#include "stages/lumping.hpp"
#include "stages/melt_pool.hpp"
#include "stages/thermal.hpp"

namespace lpbf::stages {

// What the scan needs of the material (built from physics::Material by scan_material()).
struct ScanMaterial {
  std::string name;
  thermal::Properties properties;
  double density = 0.0;              // kg/m³ at room temperature, for the substrate cells
  double powder_reflectivity = 0.7;  // Gusarov's rho
  double absorptivity = 0.3;         // of the dense solid and the melt at the laser wavelength
  double emissivity = 0.0;           // total hemispherical, for the surface's radiation
  double boiling = 0.0;              // K at 1 atm
  double vaporisation_heat = 0.0;    // J/kg (0: no evaporation data)
  double molar_mass = 0.0;           // kg/mol
  double property_limit = 1e300;     // K: properties are held constant above (the fits' stated range)
  double melt_conductivity_factor = 1.0;
  // Melt anisotropy γ >= 1: a link whose both ends are molten conducts times 1 − (1 − 1/γ) n_z² (n its direction),
  // so the melt conducts across γ times more than down: the sideways heat transport of the melt's Marangoni flow
  // (the anisotropic enhanced conductivity of Safdar et al. 2013, Appl. Math. Model. 37:1187); 1: isotropic.
  double melt_anisotropy = 1.0;
  // Recoil conductivity factor F_v >= 1: above boiling the melt conducts times 1 + (F_v − 1) s(T), s the recoil
  // share 1 − p_a/p_sat(T) (physics::recoil_share): the heat the recoil-pressure-driven flow carries from the
  // hottest spot into the pool instead of evaporating it (Semak & Matsunawa 1997, J. Phys. D 30:2541); 1: none.
  double recoil_conductivity_factor = 1.0;
};

// Tabulates the material's k(T), c(T), enthalpy (lib/stages/scan_material.cpp). melt_conductivity_factor f
// multiplies the conductivity of the melt (1 + (f − 1) f_l(T), f_l the liquid fraction): the usual stand-in of
// conduction models for the heat the melt's Marangoni flow carries (e.g. Lampa et al. 1997, J. Phys. D 30:1293;
// Kamath 2016, Int. J. Adv. Manuf. Technol. 86:1659); 1: none.
// melt_anisotropy and recoil_conductivity_factor: ScanMaterial's.
ScanMaterial scan_material(const physics::Material& material, double melt_conductivity_factor = 1.0,
                           double melt_anisotropy = 1.0, double recoil_conductivity_factor = 1.0);

using FaceCondition = thermal::FaceCondition;
using FaceConditions = thermal::FaceConditions;  // -x, +x, -y, +y, -z, +z

// Parses one --bc value into faces: "+x=fixed:303K", "-z=convective:20W/m^2/K:303K", "top=adiabatic".
// Throws lpbf::UsageError naming the problem.
void parse_face_condition(const std::string& text, FaceConditions& faces);

struct Snapshot {
  double time = 0.0;
  std::size_t index = 0;
  const io::StageFile* bed = nullptr;  // temperatures, state, peak temperature, bonds at `time`
};

struct ScanOptions {
  int layer = 0;                        // layer of the path to scan; 0: the bed's layer index
  std::optional<double> power, speed;   // override the path's exposure power (W) / speed (m/s)
  SourceModel source = SourceModel::gusarov;
  thermal::Latent latent = thermal::Latent::enthalpy;
  thermal::Scheme scheme = thermal::Scheme::explicit_euler;
  double spot_radius = 30e-6;           // m: Gusarov profile radius R / Gaussian 1/e² radius w
  std::optional<double> extinction;     // 1/m; default from porosity and size
  std::optional<double> reflectivity;   // default: material
  std::optional<double> absorptivity;   // dense solid and melt; default: the material's
  std::optional<double> powder_absorptivity;  // surface Gaussian on powder; default: Gusarov q(0)
  bool collapse_melt = true;            // the beam meets molten powder at the dense surface under it
  bool capture_reflection = false;      // the powder around the pool catches what the melt reflects (heat_source.hpp;
                                        // off: measured, docs/validation/meltpool.md)
  bool evaporation = true;              // Hertz–Knudsen–Langmuir evaporation from the exposed surface
  bool radiation = true;                // ε σ (T⁴ − T_amb⁴) from the exposed surface
  double ambient_temperature = 303.0;   // K, of the chamber (radiation)
  double min_track_length = 0.0;        // m: exposures shorter than this are not measured as tracks; 0: 4 R
  double contact_radius_ratio = 0.02;
  double neighbour_gap = 0.01;          // links between particles closer than this × d50
  double time_step = 0.0;               // s; 0: automatic
  double safety = 0.9;
  double source_resolution = 0.1;       // Δt <= this × R / v while exposing
  double cool_time = 0.0;               // s, integrated after the path ends
  FaceConditions faces{};
  bool active_region = false;
  double active_margin = 0.0;           // m around the beam; 0: 2R + 3 d50
  double active_threshold = 1.0;        // K: a particle is "hot" while |T - T_0| exceeds this
  double active_depth = 0.0;            // m below the reference plane the beam's window reaches; 0: the whole depth
  // Multirate far field: active particles without a source whose own explicit bound is at least this many steps'
  // are integrated together in catch-up steps (scan.cpp, ActiveRegion); 1: every active particle every step.
  int active_far_steps = 1;
  // Far tiers: tier t (1 … this) holds the far particles whose bound is at least active_far_steps^t steps', each
  // tier caught up at its own bound.
  int active_far_tiers = 1;
  // The active region's subsets are rebuilt at least every this many steps (a particle that became hot as an
  // endpoint of the core's links joins the core then; the beam's moves and switches rebuild them too).
  int active_rebuild_steps = 10;
  // Cooling (lpbf-cool): the laser stays off; the bed is integrated for `max_time`, or until every particle
  // is at or below `stop_temperature` + `stop_tolerance` when stop_temperature > 0. Implicit steps then grow
  // geometrically while the temperatures change slowly (a long dwell in a few hundred steps).
  bool laser_off = false;
  double stop_temperature = 0.0;  // K; 0: no stop criterion
  double stop_tolerance = 1.0;    // K
  double max_time = 0.0;          // s, the dwell (laser_off)
  double max_step_change = 50.0;  // K: implicit cooling steps shrink when a step changes a temperature by more
  double cg_tolerance = 1e-8;      // relative residual of each implicit solve (thermal::SolverOptions)
  double solve_temperature_error = 1e-3;  // K: ... tightened until the residual moves no temperature by more
  double iteration_tolerance = 1e-6;      // K: enthalpy passes until one moves no temperature by more
  int threads = 1;                        // threads of the implicit solve (thermal::SolverOptions::threads)
  bool local_bound = false;        // explicit: each particle's own stability bound (thermal::LocalBound), and ...
  double source_heating_per_step = 50.0;  // K: ... steps beyond the table bound's that heat no particle by more than this
  double step_error = 0.0;        // K: local error bound of an implicit cooling step (0: change-limited only)
  double max_step_growth = 2.0;   // with step_error: a cooling step grows by at most this factor
  LumpOptions lump;               // the cooling's far field lumped into cells (implicit cooling only; lumping.hpp)
  std::vector<Vec3> probes;
  double observe_every = 0.0;           // s between observable samples; 0: 1/400 of the scan
  double snapshot_every = 0.0;          // s; 0: none
  std::function<void(const Snapshot&)> on_snapshot;
  std::function<void(double done, double total)> progress;  // simulated time
  // Interrupted, the loop hands its state between two steps to checkpoint.save; given that state back in
  // checkpoint.resume (the same bed, path, material and options), it continues bit for bit (stages/checkpointing.hpp).
  Checkpointing checkpoint;
};

struct EnergyLedger {
  double delivered = 0.0;           // J, ∫ P dt over the bed
  double absorbed_powder = 0.0;     // J, Gusarov's layer share (or the Gaussian's on powder)
  double absorbed_substrate = 0.0;  // J, Gusarov's q(λ) share under the layer
  double absorbed_dense = 0.0;      // J, on dense or molten surface
  double captured_reflection = 0.0; // J, of absorbed_powder: reflected by the melt, caught by the powder walls
  double integrated = 0.0;          // J, the sources as the solver integrated them
  double stored_sensible = 0.0;     // J
  double stored_latent = 0.0;       // J
  double boundary_loss = 0.0;       // J, through the faces
  double radiation = 0.0;           // J, radiated by the exposed surface
  double evaporation = 0.0;         // J, carried off by evaporation
  double absorbed() const { return absorbed_powder + absorbed_substrate + absorbed_dense; }
  template <class Archive>
  void transfer(Archive& a) {  // a checkpoint's (core/bytes.hpp)
    a(delivered), a(absorbed_powder), a(absorbed_substrate), a(absorbed_dense), a(integrated), a(stored_sensible);
    a(stored_latent), a(boundary_loss), a(radiation), a(evaporation), a(captured_reflection);
  }
  double lost() const { return boundary_loss + radiation + evaporation; }
  // |integrated − stored − lost| / scale: what the solver did with what it was given.
  double conservation_error() const;
  // |absorbed − integrated| / scale: power the source handed out that the solver never integrated.
  double source_error() const;
  double relative_error() const { return std::max(conservation_error(), source_error()); }
  // scale = max(delivered, |stored|, lost): a cooling with the laser off is checked too.
  double scale() const;
};

// Per exposed track (an exposure segment at least min_track_length long).
struct TrackMeasure {
  io::Vec2 from, to;
  double width = 0.0, depth = 0.0, length = 0.0;  // m: quasi-steady (medians, melt_pool.hpp)
  std::size_t sections = 0, length_samples = 0;
  bool depth_reaches_bottom = false;
};

struct ScanResult {
  io::StageFile bed;
  EnergyLedger ledger;
  double max_temperature = 0.0;      // K, over this scan (not earlier layers' peaks)
  double melt_pool_length = 0.0;     // m, largest over the scan of the connected pool under the beam
  double melt_pool_width = 0.0;      // m, at the reference plane
  double melt_pool_depth = 0.0;      // m below the reference plane
  double final_melt_pool_length = 0.0, final_melt_pool_width = 0.0, final_melt_pool_depth = 0.0;
  double reference_plane = 0.0;      // m, the original substrate surface (bottom of the current layer)
  std::vector<TrackMeasure> tracks;
  TrackMeasure track_median;         // medians of width, depth and length over the tracks (zeros if none)
  double absorbed_power_scatter = 0.0;  // relative standard deviation of absorbed/delivered power over exposing steps
  double powder_share = 0.0;         // share of the delivered energy that fell on powder
  double property_limit = 0.0;       // K, top of the material fits' range
  std::vector<std::string> warnings;
  double absorptance_model = 0.0;    // Gusarov q(0) of the layer (0: no powder layer)
  double dense_absorptivity = 0.0;   // A used on dense and molten surface
  double substrate_share_model = 0.0;  // Gusarov q(λ)
  double optical_thickness = 0.0;    // λ
  double extinction = 0.0;           // β, 1/m
  double porosity = 0.0;
  double time_step = 0.0;            // s (explicit: the step used while exposing)
  double scan_time = 0.0;            // s
  double scanned_length = 0.0;       // m, exposed path length
  std::size_t steps = 0, links = 0, bonds_formed = 0, melted = 0;
  double mean_active_particles = 0.0;  // integrated every step (the near part)
  double mean_far_particles = 0.0;     // in the far part's catch-up steps (multirate), per catch-up
  std::size_t far_catch_ups = 0;       // of all far tiers
  std::size_t far_steps_taken = 0;     // explicit steps of the catch-ups (a catch-up is split to its particles' bound)
  std::size_t active_rebuilds = 0;    // of the active region's subsets
  double integration_wall_time = 0.0;  // s, the time loop only
  thermal::Solver::ImplicitWork implicit;  // the implicit steps' passes and CG iterations (cooling)
  std::size_t implicit_unknowns = 0;       // the implicit solve's unknowns: particles, fewer where lumped
  std::size_t lumped_groups = 0, lumped_particles = 0;
  std::vector<std::size_t> probe_particles;
  double simulated_time = 0.0;     // s, integrated in all
  bool reached_stop_temperature = false;  // laser_off with stop_temperature: reached before max_time
  double time_to_stop_temperature = 0.0;  // s, when the hottest particle crossed it (interpolated in the step)
};

// A bed lpbf-scan takes: scraped, cooled, or a bare plate (a deposit of thickness 0, nothing to scrape).
bool scannable(const io::StageFile& bed);

ScanResult scan(const io::StageFile& bed, const io::LaserPath& path, const ScanMaterial& material,
                const ScanOptions& options);

}  // namespace lpbf::stages
