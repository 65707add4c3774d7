// Hertz–Mindlin contact between two elastic spheres with viscous damping from the coefficient of restitution,
// Coulomb friction and a constant-torque rolling resistance — the "hertz / tangential history" granular model
// of LIGGGHTS (docs: gran_model_hertz.html) and LAMMPS (pair granular, hertz/material + mindlin).
//
// Sources:
//  - Normal: Hertz, F_n = k_n δ + γ_n v_n with k_n = 4/3 E* √(R* δ); damping after Tsuji, Tanaka & Ishida 1992
//    (Powder Technol. 71:239) in the form of Di Renzo & Di Maio 2004 (Chem. Eng. Sci. 59:525) as LIGGGHTS writes
//    it: S_n = 2 E* √(R* δ), γ_n = −2 √(5/6) β √(S_n m*), β = ln e / √(ln² e + π²).
//  - Tangential: Mindlin no-slip, S_t = 8 G* √(R* δ), incremental spring k_t = S_t on the accumulated tangential
//    displacement (kept in the current tangent plane), γ_t = −2 √(5/6) β √(S_t m*); Coulomb limit
//    |F_t| ≤ μ F_n (the spring is rescaled on sliding, as in LIGGGHTS).
//  - Rolling: constant directional torque (CDT, "rolling_friction cdt" in LIGGGHTS; Ai et al. 2011, Powder
//    Technol. 206:269, model A): M_r = −μ_r R* F_n ω_rel/|ω_rel|.
//  - Time step: Rayleigh time Δt_R = π R √(ρ/G) / (0.1631 ν + 0.8766) (Li, Xu & Thornton 2005, Powder Technol.
//    160:219), G = E / (2(1+ν)); explicit integration is stable at 0.1–0.3 Δt_R.
// Effective values for two spheres of one material: 1/E* = 2(1−ν²)/E, 1/G* = 4(2−ν)(1+ν)/E, R* = R_i R_j/(R_i+R_j),
// m* = m_i m_j/(m_i+m_j); a plane wall is a sphere of infinite radius and mass.
//
// Powder DEM softens E by orders of magnitude (316L: 193 GPa) to afford the step; the default here is the
// LIGGGHTS comparison scene's 5e7 Pa. Softening changes the overlaps (δ/d ~ 1e-5 under gravity at 5e7 Pa for a
// few layers), not the packing of a sedimented bed at these loads.
#pragma once
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/triple.hpp"  // LPBF_INLINE

namespace lpbf::physics {

struct ContactParameters {
  double youngs_modulus = 5e7;   // Pa, softened (see above)
  double poisson_ratio = 0.3;
  double restitution = 0.5;
  double friction = 0.5;         // Coulomb, sliding
  double rolling_friction = 0.0; // μ_r of the CDT model (0: none, as in the LIGGGHTS scene)
};

double effective_modulus(double youngs_modulus, double poisson_ratio);        // E* for one material
double effective_shear_modulus(double youngs_modulus, double poisson_ratio);  // G* for one material
double damping_beta(double restitution);                                      // β (≤ 0)
double rayleigh_time(double radius, double density, double youngs_modulus, double poisson_ratio);

// Stiffness and damping of one contact at overlap δ: a = √(R* δ), k_n = 4/3 E* a, γ_n = −2√(5/6) β √(2 E* a m*),
// k_t = 8 G* a, γ_t = −2√(5/6) β √(8 G* a m*). The one implementation of the law: the DEM inner loop calls it.
template <class T = double>
struct ContactStiffnessT {
  T kn, gamma_n, kt, gamma_t;
};
using ContactStiffness = ContactStiffnessT<double>;

class HertzMindlin {
 public:
  explicit HertzMindlin(const ContactParameters& p)
      : e_star_(effective_modulus(p.youngs_modulus, p.poisson_ratio)),
        g_star_(effective_shear_modulus(p.youngs_modulus, p.poisson_ratio)),
        cn_(-2.0 * std::sqrt(5.0 / 6.0) * damping_beta(p.restitution) * std::sqrt(2.0 * e_star_)),
        ct_(-2.0 * std::sqrt(5.0 / 6.0) * damping_beta(p.restitution) * std::sqrt(8.0 * g_star_)),
        friction_(p.friction),
        rolling_(p.rolling_friction) {}

  double e_star() const { return e_star_; }
  double g_star() const { return g_star_; }
  double friction() const { return friction_; }
  double rolling_friction() const { return rolling_; }

  // T = float is enough for the DEM's forces (all magnitudes well inside its range); tests use double.
  template <class T = double>
  LPBF_INLINE ContactStiffnessT<T> stiffness(T overlap, T r_eff, T m_eff) const {
    const T a = std::sqrt(r_eff * overlap), am = std::sqrt(a * m_eff);
    return {T(4.0 / 3.0 * e_star_) * a, T(cn_) * am, T(8.0 * g_star_) * a, T(ct_) * am};
  }
  // Normal force (positive: repulsive) for overlap δ > 0 and overlap rate δ̇ (> 0: approaching). Not clipped at
  // zero (as LIGGGHTS), so the rebound velocity is the target e exactly.
  template <class T>
  LPBF_INLINE static T normal_force(const ContactStiffnessT<T>& k, T overlap, T overlap_rate) {
    return k.kn * overlap + k.gamma_n * overlap_rate;
  }
  // The tangential spring ξ carried into the current tangent plane (normal n, unit), keeping its length, as
  // LIGGGHTS does each step before adding v_t Δt.
  template <class V, class T = typename V::Scalar>
  LPBF_INLINE static void project_spring(V& spring, const V& n) {
    const T before = spring.squaredNorm();
    spring -= spring.dot(n) * n;
    const T after = spring.squaredNorm();
    const T scale = std::sqrt(before / std::max(after, std::numeric_limits<T>::min()));
    spring *= after > T(0) ? scale : T(1);
  }
  // Tangential force F_t = −k_t ξ − γ_t v_t for the spring ξ (accumulated tangential displacement, already in the
  // tangent plane), capped at μ max(F_n, 0); on sliding ξ is reset so the spring matches the capped force.
  // Branch-free (both outcomes computed, one selected), so a loop over contacts runs in SIMD lanes.
  template <class V, class T>
  LPBF_INLINE V tangential_force(V& spring, const V& v_t, const ContactStiffnessT<T>& k, T normal_force) const {
    const V trial = -k.kt * spring - k.gamma_t * v_t;
    const T cap = T(friction_) * std::max(normal_force, T(0));
    const T f2 = trial.squaredNorm();
    const bool slides = f2 > cap * cap;
    const T scale = cap / std::sqrt(std::max(f2, std::numeric_limits<T>::min()));
    const V f = (slides ? scale : T(1)) * trial;
    const T inv_kt = T(1) / std::max(k.kt, std::numeric_limits<T>::min());
    const V reset = -(f + k.gamma_t * v_t) * inv_kt;  // k_t > 0 for any overlap δ > 0
    for (int c = 0; c < 3; ++c) spring[c] = slides ? reset[c] : spring[c];
    return f;
  }
  // CDT rolling-resistance torque on i for the relative angular velocity ω_i − ω_j (zero when it is zero).
  template <class V, class T>
  LPBF_INLINE V rolling_torque(const V& omega_rel, T normal_force, T r_eff) const {
    const T w = std::max(omega_rel.norm(), std::numeric_limits<T>::min());
    return V(T(-rolling_) * r_eff * std::max(normal_force, T(0)) / w * omega_rel);
  }

 private:
  double e_star_, g_star_, cn_, ct_, friction_, rolling_;
};

}  // namespace lpbf::physics
