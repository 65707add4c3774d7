// Bit-for-bit comparison of two stage files' content, for the determinism and resume tests (tests/tools): every
// array of the particles, bonds, springs, extra point data and observables, the layer, the box, the stored
// parameters, material and seed. The provenance is not compared (its creation time, command line and the inputs'
// checksums may differ between two runs of the same thing).
#pragma once
#include <cstring>
#include <string>
#include <vector>

#include "io/stage_file.hpp"

namespace lpbf::test {

template <class T>
inline bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

// Every difference between two stage files' content, as text (empty: identical).
inline std::string differences(const io::StageFile& a, const io::StageFile& b) {
  std::string d;
  auto check = [&](bool same, const std::string& what) {
    if (!same) d += what + " ";
  };
  check(a.stage == b.stage, "stage");
  check(a.box.lo == b.box.lo && a.box.hi == b.box.hi && a.box.periodic == b.box.periodic, "box");
  check(a.layer.index == b.layer.index && same_bits(std::vector{a.layer.thickness, a.layer.top, a.layer.substrate_top},
                                                   std::vector{b.layer.thickness, b.layer.top, b.layer.substrate_top}),
        "layer");
  const auto& p = a.particles;
  const auto& q = b.particles;
  check(same_bits(p.position, q.position), "position");
  check(same_bits(p.velocity, q.velocity), "velocity");
  check(same_bits(p.radius, q.radius), "radius");
  check(same_bits(p.mass, q.mass), "mass");
  check(same_bits(p.temperature, q.temperature), "temperature");
  check(same_bits(p.peak_temperature, q.peak_temperature), "peak_temperature");
  check(same_bits(p.id, q.id), "id");
  check(same_bits(p.species, q.species), "species");
  check(same_bits(p.layer, q.layer), "layer-of-particle");
  check(same_bits(p.state, q.state), "state");
  check(same_bits(a.bonds.pairs, b.bonds.pairs), "bonds");
  check(same_bits(a.bonds.solidification_temperature, b.bonds.solidification_temperature), "bond-temperatures");
  check(same_bits(a.springs.pairs, b.springs.pairs) && same_bits(a.springs.offset, b.springs.offset) &&
            same_bits(a.springs.plastic, b.springs.plastic),
        "springs");
  check(a.point_data.size() == b.point_data.size(), "point-data-keys");
  for (const auto& [key, arr] : a.point_data) {
    const auto it = b.point_data.find(key);
    check(it != b.point_data.end() && it->second.columns == arr.columns && same_bits(it->second.values, arr.values),
          "point-data:" + key);
  }
  check(a.observables.size() == b.observables.size(), "observable-keys");
  for (const auto& [key, o] : a.observables) {
    const auto it = b.observables.find(key);
    check(it != b.observables.end() && same_bits(it->second.step, o.step) && same_bits(it->second.time, o.time) &&
              same_bits(it->second.value, o.value),
          "observable:" + key);
  }
  check(a.mechanics == b.mechanics, "mechanics");
  check(a.parameters == b.parameters, "parameters");
  check(a.material == b.material, "material");
  // (The provenance's input checksums differ: the inputs hold their own creation times.)
  check(a.provenance.seed == b.provenance.seed, "seed");
  return d;
}

}  // namespace lpbf::test
