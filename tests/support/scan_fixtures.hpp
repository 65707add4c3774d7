// Beds and laser paths built in code for the thermal-scan tests (tests/stages/scan*_test.cpp): simple cubic lattices
// of substrate and powder, and one-layer paths (lines, dwells, jumps).
#pragma once
#include <numbers>
#include <utility>

#include "io/scan_path.hpp"
#include "io/stage_file.hpp"
#include "stages/scan.hpp"

namespace lpbf::test {

enum class SubstrateMass { cell, sphere };  // a substrate particle carries ρ d³ (its cell) or its sphere's mass

// Substrate lattice (nz_sub rows, top at z = 0) under a powder lattice (nz_pow rows) of spacing d over
// [0, nx d] x [-ny d/2, ny d/2]; box top `headroom` above the top row. Stage "scrape" with a powder layer,
// "deposit" (layer 1 of thickness 0) for a bare plate. Powder carries its sphere's mass.
inline io::StageFile lattice_bed(int nx, int ny, int nz_sub, int nz_pow, double d, double rho = 7950.0,
                                 double headroom = 0.0, SubstrateMass substrate = SubstrateMass::cell) {
  constexpr double pi = std::numbers::pi;
  io::StageFile f;
  f.stage = nz_pow > 0 ? "scrape" : "deposit";
  f.box.lo = Vec3(0, -0.5 * ny * d, -nz_sub * d);
  f.box.hi = Vec3(nx * d, 0.5 * ny * d, nz_pow * d + headroom);
  f.layer = {1, nz_pow * d, nz_pow * d, 0.0};
  std::int64_t id = 0;
  const double r = 0.5 * d, sphere = rho * 4.0 / 3.0 * pi * r * r * r;
  for (int k = -nz_sub; k < nz_pow; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const Vec3 x((i + 0.5) * d, (j + 0.5) * d - 0.5 * ny * d, (k + 0.5) * d);
        const bool sub = k < 0;
        const double m = sub && substrate == SubstrateMass::cell ? rho * d * d * d : sphere;
        f.particles.add(x, r, m, 303.0, sub ? State::substrate : State::powder, id++, sub ? 0 : 1);
      }
  f.material = "316L";
  return f;
}

inline io::LaserLayer layer_at(io::Vec2 start) {
  io::LaserLayer l;
  l.index = 1;
  l.start = start;
  return l;
}
inline void expose(io::LaserLayer& l, io::Vec2 to, double P, double v) {
  io::LaserMove m;
  m.kind = io::MoveKind::expose;
  m.to = to;
  m.power = P;
  m.speed = v;
  l.moves.push_back(m);
}
inline void jump(io::LaserLayer& l, io::Vec2 to, double v) {
  io::LaserMove m;
  m.kind = io::MoveKind::jump;
  m.to = to;
  m.speed = v;
  l.moves.push_back(m);
}
inline io::LaserPath one_layer(io::LaserLayer l) {
  io::LaserPath p;
  p.layers.push_back(std::move(l));
  return p;
}
inline io::LaserPath line_path(io::Vec2 a, io::Vec2 b, double P, double v) {
  auto l = layer_at(a);
  expose(l, b, P, v);
  return one_layer(l);
}
inline io::LaserPath dwell_path(io::Vec2 a, double P, double duration) {
  auto l = layer_at(a);
  io::LaserMove m;
  m.kind = io::MoveKind::dwell;
  m.to = a;
  m.power = P;
  m.duration = duration;
  l.moves.push_back(m);
  return one_layer(l);
}

// Options of an implicit cooling, laser off, until the hottest particle is at 473 K (within 1 s), the bed's bottom
// face held at 303 K, no radiation or evaporation, steps grown while no temperature moves more than 200 K a step.
inline stages::ScanOptions cooling_to_473K_on_a_303K_plate() {
  stages::ScanOptions o;
  o.laser_off = true;
  o.max_time = 1.0;
  o.stop_temperature = 473.0;
  o.evaporation = o.radiation = false;
  o.faces[4].kind = stages::FaceCondition::Kind::fixed_temperature;
  o.faces[4].temperature = 303.0;
  o.max_step_change = 200.0;
  o.scheme = thermal::Scheme::implicit_euler;
  return o;
}

}  // namespace lpbf::test
