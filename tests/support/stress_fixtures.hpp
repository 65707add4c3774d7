// Stage files for the stress tool's tests (tests/tools/stress_tool_test.cpp, resume_test.cpp): a bonded block of
// lpbf's own packing as a cooled bed, and a calibration file with the validation's factors.
#pragma once
#include <cmath>
#include <filesystem>
#include <fstream>

#include "io/stage_file.hpp"
#include "stages/stress.hpp"

namespace lpbf::test {

// A bonded block written as a stage file: consolidated particles whose bonds solidified at 393 K, now at 293 K;
// with `plate`, its bottom 30 µm is substrate (stress-free at 293 K) that the part shrinks on; with `loose` also,
// one plate particle bonded to plate particles only is made consolidated (part of the part that only the plate
// holds).
inline void write_bonded_bed(const std::filesystem::path& path, bool plate = false, bool loose = false) {
  const auto b = stages::bonded_block(
      physics::SizeDistribution::log_normal(20e-6, 25e-6, 30e-6, physics::SizeBasis::number), Vec3(0.3e-3, 0.2e-3, 0.2e-3),
      11);
  io::StageFile f;
  f.stage = "cool";
  f.material = "316L";
  f.box.lo = Vec3::Constant(-1e-3);
  f.box.hi = Vec3::Constant(1e-3);
  for (std::size_t i = 0; i < b.position.size(); ++i)
    f.particles.add(b.position[i], b.radius[i], 7950.0 * 4.19 * std::pow(b.radius[i], 3), 293.0,
                    plate && b.position[i].z() < 30e-6 ? State::substrate : State::consolidated,
                    static_cast<std::int64_t>(i), 1);
  for (const auto& bd : b.bonds) {
    f.bonds.pairs.push_back({static_cast<std::int64_t>(bd[0]), static_cast<std::int64_t>(bd[1])});
    f.bonds.solidification_temperature.push_back(393.0);
  }
  if (loose) {
    std::vector<std::uint8_t> touches_part(b.position.size(), 0);
    for (const auto& bd : b.bonds) {
      if (f.particles.state[bd[1]] != State::substrate) touches_part[bd[0]] = 1;
      if (f.particles.state[bd[0]] != State::substrate) touches_part[bd[1]] = 1;
    }
    for (std::size_t i = 0; i < b.position.size(); ++i)
      if (f.particles.state[i] == State::substrate && !touches_part[i]) {
        f.particles.state[i] = State::consolidated;
        break;
      }
  }
  io::write_stage_file(path, f);
}

inline void write_stress_calibration(const std::filesystem::path& path) {  // factors of the validation's calibration
  std::ofstream(path) << R"({"version": 2, "youngs_modulus_Pa": 193e9, "spring_factor": 1.16, "volumetric_ratio": 1.07,
                             "yield_factor": 0.485, "fabric_factor": -0.2})";
}

}  // namespace lpbf::test
