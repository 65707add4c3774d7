// G-code reader and writer (lib/io/gcode.*): round trip, the dialect's rules (docs/GCODE.md) on hand-written
// snippets, arcs against the exact circle, and error messages naming the line.
#include "io/gcode.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include "core/error.hpp"
#include "support/test_support.hpp"

namespace lpbf::io {
namespace {

constexpr double kMm = 1e-3;
constexpr double kPi = 3.14159265358979323846;

std::string error_of(const std::string& text, GcodeReadOptions options = {}) {
  try {
    parse_gcode(text, options);
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

// Sum of move durations: |to - from| / speed for jumps and exposures, the dwell time for dwells.
double layer_time(const LaserLayer& layer) {
  double t = 0.0;
  Vec2 p = layer.start;
  for (const LaserMove& m : layer.moves) {
    if (m.kind == MoveKind::dwell) {
      t += m.duration;
    } else {
      t += (m.to - p).norm() / m.speed;
      p = m.to;
    }
  }
  return t;
}

LaserPath random_path(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> coord(-0.1, 0.1);
  std::uniform_int_distribution<int> kind(0, 9);
  const double powers[] = {0.0, 45.0, 150.5, 200.0};
  const double speeds[] = {0.12, 1.0, 0.7333333333333333};
  LaserPath path;
  Vec2 pos(0.0012345678, -0.0023456789);  // the first layer starts away from the origin
  for (int l = 0; l < 4; ++l) {
    LaserLayer layer;
    layer.index = l + 1;
    layer.z = 30e-6 * (l + 1);
    layer.start = pos;
    for (int k = 0; k < 40; ++k) {
      const int r = kind(rng);
      LaserMove m;
      if (r < 3) {
        m.kind = MoveKind::jump;
        m.to = Vec2(coord(rng), coord(rng));
        m.speed = 5.0;
      } else if (r < 9) {
        m.kind = MoveKind::expose;
        m.to = Vec2(coord(rng), coord(rng));
        m.power = powers[(k / 7) % 4];
        m.speed = speeds[(k / 5) % 3];
      } else {
        m.kind = MoveKind::dwell;
        m.to = pos;
        m.power = powers[k % 4];
        m.duration = 1.25e-3 * (k + 1);
      }
      if (m.kind != MoveKind::dwell) pos = m.to;
      layer.moves.push_back(m);
    }
    path.layers.push_back(layer);
  }
  return path;
}

void expect_same_path(const LaserPath& a, const LaserPath& b, double length_tolerance) {
  ASSERT_EQ(a.layers.size(), b.layers.size());
  for (std::size_t l = 0; l < a.layers.size(); ++l) {
    const LaserLayer& x = a.layers[l];
    const LaserLayer& y = b.layers[l];
    EXPECT_EQ(x.index, y.index);
    EXPECT_NEAR(x.z, y.z, length_tolerance);
    EXPECT_LE((x.start - y.start).lpNorm<Eigen::Infinity>(), length_tolerance) << "layer " << l;
    ASSERT_EQ(x.moves.size(), y.moves.size()) << "layer " << l;
    for (std::size_t k = 0; k < x.moves.size(); ++k) {
      const LaserMove& m = x.moves[k];
      const LaserMove& n = y.moves[k];
      EXPECT_EQ(m.kind, n.kind) << "layer " << l << " move " << k;
      EXPECT_LE((m.to - n.to).lpNorm<Eigen::Infinity>(), length_tolerance) << "layer " << l << " move " << k;
      EXPECT_EQ(m.power, n.power) << "layer " << l << " move " << k;  // S is written exactly
      EXPECT_NEAR(m.speed, n.speed, 1e-12 * m.speed) << "layer " << l << " move " << k;
      EXPECT_NEAR(m.duration, n.duration, 1e-15) << "layer " << l << " move " << k;
    }
  }
}

TEST(Gcode, round_trip_reproduces_moves_to_1nm_and_power_speed_dwell_exactly) {
  const LaserPath path = random_path(7);
  const std::string text = format_gcode(path, "test path\nsecond line");
  GcodeReadOptions options;
  options.jump_speed = 5.0;  // G0 carries no speed: the reader's jump speed must be the one written
  const LaserPath back = parse_gcode(text, options);
  // 6 decimals in mm: rounding <= 0.5 nm, plus the double conversions.
  expect_same_path(path, back, 0.5e-9 + 1e-15);
}

TEST(Gcode, write_then_read_file_round_trip_leaves_no_temporary) {
  const test::TempDir tmp;
  const std::filesystem::path& dir = tmp.path();
  const auto file = dir / "path.gcode";
  const LaserPath path = random_path(11);
  write_gcode(file, path, "file round trip");
  const LaserPath back = read_gcode(file, {});
  expect_same_path(path, back, 0.5e-9 + 1e-15);
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 1u);
}

TEST(Gcode, dash_writes_stdout_and_a_missing_file_is_an_error_naming_it) {
  LaserPath path;
  path.layers.push_back(LaserLayer{3, 1e-4, Vec2::Zero(), {{MoveKind::dwell, Vec2::Zero(), 10, 0, 1e-3}}});
  testing::internal::CaptureStdout();
  write_gcode("-", path, "to stdout");
  const std::string out = testing::internal::GetCapturedStdout();
  EXPECT_EQ(out, format_gcode(path, "to stdout"));
  try {
    read_gcode("/nonexistent/dir/x.gcode", {});
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/x.gcode"), std::string::npos) << e.what();
  }
}

TEST(Gcode, writer_states_units_and_writes_power_and_feed_only_when_they_change) {
  LaserPath path;
  LaserLayer layer;
  layer.index = 1;
  layer.z = 40e-6;
  layer.moves = {{MoveKind::jump, Vec2(1e-3, 0), 0, 5, 0},
                 {MoveKind::expose, Vec2(2e-3, 0), 100, 0.5, 0},
                 {MoveKind::expose, Vec2(3e-3, 0), 100, 0.5, 0},
                 {MoveKind::expose, Vec2(4e-3, 0), 120, 0.5, 0},
                 {MoveKind::dwell, Vec2(4e-3, 0), 0, 0, 0.002}};
  path.layers.push_back(layer);
  const std::string text = format_gcode(path, "hello");
  EXPECT_NE(text.find("; hello\n"), std::string::npos);
  EXPECT_NE(text.find("mm"), std::string::npos);
  EXPECT_NE(text.find("mm/min"), std::string::npos);
  EXPECT_NE(text.find("S = laser power in W"), std::string::npos);
  EXPECT_NE(text.find("\nG21 G90\n"), std::string::npos);
  EXPECT_NE(text.find("\n;LAYER:1 Z:0.04\n"), std::string::npos);
  EXPECT_NE(text.find("\nG0 X1 Y0\nM3 S100\nG1 X2 Y0 F30000\nG1 X3 Y0\nG1 X4 Y0 S120\nM5\nG4 P2\n"), std::string::npos)
      << text;
}

TEST(Gcode, snippet_with_g91_g20_arc_dwell_line_numbers_checksum_and_comments) {
  // Checksum: XOR of the bytes before '*' (RepRap host protocol).
  auto with_checksum = [](const std::string& line) {
    unsigned x = 0;
    for (const char c : line) x ^= static_cast<unsigned char>(c);
    return line + "*" + std::to_string(x);
  };
  const std::string text =
      "%\n"
      "N1 G21 G90 (metric, absolute) ; both comment styles\n"
      "\n"
      "N2 G0 X10 Y0 ; positioning before the first layer\n"
      ";LAYER:1 Z:0.03\n" +
      with_checksum("N3 M3 S150") +
      "\n"
      "N4 G1 X20 F6000 ; 100 mm/s\n"
      "N5 G91 G1 X0 Y5 ; relative\n"
      "N6 G90 G20\n"
      "N7 G1 X1 Y0.5 F120 ; inches: (25.4, 12.7) mm at 120 in/min = 50.8 mm/s\n"
      "N8 M5 G21\n"
      "N9 G0 X30 Y0\n"
      "N10 M3 S200\n"
      "N11 G3 X20 Y10 I-10 J0 F600 (quarter circle about X20 Y0, r = 10 mm, at 10 mm/s)\n"
      "N12 G4 P250\n"
      "N13 M5\n"
      "N14 G4 S0.5\n"
      "%\n";
  GcodeReadOptions options;
  options.jump_speed = 2.0;
  options.arc_tolerance = 1e-6;
  const LaserPath path = parse_gcode(text, options);
  ASSERT_EQ(path.layers.size(), 1u);
  const LaserLayer& layer = path.layers[0];
  EXPECT_EQ(layer.index, 1);
  EXPECT_NEAR(layer.z, 0.03 * kMm, 1e-15);
  EXPECT_NEAR((layer.start - Vec2(10 * kMm, 0)).norm(), 0.0, 1e-15);
  ASSERT_GE(layer.moves.size(), 6u);
  const auto& m = layer.moves;
  EXPECT_EQ(m[0].kind, MoveKind::expose);
  EXPECT_NEAR((m[0].to - Vec2(20 * kMm, 0)).norm(), 0.0, 1e-15);
  EXPECT_EQ(m[0].power, 150.0);
  EXPECT_NEAR(m[0].speed, 0.1, 1e-15);
  EXPECT_NEAR((m[1].to - Vec2(20 * kMm, 5 * kMm)).norm(), 0.0, 1e-15);
  EXPECT_EQ(m[1].kind, MoveKind::expose);
  EXPECT_NEAR((m[2].to - Vec2(25.4 * kMm, 12.7 * kMm)).norm(), 0.0, 1e-15);
  EXPECT_NEAR(m[2].speed, 50.8 * kMm, 1e-15);
  EXPECT_EQ(m[3].kind, MoveKind::jump);
  EXPECT_NEAR((m[3].to - Vec2(30 * kMm, 0)).norm(), 0.0, 1e-15);
  EXPECT_EQ(m[3].power, 0.0);
  EXPECT_EQ(m[3].speed, 2.0);

  // The arc: chords from m[4] to the last exposure before the dwell.
  const Vec2 centre(20 * kMm, 0);
  const double r = 10 * kMm;
  std::size_t k = 4;
  Vec2 from = m[3].to;
  double length = 0.0;
  for (; k < m.size() && m[k].kind == MoveKind::expose; ++k) {
    EXPECT_NEAR((m[k].to - centre).norm(), r, 1e-12) << "arc point " << k;
    EXPECT_EQ(m[k].power, 200.0);
    EXPECT_NEAR(m[k].speed, 10 * kMm, 1e-15);
    const double chord = (m[k].to - from).norm();
    const double sagitta = r - std::sqrt(r * r - 0.25 * chord * chord);
    EXPECT_LE(sagitta, options.arc_tolerance * (1 + 1e-9)) << "chord " << k;
    length += chord;
    from = m[k].to;
  }
  EXPECT_NEAR((from - Vec2(20 * kMm, 10 * kMm)).norm(), 0.0, 1e-15);  // ends exactly at the programmed point
  const double exact = 0.5 * kPi * r;
  // Chords are shorter than the arc by about |sweep| * tolerance / 3; allow |sweep| * tolerance.
  EXPECT_LT(length, exact);
  EXPECT_GT(length, exact - 0.5 * kPi * options.arc_tolerance);
  EXPECT_GE(k - 4, 50u);  // ceil((pi/2) / (2 acos(1 - 1e-4))) = 56 chords
  EXPECT_LE(k - 4, 60u);

  ASSERT_EQ(m.size(), k + 2);
  EXPECT_EQ(m[k].kind, MoveKind::dwell);
  EXPECT_EQ(m[k].duration, 0.25);
  EXPECT_EQ(m[k].power, 200.0);  // dwell with the laser on: spot exposure
  EXPECT_EQ(m[k + 1].kind, MoveKind::dwell);
  EXPECT_EQ(m[k + 1].duration, 0.5);
  EXPECT_EQ(m[k + 1].power, 0.0);

  // Timing: 10 mm at 100 mm/s + 5 mm at 100 mm/s + |(5.4, 7.7)| mm at 50.8 mm/s + 5.4... jump + arc + dwells.
  const double expected =
      0.1 + 0.05 + std::hypot(5.4, 7.7) / 50.8 + std::hypot(4.6, 12.7) * kMm / 2.0 + length / (10 * kMm) + 0.25 + 0.5;
  EXPECT_NEAR(layer_time(layer), expected, 1e-12);
}

TEST(Gcode, r_form_and_full_circle_arcs_lie_on_their_circles) {
  GcodeReadOptions options;
  options.arc_tolerance = 1e-7;
  struct Case {
    std::string code;
    Vec2 centre;
    double radius, sweep;  // mm, rad
  };
  const Case cases[] = {
      {"G2 X10 Y10 R10", Vec2(10, 0), 10, 0.5 * kPi},   // CW, R > 0: the short arc
      {"G2 X10 Y10 R-10", Vec2(0, 10), 10, 1.5 * kPi},  // CW, R < 0: the long arc
      {"G3 X10 Y10 R10", Vec2(0, 10), 10, 0.5 * kPi},   // CCW short arc
      {"G2 X0 Y0 I5 J0", Vec2(5, 0), 5, 2 * kPi},       // full circle
  };
  for (const Case& c : cases) {
    const LaserPath p = parse_gcode("G21 G90\nM3 S50\nG1 X0 Y0 F600\n" + c.code + "\n", options);
    ASSERT_EQ(p.layers.size(), 1u) << c.code;
    const auto& m = p.layers[0].moves;
    double length = 0.0;
    Vec2 from(0, 0);
    for (std::size_t k = 1; k < m.size(); ++k) {
      EXPECT_NEAR((m[k].to - c.centre * kMm).norm(), c.radius * kMm, 1e-12) << c.code;
      length += (m[k].to - from).norm();
      from = m[k].to;
    }
    const double exact = c.sweep * c.radius * kMm;
    EXPECT_LT(length, exact) << c.code;
    EXPECT_GT(length, exact - c.sweep * options.arc_tolerance) << c.code;
  }
}

TEST(Gcode, arc_chord_error_stays_within_tolerance_and_length_deficit_follows_sweep_tol_over_3) {
  // Full circle, r = 10 mm, tolerances 1 nm ... 100 um: every chord's sagitta <= tol, and the polygon is
  // shorter than the circle by n r (dθ - 2 sin(dθ/2)) ~ sweep * sagitta / 3 <= sweep * tol / 3.
  const double r = 10 * kMm;
  for (const double tol : {1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4}) {
    GcodeReadOptions options;
    options.arc_tolerance = tol;
    const LaserPath p = parse_gcode("M3 S1\nG1 X0 Y0 F600\nG3 X0 Y0 I10 J0\n", options);
    const auto& m = p.layers.at(0).moves;
    double length = 0.0, max_sagitta = 0.0;
    for (std::size_t k = 1; k < m.size(); ++k) {
      const double chord = (m[k].to - m[k - 1].to).norm();
      max_sagitta = std::max(max_sagitta, r - std::sqrt(r * r - 0.25 * chord * chord));
      length += chord;
    }
    const double deficit = 2 * kPi * r - length;
    EXPECT_LE(max_sagitta, tol * (1 + 1e-6)) << tol;
    EXPECT_GT(max_sagitta, 0.5 * tol) << tol;  // not needlessly fine: n is the smallest that meets tol
    EXPECT_GT(deficit, 0.0) << tol;
    EXPECT_LE(deficit, 2 * kPi * tol / 3 * 1.01 + 1e-15) << tol;
  }
}

TEST(Gcode, layer_comments_and_z_changes_start_layers) {
  const std::string text =
      "G21 G90\n"
      "G0 Z0.03\n"  // opens layer 1 (z from the Z move)
      ";LAYER:1\n"  // names the still-empty layer: no second layer
      "M3 S100\n"
      "G1 X1 F600\n"
      "G0 Z0.06\n"         // a Z change after moves: layer 2
      "G1 X2\n"            // laser still on: exposed
      ";LAYER:7 Z:0.09\n"  // marker with Z
      "G0 Z0.09\n"         // same Z: no new layer
      "G1 X3\n"
      ";LAYER:8 Z:0.12\n"  // an empty layer stays
      ";LAYER:9 Z:0.15\n";
  const LaserPath p = parse_gcode(text, {});
  ASSERT_EQ(p.layers.size(), 5u);
  const int index[] = {1, 2, 7, 8, 9};
  const double z[] = {0.03, 0.06, 0.09, 0.12, 0.15};
  const std::size_t moves[] = {1, 1, 1, 0, 0};
  for (std::size_t l = 0; l < 5; ++l) {
    EXPECT_EQ(p.layers[l].index, index[l]);
    EXPECT_NEAR(p.layers[l].z, z[l] * kMm, 1e-15);
    EXPECT_EQ(p.layers[l].moves.size(), moves[l]);
  }
  EXPECT_NEAR(p.layers[1].start.x(), 1 * kMm, 1e-15);
  EXPECT_EQ(p.layers[1].moves[0].kind, MoveKind::expose);
}

TEST(Gcode, white_space_is_insignificant_and_words_need_no_separators) {
  const LaserPath a = parse_gcode("g1x1.5y-2f600 m3 s10\nx 2 y 0\n", {});
  const LaserPath b = parse_gcode("G1 X1.5 Y-2 F600 M3 S10\nX2 Y0\n", {});
  ASSERT_EQ(a.layers.size(), 1u);
  ASSERT_EQ(a.layers[0].moves.size(), 2u);
  EXPECT_EQ(a.layers[0].moves[0].to, b.layers[0].moves[0].to);
  EXPECT_EQ(a.layers[0].moves[1].to, Vec2(2 * kMm, 0));
  EXPECT_EQ(a.layers[0].moves[0].power, 10.0);
}

TEST(Gcode, g1_with_laser_off_is_a_jump_at_its_feed) {
  const LaserPath p = parse_gcode("M3 S80\nG1 X1 F1200\nM5\nG1 X2\n", {});
  ASSERT_EQ(p.layers.size(), 1u);
  ASSERT_EQ(p.layers[0].moves.size(), 2u);
  const LaserMove& m = p.layers[0].moves[1];
  EXPECT_EQ(m.kind, MoveKind::jump);
  EXPECT_EQ(m.power, 0.0);
  EXPECT_NEAR(m.speed, 0.02, 1e-15);
}

TEST(Gcode, unknown_command_error_names_source_line_and_command) {
  GcodeReadOptions options;
  options.source_name = "part.gcode";
  EXPECT_EQ(error_of("G21\nG0 X1\nM104 S200\n", options), "part.gcode:3: unknown command 'M104'");
  EXPECT_EQ(error_of("G21\n\nG28 X0\n", options), "part.gcode:3: unknown command 'G28'");
  EXPECT_EQ(error_of("; tool\nT1\n", options), "part.gcode:2: unknown command 'T1'");
  EXPECT_EQ(error_of("G1 X1 E5 F100\n", options), "part.gcode:1: unsupported word 'E5'");
}

TEST(Gcode, ignore_unknown_skips_the_whole_line) {
  GcodeReadOptions options;
  options.ignore_unknown = true;
  // M104's S200 and G28's X0 must not act: the laser power stays 100 W, the position stays at X5.
  const LaserPath p = parse_gcode("M3 S100\nG1 X5 F600\nM104 S200\nG28 X0\nG1 Y1\n", options);
  ASSERT_EQ(p.layers.size(), 1u);
  ASSERT_EQ(p.layers[0].moves.size(), 2u);
  EXPECT_EQ(p.layers[0].moves[1].power, 100.0);
  EXPECT_NEAR((p.layers[0].moves[1].to - Vec2(5 * kMm, 1 * kMm)).norm(), 0.0, 1e-15);
}

TEST(Gcode, corrupted_bytes_give_an_lpbf_error_or_a_parse_never_anything_else) {
  const std::string good = format_gcode(random_path(3), "corruption");
  std::mt19937 rng(1);
  std::uniform_int_distribution<std::size_t> where(0, good.size() - 1);
  std::uniform_int_distribution<int> value(0, 255);
  std::size_t errors = 0;
  for (int k = 0; k < 200; ++k) {
    std::string bad = good;
    for (int j = 0; j < 3; ++j) bad[where(rng)] = static_cast<char>(value(rng));
    try {
      parse_gcode(bad, {});
    } catch (const Error& e) {
      ++errors;
      EXPECT_EQ(std::string(e.what()).rfind("<gcode>:", 0), 0u) << e.what();
    }
  }
  EXPECT_GT(errors, 0u);
}

TEST(Gcode, malformed_input_errors_name_the_line) {
  EXPECT_EQ(error_of("G21\nG0 X1 Y--2\n"), "<gcode>:2: malformed number in 'Y--2'");
  EXPECT_EQ(error_of("G21\nG0 X\n"), "<gcode>:2: malformed number in 'X'");
  EXPECT_EQ(error_of("G0 X1\nM3 S100\nG1 X2\n"), "<gcode>:3: G1 before any feed rate F");
  EXPECT_EQ(error_of("G1 X2 (open\n"), "<gcode>:1: unclosed '(' comment");
  EXPECT_EQ(error_of("N1 G0 X1*0\n"), "<gcode>:1: checksum mismatch (line has 97, '*' gives 0)");
  EXPECT_EQ(error_of("G0 X1\nX2 Y3 Z\n"), "<gcode>:2: malformed number in 'Z'");
  EXPECT_EQ(error_of("X1\n"), "<gcode>:1: coordinates without a motion command (G0/G1/G2/G3)");
  EXPECT_EQ(error_of("G1 X1 F-5\n"), "<gcode>:1: feed rate F must be > 0");
  EXPECT_NE(error_of("G1 X0 F100\nG3 X30 Y0 I5 J0\n").find("<gcode>:2: arc end point is not on the circle"),
            std::string::npos);
}

// G4 P counts milliseconds by default (Marlin, Smoothieware, Klipper, and what format_gcode writes), seconds with
// DwellP::seconds (RS274/NGC, LinuxCNC); G4 S is seconds either way.
TEST(Gcode, dwell_p_is_milliseconds_by_default_and_seconds_when_asked) {
  const std::string text = ";LAYER:1 Z:0.03\nG4 P250\nG4 S0.5\n";
  GcodeReadOptions options;
  for (auto [unit, p_seconds] : {std::pair{GcodeReadOptions::DwellP::milliseconds, 0.25},
                                 std::pair{GcodeReadOptions::DwellP::seconds, 250.0}}) {
    options.dwell_p = unit;
    const LaserPath path = parse_gcode(text, options);
    ASSERT_EQ(path.layers.size(), 1u);
    const auto& moves = path.layers[0].moves;
    ASSERT_EQ(moves.size(), 2u);
    EXPECT_EQ(moves[0].kind, MoveKind::dwell);
    EXPECT_DOUBLE_EQ(moves[0].duration, p_seconds);
    EXPECT_DOUBLE_EQ(moves[1].duration, 0.5);
  }
}

}  // namespace
}  // namespace lpbf::io
