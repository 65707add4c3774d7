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
  // E (mean of x, y, z), ν (mean) and E_z / E_xy of the sample with a unit spring factor, volumetric ratio
  // `ratio` and fabric factor `b` (E scales with the spring factor).
  struct Measured {
    double E = 0.0, nu = 0.0, anisotropy = 0.0;
    std::array<double, 3> E_axis{};
  };
  auto measure = [&](double ratio, double b) {
    ModelParameters q = mp;
    q.spring_factor = 1.0;
    q.volumetric_ratio = ratio;
    q.fabric_factor = b;
    set_parameters(s.body, q);
    Measured r;
    for (int axis = 0; axis < 3; ++axis) {
      const auto a = tensile_test(s, axis, e0, grip, elastic);
      r.E_axis[axis] = a.youngs_modulus;
      r.E += a.youngs_modulus / 3.0;
      r.nu += a.poisson_ratio / 3.0;
    }
    r.anisotropy = 2.0 * r.E_axis[2] / (r.E_axis[0] + r.E_axis[1]);
    c.tests += 3;
    return r;
  };
  // The fabric factor at a given volumetric ratio: secant steps on E_z / E_xy = 1 (to 0.3 %), from b = 0.
  double b = 0.0;
  auto isotropic = [&](double ratio, Measured m) {
    double b0 = b, g0 = m.anisotropy - 1.0, b1 = b - g0;  // E_z / E_xy − 1 ≈ g0 + b (affine estimate)
    for (int it = 0; it < 8 && std::abs(g0) > 0.003; ++it) {
      b1 = std::clamp(b1, -0.8, 1.5);
      m = measure(ratio, b1);
      const double g1 = m.anisotropy - 1.0;
      const double next = g1 != g0 ? b1 - g1 * (b1 - b0) / (g1 - g0) : b1;
      b0 = b1;
      g0 = g1;
      b1 = next;
    }
    if (std::abs(g0) > 0.01) throw Error("calibration: the fabric correction does not make the packing isotropic");
    b = b0;
    return m;
  };
  // ν rises with the volumetric ratio; bracket it, then bisect (secant steps) to 0.002, each with its own fabric
  // factor (the isotropic volumetric term dilutes the springs' anisotropy).
  auto at = [&](double ratio) { return isotropic(ratio, measure(ratio, b)); };
  const Measured m0 = at(0.0);
  c.poisson_floor = m0.nu;
  double ratio = 0.0;
  Measured m = m0;
  if (t.poisson_ratio <= m0.nu) {
    c.poisson_reached = t.poisson_ratio >= m0.nu - 0.03;
  } else {
    double lo = 0.0, hi = 0.5;
    Measured mlo = m0, mhi = at(hi);
    while (mhi.nu < t.poisson_ratio && hi < 64.0) {
      lo = hi;
      mlo = mhi;
      hi *= 2.0;
      mhi = at(hi);
    }
    if (mhi.nu < t.poisson_ratio) throw Error("calibration: the packing cannot reach ν = " + std::to_string(t.poisson_ratio));
    for (int it = 0; it < 12; ++it) {
      const double w = (t.poisson_ratio - mlo.nu) / (mhi.nu - mlo.nu);
      ratio = lo + std::clamp(w, 0.1, 0.9) * (hi - lo);
      m = at(ratio);
      if (std::abs(m.nu - t.poisson_ratio) < 0.002) break;
      if (m.nu < t.poisson_ratio) {
        lo = ratio;
        mlo = m;
      } else {
        hi = ratio;
        mhi = m;
      }
    }
  }
  // E is linear in the stiffness scale at a fixed ratio of the two terms.
  mp.spring_factor = t.youngs_modulus / m.E;
  mp.volumetric_ratio = ratio * mp.spring_factor;
  mp.fabric_factor = b;
  set_parameters(s.body, mp);
  {
    const auto check = measure(ratio, b);
    c.youngs_modulus = check.E * mp.spring_factor;
    for (int a = 0; a < 3; ++a) c.youngs_modulus_axis[a] = check.E_axis[a] * mp.spring_factor;
    c.poisson_ratio = check.nu;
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
