// The bonded-particle body of the stress stage: particles joined by central springs, with a many-body
// volumetric term, under a thermal strain; elastic or elastic–perfectly-plastic; solved for static equilibrium.
//
// Model (docs/stress.md):
//  - Springs join every pair of particles within two bonds of each other (the bonds themselves and the
//    bonds' neighbours): the beds lpbf builds have 5.8–5.9 touching neighbours per particle, below the 6 that
//    central forces need for rigidity (Maxwell's count), and a part's bond graph fewer (about 4.3); springs that
//    reach second neighbours make the network rigid (coordination ~15–20). Stiffness from the affine estimate
//    k = 6 E V / Σ ℓ² (the starting point, written per particle: k_ij = 6 E (V_i/S_i + V_j/S_j),
//    S_i = Σ ℓ² over i's springs), times a calibrated factor.
//  - A central-spring network obeys the Cauchy relation λ = μ (ν = 1/4). A volumetric term per particle,
//    ½ K_v V_i (ε_v,i − 3 ε_th,i)², with ε_v,i the trace of the least-squares displacement gradient over i's
//    bonded neighbours (exact for linear fields, zero for rigid rotations), adds K_v to λ only and reaches
//    ν ∈ [1/4, 1/2). J2 plasticity is volume-preserving, so the volumetric term stays elastic.
//  - Thermal strain per particle ε_th,i = α (T_i − T_ref,i); a spring's rest length is ℓ (1 + ½(ε_th,i + ε_th,j))
//    plus its inelastic offset: ℓ₀(1 + α(T̄ − T_s)) of Leclerc & Chams' next step, stress-free at T_s.
//  - Perfect plasticity per spring (as LAMMPS' bpm/spring/plastic): past a yield elongation c_y σ_y(T̄)/E · ℓ the
//    rest length follows the spring.
//  - Equilibrium: the convex incremental energy minimised by nonlinear conjugate gradients (Polak–Ribière+) with
//    exact line searches, preconditioned by the Cholesky factor of the elastic stiffness (CHOLMOD, else
//    incomplete Cholesky); prescribed displacements eliminated.
#pragma once
#include <Eigen/Geometry>  // cross products
#include <Eigen/SparseCore>
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "particles/neighbours.hpp"
#include "particles/particles.hpp"

namespace lpbf::mechanics {

// The micro-parameters, as factors of the dense material's E (so one calibration serves any E).
struct ModelParameters {
  double youngs_modulus = 0.0;     // Pa, the material's
  double spring_factor = 1.0;      // c_E: spring stiffness over the affine estimate
  double volumetric_ratio = 0.0;   // K_v / E of the volumetric term
  double yield_factor = 1.0;       // c_y: a spring yields at elongation c_y σ_y(T̄) / E · ℓ
  double fabric_factor = 0.0;      // b: spring stiffness × fabric_weight(b, n), see below
};

// The fabric correction of a deposited packing. Contact normals of a packing poured under gravity lean towards
// the vertical (Oda 1972, Soils Found. 12(1):17; Kanatani 1984, Int. J. Eng. Sci. 22:149: the fabric tensor), so
// the same spring law gives a packing stiffer along z than across (measured on lpbf's packings: E_z / E_xy ≈ 1.18).
// Each spring's stiffness is weighted by w = 1 + b P₂(n_z), P₂(c) = (3c² − 1)/2, with b calibrated so the packing's
// E_z equals its E_x, E_y (the target continuum is isotropic). w > 0 needs −1 < b < 2.
inline double fabric_weight(double b, const Vec3& n) { return 1.0 + b * 0.5 * (3.0 * n.z() * n.z() - 1.0); }

struct Spring {
  std::uint32_t i = 0, j = 0;
  Vec3 n = Vec3::UnitX();  // unit vector i -> j (reference configuration)
  double length = 0.0;     // m
  double stiffness = 0.0;  // N/m
  bool bond = false;       // a bond itself (true) or a second-neighbour spring
};

struct Body {
  std::vector<double> volume;  // m^3, cell volume of each particle
  std::vector<Spring> springs;
  // Volumetric strain operator: ε_v,i = Σ_k g[k] · (u[nb[k]] − u[i]) for k in [vol_start[i], vol_start[i+1]).
  std::vector<std::uint32_t> vol_start, vol_nb;
  std::vector<Vec3> vol_g;
  double volumetric_modulus = 0.0;  // Pa, K_v
  double youngs_modulus = 0.0;      // Pa, the target E (scales the yield elongation)
  double yield_factor = 1.0;
  double fabric_factor = 0.0;       // b of fabric_weight, applied to every spring by set_parameters
  std::size_t size() const { return volume.size(); }
};

// Builds the body: springs over the bond graph's one- and two-bond neighbours (periodic images through box),
// the volumetric operator over each particle's bonds (its two-bond neighbourhood where the bonds alone span
// fewer than three dimensions; none where that fails too).
Body build_body(const std::vector<Vec3>& position, const std::vector<double>& volume, const PeriodicBox& box,
                const std::vector<std::array<std::uint32_t, 2>>& bonds, const ModelParameters& parameters);

// Which particles a central-force network holds: repeatedly drops those with fewer than three one- or two-bond
// neighbours left (chain ends, dimers: free to swing). 1: held.
std::vector<std::uint8_t> held_particles(std::size_t n, const std::vector<std::array<std::uint32_t, 2>>& bonds);

// Connected pieces of the bond graph among the `alive` particles: piece index per particle (-1: not alive), and
// each piece's size.
std::vector<std::int32_t> pieces(std::size_t n, const std::vector<std::array<std::uint32_t, 2>>& bonds,
                                 const std::vector<std::uint8_t>& alive, std::vector<std::size_t>* sizes);

// Rescales an existing body's stiffnesses to new parameters (calibration iterations reuse the geometry).
void set_parameters(Body& body, const ModelParameters& parameters);

// Rescales the springs flagged in `lattice` (both ends on a regular lattice, e.g. the plate) so that the lattice's
// Young's modulus along z is E, without the powder's fabric correction (the lattice is not a poured packing). A
// Bravais lattice deforms affinely, so its stiffness tensor is the sum over one
// interior particle's springs, C = (1/2V) Σ k ℓ² n⊗n⊗n⊗n, plus the volumetric term's K_v δδ; E_z = 1/S_33. The
// factor is found by bisection (the volumetric term is not scaled). Returns it (1 when no interior particle).
double scale_lattice_to_modulus(Body& body, const std::vector<std::uint8_t>& lattice_particle, double E);

// What the solver carries between increments (and the stress stage between layers).
struct State {
  std::vector<Vec3> u;                     // m, displacement of each particle
  std::vector<double> spring_offset;       // m, per spring: stress-free elongation at birth
  std::vector<double> spring_plastic;      // m, per spring: plastic elongation
  std::vector<double> volumetric_offset;   // per particle: stress-free volumetric strain at birth
  void reset(const Body& body);            // zero everything, sized for the body
};

// The load of one equilibrium: thermal strain and temperature per particle, prescribed displacements.
struct Load {
  std::vector<double> thermal_strain;  // ε_th,i
  std::vector<double> temperature;     // K, for the temperature-dependent yield stress
  std::vector<std::array<std::uint8_t, 3>> fixed;  // per particle and axis: displacement prescribed
  std::vector<Vec3> prescribed;                     // m, its value where fixed (empty: zero)
};

struct SolveOptions {
  double tolerance = 1e-8;      // residual force norm over internal force norm
  int max_iterations = 2000;    // nonlinear CG steps (one preconditioner solve and one line search each)
  std::function<double(double)> yield_stress;  // Pa at T (K); empty: elastic
  bool elastic_predictor = true;               // plastic: start from the elastic solution of the same load
};

struct SolveReport {
  int iterations = 0;             // nonlinear CG steps, the elastic predictor's included
  long residual_evaluations = 0;  // internal-force evaluations
  long line_search_evaluations = 0;  // energy derivatives along a search direction
  std::string preconditioner;     // "cholmod" (complete Cholesky), "incomplete-cholesky" or "jacobi"
  double residual = 0.0;  // final relative residual
  bool converged = false;
  std::size_t yielding = 0;  // springs at their yield elongation
};

// The last factorisation an Equilibrium made through it, kept for the next: an Equilibrium whose elastic stiffness
// matrix equals that one to the bit (its pattern and values: the same body on the same supports) takes its factor
// instead of factorising again. In lpbf-stress --part: the part's clamped cooling after the last layer's stress.
class FactorCache {
 public:
  FactorCache();
  ~FactorCache();
  FactorCache(const FactorCache&) = delete;
  FactorCache& operator=(const FactorCache&) = delete;
  std::size_t reused() const { return reused_; }  // factorisations saved so far

 private:
  friend class Equilibrium;
  struct Entry;
  std::unique_ptr<Entry> last_;
  std::size_t reused_ = 0;
};

// The equilibria of one body on one set of supports: the elastic stiffness factorised once (the preconditioner),
// then any number of loads (increments, tensile steps) whose `fixed` is the one given here.
class Equilibrium {
 public:
  Equilibrium(const Body& body, const std::vector<std::array<std::uint8_t, 3>>& fixed, FactorCache* cache = nullptr);
  ~Equilibrium();
  Equilibrium(const Equilibrium&) = delete;
  Equilibrium& operator=(const Equilibrium&) = delete;
  // One equilibrium under `load`, from the state's displacements; commits the plastic elongations. Throws
  // lpbf::Error when the system is singular (a free body without supports), the iteration diverges, or the load's
  // supports are not these.
  SolveReport solve(State& state, const Load& load, const SolveOptions& options) const;

 private:
  friend class FactorCache;
  struct Factor;
  const Body& body_;
  std::vector<std::array<std::uint8_t, 3>> fixed_;
  std::vector<int> dof_;  // each particle axis's free degree of freedom (-1: fixed)
  int nfree_ = 0;
  std::shared_ptr<const Factor> factor_;  // null when every degree of freedom is prescribed
};

// Where a sequence of load increments stands between two of them: the next increment, and the displacement change
// of the last one (the predictor of the next). With the state of the body, all that continues the sequence.
struct IncrementsDone {
  int next = 1;
  std::vector<Vec3> last_step;
};

// A load applied in increments k = 1..steps: set_load(k, load) sets increment k's thermal strain, temperatures
// and prescribed values (not the supports); each is solved from the last converged state plus the previous
// increment's displacement change (a linear predictor); after(k, report) runs after each.
// With `at`, the increments start at at->next (a sequence resumed: `state` and `at` as an earlier call left them)
// and *at follows them. An interrupt (core/interrupt.hpp) seen before an increment calls on_interrupt(*at) with
// the body's state consistent (every earlier increment complete), then throws lpbf::Interrupted.
void solve_increments(const Equilibrium& equilibrium, State& state, Load& load, const SolveOptions& options, int steps,
                      const std::function<void(int, Load&)>& set_load,
                      const std::function<void(int, const SolveReport&)>& after, IncrementsDone* at = nullptr,
                      const std::function<void(const IncrementsDone&)>& on_interrupt = {});

// The elastic stiffness (the Hessian of the incremental energy without yield) on the free degrees of freedom:
// dof[3 i + a] is particle i's axis a's index (-1: prescribed), nfree of them; the lower triangle, with a floor
// of 1e-12 of the mean on the diagonal so that a degree of freedom no spring holds does not break a factorisation.
Eigen::SparseMatrix<double> elastic_stiffness(const Body& body, const std::vector<int>& dof, int nfree);

// One equilibrium on its own (Equilibrium(body, load.fixed).solve(state, load, options)).
SolveReport solve(const Body& body, State& state, const Load& load, const SolveOptions& options);

// Forces on each particle (−∂W/∂u; a fixed particle's is minus its support reaction) with the springs' return
// mapping from the committed plastic state; optionally the trial plastic elongations and which springs yield.
// Returns the norm of the internal forces.
double internal_forces(const Body& body, const State& state, const Load& load, const SolveOptions& options,
                       std::vector<Vec3>& forces, std::vector<double>* plastic_trial = nullptr,
                       std::vector<std::uint8_t>* yielded = nullptr, std::size_t* yielding = nullptr);

// The incremental energy the solver minimises: ½ k e² per spring (k e_y |e_t| − ½ k e_y² past yield,
// from the committed plastic state) plus the volumetric term. Its gradient is −internal_forces.
double incremental_energy(const Body& body, const State& state, const Load& load, const SolveOptions& options);

// Each spring's yield elongation under the load's temperatures, c_y σ_y(T̄)/E · ℓ (infinite when elastic).
std::vector<double> yield_elongations(const Body& body, const Load& load, const SolveOptions& options);

// Elastic elongation of spring s in the state under the thermal strains (before any return mapping).
double spring_elongation(const Body& body, const State& state, const std::vector<double>& thermal_strain,
                         std::size_t s);
// Elastic volumetric strain of particle i.
double volumetric_strain(const Body& body, const State& state, const std::vector<double>& thermal_strain,
                         std::size_t i);

// Per-particle results: stress by the virial over the cell volume (Voigt xx, yy, zz, yz, xz, xy; tension
// positive), von Mises, and the equivalent plastic strain of the springs' plastic elongations (a least-squares
// strain tensor per particle, √(2/3 e':e')).
struct ParticleStress {
  std::vector<std::array<double, 6>> stress;
  std::vector<double> von_mises;
  std::vector<double> plastic_strain;
};
ParticleStress particle_stress(const Body& body, const State& state, const std::vector<double>& thermal_strain);

double von_mises(const std::array<double, 6>& s);

// Supports that remove the six rigid-body modes of a free body and nothing else (3-2-1): the particle nearest
// the centroid fixed in x, y, z; the one farthest from it along x fixed in y and z; the one farthest along y
// fixed in z. Sets load.fixed for them.
void support_free_body(const std::vector<Vec3>& position, Load& load);

// The rigid-body motion (translation + small rotation) closest to u in least squares, subtracted: what is left
// is the distortion.
std::vector<Vec3> remove_rigid_motion(const std::vector<Vec3>& position, const std::vector<Vec3>& u);

// The largest and the root-mean-square length of u with its rigid-body motion removed (0, 0 for no particles).
struct Distortion {
  double max = 0.0, rms = 0.0;  // m
};
Distortion distortion(const std::vector<Vec3>& position, const std::vector<Vec3>& u);

}  // namespace lpbf::mechanics
