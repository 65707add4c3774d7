// Laser G-code (docs/GCODE.md): the dialect lpbf-slice writes and lpbf-scan reads, plus what real laser
// G-code contains. Written: header comments (units, S = laser power in W), "G21 G90", ";LAYER:<k> Z:<mm>"
// before each layer, "M3 S<W>" / "M5" laser on/off, "G1 X Y F<mm/min>" exposed moves, "G0 X Y" jumps,
// "G4 P<ms>" dwell. Read: G20/G21, G90/G91, G0/G1, G2/G3 (arcs linearised), G4, M3/M4/M5, S, F, N line
// numbers (and *checksums), ';' and '()' comments. An unknown command is an error naming its line unless
// ignore_unknown. Decisions (docs/GCODE.md): a G1/G2/G3 with the laser off is a MoveKind::jump at its feed
// (power 0); G0 jumps get options.jump_speed (G-code has no rapid speed); a ";LAYER:" comment or a change of
// Z starts a layer; moves before the first layer only position the laser; any G1/G2/G3 before F is an error.
#pragma once
#include <filesystem>
#include <string>
#include <string_view>

#include "io/scan_path.hpp"

namespace lpbf::io {

struct GcodeReadOptions {
  bool ignore_unknown = false;
  double jump_speed = 5.0;              // m/s for G0 (G-code has no rapid feed rate)
  double arc_tolerance = 1e-6;          // m, chord error of linearised arcs
  std::string source_name = "<gcode>";  // for messages
  // What G4 P counts: milliseconds (Marlin, Smoothieware, Klipper, grbl's "P<ms>" dialects; what lpbf-slice
  // writes) or seconds (RS274/NGC, LinuxCNC, Fanuc with a decimal point). G4 S is seconds in either.
  enum class DwellP { milliseconds, seconds } dwell_p = DwellP::milliseconds;
};

LaserPath parse_gcode(std::string_view text, const GcodeReadOptions& options);
LaserPath read_gcode(const std::filesystem::path& path, GcodeReadOptions options);  // "-" reads stdin

std::string format_gcode(const LaserPath& path, const std::string& header_comment);
void write_gcode(const std::filesystem::path& path, const LaserPath& laser_path,
                 const std::string& header_comment);  // atomic; "-" writes stdout

}  // namespace lpbf::io
