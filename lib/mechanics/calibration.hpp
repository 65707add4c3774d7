// Virtual tensile tests on a bonded packing, and the calibration of the model's micro-parameters from them:
// the spring factor and the volumetric ratio so the packing has the material's E and ν, the fabric factor so it
// is isotropic (E_z = E_xy), the yield factor so its tensile plateau is the yield stress. The affine estimate k = 6 E V / Σ ℓ² is the start; the tests correct it
// for the packing's non-affine relaxation and its free surfaces (André et al. 2012, Powder Technol. 217:249,
// calibrate their beam bonds the same way).
#pragma once
#include <array>
#include <functional>
#include <string>
#include <vector>

#include "mechanics/body.hpp"

namespace lpbf::mechanics {

// A sample: the particles of a body inside an axis-aligned box (centres inside), with the springs between them.
struct Sample {
  std::vector<Vec3> position;
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();  // the box, m
  Body body;
};

struct TensileResult {
  double stress = 0.0;          // Pa, axial force on the moving grip over the box's cross-section
  double strain = 0.0;          // axial strain measured in the gauge section (between the grips)
  double youngs_modulus = 0.0;  // Pa, stress / strain
  double poisson_ratio = 0.0;   // − mean lateral strain / axial strain
  SolveReport report;
};

// Uniaxial tension along `axis` (0, 1, 2): the particles within `grip` of the two box faces normal to the axis
// have their axial displacement prescribed (0 and strain × box length); lateral faces free; two more supports
// remove the lateral rigid modes. `steps` increments (plasticity needs them). Stress and strains at the end, and
// `history` (if given) the (strain, stress) of each increment.
TensileResult tensile_test(const Sample& sample, int axis, double strain, double grip, const SolveOptions& options,
                           int steps = 1, std::vector<std::array<double, 2>>* history = nullptr,
                           double temperature = 293.0);

struct CalibrationTargets {
  double youngs_modulus = 0.0;  // Pa
  double poisson_ratio = 0.0;
  double yield_stress = 0.0;    // Pa at the test temperature (0: no yield calibration)
  double plateau_strain = 20.0;  // the plateau is read at this multiple of σ_y / E
};

struct Calibration {
  ModelParameters parameters;    // the calibrated factors (youngs_modulus = the target)
  double youngs_modulus = 0.0;   // Pa, the sample's E with them (mean of the tests along x, y and z)
  std::array<double, 3> youngs_modulus_axis{};  // Pa, along x, y and z
  double poisson_ratio = 0.0;    // the sample's ν with them
  double poisson_floor = 0.0;    // ν with no volumetric term: the model cannot go below it
  bool poisson_reached = true;   // false: the target is below the floor
  double plateau_stress = 0.0;   // Pa, the tensile plateau with the calibrated yield factor
  double plateau_slope = 0.0;    // relative change of the plateau over its last quarter of strain
  std::size_t particles = 0, springs = 0;
  int tests = 0;                 // tensile tests run
};

// Calibrates on the sample (its body's stiffnesses are changed to the calibrated ones). `yield_stress(T)` is the
// material's; the yield test runs at temperature `T`.
Calibration calibrate(Sample& sample, const CalibrationTargets& targets, double grip,
                      const std::function<double(double)>& yield_stress, double T);

}  // namespace lpbf::mechanics
