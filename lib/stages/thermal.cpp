// Conduction network and its integrators; see thermal.hpp (Haddad et al. 2021; Voller & Swaminathan 1991,
// Numer. Heat Transfer B 19:175, for the linearised enthalpy update of the implicit step).
#include "stages/thermal.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <sstream>
#include <type_traits>

#include "core/error.hpp"
#include "particles/neighbours.hpp"
#include "physics/conduction.hpp"

namespace lpbf::thermal {

double Properties::specific_heat(double T) const {
  double u = (T - t_min) / dt;
  if (u <= 0.0) return c_table.front();
  const auto s = static_cast<std::size_t>(u);
  if (s + 1 >= c_table.size()) return c_table.back();
  u -= static_cast<double>(s);
  return c_table[s] + u * (c_table[s + 1] - c_table[s]);
}

double Properties::apparent_specific_heat(double T) const {
  return physics::apparent_specific_heat(specific_heat(T), melt(), T);
}

Properties make_properties(const std::function<double(double)>& conductivity,
                           const std::function<double(double)>& specific_heat, const physics::MeltingRange& melt,
                           double t_min, double t_max, double dT) {
  Properties p;
  p.t_min = t_min;
  p.dt = dT;
  auto clamped_c = [&](double T) { return specific_heat(std::clamp(T, t_min, t_max)); };
  p.enthalpy = physics::EnthalpyTable(clamped_c, melt, t_min, t_max, dT);
  p.k_max = 0.0;
  p.c_min = std::numeric_limits<double>::infinity();
  for (double T = t_min; T < t_max + 0.5 * dT; T += dT) {
    const double k = conductivity(T), c = specific_heat(T);
    if (!(k > 0.0) || !(c > 0.0)) {
      std::ostringstream m;
      m << "material property not positive at " << T << " K (k = " << k << ", c = " << c << ")";
      throw Error(m.str());
    }
    p.k_table.push_back(k);
    p.c_table.push_back(c);
    p.k_max = std::max(p.k_max, k);
    p.c_min = std::min(p.c_min, c);
  }
  return p;
}

Properties constant_properties(double k, double c, const physics::MeltingRange& melt, double t_min, double t_max) {
  return make_properties([k](double) { return k; }, [c](double) { return c; }, melt, t_min, t_max, 10.0);
}

Solver::Solver(const Network& network, const Properties& properties, std::vector<double> initial_temperature,
               SolverOptions options)
    : net_(network), props_(properties), opt_(options), T_(std::move(initial_temperature)) {
  if (T_.size() != net_.size()) throw Error("thermal solver: temperature and network sizes differ");
  T0_ = T_;
  H_.resize(T_.size());
  k_.resize(T_.size());
  dE_.assign(T_.size(), 0.0);
  for (std::size_t i = 0; i < T_.size(); ++i) {
    if (!std::isfinite(T_[i]) || T_[i] <= 0.0) {
      std::ostringstream m;
      m << "thermal solver: particle index " << i << " starts at T = " << T_[i] << " K (not a temperature)";
      throw Error(m.str());
    }
    H_[i] = net_.heat_mass[i] * props_.enthalpy.enthalpy(T_[i]);
    h0_sum_ += H_[i];
    H0_.push_back(H_[i]);
    latent0_ += net_.heat_mass[i] * props_.melt().latent_heat * physics::liquid_fraction(props_.melt(), T_[i]);
    k_[i] = props_.conductivity(T_[i]);
  }
  const auto& Tn = props_.enthalpy.temperature_nodes();
  const auto& hn = props_.enthalpy.enthalpy_nodes();
  segments_.resize(Tn.size() - 1);
  for (std::size_t s = 0; s + 1 < Tn.size(); ++s) {
    const double k0 = props_.conductivity(Tn[s]), k1 = props_.conductivity(Tn[s + 1]);
    const double dTdh = (Tn[s + 1] - Tn[s]) / (hn[s + 1] - hn[s]);
    const double dkdh = (k1 - k0) / (hn[s + 1] - hn[s]);
    segments_[s] = {hn[s], hn[s + 1], Tn[s] - hn[s] * dTdh, dTdh, k0 - hn[s] * dkdh, dkdh};
  }
  // Beyond the table: the end segments extrapolate (T linearly in h; k held at the end value).
  segments_.front().h_lo = -std::numeric_limits<double>::infinity();
  segments_.back().h_hi = std::numeric_limits<double>::infinity();
  segments_.back().k_at0 = props_.conductivity(Tn[Tn.size() - 2]);
  segments_.back().dkdh = 0.0;
  inv_mass_.resize(T_.size());
  for (std::size_t i = 0; i < T_.size(); ++i) inv_mass_[i] = 1.0 / net_.heat_mass[i];
  seg_.resize(T_.size());
  for (std::size_t i = 0; i < T_.size(); ++i) set_segment(i, static_cast<std::uint32_t>(props_.enthalpy.segment(T_[i])));
  network_changed();
}

namespace {

// Pairs (row[e] < col[e]) as upper-triangular CSR rows, in row order and stable within a row (a counting sort): the
// rows' starts, the columns, and each pair's position. The explicit pass's link rows and the implicit step's rows
// between its unknowns.
struct CsrRows {
  std::vector<std::uint32_t> start, col, position;
};
CsrRows csr_rows(std::size_t n, const std::vector<std::uint32_t>& row, const std::vector<std::uint32_t>& col) {
  CsrRows r;
  r.start.assign(n + 1, 0);
  for (auto a : row) ++r.start[a + 1];
  for (std::size_t i = 0; i < n; ++i) r.start[i + 1] += r.start[i];
  r.col.resize(row.size());
  r.position.resize(row.size());
  std::vector<std::uint32_t> fill(r.start.begin(), r.start.end() - 1);
  for (std::size_t e = 0; e < row.size(); ++e) {
    r.position[e] = fill[row[e]]++;
    r.col[r.position[e]] = col[e];
  }
  return r;
}

}  // namespace

void Solver::network_changed() {
  // Upper-triangular CSR copy of the links for the full explicit pass, with half the geometry factor
  // (G = g (k_i + k_j)/2).
  const std::size_t n = net_.size(), nl = net_.links();
  std::vector<std::uint32_t> row(nl), col(nl);
  for (std::size_t l = 0; l < nl; ++l) {
    if (net_.li[l] == net_.lj[l] || net_.li[l] >= n || net_.lj[l] >= n)
      throw Error("thermal network: link " + std::to_string(l) + " is a self link or names a missing particle");
    row[l] = std::min(net_.li[l], net_.lj[l]);
    col[l] = std::max(net_.li[l], net_.lj[l]);
  }
  CsrRows rows = csr_rows(n, row, col);
  csr_start_ = std::move(rows.start);
  csr_j_ = std::move(rows.col);
  csr_pos_ = std::move(rows.position);
  csr_g_.resize(nl);
  for (std::size_t l = 0; l < nl; ++l) csr_g_[csr_pos_[l]] = 0.5 * net_.g[l];
  std::vector<double>& sum = gsum_;
  sum.assign(net_.size(), 0.0);
  for (std::size_t l = 0; l < net_.links(); ++l) {
    sum[net_.li[l]] += net_.g[l] * props_.k_max;
    sum[net_.lj[l]] += net_.g[l] * props_.k_max;
  }
  for (std::size_t b = 0; b < net_.bath_particle.size(); ++b)
    sum[net_.bath_particle[b]] += net_.bath_g[b] * props_.k_max + net_.bath_h[b];
  double dt = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < net_.size(); ++i)
    if (sum[i] > 0.0) dt = std::min(dt, net_.heat_mass[i] * props_.c_min / sum[i]);
  stable_dt_ = opt_.safety * dt;
  local_ = opt_.local_bound && opt_.scheme == Scheme::explicit_euler;
  if (local_) local_bound_.build(net_, props_, T_, opt_.local_bound_band);
}

double Solver::stable_time_step() const { return local_ ? opt_.safety * local_bound_.min() : stable_dt_; }

double Solver::stable_time_step(const Subset& active) const {
  if (local_) return stable_time_step();
  double rate = 0.0;  // the largest Σ G / m (k_max), so the bound is safety c_min / rate
  for (std::uint32_t i : active.particles) rate = std::max(rate, gsum_[i] * inv_mass_[i]);
  return rate > 0.0 ? opt_.safety * props_.c_min / rate : std::numeric_limits<double>::infinity();
}

double Solver::particle_time_step(std::size_t i) const {
  if (local_) return opt_.safety * local_bound_.of(i);
  return gsum_[i] > 0.0 ? opt_.safety * net_.heat_mass[i] * props_.c_min / gsum_[i]
                        : std::numeric_limits<double>::infinity();
}

int Solver::step_far(double dt, const Subset& part) {
  if (!(dt > 0.0)) throw UsageError("thermal step: time step must be positive");
  if (opt_.scheme != Scheme::explicit_euler) throw UsageError("a far-part step is implemented for the explicit scheme only");
  double bound = std::numeric_limits<double>::infinity();
  for (std::uint32_t i : part.particles) bound = std::min(bound, particle_time_step(i));
  const int pieces = std::max(1, static_cast<int>(std::ceil(dt / bound * (1.0 - 1e-12))));
  for (int k = 0; k < pieces; ++k) step_explicit(dt / pieces, {}, &part);
  return pieces;
}

void Solver::link_changed(std::size_t l, double old_g) {
  csr_g_[csr_pos_[l]] = 0.5 * net_.g[l];
  if (local_) local_bound_.link_changed(l);
  const double delta = (net_.g[l] - old_g) * props_.k_max;
  for (std::uint32_t i : {net_.li[l], net_.lj[l]}) {
    gsum_[i] += delta;
    if (gsum_[i] > 0.0) stable_dt_ = std::min(stable_dt_, opt_.safety * net_.heat_mass[i] * props_.c_min / gsum_[i]);
  }
}

double Solver::surface_power(std::size_t s, double dt, double heat_capacity) {
  const auto f = physics::surface_flux(opt_.surface, T_[net_.surface_particle[s]]);
  const double a = net_.surface_area[s];
  const double damp = 1.0 / (1.0 + dt * a * std::max(f.derivative, 0.0) / heat_capacity);
  const double radiation = a * f.radiation * damp, evaporation = a * f.evaporation * damp;
  radiation_ += radiation * dt;
  evaporation_ += evaporation * dt;
  return radiation + evaporation;
}

void Solver::diverged(std::size_t i, double value, const std::vector<double>& Q) const {
  // A non-finite source diverges the temperatures too: name it rather than blame the time step.
  for (std::size_t j = 0; j < Q.size(); ++j)
    if (!std::isfinite(Q[j])) {
      std::ostringstream m;
      m << "thermal step at t = " << time_ << " s: the heat source gives particle index " << j << " the power " << Q[j]
        << " W (not finite: check the source's parameters)";
      throw Error(m.str());
    }
  std::ostringstream m;
  m << "thermal solution diverged at t = " << time_ << " s: particle index " << i << " reached T = " << value
    << " K (limit " << opt_.divergence_temperature << " K); reduce the time step";
  throw Error(m.str());
}

void Solver::step(double dt, const std::vector<double>& Q, const Subset* active) {
  if (!(dt > 0.0)) throw UsageError("thermal step: time step must be positive");
  if (!Q.empty() && Q.size() != T_.size()) throw Error("thermal step: source and network sizes differ");
  if (opt_.scheme == Scheme::explicit_euler) {
    const double bound = active ? stable_time_step(*active) : stable_time_step();
    if (dt > bound * (1.0 + 1e-12)) {
      std::ostringstream m;
      m << "time step " << dt << " s exceeds the explicit stability bound " << bound
        << " s (safety x min C/sum G); use a smaller step or the implicit scheme";
      throw UsageError(m.str());
    }
    step_explicit(dt, Q, active);
  } else {
    if (active) throw UsageError("the active region is implemented for the explicit scheme only");
    step_implicit(dt, Q);
  }
  time_ += dt;
}

namespace {
// The hot loops (the explicit step's two, the implicit step's product) are compiled twice, for x86-64-v3 (AVX2,
// FMA) and the baseline, and the loader picks one for the CPU it runs on (GCC's function multiversioning). Unlike
// the DEM's contact law (AVX2 without FMA, deposit_dem.cpp) these take FMA: without it the update costs 1.26 ns a
// contact on the cache-resident bed, not 1.17, and the LIGGGHTS scene 1.42, not 1.21 (docs/benchmarks/scan.md).
// The price: a CPU without FMA rounds differently (the print's cooled layer 6: its hottest particle by 3e-5 K).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define LPBF_HOT_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define LPBF_HOT_CLONES
#endif

// Calls f with three std::bool_constant arguments for the run-time flags a, b, c (a loop instantiated per case).
template <class F>
void with_flags(bool a, bool b, bool c, F&& f) {
  auto pick = [](bool v, auto&& g) {
    if (v)
      g(std::true_type{});
    else
      g(std::false_type{});
  };
  pick(a, [&](auto A) { pick(b, [&](auto B) { pick(c, [&](auto C) { f(A, B, C); }); }); });
}
// The links' fluxes on upper-triangular CSR rows [r0, r1): row i's summed into dE[i] and pushed into its later
// neighbours' (W; g/2 per entry, the link's conductance g (k_i + k_j)/2).
LPBF_HOT_CLONES void link_fluxes(std::size_t r0, std::size_t r1, const std::uint32_t* __restrict start,
                                 const std::uint32_t* __restrict cj, const double* __restrict cg,
                                 const double* __restrict T, const double* __restrict k, double* __restrict dE) {
  for (std::size_t i = r0; i < r1; ++i) {
    const double Ti = T[i], ki = k[i];
    double acc = 0.0;
    for (std::uint32_t p = start[i], end = start[i + 1]; p < end; ++p) {
      const std::uint32_t j = cj[p];
      const double f = cg[p] * (ki + k[j]) * (T[j] - Ti);
      acc += f;
      dE[j] -= f;
    }
    dE[i] += acc;
  }
}

// Particles [b0, b1) of the explicit step from their accumulated power dE (W, then zeroed): enthalpy, T and k on
// each particle's segment as it stands, without a branch (the compiler vectorises it). Returns 1 when every one
// kept its segment and a temperature in (0, limit) (a NaN fails both), else 0: the caller sets those right.
LPBF_HOT_CLONES double enthalpy_block(std::size_t b0, std::size_t b1, double dt, double limit, double* __restrict dE,
                      double* __restrict H, double* __restrict T, double* __restrict k, const double* __restrict inv_m,
                      const double* __restrict slo, const double* __restrict shi, const double* __restrict sT,
                      const double* __restrict sdT, const double* __restrict sk, const double* __restrict sdk) {
  double good = 1.0;
  for (std::size_t i = b0; i < b1; ++i) {
    const double h = (H[i] += dE[i] * dt) * inv_m[i];
    dE[i] = 0.0;
    const double Tn = sT[i] + h * sdT[i];
    k[i] = sk[i] + h * sdk[i];
    T[i] = Tn;
    const bool in = (h >= slo[i]) & (h < shi[i]) & (Tn > 0.0) & (Tn < limit);
    good = in ? good : 0.0;
  }
  return good;
}
// y = (diag(d) − L_off) x on the links' upper-triangular CSR rows (G per entry; row i pushes G x_i to its later
// neighbours and is complete when done), returning x · y: the implicit step's matrix-free product, most of the
// cooling's time.
// Rows [r0, r1) of that product, y zeroed there first; a row pushes to y[j] for j < r1, and beyond (another
// member's unknowns) to spill[slot[p − p0]] for its entry p, which the caller adds. Returns the rows' share of x · y.
template <bool Spill>
[[gnu::always_inline]] inline double csr_rows_product(std::size_t r0, std::size_t r1,
                                                      const std::uint32_t* __restrict start,
                                                      const std::uint32_t* __restrict cj, const double* __restrict G,
                                                      const double* __restrict d, const double* __restrict x,
                                                      double* __restrict y, double* __restrict spill,
                                                      const std::uint32_t* __restrict slot) {
  std::fill(y + r0, y + r1, 0.0);
  const std::uint32_t p0 = start[r0];
  double xy = 0.0;
  for (std::size_t i = r0; i < r1; ++i) {
    const double xi = x[i];
    double acc = y[i] + d[i] * xi;
    for (std::uint32_t p = start[i], end = start[i + 1]; p < end; ++p) {
      const std::uint32_t j = cj[p];
      acc -= G[p] * x[j];
      if (!Spill || j < r1)
        y[j] -= G[p] * xi;
      else
        spill[slot[p - p0]] -= G[p] * xi;
    }
    y[i] = acc;
    xy += xi * acc;
  }
  return xy;
}
LPBF_HOT_CLONES double csr_product(std::size_t n, const std::uint32_t* __restrict start,
                                   const std::uint32_t* __restrict cj, const double* __restrict G,
                                   const double* __restrict d, const double* __restrict x, double* __restrict y) {
  return csr_rows_product<false>(0, n, start, cj, G, d, x, y, nullptr, nullptr);
}
LPBF_HOT_CLONES double csr_member_product(std::size_t r0, std::size_t r1, const std::uint32_t* __restrict start,
                                          const std::uint32_t* __restrict cj, const double* __restrict G,
                                          const double* __restrict d, const double* __restrict x,
                                          double* __restrict y, double* __restrict spill,
                                          const std::uint32_t* __restrict slot) {
  return csr_rows_product<true>(r0, r1, start, cj, G, d, x, y, spill, slot);
}
}  // namespace

[[gnu::always_inline]] inline void Solver::walk_segment(std::size_t i, double h) {
  std::uint32_t sg = seg_[i];
  while (h >= segments_[sg].h_hi) ++sg;
  while (h < segments_[sg].h_lo) --sg;
  set_segment(i, sg);
}

// New temperature of particle i after it gained the energy e_dt (J), and its conductivity: with the enthalpy
// method its enthalpy gains e_dt, its segment of the h(T) table is walked if h left it, and T and k follow linearly
// on the segment; with the apparent heat capacity T gains e_dt / (m c_app(T)).
[[gnu::always_inline]] inline double Solver::advance(std::size_t i, double e_dt, bool enthalpy, double* __restrict T,
                                                     double* __restrict k, double* __restrict H,
                                                     const double* __restrict inv_m) {
  if (!enthalpy) {
    if (e_dt == 0.0) return T[i];
    const double Tn = T[i] + e_dt * inv_m[i] / props_.apparent_specific_heat(T[i]);
    k[i] = props_.conductivity(Tn);
    return Tn;
  }
  // One particle at a time (the active region's, the surface's): its segment from the table (one cache line;
  // the unpacked arrays would be six here), which set_segment keeps equal to them.
  const double h = (H[i] += e_dt) * inv_m[i];
  if (!(h >= segments_[seg_[i]].h_lo && h < segments_[seg_[i]].h_hi)) [[unlikely]]
    walk_segment(i, h);
  const Segment& S = segments_[seg_[i]];
  k[i] = S.k_at0 + h * S.dkdh;
  return S.T_at0 + h * S.dTdh;
}

// Surface losses of the explicit step: one backward-Euler Newton step of C dT/dt = -A q(T) per exposed particle from
// the updated temperature, stable for the stiff evaporation term and without the lag of a loss taken at the start of
// the step (which lets a fast-heating particle overshoot). Extends the step's temperature range (hi, lo, sum).
void Solver::surface_losses_explicit(double dt, const Subset* active, double& hi, double& lo, double& sum) {
  const bool enthalpy = opt_.latent == Latent::enthalpy;
  auto surface = [&](std::size_t s) {
    const std::uint32_t i = net_.surface_particle[s];
    const double C = enthalpy ? net_.heat_mass[i] / segments_[seg_[i]].dTdh
                              : net_.heat_mass[i] * props_.apparent_specific_heat(T_[i]);
    const double Tn = advance(i, -surface_power(s, dt, C) * dt, enthalpy, T_.data(), k_.data(), H_.data(),
                              inv_mass_.data());
    T_[i] = Tn;
    if (local_ && local_bound_.left_band(i, Tn)) moved_.push_back(i);
    hi = std::max(hi, Tn);
    lo = std::min(lo, Tn);
    sum += Tn;
  };
  if (active) {
    for (std::uint32_t s : active->surfaces) surface(s);
  } else {
    for (std::size_t s = 0; s < net_.surface_particle.size(); ++s) surface(s);
  }
}

void Solver::step_explicit(double dt, const std::vector<double>& Q, const Subset* active) {
  double* __restrict T = T_.data();
  double* __restrict k = k_.data();
  double* __restrict dE = dE_.data();
  // Baths first: they read the temperatures at the start of the step.
  double lost = 0.0;
  auto bath = [&](std::size_t b) {
    const std::uint32_t i = net_.bath_particle[b];
    const double G = net_.bath_g[b] * k[i] + net_.bath_h[b];
    const double f = G * (net_.bath_temperature[b] - T[i]);
    dE[i] += f;
    lost -= f;
  };
  if (active) {
    for (std::uint32_t b : active->baths) bath(b);
  } else {
    for (std::size_t b = 0; b < net_.bath_particle.size(); ++b) bath(b);
  }
  loss_ += lost * dt;

  const bool enthalpy = opt_.latent == Latent::enthalpy;
  const double limit = opt_.divergence_temperature;
  const double* __restrict q = Q.empty() ? nullptr : Q.data();
  const double* __restrict inv_m = inv_mass_.data();
  double* __restrict H = H_.data();
  // The step's source and its temperature range for the divergence check (once after the loops, no branch per
  // particle; the sum catches NaN). Plain locals, never captured by reference nor passed by address: so they stay
  // in registers through the hot loop (through memory, their three chains cost the fused pass 20 %).
  double source = 0.0, t_hi = 0.0, t_lo = limit, t_sum = 0.0;
  // New temperature of particle i after it gained the power e (W) and its source, for e dt (J). The three choices
  // (enthalpy method, the local bound's band check, sources) are compile-time flags: the loops are instantiated for
  // each, so the loops carry no per-particle test of them.
  // With the local bound, a particle whose temperature left its band is noted (its entry is refreshed after the step).
  auto update = [&, inv_m, H, q](auto E, auto L, auto S, std::size_t i, double e, double& src)
      __attribute__((always_inline)) {
    if constexpr (S()) {
      e += q[i];
      src += q[i];
    }
    const double Tn = advance(i, e * dt, E(), T, k, H, inv_m);
    T[i] = Tn;
    if constexpr (L()) {
      if (local_bound_.left_band(i, Tn)) [[unlikely]]
        moved_.push_back(static_cast<std::uint32_t>(i));
    }
    return Tn;
  };

  auto active_pass = [&](auto E, auto L, auto S) {
    const std::uint32_t* __restrict li = net_.li.data();
    const std::uint32_t* __restrict lj = net_.lj.data();
    const double* __restrict g = net_.g.data();
    for (std::uint32_t l : active->links) {
      const std::uint32_t i = li[l], j = lj[l];
      const double f = g[l] * 0.5 * (k[i] + k[j]) * (T[j] - T[i]);
      dE[i] += f;
      dE[j] -= f;
    }
    double src = 0.0, hi = 0.0, lo = limit, sum = 0.0;
    for (std::uint32_t i : active->particles) {
      const double e = dE[i];
      dE[i] = 0.0;
      const double Tn = update(E, L, S, i, e, src);
      hi = std::max(hi, Tn);
      lo = std::min(lo, Tn);
      sum += Tn;
    }
    source = src, t_hi = hi, t_lo = lo, t_sum = sum;
  };
  // The full network, in blocks of rows of the links' upper-triangular CSR rows (row i: the links (i, j > i)):
  // once a block's rows are done its particles have all their fluxes (earlier rows pushed theirs into dE), and are
  // updated at once, while later rows never read them: exact explicit Euler in one sweep over memory. The links
  // and the enthalpy update are the hot loops (bench/conduction_bench measures them per contact); the update's
  // loop has no branch, so the compiler vectorises it, and a block where a particle left its segment or its
  // temperature range is set right after.
  auto full_pass = [&](auto E, auto L, auto S) {
    const std::size_t n = T_.size();
    if (E() && !unpacked_) unpack_segments();
    double src = 0.0, hi = 0.0, lo = limit, sum = 0.0;
    constexpr std::size_t block = 2048;
    for (std::size_t b0 = 0; b0 < n; b0 += block) {
      const std::size_t b1 = std::min(n, b0 + block);
      link_fluxes(b0, b1, csr_start_.data(), csr_j_.data(), csr_g_.data(), T, k, dE);
      if constexpr (S()) {
        for (std::size_t i = b0; i < b1; ++i) {
          dE[i] += q[i];
          src += q[i];
        }
      }
      if constexpr (E()) {
        if (enthalpy_block(b0, b1, dt, limit, dE, H, T, k, inv_m, seg_lo_.data(), seg_hi_.data(), seg_T0_.data(),
                           seg_dT_.data(), seg_k0_.data(), seg_dk_.data()) < 1.0) [[unlikely]]
          for (std::size_t i = b0; i < b1; ++i) {
            const double h = H[i] * inv_m[i];
            if (!((h >= seg_lo_[i]) & (h < seg_hi_[i]))) {
              walk_segment(i, h);
              k[i] = seg_k0_[i] + h * seg_dk_[i];
              T[i] = seg_T0_[i] + h * seg_dT_[i];
            }
            if (!(T[i] > 0.0 && T[i] < limit)) sum = std::numeric_limits<double>::quiet_NaN();  // reported below
          }
      } else {
        for (std::size_t i = b0; i < b1; ++i) {
          const double Tn = advance(i, dE[i] * dt, false, T, k, H, inv_m);
          dE[i] = 0.0;
          T[i] = Tn;
          hi = std::max(hi, Tn);
          lo = std::min(lo, Tn);
          sum += Tn;
        }
      }
      if constexpr (L()) {
        for (std::size_t i = b0; i < b1; ++i)
          if (local_bound_.left_band(i, T[i])) [[unlikely]]
            moved_.push_back(static_cast<std::uint32_t>(i));
      }
    }
    source = src, t_hi = hi, t_lo = lo, t_sum = sum;
  };
  with_flags(enthalpy, local_, q != nullptr, [&](auto E, auto L, auto S) {
    if (active)
      active_pass(E, L, S);
    else
      full_pass(E, L, S);
  });
  // Surface losses after the conduction update (operator splitting), in a function of their own: inlined here,
  // their opaque call per particle kept the conduction loop's accumulators in memory and cost it 30 %
  // (bench/conduction_bench: 2.7 against 2.05 ns a contact).
  if (opt_.surface.emissivity > 0.0 || opt_.surface.evaporation) surface_losses_explicit(dt, active, t_hi, t_lo, t_sum);
  if (!(t_hi < limit && t_lo > 0.0 && std::isfinite(t_sum))) {
    for (std::size_t i = 0; i < T_.size(); ++i)
      if (!(T_[i] > 0.0 && T_[i] < limit)) diverged(i, T_[i], Q);
    diverged(0, t_hi, Q);
  }
  source_ += source * dt;
  for (std::uint32_t i : moved_) local_bound_.moved(i, T_);
  moved_.clear();
}

// ---- LocalBound (thermal.hpp)

void LocalBound::build(const Network& net, const Properties& props, const std::vector<double>& T, double band) {
  if (!(band > 0.0)) throw Error("thermal solver: the local bound's band must be positive");
  net_ = &net;
  band_ = band;
  t_min_ = props.t_min;
  dT_ = props.dt;
  // k_hi, c_lo over ±band on the properties' grid (a sliding window; the tables have ~10^4 entries).
  const auto nt = props.k_table.size();
  const auto w = static_cast<std::ptrdiff_t>(std::ceil(band / props.dt));
  khi_table_.assign(nt, 0.0);
  clo_table_.assign(nt, std::numeric_limits<double>::infinity());
  for (std::ptrdiff_t t = 0; t < static_cast<std::ptrdiff_t>(nt); ++t)
    for (std::ptrdiff_t u = std::max<std::ptrdiff_t>(0, t - w); u <= std::min<std::ptrdiff_t>(nt - 1, t + w); ++u) {
      khi_table_[t] = std::max(khi_table_[t], props.k_table[u]);
      clo_table_[t] = std::min(clo_table_[t], props.c_table[u]);
    }
  const std::size_t n = net.size(), nl = net.links();
  adj_start_.assign(n + 1, 0);
  for (std::size_t l = 0; l < nl; ++l) {
    ++adj_start_[net.li[l] + 1];
    ++adj_start_[net.lj[l] + 1];
  }
  for (std::size_t i = 0; i < n; ++i) adj_start_[i + 1] += adj_start_[i];
  adj_nb_.resize(2 * nl);
  adj_link_.resize(2 * nl);
  std::vector<std::uint32_t> fill(adj_start_.begin(), adj_start_.end() - 1);
  for (std::size_t l = 0; l < nl; ++l) {
    const std::uint32_t a = net.li[l], b = net.lj[l];
    adj_nb_[fill[a]] = b;
    adj_link_[fill[a]++] = static_cast<std::uint32_t>(l);
    adj_nb_[fill[b]] = a;
    adj_link_[fill[b]++] = static_cast<std::uint32_t>(l);
  }
  bath_g_.assign(n, 0.0);
  bath_h_.assign(n, 0.0);
  for (std::size_t b = 0; b < net.bath_particle.size(); ++b) {
    bath_g_[net.bath_particle[b]] += net.bath_g[b];
    bath_h_[net.bath_particle[b]] += net.bath_h[b];
  }
  Tref_ = T;
  khi_.resize(n);
  clo_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    khi_[i] = k_hi(T[i]);
    clo_[i] = c_lo(T[i]);
  }
  tree_.assign(2 * n, std::numeric_limits<double>::infinity());
  if (n == 0) {
    tree_.clear();
    return;
  }
  for (std::uint32_t i = 0; i < n; ++i) refresh(i);
}

std::array<std::size_t, 2> LocalBound::cells(double T) const {
  const auto s = static_cast<std::ptrdiff_t>(std::floor((T - t_min_) / dT_));
  const auto last = static_cast<std::ptrdiff_t>(khi_table_.size()) - 1;
  return {static_cast<std::size_t>(std::clamp<std::ptrdiff_t>(s, 0, last)),
          static_cast<std::size_t>(std::clamp<std::ptrdiff_t>(s + 1, 0, last))};
}

// Between two grid points: the larger k (the smaller c) of the two windows.
double LocalBound::k_hi(double T) const {
  const auto [a, b] = cells(T);
  return std::max(khi_table_[a], khi_table_[b]);
}

double LocalBound::c_lo(double T) const {
  const auto [a, b] = cells(T);
  return std::min(clo_table_[a], clo_table_[b]);
}

void LocalBound::refresh(std::uint32_t i) {
  double gs = bath_g_[i] * khi_[i] + bath_h_[i];
  for (auto p = adj_start_[i]; p < adj_start_[i + 1]; ++p) gs += net_->g[adj_link_[p]] * 0.5 * (khi_[i] + khi_[adj_nb_[p]]);
  std::size_t node = tree_.size() / 2 + i;
  tree_[node] = gs > 0.0 ? net_->heat_mass[i] * clo_[i] / gs : std::numeric_limits<double>::infinity();
  for (node >>= 1; node >= 1; node >>= 1) tree_[node] = std::min(tree_[2 * node], tree_[2 * node + 1]);
}

void LocalBound::moved(std::uint32_t i, const std::vector<double>& T) {
  Tref_[i] = T[i];
  khi_[i] = k_hi(T[i]);
  clo_[i] = c_lo(T[i]);
  refresh(i);
  for (auto p = adj_start_[i]; p < adj_start_[i + 1]; ++p) refresh(adj_nb_[p]);
}

void LocalBound::link_changed(std::size_t l) {
  refresh(net_->li[l]);
  refresh(net_->lj[l]);
}

// y = (diag(d) − L_off) x on the upper-triangular rows between the implicit step's unknowns (G per CSR entry):
// row u, once done, has every contribution to y_u (earlier rows pushed theirs), as in the explicit pass. Returns x · y.
double Solver::implicit_product(const std::vector<double>& d, const double* x, double* y) const {
  if (!team_)
    return csr_product(nodes_.size, nodes_.csr_start.data(), nodes_.csr_j.data(), implicit_g_.data(), d.data(), x, y);
  const RowSplit& S = split_;
  team_->run([&](int t) {
    const auto u = static_cast<std::size_t>(t);
    std::fill(S.spill[u].begin(), S.spill[u].end(), 0.0);
    S.partial[u] = csr_member_product(S.at[u], S.at[u + 1], nodes_.csr_start.data(), nodes_.csr_j.data(),
                                      implicit_g_.data(), d.data(), x, y, S.spill[u].data(), S.slot[u].data());
  });
  double xy = 0.0;
  for (double v : S.partial) xy += v;
  for (std::size_t u = 0; u < S.spill.size(); ++u)
    for (std::size_t k = 0; k < S.spill[u].size(); ++k) {
      const std::uint32_t j = S.target[u][k];
      y[j] += S.spill[u][k];
      xy += x[j] * S.spill[u][k];
    }
  return xy;
}

void Solver::split_rows() {
  const auto T = static_cast<std::size_t>(team_->size());
  const std::size_t m = nodes_.size;
  const auto& start = nodes_.csr_start;
  const auto& cj = nodes_.csr_j;
  // Equal work: a row costs its entries and one.
  const double total = static_cast<double>(m + cj.size());
  split_.at.assign(T + 1, m);
  split_.at[0] = 0;
  std::size_t t = 1;
  for (std::size_t i = 0; i < m && t < T; ++i)
    if (static_cast<double>(i + start[i]) >= total * static_cast<double>(t) / static_cast<double>(T))
      split_.at[t++] = i;
  split_.slot.assign(T, {});
  split_.target.assign(T, {});
  split_.spill.assign(T, {});
  split_.partial.assign(T, 0.0);
  // Member u's entries that reach beyond its rows: one slot per distinct target, in order of the targets.
  for (std::size_t u = 0; u < T; ++u) {
    const std::size_t r0 = split_.at[u], r1 = split_.at[u + 1];
    auto& target = split_.target[u];
    for (auto p = start[r0]; p < start[r1]; ++p)
      if (cj[p] >= r1) target.push_back(cj[p]);
    std::sort(target.begin(), target.end());
    target.erase(std::unique(target.begin(), target.end()), target.end());
    auto& slot = split_.slot[u];
    slot.assign(start[r1] - start[r0], 0);
    for (auto p = start[r0]; p < start[r1]; ++p)
      if (cj[p] >= r1)
        slot[p - start[r0]] = static_cast<std::uint32_t>(std::lower_bound(target.begin(), target.end(), cj[p]) - target.begin());
    split_.spill[u].assign(target.size(), 0.0);
  }
}

void Solver::set_lumping(const Lumping& lumping) {
  Nodes N = make_nodes(lumping);
  // A group's members take its one temperature: their specific enthalpy is the group's (the energy unchanged).
  for (std::size_t u = 0; u < N.size; ++u) {
    if (N.start[u + 1] - N.start[u] < 2) continue;
    double h = 0.0;
    for (auto p = N.start[u]; p < N.start[u + 1]; ++p) h += H_[N.member[p]];
    h /= N.mass[u];
    const double T = props_.enthalpy.temperature(h);
    for (auto p = N.start[u]; p < N.start[u + 1]; ++p) {
      const auto i = N.member[p];
      H_[i] = net_.heat_mass[i] * h;
      T_[i] = T;
      k_[i] = props_.conductivity(T);
      set_segment(i, static_cast<std::uint32_t>(props_.enthalpy.segment(T)));
    }
  }
  nodes_ = std::move(N);
  split_.at.clear();  // the rows change: split again at the next implicit step
  implicit_previous_T_.clear();
  implicit_previous_dt_ = 0.0;
}

Solver::Nodes Solver::make_nodes(const Lumping& lumping) const {
  const std::size_t n = T_.size(), nl = net_.links();
  const bool lumped = !lumping.group.empty();
  if (lumped && (lumping.group.size() != n || lumping.link_weight.size() != nl))
    throw Error("thermal solver: the lumping does not fit the network (" + std::to_string(lumping.group.size()) +
                " particles, " + std::to_string(lumping.link_weight.size()) + " links)");
  Nodes N;
  // Unknowns in the order of their first particle (without lumping: the particles, in order).
  N.of.resize(n);
  std::vector<std::uint32_t> group_node(lumping.groups, Nodes::none);
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t g = lumped ? lumping.group[i] : -1;
    if (g >= 0 && static_cast<std::size_t>(g) >= lumping.groups) throw Error("thermal solver: a lumping group out of range");
    if (g < 0) {
      N.of[i] = static_cast<std::uint32_t>(N.size++);
    } else {
      if (group_node[static_cast<std::size_t>(g)] == Nodes::none) group_node[static_cast<std::size_t>(g)] = static_cast<std::uint32_t>(N.size++);
      N.of[i] = group_node[static_cast<std::size_t>(g)];
    }
  }
  N.start.assign(N.size + 1, 0);
  for (std::size_t i = 0; i < n; ++i) ++N.start[N.of[i] + 1];
  for (std::size_t u = 0; u < N.size; ++u) N.start[u + 1] += N.start[u];
  N.member.resize(n);
  N.mass.assign(N.size, 0.0);
  {
    std::vector<std::uint32_t> fill(N.start.begin(), N.start.end() - 1);
    for (std::size_t i = 0; i < n; ++i) {
      N.member[fill[N.of[i]]++] = static_cast<std::uint32_t>(i);
      N.mass[N.of[i]] += net_.heat_mass[i];
    }
  }
  // One CSR entry per link between two particles' own unknowns (as the explicit pass's rows), one per pair of
  // unknowns where a group takes part (its links summed into it).
  std::vector<std::uint32_t> row, col;
  N.link_entry.assign(nl, Nodes::none);
  N.link_weight.assign(nl, 1.0);
  std::unordered_map<std::uint64_t, std::uint32_t> pair_entry;
  for (std::size_t l = 0; l < nl; ++l) {
    const std::uint32_t a = std::min(N.of[net_.li[l]], N.of[net_.lj[l]]), b = std::max(N.of[net_.li[l]], N.of[net_.lj[l]]);
    if (a == b) continue;
    const bool single = N.start[a + 1] - N.start[a] == 1 && N.start[b + 1] - N.start[b] == 1;
    if (!single) {
      const double w = lumping.link_weight[l];
      if (!(w >= 0.0) || !std::isfinite(w)) throw Error("thermal solver: a lumped link's weight is not a finite w >= 0");
      N.link_weight[l] = w;
      const auto [it, added] = pair_entry.try_emplace((static_cast<std::uint64_t>(a) << 32) | b,
                                                      static_cast<std::uint32_t>(row.size()));
      N.link_entry[l] = it->second;
      if (!added) continue;
    } else {
      N.link_entry[l] = static_cast<std::uint32_t>(row.size());
    }
    row.push_back(a);
    col.push_back(b);
  }
  // Entries in row order (stable: within a row, in the order of their first link).
  CsrRows rows = csr_rows(N.size, row, col);
  N.csr_start = std::move(rows.start);
  N.csr_j = std::move(rows.col);
  for (auto& e : N.link_entry)
    if (e != Nodes::none) e = rows.position[e];
  return N;
}

namespace {

// Conjugate gradients with the Jacobi preconditioner on A x = b from x, to |r| <= tol |b| (the iteration of Eigen's
// ConjugateGradient, with a matrix-free product: Ap = product(p, Ap) returns p · Ap; d: A's diagonal). Returns the
// iterations. With a team, the vector passes run on the members' rows [at[t], at[t+1]) and their sums are added in
// member order.
template <class Product>
long jacobi_cg(Product&& product, const std::vector<double>& d, const Eigen::VectorXd& b, Eigen::VectorXd& x,
               double tol, Team* team = nullptr, const std::vector<std::size_t>* at = nullptr) {
  const auto n = b.size();
  const double b2 = b.squaredNorm();
  if (b2 == 0.0) {
    x.setZero();
    return 0;
  }
  const double threshold = std::max(tol * tol * b2, std::numeric_limits<double>::min());
  Eigen::VectorXd Ap(n), r(n), z(n), p(n);
  const Eigen::Map<const Eigen::ArrayXd> diag(d.data(), n);
  product(x.data(), Ap.data());
  r = b - Ap;
  if (r.squaredNorm() < threshold) return 0;
  p = (r.array() / diag).matrix();
  double rz = r.dot(p);
  // One pass over rows [i0, i1) for x, r, |r|², z and r · z.
  double alpha = 0.0;
  auto pass = [&](Eigen::Index i0, Eigen::Index i1, double& rr, double& rz_new) {
    double a = 0.0, c = 0.0;
    for (Eigen::Index i = i0; i < i1; ++i) {
      x[i] += alpha * p[i];
      const double ri = r[i] - alpha * Ap[i];
      r[i] = ri;
      a += ri * ri;
      z[i] = ri / diag[i];
      c += ri * z[i];
    }
    rr = a, rz_new = c;
  };
  const int members = team ? team->size() : 1;
  std::vector<double> part_rr(static_cast<std::size_t>(members)), part_rz(static_cast<std::size_t>(members));
  auto range = [&](int t) {
    return std::pair<Eigen::Index, Eigen::Index>(static_cast<Eigen::Index>((*at)[static_cast<std::size_t>(t)]),
                                                 static_cast<Eigen::Index>((*at)[static_cast<std::size_t>(t) + 1]));
  };
  const long max_iterations = std::max<long>(1000, 10 * static_cast<long>(n));
  for (long it = 0; it < max_iterations;) {
    alpha = rz / product(p.data(), Ap.data());
    double rr = 0.0, rz_new = 0.0;
    if (!team) {
      pass(0, n, rr, rz_new);
    } else {
      team->run([&](int t) {
        const auto [i0, i1] = range(t);
        pass(i0, i1, part_rr[static_cast<std::size_t>(t)], part_rz[static_cast<std::size_t>(t)]);
      });
      for (int t = 0; t < members; ++t) rr += part_rr[static_cast<std::size_t>(t)], rz_new += part_rz[static_cast<std::size_t>(t)];
    }
    ++it;
    if (rr < threshold) return it;
    const double beta = rz_new / rz;
    if (!team) {
      p = z + beta * p;
    } else {
      team->run([&](int t) {
        const auto [i0, i1] = range(t);
        for (Eigen::Index i = i0; i < i1; ++i) p[i] = z[i] + beta * p[i];
      });
    }
    rz = rz_new;
  }
  throw Error("implicit thermal step: conjugate gradient did not converge");
}

}  // namespace

void Solver::step_implicit(double dt, const std::vector<double>& Q) {
  if (nodes_.size == 0) nodes_ = make_nodes({});  // one unknown per particle
  if (opt_.threads > 1 && !team_) team_ = std::make_unique<Team>(opt_.threads);
  if (team_ && split_.at.size() != static_cast<std::size_t>(team_->size()) + 1) split_rows();
  const Nodes& N = nodes_;
  const std::size_t n = T_.size(), m = N.size;
  const auto M = static_cast<Eigen::Index>(m);
  auto single = [&](std::size_t u) { return N.start[u + 1] - N.start[u] == 1; };
  // Off-diagonal conductances lagged at T^n, on the unknowns' CSR rows; baths on the diagonal.
  implicit_g_.assign(N.csr_j.size(), 0.0);
  Eigen::VectorXd gsum = Eigen::VectorXd::Zero(M);
  Eigen::VectorXd bath_rhs = Eigen::VectorXd::Zero(M);
  std::vector<double> Gb(net_.bath_particle.size());
  for (std::size_t l = 0; l < net_.links(); ++l) {
    const auto e = N.link_entry[l];
    if (e == Nodes::none) continue;
    const auto i = net_.li[l], j = net_.lj[l];
    const double G = N.link_weight[l] * net_.g[l] * 0.5 * (k_[i] + k_[j]);
    implicit_g_[e] += G;
    gsum[N.of[i]] += G;
    gsum[N.of[j]] += G;
  }
  for (std::size_t b = 0; b < net_.bath_particle.size(); ++b) {
    const auto i = net_.bath_particle[b];
    Gb[b] = net_.bath_g[b] * k_[i] + net_.bath_h[b];
    gsum[N.of[i]] += Gb[b];
    bath_rhs[N.of[i]] += Gb[b] * net_.bath_temperature[b];
  }
  // Each unknown's start: a group's enthalpy is its members' sum, its temperature their mass-weighted mean.
  Eigen::VectorXd Tn(M), Hn(M), q = Eigen::VectorXd::Zero(M);
  for (std::size_t u = 0; u < m; ++u) {
    const auto e = static_cast<Eigen::Index>(u);
    if (single(u)) {
      const auto i = N.member[N.start[u]];
      Tn[e] = T_[i], Hn[e] = H_[i];
      continue;
    }
    double h = 0.0, mT = 0.0;
    for (auto p = N.start[u]; p < N.start[u + 1]; ++p) {
      const auto i = N.member[p];
      h += H_[i];
      mT += net_.heat_mass[i] * T_[i];
    }
    Hn[e] = h, Tn[e] = mT / N.mass[u];
  }
  if (!Q.empty())
    for (std::size_t i = 0; i < n; ++i) q[N.of[i]] += Q[i];
  if (!q.allFinite()) diverged(0, 0.0, Q);  // names the source (the solve would only fail to converge)
  // Iterate: (C^k/dt + L) T* = C^k T^k/dt - (H^k - H^n)/dt + Q + G_b T_b, then the enthalpy from the fluxes of
  // T*: H^{k+1} = H^n + dt (Q + G_b (T_b - T*) - L T*). That equals H^k + C^k (T* - T^k) when the solve is exact;
  // written with the fluxes, Σ H^{k+1} - Σ H^n = dt (Σ Q - Σ_b G_b (T*_i - T_b)) holds to round-off whatever the
  // solve's residual (L's rows sum to zero), so the ledger closes exactly and the residual only moves T* by
  // about r / (C/dt + G). A group's C is its members' sum; its enthalpy change is shared per kg, and its
  // temperature is its members' mass-weighted mean.
  Eigen::VectorXd Tk = Tn, Hk = Hn, Tstar = Tn, C(M);
  std::vector<double> Tm = T_;  // the members' temperatures at pass k
  const bool enthalpy = opt_.latent == Latent::enthalpy;
  const int passes = enthalpy ? opt_.max_iterations : 1;
  // The first solve starts from the temperatures extrapolated along the last step (T^n + dt (T^n − T^{n−1})/dt_prev):
  // on a cooling bed a closer start than T^n, so CG needs fewer iterations to the same residual.
  Eigen::VectorXd first_guess = Tn;
  if (implicit_previous_dt_ > 0.0 && implicit_previous_T_.size() == m)
    first_guess += (dt / implicit_previous_dt_) *
                   (Tn - Eigen::Map<const Eigen::VectorXd>(implicit_previous_T_.data(), M));
  implicit_previous_T_.assign(Tn.data(), Tn.data() + m);
  implicit_previous_dt_ = dt;
  ++work_.steps;
  std::vector<double> diagonal(m);  // C/dt + ΣG of the pass
  Eigen::VectorXd AT(M);
  auto slope = [&](double T) { return enthalpy ? props_.enthalpy.slope(T) : props_.apparent_specific_heat(T); };
  for (int pass = 0; pass < passes; ++pass) {
    for (std::size_t u = 0; u < m; ++u) {
      double c = 0.0;
      for (auto p = N.start[u]; p < N.start[u + 1]; ++p) c += net_.heat_mass[N.member[p]] * slope(Tm[N.member[p]]);
      C[static_cast<Eigen::Index>(u)] = c;
    }
    for (std::size_t u = 0; u < m; ++u) {
      const auto e = static_cast<Eigen::Index>(u);
      diagonal[u] = C[e] / dt + gsum[e];
    }
    Eigen::VectorXd rhs = (C.array() * Tk.array()).matrix() / dt - (Hk - Hn) / dt + q + bath_rhs;
    // To the relative residual asked for, then tighter (from where it stopped) until the residual moves no
    // temperature by more than solve_temperature_error (dt |r_i| / C_i: long steps, where C/dt is small, need it).
    Eigen::ArrayXd solve_error;  // dt |r_i| / C_i, K
    Tstar = pass == 0 ? first_guess : Tk;
    for (double tol = opt_.cg_tolerance;; tol *= 1e-2) {
      work_.cg_iterations += jacobi_cg([&](const double* x, double* y) { return implicit_product(diagonal, x, y); },
                                       diagonal, rhs, Tstar, tol, team_.get(), team_ ? &split_.at : nullptr);
      implicit_product(diagonal, Tstar.data(), AT.data());
      solve_error = dt * (rhs - AT).cwiseAbs().array() / C.array();
      if (solve_error.maxCoeff() <= opt_.solve_temperature_error || tol < 1e-15) break;
    }
    ++work_.passes;
    // L T* = (A - diag(C/dt)) T*, A = diag(C/dt + ΣG) − L_off: the links' and baths' G included (baths through gsum).
    const Eigen::VectorXd LT = AT - ((C / dt).array() * Tstar.array()).matrix();
    Eigen::VectorXd Hnext = Hn + dt * (q + bath_rhs - LT);
    // Converged when the linearisation moves no temperature by more than the tolerance beyond what the solve's
    // residual r moves it (dt |r_i| / C_i: the flux-booked enthalpy differs from the linear one by dt r).
    double change = 0.0;
    for (std::size_t u = 0; u < m; ++u) {
      const auto e = static_cast<Eigen::Index>(u);
      double Tu;
      if (single(u)) {
        const auto i = N.member[N.start[u]];
        Tu = enthalpy ? props_.enthalpy.temperature_near(Hnext[e] / net_.heat_mass[i], Tk[e])
                      : Tk[e] + (Hnext[e] - Hk[e]) / C[e];
        Tm[i] = Tu;
      } else {
        const double dh = (Hnext[e] - Hn[e]) / N.mass[u], dT = (Hnext[e] - Hk[e]) / C[e];
        double mT = 0.0;
        for (auto p = N.start[u]; p < N.start[u + 1]; ++p) {
          const auto i = N.member[p];
          Tm[i] = enthalpy ? props_.enthalpy.temperature_near(H_[i] / net_.heat_mass[i] + dh, Tm[i]) : Tm[i] + dT;
          mT += net_.heat_mass[i] * Tm[i];
        }
        Tu = mT / N.mass[u];
      }
      change = std::max(change, std::abs(Tu - Tstar[e]) - solve_error[e]);
      Tk[e] = Tu;
    }
    Hk = Hnext;
    if (change < opt_.iteration_tolerance) break;
    if (enthalpy && pass + 1 == passes) {
      ++work_.unconverged_steps;
      work_.worst_unconverged_change = std::max(work_.worst_unconverged_change, change);
    }
  }
  // Energy booked with the solved T*: Σ(H^{n+1} - H^n) = dt (Σ Q - Σ_b G_b (T*_i - T_b)) to round-off.
  for (std::size_t b = 0; b < net_.bath_particle.size(); ++b)
    loss_ += dt * Gb[b] * (Tstar[static_cast<Eigen::Index>(N.of[net_.bath_particle[b]])] - net_.bath_temperature[b]);
  source_ += dt * q.sum();
  for (std::size_t u = 0; u < m; ++u) {
    const auto e = static_cast<Eigen::Index>(u);
    const double dh = (Hk[e] - Hn[e]) / N.mass[u];
    for (auto p = N.start[u]; p < N.start[u + 1]; ++p) {
      const auto i = N.member[p];
      const double Ti = Tm[i];
      if (!(Ti > 0.0 && Ti < opt_.divergence_temperature)) diverged(i, Ti, Q);
      T_[i] = Ti;
      H_[i] = !enthalpy ? net_.heat_mass[i] * props_.enthalpy.enthalpy(Ti) : single(u) ? Hk[e] : H_[i] + net_.heat_mass[i] * dh;
      k_[i] = props_.conductivity(Ti);
      set_segment(i, static_cast<std::uint32_t>(props_.enthalpy.segment(Ti)));
    }
  }
  // Surface losses after the conduction solve (operator splitting, as in the explicit step), each particle's
  // backward-Euler balance m h(T) = H* − Δt A q_s(T) solved by Newton from T*: g(T) = m h(T) − H* + Δt A q_s(T) is
  // increasing and convex, and g(T*) >= 0, so the iterates fall monotonically onto the root (no overshoot however
  // stiff the evaporation is, however long the step).
  if (opt_.surface.emissivity > 0.0 || opt_.surface.evaporation) {
    for (std::size_t s = 0; s < net_.surface_particle.size(); ++s) {
      const auto i = net_.surface_particle[s];
      const double a = net_.surface_area[s], m = net_.heat_mass[i], H_star = H_[i];
      if (!(a > 0.0)) continue;
      double T = T_[i];
      physics::SurfaceFlux f = physics::surface_flux(opt_.surface, T);
      for (int it = 0; it < 50; ++it) {
        const double g = m * props_.enthalpy.enthalpy(T) - H_star + dt * a * f.total();
        const double slope = m * props_.enthalpy.slope(T) + dt * a * std::max(f.derivative, 0.0);
        const double next = std::max(T - g / slope, 0.5 * T);
        const bool done = std::abs(next - T) <= 1e-9 * T;
        T = next;
        f = physics::surface_flux(opt_.surface, T);
        if (done) break;
      }
      const double loss = H_star - m * props_.enthalpy.enthalpy(T);  // J, = Δt A q_s(T) at the root
      const double total = f.total();
      const double share = total != 0.0 ? f.radiation / total : 1.0;
      radiation_ += loss * share;
      evaporation_ += loss * (1.0 - share);
      H_[i] = H_star - loss;
      T_[i] = T;
      k_[i] = props_.conductivity(T);
      set_segment(i, static_cast<std::uint32_t>(props_.enthalpy.segment(T)));
    }
  }
}

double Solver::stored_energy() const {
  double sum = 0.0;
  if (opt_.latent == Latent::enthalpy) {
    for (double h : H_) sum += h;
  } else {
    for (std::size_t i = 0; i < T_.size(); ++i) sum += net_.heat_mass[i] * props_.enthalpy.enthalpy(T_[i]);
  }
  return sum - h0_sum_;
}

double Solver::stored_energy(const std::vector<std::uint32_t>& particles) const {
  double sum = 0.0;
  const bool enthalpy = opt_.latent == Latent::enthalpy;
  for (auto i : particles)
    sum += (enthalpy ? H_[i] : net_.heat_mass[i] * props_.enthalpy.enthalpy(T_[i])) - H0_[i];
  return sum;
}

double Solver::stored_latent_energy(const std::vector<std::uint32_t>& particles) const {
  double sum = 0.0;
  const auto& m = props_.melt();
  for (auto i : particles)
    sum += net_.heat_mass[i] * m.latent_heat * (physics::liquid_fraction(m, T_[i]) - physics::liquid_fraction(m, T0_[i]));
  return sum;
}

double Solver::stored_latent_energy() const {
  double sum = 0.0;
  for (std::size_t i = 0; i < T_.size(); ++i)
    sum += net_.heat_mass[i] * props_.melt().latent_heat * physics::liquid_fraction(props_.melt(), T_[i]);
  return sum - latent0_;
}

}  // namespace lpbf::thermal

// ---- The conduction network of a bed (see thermal.hpp).
namespace lpbf::thermal {
namespace {

double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}
}  // namespace

void bed_domain(const io::StageFile& bed, Vec3& lo, Vec3& hi) {
  lo = bed.box.lo;
  hi = bed.box.hi;
  if (hi.x() > lo.x() && hi.y() > lo.y()) return;
  const Particles& p = bed.particles;
  lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  hi = -lo;
  for (std::size_t i = 0; i < p.size(); ++i) {
    lo = lo.cwiseMin(p.position[i] - Vec3::Constant(p.radius[i]));
    hi = hi.cwiseMax(p.position[i] + Vec3::Constant(p.radius[i]));
  }
}

namespace {

// The surface grid of a bed and its exposed particles (Network::surface_*). A particle claims the columns whose
// centre lies under its sphere, and at least the columns within half a column diagonal of its axis (so a
// touching lattice of the column's spacing leaves no column unclaimed); the highest claim wins.
void build_surface(BedNetwork& bn, const io::StageFile& bed, const BedNetworkOptions& o) {
  const Particles& p = bed.particles;
  SurfaceGrid& g = bn.surface;
  double cell = o.surface_cell;
  if (!(cell > 0.0)) {
    cell = 0.5 * bn.d50;
    if (bn.substrate_spacing > 0.0) cell = std::min(cell, bn.substrate_spacing);
    if (bn.layer_particles == 0 && bn.substrate_spacing > 0.0) cell = bn.substrate_spacing;  // bare plate
  }
  g.x0 = bn.lo.x();
  g.y0 = bn.lo.y();
  g.lx = bn.hi.x() - bn.lo.x();
  g.ly = bn.hi.y() - bn.lo.y();
  // Whole columns across the domain, so they line up with a substrate lattice that fills it (lpbf-deposit's
  // lattice has lround(L / spacing) cells of L / n on each axis).
  if (bn.substrate_spacing > 0.0) {
    const int m = std::max(1, static_cast<int>(std::ceil(bn.substrate_spacing / cell - 1e-9)));
    g.nx = std::max(1, static_cast<int>(std::lround(g.lx / bn.substrate_spacing))) * m;
    g.ny = std::max(1, static_cast<int>(std::lround(g.ly / bn.substrate_spacing))) * m;
  } else {
    g.nx = std::max(1, static_cast<int>(std::lround(g.lx / cell)));
    g.ny = std::max(1, static_cast<int>(std::lround(g.ly / cell)));
  }
  g.cell_x = g.lx / g.nx;
  g.cell_y = g.ly / g.ny;
  g.periodic = {bed.box.periodic[0], bed.box.periodic[1]};
  g.top.assign(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny), -1);
  g.dense_top = g.top;
  std::vector<double> best(g.top.size(), -std::numeric_limits<double>::infinity()), best_dense(best);
  const double half_diagonal = g.half_diagonal();
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double cover = std::max(p.radius[i], half_diagonal);
    const bool dense = p.state[i] != State::powder;
    g.for_columns_within(p.position[i].x(), p.position[i].y(), cover, [&](std::int64_t c, double dx, double dy) {
      if (c < 0) return;
      const double h = sphere_height(p, i, dx, dy);
      const auto cc = static_cast<std::size_t>(c);
      if (h > best[cc]) {
        best[cc] = h;
        g.top[cc] = static_cast<std::int64_t>(i);
      }
      if (dense && h > best_dense[cc]) {
        best_dense[cc] = h;
        g.dense_top[cc] = static_cast<std::int64_t>(i);
      }
    });
  }
  g.dense_height = std::move(best_dense);
  std::vector<double> area(p.size(), 0.0);
  for (auto t : g.top)
    if (t >= 0) area[static_cast<std::size_t>(t)] += g.column_area();
  Network& net = bn.network;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (area[i] > 0.0) {
      net.surface_particle.push_back(static_cast<std::uint32_t>(i));
      net.surface_area.push_back(area[i]);
    }
}

}  // namespace

void BedNetwork::expose(std::int64_t column, std::uint32_t particle) {
  if (column < 0) return;
  auto& owner = exposed[static_cast<std::size_t>(column)];
  if (owner == static_cast<std::int64_t>(particle)) return;
  const double a = surface.column_area();
  if (owner >= 0) {
    const auto s = surface_index[static_cast<std::size_t>(owner)];
    if (s >= 0) network.surface_area[static_cast<std::size_t>(s)] -= a;
  }
  owner = particle;
  if (surface_index[particle] < 0) {
    surface_index[particle] = static_cast<std::int32_t>(network.surface_particle.size());
    network.surface_particle.push_back(particle);
    network.surface_area.push_back(0.0);
  }
  network.surface_area[static_cast<std::size_t>(surface_index[particle])] += a;
}

BedNetwork build_bed_network(const io::StageFile& bed, const BedNetworkOptions& o) {
  constexpr double pi = std::numbers::pi;
  const Particles& p0 = bed.particles;
  const std::size_t n = p0.size();
  const auto& st = p0.state;
  BedNetwork bn;
  bed_domain(bed, bn.lo, bn.hi);
  const Vec3 blo = bn.lo, bhi = bn.hi;
  std::vector<double> diameters;
  for (std::size_t i = 0; i < n; ++i)
    if (st[i] != State::substrate) diameters.push_back(2 * p0.radius[i]);
  if (diameters.empty())
    for (std::size_t i = 0; i < n; ++i) diameters.push_back(2 * p0.radius[i]);
  const double d50 = bn.d50 = median_of(diameters);
  const double top = bed.layer.top, thickness = bed.layer.thickness, z_bottom = top - thickness;
  bn.layer_top = top;
  bn.layer_thickness = thickness;
  PeriodicBox pbox{bed.box.lo, bed.box.hi, bed.box.periodic};
  const auto pairs = find_neighbour_pairs(p0.position, p0.radius, pbox, o.neighbour_gap * d50);

  std::vector<double> ss_branch;
  for (const auto& pr : pairs)
    if (st[pr.i] == State::substrate && st[pr.j] == State::substrate) ss_branch.push_back(pr.branch.norm());
  const double spacing = bn.substrate_spacing = median_of(ss_branch);

  // The current layer: porosity, Sauter diameter, coordination.
  double v_layer = 0.0, r2 = 0.0, r3 = 0.0;
  bn.in_layer.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const double z = p0.position[i].z();
    if (st[i] == State::substrate || z < z_bottom - 1e-12 || z > top + 0.5 * d50) continue;
    bn.in_layer[i] = 1;
    ++bn.layer_particles;
    const double r = p0.radius[i];
    v_layer += 4.0 / 3.0 * pi * r * r * r;
    r2 += r * r;
    r3 += r * r * r;
  }
  double contacts_layer = 0.0;
  for (const auto& pr : pairs) contacts_layer += bn.in_layer[pr.i] + bn.in_layer[pr.j];
  // The pipes' coordination: the layer's interior (half a d50 from its bottom and top), whose z is the packing's
  // bulk value the correction was measured for; the scraped top and the substrate lower the layer's mean z (5.3 on a
  // 50 µm layer of 15-45 µm powder against 6.1 in the bulk). The whole layer when its interior is too thin.
  std::vector<std::uint8_t> interior(n, 0);
  std::size_t n_interior = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double z = p0.position[i].z();
    if (bn.in_layer[i] && z > z_bottom + 0.5 * d50 && z < top - 0.5 * d50) {
      interior[i] = 1;
      ++n_interior;
    }
  }
  double contacts_interior = 0.0;
  for (const auto& pr : pairs) contacts_interior += interior[pr.i] + interior[pr.j];
  const double area = (bhi.x() - blo.x()) * (bhi.y() - blo.y());
  const auto nl = static_cast<double>(bn.layer_particles);
  bn.measured_solid_fraction = thickness > 0.0 && nl > 0 ? v_layer / (area * thickness) : 0.0;
  bn.solid_fraction = thickness > 0.0 && nl > 0 ? std::min(BedNetwork::max_solid_fraction, bn.measured_solid_fraction)
                                                : 0.6;
  bn.coordination = n_interior >= 100 ? contacts_interior / static_cast<double>(n_interior)
                    : nl > 0           ? std::max(1.0, contacts_layer / nl)
                                       : 6.0;
  bn.pipe_factor = physics::consolidated_pipe_factor(bn.coordination);
  bn.d32 = nl > 0 ? 2.0 * r3 / r2 : d50;

  Network& net = bn.network;
  net.heat_mass.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double r = p0.radius[i];
    if (st[i] == State::substrate) {
      const double d = spacing > 0.0 ? spacing : 2.0 * r;
      net.heat_mass[i] = o.density * d * d * d;
    } else {
      net.heat_mass[i] = p0.mass[i] > 0.0 ? p0.mass[i] : o.density * 4.0 / 3.0 * pi * r * r * r;
    }
    if (!(net.heat_mass[i] > 0.0))
      throw Error("particle " + std::to_string(p0.id[i]) + " has no heat capacity (mass and material density are 0)");
  }
  std::unordered_map<std::int64_t, std::uint32_t> index_of;
  index_of.reserve(n);
  for (std::size_t i = 0; i < n; ++i) index_of[p0.id[i]] = static_cast<std::uint32_t>(i);
  for (const auto& b : bed.bonds.pairs) {
    auto a = index_of.find(b[0]), c = index_of.find(b[1]);
    if (a == index_of.end() || c == index_of.end())
      throw Error("bond between particles " + std::to_string(b[0]) + " and " + std::to_string(b[1]) +
                  " names a particle the bed does not hold");
    bn.bonded.insert(BedNetwork::bond_key(a->second, c->second));
  }
  auto contact_g = [&](std::uint32_t i, std::uint32_t j, double gap) {
    const double ri = p0.radius[i], rj = p0.radius[j];
    return 2.0 * physics::contact_radius(ri, rj, gap, o.contact_radius_ratio * std::min(ri, rj));
  };
  std::unordered_set<std::uint64_t> linked;
  for (const auto& pr : pairs) {
    const bool si = st[pr.i] == State::substrate, sj = st[pr.j] == State::substrate;
    const double len = pr.branch.norm();
    double g;
    LinkKind kind = LinkKind::contact;
    if (si && sj) {
      const double d = p0.radius[pr.i] + p0.radius[pr.j];
      g = d * d / len;  // calibrated simple cubic pipe, G = k d
      kind = LinkKind::substrate;
    } else if (bn.bonded.count(BedNetwork::bond_key(pr.i, pr.j)) ||
               ((si || sj) && (st[pr.i] == State::consolidated || st[pr.j] == State::consolidated))) {
      g = bn.bond_geometry(p0, pr.i, pr.j, len);
      kind = LinkKind::pipe;
    } else {
      g = contact_g(pr.i, pr.j, pr.gap);
    }
    net.add_link(pr.i, pr.j, g);
    bn.link_kind.push_back(kind);
    bn.link_length.push_back(len);
    linked.insert(BedNetwork::bond_key(pr.i, pr.j));
  }
  for (const auto& b : bed.bonds.pairs) {  // bonds whose particles drifted apart still conduct
    const auto i = index_of[b[0]], j = index_of[b[1]];
    if (linked.count(BedNetwork::bond_key(i, j))) continue;
    const double len = pbox.minimum_image(p0.position[i], p0.position[j]).norm();
    net.add_link(i, j, bn.bond_geometry(p0, i, j, len));
    bn.link_kind.push_back(LinkKind::pipe);
    bn.link_length.push_back(len);
  }
  // Rattlers: a particle that touches nothing (DEM beds have caged particles with no contact) would absorb the
  // laser with no way to lose the heat. In a real bed the gas and radiation couple it to its neighbours; it is
  // linked to its nearest neighbour within isolated_gap × d50 by the touching-powder conductance 2 a (a = ratio R),
  // which is of the order of the argon-gap conductance k_gas π R² / gap for gaps of a tenth of R.
  {
    std::vector<std::uint32_t> degree(n, 0);
    for (std::size_t l = 0; l < net.links(); ++l) {
      ++degree[net.li[l]];
      ++degree[net.lj[l]];
    }
    if (std::find(degree.begin(), degree.end(), 0u) != degree.end() && n > 1) {
      const auto wide = find_neighbour_pairs(p0.position, p0.radius, pbox, o.isolated_gap * d50);
      std::vector<const NeighbourPair*> nearest(n, nullptr);
      for (const auto& pr : wide)
        for (auto k : {pr.i, pr.j})
          if (degree[k] == 0 && (!nearest[k] || pr.gap < nearest[k]->gap)) nearest[k] = &pr;
      for (std::size_t k = 0; k < n; ++k) {
        const NeighbourPair* pr = nearest[k];
        if (!pr || linked.count(BedNetwork::bond_key(pr->i, pr->j))) continue;
        const double ri = p0.radius[pr->i], rj = p0.radius[pr->j];
        net.add_link(pr->i, pr->j, 2.0 * o.contact_radius_ratio * std::min(ri, rj));
        bn.link_kind.push_back(LinkKind::rattler);
        bn.link_length.push_back(pr->branch.norm());
        linked.insert(BedNetwork::bond_key(pr->i, pr->j));
        ++bn.isolated_linked;
      }
    }
  }
  build_surface(bn, bed, o);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& x = p0.position[i];
    const double r = p0.radius[i];
    for (int f = 0; f < 5; ++f) {  // the top (+z) acts on the exposed surface, below
      const auto& fc = o.faces[static_cast<std::size_t>(f)];
      if (fc.kind == FaceCondition::Kind::adiabatic) continue;
      const int axis = f / 2;
      if (bed.box.periodic[static_cast<std::size_t>(axis)]) continue;
      const double dist = f % 2 == 0 ? x[axis] - blo[axis] : bhi[axis] - x[axis];
      if (dist > r * 1.25) continue;
      const bool dense = st[i] != State::powder;
      const double cell = st[i] == State::substrate && spacing > 0.0 ? spacing : 2.0 * r;
      const double face_area = dense ? cell * cell : pi * r * r;
      if (fc.kind == FaceCondition::Kind::fixed_temperature) {
        const double g = dense ? face_area / std::max(dist, 0.25 * r) : 2.0 * o.contact_radius_ratio * r;
        net.add_bath(static_cast<std::uint32_t>(i), g, 0.0, fc.temperature);
      } else {
        net.add_bath(static_cast<std::uint32_t>(i), 0.0, fc.h * face_area, fc.temperature);
      }
    }
  }
  // The top face: on every exposed particle, through its exposed area (fixed: over the distance from its centre to
  // its top, r; convective: h A).
  if (const auto& fc = o.faces[5]; fc.kind != FaceCondition::Kind::adiabatic && !bed.box.periodic[2]) {
    for (std::size_t s = 0; s < net.surface_particle.size(); ++s) {
      const auto i = net.surface_particle[s];
      const double a = net.surface_area[s];
      if (fc.kind == FaceCondition::Kind::fixed_temperature)
        net.add_bath(i, a / p0.radius[i], 0.0, fc.temperature);
      else
        net.add_bath(i, 0.0, fc.h * a, fc.temperature);
    }
  }
  bn.adj_start.assign(n + 1, 0);
  for (std::size_t l = 0; l < net.links(); ++l) {
    ++bn.adj_start[net.li[l] + 1];
    ++bn.adj_start[net.lj[l] + 1];
  }
  for (std::size_t i = 0; i < n; ++i) bn.adj_start[i + 1] += bn.adj_start[i];
  bn.adj.resize(bn.adj_start[n]);
  bn.adj_nb.resize(bn.adj_start[n]);
  {
    std::vector<std::uint32_t> fill(bn.adj_start.begin(), bn.adj_start.end() - 1);
    for (std::size_t l = 0; l < net.links(); ++l) {
      const std::uint32_t a = fill[net.li[l]]++, b = fill[net.lj[l]]++;
      bn.adj[a] = bn.adj[b] = static_cast<std::uint32_t>(l);
      bn.adj_nb[a] = net.lj[l];
      bn.adj_nb[b] = net.li[l];
    }
  }
  bn.exposed = bn.surface.top;
  bn.surface_index.assign(n, -1);
  for (std::size_t s = 0; s < net.surface_particle.size(); ++s)
    bn.surface_index[net.surface_particle[s]] = static_cast<std::int32_t>(s);
  bn.baths_of.assign(n, {});
  for (std::size_t b = 0; b < net.bath_particle.size(); ++b)
    bn.baths_of[net.bath_particle[b]].push_back(static_cast<std::uint32_t>(b));
  return bn;
}

}  // namespace lpbf::thermal
