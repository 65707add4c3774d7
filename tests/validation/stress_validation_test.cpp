// The stress stage against closed forms and CalculiX (docs/validation/stress.md), on bonded blocks of lpbf's own
// geometric packing. The model is calibrated once on one block (seed 1); every comparison runs on other blocks
// (seeds 2, 3), so E, ν, the isotropy and the plateau are predictions of the calibrated model on a new packing,
// and the clamped, free and bilayer bars, and the CalculiX block, test the model's thermal load and virial stress.
// With LPBF_STRESS_REPORT=<file.json> set, the metrics are also written there (make stress-validation).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>

#include "mechanics/body.hpp"
#include "mechanics/calibration.hpp"
#include "physics/material.hpp"
#include "stages/stress.hpp"

using namespace lpbf;

namespace {

const physics::SizeDistribution& psd() {
  static const auto p = physics::SizeDistribution::log_normal(20e-6, 25e-6, 30e-6, physics::SizeBasis::number);
  return p;
}
double d50() { return psd().quantile(0.5, physics::SizeBasis::number); }
const physics::Material& steel() {
  static const auto m = physics::find_material("316L");
  return m;
}

// The metrics, merged into the report file after each test.
void record(const std::string& key, const nlohmann::json& value) {
  static std::mutex mu;
  std::lock_guard lock(mu);
  const char* path = std::getenv("LPBF_STRESS_REPORT");
  if (!path || !*path) return;
  nlohmann::json j = nlohmann::json::object();
  if (std::ifstream in(path); in) {
    try {
      in >> j;
    } catch (...) {
      j = nlohmann::json::object();
    }
  }
  j[key] = value;
  std::ofstream(path) << j.dump(1) << "\n";
}

const mechanics::Calibration& calibration() {
  static const mechanics::Calibration c = [] {
    const auto block = stages::bonded_block(psd(), d50() * Vec3(16, 12, 12), 1);
    mechanics::ModelParameters mp;
    mp.youngs_modulus = steel().youngs_modulus;
    auto sample = stages::block_sample(block, mp);
    mechanics::CalibrationTargets t;
    t.youngs_modulus = steel().youngs_modulus;
    t.poisson_ratio = steel().poisson_ratio;
    t.yield_stress = steel().yield_stress(293.0);
    return mechanics::calibrate(sample, t, 1.5 * d50(), [](double T) { return steel().yield_stress(T); }, 293.0);
  }();
  return c;
}

mechanics::Sample sample(const Vec3& size, std::uint64_t seed, stages::BondedBlock* out = nullptr) {
  const auto block = stages::bonded_block(psd(), size, seed);
  if (out) *out = block;
  auto mp = calibration().parameters;
  return stages::block_sample(block, mp);
}

mechanics::Load load_for(const mechanics::Sample& s, double eps) {
  mechanics::Load l;
  const std::size_t n = s.position.size();
  l.thermal_strain.assign(n, eps);
  l.temperature.assign(n, 293.0);
  l.fixed.assign(n, {0, 0, 0});
  return l;
}

// Volume-weighted mean stress of the particles selected.
template <class Pred>
std::array<double, 6> mean_stress(const mechanics::Sample& s, const mechanics::ParticleStress& ps, Pred use) {
  std::array<double, 6> m{};
  double w = 0.0;
  for (std::size_t i = 0; i < s.position.size(); ++i) {
    if (!use(s.position[i])) continue;
    for (int c = 0; c < 6; ++c) m[c] += s.body.volume[i] * ps.stress[i][c];
    w += s.body.volume[i];
  }
  for (auto& c : m) c /= w;
  return m;
}

const double dT = -100.0;  // K, uniform cooling
double thermal_stress() { return steel().youngs_modulus * steel().thermal_expansion * std::abs(dT); }

}  // namespace

TEST(StressValidation, TensileModulusAndPoissonRatioOnANewPacking) {
  const auto& c = calibration();
  auto s = sample(d50() * Vec3(16, 12, 12), 2);
  const auto a = mechanics::tensile_test(s, 0, 1e-4, 1.5 * d50(), {});
  const auto b = mechanics::tensile_test(s, 1, 1e-4, 1.5 * d50(), {});
  const auto z = mechanics::tensile_test(s, 2, 1e-4, 1.5 * d50(), {});
  const double E = (a.youngs_modulus + b.youngs_modulus + z.youngs_modulus) / 3.0;
  const double nu = (a.poisson_ratio + b.poisson_ratio + z.poisson_ratio) / 3.0;
  const double ratio = E / steel().youngs_modulus, err = nu - steel().poisson_ratio;
  // The fabric correction's prediction: the new packing is isotropic too (uncorrected: E_z / E_xy = 1.18).
  const double anisotropy = 2.0 * z.youngs_modulus / (a.youngs_modulus + b.youngs_modulus);
  record("tensile_E_ratio", ratio);
  record("tensile_nu_error", err);
  record("tensile_anisotropy", anisotropy);
  record("tensile", {{"E_x_Pa", a.youngs_modulus}, {"E_y_Pa", b.youngs_modulus}, {"E_z_Pa", z.youngs_modulus},
                     {"nu_x", a.poisson_ratio}, {"nu_y", b.poisson_ratio}, {"nu_z", z.poisson_ratio},
                     {"calibration", nlohmann::json::parse(stages::calibration_json(c))}});
  EXPECT_NEAR(ratio, 1.0, 0.03);
  EXPECT_NEAR(err, 0.0, 0.03);
  EXPECT_NEAR(anisotropy, 1.0, 0.05);
  EXPECT_TRUE(c.poisson_reached);
}

TEST(StressValidation, BarClampedAtBothEndsCarriesEAlphaDeltaT) {
  // Long enough (10:1) that the clamped ends' lateral restraint (+3 % at the middle of a 10:1 bar in CalculiX,
  // docs/validation/stress_calculix.md) fades: the middle fifth is read.
  auto s = sample(d50() * Vec3(80, 8, 8), 3);
  auto l = load_for(s, steel().thermal_expansion * dT);
  const double L = s.hi.x();
  for (std::size_t i = 0; i < s.position.size(); ++i)
    if (s.position[i].x() < d50() || s.position[i].x() > L - d50()) l.fixed[i] = {1, 1, 1};
  mechanics::State st;
  st.reset(s.body);
  const auto rep = mechanics::solve(s.body, st, l, {});
  ASSERT_TRUE(rep.converged);
  const auto ps = mechanics::particle_stress(s.body, st, l.thermal_strain);
  const auto m = mean_stress(s, ps, [&](const Vec3& x) { return std::abs(x.x() - 0.5 * L) < L / 10; });
  const double ratio = m[0] / thermal_stress();
  record("clamped_bar_sigma_ratio", ratio);
  record("clamped_bar", {{"sigma_xx_Pa", m[0]}, {"sigma_yy_Pa", m[1]}, {"sigma_zz_Pa", m[2]},
                         {"E_alpha_dT_Pa", thermal_stress()}, {"particles", s.position.size()},
                         {"relative_residual", rep.residual}});
  EXPECT_NEAR(ratio, 1.0, 0.05);
}

TEST(StressValidation, FreeBarContractsByAlphaDeltaTWithoutStress) {
  auto s = sample(d50() * Vec3(48, 8, 8), 3);
  const double eps = steel().thermal_expansion * dT;
  auto l = load_for(s, eps);
  mechanics::support_free_body(s.position, l);
  mechanics::State st;
  st.reset(s.body);
  const auto rep = mechanics::solve(s.body, st, l, {});
  ASSERT_TRUE(rep.converged);
  // Strain: slope of u_x against x (least squares over every particle).
  double sx = 0, su = 0, sxx = 0, sxu = 0;
  const double n = static_cast<double>(s.position.size());
  for (std::size_t i = 0; i < s.position.size(); ++i) {
    const double x = s.position[i].x(), u = st.u[i].x();
    sx += x;
    su += u;
    sxx += x * x;
    sxu += x * u;
  }
  const double strain = (n * sxu - sx * su) / (n * sxx - sx * sx);
  const auto ps = mechanics::particle_stress(s.body, st, l.thermal_strain);
  double vm = 0.0;
  for (double v : ps.von_mises) vm = std::max(vm, v);
  record("free_bar_strain_ratio", strain / eps);
  record("free_bar_max_stress_ratio", vm / thermal_stress());
  EXPECT_NEAR(strain / eps, 1.0, 0.01);
  EXPECT_LT(vm / thermal_stress(), 0.01);
}

TEST(StressValidation, BilayerBendsAsTimoshenko) {
  auto s = sample(d50() * Vec3(64, 12, 12), 4);
  const double h = s.hi.z(), de = 1e-3;  // mismatch strain: the upper half solidified 63 K hotter
  auto l = load_for(s, 0.0);
  for (std::size_t i = 0; i < s.position.size(); ++i) l.thermal_strain[i] = s.position[i].z() > 0.5 * h ? -de : 0.0;
  mechanics::support_free_body(s.position, l);
  mechanics::State st;
  st.reset(s.body);
  const auto rep = mechanics::solve(s.body, st, l, {});
  ASSERT_TRUE(rep.converged);
  // u_z = c0 + c1 x + c2 x² + c3 y + c4 y² + c5 z + c6 x y: the curvature along the strip is 2 c2.
  const std::size_t n = s.position.size();
  Eigen::MatrixXd A(n, 7);
  Eigen::VectorXd b(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& x = s.position[i];
    A.row(static_cast<Eigen::Index>(i)) << 1, x.x(), x.x() * x.x(), x.y(), x.y() * x.y(), x.z(), x.x() * x.y();
    b[static_cast<Eigen::Index>(i)] = st.u[i].z();
  }
  const Eigen::VectorXd c = A.colPivHouseholderQr().solve(b);
  const double kappa = std::abs(2.0 * c[2]), timoshenko = 3.0 * de / (2.0 * h);
  record("bilayer_curvature_ratio", kappa / timoshenko);
  record("bilayer", {{"curvature_per_m", kappa}, {"timoshenko_per_m", timoshenko}, {"thickness_m", h},
                     {"mismatch_strain", de}});
  EXPECT_NEAR(kappa / timoshenko, 1.0, 0.05);
}

TEST(StressValidation, TensilePlateauIsTheYieldStress) {
  auto s = sample(d50() * Vec3(16, 12, 12), 2);
  mechanics::SolveOptions o;
  o.yield_stress = [](double T) { return steel().yield_stress(T); };
  o.tolerance = 1e-6;
  const double sy = steel().yield_stress(293.0);
  std::vector<std::array<double, 2>> hist;
  mechanics::CalibrationTargets t;
  mechanics::tensile_test(s, 0, t.plateau_strain * sy / steel().youngs_modulus, 1.5 * d50(), o, 10, &hist);
  const double plateau = hist.back()[1];
  record("yield_plateau_ratio", plateau / sy);
  nlohmann::json curve = nlohmann::json::array();
  for (const auto& h : hist) curve.push_back({h[0], h[1]});
  record("yield_curve", curve);
  EXPECT_NEAR(plateau / sy, 1.0, 0.03);
}

TEST(StressValidation, ClampedBlockAgainstCalculiX) {
  const Vec3 size(0.6e-3, 0.6e-3, 0.3e-3);
  stages::BondedBlock block;
  auto s = sample(size, 5, &block);
  auto l = load_for(s, steel().thermal_expansion * dT);
  for (std::size_t i = 0; i < s.position.size(); ++i)
    if (s.position[i].z() < 0.5 * d50()) l.fixed[i] = {1, 1, 1};
  // The clamp holds particle centres, which lie above z = 0: the continuum's clamped face is the plane z_c at
  // which an affine field u ∝ (z − z_c) puts no net extra force on the springs from clamped to free particles,
  // Σ k (z_clamped − z_c) = 0 (docs/validation/stress.md). CalculiX is clamped there.
  double kz = 0.0, ksum = 0.0;
  for (const auto& sp : s.body.springs) {
    if (l.fixed[sp.i][0] == l.fixed[sp.j][0]) continue;
    kz += sp.stiffness * (l.fixed[sp.i][0] ? s.position[sp.i] : s.position[sp.j]).z();
    ksum += sp.stiffness;
  }
  const double clamp_z = kz / ksum;
  mechanics::State st;
  st.reset(s.body);
  ASSERT_TRUE(mechanics::solve(s.body, st, l, {}).converged);
  const auto ps = mechanics::particle_stress(s.body, st, l.thermal_strain);
  const Vec3 centre = 0.5 * size;
  const auto m = mean_stress(s, ps, [&](const Vec3& x) { return (x - centre).norm() < 60e-6; });
  const double vm = mechanics::von_mises(m);
  double uz = 0.0, w = 0.0;
  for (std::size_t i = 0; i < s.position.size(); ++i) {
    const Vec3& x = s.position[i];
    if (std::hypot(x.x() - centre.x(), x.y() - centre.y()) < 2 * d50() && x.z() > size.z() - d50()) {
      uz += st.u[i].z();
      w += 1;
    }
  }
  uz /= w;
  nlohmann::json mine = {{"centre_sphere_von_mises_Pa", vm},
                         {"centre_sphere_stress_Pa", m},
                         {"top_centre_uz_m", uz},
                         {"clamp_z_m", clamp_z},
                         {"particles", s.position.size()}};
  record("calculix_block_lpbf", mine);
  // The reference: pipelines/stress_calculix.py (CalculiX, C3D20R), when ccx is installed.
  const std::string out = testing::TempDir() + "/calculix.json";
  std::ostringstream cmd_text;
  cmd_text.precision(17);
  cmd_text << "/usr/bin/python3 " << LPBF_SOURCE_DIR << "/pipelines/stress_calculix.py --clamp-z " << clamp_z
           << " --output " << out << " > /dev/null 2>&1";
  const std::string cmd = cmd_text.str();
  if (std::system("command -v ccx > /dev/null 2>&1") != 0 || std::system(cmd.c_str()) != 0)
    GTEST_SKIP() << "CalculiX (ccx) not installed: bash scripts/install-deps.sh installs calculix-ccx";
  nlohmann::json ref;
  std::ifstream(out) >> ref;
  const double vm_ref = ref.at("centre_sphere_von_mises_Pa").get<double>();
  const double uz_ref = ref.at("top_centre_displacement_m")[2].get<double>();
  record("calculix_ratio", {{"centre_von_mises", vm / vm_ref}, {"top_centre_uz", uz / uz_ref}});
  record("calculix_reference", {{"centre_sphere_von_mises_Pa", vm_ref}, {"top_centre_uz_m", uz_ref}});
  EXPECT_NEAR(vm / vm_ref, 1.0, 0.10);
  EXPECT_NEAR(uz / uz_ref, 1.0, 0.10);
}
