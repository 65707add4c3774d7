// Neighbour search on a uniform cell grid (linked cells, Allen & Tildesley ch. 5) with optional periodic
// x/y. Cells of half the largest diameter + skin, searched two cells out (5^3 half-cells: 15.6 full cells' volume
// instead of 3^3 = 27); the particles are read in cell order, a neighbour cell across a periodic face by its image.
// Used by the DEM (contact detection) and the thermal stages (conductance network).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "particles/particles.hpp"

namespace lpbf {

struct NeighbourPair {
  std::uint32_t i, j;  // indices, i < j
  Vec3 branch;         // x_j - x_i with the periodic image applied
  double gap;          // |branch| - r_i - r_j (negative: overlap)
};

struct PeriodicBox {
  Vec3 lo = Vec3::Zero();
  Vec3 hi = Vec3::Zero();
  std::array<bool, 3> periodic{false, false, false};
  Vec3 length() const { return hi - lo; }
  // Minimum-image difference b - a.
  Vec3 minimum_image(const Vec3& a, const Vec3& b) const;
};

// All pairs with gap < max_gap (max_gap >= 0: touching particles and those closer than max_gap).
std::vector<NeighbourPair> find_neighbour_pairs(const std::vector<Vec3>& position, const std::vector<double>& radius,
                                                const PeriodicBox& box, double max_gap);

}  // namespace lpbf
