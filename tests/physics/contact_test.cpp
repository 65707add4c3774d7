// Hertz–Mindlin contact law against closed forms: Hertz force, restitution of a head-on collision, the Coulomb
// cone, the CDT rolling torque, the Rayleigh time.
#include "physics/contact_hertz_mindlin.hpp"
#include "core/triple.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

using namespace lpbf::physics;

namespace {
constexpr double E = 5e7, nu = 0.3, R = 15e-6, rho = 7950.0;
const double mass = rho * 4.0 / 3.0 * std::numbers::pi * R * R * R;

// Head-on collision of two equal spheres (relative coordinate), velocity Verlet with a small step; returns the
// rebound ratio −v_out / v_in.
double restitution_of_collision(double e, double v_in) {
  ContactParameters p;
  p.restitution = e;
  const HertzMindlin law(p);
  const double r_eff = R / 2, m_eff = mass / 2;
  const double dt = 2e-3 * rayleigh_time(R, rho, E, nu);
  double delta = 0.0, v = v_in;  // v = d(delta)/dt
  double f = 0.0;
  for (int step = 0; step < 10'000'000; ++step) {
    v -= 0.5 * dt * f / m_eff;
    delta += dt * v;
    f = delta > 0 ? HertzMindlin::normal_force(law.stiffness(delta, r_eff, m_eff), delta, v) : 0.0;
    v -= 0.5 * dt * f / m_eff;
    if (delta <= 0.0 && v < 0.0) return -v / v_in;
  }
  return -1.0;
}
}  // namespace

TEST(HertzMindlin, effective_moduli_for_one_material) {
  EXPECT_DOUBLE_EQ(effective_modulus(E, nu), E / (2 * (1 - nu * nu)));
  EXPECT_DOUBLE_EQ(effective_shear_modulus(E, nu), E / (4 * (2 - nu) * (1 + nu)));
}

TEST(HertzMindlin, elastic_normal_force_is_hertz_four_thirds_E_sqrt_R_delta_to_three_halves) {
  const HertzMindlin law{ContactParameters{}};
  const double e_star = effective_modulus(E, nu), r_eff = R / 2;
  for (double delta : {1e-10, 1e-9, 1e-8}) {
    const double exact = 4.0 / 3.0 * e_star * std::sqrt(r_eff) * std::pow(delta, 1.5);
    EXPECT_NEAR(HertzMindlin::normal_force(law.stiffness(delta, r_eff, mass / 2), delta, 0.0), exact, 1e-12 * exact);
  }
  // Damping: γ_n = −2√(5/6) β √(2 E* a m*), a = √(R* δ).
  const double delta = 1e-9, a = std::sqrt(r_eff * delta);
  const auto k = law.stiffness(delta, r_eff, mass / 2);
  EXPECT_NEAR(k.gamma_n, -2 * std::sqrt(5.0 / 6.0) * damping_beta(0.5) * std::sqrt(2 * e_star * a * mass / 2),
              1e-12 * k.gamma_n);
  EXPECT_NEAR(k.kt, 8 * effective_shear_modulus(E, nu) * a, 1e-12 * k.kt);
}

TEST(HertzMindlin, damping_coefficient_beta_matches_its_closed_form) {
  EXPECT_NEAR(damping_beta(0.5), std::log(0.5) / std::sqrt(std::log(0.5) * std::log(0.5) + M_PI * M_PI), 1e-15);
  EXPECT_EQ(damping_beta(1.0), 0.0);
  EXPECT_LT(damping_beta(0.1), damping_beta(0.9));
}

TEST(HertzMindlin, head_on_collision_rebounds_with_the_target_restitution) {
  for (double e : {0.3, 0.5, 0.9})
    for (double v : {0.02, 0.2, 1.0}) EXPECT_NEAR(restitution_of_collision(e, v), e, 2e-3) << "e " << e << " v " << v;
  EXPECT_NEAR(restitution_of_collision(1.0, 0.2), 1.0, 1e-3);
}

TEST(HertzMindlin, tangential_force_stays_on_the_coulomb_cone_when_sliding) {
  ContactParameters p;
  p.friction = 0.5;
  p.rolling_friction = 0.1;
  const HertzMindlin law(p);
  const double delta = 1e-8;
  const auto k = law.stiffness(delta, R / 2, mass / 2);
  const double fn = HertzMindlin::normal_force(k, delta, 0.0);
  // Small spring: elastic, F_t = −k_t ξ with k_t = 8 G* √(R* δ), spring unchanged.
  Eigen::Vector3d spring(1e-12, 0, 0);
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  auto f = law.tangential_force(spring, zero, k, fn);
  EXPECT_NEAR(f.x(), -8.0 * effective_shear_modulus(E, nu) * std::sqrt(R / 2 * delta) * 1e-12, 1e-22);
  EXPECT_EQ(spring.x(), 1e-12);
  // Large spring: the force sits on the cone |F_t| = μ F_n, opposite to the spring, which is rescaled to match.
  spring = Eigen::Vector3d(1e-6, 1e-6, 0);
  f = law.tangential_force(spring, zero, k, fn);
  EXPECT_NEAR(f.norm(), 0.5 * fn, 1e-12 * fn);
  EXPECT_NEAR(f.normalized().dot(Eigen::Vector3d(-1, -1, 0).normalized()), 1.0, 1e-12);
  EXPECT_NEAR(spring.norm() * k.kt, 0.5 * fn, 1e-9 * fn);
  // Sliding with velocity: total force still on the cone.
  spring = Eigen::Vector3d(1e-6, 0, 0);
  f = law.tangential_force(spring, Eigen::Vector3d(0, 0.1, 0), k, fn);
  EXPECT_NEAR(f.norm(), 0.5 * fn, 1e-12 * fn);
}

TEST(HertzMindlin, rolling_torque_is_mu_r_R_Fn_against_the_relative_spin) {
  ContactParameters p;
  p.rolling_friction = 0.1;
  const HertzMindlin law(p);
  const Eigen::Vector3d w(0, 3, 4);
  const auto t = law.rolling_torque(w, 2e-9, 7.5e-6);
  EXPECT_NEAR(t.norm(), 0.1 * 7.5e-6 * 2e-9, 1e-28);
  EXPECT_NEAR(t.normalized().dot(-w.normalized()), 1.0, 1e-12);
  EXPECT_EQ(law.rolling_torque(Eigen::Vector3d(Eigen::Vector3d::Zero()), 2e-9, 7.5e-6).norm(), 0.0);
}

TEST(HertzMindlin, rayleigh_time_closed_form) {
  const double G = E / (2 * (1 + nu));
  EXPECT_NEAR(rayleigh_time(8e-6, rho, E, nu), M_PI * 8e-6 * std::sqrt(rho / G) / (0.1631 * nu + 0.8766), 1e-20);
  // The LIGGGHTS scene's 1e-7 s step is below 0.3 Rayleigh times of its smallest (8 um) sphere.
  EXPECT_LT(1e-7, 0.3 * rayleigh_time(8e-6, rho, E, nu));
}

TEST(HertzMindlin, projected_spring_lies_in_the_tangent_plane_with_its_length) {
  // LIGGGHTS' history rotation: ξ ← (ξ − (ξ·n) n) |ξ| / |ξ − (ξ·n) n|, in double (Eigen) and in float lanes (Triple).
  const Eigen::Vector3d n = Eigen::Vector3d(0.1, -0.2, 1.0).normalized();
  Eigen::Vector3d s(2e-9, 1e-9, 5e-10);
  const double length = s.norm();
  HertzMindlin::project_spring(s, n);
  EXPECT_NEAR(s.dot(n), 0.0, 1e-24);
  EXPECT_NEAR(s.norm(), length, 1e-15 * length);
  lpbf::Triple<float> sf(2e-9f, 1e-9f, 5e-10f);
  HertzMindlin::project_spring(sf, lpbf::Triple<float>(float(n.x()), float(n.y()), float(n.z())));
  EXPECT_NEAR(sf.x(), s.x(), 1e-6 * length);
  EXPECT_NEAR(sf.y(), s.y(), 1e-6 * length);
  EXPECT_NEAR(sf.z(), s.z(), 1e-6 * length);
  // A zero spring stays zero (no 0/0).
  Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  HertzMindlin::project_spring(zero, n);
  EXPECT_EQ(zero.norm(), 0.0);
}
