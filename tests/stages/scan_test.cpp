// lpbf-scan's stage on beds built in code (simple cubic lattices): the Gusarov source splits the absorbed
// power into powder q(0) - q(λ) and substrate q(λ) within 0.5 %; the energy ledger closes to 1e-6 of the
// delivered energy for explicit and implicit scans with melting; molten particles bond and consolidate; the
// active region reproduces the full solve; beds of the wrong stage and paths outside the bed are refused;
// a moving surface source over a dense bed matches Rosenthal's solution away from the source.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "core/error.hpp"
#include "physics/material.hpp"
#include "stages/scan.hpp"
#include "support/scan_fixtures.hpp"

using namespace lpbf;
using namespace lpbf::stages;
namespace fs = std::filesystem;

namespace {

const physics::MeltingRange steel{1675, 1708, 2.7e5};

// A bed: substrate lattice (nz_sub rows, top at z = 0) and powder lattice (nz_pow rows) of spacing d over
// [0, nx d] x [-ny d / 2, ny d / 2], every particle with its sphere's mass (tests/support/scan_fixtures.hpp).
io::StageFile lattice_bed(int nx, int ny, int nz_sub, int nz_pow, double d, double rho = 8000.0) {
  auto f = test::lattice_bed(nx, ny, nz_sub, nz_pow, d, rho, 0.0, test::SubstrateMass::sphere);
  f.stage = "scrape";
  f.material = "test";
  return f;
}

ScanMaterial constant_material(double k = 20.0, double c = 500.0, physics::MeltingRange melt = steel) {
  ScanMaterial m;
  m.name = "test";
  m.properties = thermal::constant_properties(k, c, melt);
  m.density = 8000.0;
  m.powder_reflectivity = 0.7;
  return m;
}

// Three particles in a chain, the last 1,000x lighter (it sets the whole network's bound), and the subset of the
// first two (whose own bound is 100x longer).
struct LightEnd {
  thermal::Network net = [] {
    thermal::Network n;
    n.heat_mass = {1e-9, 1e-9, 1e-12};
    n.add_link(0, 1, 1e-5);
    n.add_link(1, 2, 1e-5);
    return n;
  }();
  thermal::Properties props = thermal::constant_properties(20.0, 500.0, steel);
  thermal::Solver solver{net, props, {400.0, 300.0, 300.0}, {}};
  thermal::Subset first_two{{0, 1}, {0}, {}, {}};
};

// r gives ref's answer: Tmax within tmax (relative), the track's median width and depth within a tenth of the cell d,
// the melted count within melted (relative), and its own ledger closed to ledger.
void expect_the_same_pool(const ScanResult& r, const ScanResult& ref, double d, double tmax, double melted,
                          double ledger) {
  EXPECT_LT(std::abs(r.max_temperature - ref.max_temperature) / ref.max_temperature, tmax);
  EXPECT_LT(std::abs(r.track_median.width - ref.track_median.width), 0.1 * d);
  EXPECT_LT(std::abs(r.track_median.depth - ref.track_median.depth), 0.1 * d);
  EXPECT_NEAR(double(r.melted), double(ref.melted), melted * double(ref.melted));
  EXPECT_LT(r.ledger.relative_error(), ledger);
}

using test::dwell_path;
using test::line_path;

}  // namespace

TEST(Scan, gusarov_absorbed_power_splits_powder_and_substrate_within_half_percent) {
  const double d = 3e-6, R = 30e-6;
  auto bed = lattice_bed(30, 30, 2, 6, d);  // 90 µm square, layer 18 µm
  ScanOptions o;
  o.spot_radius = R;
  o.extinction = 2.0 / bed.layer.thickness;  // λ = 2
  const double P = 1.0;
  auto res = scan(bed, dwell_path({45e-6, 0.0}, P, 1e-7), constant_material(), o);
  EXPECT_NEAR(res.absorptance_model, 0.75694, 1e-5);
  EXPECT_NEAR(res.substrate_share_model, 0.08739, 1e-5);
  const double E = res.ledger.delivered;
  EXPECT_NEAR(E, P * 1e-7, 1e-18);
  std::printf("Gusarov split: absorbed %.5f (q0 0.75694), powder %.5f (0.66955), substrate %.5f (0.08739)\n",
              res.ledger.absorbed() / E, res.ledger.absorbed_powder / E, res.ledger.absorbed_substrate / E);
  EXPECT_LT(std::abs(res.ledger.absorbed() / E - 0.75694) / 0.75694, 5e-3);
  EXPECT_LT(std::abs(res.ledger.absorbed_powder / E - (0.75694 - 0.08739)) / (0.75694 - 0.08739), 5e-3);
  EXPECT_LT(std::abs(res.ledger.absorbed_substrate / E - 0.08739) / 0.08739, 5e-3);
}

TEST(Scan, energy_ledger_closes_explicit_and_implicit_with_melting) {
  const double d = 10e-6;
  auto bed = lattice_bed(30, 16, 5, 3, d);
  for (auto scheme : {thermal::Scheme::explicit_euler, thermal::Scheme::implicit_euler}) {
    ScanOptions o;
    o.scheme = scheme;
    o.faces[1].kind = FaceCondition::Kind::fixed_temperature;  // +x held at 303 K
    o.cool_time = 1e-3;
    auto res = scan(bed, line_path({20e-6, 0.0}, {200e-6, 0.0}, 15.0, 0.5), constant_material(), o);
    EXPECT_GT(res.melted, 0u);
    EXPECT_GT(res.bonds_formed, 0u);
    EXPECT_GT(res.max_temperature, steel.liquidus);
    EXPECT_GT(res.ledger.boundary_loss, 0.0);
    EXPECT_LT(res.ledger.relative_error(), 1e-6) << static_cast<int>(scheme);
    EXPECT_GT(res.melt_pool_length, 0.0);
    std::printf("ledger: delivered %.4g J, error %.3g, melted %zu, bonds %zu, Tmax %.0f K\n", res.ledger.delivered,
                res.ledger.relative_error(), res.melted, res.bonds_formed, res.max_temperature);
    std::size_t consolidated = 0;
    for (auto s : res.bed.particles.state) consolidated += s == State::consolidated;
    EXPECT_GT(consolidated, 0u);
    EXPECT_EQ(res.bed.stage, "scan");
    EXPECT_EQ(res.bed.bonds.pairs.size(), res.bed.bonds.solidification_temperature.size());
  }
}

TEST(Scan, active_region_matches_full_solve_within_one_percent) {
  const double d = 10e-6;
  auto bed = lattice_bed(60, 16, 5, 3, d);
  ScanOptions o;
  o.active_margin = 20e-6;
  o.cool_time = 0.0;
  auto path = line_path({30e-6, 0.0}, {570e-6, 0.0}, 20.0, 0.5);
  auto full = scan(bed, path, constant_material(), o);
  o.active_region = true;
  auto act = scan(bed, path, constant_material(), o);
  EXPECT_LT(std::abs(act.max_temperature - full.max_temperature) / full.max_temperature, 1e-2);
  EXPECT_GT(full.melt_pool_length, 0.0);
  // Lengths agree within 1 % (or a hundredth of a cell where one is zero: the pool here stays in the powder,
  // above the reference plane, so its depth is 0).
  auto near = [&](double a, double b) { return std::abs(a - b) <= 1e-2 * std::max(std::abs(b), d); };
  EXPECT_TRUE(near(act.melt_pool_length, full.melt_pool_length));
  EXPECT_TRUE(near(act.melt_pool_width, full.melt_pool_width));
  EXPECT_TRUE(near(act.melt_pool_depth, full.melt_pool_depth));
  EXPECT_TRUE(near(act.track_median.length, full.track_median.length));
  EXPECT_TRUE(near(act.track_median.width, full.track_median.width));
  std::printf("active region: Tmax %.1f / %.1f K, pool %.1f/%.1f %.1f/%.1f %.1f/%.1f um, mean active %.0f of %zu\n",
              act.max_temperature, full.max_temperature, act.melt_pool_length * 1e6, full.melt_pool_length * 1e6,
              act.melt_pool_width * 1e6, full.melt_pool_width * 1e6, act.melt_pool_depth * 1e6,
              full.melt_pool_depth * 1e6, act.mean_active_particles, bed.particles.size());
  EXPECT_LT(act.mean_active_particles, 0.8 * static_cast<double>(bed.particles.size()));
  EXPECT_LT(act.ledger.relative_error(), 1e-6);
}

// The explicit bound the active region steps at is that of the particles it integrates: a powder particle far from
// the track with 1/1,000 of its mass (1,000x smaller C/ΣG) sets the whole bed's bound, and the full solve steps at
// it, while the active region, which never integrates it, takes the steps its own particles and the source-heating
// cap allow (no particle heated by more than 50 K a step: the steps at which this track's Tmax has converged,
// 1.2 µs) and gives the same answer.
TEST(Scan, active_region_steps_at_the_bound_of_the_particles_it_integrates) {
  const double d = 10e-6;
  auto bed = lattice_bed(60, 16, 5, 3, d);
  std::size_t far = 0;  // the powder particle farthest along x from the track's start
  for (std::size_t i = 0; i < bed.particles.size(); ++i)
    if (bed.particles.state[i] == State::powder && bed.particles.position[i].x() > bed.particles.position[far].x())
      far = i;
  bed.particles.mass[far] *= 1e-3;
  ScanOptions o;
  o.active_margin = 20e-6;
  auto path = line_path({30e-6, 0.0}, {330e-6, 0.0}, 20.0, 0.5);
  auto full = scan(bed, path, constant_material(), o);
  o.active_region = true;
  auto act = scan(bed, path, constant_material(), o);
  std::printf("steps: full %zu (dt %.3g s), active region %zu (dt %.3g s); Tmax %.1f / %.1f K\n", full.steps,
              full.time_step, act.steps, act.time_step, full.max_temperature, act.max_temperature);
  EXPECT_GT(act.time_step, 2.5 * full.time_step);
  EXPECT_LT(act.steps * 2, full.steps);
  EXPECT_LT(std::abs(act.max_temperature - full.max_temperature) / full.max_temperature, 1e-2);
  EXPECT_LT(std::abs(act.track_median.width - full.track_median.width), 0.1 * d);
  EXPECT_LT(act.ledger.relative_error(), 1e-6);
  // The solver refuses a step above the subset's bound (and takes the global bound's steps on a subset).
  LightEnd chain;
  auto& solver = chain.solver;
  const auto& first_two = chain.first_two;
  EXPECT_GT(solver.stable_time_step(first_two), 100.0 * solver.stable_time_step());
  EXPECT_NO_THROW(solver.step(solver.stable_time_step(first_two), {}, &first_two));
  EXPECT_THROW(solver.step(1.01 * solver.stable_time_step(first_two), {}, &first_two), UsageError);
}

// --active-depth: the beam's window stops that far below the layer's bottom, so the cold depths under the track are
// not integrated until they are hot (a particle joins once |T − T0| passes the threshold, 100 K as in the print):
// on a 12-row plate the active region holds fewer particles, and the pool (which reaches below the window's floor)
// is the same.
TEST(Scan, active_depth_leaves_the_cold_depths_out_and_keeps_the_answer) {
  const double d = 10e-6;
  auto bed = lattice_bed(50, 16, 12, 3, d);
  ScanOptions o;
  o.active_region = true;
  o.active_margin = 20e-6;
  o.active_threshold = 100.0;
  auto path = line_path({30e-6, 0.0}, {470e-6, 0.0}, 40.0, 0.5);
  auto whole = scan(bed, path, constant_material(), o);
  o.active_depth = d;  // one row below the plane: the pool goes deeper
  auto shallow = scan(bed, path, constant_material(), o);
  std::printf("active depth: mean active %.0f -> %.0f of %zu; Tmax %.1f / %.1f K; width %.2f / %.2f um, depth "
              "%.2f / %.2f um\n",
              whole.mean_active_particles, shallow.mean_active_particles, bed.particles.size(), whole.max_temperature,
              shallow.max_temperature, whole.track_median.width * 1e6, shallow.track_median.width * 1e6,
              whole.track_median.depth * 1e6, shallow.track_median.depth * 1e6);
  EXPECT_GT(whole.track_median.depth, 1.5 * d) << "the pool reaches below the window's floor";
  EXPECT_LT(shallow.mean_active_particles, 0.9 * whole.mean_active_particles);
  expect_the_same_pool(shallow, whole, d, 1e-2, 0.01, 1e-6);
}

// The far field's scene: a 10 µm lattice (6 substrate and 3 powder rows) under a 25 W track at 0.5 m/s, with a melt
// 10x as conductive as the solid, the active region and the local bound.
struct FarFieldScene {
  double d = 10e-6;
  io::StageFile bed = lattice_bed(70, 16, 6, 3, d);
  ScanMaterial m = [] {
    ScanMaterial m = constant_material();
    m.properties = thermal::make_properties(
        [](double T) { return T >= steel.liquidus ? 200.0 : T <= steel.solidus ? 20.0 : 110.0; },
        [](double) { return 500.0; }, steel, 200.0, 12000.0, 1.0);
    return m;
  }();
  ScanOptions o = [] {
    ScanOptions o;
    o.active_region = true;
    o.active_margin = 20e-6;
    o.local_bound = true;
    return o;
  }();
  io::LaserPath path = line_path({30e-6, 0.0}, {670e-6, 0.0}, 25.0, 0.5);
  ScanResult run() const { return scan(bed, path, m, o); }
};

// The multirate far field (--active-far-steps): with a melt 10x as conductive as the solid (as a melt factor
// makes it), the melt's particles set the step, and the active particles away from the beam, whose own bound is many
// such steps, are integrated in catch-up steps. Against the same run without it: the same peak and track within
// 0.5 %, the ledger closed, fewer particles integrated per step, the same with the subsets rebuilt 4x less often, and
// every far catch-up split into steps within its particles' own bound.
TEST(Scan, far_field_catch_up_steps_keep_the_answer_with_fewer_particles_a_step) {
  FarFieldScene scene;
  const double d = scene.d;
  ScanOptions& o = scene.o;
  auto every = scene.run();
  o.active_far_steps = 8;
  auto multi = scene.run();
  std::printf("far field: Tmax %.2f / %.2f K, width %.2f / %.2f um, depth %.2f / %.2f um, melted %zu / %zu; "
              "near %.0f + far %.0f (%zu catch-ups in %zu steps) against %.0f a step\n",
              multi.max_temperature, every.max_temperature, multi.track_median.width * 1e6,
              every.track_median.width * 1e6, multi.track_median.depth * 1e6, every.track_median.depth * 1e6,
              multi.melted, every.melted, multi.mean_active_particles, multi.mean_far_particles, multi.far_catch_ups,
              multi.steps, every.mean_active_particles);
  ASSERT_GT(every.melted, 0u);
  EXPECT_GT(multi.far_catch_ups, 0u);
  EXPECT_LT(multi.far_catch_ups * 2, multi.steps) << "a catch-up covers several steps";
  EXPECT_LT(multi.mean_active_particles, 0.8 * every.mean_active_particles);
  expect_the_same_pool(multi, every, d, 5e-3, 0.005, 1e-9);
  // Rebuilt every 40 steps instead of 10 (the print's setting): fewer rebuilds, the same answer.
  o.active_rebuild_steps = 40;
  auto sparse = scene.run();
  std::printf("rebuilt every 40 steps: %zu rebuilds against %zu, Tmax %.2f K, width %.2f um, melted %zu\n",
              sparse.active_rebuilds, multi.active_rebuilds, sparse.max_temperature, sparse.track_median.width * 1e6,
              sparse.melted);
  EXPECT_LT(sparse.active_rebuilds * 2, multi.active_rebuilds);
  expect_the_same_pool(sparse, every, d, 5e-3, 0.005, 1e-9);
  // A catch-up is split into steps no longer than its particles' own bound (the light third particle, outside the
  // part, does not bound it), and does not advance the clock.
  LightEnd chain, halves;
  const double b = std::min(chain.solver.particle_time_step(0), chain.solver.particle_time_step(1));
  EXPECT_GT(b, 100.0 * chain.solver.stable_time_step());
  EXPECT_EQ(chain.solver.step_far(b, chain.first_two), 1);
  EXPECT_EQ(chain.solver.step_far(1.5 * b, chain.first_two), 2);
  EXPECT_EQ(chain.solver.time(), 0.0) << "a catch-up does not advance the clock";
  EXPECT_EQ(halves.solver.step_far(b, halves.first_two), 1);
  EXPECT_EQ(halves.solver.step_far(0.75 * b, halves.first_two), 1);
  EXPECT_EQ(halves.solver.step_far(0.75 * b, halves.first_two), 1);
  for (int i = 0; i < 2; ++i)
    EXPECT_NEAR(chain.solver.temperature()[i], halves.solver.temperature()[i], 1e-9)
        << "1.5 bounds in two steps are the two steps of 0.75";
}

// Far tiers (--active-far-tiers): the far particles split by their own bound, tier t at least far_steps^t steps,
// each tier caught up at its own bound. The same scene as above: two steps' bound for the first tier and four tiers
// against every particle every step and against one tier of two steps. The same peak and track within 0.5 %, the
// ledger closed, and fewer particle updates (near particles times steps, plus far particles times their catch-up
// steps) than the one tier, whose catch-ups, paced by its least bound, drag along the particles that could wait
// longest. A link from a far particle to a particle outside the core whose own bound is shorter belongs to that
// particle's tier, so every catch-up is within its particles' bound: one step each.
TEST(Scan, far_tiers_keep_the_answer_with_fewer_particle_updates) {
  FarFieldScene scene;
  const double d = scene.d;
  ScanOptions& o = scene.o;
  auto every = scene.run();
  o.active_far_steps = 2;
  auto one = scene.run();
  o.active_far_tiers = 4;
  auto tiers = scene.run();
  auto updates = [](const ScanResult& r) {
    return r.mean_active_particles * static_cast<double>(r.steps) +
           r.mean_far_particles * static_cast<double>(r.far_steps_taken);
  };
  std::printf("far tiers: Tmax %.2f / %.2f / %.2f K (4 tiers / 1 tier / every step), melted %zu / %zu / %zu; particle "
              "updates %.3g / %.3g / %.3g; catch-ups %zu / %zu in %zu / %zu steps of them\n",
              tiers.max_temperature, one.max_temperature, every.max_temperature, tiers.melted, one.melted, every.melted,
              updates(tiers), updates(one), updates(every), tiers.far_catch_ups, one.far_catch_ups,
              tiers.far_steps_taken, one.far_steps_taken);
  ASSERT_GT(every.melted, 0u);
  EXPECT_LT(updates(tiers), 0.8 * updates(one));
  EXPECT_EQ(tiers.far_steps_taken, tiers.far_catch_ups) << "each catch-up within its particles' bound";
  expect_the_same_pool(tiers, every, d, 5e-3, 0.005, 1e-9);
  expect_the_same_pool(one, every, d, 5e-3, 0.005, 1e-9);
}

// The implicit solve's tolerances (--solve-temperature-error, --iteration-tolerance): a dense block of 16 x 16 x 16
// cells of 10 µm of 316L (its k(T), c(T) and latent heat) at 1,800 K (molten) on a plate held at 303 K, cooled
// through solidification to 473 K. The print's settings (0.1 K
// a solve, 0.01 K between enthalpy passes) against the defaults (1 mK, 1 µK): the bed written within 0.02 K, the
// time to the target within 1e-4, the ledger closed to round-off either way, and fewer CG iterations.
TEST(Scan, looser_implicit_tolerances_keep_the_cooled_bed_within_hundredths_of_a_kelvin) {
  const double d = 10e-6;
  auto bed = lattice_bed(16, 16, 16, 0, d);
  bed.stage = "scan";
  for (auto& T : bed.particles.temperature) T = 1800.0;
  const ScanMaterial steel316 = scan_material(physics::find_material("316L"));
  auto cool = [&](double solve_error, double pass_tolerance) {
    ScanOptions o = test::cooling_to_473K_on_a_303K_plate();
    o.solve_temperature_error = solve_error;
    o.iteration_tolerance = pass_tolerance;
    return scan(bed, dwell_path({0, 0}, 0.0, 1.0), steel316, o);
  };
  const auto tight = cool(1e-3, 1e-6), loose = cool(0.1, 0.01);
  double worst = 0.0;
  for (std::size_t i = 0; i < tight.bed.particles.size(); ++i)
    worst = std::max(worst, std::abs(tight.bed.particles.temperature[i] - loose.bed.particles.temperature[i]));
  std::printf("implicit tolerances: CG iterations %ld -> %ld, passes %ld -> %ld; bed within %.2e K; time to the "
              "target %.6e / %.6e s\n",
              static_cast<long>(tight.implicit.cg_iterations), static_cast<long>(loose.implicit.cg_iterations),
              static_cast<long>(tight.implicit.passes), static_cast<long>(loose.implicit.passes), worst,
              tight.time_to_stop_temperature, loose.time_to_stop_temperature);
  ASSERT_TRUE(tight.reached_stop_temperature && loose.reached_stop_temperature);
  EXPECT_LT(worst, 0.02);
  EXPECT_LT(std::abs(loose.time_to_stop_temperature / tight.time_to_stop_temperature - 1.0), 1e-4);
  EXPECT_LT(loose.implicit.cg_iterations, tight.implicit.cg_iterations);
  EXPECT_LT(tight.ledger.relative_error(), 1e-9);
  EXPECT_LT(loose.ledger.relative_error(), 1e-9);
}

TEST(Scan, refuses_a_bed_that_is_not_scraped_or_cooled) {
  auto bed = lattice_bed(4, 4, 1, 1, 10e-6);
  bed.stage = "deposit";
  try {
    scan(bed, line_path({0, 0}, {20e-6, 0}, 10, 0.1), constant_material(), {});
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("deposit"), std::string::npos);
  }
}

TEST(Scan, refuses_a_path_outside_the_bed) {
  auto bed = lattice_bed(4, 4, 1, 1, 10e-6);
  EXPECT_THROW(scan(bed, line_path({0, 0}, {1e-3, 0}, 10, 0.1), constant_material(), {}), Error);
  ScanOptions o;
  o.layer = 3;  // the path has layer 1 only
  EXPECT_THROW(scan(bed, line_path({0, 0}, {20e-6, 0}, 10, 0.1), constant_material(), o), Error);
}

// Rosenthal (1946): a point source moving at v on a half-space, T - T0 = A P / (2 π k ρ_d) exp(-v (ξ + ρ_d)/(2α)),
// ξ = x - x_source. A dense lattice (d = 10 µm), surface Gaussian w = 15 µm, α = 5e-6 m²/s, v = 0.25 m/s
// (2α/v = 40 µm); no melting (melting range moved out of the way).
TEST(Scan, moving_source_over_dense_bed_matches_rosenthal_away_from_source) {
  const double d = 10e-6, k = 20.0, rho = 8000.0, c = 500.0, v = 0.25, P = 5.0;
  const int nx = 80, ny = 40, nz = 20;
  io::StageFile bed = lattice_bed(nx, ny, nz, 0, d, rho);
  bed.layer = {1, 0.0, 0.0, 0.0};
  ScanMaterial m = constant_material(k, c, {9000, 9100, 1e5});
  m.density = rho;
  ScanOptions o;
  o.source = SourceModel::surface_gaussian;
  o.absorptivity = 1.0;
  o.spot_radius = 15e-6;
  o.observe_every = 1.0;
  const double x_end = 600e-6;
  auto res = scan(bed, line_path({100e-6, 0.0}, {x_end, 0.0}, P, v), m, o);
  const double alpha = k / (rho * c);
  double worst = 0.0, sum = 0.0;
  int compared = 0;
  const auto& p = res.bed.particles;
  // Bins of distance from the source (behind or beside it): worst and mean relative error.
  const double edges[] = {30e-6, 50e-6, 100e-6, 150e-6};
  double bin_worst[3] = {0, 0, 0}, bin_sum[3] = {0, 0, 0};
  int bin_n[3] = {0, 0, 0};
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec3 x = p.position[i];
    const double xi = x.x() - x_end;
    const double dist = std::sqrt(xi * xi + x.y() * x.y() + x.z() * x.z());
    if (xi > 20e-6 || dist < edges[0] || dist > edges[3]) continue;
    const double rosenthal = P / (2 * std::numbers::pi * k * dist) * std::exp(-v * (xi + dist) / (2 * alpha));
    const double err = std::abs((p.temperature[i] - 303.0) - rosenthal) / rosenthal;
    const int b = dist < edges[1] ? 0 : (dist < edges[2] ? 1 : 2);
    bin_worst[b] = std::max(bin_worst[b], err);
    bin_sum[b] += err;
    ++bin_n[b];
    if (b == 1) {
      worst = std::max(worst, err);
      sum += err;
      ++compared;
    }
  }
  // The surface row (z = -d/2) along y = +d/2 for docs/validation/scan.md (build/validation/scan/rosenthal.csv).
  {
    const fs::path dir = fs::path(LPBF_BIN_DIR).parent_path() / "validation" / "scan";
    fs::create_directories(dir);
    std::ofstream csv(dir / "rosenthal.csv");
    csv << "xi_m,y_m,z_m,dem_rise_K,rosenthal_rise_K\n";
    for (std::size_t i = 0; i < p.size(); ++i) {
      const Vec3 x = p.position[i];
      if (std::abs(x.z() + 0.5 * d) > 1e-9 || std::abs(x.y() - 0.5 * d) > 1e-9) continue;
      const double xi = x.x() - x_end, dist = std::sqrt(xi * xi + x.y() * x.y() + x.z() * x.z());
      csv << xi << "," << x.y() << "," << x.z() << "," << p.temperature[i] - 303.0 << ","
          << P / (2 * std::numbers::pi * k * dist) * std::exp(-v * (xi + dist) / (2 * alpha)) << "\n";
    }
  }
  for (int b = 0; b < 3; ++b)
    std::printf("Rosenthal %3.0f-%3.0f um: %d particles, mean relative error %.4f, worst %.4f\n", edges[b] * 1e6,
                edges[b + 1] * 1e6, bin_n[b], bin_n[b] ? bin_sum[b] / bin_n[b] : 0.0, bin_worst[b]);
  (void)sum;
  EXPECT_GT(compared, 100);
  RecordProperty("rosenthal_worst_relative_error", std::to_string(worst));
  EXPECT_LT(worst, 0.1);
}
