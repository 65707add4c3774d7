// Bonded blocks of lpbf's own packing for the stress tests: a geometric (drop-and-roll) deposit of a powder
// between walls (stages::deposit), the particles whose centres lie in a box well inside it, every touching pair
// (gap below 1e-3 of the mean diameter, the deposit's contact tolerance) bonded: the fully consolidated limit of
// the part's bond network.
#pragma once
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include "mechanics/body.hpp"
#include "mechanics/calibration.hpp"
#include "particles/neighbours.hpp"
#include "stages/deposit.hpp"

namespace lpbf::test {

struct BlockSpec {
  Vec3 size = Vec3(0.6e-3, 0.3e-3, 0.3e-3);  // m, the block (box of the centres)
  double d10 = 20e-6, d50 = 25e-6, d90 = 30e-6;  // m, log-normal powder (number basis)
  std::uint64_t seed = 1;
};

struct Block {
  std::vector<Vec3> position;
  std::vector<double> radius, volume;
  std::vector<std::array<std::uint32_t, 2>> bonds;
  Vec3 lo, hi;
  double packing = 0.0;  // Σ sphere volume / box volume
};

inline Block make_block(const BlockSpec& s) {
  stages::DepositOptions o;
  o.psd = physics::SizeDistribution::log_normal(s.d10, s.d50, s.d90, physics::SizeBasis::number);
  const double margin = 3.0 * s.d90;
  o.extent_x = s.size.x() + 2 * margin;
  o.extent_y = s.size.y() + 2 * margin;
  o.periodic = false;
  o.layer_thickness = s.size.z() + 2 * margin;
  o.substrate_thickness = s.d50;
  o.seed = s.seed;
  o.overfill = 0.0;
  const auto dep = stages::deposit(nullptr, o);
  const Particles& p = dep.bed.particles;
  Block b;
  b.lo = Vec3(margin, margin, margin);
  b.hi = b.lo + s.size;
  double vs = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.state[i] == State::substrate) continue;
    const Vec3& x = p.position[i];
    if ((x.array() < b.lo.array()).any() || (x.array() > b.hi.array()).any()) continue;
    b.position.push_back(x - b.lo);
    b.radius.push_back(p.radius[i]);
    vs += 4.0 / 3.0 * std::numbers::pi * std::pow(p.radius[i], 3);
  }
  b.hi -= b.lo;
  b.lo.setZero();
  const double vbox = s.size.prod();
  b.packing = vs / vbox;
  for (double r : b.radius) b.volume.push_back(4.0 / 3.0 * std::numbers::pi * r * r * r / b.packing);
  PeriodicBox box;
  box.lo = b.lo - Vec3::Constant(1e-3);
  box.hi = b.hi + Vec3::Constant(1e-3);
  for (const auto& pr : find_neighbour_pairs(b.position, b.radius, box, 1e-3 * s.d50))
    b.bonds.push_back({pr.i, pr.j});
  return b;
}

inline mechanics::Sample make_sample(const Block& b, const mechanics::ModelParameters& mp) {
  mechanics::Sample s;
  s.position = b.position;
  s.lo = b.lo;
  s.hi = b.hi;
  PeriodicBox box;
  box.lo = b.lo - Vec3::Constant(1e-3);
  box.hi = b.hi + Vec3::Constant(1e-3);
  s.body = mechanics::build_body(b.position, b.volume, box, b.bonds, mp);
  return s;
}

}  // namespace lpbf::test
