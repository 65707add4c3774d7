// Laser G-code reader and writer; the dialect and every rule the reader applies are in docs/GCODE.md.
#include "io/gcode.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "core/atomic_file.hpp"
#include "core/error.hpp"

namespace lpbf::io {
namespace {

constexpr double kMillimetre = 1e-3;  // m
constexpr double kInch = 25.4e-3;     // m
constexpr double kPi = 3.14159265358979323846;

// A G-code number: [+-] digits [. digits] (no exponent: 'E' is a word letter). Returns the characters used,
// 0 when there is no number.
std::size_t scan_number(std::string_view s, double& value) {
  std::size_t i = 0;
  bool negative = false;
  if (i < s.size() && (s[i] == '+' || s[i] == '-')) {
    negative = s[i] == '-';
    ++i;
  }
  const std::size_t digits_begin = i;
  std::size_t digits = 0;
  while (i < s.size() && std::isdigit(static_cast<unsigned char>(s[i]))) ++i, ++digits;
  if (i < s.size() && s[i] == '.') {
    ++i;
    while (i < s.size() && std::isdigit(static_cast<unsigned char>(s[i]))) ++i, ++digits;
  }
  if (digits == 0) return 0;
  const std::string_view body = s.substr(digits_begin, i - digits_begin);
  double v = 0.0;
  const auto [end, ec] = std::from_chars(body.data(), body.data() + body.size(), v);
  if (ec != std::errc() || end != body.data() + body.size()) return 0;
  value = negative ? -v : v;
  return i;
}

struct Word {
  char letter;
  double value;
  std::string_view text;  // e.g. "M104" as written (letter upper-cased in messages)
};

std::string word_name(const Word& w) {
  std::string s(1, w.letter);
  s.append(w.text.substr(1));
  return s;
}

class Parser {
 public:
  explicit Parser(const GcodeReadOptions& options) : options_(options) {
    if (!(options.arc_tolerance > 0.0)) throw Error(options.source_name + ": arc tolerance must be > 0");
    if (!(options.jump_speed > 0.0)) throw Error(options.source_name + ": jump speed must be > 0");
  }

  LaserPath run(std::string_view text) {
    std::size_t begin = 0;
    while (begin <= text.size()) {
      std::size_t end = text.find('\n', begin);
      if (end == std::string_view::npos) end = text.size();
      std::string_view line = text.substr(begin, end - begin);
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      ++line_number_;
      parse_line(line);
      if (end == text.size()) break;
      begin = end + 1;
    }
    return std::move(path_);
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw Error(options_.source_name + ":" + std::to_string(line_number_) + ": " + what);
  }

  void parse_line(std::string_view raw) {
    // Split code from comments and white space; remember ';' comment text and the checksum position.
    code_.clear();
    std::string_view semicolon_comment;
    std::optional<std::size_t> star;
    for (std::size_t i = 0; i < raw.size(); ++i) {
      const char c = raw[i];
      if (c == ';') {
        semicolon_comment = raw.substr(i + 1);
        break;
      }
      if (c == '(') {
        const std::size_t close = raw.find(')', i + 1);
        if (close == std::string_view::npos) fail("unclosed '(' comment");
        i = close;
        continue;
      }
      if (c == ' ' || c == '\t') continue;  // RS274/NGC: spaces and tabs outside comments mean nothing
      if (c == '*' && !star) {
        star = i;
        code_.push_back('*');
        continue;
      }
      code_.push_back(c);
    }
    if (star) check_checksum(raw, *star);

    std::string_view code = code_;
    if (star) code = code.substr(0, code.find('*'));
    if (const auto t = code.find_first_not_of(" \t");
        t != std::string_view::npos && code[t] == '%' && code.find_first_not_of(" \t", t + 1) == std::string_view::npos)
      code = {};  // a '%' line (program start/end marker)

    // Layer marker first: it applies to what follows on the line.
    if (!semicolon_comment.empty()) layer_comment(semicolon_comment);

    words_.clear();
    std::size_t i = 0;
    while (i < code.size()) {
      const char c = code[i];
      if (c == ' ' || c == '\t') {
        ++i;
        continue;
      }
      if (!std::isalpha(static_cast<unsigned char>(c))) fail(std::string("unexpected character '") + c + "'");
      double value = 0.0;
      const std::size_t used = scan_number(code.substr(i + 1), value);
      if (used == 0) {
        std::size_t j = i + 1;
        while (j < code.size() && code[j] != ' ' && code[j] != '\t' &&
               !std::isalpha(static_cast<unsigned char>(code[j])))
          ++j;
        fail("malformed number in '" + std::string(code.substr(i, std::max<std::size_t>(j - i, 1))) + "'");
      }
      words_.push_back(
          {static_cast<char>(std::toupper(static_cast<unsigned char>(c))), value, code.substr(i, used + 1)});
      i += used + 1;
    }
    if (!words_.empty()) execute();
  }

  void check_checksum(std::string_view raw, std::size_t star) {
    unsigned sum = 0;
    for (std::size_t k = 0; k < star; ++k) sum ^= static_cast<unsigned char>(raw[k]);
    double given = 0.0;
    std::string_view rest = raw.substr(star + 1);
    const std::size_t used = scan_number(rest, given);
    if (used == 0 || given != std::floor(given) || given < 0.0 || given > 255.0) fail("malformed checksum after '*'");
    const std::string_view tail = rest.substr(used);
    const auto t = tail.find_first_not_of(" \t");
    if (t != std::string_view::npos && tail[t] != ';') fail("text after the checksum");
    if (static_cast<unsigned>(given) != sum)
      fail("checksum mismatch (line has " + std::to_string(sum) + ", '*' gives " +
           std::to_string(static_cast<long long>(given)) + ")");
  }

  // ";LAYER:<k>" optionally followed by " Z:<z>" (current length unit).
  void layer_comment(std::string_view comment) {
    const auto t = comment.find_first_not_of(" \t");
    if (t == std::string_view::npos) return;
    comment = comment.substr(t);
    constexpr std::string_view key = "LAYER:";
    if (comment.size() < key.size()) return;
    for (std::size_t k = 0; k < key.size(); ++k)
      if (std::toupper(static_cast<unsigned char>(comment[k])) != key[k]) return;
    comment.remove_prefix(key.size());
    double k = 0.0;
    const std::size_t used = scan_number(comment, k);
    if (used == 0 || k != std::floor(k) || std::abs(k) > 2e9) fail("malformed layer number in ';LAYER:'");
    comment.remove_prefix(used);
    std::optional<double> z;
    const auto zpos = comment.find_first_not_of(" \t");
    if (zpos != std::string_view::npos) {
      std::string_view rest = comment.substr(zpos);
      if (rest.size() >= 2 && (rest[0] == 'Z' || rest[0] == 'z') && rest[1] == ':') {
        double zv = 0.0;
        if (scan_number(rest.substr(2), zv) == 0) fail("malformed Z in ';LAYER:'");
        z = zv * unit_;
      }
    }
    begin_marked_layer(static_cast<std::int32_t>(k), z);
  }

  void begin_marked_layer(std::int32_t index, std::optional<double> z) {
    if (have_layer() && layer().moves.empty() && layer_from_z_) {
      layer().index = index;  // an empty layer opened by a Z change is the one this marker names
      if (z) layer().z = *z;
    } else {
      path_.layers.push_back(LaserLayer{index, z ? *z : z_, pos_, {}});
    }
    if (z) z_ = *z;
    layer_from_z_ = false;
  }

  void change_z(double z) {
    if (z == z_) return;
    z_ = z;
    if (have_layer() && layer().moves.empty()) {
      layer().z = z;
      return;
    }
    const std::int32_t index = have_layer() ? layer().index + 1 : 1;
    path_.layers.push_back(LaserLayer{index, z, pos_, {}});
    layer_from_z_ = true;
  }

  bool have_layer() const { return !path_.layers.empty(); }
  LaserLayer& layer() { return path_.layers.back(); }

  // Appends a move ending at `to`; before the first layer, jumps only position the laser.
  void record(MoveKind kind, const Vec2& to, double power, double speed, double duration = 0.0) {
    if (!have_layer()) {
      if (kind == MoveKind::jump) {
        pos_ = to;
        return;
      }
      path_.layers.push_back(LaserLayer{1, z_, pos_, {}});
      layer_from_z_ = false;
    }
    layer().moves.push_back(LaserMove{kind, to, power, speed, duration});
    pos_ = to;
  }

  void unknown(const Word& w, const char* what) {
    if (options_.ignore_unknown) {
      skip_line_ = true;
      return;
    }
    fail(std::string(what) + " '" + word_name(w) + "'");
  }

  void execute() {
    skip_line_ = false;
    // At most a handful of G and M codes per line; more than 16 of either is an error.
    struct Codes {
      std::array<int, 16> v{};
      std::size_t n = 0;
      const int* begin() const { return v.data(); }
      const int* end() const { return v.data() + n; }
    } g, m;
    auto add = [&](Codes& c, int code) {
      if (c.n == c.v.size()) fail("too many G or M codes on one line");
      c.v[c.n++] = code;
    };
    std::array<std::optional<double>, 26> p{};
    for (const Word& w : words_) {
      const double v = w.value;
      const bool integral = v == std::floor(v) && v >= 0 && v < 1000;
      switch (w.letter) {
        case 'N':
          if (&w != &words_.front()) fail("line number 'N' not at the start of the line");
          break;
        case 'G': {
          const int code = integral ? static_cast<int>(v) : -1;
          switch (code) {
            case 0:
            case 1:
            case 2:
            case 3:
            case 4:
            case 17:
            case 20:
            case 21:
            case 90:
            case 91:
              add(g, code);
              break;
            default:
              unknown(w, "unknown command");
          }
          break;
        }
        case 'M': {
          const int code = integral ? static_cast<int>(v) : -1;
          switch (code) {
            case 2:
            case 3:
            case 4:
            case 5:
            case 30:
              add(m, code);
              break;
            default:
              unknown(w, "unknown command");
          }
          break;
        }
        case 'X':
        case 'Y':
        case 'Z':
        case 'I':
        case 'J':
        case 'R':
        case 'F':
        case 'S':
        case 'P': {
          auto& slot = p[static_cast<std::size_t>(w.letter - 'A')];
          if (slot) fail(std::string("word '") + w.letter + "' twice on one line");
          slot = v;
          break;
        }
        default:
          unknown(w, w.letter == 'T' ? "unknown command" : "unsupported word");
      }
      if (skip_line_) return;
    }
    auto param = [&](char c) -> const std::optional<double>& { return p[static_cast<std::size_t>(c - 'A')]; };

    // 1. modes
    std::optional<int> motion;
    bool dwell = false;
    for (const int code : g) {
      switch (code) {
        case 20:
          unit_ = kInch;
          break;
        case 21:
          unit_ = kMillimetre;
          break;
        case 90:
          relative_ = false;
          break;
        case 91:
          relative_ = true;
          break;
        case 17:
          break;
        case 4:
          if (dwell) fail("G4 twice on one line");
          dwell = true;
          break;
        default:
          if (motion && *motion != code) fail("two motion commands on one line");
          motion = code;
      }
    }
    if (dwell && motion) fail("G4 and a motion command on one line");
    // 2. feed and power
    if (param('F')) {
      if (!(*param('F') > 0.0)) fail("feed rate F must be > 0");
      feed_ = *param('F') * unit_ / 60.0;
    }
    if (param('S') && !dwell) {
      if (*param('S') < 0.0) fail("laser power S must be >= 0");
      power_ = *param('S');
    }
    // 3. laser on/off
    for (const int code : m) {
      if (code == 3 || code == 4) laser_on_ = true;
      if (code == 5) laser_on_ = false;
    }
    // 4. dwell
    if (dwell) {
      if (param('X') || param('Y') || param('Z') || param('I') || param('J') || param('R')) fail("G4 with axis words");
      double seconds = 0.0;
      if (param('P') && param('S')) fail("G4 with both P and S");
      if (param('P'))
        seconds = *param('P') * (options_.dwell_p == GcodeReadOptions::DwellP::milliseconds ? 1e-3 : 1.0);
      else if (param('S'))
        seconds = *param('S');
      else
        fail(options_.dwell_p == GcodeReadOptions::DwellP::milliseconds ? "G4 without P (ms) or S (s)"
                                                                              : "G4 without P (s) or S (s)");
      if (seconds < 0.0) fail("negative dwell time");
      record(MoveKind::dwell, pos_, laser_on_ ? power_ : 0.0, 0.0, seconds);
      return;
    }
    if (param('P')) fail("'P' outside G4");
    // 5. motion
    if (motion) motion_ = *motion;
    const bool axes = param('X') || param('Y') || param('Z');
    const bool arc_words = param('I') || param('J') || param('R');
    if (!axes && !arc_words) return;
    if (motion_ < 0) fail("coordinates without a motion command (G0/G1/G2/G3)");
    if (arc_words && motion_ < 2) fail("I, J or R outside G2/G3");

    auto target = [&](char c, double current) {
      if (!param(c)) return current;
      const double v = *param(c) * unit_;
      return relative_ ? current + v : v;
    };
    const Vec2 to(target('X', pos_.x()), target('Y', pos_.y()));
    const double z = target('Z', z_);
    if (!to.allFinite() || !std::isfinite(z)) fail("coordinate out of range (relative moves overflow)");

    if (motion_ == 0 || motion_ == 1) {
      change_z(z);
      if (!param('X') && !param('Y')) return;  // a pure Z move changes the layer only
      if (motion_ == 0) {
        record(MoveKind::jump, to, 0.0, options_.jump_speed);
      } else {
        if (!(feed_ > 0.0)) fail("G1 before any feed rate F");
        record(laser_on_ ? MoveKind::expose : MoveKind::jump, to, laser_on_ ? power_ : 0.0, feed_);
      }
      return;
    }
    if (z != z_) fail("helical arc (Z on G2/G3) not supported");
    arc(motion_ == 2, to, param('I'), param('J'), param('R'));
  }

  void arc(bool clockwise, const Vec2& to, const std::optional<double>& i, const std::optional<double>& j,
           const std::optional<double>& r) {
    if (!(feed_ > 0.0)) fail("G2/G3 before any feed rate F");
    const Vec2 from = pos_;
    Vec2 centre;
    if (r) {
      if (i || j) fail("arc with both R and I/J");
      const double radius = std::abs(*r) * unit_;
      const Vec2 chord = to - from;
      const double d = chord.norm();
      if (d == 0.0) fail("R-form arc with identical start and end");
      double h2 = radius * radius - 0.25 * d * d;
      if (h2 < 0.0) {
        if (0.5 * d - radius > 1e-9 + 1e-6 * radius) fail("arc radius R smaller than half the chord");
        h2 = 0.0;
      }
      const Vec2 left(-chord.y() / d, chord.x() / d);
      const double side = (clockwise ? -1.0 : 1.0) * (*r >= 0.0 ? 1.0 : -1.0);
      centre = from + 0.5 * chord + side * std::sqrt(h2) * left;
    } else {
      centre = from + Vec2(i.value_or(0.0) * unit_, j.value_or(0.0) * unit_);
    }
    const double r0 = (from - centre).norm();
    const double r1 = (to - centre).norm();
    if (r0 == 0.0) fail("arc of zero radius");
    if (std::abs(r1 - r0) > std::max(0.005 * kMillimetre, 1e-3 * r0))
      fail("arc end point is not on the circle (radius " + std::to_string(r0 / kMillimetre) + " mm at start, " +
           std::to_string(r1 / kMillimetre) + " mm at end)");
    const double a0 = std::atan2(from.y() - centre.y(), from.x() - centre.x());
    const double a1 = std::atan2(to.y() - centre.y(), to.x() - centre.x());
    double sweep = a1 - a0;
    if (from == to) {
      sweep = clockwise ? -2.0 * kPi : 2.0 * kPi;  // full circle (I/J form)
    } else if (clockwise) {
      if (sweep >= 0.0) sweep -= 2.0 * kPi;
    } else {
      if (sweep <= 0.0) sweep += 2.0 * kPi;
    }
    // Chord error r (1 - cos(dθ/2)) <= tolerance; at most a quarter turn per chord.
    const double ratio = 1.0 - options_.arc_tolerance / r0;
    double max_step = ratio <= -1.0 ? kPi : 2.0 * std::acos(ratio);
    max_step = std::min(max_step, 0.5 * kPi);
    // A huge radius makes the step tiny (0 once acos sees 1): refuse an arc of more chords than any real path has.
    const double chords = std::max(1.0, std::ceil(std::abs(sweep) / max_step));
    if (!(chords <= 1e5))
      fail("arc of radius " + std::to_string(r0 / kMillimetre) +
           " mm needs more than 100000 chords at the arc tolerance");
    const auto n = static_cast<std::size_t>(chords);
    const MoveKind kind = laser_on_ ? MoveKind::expose : MoveKind::jump;
    const double power = laser_on_ ? power_ : 0.0;
    for (std::size_t k = 1; k < n; ++k) {
      const double f = static_cast<double>(k) / static_cast<double>(n);
      const double a = a0 + sweep * f;
      const double radius = r0 + (r1 - r0) * f;
      record(kind, centre + radius * Vec2(std::cos(a), std::sin(a)), power, feed_);
    }
    record(kind, to, power, feed_);
  }

  const GcodeReadOptions& options_;
  LaserPath path_;
  std::size_t line_number_ = 0;
  std::string code_;
  std::vector<Word> words_;
  bool skip_line_ = false;
  // Machine state.
  double unit_ = kMillimetre;
  bool relative_ = false;
  int motion_ = -1;
  double feed_ = 0.0;   // m/s
  double power_ = 0.0;  // W
  bool laser_on_ = false;
  Vec2 pos_ = Vec2::Zero();
  double z_ = 0.0;
  bool layer_from_z_ = false;
};

// Room for any finite double in fixed notation: DBL_MAX has 309 integer digits, plus sign, point and decimals.
using NumberBuffer = std::array<char, 400>;

// Shortest text that reads back as the same double.
std::string shortest(double v) {
  if (!std::isfinite(v)) throw Error("G-code writer: value " + std::to_string(v) + " is not finite");
  NumberBuffer buf{};
  const auto [end, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  if (ec != std::errc()) throw Error("cannot format number");
  std::string s(buf.data(), end);
  if (s.find('e') != std::string::npos || s.find('E') != std::string::npos) {  // G-code has no exponents
    std::snprintf(buf.data(), buf.size(), "%.17f", v);
    s = buf.data();
    while (!s.empty() && s.back() == '0') s.pop_back();
    if (!s.empty() && s.back() == '.') s.pop_back();
  }
  return s;
}

// Metres -> mm with 6 decimals (1 nm), trailing zeros trimmed.
std::string mm6(double metres) {
  const double mm = metres / kMillimetre;
  if (!std::isfinite(mm)) throw Error("G-code writer: coordinate " + std::to_string(metres) + " m is not finite in mm");
  NumberBuffer buf{};
  std::snprintf(buf.data(), buf.size(), "%.6f", mm);
  std::string s = buf.data();
  while (s.back() == '0') s.pop_back();
  if (s.back() == '.') s.pop_back();
  if (s == "-0") s = "0";
  return s;
}

}  // namespace

LaserPath parse_gcode(std::string_view text, const GcodeReadOptions& options) {
  Parser parser(options);
  return parser.run(text);
}

LaserPath read_gcode(const std::filesystem::path& path, GcodeReadOptions options) {
  if (options.source_name == GcodeReadOptions{}.source_name)
    options.source_name = path == "-" ? std::string("<stdin>") : path.string();
  const std::string text = lpbf::read_text_file(path);
  return parse_gcode(text, options);
}

std::string format_gcode(const LaserPath& path, const std::string& header_comment) {
  std::string out;
  out.reserve(64 * 1024);
  out += "; lpbf laser G-code (dialect: docs/GCODE.md)\n";
  std::size_t b = 0;
  while (b < header_comment.size()) {
    std::size_t e = header_comment.find('\n', b);
    if (e == std::string::npos) e = header_comment.size();
    out += "; ";
    out.append(header_comment, b, e - b);
    out += '\n';
    b = e + 1;
  }
  out += "; units: X Y Z in mm (G21, absolute G90), F in mm/min, S = laser power in W, G4 P = dwell in ms\n";
  out += "; G0 = jump (laser off), G1 = exposed move while the laser is on (M3 ... M5)\n";
  out += "G21 G90\n";

  Vec2 pos = Vec2::Zero();
  bool laser_on = false;
  std::optional<double> power, feed;
  auto set_laser = [&](bool on, double p, std::string& line_suffix) {
    // Turning on writes "M3 [S..]" on its own line; a power change while on goes on the move's line.
    if (on && !laser_on) {
      out += "M3";
      if (power != p) {
        out += " S" + shortest(p);
        power = p;
      }
      out += '\n';
      laser_on = true;
    } else if (on && power != p) {
      line_suffix += " S" + shortest(p);
      power = p;
    } else if (!on && laser_on) {
      out += "M5\n";
      laser_on = false;
    }
  };

  for (std::size_t li = 0; li < path.layers.size(); ++li) {
    const LaserLayer& layer = path.layers[li];
    const bool move_to_start = layer.start != pos;
    if (move_to_start && li == 0) {  // positioning before the first layer is not part of it
      out += "G0 X" + mm6(layer.start.x()) + " Y" + mm6(layer.start.y()) + '\n';
      pos = layer.start;
    }
    out += ";LAYER:" + std::to_string(layer.index) + " Z:" + mm6(layer.z) + '\n';
    out += "G0 Z" + mm6(layer.z) + '\n';
    if (move_to_start && li > 0) {
      out += "G0 X" + mm6(layer.start.x()) + " Y" + mm6(layer.start.y()) + '\n';
      pos = layer.start;
    }
    for (std::size_t mi = 0; mi < layer.moves.size(); ++mi) {
      const LaserMove& move = layer.moves[mi];
      auto where = [&] { return "layer " + std::to_string(layer.index) + ", move " + std::to_string(mi + 1); };
      std::string suffix;
      switch (move.kind) {
        case MoveKind::jump:
          set_laser(false, 0.0, suffix);
          out += "G0 X" + mm6(move.to.x()) + " Y" + mm6(move.to.y()) + '\n';
          pos = move.to;
          break;
        case MoveKind::expose: {
          if (!(move.speed > 0.0) || !std::isfinite(move.speed))
            throw Error("G-code writer: exposed move with speed " + std::to_string(move.speed) + " m/s (" + where() +
                        ")");
          if (!(move.power >= 0.0) || !std::isfinite(move.power))
            throw Error("G-code writer: laser power " + std::to_string(move.power) + " W (" + where() + ")");
          set_laser(true, move.power, suffix);
          const double f = move.speed * 60.0 / kMillimetre;
          out += "G1 X" + mm6(move.to.x()) + " Y" + mm6(move.to.y());
          if (feed != f) {
            out += " F" + shortest(f);
            feed = f;
          }
          out += suffix;
          out += '\n';
          pos = move.to;
          break;
        }
        case MoveKind::dwell: {
          if (!(move.duration >= 0.0) || !std::isfinite(move.duration))
            throw Error("G-code writer: dwell of " + std::to_string(move.duration) + " s (" + where() + ")");
          if (!(move.power >= 0.0) || !std::isfinite(move.power))
            throw Error("G-code writer: laser power " + std::to_string(move.power) + " W (" + where() + ")");
          const bool on = move.power > 0.0;
          set_laser(on, move.power, suffix);
          if (!suffix.empty()) {  // power change while on: write it before the dwell
            out += suffix.substr(1);
            out += '\n';
          }
          out += "G4 P" + shortest(move.duration * 1e3) + '\n';
          break;
        }
      }
    }
    std::string none;
    set_laser(false, 0.0, none);
  }
  return out;
}

void write_gcode(const std::filesystem::path& path, const LaserPath& laser_path, const std::string& header_comment) {
  lpbf::write_text_file(path, format_gcode(laser_path, header_comment));
}

}  // namespace lpbf::io
