#include "particles/neighbours.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace lpbf {

Vec3 PeriodicBox::minimum_image(const Vec3& a, const Vec3& b) const {
  Vec3 d = b - a;
  for (int k = 0; k < 3; ++k) {
    if (!periodic[k]) continue;
    const double L = hi[k] - lo[k];
    d[k] -= L * std::round(d[k] / L);
  }
  return d;
}

std::vector<NeighbourPair> find_neighbour_pairs(const std::vector<Vec3>& position, const std::vector<double>& radius,
                                                const PeriodicBox& box, double max_gap) {
  const std::size_t n = position.size();
  std::vector<NeighbourPair> pairs;
  if (n < 2) return pairs;
  if (radius.size() != n) throw Error("find_neighbour_pairs: position and radius differ in length");
  const double r_max = *std::max_element(radius.begin(), radius.end());
  // Cells of a half of the largest reach, searched two cells out: 5^3 half-cells hold 15.6 of the full-size cells'
  // volume where 3^3 full-size cells hold 27 (on the print's layer-6 bed: 42 million candidate pairs for 0.64
  // million neighbours with full-size cells).
  constexpr long span = 2;
  const double cell = (2.0 * r_max + std::max(max_gap, 0.0)) / span;

  // Grid extent: the box on periodic axes, the particles' bounding box otherwise.
  Vec3 lo, hi;
  for (int k = 0; k < 3; ++k) {
    if (box.periodic[k]) {
      lo[k] = box.lo[k];
      hi[k] = box.hi[k];
    } else {
      lo[k] = hi[k] = position[0][k];
      for (const auto& x : position) {
        lo[k] = std::min(lo[k], x[k]);
        hi[k] = std::max(hi[k], x[k]);
      }
    }
  }
  std::array<long, 3> dims{};
  for (int k = 0; k < 3; ++k) dims[k] = std::max(1L, static_cast<long>(std::floor((hi[k] - lo[k]) / cell)));
  // Guard against a degenerate huge grid (e.g. one far-away particle): cap the cell count near n.
  while (static_cast<double>(dims[0]) * dims[1] * dims[2] > 8.0 * static_cast<double>(n) + 64.0) {
    for (auto& d : dims) d = std::max(1L, d / 2);
  }
  Vec3 cell_size;
  for (int k = 0; k < 3; ++k) cell_size[k] = std::max((hi[k] - lo[k]) / static_cast<double>(dims[k]), cell);
  auto cell_coord = [&](const Vec3& x, int k) {
    double u = (x[k] - lo[k]) / cell_size[k];
    long c = static_cast<long>(std::floor(u));
    if (box.periodic[k]) {
      c %= dims[k];
      if (c < 0) c += dims[k];
    } else {
      c = std::clamp(c, 0L, dims[k] - 1);
    }
    return c;
  };
  const std::size_t ncells = static_cast<std::size_t>(dims[0] * dims[1] * dims[2]);
  std::vector<std::uint32_t> cell_start(ncells + 1, 0), cell_of(n), sorted(n);
  for (std::size_t i = 0; i < n; ++i) {
    const long c = (cell_coord(position[i], 2) * dims[1] + cell_coord(position[i], 1)) * dims[0] +
                   cell_coord(position[i], 0);
    cell_of[i] = static_cast<std::uint32_t>(c);
    ++cell_start[c + 1];
  }
  for (std::size_t c = 0; c < ncells; ++c) cell_start[c + 1] += cell_start[c];
  {
    std::vector<std::uint32_t> fill(cell_start.begin(), cell_start.end() - 1);
    for (std::size_t i = 0; i < n; ++i) sorted[fill[cell_of[i]]++] = static_cast<std::uint32_t>(i);
  }

  // The particles' coordinates and radii in cell order: the pair loops read them in sequence. On a periodic axis a
  // coordinate outside the box is wrapped into it, as its cell is (one inside is kept as it is, to the bit).
  const Vec3 L = box.length();
  auto wrapped = [&](double x, int k) {
    if (!box.periodic[k] || (x >= box.lo[k] && x < box.hi[k])) return x;
    return x - L[k] * std::floor((x - box.lo[k]) / L[k]);
  };
  std::vector<double> sx(n), sy(n), sz(n), sr(n);
  for (std::size_t a = 0; a < n; ++a) {
    const std::uint32_t i = sorted[a];
    sx[a] = wrapped(position[i].x(), 0), sy[a] = wrapped(position[i].y(), 1), sz[a] = wrapped(position[i].z(), 2);
    sr[a] = radius[i];
  }
  pairs.reserve(4 * n);
  // The pairs of cell c with cell `other` (each cell pair once, `other` >= c); branch(a, b): x_b - x_a of two
  // particles (in cell order) with the periodic image applied.
  auto cell_pairs = [&](long c, long other, auto&& branch) {
    for (auto a = cell_start[c]; a < cell_start[c + 1]; ++a) {
      const double ri = sr[a];
      const auto b0 = other == c ? a + 1 : cell_start[other];
      for (auto b = b0; b < cell_start[other + 1]; ++b) {
        const Vec3 d = branch(a, b);
        const double reach = ri + sr[b] + max_gap;
        const double d2 = d.squaredNorm();
        if (d2 >= reach * reach) continue;
        const double gap = std::sqrt(d2) - ri - sr[b];
        const std::uint32_t i = sorted[a], j = sorted[b];
        if (i < j)
          pairs.push_back({i, j, d, gap});
        else
          pairs.push_back({j, i, -d, gap});
      }
    }
  };
  // With at least 2 span + 1 cells along each periodic axis, each neighbour cell is one image: its shift is known.
  // Fewer, a cell can be its own neighbour through several images: each candidate's image is then found by rounding.
  bool known_images = true;
  for (int k = 0; k < 3; ++k) known_images = known_images && (!box.periodic[k] || dims[k] >= 2 * span + 1);
  std::vector<long> neighbour_cells;
  neighbour_cells.reserve((2 * span + 1) * (2 * span + 1) * (2 * span + 1));
  for (long cz = 0; cz < dims[2]; ++cz)
    for (long cy = 0; cy < dims[1]; ++cy)
      for (long cx = 0; cx < dims[0]; ++cx) {
        const long c = (cz * dims[1] + cy) * dims[0] + cx;
        if (cell_start[c] == cell_start[c + 1]) continue;
        neighbour_cells.clear();
        for (long dz = -span; dz <= span; ++dz)
          for (long dy = -span; dy <= span; ++dy)
            for (long dx = -span; dx <= span; ++dx) {
              long q[3] = {cx + dx, cy + dy, cz + dz};
              std::array<double, 3> shift{0.0, 0.0, 0.0};
              bool inside = true;
              for (int k = 0; k < 3; ++k) {
                if (box.periodic[k]) {
                  // Wrapped below the grid, the other cell's particles lie one box length too far up (d − L),
                  // above it one too far down (d + L): round(d / L) of PeriodicBox::minimum_image, known.
                  shift[k] = q[k] < 0 ? 1.0 : q[k] >= dims[k] ? -1.0 : 0.0;
                  q[k] = (q[k] % dims[k] + dims[k]) % dims[k];
                } else if (q[k] < 0 || q[k] >= dims[k]) {
                  inside = false;
                }
              }
              if (!inside) continue;
              const long other = (q[2] * dims[1] + q[1]) * dims[0] + q[0];
              if (other < c) continue;  // each cell pair once
              if (known_images) {
                // d − L shift: the arithmetic of minimum_image with its rounding known.
                cell_pairs(c, other, [&](std::uint32_t a, std::uint32_t b) {
                  Vec3 d(sx[b] - sx[a], sy[b] - sy[a], sz[b] - sz[a]);
                  for (int k = 0; k < 3; ++k)
                    if (box.periodic[k]) d[k] -= L[k] * shift[k];
                  return d;
                });
              } else {
                neighbour_cells.push_back(other);
              }
            }
        if (known_images) continue;
        std::sort(neighbour_cells.begin(), neighbour_cells.end());
        neighbour_cells.erase(std::unique(neighbour_cells.begin(), neighbour_cells.end()), neighbour_cells.end());
        for (long other : neighbour_cells)
          cell_pairs(c, other, [&](std::uint32_t a, std::uint32_t b) {
            return box.minimum_image(Vec3(sx[a], sy[a], sz[a]), Vec3(sx[b], sy[b], sz[b]));
          });
      }
  std::sort(pairs.begin(), pairs.end(), [](const NeighbourPair& a, const NeighbourPair& b) {
    return a.i != b.i ? a.i < b.i : a.j < b.j;
  });
  return pairs;
}

}  // namespace lpbf
