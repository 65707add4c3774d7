// The thermal scan model after the domain review (commit 2dce1fb), one test (or group) per finding, each against a
// closed form, a conservation law or a stated reference, with its tolerance:
//   1. absorption: the material's A on dense and molten surface, Gusarov's q(0) on unmelted powder;
//   2. bonds: only between molten/dense contacts (not cold powder, not rattler links), and the network a cooling
//      rebuilds from the bonds is the one the scan ended with;
//   3. consolidated and substrate lattices diffuse at the bulk's k/(ρc);
//   4. evaporation and radiation cap the surface near boiling and close the energy ledger;
//   5. the top face acts on the exposed surface;
//   7. the energy ledger: Gusarov's q(0) on a real deposited bed, the ledger's own checks, the active region;
//   8. per-track melt-pool widths of a two-track scan.
// Each test's comment states what the old code (befa00c, the parent of 2dce1fb) gave, measured with the same
// scene on a worktree of befa00c where its API allowed. Three tests are skipped with "BUG:" (bugs found while
// writing these; the comment above each gives the measurement): implicit default steps on a dwell, the time
// loop's stretched last step, and the collapsed melt's absorber off the exposed surface.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>

#include "core/error.hpp"
#include "physics/gusarov.hpp"
#include "physics/material.hpp"
#include "physics/psd.hpp"
#include "physics/surface_loss.hpp"
#include "stages/deposit.hpp"
#include "physics/conduction.hpp"
#include "stages/scan.hpp"
#include "stages/scrape.hpp"
#include "support/scan_fixtures.hpp"

using namespace lpbf;
using namespace lpbf::stages;
using namespace lpbf::test;

namespace {

constexpr double pi = std::numbers::pi;
const physics::MeltingRange steel{1675, 1708, 2.7e5};

double rel(double a, double b) { return std::abs(a - b) / std::abs(b); }

ScanMaterial material_316L() { return scan_material(physics::find_material("316L")); }
// 316L with the flat solid's absorptivity (optical.absorptivity 0.30) instead of the calibrated model constant and
// no melt conductivity factor: the evaporation cap's numbers below do not move when the calibration does.
ScanMaterial flat_316L() {
  const auto mat = physics::find_material("316L");
  ScanMaterial m = scan_material(mat, 1.0);
  m.absorptivity = mat.absorptivity;
  return m;
}

// Constant k, c (no evaporation data: the scans below that use it turn evaporation off).
ScanMaterial constant_material(double k = 20.0, double c = 500.0, double rho = 7950.0) {
  ScanMaterial m;
  m.name = "constant";
  m.properties = thermal::constant_properties(k, c, steel);
  m.density = rho;
  m.powder_reflectivity = 0.7;
  m.absorptivity = 0.3;
  return m;
}


// The energy_ledger observable: {delivered, absorbed powder, absorbed substrate, sensible, latent, boundary,
// absorbed dense, radiation, evaporation} per sample.
struct LedgerSample {
  double time, delivered, absorbed;
};
std::vector<LedgerSample> ledger_samples(const io::StageFile& bed) {
  const auto& ob = bed.observables.at("energy_ledger");
  std::vector<LedgerSample> s;
  const std::size_t c = ob.columns;
  for (std::size_t k = 0; k < ob.time.size(); ++k) {
    const double* v = &ob.value[k * c];
    s.push_back({ob.time[k], v[0], v[1] + v[2] + v[6]});
  }
  return s;
}

std::map<std::int64_t, std::size_t> index_by_id(const Particles& p) {
  std::map<std::int64_t, std::size_t> m;
  for (std::size_t i = 0; i < p.size(); ++i) m[p.id[i]] = i;
  return m;
}

double wall_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The surface temperature at which evaporation and radiation alone carry off an absorbed flux q (W/m²): an upper
// bound on a surface under that flux (conduction only removes more), by bisection on lib/physics/surface_loss.hpp.
double evaporation_limited_temperature(const ScanMaterial& m, double q) {
  physics::SurfaceLossModel s;
  s.emissivity = m.emissivity;
  s.evaporation = true;
  s.vaporisation_heat = m.vaporisation_heat;
  s.molar_mass = m.molar_mass;
  s.boiling_temperature = m.boiling;
  double lo = 1000.0, hi = 20000.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (physics::surface_flux(s, mid).total() < q ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// Finding 1: absorption after melting.

// (a) A bare plate (substrate lattice only, layer 1 of thickness 0, stage "deposit") under a 2 µs dwell of 20 W
// in its middle: everything the beam meets is dense, so absorbed/delivered is A exactly (1e-9), for both sources,
// with the material's A (316L: its calibrated [model] absorptivity, 0.436) and with ScanOptions::absorptivity (0.45); and the whole beam falls on the
// bed (delivered = P t).
// Old code (measured on befa00c, the same plate as stage "scrape"): the Gusarov source refused the bed ("the
// Gusarov source needs a powder layer (layer thickness 0 m, 0 particles in it)"), and the surface Gaussian
// absorbed its default A = Gusarov q(0) of the (absent) layer: 0, i.e. absorbed/delivered = 0.000000 (0.45 only
// when ScanOptions::absorptivity was given; the material had no absorptivity).
TEST(ScanFindings, bare_plate_absorbs_the_dense_absorptivity_with_both_sources) {
  const double d = 10e-6, P = 20.0, t = 2e-6;
  const auto plate = lattice_bed(20, 20, 4, 0, d);
  const auto m = material_316L();
  ASSERT_DOUBLE_EQ(m.absorptivity, physics::find_material("316L").model_absorptivity);  // 316L.toml [model]
  ASSERT_GT(m.absorptivity, 0.30);  // the calibrated value, not the flat solid's
  for (auto source : {SourceModel::gusarov, SourceModel::surface_gaussian})
    for (double A : {-1.0, 0.45}) {
      ScanOptions o;
      o.source = source;
      o.spot_radius = source == SourceModel::gusarov ? 42e-6 : 30e-6;
      if (A > 0) o.absorptivity = A;
      const double expected = A > 0 ? A : m.absorptivity;
      const auto res = scan(plate, dwell_path({100e-6, 0.0}, P, t), m, o);
      const double ratio = res.ledger.absorbed() / res.ledger.delivered;
      std::printf("bare plate, %s, A = %.2f: absorbed/delivered %.12f, delivered %.6e J (P t = %.6e J), dense "
                  "share %.12f\n",
                  source == SourceModel::gusarov ? "gusarov" : "surface gaussian", expected, ratio,
                  res.ledger.delivered, P * t, res.ledger.absorbed_dense / res.ledger.absorbed());
      EXPECT_LT(std::abs(ratio - expected), 1e-9);
      EXPECT_LT(rel(res.ledger.delivered, P * t), 1e-12);
      EXPECT_EQ(res.ledger.absorbed_powder, 0.0);
      EXPECT_EQ(res.absorptance_model, 0.0);  // no layer
      EXPECT_DOUBLE_EQ(res.dense_absorptivity, expected);
    }
}

// (b) A powder lattice (2 rows of 10 µm, λ = 2, ρ = 0.7: q(0) = 0.75694) on a substrate lattice under a 60 W
// Gusarov dwell (R = 30 µm) of 300 µs, 316L with evaporation. The first interval (one 1.34 µs step, before anything
// melts) absorbs q(0) within 0.5 % (measured 0.75694); once the powder under the spot (centres within R of the
// axis, and every particle covering a column the beam reaches) has melted, the beam meets only melt and dense
// surface, and the last 20 µs absorb A = 0.30 within 1 % (measured 0.30000).
// Old code (befa00c, same scene, no evaporation there): the layer kept absorbing Gusarov's q(0) (with its lattice
// coverage factor) after it had melted: measured 0.75356 in the first interval and 0.75356 in the last 20 µs
// (+151 % over A), Tmax 8211 K. What the melt reflects is let go here (capture_reflection off): the test after the
// next one measures the powder walls' catch.
TEST(ScanFindings, powder_absorbs_q0_until_it_melts_then_the_melt_absorbs_A) {
  const double d = 10e-6, R = 30e-6, P = 60.0, dwell = 300e-6;
  auto bed = lattice_bed(20, 20, 3, 2, d);
  const auto m = material_316L();
  ScanOptions o;
  o.capture_reflection = false;
  o.spot_radius = R;
  o.extinction = 2.0 / bed.layer.thickness;
  o.observe_every = 1e-6;
  const io::Vec2 c(100e-6, 0.0);
  const auto t0 = std::chrono::steady_clock::now();
  const auto res = scan(bed, dwell_path(c, P, dwell), m, o);
  const double q0 = physics::gusarov_absorptance({0.7, 2.0});
  EXPECT_NEAR(res.absorptance_model, q0, 1e-12);
  const auto s = ledger_samples(res.bed);
  ASSERT_GT(s.size(), 30u);
  const double early = (s[1].absorbed - s[0].absorbed) / (s[1].delivered - s[0].delivered);
  // The late interval: from the sample nearest dwell - 20 µs to the end.
  std::size_t k = 0;
  while (k + 1 < s.size() && s[k].time < dwell - 20e-6 - 1e-12) ++k;
  const double late = (s.back().absorbed - s[k].absorbed) / (s.back().delivered - s[k].delivered);
  // Every powder particle under the spot (centre within R of the axis) has melted.
  std::size_t under = 0, fused = 0;
  const auto& p = res.bed.particles;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.position[i].z() < 0 || std::hypot(p.position[i].x() - c.x(), p.position[i].y() - c.y()) > R) continue;
    ++under;
    fused += p.state[i] != State::powder;
  }
  std::printf("powder dwell: first %.2f us absorbs %.5f (q0 %.5f), last %.1f us absorbs %.5f (A %.2f); %zu of %zu "
              "powder particles under the spot fused; Tmax %.0f K; %.2f s\n",
              s[1].time * 1e6, early, q0, (s.back().time - s[k].time) * 1e6, late, m.absorptivity, fused, under,
              res.max_temperature, wall_since(t0));
  EXPECT_LT(rel(early, q0), 5e-3);
  EXPECT_EQ(fused, under);
  EXPECT_LT(rel(late, m.absorptivity), 1e-2);
  EXPECT_LT(res.ledger.relative_error(), 1e-9);
}

// The powder dwell above (60 W, R = 30 µm, 300 µs): wherever the beam meets dense or molten surface, the particle
// that absorbs is the exposed one, so it can evaporate: no particle may exceed the temperature at which evaporation
// and radiation alone carry off the peak absorbed flux A 3P/(πR²) = 1.91e10 W/m² (4608 K).
// BUG (ScanOptions::collapse_melt, default true since db1604e, lpbf-scan --melt-surface collapsed; lib/stages/
// heat_source.cpp HeatSource::melted): with the melt "collapsed" the beam's share A goes to the dense particle under
// the layer (here the substrate's top row), but the exposed surface (thermal::SurfaceGrid, Network::surface_*) stays
// the molten powder particle above it, built once from the initial geometry: the absorber cannot evaporate or
// radiate. Measured: Tmax 5125 K on a substrate particle (z = −5 µm), evaporation 1.27e-4 J of 5.63e-3 J absorbed;
// with collapse_melt = false (the melt absorbs in place, as at 2dce1fb): 4487 K on the top powder row, evaporation
// 2.92e-3 J. Old code (befa00c): no evaporation at all, 8211 K.
TEST(ScanFindings, the_particle_that_absorbs_on_melt_is_the_one_that_evaporates) {
  const double d = 10e-6, R = 30e-6, P = 60.0;
  const auto bed = lattice_bed(20, 20, 3, 2, d);
  const auto m = material_316L();
  ScanOptions o;
  o.spot_radius = R;
  o.extinction = 2.0 / bed.layer.thickness;
  const auto res = scan(bed, dwell_path({100e-6, 0.0}, P, 300e-6), m, o);
  const double bound = evaporation_limited_temperature(m, m.absorptivity * 3.0 * P / (pi * R * R));
  const auto& p = res.bed.particles;
  std::size_t h = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p.peak_temperature[i] > p.peak_temperature[h]) h = i;
  std::printf("powder dwell: Tmax %.0f K (bound %.0f K) on a particle of state %d at z = %.1f um; evaporation %.3e J "
              "of %.3e J absorbed\n",
              res.max_temperature, bound, static_cast<int>(p.state[h]), p.position[h].z() * 1e6, res.ledger.evaporation,
              res.ledger.absorbed());
  EXPECT_LT(res.max_temperature, bound);
}

// The powder walls around a melted pool catch what the melt reflects (heat_source.hpp): a 60 µm powder lattice
// (6 rows of 10 µm, solid fraction π/6, so the collapsed melt lies H = (1 − π/6) 60 µm = 28.6 µm below the powder's
// top) melted within 60 µm of the axis, a narrow beam (Gusarov support 5 µm) on its middle, over one particle. Every beam column is
// melt: A goes to the dense surface, and of the reflected 1 − A the walls catch the ring's view factor H²/(w² + H²),
// averaged over the 16 directions with w each direction's distance to the first powder that covers a column
// (found here from the particles: a point is covered within r + d50/4 of an unmelted centre and under no melted
// particle's disc), times q(0).
// Closed form within 4 % (the columns are 2 µm). On the bare plate (no layer) the catch is exactly 0 and the
// deposit is the same as with the rule off. Old code (f7d791b): no catch, the melt absorbed A = 0.30 only.
TEST(ScanFindings, powder_walls_catch_their_view_factor_of_what_the_melt_reflects) {
  constexpr double pi = std::numbers::pi;
  const double d = 10e-6, w = 60e-6, P = 1.0, A = 0.3;
  const io::Vec2 c(205e-6, 5e-6);  // on a particle's axis: the beam's columns all lie over its sphere
  auto bed = lattice_bed(40, 40, 2, 6, d);
  thermal::BedNetworkOptions bo;
  bo.density = 7950.0;
  bo.surface_cell = 2e-6;
  auto bn = thermal::build_bed_network(bed, bo);
  HeatSourceOptions hso;
  hso.radius = 5e-6;
  hso.dense_absorptivity = A;
  hso.collapse_melt = true;
  hso.capture_reflection = true;
  HeatSource source(bed.particles, bn, hso);
  const auto& p = bed.particles;
  const double H = (1.0 - bn.solid_fraction) * bn.layer_thickness;
  EXPECT_NEAR(bn.solid_fraction, pi / 6.0, 1e-9);
  EXPECT_NEAR(source.wall_height(), H, 1e-15);
  std::vector<std::size_t> unmelted, melted;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.state[i] != State::powder) continue;
    if (std::hypot(p.position[i].x() - c.x(), p.position[i].y() - c.y()) <= w) {
      source.melted(static_cast<std::uint32_t>(i));
      melted.push_back(i);
    } else {
      unmelted.push_back(i);
    }
  }
  // The ring's view factor, direction by direction. A point is powder within r + d50/4 of an unmelted centre, unless
  // a melted particle's disc lies over it (the melt engulfs what is under it: HeatSource::melted).
  auto within = [&](const std::vector<std::size_t>& set, double x, double y, double reach) {
    for (std::size_t i : set)
      if (std::hypot(x - p.position[i].x(), y - p.position[i].y()) <= reach) return true;
    return false;
  };
  double F = 0.0;
  for (int k = 0; k < 16; ++k) {
    const double phi = 2.0 * pi * (k + 0.5) / 16;
    double t = 0.0;
    for (;; t += 0.05e-6) {
      const double x = c.x() + t * std::cos(phi), y = c.y() + t * std::sin(phi);
      if (within(unmelted, x, y, 0.5 * d + 0.25 * bn.d50) && !within(melted, x, y, 0.5 * d)) break;
    }
    F += H * H / (t * t + H * H) / 16;
  }
  std::vector<double> Q(p.size(), 0.0);
  std::vector<std::uint32_t> receivers;
  const auto a = source.deposit(c, P, Q, receivers);
  const double expected = P * (1.0 - A) * source.absorptance() * F;
  double to_unmelted = 0.0;
  for (std::size_t i : unmelted) to_unmelted += Q[i];
  std::printf("powder walls: H %.1f um, view factor %.4f, caught %.5f W (closed form %.5f W), dense %.5f W\n", H * 1e6, F,
              a.captured, expected, a.dense);
  EXPECT_NEAR(a.dense, P * A, 1e-12);
  EXPECT_NEAR(a.captured / expected, 1.0, 0.04);
  EXPECT_NEAR(to_unmelted, a.captured, 1e-12);  // all of it on the unmelted powder
  EXPECT_NEAR(a.absorbed(), P * A + a.captured, 1e-12);

  // The bare plate: nothing to catch it.
  auto plate = lattice_bed(40, 40, 3, 0, d);
  auto pn = thermal::build_bed_network(plate, bo);
  HeatSource bare(plate.particles, pn, hso);
  hso.capture_reflection = false;
  HeatSource without(plate.particles, pn, hso);
  std::vector<double> Qa(plate.particles.size(), 0.0), Qb(Qa);
  receivers.clear();
  const auto on = bare.deposit(c, P, Qa, receivers);
  receivers.clear();
  const auto off = without.deposit(c, P, Qb, receivers);
  EXPECT_EQ(on.captured, 0.0);
  EXPECT_EQ(Qa, Qb);
  EXPECT_EQ(on.absorbed(), off.absorbed());
}

// Beside the part, the powder of the layers before lies loose on the plate: a column whose dense material lies more
// than a layer below the layer's bottom has no absorber under the layer (heat_source.cpp, the HeatSource
// constructor). A 2-row layer (10 µm rows, λ = 2) over 6 rows of older powder, which is consolidated on one half (x
// < 200 µm: the part) and loose on the other, on 2 substrate rows. Over the part, Gusarov's q(λ) goes to the part's
// top; over the loose half the layer keeps all of q(0) (Gusarov's q(0) − q(λ) and q(λ)), and once the layer has
// melted there (the melt collapsed), the melt absorbs A itself. Nothing more than a layer under the layer's bottom
// receives the beam, to round-off. Old code (before this rule): q(λ) and, after the melt, all of A P went to the
// plate's top row, 60 µm under the layer (measured: 0.0874 W and 0.3 W of 1 W).
TEST(ScanFindings, a_column_over_loose_powder_has_no_absorber_under_the_layer) {
  const double d = 10e-6, P = 1.0, A = 0.3, R = 50e-6;
  auto bed = lattice_bed(40, 20, 2, 8, d);
  bed.layer.thickness = 2 * d;  // the top two rows: the layers before are the 6 rows under them
  const double bottom = bed.layer.top - bed.layer.thickness;
  auto& p = bed.particles;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p.state[i] == State::powder && p.position[i].z() < bottom && p.position[i].x() < 20 * d)
      p.state[i] = State::consolidated;
  thermal::BedNetworkOptions bo;
  bo.density = 7950.0;
  auto bn = thermal::build_bed_network(bed, bo);
  HeatSourceOptions hso;
  hso.radius = R;
  hso.dense_absorptivity = A;
  hso.extinction = 1.0 / d;
  hso.collapse_melt = true;
  HeatSource source(bed.particles, bn, hso);
  const double q0 = source.absorptance(), qL = source.substrate_share();
  ASSERT_GT(qL, 0.01);
  auto deposit = [&](io::Vec2 c, double* deep) {
    std::vector<double> Q(p.size(), 0.0);
    std::vector<std::uint32_t> receivers;
    const auto a = source.deposit(c, P, Q, receivers);
    *deep = 0.0;
    for (auto i : receivers)
      if (p.position[i].z() < bottom - bed.layer.thickness) *deep += Q[i];
    return a;
  };
  double deep = 0.0;
  const io::Vec2 part(10 * d, 0.0), loose(30 * d, 0.0);
  const auto on_part = deposit(part, &deep);
  EXPECT_NEAR(on_part.substrate, qL * P, 1e-12);  // the part's top, one row under the layer
  EXPECT_NEAR(on_part.absorbed(), q0 * P, 1e-12);
  const auto on_loose = deposit(loose, &deep);
  std::printf("over the part: substrate %.5f W of q(lambda) %.5f W; over loose powder: substrate %.3g W, layer %.5f W "
              "(q(0) %.5f W), deep %.3g W\n",
              on_part.substrate, qL * P, on_loose.substrate, on_loose.powder, q0 * P, deep);
  EXPECT_EQ(on_loose.substrate, 0.0);
  EXPECT_NEAR(on_loose.powder, q0 * P, 1e-12);
  EXPECT_LT(deep, 1e-15);
  // The layer melted under the beam over the loose half.
  for (std::size_t i = 0; i < p.size(); ++i)
    if (bn.in_layer[i] && std::abs(p.position[i].x() - loose.x()) < R + 2 * d && std::abs(p.position[i].y()) < R + 2 * d)
      source.melted(static_cast<std::uint32_t>(i));
  const auto melted = deposit(loose, &deep);
  std::printf("melted over loose powder: dense %.5f W (A P %.5f W), deep %.3g W\n", melted.dense, A * P, deep);
  EXPECT_NEAR(melted.dense, A * P, 1e-12);
  EXPECT_LT(deep, 1e-15);
}

// A segment whose remaining time is just above the explicit bound (within the 0.1 % the time loop stretches a last
// step by, to avoid a sliver step) must still run.
// BUG (lib/stages/scan.cpp, the time loop: `if (seg_end - t - dt < 1e-3 * dt) dt = seg_end - t;` after
// dt = min(dt_max, seg_end - t)): the stretched step exceeds the explicit bound and Solver::step refuses it
// ("time step 1.33712e-06 s exceeds the explicit stability bound 1.33646e-06 s"), so a run fails for some segment
// durations: here a dwell of 2.0005 bounds (2.0000 and 2.0011 run). The old code had the same loop (befa00c failed
// a 2 µs dwell on this plate, 2.0001 of its bounds, with the same message).
TEST(ScanFindings, a_segment_just_longer_than_whole_explicit_steps_runs) {
  const auto plate = lattice_bed(20, 20, 4, 0, 10e-6);
  const auto m = material_316L();
  thermal::BedNetworkOptions bo;
  bo.density = m.density;
  const auto bn = thermal::build_bed_network(plate, bo);
  const double bound = thermal::Solver(bn.network, m.properties, plate.particles.temperature, {}).stable_time_step();
  ScanOptions o;
  o.source = SourceModel::surface_gaussian;
  for (double f : {2.0, 2.0005, 2.0011}) {
    EXPECT_NO_THROW({
      const auto r = scan(plate, dwell_path({100e-6, 0.0}, 20.0, f * bound), m, o);
      std::printf("dwell of %.4f explicit bounds: %zu steps\n", f, r.steps);
    }) << f;
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Finding 2: bonds.

// A line over a powder lattice on a substrate (316L, 40 W, 1 m/s, R = 30 µm) with a rattler in the track: the top
// row particle at (85, 5, 15) µm shrunk to radius 0.45 d, so it touches nothing and is linked only to its nearest
// neighbour by a rattler link. After the scan every bond joins two particles that are not powder, and the
// rattler, although it and its linked neighbour both melted, has no bond.
// Old code (befa00c, same scene, no evaporation there): every link of a melting particle became a pipe, the rattler
// link included, and a bond was recorded wherever both ends were molten or dense: measured 1 bond on the rattler
// (peak 6957 K), 892 bonds in all. No bond to cold powder was recorded there either (0: the old code made those
// links pipes without recording them; the consistency test below is what catches that).
TEST(ScanFindings, bonds_join_only_fused_or_dense_particles_and_never_a_rattler) {
  const double d = 10e-6;
  auto bed = lattice_bed(24, 12, 3, 2, d);
  std::int64_t rattler_id = -1;
  for (std::size_t i = 0; i < bed.particles.size(); ++i) {
    const Vec3& x = bed.particles.position[i];
    if (std::abs(x.x() - 85e-6) < 1e-9 && std::abs(x.y() - 5e-6) < 1e-9 && std::abs(x.z() - 15e-6) < 1e-9) {
      bed.particles.radius[i] = 0.45 * d;
      bed.particles.mass[i] = 7950.0 * 4.0 / 3.0 * pi * std::pow(0.45 * d, 3);
      rattler_id = bed.particles.id[i];
    }
  }
  ASSERT_GE(rattler_id, 0);
  std::int64_t neighbour_id = -1;  // the other end of the rattler link
  {
    thermal::BedNetworkOptions bo;
    bo.density = 7950.0;
    const auto bn = thermal::build_bed_network(bed, bo);
    ASSERT_EQ(bn.isolated_linked, 1u);
    for (std::size_t l = 0; l < bn.network.links(); ++l)
      if (bn.link_kind[l] == thermal::LinkKind::rattler) {
        const auto i = bn.network.li[l], j = bn.network.lj[l];
        neighbour_id = bed.particles.id[bed.particles.id[i] == rattler_id ? j : i];
        EXPECT_TRUE(bed.particles.id[i] == rattler_id || bed.particles.id[j] == rattler_id);
      }
  }
  ASSERT_GE(neighbour_id, 0);
  ScanOptions o;
  o.spot_radius = 30e-6;
  o.extinction = 2.0 / bed.layer.thickness;
  const auto res = scan(bed, line_path({30e-6, 0.0}, {200e-6, 0.0}, 40.0, 1.0), material_316L(), o);
  const auto& p = res.bed.particles;
  const auto idx = index_by_id(p);
  std::size_t with_powder = 0, on_rattler = 0;
  for (const auto& b : res.bed.bonds.pairs) {
    const auto i = idx.at(b[0]), j = idx.at(b[1]);
    with_powder += p.state[i] == State::powder || p.state[j] == State::powder;
    on_rattler += b[0] == rattler_id || b[1] == rattler_id;
  }
  const auto r = idx.at(rattler_id);
  std::size_t fused_powder = 0, powder_left = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    fused_powder += p.state[i] == State::consolidated || p.state[i] == State::molten;
    powder_left += p.state[i] == State::powder;
  }
  std::printf("bonds: %zu formed, %zu with a powder particle, %zu on the rattler (peak %.0f K, state %d; its linked "
              "neighbour's peak %.0f K); %zu fused, %zu powder left; Tmax %.0f K\n",
              res.bed.bonds.pairs.size(), with_powder, on_rattler, p.peak_temperature[r], static_cast<int>(p.state[r]),
              p.peak_temperature[idx.at(neighbour_id)], fused_powder, powder_left, res.max_temperature);
  EXPECT_GT(res.bonds_formed, 50u);
  EXPECT_GT(powder_left, 0u);  // cold powder beside the track
  EXPECT_EQ(with_powder, 0u);
  EXPECT_GE(p.peak_temperature[r], steel.liquidus);                        // the rattler melted,
  EXPECT_GE(p.peak_temperature[idx.at(neighbour_id)], steel.liquidus);     // so did its linked neighbour,
  EXPECT_EQ(on_rattler, 0u);                                               // and it bonded with nothing
}

// The decisive consistency check: a line scan followed by cool_time T equals, on every particle's temperature
// within 1e-9 relative, the same scan without cool_time followed by a laser-off run (ScanOptions::laser_off,
// max_time = T) on its output bed; both explicit with the same fixed time step, so the step sequences agree.
// The cooling rebuilds its network from the bed's bonds (pipes) and states (contacts elsewhere): this holds only
// if the scan's network at its end is exactly that one.
// Old code (befa00c, same scene and steps): the scan turned every contact of a melting particle into a pipe, also
// to cold powder, but recorded bonds only between fused/dense particles, so the cooling conducted through contacts
// where the scan had pipes: measured worst relative temperature difference 0.70, on a powder particle beside the
// track (1618 K after the continuing scan, 488 K after the rebuilt cooling).
TEST(ScanFindings, cooling_after_the_scan_equals_a_laser_off_run_on_its_output) {
  const double d = 10e-6;
  const auto bed = lattice_bed(24, 12, 3, 2, d);
  const auto m = constant_material(20.0, 500.0);
  ScanOptions o;
  o.spot_radius = 30e-6;
  o.extinction = 2.0 / bed.layer.thickness;
  o.evaporation = false;  // the constant material has no evaporation data
  {
    thermal::BedNetworkOptions bo;
    bo.density = m.density;
    const auto bn = thermal::build_bed_network(bed, bo);
    thermal::Solver s(bn.network, m.properties, bed.particles.temperature, {});
    o.time_step = 0.4 * s.stable_time_step();  // the bonded network's bound is ~0.9 of this one's (old code: ~0.5)
  }
  const double T = 40.5 * 1e-6;  // 40.5 µs: the last step a half step in both runs
  const auto path = line_path({30e-6, 0.0}, {180e-6, 0.0}, 25.0, 1.0);
  const auto t0 = std::chrono::steady_clock::now();
  ScanOptions with_cool = o;
  with_cool.cool_time = T;
  const auto a = scan(bed, path, m, with_cool);
  const auto b0 = scan(bed, path, m, o);
  ScanOptions off = o;
  off.laser_off = true;
  off.max_time = T;
  const auto b = scan(b0.bed, path, m, off);
  const auto& pa = a.bed.particles;
  const auto& pb = b.bed.particles;
  ASSERT_EQ(pa.size(), pb.size());
  const auto ib = index_by_id(pb);
  double worst = 0.0, worst_dT = 0.0;
  std::size_t worst_i = 0;
  for (std::size_t i = 0; i < pa.size(); ++i) {
    const std::size_t j = ib.at(pa.id[i]);
    const double e = rel(pb.temperature[j], pa.temperature[i]);
    if (e > worst) {
      worst = e;
      worst_i = i;
      worst_dT = pb.temperature[j] - pa.temperature[i];
    }
  }
  std::printf("scan + cool_time vs scan then laser-off: worst relative temperature difference %.3e (%.3g K, particle "
              "id %lld state %d at %.3f K); bonds %zu / %zu; hottest at the end %.0f K; steps %zu + %zu vs %zu; "
              "%.2f s\n",
              worst, worst_dT, static_cast<long long>(pa.id[worst_i]), static_cast<int>(pa.state[worst_i]),
              pa.temperature[worst_i], a.bed.bonds.pairs.size(), b.bed.bonds.pairs.size(),
              *std::max_element(pa.temperature.begin(), pa.temperature.end()), b0.steps, b.steps, a.steps,
              wall_since(t0));
  EXPECT_GT(b0.melted, 20u);
  EXPECT_GT(*std::max_element(pa.temperature.begin(), pa.temperature.end()), 400.0);  // still hot: a real test
  EXPECT_EQ(a.steps, b0.steps + b.steps);
  EXPECT_EQ(a.bed.bonds.pairs.size(), b.bed.bonds.pairs.size());
  EXPECT_LT(worst, 1e-9);
}

// ---------------------------------------------------------------------------------------------------------------
// Finding 3: diffusivity of consolidated and substrate lattices.

namespace {

// Decay rate (1/s) of the mode cos(π x / L) of a bar of nx × 3 × 3 cells of spacing d along x (adiabatic ends,
// periodic in y and z so every particle but the two end planes has its six neighbours), laser off, from a
// uniform 303 K plus 50 K × cos. `state`: consolidated (spheres of mass ρ 4/3 π r³, every touching pair bonded) or
// substrate (cell mass ρ d³).
double mode_decay_rate(State state, int nx, double d, const ScanMaterial& m, double* discrete = nullptr) {
  const int ny = 3, nz = 3;
  io::StageFile bed;
  bed.stage = "scan";
  bed.box.lo = Vec3(0, 0, 0);
  bed.box.hi = Vec3(nx * d, ny * d, nz * d);
  bed.box.periodic = {false, true, true};
  bed.layer = {1, nz * d, nz * d, 0.0};
  const double r = 0.5 * d, L = nx * d;
  std::int64_t id = 0;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const Vec3 x((i + 0.5) * d, (j + 0.5) * d, (k + 0.5) * d);
        const double mass = state == State::substrate ? m.density * d * d * d : m.density * 4.0 / 3.0 * pi * r * r * r;
        bed.particles.add(x, r, mass, 303.0 + 50.0 * std::cos(pi * x.x() / L), state, id++, 1);
      }
  auto at = [&](int i, int j, int k) {
    return static_cast<std::int64_t>(((k + nz) % nz * ny + (j + ny) % ny) * nx + i);
  };
  if (state == State::consolidated)
    for (int k = 0; k < nz; ++k)
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          if (i + 1 < nx) bed.bonds.pairs.push_back({at(i, j, k), at(i + 1, j, k)});
          bed.bonds.pairs.push_back({at(i, j, k), at(i, j + 1, k)});
          bed.bonds.pairs.push_back({at(i, j, k), at(i, j, k + 1)});
        }
  bed.bonds.solidification_temperature.assign(bed.bonds.pairs.size(), 1675.0);
  thermal::BedNetworkOptions bo;
  bo.density = m.density;
  const auto bn = thermal::build_bed_network(bed, bo);
  std::size_t pipes = 0;
  for (auto kind : bn.link_kind) pipes += kind == thermal::LinkKind::pipe;
  if (state == State::consolidated) {
    EXPECT_EQ(pipes, bn.network.links());
  }
  EXPECT_EQ(bn.network.links(), static_cast<std::size_t>((nx - 1) * ny * nz + 2 * nx * ny * nz));
  thermal::Solver solver(bn.network, m.properties, bed.particles.temperature, {});
  const auto& p = bed.particles;
  auto amplitude = [&](const std::vector<double>& T) {
    double num = 0.0, den = 0.0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double c = std::cos(pi * p.position[i].x() / L);
      num += (T[i] - 303.0) * c;
      den += c * c;
    }
    return num / den;
  };
  const double alpha = m.properties.conductivity(303.0) / (m.density * m.properties.specific_heat(303.0));
  const double t_end = 0.2 * L * L / (alpha * pi * pi);  // a fifth of the continuum time constant
  const double a0 = amplitude(solver.temperature());
  const double dt = solver.stable_time_step();
  double t = 0.0;
  while (t < t_end) {
    solver.step(dt, {});
    t += dt;
  }
  if (discrete) *discrete = 2.0 * (1.0 - std::cos(pi / nx)) * nx * nx / (pi * pi);
  std::printf("  %s: coordination %.4f, pipe factor %.5f (pi/6 = %.5f), solid fraction %.5f\n",
              state == State::substrate ? "substrate" : "consolidated", bn.coordination, bn.pipe_factor, pi / 6,
              bn.solid_fraction);
  return -std::log(amplitude(solver.temperature()) / a0) / t;
}

}  // namespace

// A simple cubic lattice of consolidated particles (d = 10 µm, all touching pairs bonded, sphere masses) and the
// same lattice as substrate (cell masses ρ d³): the mode cos(π x/L) of a 40-cell bar (L = 400 µm, adiabatic ends)
// decays at α π²/L² with α = k/(ρc) the bulk's (constant k = 20 W/m/K, c = 500 J/kg/K, ρ = 7950 kg/m³), within
// 2 %. Expected offsets: the lattice's discrete eigenvalue 2(1 − cos(π/N)) N²/π² = 0.99949 of the continuum; the
// consolidated pipes s = π/z̄ with z̄ = 6 − 2/N = 5.95 (the two end planes have five neighbours) conduct 6/z̄ =
// 1.0084 of φ k.
// Old code (befa00c, the same two lattices): consolidated pipes s = π/(z̄ φ) = 1.0084 conducted k, not φ k, on
// spheres of heat capacity φ ρ c: measured rate 1.92581 × α π²/L² (1/φ = 1.910 times 6/z̄); the substrate lattice
// was already right there (0.99995, the same as now), so that half is a reference, not a regression.
TEST(ScanFindings, consolidated_and_substrate_lattices_diffuse_at_the_bulk_diffusivity) {
  const double d = 10e-6;
  const int nx = 40;
  const auto m = constant_material(20.0, 500.0, 7950.0);
  const double alpha = 20.0 / (7950.0 * 500.0), L = nx * d, continuum = alpha * pi * pi / (L * L);
  double discrete = 0.0;
  const auto t0 = std::chrono::steady_clock::now();
  const double cons = mode_decay_rate(State::consolidated, nx, d, m, &discrete);
  const double sub = mode_decay_rate(State::substrate, nx, d, m);
  std::printf("mode decay / (alpha pi^2/L^2): consolidated %.5f, substrate %.5f (lattice eigenvalue %.5f); %.2f s\n",
              cons / continuum, sub / continuum, discrete, wall_since(t0));
  // The pipes carry the correction measured on random packings (physics::random_packing_pipe_correction, 0.94),
  // which this affine-exact lattice does not need: it conducts 0.94 × 6/z̄ of φ k.
  EXPECT_LT(rel(cons, continuum * physics::random_packing_pipe_correction * 6.0 / 5.95), 2e-2);
  EXPECT_LT(rel(sub, continuum), 2e-2);
  EXPECT_LT(rel(sub, continuum * discrete), 1e-3);  // the substrate lattice is exact: k d pipes on ρ d³ cells
}

// ---------------------------------------------------------------------------------------------------------------
// Finding 4: evaporation and radiation.

namespace {

// A stationary surface Gaussian on a bare 316L plate (30 × 30 × 10 cells of 10 µm): w = 40 µm, 150 W, A = 0.30,
// 200 µs.
struct StationaryBeam {
  io::StageFile plate = lattice_bed(30, 30, 10, 0, 10e-6);
  ScanMaterial m = flat_316L();
  double P = 150.0, w = 40e-6, t = 200e-6;
  io::LaserPath path = dwell_path({150e-6, 0.0}, P, t);
  ScanOptions options() const {
    ScanOptions o;
    o.source = SourceModel::surface_gaussian;
    o.spot_radius = w;
    return o;
  }
  double peak_absorbed_flux() const { return m.absorptivity * 2.0 * P / (pi * w * w); }
};

bool property_warning(const ScanResult& r) {
  for (const auto& w : r.warnings)
    if (w.find("above the range") != std::string::npos) return true;
  return false;
}

}  // namespace

// The stationary beam above. Without evaporation the surface runs past 6000 K (measured 6933 K); with
// Hertz–Knudsen–Langmuir evaporation (and radiation) it stays under 4500 K (measured 4343 K: the flux grows 20×
// between 3090 and 4000 K), and under the temperature at which evaporation alone carries off the peak absorbed
// flux A 2P/(πw²) = 1.79e10 W/m² (4573 K, the local bound). Both ledgers close to 1e-9 with the surface losses
// booked (evaporation > 0), the implicit scheme's too (2 µs steps: 4308 K), and a maximum above the fits' range
// (3090 K) carries the warning.
// Old code (befa00c, same plate as stage "scrape", surface Gaussian with absorptivity 0.30): no surface losses at
// all: measured Tmax 6297 K (its k(T) fits extrapolated past 3090 K, where the dry run here holds them: 6933 K),
// nothing carried off, and no warning.
TEST(ScanFindings, evaporation_caps_a_stationary_beam_near_boiling_and_the_ledger_closes) {
  const StationaryBeam beam;
  const auto& m = beam.m;
  const auto t0 = std::chrono::steady_clock::now();
  ScanOptions dry = beam.options();
  dry.evaporation = false;
  const auto without = scan(beam.plate, beam.path, m, dry);
  const auto with = scan(beam.plate, beam.path, m, beam.options());
  ScanOptions imp = beam.options();
  imp.scheme = thermal::Scheme::implicit_euler;
  imp.time_step = 2e-6;
  const auto implicit = scan(beam.plate, beam.path, m, imp);
  const double bound = evaporation_limited_temperature(m, beam.peak_absorbed_flux());
  for (const auto* r : {&without, &with, &implicit})
    std::printf("stationary beam%s: Tmax %.0f K, evaporation %.4e J, radiation %.4e J of %.4e J absorbed, ledger "
                "error %.2e (conservation %.2e, source %.2e), property warning %d\n",
                r == &without ? " (no evaporation)" : (r == &with ? "" : " (implicit, 2 us)"), r->max_temperature,
                r->ledger.evaporation, r->ledger.radiation, r->ledger.absorbed(), r->ledger.relative_error(),
                r->ledger.conservation_error(), r->ledger.source_error(), property_warning(*r));
  std::printf("  evaporation-limited bound for the peak absorbed flux %.3e W/m^2: %.0f K (%.2f s)\n",
              beam.peak_absorbed_flux(), bound, wall_since(t0));
  EXPECT_GT(without.max_temperature, 6000.0);
  EXPECT_EQ(without.ledger.evaporation, 0.0);
  EXPECT_LT(with.max_temperature, 4500.0);
  EXPECT_LT(with.max_temperature, bound);
  EXPECT_GT(with.max_temperature, m.boiling);
  EXPECT_GT(with.ledger.evaporation, 0.0);
  EXPECT_GT(with.ledger.radiation, 0.0);
  EXPECT_LT(with.ledger.relative_error(), 1e-9);
  EXPECT_LT(without.ledger.relative_error(), 1e-9);
  EXPECT_LT(implicit.ledger.relative_error(), 1e-9);
  EXPECT_GT(implicit.ledger.evaporation, 0.0);
  EXPECT_LT(implicit.max_temperature, bound);
  EXPECT_TRUE(property_warning(with));
  EXPECT_TRUE(property_warning(without));
  EXPECT_DOUBLE_EQ(with.property_limit, 3090.0);
}

// The same stationary beam with the implicit scheme's default steps: they must still resolve the surface losses
// (within 5 % of the explicit maximum).
// BUG (lib/stages/scan.cpp, the step selection of the time loop; lib/stages/thermal.cpp, Solver::step_implicit):
// for an exposure that does not move (a dwell) the default implicit step is 50 explicit bounds (66.8 µs here: the
// 200 µs dwell in 3 steps), not limited by the source, and the surface loss is linearised once per step about T^n:
// from the cold start evaporation is ~0, so the step that heats the surface removes next to nothing. Measured:
// Tmax 8237 K against 4343 K explicit (and 6933 K explicit with no evaporation at all); a 20 µs dwell of 100 W,
// w = 20 µm, on a 20 × 20 × 6 plate: one step, 7242 K against 4514 K explicit. A moving line is fine (4072 K
// against 4073 K: the source resolution limits its steps). The ledger closes either way.
// Fixed (surface losses are solved per particle after the implicit solve, and exposing steps resolve 0.1 R²/α):
// both schemes' default steps are compared with a converged explicit run (a tenth of the stability bound).
TEST(ScanFindings, implicit_default_steps_resolve_evaporation_on_a_dwell) {
  const StationaryBeam beam;
  ScanOptions fine = beam.options();
  fine.safety = 0.09;
  const auto ref = scan(beam.plate, beam.path, beam.m, fine);
  const auto expl = scan(beam.plate, beam.path, beam.m, beam.options());
  ScanOptions imp = beam.options();
  imp.scheme = thermal::Scheme::implicit_euler;
  const auto implicit = scan(beam.plate, beam.path, beam.m, imp);
  std::printf("dwell: converged explicit Tmax %.0f K, evaporation %.3e J; default explicit %.0f K, %.3e J; implicit "
              "default steps (%zu of %.3g s) %.0f K, %.3e J\n",
              ref.max_temperature, ref.ledger.evaporation, expl.max_temperature, expl.ledger.evaporation,
              implicit.steps, implicit.time_step, implicit.max_temperature, implicit.ledger.evaporation);
  EXPECT_LT(rel(implicit.max_temperature, ref.max_temperature), 5e-2);
  EXPECT_LT(rel(implicit.ledger.evaporation, ref.ledger.evaporation), 0.2);
  EXPECT_LT(rel(expl.max_temperature, ref.max_temperature), 5e-2);
  EXPECT_LT(rel(expl.ledger.evaporation, ref.ledger.evaporation), 0.2);
}

// ---------------------------------------------------------------------------------------------------------------
// Finding 5: the top face.

// A powder lattice (2 rows, d = 10 µm) on a substrate lattice, the box top two diameters above the top row: a fixed
// top face gives one bath per exposed particle (network.surface_particle), each through its exposed area over its
// radius (g = A/r), and the exposed areas tile the bed's plan (Σ A = lx ly, 1e-12). A bare plate's top row: one
// bath each of g = d²/(d/2) = 2d, and one explicit step from a uniform 1000 K loses exactly
// dt Σ 2 d k (1000 − 303) (1e-12).
// Old code (befa00c, same beds): the +z face bound only particles within 1.25 r of the box plane: 0 baths on both
// beds (no loss at all).
TEST(ScanFindings, top_face_acts_on_the_exposed_surface) {
  const double d = 10e-6;
  thermal::BedNetworkOptions bo;
  bo.density = 7950.0;
  bo.faces[5].kind = FaceCondition::Kind::fixed_temperature;
  bo.faces[5].temperature = 303.0;
  {
    const auto bed = lattice_bed(12, 10, 2, 2, d, 7950.0, 2 * d);
    const auto bn = thermal::build_bed_network(bed, bo);
    const auto& net = bn.network;
    ASSERT_EQ(net.bath_particle.size(), net.surface_particle.size());
    double area = 0.0, worst = 0.0;
    for (std::size_t s = 0; s < net.surface_particle.size(); ++s) {
      EXPECT_EQ(net.bath_particle[s], net.surface_particle[s]);
      const double expected = net.surface_area[s] / bed.particles.radius[net.surface_particle[s]];
      worst = std::max(worst, rel(net.bath_g[s], expected));
      EXPECT_EQ(net.bath_h[s], 0.0);
      area += net.surface_area[s];
      EXPECT_GT(bed.particles.position[net.surface_particle[s]].z(), 0.0);  // the powder's top row
    }
    std::printf("top face on a powder layer: %zu baths on %zu exposed particles, sum of areas / plan %.15f, worst "
                "g/(A/r) - 1 %.1e\n",
                net.bath_particle.size(), net.surface_particle.size(), area / (12 * d * 10 * d), worst);
    EXPECT_EQ(net.surface_particle.size(), 120u);
    EXPECT_LT(worst, 1e-12);
    EXPECT_LT(rel(area, 12 * d * 10 * d), 1e-12);
  }
  {
    const auto plate = lattice_bed(10, 10, 3, 0, d, 7950.0, 2 * d);
    const auto bn = thermal::build_bed_network(plate, bo);
    ASSERT_EQ(bn.network.bath_particle.size(), 100u);
    for (double g : bn.network.bath_g) EXPECT_NEAR(g, 2 * d, 1e-18);
    const auto m = constant_material(20.0, 500.0);
    thermal::Solver s(bn.network, m.properties, std::vector<double>(plate.particles.size(), 1000.0), {});
    const double dt = s.stable_time_step();
    s.step(dt, {});
    const double expected = dt * 100 * 2 * d * 20.0 * (1000.0 - 303.0);
    std::printf("bare plate top face: one step loses %.6e J (closed form %.6e J)\n", s.boundary_loss(), expected);
    EXPECT_LT(rel(s.boundary_loss(), expected), 1e-12);
  }
}

// A bed at a uniform 1000 K (stage "scan", powder on substrate, box top two diameters above) cooled with the laser
// off for 50 µs, radiation and evaporation off: with top = fixed:303K it loses energy through the top baths and its
// ledger closes (1e-9); with the top adiabatic it loses nothing (boundary loss 0, stored energy unchanged to 1e-12
// of its initial content above 303 K).
// Old code (befa00c, same bed): no bath bound the top (box plane 2 d above the particles): boundary loss 0 J in
// both runs.
TEST(ScanFindings, a_fixed_top_face_cools_the_bed_and_an_adiabatic_one_does_not) {
  const double d = 10e-6;
  auto bed = lattice_bed(12, 10, 3, 2, d, 7950.0, 2 * d);
  bed.stage = "scan";
  for (auto& T : bed.particles.temperature) T = 1000.0;
  const auto m = constant_material(20.0, 500.0);
  ScanOptions o;
  o.laser_off = true;
  o.max_time = 50e-6;
  o.evaporation = o.radiation = false;
  const auto adiabatic = scan(bed, dwell_path({0, 0}, 0.0, 1.0), m, o);
  o.faces[5].kind = FaceCondition::Kind::fixed_temperature;
  o.faces[5].temperature = 303.0;
  const auto fixed = scan(bed, dwell_path({0, 0}, 0.0, 1.0), m, o);
  double content = 0.0;
  {
    thermal::BedNetworkOptions bo;
    bo.density = m.density;
    const auto bn = thermal::build_bed_network(bed, bo);
    for (double mass : bn.network.heat_mass) content += mass * 500.0 * (1000.0 - 303.0);
  }
  const double stored_a = adiabatic.ledger.stored_sensible + adiabatic.ledger.stored_latent;
  const double stored_f = fixed.ledger.stored_sensible + fixed.ledger.stored_latent;
  std::printf("cooling 50 us from 1000 K: top fixed loses %.4e J (stored %.4e J, ledger error %.1e); top adiabatic "
              "loses %.4e J (stored %.3e J of a content %.4e J)\n",
              fixed.ledger.boundary_loss, stored_f, fixed.ledger.relative_error(), adiabatic.ledger.boundary_loss,
              stored_a, content);
  EXPECT_GT(fixed.ledger.boundary_loss, 1e-3 * content);
  EXPECT_LT(rel(-stored_f, fixed.ledger.boundary_loss), 1e-9);
  EXPECT_LT(fixed.ledger.relative_error(), 1e-9);
  EXPECT_EQ(adiabatic.ledger.boundary_loss, 0.0);
  EXPECT_LT(std::abs(stored_a), 1e-12 * content);
}

// Implicit cooling steps: a dense column (6 x 6 x 12 cells of 10 µm) at 1000 K on a plate held at 303 K, cooled
// until its hottest particle is at 473 K (+1 K).
// - The last steps land on the target: the bed written is at 473–474 K (before, one long last step cooled it
//   far below the target while the time reported was interpolated back to it).
// - With a local error bound (step_error) the time to the target converges on the one of a tight bound (0.01 K):
//   within 1 % at 0.1 K and closer than at 3 K; the steps limited by a 200 K change alone (the print's setting)
//   are off by more (measured: 10 %), with far fewer steps.
TEST(ScanFindings, cooling_steps_land_on_the_target_and_their_error_bound_converges) {
  const double d = 10e-6;
  auto bed = lattice_bed(6, 6, 12, 0, d);
  bed.stage = "scan";
  for (auto& T : bed.particles.temperature) T = 1000.0;
  const auto m = constant_material(20.0, 500.0);
  auto cool = [&](double error) {
    ScanOptions o = test::cooling_to_473K_on_a_303K_plate();
    o.step_error = error;
    return scan(bed, dwell_path({0, 0}, 0.0, 1.0), m, o);
  };
  auto hottest = [](const ScanResult& r) {
    const auto& T = r.bed.particles.temperature;
    return *std::max_element(T.begin(), T.end());
  };
  const auto ref = cool(0.01), coarse = cool(3.0), fine = cool(0.1), change_only = cool(0.0);
  for (const auto* r : {&ref, &coarse, &fine, &change_only}) {
    ASSERT_TRUE(r->reached_stop_temperature);
    EXPECT_GE(hottest(*r), 473.0);
    EXPECT_LE(hottest(*r), 474.0);
    EXPECT_LT(r->ledger.relative_error(), 1e-9);
  }
  const double t_ref = ref.time_to_stop_temperature;
  std::printf("time to 473 K: bound 0.01 K %.6g s (%zu steps), 0.1 K %+.2f %% (%zu), 3 K %+.2f %% (%zu), 200 K "
              "change only %+.2f %% (%zu)\n",
              t_ref, ref.steps, 100 * (fine.time_to_stop_temperature / t_ref - 1), fine.steps,
              100 * (coarse.time_to_stop_temperature / t_ref - 1), coarse.steps,
              100 * (change_only.time_to_stop_temperature / t_ref - 1), change_only.steps);
  EXPECT_LT(rel(fine.time_to_stop_temperature, t_ref), 0.01);
  EXPECT_LT(rel(fine.time_to_stop_temperature, t_ref), rel(coarse.time_to_stop_temperature, t_ref));
  EXPECT_GT(rel(change_only.time_to_stop_temperature, t_ref), rel(coarse.time_to_stop_temperature, t_ref));
  EXPECT_LT(change_only.steps, coarse.steps);
  // The figures lpbf-cool's --fidelity presets state (fast: change only; balanced: 3 K; reference: 0.1 K), to
  // ±0.3 points and ±10 % of the steps: a change to the step control that moves them fails here.
  EXPECT_NEAR(100 * rel(change_only.time_to_stop_temperature, t_ref), 8.6, 0.3);
  EXPECT_NEAR(100 * rel(coarse.time_to_stop_temperature, t_ref), 4.1, 0.3);
  EXPECT_NEAR(100 * rel(fine.time_to_stop_temperature, t_ref), 0.6, 0.3);
  EXPECT_NEAR(double(change_only.steps), 12.0, 1.2);
  EXPECT_NEAR(double(coarse.steps), 23.0, 2.3);
  EXPECT_NEAR(double(fine.steps), 93.0, 9.3);
}

// ---------------------------------------------------------------------------------------------------------------
// Finding 7: the energy ledger.

namespace {

// A real random bed: the 316L 15–45 µm powder (data/powders/316L-15-45.csv) deposited geometrically as one
// 50 µm layer on the default substrate lattice (D50 spacing), 0.8 × 0.4 mm, and scraped at the layer top.
const io::StageFile& deposited_bed() {
  static const io::StageFile bed = [] {
    std::ifstream in(std::filesystem::path(LPBF_SOURCE_DIR) / "data" / "powders" / "316L-15-45.csv");
    std::stringstream ss;
    ss << in.rdbuf();
    DepositOptions o;
    o.psd = physics::SizeDistribution::parse_csv(ss.str(), "316L-15-45");
    o.extent_x = 0.8e-3;
    o.extent_y = 0.4e-3;
    o.layer_thickness = 50e-6;
    o.substrate_thickness = 60e-6;
    o.seed = 7;
    const auto dep = deposit(nullptr, o);
    return scrape(dep.bed, {}).bed;
  }();
  return bed;
}

}  // namespace

// (a) On the deposited bed, a 0.5 mm line at 2 W and 1 m/s along the middle (nothing melts) absorbs Gusarov's
// q(0) of the layer within 0.5 % at spot radii 30, 60 and 120 µm, with λ = 3 (ScanOptions::extinction = 3 / 50 µm)
// and ρ = 0.7 (q(0) = 0.77956) and ρ = 0.8 (q(0) = 0.69919); the absorbed power's scatter over the exposing steps
// stays below 0.5 %. (Implicit steps of 0.1 R / v: nothing in the absorption depends on the temperatures.)
// Old code (befa00c; its deposit of the same options gave 2014 particles against 2006 now): per-particle shares
// A_i Δq_i rescaled by one coverage factor (1.213 at ρ = 0.7): measured +4.24 %, +2.78 %, +1.07 % over q(0) at
// R = 30, 60, 120 µm (ρ = 0.7) and +3.37 %, +2.49 %, +1.04 % (ρ = 0.8); the review measured +11.7 %, +3.9 %,
// +1.9 % on its bed. Now every column the beam meets absorbs exactly q(0) I (powder share 1): 0.000 %, scatter 0.
TEST(ScanFindings, deposited_bed_absorbs_gusarov_q0_at_every_spot_size) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto& bed = deposited_bed();
  const double t_bed = wall_since(t0);
  ASSERT_EQ(bed.stage, "scrape");
  ASSERT_NEAR(bed.layer.thickness, 50e-6, 1e-9);
  const auto m = material_316L();
  const double yc = 0.2e-3, v = 1.0;
  for (double rho : {0.7, 0.8})
    for (double R : {30e-6, 60e-6, 120e-6}) {
      ScanOptions o;
      o.spot_radius = R;
      o.extinction = 3.0 / bed.layer.thickness;
      o.reflectivity = rho;
      o.scheme = thermal::Scheme::implicit_euler;
      o.time_step = 0.1 * R / v;
      o.evaporation = o.radiation = false;
      const auto res = scan(bed, line_path({0.15e-3, yc}, {0.65e-3, yc}, 2.0, v), m, o);
      const double q0 = physics::gusarov_absorptance({rho, 3.0});
      const double ratio = res.ledger.absorbed() / res.ledger.delivered;
      std::printf("deposited bed rho %.1f R %3.0f um: absorbed/delivered %.5f, q(0) %.5f (%+.3f %%), scatter %.3f %%, "
                  "powder share %.4f, Tmax %.0f K, %zu particles\n",
                  rho, R * 1e6, ratio, q0, 100 * (ratio / q0 - 1), 100 * res.absorbed_power_scatter, res.powder_share,
                  res.max_temperature, bed.particles.size());
      EXPECT_NEAR(res.absorptance_model, q0, 1e-12);
      EXPECT_LT(rel(ratio, q0), 5e-3) << "rho " << rho << " R " << R;
      EXPECT_LT(res.absorbed_power_scatter, 5e-3);
      EXPECT_EQ(res.melted, 0u);
    }
  std::printf("  (bed %.2f s, all %.2f s)\n", t_bed, wall_since(t0));
}

// (b) The ledger's own checks, on the struct: integrated energy 1 % off stored + lost (the scale max(delivered,
// |stored|, lost) = 1 J) reports 1e-2; a source that handed out 1 % more than the solver integrated reports 1e-2 as
// source error; a cooling (delivered = 0) whose stored energy fell by 1 J while its losses are 0.99 J reports 1e-2.
// Old code (befa00c): EnergyLedger::relative_error() = |absorbed − stored − boundary| / delivered, and 0 whenever
// delivered = 0: a cooling was never checked (the third case gave 0); it had no integrated, radiation or evaporation
// entries.
TEST(ScanFindings, energy_ledger_detects_a_one_percent_discrepancy) {
  EnergyLedger a;
  a.delivered = 1.0;
  a.absorbed_powder = 0.3;
  a.absorbed_substrate = 0.1;
  a.absorbed_dense = 0.1;
  a.integrated = 0.5;
  a.stored_sensible = 0.3;
  a.stored_latent = 0.1;
  a.boundary_loss = 0.05;
  a.radiation = 0.02;
  a.evaporation = 0.02;  // stored + lost = 0.49
  std::printf("ledger: conservation %.6f, source %.6f, relative %.6f\n", a.conservation_error(), a.source_error(),
              a.relative_error());
  EXPECT_NEAR(a.conservation_error(), 1e-2, 1e-14);
  EXPECT_NEAR(a.source_error(), 0.0, 1e-15);
  EXPECT_NEAR(a.relative_error(), 1e-2, 1e-14);
  a.evaporation = 0.03;  // closes
  EXPECT_LT(a.relative_error(), 1e-14);
  a.absorbed_dense = 0.11;  // the source handed out 0.51 J, the solver integrated 0.5 J
  EXPECT_NEAR(a.source_error(), 1e-2, 1e-14);
  EXPECT_NEAR(a.relative_error(), 1e-2, 1e-14);

  EnergyLedger cool;  // laser off: delivered = absorbed = integrated = 0
  cool.stored_sensible = -1.0;
  cool.boundary_loss = 0.6;
  cool.radiation = 0.39;
  std::printf("cooling ledger: scale %.3f, conservation %.6f\n", cool.scale(), cool.conservation_error());
  EXPECT_NEAR(cool.scale(), 1.0, 1e-15);
  EXPECT_NEAR(cool.conservation_error(), 1e-2, 1e-14);
  cool.radiation = 0.4;
  EXPECT_LT(cool.relative_error(), 1e-14);
  EXPECT_EQ(EnergyLedger{}.relative_error(), 0.0);  // an empty ledger is closed, not NaN
}

// (c) A melting line on a powder lattice (316L, 45 W) with the active region: what the source handed out is what the
// solver integrated (source error < 1e-12) and the whole ledger closes (1e-9).
// Old code (befa00c, same scene, active region, no evaporation): no "integrated" entry existed; its only check,
// |absorbed − stored − lost| / delivered, measured 2.5e-15 there (it had no surface losses to miss). This test
// guards the source/solver hand-over, which the old ledger could not see.
TEST(ScanFindings, active_region_integrates_exactly_what_the_source_absorbed) {
  const double d = 10e-6;
  const auto bed = lattice_bed(40, 12, 3, 2, d);
  ScanOptions o;
  o.spot_radius = 30e-6;
  o.extinction = 2.0 / bed.layer.thickness;
  o.active_region = true;
  o.faces[1].kind = FaceCondition::Kind::fixed_temperature;
  const auto t0 = std::chrono::steady_clock::now();
  const auto res = scan(bed, line_path({30e-6, 0.0}, {350e-6, 0.0}, 45.0, 1.0), material_316L(), o);
  std::printf("active region: source error %.3e, conservation %.3e, absorbed %.6e J, integrated %.6e J, melted %zu, "
              "mean active %.0f of %zu; %.2f s\n",
              res.ledger.source_error(), res.ledger.conservation_error(), res.ledger.absorbed(),
              res.ledger.integrated, res.melted, res.mean_active_particles, bed.particles.size(), wall_since(t0));
  EXPECT_GT(res.melted, 0u);
  EXPECT_LT(res.mean_active_particles, 0.8 * static_cast<double>(bed.particles.size()));
  EXPECT_LT(res.ledger.source_error(), 1e-12);
  EXPECT_LT(res.ledger.relative_error(), 1e-9);
  EXPECT_GT(res.ledger.absorbed_dense, 0.0);  // the melt absorbed A part of the time
}

// ---------------------------------------------------------------------------------------------------------------
// Finding 8: per-track melt-pool measures.

// A bare plate (d = 10 µm, constant k = 10 W/m/K, c = 500 J/kg/K, surface Gaussian w = 25 µm, A = 0.3, 60 W,
// 1 m/s), one 260 µm track at y = −100 µm, then the same scan with a second, parallel track back at y = +100 µm
// (serpentine, jump at 20 m/s). Each track's width (median of its cross-sections) is within a cell of the single track's, and the
// largest instantaneous pool width stays that of one track: the second track is measured on its own, not as the
// bounding box of both.
// Old code (befa00c, the same scans, absorptivity 0.3 given): melt_pool_width = the largest bounding box of all
// molten particles at an instant: measured 250 µm on the two-track scan (the first track's end still molten when
// the second starts after a 10 µs jump) against 60 µm for one; no per-track measure existed.
TEST(ScanFindings, two_parallel_tracks_report_each_its_own_width) {
  const double d = 10e-6;
  const auto plate = lattice_bed(36, 34, 6, 0, d);
  const auto m = constant_material(10.0, 500.0);
  ScanOptions o;
  o.source = SourceModel::surface_gaussian;
  o.spot_radius = 25e-6;
  o.evaporation = false;
  o.active_region = true;
  const double P = 60.0, v = 1.0, x0 = 50e-6, x1 = 310e-6, y1 = -100e-6, y2 = 100e-6;
  auto one = layer_at({x0, y1});
  expose(one, {x1, y1}, P, v);
  auto two = one;
  jump(two, {x1, y2}, 20.0);
  expose(two, {x0, y2}, P, v);
  const auto t0 = std::chrono::steady_clock::now();
  const auto single = scan(plate, one_layer(one), m, o);
  const auto both = scan(plate, one_layer(two), m, o);
  ASSERT_EQ(single.tracks.size(), 1u);
  ASSERT_EQ(both.tracks.size(), 2u);
  const double w0 = single.tracks[0].width, w1 = both.tracks[0].width, w2 = both.tracks[1].width;
  std::printf("tracks: single %.2f um (depth %.2f um, %zu sections); two tracks %.2f and %.2f um (depths %.2f, %.2f); "
              "largest pool width single %.1f um, two tracks %.1f um; %.2f s\n",
              w0 * 1e6, single.tracks[0].depth * 1e6, single.tracks[0].sections, w1 * 1e6, w2 * 1e6,
              both.tracks[0].depth * 1e6, both.tracks[1].depth * 1e6, single.melt_pool_width * 1e6,
              both.melt_pool_width * 1e6, wall_since(t0));
  EXPECT_GT(w0, 4 * d);  // a real track, several cells wide
  EXPECT_LT(w0, 150e-6);
  EXPECT_GT(single.tracks[0].sections, 5u);
  EXPECT_NEAR(w1, w0, 0.05 * d);  // the first track of the two is the single track (its peaks run on to the jump)
  EXPECT_NEAR(w2, w0, d);
  EXPECT_NEAR(both.track_median.width, w0, d);
  EXPECT_LT(both.melt_pool_width, single.melt_pool_width + d);
}

// ---------------------------------------------------------------------------------------------------------------
// The melt anisotropy (ScanMaterial::melt_anisotropy, lpbf-scan --melt-anisotropy): a link whose both ends are
// molten conducts times 1 − (1 − 1/γ) n_z². On a simple cubic substrate lattice (d = 10 µm, constant k = 20,
// c = 500, ρ = 7950, so the vertical links carry n_z² = 1 and the horizontal ones 0), molten throughout
// (2,200 K ± 50 K, above the liquidus of 1,708 K), laser off: the mode cos(π z/H) of a 30-cell column decays γ times
// slower with γ = 3 than isotropic (within 0.5 %), the mode cos(π x/L) of a 30-cell bar at the same rate; the same
// column solid (800 K ± 50 K) decays at the isotropic rate whatever γ (only melt links are damped), and the energy
// stays (adiabatic, laser off). Without the anisotropy (old code) the column's ratio is 1.

namespace {

double molten_mode_decay(bool along_z, double T_mean, double anisotropy, double* ledger_error = nullptr,
                         std::size_t* steps = nullptr) {
  const int n = 30, m = 3;
  const double d = 10e-6, H = n * d;
  const int nx = along_z ? m : n, nz = along_z ? n : m;
  io::StageFile bed;
  bed.stage = "scan";
  bed.box.lo = Vec3(0, 0, -nz * d);
  bed.box.hi = Vec3(nx * d, m * d, 0.0);
  bed.box.periodic = {!along_z ? false : true, true, along_z ? false : true};
  bed.layer = {1, 0.0, 0.0, 0.0};
  bed.material = "constant";
  auto mat = constant_material(20.0, 500.0, 7950.0);
  mat.melt_anisotropy = anisotropy;
  std::int64_t id = 0;
  auto mode = [&](const Vec3& x) { return std::cos(pi * (along_z ? -x.z() : x.x()) / H); };
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < m; ++j)
      for (int i = 0; i < nx; ++i) {
        const Vec3 x((i + 0.5) * d, (j + 0.5) * d, -(k + 0.5) * d);
        bed.particles.add(x, 0.5 * d, mat.density * d * d * d, T_mean + 50.0 * mode(x), State::substrate, id++, 0);
      }
  ScanOptions o;
  o.laser_off = true;
  o.evaporation = false;
  o.radiation = false;
  const double alpha = 20.0 / (7950.0 * 500.0);
  o.max_time = 0.1 * H * H / (alpha * pi * pi);
  io::LaserPath path;
  const auto res = scan(bed, path, mat, o);
  auto amplitude = [&](const Particles& p) {
    double a = 0.0;
    for (std::size_t i = 0; i < p.size(); ++i) a += (p.temperature[i] - T_mean) * mode(p.position[i]);
    return a;
  };
  const double a0 = amplitude(bed.particles), a1 = amplitude(res.bed.particles);
  std::printf("  %s at %.0f K, anisotropy %.1f: %zu steps, %.3e s, amplitude %.4g -> %.4g\n", along_z ? "column" : "bar",
              T_mean, anisotropy, res.steps, res.simulated_time, a0, a1);
  // Adiabatic and laser off: the stored energy does not change (relative to the mode's heat, N m c 50 K).
  if (ledger_error)
    *ledger_error = std::abs(res.ledger.stored_sensible + res.ledger.stored_latent) /
                    (static_cast<double>(bed.particles.size()) * mat.density * d * d * d * 500.0 * 50.0);
  if (steps) *steps = res.steps;
  return -std::log(a1 / a0) / res.simulated_time;
}

}  // namespace

TEST(ScanFindings, the_melt_anisotropy_slows_vertical_conduction_in_the_melt_only) {
  double err = 1.0;
  std::size_t steps = 0;
  const double z1 = molten_mode_decay(true, 2200.0, 1.0), z3 = molten_mode_decay(true, 2200.0, 3.0, &err, &steps);
  const double x1 = molten_mode_decay(false, 2200.0, 1.0), x3 = molten_mode_decay(false, 2200.0, 3.0);
  const double s1 = molten_mode_decay(true, 800.0, 1.0), s3 = molten_mode_decay(true, 800.0, 3.0);
  std::printf("mode decay rates (1/s): molten column %.1f -> %.1f (ratio %.4f), molten bar %.1f -> %.1f, solid column "
              "%.1f -> %.1f; ledger %.2e\n", z1, z3, z3 / z1, x1, x3, s1, s3, err);
  // The particles are found molten after the first step, which is still isotropic: the mean rate over the run is
  // (1 + (steps − 1)/γ)/steps of the isotropic one (0.3443 for 61 steps).
  const double expected = (1.0 + (static_cast<double>(steps) - 1.0) / 3.0) / static_cast<double>(steps);
  EXPECT_NEAR(z3 / z1, expected, 0.005 * expected);
  EXPECT_NEAR(x3 / x1, 1.0, 0.005);
  EXPECT_NEAR(s3 / s1, 1.0, 1e-9);
  EXPECT_LT(err, 1e-9);
}

// The recoil conductivity factor F_v (ScanMaterial::recoil_conductivity_factor): above boiling the melt conducts
// times 1 + (F_v − 1)(1 − p_a/p_sat(T)), on top of the melt conductivity factor, and nothing changes below boiling.
// Old code (7ae84cd): scan_material had no such factor, and the conductivity above boiling was the melt's at any
// temperature (ratio 1 at 3,261 K, where this test expects 1 + (3 − 1)/2 = 2).
TEST(ScanFindings, the_recoil_conductivity_factor_raises_the_melt_conductivity_above_boiling_only) {
  const auto mat = physics::find_material("316L");
  const ScanMaterial plain = scan_material(mat, 2.5, 1.5, 1.0), recoil = scan_material(mat, 2.5, 1.5, 3.0);
  const double B = mat.vaporisation_heat * mat.molar_mass / physics::gas_constant;
  const double half = 1.0 / (1.0 / mat.boiling - std::log(2.0) / B), tenth = 1.0 / (1.0 / mat.boiling - std::log(10.0) / B);
  const double r_half = recoil.properties.conductivity(half) / plain.properties.conductivity(half);
  const double r_tenth = recoil.properties.conductivity(tenth) / plain.properties.conductivity(tenth);
  std::printf("k ratio F_v = 3 / 1: %.4f at %.0f K (p_sat = 2 p_a), %.4f at %.0f K (10 p_a)\n", r_half, half, r_tenth,
              tenth);
  for (double T : {300.0, 1000.0, 1700.0, 2500.0, mat.boiling - 1.0})
    EXPECT_DOUBLE_EQ(recoil.properties.conductivity(T), plain.properties.conductivity(T)) << T;
  EXPECT_NEAR(r_half, 2.0, 0.01);  // the table is linear between whole kelvins
  EXPECT_NEAR(r_tenth, 2.8, 0.01);
  EXPECT_DOUBLE_EQ(recoil.properties.specific_heat(half), plain.properties.specific_heat(half));
  EXPECT_THROW((void)scan_material(mat, 2.5, 1.5, 0.5), lpbf::UsageError);
}
