// Virtual tensile tests and the calibration of the bonded-particle model (see calibration.hpp).
#include "mechanics/calibration.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace lpbf::mechanics {
namespace {

// Slope of u[a] against x[b] over the selected particles (least squares).
double slope(const std::vector<Vec3>& x, const std::vector<Vec3>& u, const std::vector<std::uint8_t>& use, int a,
             int b) {
  double sx = 0, su = 0, sxx = 0, sxu = 0, m = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!use[i]) continue;
    sx += x[i][b];
    su += u[i][a];
    sxx += x[i][b] * x[i][b];
    sxu += x[i][b] * u[i][a];
    m += 1;
  }
  const double den = m * sxx - sx * sx;
  return den > 0 ? (m * sxu - sx * su) / den : 0.0;
}

}  // namespace

TensileResult tensile_test(const Sample& s, int axis, double strain, double grip, const SolveOptions& o, int steps,
                           std::vector<std::array<double, 2>>* history, double temperature) {
  const std::size_t n = s.position.size();
  const double L = s.hi[axis] - s.lo[axis];
  const int l1 = (axis + 1) % 3, l2 = (axis + 2) % 3;
  Load load;
  load.thermal_strain.assign(n, 0.0);
  load.temperature.assign(n, temperature);
  load.fixed.assign(n, {0, 0, 0});
  load.prescribed.assign(n, Vec3::Zero());
  std::vector<std::uint8_t> low(n, 0), high(n, 0), gauge(n, 0);
  std::size_t anchor = n, anchor2 = n;
  const Vec3 mid = 0.5 * (s.lo + s.hi);
  for (std::size_t i = 0; i < n; ++i) {
    const double xa = s.position[i][axis];
    low[i] = xa < s.lo[axis] + grip;
    high[i] = xa > s.hi[axis] - grip;
    gauge[i] = !low[i] && !high[i] && xa > s.lo[axis] + 2 * grip && xa < s.hi[axis] - 2 * grip;
    if (low[i]) {
      load.fixed[i][axis] = 1;
      const double d = std::hypot(s.position[i][l1] - mid[l1], s.position[i][l2] - mid[l2]);
      if (anchor == n || d < std::hypot(s.position[anchor][l1] - mid[l1], s.position[anchor][l2] - mid[l2])) anchor = i;
    }
  }
  if (anchor == n) throw Error("tensile test: no particle in the grip");
  for (std::size_t i = 0; i < n; ++i)  // the low-grip particle farthest from the anchor along l1
    if (low[i] && (anchor2 == n || std::abs(s.position[i][l1] - s.position[anchor][l1]) >
                                       std::abs(s.position[anchor2][l1] - s.position[anchor][l1])))
      anchor2 = i;
  load.fixed[anchor][l1] = load.fixed[anchor][l2] = 1;
  load.fixed[anchor2][l2] = 1;
  for (std::size_t i = 0; i < n; ++i)
    if (high[i]) load.fixed[i][axis] = 1;
  State st;
  st.reset(s.body);
  TensileResult r;
  std::vector<Vec3> F;
  const double area = (s.hi[l1] - s.lo[l1]) * (s.hi[l2] - s.lo[l2]);
  solve_increments(
      Equilibrium(s.body, load.fixed), st, load, o, steps,
      [&](int k, Load& l) {
        for (std::size_t i = 0; i < n; ++i)
          if (high[i]) l.prescribed[i][axis] = strain * k / steps * L;
      },
      [&](int, const SolveReport& rep) {
        r.report = rep;
        if (!rep.converged) throw Error("tensile test: equilibrium not reached");
        internal_forces(s.body, st, load, o, F);
        double force = 0.0;
        for (std::size_t i = 0; i < n; ++i)
          if (high[i]) force -= F[i][axis];
        r.stress = force / area;
        r.strain = slope(s.position, st.u, gauge, axis, axis);
        const double lat = 0.5 * (slope(s.position, st.u, gauge, l1, l1) + slope(s.position, st.u, gauge, l2, l2));
        r.youngs_modulus = r.stress / r.strain;
        r.poisson_ratio = -lat / r.strain;
        if (history) history->push_back({r.strain, r.stress});
      });
  return r;
}

Calibration calibrate(Sample& s, const CalibrationTargets& t, double grip,
                      const std::function<double(double)>& yield_stress, double T) {
  Calibration c;
  c.particles = s.position.size();
  c.springs = s.body.springs.size();
  ModelParameters mp;
  mp.youngs_modulus = t.youngs_modulus;
  const SolveOptions elastic;
  const double e0 = 1e-4;
  // E and ν of the sample with a unit spring factor and volumetric ratio `ratio` (E scales with the factor).
  auto measure = [&](double ratio) {
    ModelParameters q = mp;
    q.spring_factor = 1.0;
    q.volumetric_ratio = ratio;
    set_parameters(s.body, q);
    // Along x, y and z: the deposited packing is anisotropic (z, the direction of gravity, is stiffer).
    const auto a = tensile_test(s, 0, e0, grip, elastic);
    const auto b = tensile_test(s, 1, e0, grip, elastic);
    const auto z = tensile_test(s, 2, e0, grip, elastic);
    c.tests += 3;
    return std::array<double, 2>{(a.youngs_modulus + b.youngs_modulus + z.youngs_modulus) / 3.0,
                                 (a.poisson_ratio + b.poisson_ratio + z.poisson_ratio) / 3.0};
  };
  // ν rises with the volumetric ratio; bracket it, then bisect (secant steps) to 0.002.
  auto m0 = measure(0.0);
  c.poisson_floor = m0[1];
  double ratio = 0.0;
  std::array<double, 2> m = m0;
  if (t.poisson_ratio <= m0[1]) {
    c.poisson_reached = t.poisson_ratio >= m0[1] - 0.03;
  } else {
    double lo = 0.0, hi = 0.5;
    std::array<double, 2> mlo = m0, mhi = measure(hi);
    while (mhi[1] < t.poisson_ratio && hi < 64.0) {
      lo = hi;
      mlo = mhi;
      hi *= 2.0;
      mhi = measure(hi);
    }
    if (mhi[1] < t.poisson_ratio) throw Error("calibration: the packing cannot reach ν = " + std::to_string(t.poisson_ratio));
    for (int it = 0; it < 12; ++it) {
      const double w = (t.poisson_ratio - mlo[1]) / (mhi[1] - mlo[1]);
      ratio = lo + std::clamp(w, 0.1, 0.9) * (hi - lo);
      m = measure(ratio);
      if (std::abs(m[1] - t.poisson_ratio) < 0.002) break;
      if (m[1] < t.poisson_ratio) {
        lo = ratio;
        mlo = m;
      } else {
        hi = ratio;
        mhi = m;
      }
    }
  }
  // E is linear in the stiffness scale at a fixed ratio of the two terms.
  mp.spring_factor = t.youngs_modulus / m[0];
  mp.volumetric_ratio = ratio * mp.spring_factor;
  set_parameters(s.body, mp);
  {
    const auto check = measure(ratio);
    c.youngs_modulus = check[0] * mp.spring_factor;
    c.poisson_ratio = check[1];
    set_parameters(s.body, mp);
  }
  // Yield: the plateau is homogeneous of degree one in the yield elongations, so one test fixes the factor.
  if (t.yield_stress > 0.0 && yield_stress) {
    SolveOptions plastic;
    plastic.yield_stress = yield_stress;
    plastic.tolerance = 1e-6;
    mp.yield_factor = 1.0;
    set_parameters(s.body, mp);
    const double ey = yield_stress(T) / t.youngs_modulus;
    std::vector<std::array<double, 2>> hist;
    tensile_test(s, 0, t.plateau_strain * ey, grip, plastic, 10, &hist, T);
    ++c.tests;
    mp.yield_factor = t.yield_stress / hist.back()[1];
    set_parameters(s.body, mp);
    c.plateau_stress = hist.back()[1] * mp.yield_factor;
    const double q = hist[hist.size() * 3 / 4 - 1][1];
    c.plateau_slope = (hist.back()[1] - q) / hist.back()[1];
  }
  c.parameters = mp;
  return c;
}

}  // namespace lpbf::mechanics
