// Heat conduction on a particle network, shared by lpbf-scan and lpbf-cool (independent of the laser):
//   C_i dT_i/dt = Σ_j G_ij (T_j - T_i) + Σ_baths G_ib (T_b - T_i) + Q_i          (Haddad et al. 2021)
// with G_ij = g_ij (k(T_i) + k(T_j))/2: the geometry factor g (m) comes from lib/physics/conduction.hpp
// (2a for a contact, pi r_p^2/d for a pipe), k(T) from the material. Boundary conditions are baths coupled
// to a particle: G_ib = g_b k(T_i) + h_b (fixed temperature through a half cell: g_b = A/δ; convection: h_b =
// h A). Latent heat by apparent heat capacity or enthalpy (lib/physics/latent_heat.hpp).
// Integrators: explicit Euler with Δt <= safety · min_i C_i / Σ_j G_ij (bound with the largest k and the
// smallest sensible c of the table, so it holds at every temperature), and backward Euler (conductances
// lagged, Jacobi-preconditioned conjugate gradients on the SPD system, matrix-free on the links' rows, on one or
// more threads (SolverOptions::threads); enthalpy by the Voller–Swaminathan linearised update) for long steps.
// Any non-finite or runaway temperature throws lpbf::Error (the tool then writes nothing).
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <unordered_set>
#include <vector>

#include "core/team.hpp"
#include "io/stage_file.hpp"
#include "physics/latent_heat.hpp"
#include "physics/surface_loss.hpp"

namespace lpbf::thermal {

// Tabulated properties of one material: k(T), sensible c(T), and h(T) with the latent heat.
struct Properties {
  physics::EnthalpyTable enthalpy;
  double t_min = 200.0, dt = 1.0;
  std::vector<double> k_table, c_table;
  double k_max = 0.0, c_min = 0.0;

  double conductivity(double T) const {
    double u = (T - t_min) / dt;
    if (u <= 0.0) return k_table.front();
    const auto s = static_cast<std::size_t>(u);
    if (s + 1 >= k_table.size()) return k_table.back();
    u -= static_cast<double>(s);
    return k_table[s] + u * (k_table[s + 1] - k_table[s]);
  }
  double specific_heat(double T) const;           // sensible, J/kg/K
  double apparent_specific_heat(double T) const;  // + L df_l/dT
  const physics::MeltingRange& melt() const { return enthalpy.melt(); }
};

// Properties from functions of T on [t_min, t_max] (clamped outside) with step dT.
Properties make_properties(const std::function<double(double)>& conductivity,
                           const std::function<double(double)>& specific_heat, const physics::MeltingRange& melt,
                           double t_min = 200.0, double t_max = 12000.0, double dT = 1.0);
// Constant k and c (tests, closed forms).
Properties constant_properties(double conductivity, double specific_heat, const physics::MeltingRange& melt,
                               double t_min = 200.0, double t_max = 12000.0);

struct Network {
  std::vector<std::uint32_t> li, lj;  // links (i < j not required)
  std::vector<double> g;              // m; G = g (k_i + k_j)/2
  std::vector<double> heat_mass;      // kg; C_i = heat_mass_i c(T_i) (a continuum cell carries rho d^3)
  std::vector<std::uint32_t> bath_particle;
  std::vector<double> bath_g, bath_h, bath_temperature;  // G = bath_g k(T_i) + bath_h (W/K), T_b (K)
  // Exposed surface: particle and its exposed area (m²), where radiation and evaporation leave the bed.
  std::vector<std::uint32_t> surface_particle;
  std::vector<double> surface_area;

  std::size_t size() const { return heat_mass.size(); }
  std::size_t links() const { return li.size(); }
  std::uint32_t add_link(std::uint32_t i, std::uint32_t j, double geometry) {
    li.push_back(i);
    lj.push_back(j);
    g.push_back(geometry);
    return static_cast<std::uint32_t>(g.size() - 1);
  }
  void add_bath(std::uint32_t i, double geometry, double h, double temperature) {
    bath_particle.push_back(i);
    bath_g.push_back(geometry);
    bath_h.push_back(h);
    bath_temperature.push_back(temperature);
  }
};

enum class Latent { apparent, enthalpy };
enum class Scheme { explicit_euler, implicit_euler };

struct SolverOptions {
  Latent latent = Latent::enthalpy;
  Scheme scheme = Scheme::explicit_euler;
  double safety = 0.9;                   // fraction of the explicit stability bound
  double divergence_temperature = 1e5;   // K: above this (or non-finite, or <= 0) the run has diverged
  double cg_tolerance = 1e-8;            // relative residual of the implicit solve (the ledger is exact at any)
  double solve_temperature_error = 1e-3;  // K: ... and tighter until the residual moves no T by more than this
  // Explicit scheme: the bound from each particle's own temperature (LocalBound below) instead of the table's
  // largest k and smallest c over every temperature; band: how far a particle's temperature may move before its
  // entry is recomputed.
  bool local_bound = false;
  double local_bound_band = 300.0;       // K
  int max_iterations = 30;               // enthalpy linearisation passes per implicit step
  // The implicit step's conjugate gradients on this many threads (its product and vector passes split by rows;
  // the sums combined in a fixed order, so a given count gives the same answer every run). 1: serial, the
  // arithmetic of the single-threaded solver exactly.
  int threads = 1;
  double iteration_tolerance = 1e-6;     // K
  physics::SurfaceLossModel surface;     // radiation and evaporation from Network::surface_* (off by default)
};

// A part of the network to integrate (active region): `particles` must hold every endpoint of `links`
// and `baths` and every particle with a source; the rest keep their temperature.
struct Subset {
  std::vector<std::uint32_t> particles, links, baths, surfaces;
};

// The explicit update's positivity (maximum-principle) condition from the particles' own state:
//   Δt ≤ safety · min_i m_i c_lo(T_i) / (Σ_j g_ij (k_hi(T_i) + k_hi(T_j))/2 + Σ_b (g_b k_hi(T_i) + h_b)),
// k_hi and c_lo the largest k and the smallest sensible c within ±band of the temperature a particle had when its
// entry was computed. The update lags k and c at the start of a step (Solver::step_explicit), so this is the bound
// of the scheme as it runs, at every temperature the entry covers; an entry is recomputed (with its neighbours')
// once its particle's temperature leaves the band, and the minimum is kept in a tournament tree (O(log n) an
// update). Against the table bound (k_max and c_min of the whole table) it is larger by c(T)/c_min · k_max/k(T):
// cold 316L powder next to a melt whose k the melt conductivity factor raises. (The latent heat only makes the
// enthalpy update more stable: dT/dh is smaller in the melting range.)
class LocalBound {
 public:
  void build(const Network& net, const Properties& props, const std::vector<double>& T, double band);
  double min() const { return tree_.empty() ? std::numeric_limits<double>::infinity() : tree_[1]; }
  // Particle i's own entry: m_i c_lo / Σ G at k_hi (s; before the safety factor).
  double of(std::size_t i) const { return tree_[tree_.size() / 2 + i]; }
  // Particle i at temperature T has left the band its entry covers (the entry needs moved()).
  bool left_band(std::size_t i, double T) const { return std::abs(T - Tref_[i]) > band_; }
  // Particle i's temperature left its band: its entry and its neighbours' from T.
  void moved(std::uint32_t i, const std::vector<double>& T);
  // Link l's geometry factor changed (a bond formed): the entries of its two ends.
  void link_changed(std::size_t l);
  // The entries as the steps left them, for a checkpoint (core/bytes.hpp); the tables are made again by build().
  template <class Archive>
  void transfer(Archive& a) {
    a.label("local bound");
    a.list(Tref_), a.list(khi_), a.list(clo_), a.list(tree_);
  }

 private:
  std::array<std::size_t, 2> cells(double T) const;  // the two property-grid points around T (clamped)
  double k_hi(double T) const;
  double c_lo(double T) const;
  void refresh(std::uint32_t i);  // entry i from khi_, the links and the baths
  const Network* net_ = nullptr;
  double band_ = 0.0, t_min_ = 0.0, dT_ = 1.0;
  std::vector<double> khi_table_, clo_table_;
  std::vector<std::uint32_t> adj_start_, adj_nb_, adj_link_;
  std::vector<double> Tref_, khi_, clo_, bath_g_, bath_h_, tree_;
};

// The implicit step's far field lumped (lpbf-cool: the cold powder and plate away from the part, Solver::set_lumping).
// The particles of a group share one unknown in the solve, whose heat capacity is the sum of theirs; a link between
// two unknowns conducts w G with w = ℓ·L/|L|² (ℓ the link's branch, L the difference of the two unknowns'
// centroids; at least 0): under a uniform gradient along L the lumped link carries the flux the particle link
// carries (the affine estimate), so the coarse cells keep the conductivity; links inside a group drop out. A step's
// enthalpy change of a group is shared by its members per kg, so the energy is exact.
struct Lumping {
  std::vector<std::int32_t> group;  // per particle: its group (0 .. groups-1), or -1 (its own unknown)
  std::vector<double> link_weight;  // per link: w; 1 where both ends are their own unknowns
  std::size_t groups = 0;
};

class Solver {
 public:
  Solver(const Network& network, const Properties& properties, std::vector<double> initial_temperature,
         SolverOptions options);

  // safety · min_i C_i/Σ_j G_ij (k_max, c_min; with SolverOptions::local_bound, LocalBound's); infinity for a
  // network without links or baths.
  double stable_time_step() const;
  // The table bound over the particles of `active` only (those the step integrates): the bound the explicit scheme
  // needs when only they are updated (without the local bound; with it, stable_time_step()). O(active).
  double stable_time_step(const Subset& active) const;
  // The table bound (safety · min_i C_i/Σ_j G_ij at k_max, c_min) whichever bound the explicit scheme uses.
  double table_time_step() const { return stable_dt_; }
  // Particle i's own bound: safety · C_i/Σ_j G_ij (LocalBound's entry with the local bound, else at k_max, c_min).
  double particle_time_step(std::size_t i) const;
  // dt on `part` alone, without sources and without advancing time(), in as many equal explicit steps as the
  // smallest own bound of its particles needs: the catch-up of an active region's far part (stages/scan.cpp), whose
  // links the steps of the near part left out. Returns the number of steps.
  int step_far(double dt, const Subset& part);
  // Advances by dt with sources Q (W per particle; empty: none). Throws lpbf::UsageError for an explicit dt
  // above the stability bound, lpbf::Error on divergence. `active` (explicit only) restricts the update.
  void step(double dt, const std::vector<double>& Q, const Subset* active = nullptr);
  // The implicit steps' unknowns from here on (Lumping above; empty: one per particle). Throws lpbf::Error for a
  // lumping that does not fit the network.
  void set_lumping(const Lumping& lumping);
  // The implicit step's unknowns: the particles, or fewer once lumped.
  std::size_t implicit_unknowns() const { return nodes_.size ? nodes_.size : T_.size(); }
  // After the network's g or heat_mass changed: refreshes the cached bound (O(links)).
  void network_changed();
  // After one link's g changed from old_g (a bond formed): updates the bound locally (O(1)).
  void link_changed(std::size_t link, double old_g);

  const std::vector<double>& temperature() const { return T_; }
  double time() const { return time_; }
  double source_energy() const { return source_; }     // J, Σ Q dt
  double boundary_loss() const { return loss_; }        // J, out through the baths
  double radiation_loss() const { return radiation_; }  // J, radiated by the exposed surface
  double evaporation_loss() const { return evaporation_; }  // J, carried off by evaporation
  double stored_energy() const;                         // J, Σ m (h(T) - h(T_0))
  double stored_latent_energy() const;                  // J, Σ m L f_l(T) - initial
  // The same sums over the listed particles only (those an active region ever touched: the others are unchanged).
  double stored_energy(const std::vector<std::uint32_t>& particles) const;
  double stored_latent_energy(const std::vector<std::uint32_t>& particles) const;
  const Properties& properties() const { return props_; }
  // The implicit steps' work: steps, enthalpy passes (one linear solve each) and CG iterations over all of them.
  // Steps whose enthalpy passes ran out (max_iterations) before the linearisation converged, and the largest
  // temperature change (K) the last pass of such a step still made: the scan and cooling reports warn of them.
  struct ImplicitWork {
    long steps = 0, passes = 0, cg_iterations = 0;
    long unconverged_steps = 0;
    double worst_unconverged_change = 0.0;
  };
  const ImplicitWork& implicit_work() const { return work_; }

  // Every member the steps change, for a scan's checkpoint (core/bytes.hpp; Writer or Reader): read back into a
  // solver made from the same network, properties and options, it continues bit for bit where the saved one stood.
  template <class Archive>
  void transfer(Archive& a) {
    a.label("thermal solver");
    a.list(T_), a.list(H_), a.list(k_), a.list(dE_), a.list(gsum_), a.list(seg_), a.list(csr_g_);
    a(time_), a(source_), a(loss_), a(radiation_), a(evaporation_), a(stable_dt_);
    a(work_.steps), a(work_.passes), a(work_.cg_iterations), a(work_.unconverged_steps);
    a(work_.worst_unconverged_change);
    a.list(implicit_previous_T_), a(implicit_previous_dt_);
    local_bound_.transfer(a);
    if constexpr (Archive::reading) {
      const std::size_t n = net_.size();
      for (std::size_t size : {T_.size(), H_.size(), k_.size(), dE_.size(), gsum_.size(), seg_.size()})
        if (size != n) a.fail("its solver holds " + std::to_string(size) + " particles, the bed " + std::to_string(n));
      if (csr_g_.size() != net_.links()) a.fail("its solver's links are not the bed's");
      if (!implicit_previous_T_.empty() && implicit_previous_T_.size() != implicit_unknowns())
        a.fail("its implicit history is not the bed's");
      for (auto s : seg_)
        if (s >= segments_.size()) a.fail("an enthalpy segment out of range");
      if (unpacked_) unpack_segments();
    }
  }

 private:
  void step_explicit(double dt, const std::vector<double>& Q, const Subset* active);
  void surface_losses_explicit(double dt, const Subset* active, double& hi, double& lo, double& sum);
  void step_implicit(double dt, const std::vector<double>& Q);
  // Throws: a non-finite source (Q) named as such, else the divergence of particle i, blamed on the time step.
  [[noreturn]] void diverged(std::size_t i, double value, const std::vector<double>& Q) const;

  const Network& net_;
  const Properties& props_;
  SolverOptions opt_;
  std::vector<double> T_, H_, T0_, H0_, k_, dE_, gsum_;
  // Enthalpy segments with T(h) and k(T) linear on each, and every particle's current segment: the explicit
  // update walks from there (no search, no division).
  struct Segment {
    double h_lo, h_hi;  // walk bounds (infinite at the ends: extrapolation)
    double T_at0, dTdh;  // T = T_at0 + h dTdh on the segment
    double k_at0, dkdh;  // k = k_at0 + h dkdh: independent of T, so the two do not wait on each other
  };
  double advance(std::size_t i, double e_dt, bool enthalpy, double* T, double* k, double* H, const double* inv_m);
  void walk_segment(std::size_t i, double h);  // to the segment that holds h (set_segment)
  std::vector<Segment> segments_;
  std::vector<std::uint32_t> seg_;
  // Each particle's current segment unpacked, as structure of arrays (the full pass reads them in order, so the
  // compiler vectorises its particle update): its bounds, T = seg_T0 + h seg_dT, k = seg_k0 + h seg_dk. Made by
  // the first full pass (unpacked_ then true) and kept by set_segment from then on; an active region's steps,
  // which read the table, never pay for them.
  std::vector<double> seg_lo_, seg_hi_, seg_T0_, seg_dT_, seg_k0_, seg_dk_;
  bool unpacked_ = false;
  void set_segment(std::size_t i, std::uint32_t s) {
    seg_[i] = s;
    if (!unpacked_) return;
    const Segment& S = segments_[s];
    seg_lo_[i] = S.h_lo, seg_hi_[i] = S.h_hi, seg_T0_[i] = S.T_at0, seg_dT_[i] = S.dTdh, seg_k0_[i] = S.k_at0,
    seg_dk_[i] = S.dkdh;
  }
  void unpack_segments() {
    for (auto* v : {&seg_lo_, &seg_hi_, &seg_T0_, &seg_dT_, &seg_k0_, &seg_dk_}) v->resize(seg_.size());
    unpacked_ = true;
    for (std::size_t i = 0; i < seg_.size(); ++i) set_segment(i, seg_[i]);
  }
  std::vector<double> inv_mass_;
  std::vector<std::uint32_t> csr_start_, csr_j_, csr_pos_;  // upper-triangular rows of the links
  std::vector<double> csr_g_;                              // g/2 per CSR entry
  double h0_sum_ = 0.0, latent0_ = 0.0;
  double time_ = 0.0, source_ = 0.0, loss_ = 0.0, radiation_ = 0.0, evaporation_ = 0.0;
  ImplicitWork work_;
  // The implicit step: its link conductances G on the CSR rows (the matrix C/dt + L is never assembled) and its
  // product; and the last step's start temperatures and length (CG starts from their linear extrapolation).
  std::vector<double> implicit_g_;
  double implicit_product(const std::vector<double>& d, const double* x, double* y) const;
  // The rows of the implicit product split among the team's members (SolverOptions::threads > 1): member u owns
  // unknowns [at[u], at[u+1]); what its rows push to later members' unknowns goes to spill[u] (one slot per
  // distinct target[u], slot[u] per entry of its rows), added after the members finish, in member order.
  struct RowSplit {
    std::vector<std::size_t> at;
    std::vector<std::vector<std::uint32_t>> slot, target;
    mutable std::vector<std::vector<double>> spill;  // scratch of each product
    mutable std::vector<double> partial;             // per member: its rows' share of x · y
  };
  std::unique_ptr<Team> team_;
  RowSplit split_;
  void split_rows();  // split_ for nodes_ and the team
  std::vector<double> implicit_previous_T_;  // per unknown
  double implicit_previous_dt_ = 0.0;
  // The implicit step's unknowns (set_lumping): particles, or lumped groups of them.
  struct Nodes {
    std::size_t size = 0;
    std::vector<std::uint32_t> start, member;  // unknown u: its particles member[start[u] .. start[u+1])
    std::vector<std::uint32_t> of;             // per particle: its unknown
    std::vector<double> mass;                  // per unknown, kg
    std::vector<std::uint32_t> csr_start, csr_j;  // upper-triangular rows between unknowns
    std::vector<std::uint32_t> link_entry;        // per link: its CSR entry, or none (inside a group)
    std::vector<double> link_weight;
    static constexpr std::uint32_t none = 0xffffffffu;
  };
  Nodes nodes_;
  Nodes make_nodes(const Lumping& lumping) const;  // throws lpbf::Error for a lumping that does not fit
  // Surface loss of one exposed particle over dt, linearised backward in time (stable for the stiff
  // evaporation term: q / (1 + dt A q'/C)); books radiation_ and evaporation_; returns W.
  double surface_power(std::size_t s, double dt, double heat_capacity);
  double stable_dt_ = 0.0;
  bool local_ = false;          // the explicit scheme with LocalBound
  LocalBound local_bound_;
  std::vector<std::uint32_t> moved_;  // particles that left their band in this step
};

// ---- The conduction network of a bed (lpbf-scan, lpbf-cool): one place for the conductance model.
//  - touching powder: Batchelor–O'Brien G = 2ka, a = contact_radius_ratio · min(R_i, R_j), or √(R* δ) for an
//    overlap δ when larger (lib/physics/conduction.hpp);
//  - substrate (State::substrate, a simple cubic lattice of spacing d = the median substrate–substrate branch):
//    heat mass ρ d³ (its cell, not its sphere), substrate–substrate pipes G = k d (k_eff = G/d exactly);
//  - bonds and substrate–consolidated links: pipes G = s k (R_i + R_j)²/ℓ, s = c π/z from the current layer's
//    coordination z: the consolidated packing conducts φ k (its particles keep their spheres' heat capacity,
//    φ ρ c per volume, so its diffusivity is the bulk's k/(ρc)); c corrects the affine estimate by the value
//    measured on the beds lpbf builds (docs/validation/network_conductivity.md);
//  - faces of the box (not periodic axes): fixed temperature through the half cell ((2R)²/δ for dense
//    particles, a wall contact 2a for powder) or convection h (2R)² (π R² for powder); the top face (+z) acts
//    on the exposed surface (SurfaceGrid), not on the box plane.
//  - the exposed surface: on a grid of square columns, the particle whose sphere is highest over each column's
//    centre; its exposed area is its columns' area (radiation, evaporation, the top face, the laser).

struct FaceCondition {
  enum class Kind { adiabatic, fixed_temperature, convective } kind = Kind::adiabatic;
  double temperature = 303.0;  // K, of the wall or the ambient
  double h = 0.0;              // W/m²/K, convective
};
using FaceConditions = std::array<FaceCondition, 6>;  // -x, +x, -y, +y, -z, +z

struct BedNetworkOptions {
  double contact_radius_ratio = 0.02;  // a/R of touching powder
  double neighbour_gap = 0.01;         // links between particles closer than this × d50
  double isolated_gap = 0.5;           // a particle with no link is linked to its nearest neighbour within this × d50
  double density = 0.0;                // kg/m³: substrate cells, and particles stored without a mass
  double surface_cell = 0.0;           // m, columns of the surface grid; 0: the substrate spacing, at most d50/2
  FaceConditions faces{};
};

// What a link is (the scan turns contacts into pipes when both ends bond; rattler links never bond).
enum class LinkKind : std::uint8_t { contact, rattler, substrate, pipe };

// Square columns over the bed's x, y (periodic axes wrap), and per column the particle seen from above.
struct SurfaceGrid {
  double x0 = 0.0, y0 = 0.0, lx = 0.0, ly = 0.0;
  double cell_x = 1.0, cell_y = 1.0;  // m: whole columns across the domain (lx / nx, ly / ny)
  int nx = 0, ny = 0;
  std::array<bool, 2> periodic{false, false};
  std::vector<std::int64_t> top;        // highest sphere surface over the column centre; -1: none
  std::vector<std::int64_t> dense_top;  // the same among the non-powder particles (substrate, consolidated)
  std::vector<double> dense_height;     // the height of dense_top's sphere over the column centre (-inf: none)
  std::size_t size() const { return top.size(); }
  double centre_x(int i) const { return x0 + (i + 0.5) * cell_x; }
  double centre_y(int j) const { return y0 + (j + 0.5) * cell_y; }
  double column_area() const { return cell_x * cell_y; }
  double half_diagonal() const { return 0.5 * std::hypot(cell_x, cell_y); }
  // The column over the point (x, y), wrapped on periodic axes; -1 off a non-periodic grid.
  std::int64_t column_at(double x, double y) const {
    int i = static_cast<int>(std::floor((x - x0) / cell_x));
    int j = static_cast<int>(std::floor((y - y0) / cell_y));
    if (periodic[0]) i = ((i % nx) + nx) % nx;
    if (periodic[1]) j = ((j % ny) + ny) % ny;
    if (i < 0 || i >= nx || j < 0 || j >= ny) return -1;
    return static_cast<std::int64_t>(j) * nx + i;
  }
  // Calls f(column index, dx, dy) for the columns whose centre lies within r of (cx, cy), with (dx, dy) the
  // column centre minus (cx, cy) (minimum image on periodic axes). Columns outside a non-periodic grid are
  // passed as index -1 (so a caller can count the part of a disc that falls off the bed).
  template <class F>
  void for_columns_within(double cx, double cy, double r, F&& f) const {
    const int i0 = static_cast<int>(std::floor((cx - r - x0) / cell_x));
    const int i1 = static_cast<int>(std::floor((cx + r - x0) / cell_x));
    const int j0 = static_cast<int>(std::floor((cy - r - y0) / cell_y));
    const int j1 = static_cast<int>(std::floor((cy + r - y0) / cell_y));
    const double r2 = r * r;
    for (int j = j0; j <= j1; ++j) {
      const double dy = y0 + (j + 0.5) * cell_y - cy;
      if (dy * dy > r2) continue;
      int jj = j;
      if (periodic[1]) jj = ((j % ny) + ny) % ny;
      for (int i = i0; i <= i1; ++i) {
        const double dx = x0 + (i + 0.5) * cell_x - cx;
        if (dx * dx + dy * dy > r2) continue;
        int ii = i;
        if (periodic[0]) ii = ((i % nx) + nx) % nx;
        const bool inside = ii >= 0 && ii < nx && jj >= 0 && jj < ny;
        f(inside ? static_cast<std::int64_t>(jj) * nx + ii : std::int64_t{-1}, dx, dy);
      }
    }
  }
};

// Height of particle i's sphere over the point (dx, dy) off its axis (its centre height where the point lies
// outside the sphere's disc): what it shows the beam and the chamber there.
inline double sphere_height(const Particles& p, std::size_t i, double dx, double dy) {
  const double r = p.radius[i];
  return p.position[i].z() + std::sqrt(std::max(r * r - dx * dx - dy * dy, 0.0));
}

struct BedNetwork {
  Network network;
  std::vector<LinkKind> link_kind;                   // per link
  SurfaceGrid surface;
  std::vector<double> link_length;                   // m, per link
  std::vector<std::uint32_t> adj_start, adj;         // the links of particle i: adj[adj_start[i] .. adj_start[i+1])
  std::vector<std::uint32_t> adj_nb;                 // the other end of each adj entry's link (no li/lj lookup)
  std::vector<std::vector<std::uint32_t>> baths_of;  // the baths of each particle
  std::vector<std::int32_t> surface_index;           // each particle's entry in Network::surface_*, or -1
  std::vector<std::int64_t> exposed;                 // per surface column: the particle its area belongs to
  // Column `column` now exposes `particle` (molten powder has flowed onto it): the column's area moves to it.
  void expose(std::int64_t column, std::uint32_t particle);
  std::unordered_set<std::uint64_t> bonded;          // bond_key(i, j) of the bonded pairs (by index)
  std::vector<std::uint8_t> in_layer;                // 1: in the current powder layer
  std::size_t layer_particles = 0;
  double layer_top = 0.0, layer_thickness = 0.0;     // m, of the current layer (thickness 0: a bare plate)
  double d50 = 0.0, d32 = 0.0;                       // m: median diameter (non-substrate), Sauter diameter (layer)
  double substrate_spacing = 0.0;                    // m (0: no substrate lattice)
  double solid_fraction = 0.6, coordination = 6.0;   // of the layer (the solid fraction at most max_solid_fraction)
  double measured_solid_fraction = 0.0;              // the layer's particle volume / (area x thickness), unclamped
  static constexpr double max_solid_fraction = 0.95; // Gusarov's extinction 1.5(1-e)/(e d32) needs a porosity e > 0
  double pipe_factor = 1.0;                          // s = c π/z
  std::size_t isolated_linked = 0;                   // rattlers linked to their nearest neighbour
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();         // domain: the box, or the particles' bounds

  static std::uint64_t bond_key(std::uint32_t a, std::uint32_t b) {
    if (a > b) std::swap(a, b);
    return (static_cast<std::uint64_t>(a) << 32) | b;
  }
  std::uint32_t other(std::uint32_t link, std::uint32_t i) const {
    return network.li[link] == i ? network.lj[link] : network.li[link];
  }
  // The geometry factor of a bond (pipe) between i and j at distance `length`.
  double bond_geometry(const Particles& p, std::uint32_t i, std::uint32_t j, double length) const {
    const double d = p.radius[i] + p.radius[j];
    return pipe_factor * d * d / length;
  }
};

// The domain of a bed: its box, or the particles' bounding box when the box is empty.
void bed_domain(const io::StageFile& bed, Vec3& lo, Vec3& hi);

// Throws lpbf::Error for a bond naming a particle the bed does not hold.
BedNetwork build_bed_network(const io::StageFile& bed, const BedNetworkOptions& options);

}  // namespace lpbf::thermal
