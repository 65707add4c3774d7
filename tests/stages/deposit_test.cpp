// Stage deposit: substrate lattice, geometric bed packing and overlap bound, slab volumes against closed forms.
#include "stages/deposit.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>

#include "core/error.hpp"
#include "particles/neighbours.hpp"

using namespace lpbf;
using namespace lpbf::stages;
using physics::SizeBasis;
using physics::SizeDistribution;

namespace {
SizeDistribution powder() {
  // The shipped 316L 15-45 curve, inline so the test does not depend on the data directory.
  return SizeDistribution::from_table(
      {14e-6, 16e-6, 18e-6, 20e-6, 22e-6, 24e-6, 26e-6, 28e-6, 30e-6, 32e-6, 35e-6, 38e-6, 41e-6, 44e-6, 47e-6, 50e-6,
       54e-6, 60e-6},
      {0, .0272, .0692, .1254, .1933, .2692, .3489, .4288, .5059, .5781, .6744, .7550, .8203, .8719, .9120, .9426,
       .9723, 1.0},
      SizeDistribution::Table::cumulative_mass);
}
}  // namespace

TEST(Deposit, slab_packing_of_a_sphere_cut_in_half_is_half_its_volume) {
  Particles p;
  p.add(Vec3(0.5, 0.5, 0.0), 0.25, 1.0, 300.0, State::powder, 0);
  io::Box box;
  box.hi = Vec3(1, 1, 1);
  const double v = 4.0 / 3.0 * std::numbers::pi * std::pow(0.25, 3);
  EXPECT_NEAR(slab_packing(p, box, 0.0, 1.0), 0.5 * v, 1e-14);
  EXPECT_NEAR(slab_packing(p, box, -1.0, 1.0), v / 2.0, 1e-14);
  // Cap of height h = 0.1: π h² (3r − h) / 3.
  const double h = 0.1;
  EXPECT_NEAR(slab_packing(p, box, 0.15, 0.5) * 0.35, std::numbers::pi * h * h * (3 * 0.25 - h) / 3.0, 1e-14);
}

// A box that is not a multiple of the spacing: the lattice's pitches differ per axis (here 7.963, 8.057 and 8 µm).
// The spheres touch along the widest pitch, so every lattice neighbour is in contact (the thermal network links
// contacts within 1 % of a diameter: with the radius of the narrowest pitch, as before, the 0.094 µm gaps along y
// cut every y link and a melt pool on this plate came out 25 % narrow and 57 % deep).
TEST(Deposit, substrate_in_a_box_off_the_spacing_keeps_every_lattice_contact) {
  io::Box box;
  box.hi = Vec3(0.82028e-3, 0.42704e-3, 0);
  const double spacing = 8e-6;
  const auto s = make_substrate(box, 24e-6, spacing, 7950.0, 300.0);
  const int nx = 103, ny = 53, nz = 3;
  ASSERT_EQ(s.size(), std::size_t(nx) * ny * nz);
  PeriodicBox pbox{box.lo, box.hi, box.periodic};
  const auto pairs = find_neighbour_pairs(s.position, s.radius, pbox, 0.01 * 2.0 * s.radius[0]);
  // Links of a simple cubic nx × ny × nz block: (nx-1) ny nz + nx (ny-1) nz + nx ny (nz-1).
  const std::size_t expected = std::size_t(nx - 1) * ny * nz + std::size_t(nx) * (ny - 1) * nz + std::size_t(nx) * ny * (nz - 1);
  EXPECT_EQ(pairs.size(), expected);
  double top = -1.0, overlap = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i) top = std::max(top, s.position[i].z() + s.radius[i]);
  for (const auto& pr : pairs) overlap = std::max(overlap, -pr.gap);
  EXPECT_NEAR(top, 0.0, 1e-18);
  EXPECT_LT(overlap, 0.015 * spacing);  // the narrower pitches overlap by their difference only
  EXPECT_NEAR(s.mass[0], 7950.0 * (box.hi.x() / nx) * (box.hi.y() / ny) * spacing, 1e-22);  // its cell's mass
}

TEST(Deposit, substrate_is_a_touching_simple_cubic_lattice_with_top_at_zero) {
  io::Box box;
  box.hi = Vec3(3e-4, 3e-4, 0);
  box.periodic = {true, true, false};
  const auto s = make_substrate(box, 1e-4, 30e-6, 7950.0, 300.0);
  ASSERT_EQ(s.size(), 10u * 10u * 3u);
  double top = -1.0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    top = std::max(top, s.position[i].z() + s.radius[i]);
    EXPECT_EQ(s.state[i], State::substrate);
    EXPECT_DOUBLE_EQ(s.radius[i], 15e-6);
    EXPECT_NEAR(s.mass[i], 7950.0 * std::pow(30e-6, 3), 1e-20);  // the mass of its lattice cell
  }
  EXPECT_NEAR(top, 0.0, 1e-18);
  const auto figures = contact_figures(s, box, std::vector<char>(s.size(), 1), 1e-6);
  EXPECT_NEAR(figures.max_overlap, 0.0, 1e-9);
  // Simple cubic: 6 neighbours inside, 5 on the top and bottom rows: (6 + 5 + 5) / 3.
  EXPECT_NEAR(figures.coordination, 16.0 / 3.0, 1e-12);
}

TEST(Deposit, substrate_spacing_is_D50_unless_fines_would_fall_through) {
  const auto psd = powder();
  EXPECT_NEAR(substrate_spacing(psd), psd.quantile(0.5, SizeBasis::mass), 1e-12);
  const auto wide = SizeDistribution::log_normal(10e-6, 30e-6, 60e-6, SizeBasis::mass);
  EXPECT_LT(substrate_spacing(wide), wide.quantile(0.5, SizeBasis::mass));
  EXPECT_LE(substrate_spacing(wide) * (std::numbers::sqrt2 - 1.0), wide.min_diameter());
}

TEST(Deposit, geometric_bed_is_dense_and_free_of_overlaps) {
  DepositOptions o;
  o.psd = powder();
  o.extent_x = o.extent_y = 0.4e-3;
  o.layer_thickness = 0.1e-3;
  o.overfill = 1.0;
  o.seed = 3;
  const auto r = deposit(nullptr, o);
  const auto& m = r.metrics;
  EXPECT_GT(r.deposited, 1500u);
  EXPECT_EQ(m.layer_count, r.deposited);
  EXPECT_LE(m.max_overlap, 1e-3);
  EXPECT_GE(m.bulk_packing, 0.55) << "band " << m.bulk_band[0] << " " << m.bulk_band[1];
  EXPECT_LE(m.bulk_packing, 0.66);
  EXPECT_GT(m.coordination, 3.5);  // at least three supports each, plus those resting on it
  EXPECT_EQ(r.stuck, 0u);
  // Every powder particle is inside the box laterally and above the substrate's bottom.
  for (std::size_t i = 0; i < r.bed.particles.size(); ++i) {
    const Vec3& x = r.bed.particles.position[i];
    EXPECT_GE(x.x(), 0.0);
    EXPECT_LT(x.x(), o.extent_x);
    EXPECT_GE(x.z() - r.bed.particles.radius[i], r.bed.box.lo.z() - 1e-12);
  }
}

TEST(Deposit, geometric_bed_with_walls_stays_inside_them) {
  DepositOptions o;
  o.psd = powder();
  o.extent_x = o.extent_y = 0.3e-3;
  o.periodic = false;
  o.seed = 5;
  const auto r = deposit(nullptr, o);
  EXPECT_LE(r.metrics.max_overlap, 1e-3);
  for (std::size_t i = 0; i < r.bed.particles.size(); ++i) {
    const Vec3& x = r.bed.particles.position[i];
    const double rad = r.bed.particles.radius[i];
    EXPECT_GE(x.x() - rad, -1e-12);
    EXPECT_LE(x.x() + rad, o.extent_x + 1e-12);
    EXPECT_GE(x.y() - rad, -1e-12);
    EXPECT_LE(x.y() + rad, o.extent_y + 1e-12);
  }
  EXPECT_GE(r.metrics.layer_packing, 0.45);
}

TEST(Deposit, second_layer_lies_on_the_first_and_keeps_it_fixed) {
  DepositOptions o;
  o.psd = powder();
  o.extent_x = o.extent_y = 0.3e-3;
  o.seed = 9;
  const auto first = deposit(nullptr, o);
  const auto second = deposit(&first.bed, o);
  EXPECT_EQ(second.bed.layer.index, 2);
  EXPECT_NEAR(second.bed.layer.top, 2 * o.layer_thickness, 1e-15);
  ASSERT_GT(second.bed.particles.size(), first.bed.particles.size());
  for (std::size_t i = 0; i < first.bed.particles.size(); ++i) {
    EXPECT_EQ(second.bed.particles.position[i], first.bed.particles.position[i]);
    EXPECT_EQ(second.bed.particles.id[i], first.bed.particles.id[i]);
  }
  EXPECT_LE(second.metrics.max_overlap, 1e-3);
  EXPECT_GE(second.metrics.bulk_packing, 0.5);
}

TEST(Deposit, dem_refuses_a_time_step_above_the_rayleigh_limit_unless_forced) {
  DepositOptions o;
  o.psd = powder();
  o.method = DepositMethod::dem;
  o.extent_x = o.extent_y = 0.2e-3;
  o.count = 20;
  o.dem.dt = 1e-6;
  try {
    deposit(nullptr, o);
    FAIL() << "a 1 us step was accepted";
  } catch (const UsageError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("Rayleigh"), std::string::npos) << what;
    EXPECT_NE(what.find("limit"), std::string::npos) << what;
  }
  // Forced, the run blows up and is reported as an error (never as a result).
  o.dem.force = true;
  o.dem.dt = 2e-5;
  o.count = 100;
  o.substrate_thickness = 0.0;
  EXPECT_THROW(deposit(nullptr, o), Error);
}

namespace {
// 400 particles of the 316L powder on a bare plate, 0.25 x 0.25 mm periodic: the fastest DEM scene.
DepositOptions small_dem_bed() {
  DepositOptions o;
  o.psd = powder();
  o.method = DepositMethod::dem;
  o.extent_x = o.extent_y = 0.25e-3;
  o.substrate_thickness = 0.0;
  o.count = 400;
  o.dem.insert_packing = 0.3;
  o.dem.history_every = 500;
  o.seed = 11;
  return o;
}
}  // namespace

TEST(Deposit, dem_sedimentation_settles_into_a_dense_bed_with_small_overlaps) {
  const DepositOptions o = small_dem_bed();
  const auto r = deposit(nullptr, o);
  EXPECT_TRUE(r.settled);
  EXPECT_LT(r.history.kinetic_energy.back() / double(r.deposited), o.dem.ke_threshold);
  EXPECT_LT(r.metrics.max_overlap, 1e-3);  // Hertzian overlaps under a few layers' weight at E = 5e7 Pa
  // A bed of a few particle layers: dense below the free surface.
  EXPECT_GT(slab_packing(r.bed.particles, r.bed.box, 0.0, 0.6 * r.metrics.surface), 0.55) << r.metrics.surface;
  EXPECT_LE(r.bytes_per_particle, 200.0);
  EXPECT_GT(r.dt, 0.0);
  EXPECT_LE(r.dt, 0.3 * r.rayleigh_time);
  for (std::size_t i = 0; i < r.bed.particles.size(); ++i) {
    // Resting on the plate up to a Hertzian overlap (residual speeds of mm/s at the settling threshold).
    EXPECT_GE(r.bed.particles.position[i].z() - r.bed.particles.radius[i], -5e-3 * r.bed.particles.radius[i]);
    EXPECT_LT(r.bed.particles.position[i].x(), o.extent_x);
    EXPECT_GE(r.bed.particles.position[i].x(), 0.0);
  }
}

// The DEM's contact loop against closed forms, one moving sphere at a time.
namespace {
io::Box periodic_box(double side) {
  io::Box box;
  box.hi = Vec3(side, side, 1e-3);
  box.periodic = {true, true, false};
  return box;
}
}  // namespace

TEST(DemDynamics, a_sphere_dropped_on_the_plate_rebounds_at_the_restitution_coefficient) {
  // No gravity: the sphere meets the plane z = 0 at 0.1 m/s and must leave at e × 0.1 m/s, without spin or
  // lateral drift (a normal impact). Hertz contact time ~4.6 µs ≈ 23 steps: Verlet's error is below 1 %.
  for (double e : {0.5, 0.9}) {
    DemOptions o;
    o.gravity = 0.0;
    o.insert_velocity = 0.1;
    o.contact.restitution = e;
    o.steps = 3000;
    o.history_every = 3000;
    const auto out = sediment(Particles{}, periodic_box(0.2e-3), 0.0, {30e-6}, 7950.0, o, 3);
    ASSERT_EQ(out.velocity.size(), 1u);
    EXPECT_NEAR(out.velocity[0].z(), e * 0.1, 0.01 * e * 0.1) << "e = " << e;
    EXPECT_LT(std::hypot(out.velocity[0].x(), out.velocity[0].y()), 1e-9);
  }
}

TEST(DemDynamics, a_sphere_dropped_on_a_lattice_comes_to_rest_in_a_pocket) {
  // One sphere of the lattice's diameter d falls onto a fixed simple-square layer of touching spheres (spacing d).
  // It rolls off whatever it lands on and rests on four of them: its centre is d/√2 above theirs, up to a
  // Hertzian overlap of ~1e-5 d under its own weight.
  const double d = 30e-6;
  const io::Box box = periodic_box(8 * d);
  const Particles floor = make_substrate(box, d, d, 7950.0, 300.0);
  ASSERT_EQ(floor.size(), 64u);
  for (std::uint64_t seed : {1, 2, 3}) {
    DemOptions o;
    o.insert_velocity = 0.0;
    o.steps = 150000;  // 30 ms
    o.history_every = 150000;
    const auto out = sediment(floor, box, -1e-3, {d}, 7950.0, o, seed);
    const double rest = -0.5 * d + d / std::sqrt(2.0);
    EXPECT_NEAR(out.position[0].z(), rest, 1e-3 * d) << "seed " << seed;
    EXPECT_LT(out.velocity[0].norm(), 1e-4) << "seed " << seed;
    // Above the centre of a square of four lattice spheres (theirs at (i + 1/2) d, so at a multiple of d).
    for (int k = 0; k < 2; ++k) {
      const double u = out.position[0][k] / d;
      EXPECT_NEAR(u, std::round(u), 1e-2) << "seed " << seed;
    }
  }
}

// Sleeping (DemOptions::sleep_speed): a particle at rest is frozen where it rests; a bed with sleepers packs as
// the bed without them, its sleepers woken by the particles that land on them.
TEST(DemSleep, a_sphere_at_rest_in_a_pocket_falls_asleep_there_with_zero_velocity) {
  const double d = 30e-6;
  const io::Box box = periodic_box(8 * d);
  const Particles floor = make_substrate(box, d, d, 7950.0, 300.0);
  for (std::uint64_t seed : {1, 2}) {
    DemOptions o;
    o.insert_velocity = 0.0;
    o.steps = 150000;
    o.history_every = 150000;
    o.sleep_speed = 1e-4;
    const auto out = sediment(floor, box, -1e-3, {d}, 7950.0, o, seed);
    EXPECT_EQ(out.asleep, 1u) << "seed " << seed;
    EXPECT_GE(out.sleeps, 1) << "seed " << seed;
    EXPECT_EQ(out.velocity[0].norm(), 0.0) << "a sleeper does not move";
    EXPECT_NEAR(out.position[0].z(), -0.5 * d + d / std::sqrt(2.0), 1e-3 * d) << "seed " << seed;
  }
}

TEST(DemSleep, a_bed_with_sleepers_packs_as_the_bed_without_them_and_its_sleepers_are_woken) {
  DepositOptions o = small_dem_bed();
  const auto plain = deposit(nullptr, o);
  o.dem.sleep_speed = 3e-4;
  const auto sleepy = deposit(nullptr, o);
  EXPECT_EQ(plain.asleep, 0u);
  EXPECT_TRUE(sleepy.settled);
  EXPECT_GT(sleepy.asleep, sleepy.deposited / 2);
  EXPECT_GT(sleepy.wakes, 0) << "particles landing on sleepers wake them";
  EXPECT_LE(sleepy.steps, plain.steps);
  // The same bed to the bench's tolerance against LIGGGHTS (0.01 in packing); overlaps as small; on the plate.
  const double top = 0.6 * plain.metrics.surface;
  const double phi_plain = slab_packing(plain.bed.particles, plain.bed.box, 0.0, top);
  const double phi_sleepy = slab_packing(sleepy.bed.particles, sleepy.bed.box, 0.0, top);
  EXPECT_NEAR(phi_sleepy, phi_plain, 0.01);
  EXPECT_LT(sleepy.metrics.max_overlap, 1e-3);
  for (std::size_t i = 0; i < sleepy.bed.particles.size(); ++i)
    EXPECT_GE(sleepy.bed.particles.position[i].z() - sleepy.bed.particles.radius[i],
              -5e-3 * sleepy.bed.particles.radius[i]);
  std::printf("packing %.4f plain, %.4f with sleepers; steps %lld / %lld; asleep %zu of %zu, woken %lld times\n",
              phi_plain, phi_sleepy, static_cast<long long>(plain.steps), static_cast<long long>(sleepy.steps),
              sleepy.asleep, sleepy.deposited, static_cast<long long>(sleepy.wakes));
}

TEST(Deposit, dem_in_a_walled_box_two_cells_wide_finds_every_pair) {
  // 0.14 mm across y is two cells of (largest diameter + skin): neighbours in the other y cell must be searched
  // (an earlier list build skipped them when a walled box had fewer than three cells, and the bed blew up).
  DepositOptions o;
  o.psd = powder();
  o.method = DepositMethod::dem;
  o.periodic = false;
  o.extent_x = 0.5e-3;
  o.extent_y = 0.14e-3;
  o.substrate_thickness = 0.0;
  o.count = 300;
  o.seed = 2;
  const auto r = deposit(nullptr, o);
  EXPECT_TRUE(r.settled);
  EXPECT_LT(r.metrics.max_overlap, 1e-3);
  for (std::size_t i = 0; i < r.bed.particles.size(); ++i) {
    const double y = r.bed.particles.position[i].y(), rad = r.bed.particles.radius[i];
    EXPECT_GE(y, rad * (1 - 5e-3));
    EXPECT_LE(y, o.extent_y - rad * (1 - 5e-3));
  }
}

// The substrate alone (--powder none) and an explicit lattice spacing.
namespace {
DepositOptions bare_plate(double spacing) {
  DepositOptions o;
  o.psd = powder();
  o.powder = false;
  o.extent_x = 0.3e-3;
  o.extent_y = 0.25e-3;
  o.substrate_thickness = 0.05e-3;
  o.substrate_spacing = spacing;
  o.density = 4420.0;
  return o;
}
}  // namespace

TEST(Deposit, without_powder_the_bed_is_the_fresh_substrate_alone_as_layer_one_of_thickness_zero) {
  const auto o = bare_plate(5e-6);
  const auto r = deposit(nullptr, o);
  const auto& bed = r.bed;
  EXPECT_EQ(bed.stage, "deposit");
  EXPECT_EQ(bed.layer.index, 1);
  EXPECT_EQ(bed.layer.thickness, 0.0);
  EXPECT_EQ(bed.layer.top, 0.0);
  EXPECT_EQ(bed.layer.substrate_top, 0.0);
  ASSERT_EQ(bed.particles.size(), 60u * 50u * 10u);
  EXPECT_EQ(r.deposited, 0u);
  EXPECT_EQ(r.substrate_particles, bed.particles.size());
  EXPECT_EQ(r.substrate_spacing, 5e-6);
  EXPECT_EQ(r.metrics.count, bed.particles.size());
  EXPECT_EQ(r.metrics.layer_count, 0u);
  EXPECT_TRUE(r.diameters.empty());
  double top = -1.0, bottom = 1.0;
  for (std::size_t i = 0; i < bed.particles.size(); ++i) {
    EXPECT_EQ(bed.particles.state[i], State::substrate);
    EXPECT_DOUBLE_EQ(bed.particles.radius[i], 2.5e-6);
    EXPECT_NEAR(bed.particles.mass[i], 4420.0 * std::pow(5e-6, 3), 1e-9 * 4420.0 * std::pow(5e-6, 3));
    top = std::max(top, bed.particles.position[i].z() + bed.particles.radius[i]);
    bottom = std::min(bottom, bed.particles.position[i].z() - bed.particles.radius[i]);
  }
  EXPECT_NEAR(top, 0.0, 1e-18);
  EXPECT_NEAR(bottom, -0.05e-3, 1e-15);
  EXPECT_NEAR(bed.box.lo.z(), -0.05e-3, 1e-15);
  EXPECT_EQ(bed.box.hi.z(), 0.0);
  // Without a spacing, the powder's (the lattice a later layer of that powder would get).
  const auto d = deposit(nullptr, bare_plate(0.0));
  EXPECT_EQ(d.substrate_spacing, substrate_spacing(powder()));
  EXPECT_EQ(d.deposited, 0u);
}

TEST(Deposit, without_powder_a_previous_bed_or_a_missing_substrate_is_refused) {
  const auto plate = deposit(nullptr, bare_plate(10e-6));
  EXPECT_THROW(deposit(&plate.bed, bare_plate(10e-6)), UsageError);
  auto o = bare_plate(0.0);
  o.substrate_thickness = 0.0;
  EXPECT_THROW(deposit(nullptr, o), UsageError);
  // A powder layer on the bare plate is layer 2, from its top (z = 0) up.
  DepositOptions layer;
  layer.psd = powder();
  layer.seed = 4;
  const auto second = deposit(&plate.bed, layer);
  EXPECT_EQ(second.bed.layer.index, 2);
  EXPECT_NEAR(second.bed.layer.top, layer.layer_thickness, 1e-18);
  EXPECT_EQ(second.metrics.layer_count, second.deposited);
  EXPECT_LE(second.metrics.max_overlap, 1e-3);
}

TEST(Deposit, an_explicit_substrate_spacing_finer_than_the_powder_is_kept) {
  // 5 um cells under 15-45 um powder (a melt pool 100 um wide needs cells of 5-10 um).
  DepositOptions o;
  o.psd = powder();
  o.extent_x = o.extent_y = 0.3e-3;
  o.substrate_thickness = 0.03e-3;
  o.substrate_spacing = 5e-6;
  o.seed = 6;
  const auto r = deposit(nullptr, o);
  EXPECT_EQ(r.substrate_spacing, 5e-6);
  EXPECT_EQ(r.substrate_particles, 60u * 60u * 6u);
  std::size_t substrate = 0;
  for (std::size_t i = 0; i < r.bed.particles.size(); ++i) {
    if (r.bed.particles.state[i] != State::substrate) continue;
    ++substrate;
    EXPECT_DOUBLE_EQ(r.bed.particles.radius[i], 2.5e-6);
    EXPECT_NEAR(r.bed.particles.mass[i], o.density * std::pow(5e-6, 3), 1e-9 * o.density * std::pow(5e-6, 3));
  }
  EXPECT_EQ(substrate, r.substrate_particles);
  EXPECT_EQ(r.metrics.layer_count, r.deposited);
  EXPECT_GT(r.deposited, 500u);
  EXPECT_LE(r.metrics.max_overlap, 1e-3);
  EXPECT_GE(r.metrics.bulk_packing, 0.5);
  // Every powder particle rests on the lattice: centre above its top, bottom at most in a pocket of the top row.
  for (std::size_t i = 0; i < r.bed.particles.size(); ++i)
    if (r.bed.particles.state[i] == State::powder) {
      EXPECT_GT(r.bed.particles.position[i].z(), 0.0);
      EXPECT_GE(r.bed.particles.position[i].z() - r.bed.particles.radius[i], -2.5e-6);
    }
}

TEST(Deposit, a_substrate_spacing_the_powder_slips_through_or_the_thickness_cannot_hold_is_refused) {
  DepositOptions o;
  o.psd = powder();  // smallest particle 14 um: slips through a lattice coarser than 14 / (sqrt 2 - 1) = 33.8 um
  o.extent_x = o.extent_y = 0.3e-3;
  o.count = 10;
  auto refused = [&](double spacing, double thickness, const std::string& expect) {
    auto p = o;
    p.substrate_spacing = spacing;
    p.substrate_thickness = thickness;
    try {
      deposit(nullptr, p);
      ADD_FAILURE() << "spacing " << spacing << " thickness " << thickness << " accepted";
    } catch (const UsageError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("--substrate-spacing"), std::string::npos) << what;
      EXPECT_NE(what.find(expect), std::string::npos) << what;
    }
  };
  refused(40e-6, 0.1e-3, "slips through");
  refused(-5e-6, 0.1e-3, "positive");
  refused(20e-6, 10e-6, "--substrate-thickness");  // not one row
  refused(20e-6, 0.0, "--substrate-thickness");    // a bare plane has no lattice
  EXPECT_TRUE(slips_through(14e-6, 40e-6));
  EXPECT_FALSE(slips_through(14e-6, 33e-6));
  // Just under the limit is accepted; and without powder any lattice holds.
  o.substrate_spacing = 33e-6;
  EXPECT_EQ(deposit(nullptr, o).substrate_spacing, 33e-6);
  EXPECT_EQ(deposit(nullptr, bare_plate(40e-6)).substrate_spacing, 40e-6);
}

TEST(Deposit, contact_figures_and_profile_of_a_layer_on_a_deep_fine_lattice_match_every_pair_and_slab) {
  // The figures look only at the particles within reach of the layer's z range: the same numbers as all pairs.
  DepositOptions o;
  o.psd = powder();
  o.extent_x = o.extent_y = 0.25e-3;
  o.substrate_thickness = 0.04e-3;
  o.substrate_spacing = 5e-6;
  o.layer_thickness = 0.05e-3;
  o.seed = 8;
  const auto r = deposit(nullptr, o);
  const auto& p = r.bed.particles;
  std::vector<char> layer(p.size(), 0);
  for (std::size_t i = 0; i < p.size(); ++i) layer[i] = p.state[i] == State::powder;
  lpbf::PeriodicBox pb;
  pb.lo = r.bed.box.lo;
  pb.hi = r.bed.box.hi;
  pb.periodic = {true, true, false};
  std::size_t contacts = 0, count = 0;
  double worst = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!layer[i]) continue;
    ++count;
    for (std::size_t j = 0; j < p.size(); ++j) {
      if (j == i) continue;
      const double gap = pb.minimum_image(p.position[i], p.position[j]).norm() - p.radius[i] - p.radius[j];
      if (gap <= o.contact_tolerance * (p.radius[i] + p.radius[j])) ++contacts;
      if (gap < 0.0 && j > i) worst = std::max(worst, -gap / (2.0 * std::min(p.radius[i], p.radius[j])));
    }
  }
  const auto figures = contact_figures(p, r.bed.box, layer, o.contact_tolerance);
  EXPECT_NEAR(figures.coordination, double(contacts) / double(count), 1e-12);
  EXPECT_GT(figures.coordination, 3.5);
  EXPECT_NEAR(figures.max_overlap, worst, 1e-15);
  EXPECT_NEAR(r.metrics.coordination, figures.coordination, 1e-12);
  // The packing profile, one slab at a time.
  ASSERT_GT(r.metrics.profile.size(), 10u);
  const double bin = r.metrics.profile[1][0] - r.metrics.profile[0][0];
  for (const auto& [z, phi] : r.metrics.profile)
    EXPECT_NEAR(phi, slab_packing(p, r.bed.box, z - 0.5 * bin, z + 0.5 * bin), 1e-9) << z;
}
