// The cooling's far field lumped into cells; see lumping.hpp.
#include "stages/lumping.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include "core/error.hpp"
#include "particles/neighbours.hpp"

namespace lpbf::stages {

namespace {

// Cubic cells of edge `cell` over [lo, hi]; a particle outside (a drifted one) goes to the nearest cell.
struct CellGrid {
  Vec3 lo;
  double cell;
  std::array<long, 3> dims{};
  CellGrid(const Vec3& lo_, const Vec3& hi, double c) : lo(lo_), cell(c) {
    for (int k = 0; k < 3; ++k) dims[k] = std::max(1L, static_cast<long>(std::ceil((hi[k] - lo[k]) / c)));
    if (static_cast<double>(dims[0]) * static_cast<double>(dims[1]) * static_cast<double>(dims[2]) > 5e8)
      throw UsageError("the lumping cells are too small for the bed (more than 5e8 cells)");
  }
  std::array<long, 3> of(const Vec3& x) const {
    std::array<long, 3> c{};
    for (int k = 0; k < 3; ++k) c[k] = std::clamp(static_cast<long>(std::floor((x[k] - lo[k]) / cell)), 0L, dims[k] - 1);
    return c;
  }
  std::size_t index(const std::array<long, 3>& c) const {
    return static_cast<std::size_t>((c[2] * dims[1] + c[1]) * dims[0] + c[0]);
  }
  std::size_t size() const { return static_cast<std::size_t>(dims[0] * dims[1] * dims[2]); }
};

}  // namespace

thermal::Lumping lump_far_field(const io::StageFile& bed, const thermal::BedNetwork& bn, const LumpOptions& o) {
  thermal::Lumping L;
  if (!(o.cell > 0.0)) return L;
  if (!(o.tolerance >= 0.0)) throw UsageError("the lumping's temperature tolerance must be >= 0");
  const Particles& p = bed.particles;
  const std::size_t n = p.size();
  const thermal::Network& net = bn.network;
  const CellGrid grid(bn.lo, bn.hi, o.cell);
  std::vector<std::array<long, 3>> at(n);  // each particle's cell
  std::vector<std::uint8_t> part(grid.size(), 0);  // the cell holds a molten or consolidated particle
  for (std::size_t i = 0; i < n; ++i) {
    at[i] = grid.of(p.position[i]);
    if (p.state[i] == State::molten || p.state[i] == State::consolidated) part[grid.index(at[i])] = 1;
  }
  // The cells next to the part: it, or a neighbour (periodic axes wrap), holds part of it. The others are lumped.
  std::vector<std::uint8_t> near(grid.size(), 0);
  for (long z = 0; z < grid.dims[2]; ++z)
    for (long y = 0; y < grid.dims[1]; ++y)
      for (long x = 0; x < grid.dims[0]; ++x) {
        if (!part[grid.index({x, y, z})]) continue;
        for (long dz = -1; dz <= 1; ++dz)
          for (long dy = -1; dy <= 1; ++dy)
            for (long dx = -1; dx <= 1; ++dx) {
              std::array<long, 3> q{x + dx, y + dy, z + dz};
              bool inside = true;
              for (std::size_t k = 0; k < 3; ++k) {
                if (bed.box.periodic[k]) q[k] = ((q[k] % grid.dims[k]) + grid.dims[k]) % grid.dims[k];
                inside = inside && q[k] >= 0 && q[k] < grid.dims[k];
              }
              if (inside) near[grid.index(q)] = 1;
            }
      }
  // Candidate groups: (cell, powder or plate); kept with two or more members within the tolerance.
  std::vector<std::int64_t> key(n, -1);
  std::vector<double> t_lo(2 * grid.size(), std::numeric_limits<double>::infinity());
  std::vector<double> t_hi(2 * grid.size(), -std::numeric_limits<double>::infinity());
  std::vector<std::uint32_t> count(2 * grid.size(), 0);
  for (std::size_t i = 0; i < n; ++i) {
    if (p.state[i] != State::powder && p.state[i] != State::substrate) continue;
    const std::size_t cell = grid.index(at[i]);
    if (near[cell]) continue;
    const auto k = static_cast<std::int64_t>(2 * cell + (p.state[i] == State::substrate ? 1 : 0));
    key[i] = k;
    t_lo[static_cast<std::size_t>(k)] = std::min(t_lo[static_cast<std::size_t>(k)], p.temperature[i]);
    t_hi[static_cast<std::size_t>(k)] = std::max(t_hi[static_cast<std::size_t>(k)], p.temperature[i]);
    ++count[static_cast<std::size_t>(k)];
  }
  std::vector<std::int32_t> id(2 * grid.size(), -1);
  L.group.assign(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    if (key[i] < 0) continue;
    const auto k = static_cast<std::size_t>(key[i]);
    if (count[k] < 2 || t_hi[k] - t_lo[k] > o.tolerance) continue;
    if (id[k] < 0) id[k] = static_cast<std::int32_t>(L.groups++);
    L.group[i] = id[k];
  }
  // Each unknown's centroid (mass-weighted; a cell never straddles a periodic boundary), then the links' weights
  // w = ℓ·L/|L|², held to [0, 1]: a lumped link never conducts more than its particles' link.
  std::vector<Vec3> centroid(L.groups, Vec3::Zero());
  std::vector<double> mass(L.groups, 0.0);
  for (std::size_t i = 0; i < n; ++i)
    if (const auto g = L.group[i]; g >= 0) {
      centroid[static_cast<std::size_t>(g)] += net.heat_mass[i] * p.position[i];
      mass[static_cast<std::size_t>(g)] += net.heat_mass[i];
    }
  for (std::size_t g = 0; g < L.groups; ++g) centroid[g] /= mass[g];
  auto centre = [&](std::uint32_t i) -> const Vec3& {
    return L.group[i] >= 0 ? centroid[static_cast<std::size_t>(L.group[i])] : p.position[i];
  };
  const PeriodicBox box{bed.box.lo, bed.box.hi, bed.box.periodic};
  L.link_weight.assign(net.links(), 1.0);
  for (std::size_t l = 0; l < net.links(); ++l) {
    const auto i = net.li[l], j = net.lj[l];
    if (L.group[i] < 0 && L.group[j] < 0) continue;
    if (L.group[i] == L.group[j]) {
      L.link_weight[l] = 0.0;
      continue;
    }
    const Vec3 branch = box.minimum_image(p.position[i], p.position[j]);
    Vec3 between = box.minimum_image(centre(i), centre(j));
    // Along the axes on which the two ends' cells differ only: across a face of a cell, the centroid's offset
    // along the face is the lumping's, not a distance the heat travels (so a lattice bar keeps its conductance).
    if (at[i] != at[j])
      for (std::size_t k = 0; k < 3; ++k)
        if (at[i][k] == at[j][k]) between[static_cast<Eigen::Index>(k)] = 0.0;
    const double d2 = between.squaredNorm();
    L.link_weight[l] = d2 > 0.0 ? std::clamp(branch.dot(between) / d2, 0.0, 1.0) : 1.0;
  }
  return L;
}

std::size_t lumped_particles(const thermal::Lumping& lumping) {
  return static_cast<std::size_t>(std::count_if(lumping.group.begin(), lumping.group.end(), [](std::int32_t g) { return g >= 0; }));
}

}  // namespace lpbf::stages
