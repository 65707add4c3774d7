// A thermal network of a simple cubic lattice: nx × ny × nz cells of spacing d, pipe links at the calibrated
// radius of the bed network's substrate (G = g k with g = π r_p²/d), heat mass ρ d³. Shared by the thermal tests
// and bench/stability_map.
#pragma once
#include <cmath>
#include <cstdint>
#include <numbers>

#include "physics/conduction.hpp"
#include "stages/thermal.hpp"

namespace lpbf::test {

inline thermal::Network lattice_network(int nx, int ny, int nz, double d, double rho) {
  thermal::Network n;
  auto id = [&](int x, int y, int z) { return static_cast<std::uint32_t>((z * ny + y) * nx + x); };
  n.heat_mass.assign(static_cast<std::size_t>(nx * ny * nz), rho * d * d * d);
  const double g = std::numbers::pi * std::pow(physics::calibrated_pipe_radius(0.5 * d, 6, std::numbers::pi / 6), 2) / d;
  for (int z = 0; z < nz; ++z)
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x) {
        if (x + 1 < nx) n.add_link(id(x, y, z), id(x + 1, y, z), g);
        if (y + 1 < ny) n.add_link(id(x, y, z), id(x, y + 1, z), g);
        if (z + 1 < nz) n.add_link(id(x, y, z), id(x, y, z + 1), g);
      }
  return n;
}

}  // namespace lpbf::test
