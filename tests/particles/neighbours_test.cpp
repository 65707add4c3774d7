// Cell-list neighbour search against brute force, open and periodic, with a 1:3 size ratio.
#include <gtest/gtest.h>

#include <random>
#include <set>

#include "particles/neighbours.hpp"

using lpbf::Vec3;

namespace {

std::set<std::pair<std::uint32_t, std::uint32_t>> brute_force(const std::vector<Vec3>& x,
                                                               const std::vector<double>& r,
                                                               const lpbf::PeriodicBox& box, double max_gap) {
  std::set<std::pair<std::uint32_t, std::uint32_t>> pairs;
  for (std::uint32_t i = 0; i < x.size(); ++i)
    for (std::uint32_t j = i + 1; j < x.size(); ++j)
      if (box.minimum_image(x[i], x[j]).norm() - r[i] - r[j] < max_gap) pairs.insert({i, j});
  return pairs;
}

void check(bool periodic) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  lpbf::PeriodicBox box;
  box.lo = Vec3(0, 0, 0);
  box.hi = Vec3(4e-4, 3e-4, 2e-4);
  box.periodic = {periodic, periodic, false};
  std::vector<Vec3> x;
  std::vector<double> r;
  for (int i = 0; i < 1500; ++i) {
    x.emplace_back(box.lo.x() + u(rng) * 4e-4, box.lo.y() + u(rng) * 3e-4, u(rng) * 2e-4);
    r.push_back(7.5e-6 + u(rng) * 15e-6);  // diameters 15-45 um
  }
  if (periodic)  // a few just outside the box on the periodic axes (their cells are their images')
    for (int i = 0; i < 20; ++i) {
      x.emplace_back(i % 2 ? -u(rng) * 2e-5 : 4e-4 + u(rng) * 2e-5, i % 3 ? u(rng) * 3e-4 : 3e-4 + u(rng) * 1e-5,
                     u(rng) * 2e-4);
      r.push_back(7.5e-6 + u(rng) * 15e-6);
    }
  const double max_gap = 2e-6;
  const auto pairs = lpbf::find_neighbour_pairs(x, r, box, max_gap);
  const auto expected = brute_force(x, r, box, max_gap);
  std::set<std::pair<std::uint32_t, std::uint32_t>> found;
  for (const auto& p : pairs) {
    EXPECT_LT(p.i, p.j);
    EXPECT_NEAR((p.branch - box.minimum_image(x[p.i], x[p.j])).norm(), 0.0, 1e-15);
    EXPECT_NEAR(p.gap, p.branch.norm() - r[p.i] - r[p.j], 1e-15);
    found.insert({p.i, p.j});
  }
  EXPECT_EQ(found.size(), pairs.size()) << "duplicate pairs";
  EXPECT_EQ(found, expected);
  EXPECT_GT(expected.size(), 1000u);
}

}  // namespace

TEST(NeighbourSearch, OpenBoxFindsExactlyTheBruteForcePairs) { check(false); }
TEST(NeighbourSearch, PeriodicBoxFindsPairsAcrossTheBoundary) { check(true); }

TEST(NeighbourSearch, SimpleCubicLatticeHasSixNeighboursInside) {
  std::vector<Vec3> x;
  std::vector<double> r;
  const double d = 1e-5;
  for (int k = 0; k < 6; ++k)
    for (int j = 0; j < 6; ++j)
      for (int i = 0; i < 6; ++i) {
        x.emplace_back(i * d, j * d, k * d);
        r.push_back(d / 2);
      }
  const auto pairs = lpbf::find_neighbour_pairs(x, r, {}, 1e-9);
  EXPECT_EQ(pairs.size(), 3u * 5u * 36u);  // 5 bonds per line, 36 lines per axis
}
