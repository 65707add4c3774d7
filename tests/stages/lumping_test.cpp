// The cooling's lumped far field (lib/stages/lumping.*, thermal::Solver::set_lumping): a lattice bar whose middle is
// lumped into cells keeps the bar's conductance (its steady profile is the unlumped one's); the energy ledger closes
// through a lumped transient; a lumped group holds one temperature; nothing next to the part is lumped.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "core/error.hpp"
#include "stages/lumping.hpp"
#include "stages/thermal.hpp"
#include "support/scan_fixtures.hpp"

using namespace lpbf;

namespace {

constexpr double d = 30e-6, k = 20.0, c = 500.0, rho = 7950.0;
constexpr int nx = 24, ny = 3, nz = 3;
const physics::MeltingRange steel{1675, 1708, 2.7e5};

// A bare plate 24 × 3 × 3 lattice cells, its -x face held at 400 K and its +x face at 300 K. Its columns 8-15 start
// at 350 K, the others 350 ± 30 K by column: with 4 d cells and a 1 K tolerance, the two middle cells are lumped
// (36 particles each) and the four outer ones are not.
struct Bar {
  io::StageFile bed = test::lattice_bed(nx, ny, nz, 0, d, rho);
  thermal::BedNetwork bn;
  Bar() {
    for (std::size_t i = 0; i < bed.particles.size(); ++i) {
      const int column = static_cast<int>(std::floor(bed.particles.position[i].x() / d));
      bed.particles.temperature[i] = column >= 8 && column < 16 ? 350.0 : 350.0 + (column % 2 ? 30.0 : -30.0);
    }
    thermal::BedNetworkOptions o;
    o.density = rho;
    o.faces[0] = {thermal::FaceCondition::Kind::fixed_temperature, 400.0, 0.0};
    o.faces[1] = {thermal::FaceCondition::Kind::fixed_temperature, 300.0, 0.0};
    bn = thermal::build_bed_network(bed, o);
  }
};

thermal::SolverOptions implicit() {
  thermal::SolverOptions o;
  o.scheme = thermal::Scheme::implicit_euler;
  o.cg_tolerance = 1e-12;
  o.solve_temperature_error = 1e-9;
  return o;
}

}  // namespace

TEST(Lumping, a_lumped_lattice_bar_keeps_its_conductance) {
  Bar bar;
  const auto lumping = stages::lump_far_field(bar.bed, bar.bn, {4 * d, 1.0});
  ASSERT_EQ(lumping.groups, 2u);
  ASSERT_EQ(stages::lumped_particles(lumping), 72u);
  const auto props = thermal::constant_properties(k, c, steel);
  thermal::Solver full(bar.bn.network, props, bar.bed.particles.temperature, implicit());
  thermal::Solver lumped(bar.bn.network, props, bar.bed.particles.temperature, implicit());
  lumped.set_lumping(lumping);
  EXPECT_EQ(lumped.implicit_unknowns(), bar.bed.particles.size() - 72 + 2);
  // Steady state: steps of 100 diffusion times of the bar.
  const double t_diffusion = (nx * d) * (nx * d) * rho * c / k;
  for (int s = 0; s < 5; ++s) {
    full.step(100 * t_diffusion, {});
    lumped.step(100 * t_diffusion, {});
  }
  // The profile is linear (the baths half a cell outside the end particles: 100 K over 24 link lengths), and
  // every particle the lumping left alone holds the unlumped temperature. A lumped link weighted along the whole
  // centroid offset, lateral part included (the rule before the axes of differing cells), conducted 17 % less
  // across each face between a particle and a cell: 1-2 K off here.
  double worst = 0.0;
  for (std::size_t i = 0; i < bar.bed.particles.size(); ++i)
    if (lumping.group[i] < 0) worst = std::max(worst, std::abs(full.temperature()[i] - lumped.temperature()[i]));
  std::printf("lumped bar: largest steady difference outside the cells %.2e K\n", worst);
  EXPECT_LT(worst, 1e-3);
  // The profile itself: columns 3 and 20 are 17 link lengths apart.
  const auto at = [&](int column) { return full.temperature()[static_cast<std::size_t>(column)]; };
  EXPECT_NEAR(at(3) - at(20), 100.0 * 17.0 / 24.0, 0.05);
}

TEST(Lumping, the_ledger_closes_and_a_group_holds_one_temperature) {
  Bar bar;
  for (auto& T : bar.bed.particles.temperature) T += 100.0;  // 450 K on average between 400 and 300 K: it loses heat
  const auto lumping = stages::lump_far_field(bar.bed, bar.bn, {4 * d, 1.0});
  const auto props = thermal::constant_properties(k, c, steel);
  thermal::Solver solver(bar.bn.network, props, bar.bed.particles.temperature, implicit());
  solver.set_lumping(lumping);
  const double t_diffusion = (nx * d) * (nx * d) * rho * c / k;
  for (int s = 0; s < 20; ++s) solver.step(0.01 * t_diffusion, {});
  // Energy: what left through the baths is what the bed lost (the lumping shares a group's change per kg).
  const double stored = solver.stored_energy(), lost = solver.boundary_loss();
  EXPECT_NEAR(stored + lost, 0.0, 1e-12 * std::abs(lost));
  EXPECT_GT(std::abs(lost), 0.0);
  for (std::size_t g = 0; g < lumping.groups; ++g) {
    double lo = 1e300, hi = -1e300;
    for (std::size_t i = 0; i < bar.bed.particles.size(); ++i)
      if (lumping.group[i] == static_cast<std::int32_t>(g)) {
        lo = std::min(lo, solver.temperature()[i]);
        hi = std::max(hi, solver.temperature()[i]);
      }
    EXPECT_LT(hi - lo, 1e-9) << g;
  }
  // Lumped, the middle moved: it is not frozen.
  double moved = 0.0;
  for (std::size_t i = 0; i < bar.bed.particles.size(); ++i)
    if (lumping.group[i] >= 0) moved = std::max(moved, std::abs(solver.temperature()[i] - 450.0));
  EXPECT_GT(moved, 1.0);
}

TEST(Lumping, nothing_next_to_the_part_is_lumped) {
  Bar bar;
  for (std::size_t i = 0; i < bar.bed.particles.size(); ++i) bar.bed.particles.temperature[i] = 350.0;
  // One consolidated particle in column 9 (cell 2): cells 1-3 hold no group, cells 0, 4 and 5 do.
  std::size_t part = 0;
  while (std::floor(bar.bed.particles.position[part].x() / d) != 9) ++part;
  bar.bed.particles.state[part] = State::consolidated;
  const auto lumping = stages::lump_far_field(bar.bed, bar.bn, {4 * d, 1.0});
  EXPECT_EQ(lumping.groups, 3u);
  for (std::size_t i = 0; i < bar.bed.particles.size(); ++i) {
    const int cell = static_cast<int>(std::floor(bar.bed.particles.position[i].x() / (4 * d)));
    EXPECT_EQ(lumping.group[i] >= 0, cell == 0 || cell >= 4) << i;
  }
  // Off: no groups; a lumping that does not fit the network is refused.
  EXPECT_TRUE(stages::lump_far_field(bar.bed, bar.bn, {0.0, 1.0}).group.empty());
  const auto props = thermal::constant_properties(k, c, steel);
  thermal::Solver solver(bar.bn.network, props, bar.bed.particles.temperature, implicit());
  thermal::Lumping wrong = lumping;
  wrong.link_weight.pop_back();
  EXPECT_THROW(solver.set_lumping(wrong), Error);
}
