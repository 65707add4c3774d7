// Common Layer Interface (CLI v2.0) reader and writer, ASCII and binary; notes on the dialects in docs/CLI_FORMAT.md.
#include "io/cli_format.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>
#include <optional>
#include <string_view>

#include "core/atomic_file.hpp"
#include "core/error.hpp"

namespace lpbf::io {
namespace {

// Binary command indices (CLI v2.0, section "binary format"); integers little-endian, "real" IEEE float32.
constexpr std::uint16_t kLayerLong = 127;      // z: real
constexpr std::uint16_t kLayerShort = 128;     // z: uint16
constexpr std::uint16_t kPolylineShort = 129;  // id, dir, n: uint16; n points of 2 x 16 bit
constexpr std::uint16_t kPolylineLong = 130;   // id, dir, n: int32; n points of 2 x real
constexpr std::uint16_t kHatchesShort = 131;   // id, n: uint16; n hatches of 4 x 16 bit
constexpr std::uint16_t kHatchesLong = 132;    // id, n: int32; n hatches of 4 x real

struct Header {
  bool binary = false;
  bool format_seen = false;
  std::optional<double> units_mm;
  std::optional<long long> layers;
  std::optional<std::array<double, 6>> dimension;  // mm: x1, y1, z1, x2, y2, z2
  std::size_t end = 0;                             // byte offset just after $$HEADEREND
};

// One "$$NAME[/parameters]" command of the ASCII parts; the parameters run to the next "$$".
struct Command {
  std::string_view name;
  std::string_view params;  // raw, may contain line breaks and //comments//
  bool has_params = false;
  std::size_t offset = 0;  // byte offset of "$$"
  std::size_t line = 0;    // 1-based line of "$$"
};

class Scanner {
 public:
  Scanner(std::string_view bytes, const std::string& source) : bytes_(bytes), source_(source) {}

  [[noreturn]] void fail_at_line(std::size_t line, const std::string& what) const {
    throw Error(source_ + ":" + std::to_string(line) + ": " + what);
  }

  // Reads the next "$$NAME"; false at the end. Text before it must be blank or a //comment//.
  bool next_name(Command& c) {
    std::size_t i = pos_;
    skip_blank(i);
    count_lines_to(i);
    pos_ = i;
    if (i >= bytes_.size()) return false;
    if (bytes_.compare(i, 2, "$$") != 0)
      fail_at_line(line_, "unexpected text '" + excerpt(i) + "' (expected a $$ command)");
    c.offset = i;
    c.line = line_;
    std::size_t j = i + 2;
    while (j < bytes_.size() && bytes_[j] >= 'A' && bytes_[j] <= 'Z') ++j;
    c.name = bytes_.substr(i + 2, j - i - 2);
    if (c.name.empty()) fail_at_line(line_, "'$$' without a command name");
    c.has_params = false;
    c.params = {};
    pos_ = j;
    return true;
  }

  // Reads the parameters after the name: "/..." up to the next "$$" (or the end) at or after `data_end`
  // (for $$USERDATA, whose opaque data may contain "$$").
  void read_params(Command& c, std::size_t data_end = 0) {
    std::size_t j = pos_;
    if (j < bytes_.size() && bytes_[j] == '/') {
      c.has_params = true;
      ++j;
    }
    std::size_t e = bytes_.find("$$", std::max(j, data_end));
    if (e == std::string_view::npos) e = bytes_.size();
    c.params = bytes_.substr(j, e - j);
    if (!c.has_params) {
      std::size_t k = j;
      skip_blank(k);
      if (k < e) {
        count_lines_to(k);
        fail_at_line(line_, "unexpected text '" + excerpt(k) + "' after $$" + std::string(c.name));
      }
    }
    pos_ = e;
  }

  bool next(Command& c) {
    if (!next_name(c)) return false;
    read_params(c);
    return true;
  }

  std::size_t pos() const { return pos_; }
  std::string_view bytes() const { return bytes_; }

 private:
  void skip_blank(std::size_t& i) const {
    while (i < bytes_.size()) {
      const char ch = bytes_[i];
      if (ch == ' ' || ch == '\t' || ch == '\r' || ch == '\n' || ch == '\f' || ch == '\v') {
        ++i;
      } else if (bytes_.compare(i, 2, "//") == 0) {  // comment: to the closing "//" or the end of the line
        const std::size_t close = bytes_.find("//", i + 2);
        const std::size_t eol = bytes_.find('\n', i + 2);
        i = std::min(close == std::string_view::npos ? bytes_.size() : close + 2,
                     eol == std::string_view::npos ? bytes_.size() : eol);
      } else {
        break;
      }
    }
  }
  void count_lines_to(std::size_t i) {
    i = std::min(i, bytes_.size());
    if (i > counted_) {
      line_ += static_cast<std::size_t>(std::count(bytes_.begin() + static_cast<std::ptrdiff_t>(counted_),
                                                   bytes_.begin() + static_cast<std::ptrdiff_t>(i), '\n'));
      counted_ = i;
    }
  }
  std::string excerpt(std::size_t i) const {
    std::string s;
    for (std::size_t k = i; k < bytes_.size() && s.size() < 20; ++k) {
      const unsigned char ch = static_cast<unsigned char>(bytes_[k]);
      if (ch == '\n' || ch == '\r') break;
      if (ch < 32 || ch > 126) {
        char hex[8];
        std::snprintf(hex, sizeof hex, "\\x%02x", ch);
        s += hex;
      } else {
        s += static_cast<char>(ch);
      }
    }
    return s;
  }

  std::string_view bytes_;
  const std::string& source_;
  std::size_t pos_ = 0;
  std::size_t counted_ = 0;
  std::size_t line_ = 1;
};

// Comma-separated numbers of a command's parameters; //comments// and white space are skipped.
class Numbers {
 public:
  Numbers(std::string_view params, const Command& c, const Scanner& s) : p_(params), c_(c), s_(s) {}

  bool at_end() {
    skip();
    return i_ >= p_.size();
  }
  double next() {
    skip();
    if (i_ >= p_.size()) fail("too few values");
    if (index_ > 0) {
      if (p_[i_] != ',') fail("expected ',' before value " + std::to_string(index_ + 1));
      ++i_;
      skip();
    }
    std::size_t b = i_;
    if (b < p_.size() && p_[b] == '+') ++b;
    double v = 0.0;
    const auto [end, ec] = std::from_chars(p_.data() + b, p_.data() + p_.size(), v);
    if (ec != std::errc() || !std::isfinite(v)) {
      std::size_t e = i_;
      while (e < p_.size() && p_[e] != ',' && p_[e] != '\n' && p_[e] != '\r' && e - i_ < 20) ++e;
      fail("malformed number '" + std::string(p_.substr(i_, e - i_)) + "' (value " + std::to_string(index_ + 1) + ")");
    }
    i_ = static_cast<std::size_t>(end - p_.data());
    ++index_;
    return v;
  }
  long long next_integer(long long lo, long long hi, const char* what) {
    const double v = next();
    if (v != std::floor(v) || v < static_cast<double>(lo) || v > static_cast<double>(hi))
      fail(std::string(what) + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return static_cast<long long>(v);
  }
  void expect_end() {
    if (!at_end()) fail("more values than the count announces");
  }
  [[noreturn]] void fail(const std::string& what) const {
    s_.fail_at_line(c_.line, "$$" + std::string(c_.name) + ": " + what);
  }

 private:
  void skip() {
    while (i_ < p_.size()) {
      const char ch = p_[i_];
      if (ch == ' ' || ch == '\t' || ch == '\r' || ch == '\n') {
        ++i_;
      } else if (p_.compare(i_, 2, "//") == 0) {
        const std::size_t close = p_.find("//", i_ + 2);
        const std::size_t eol = p_.find('\n', i_ + 2);
        i_ = std::min(close == std::string_view::npos ? p_.size() : close + 2,
                      eol == std::string_view::npos ? p_.size() : eol);
      } else {
        break;
      }
    }
  }
  std::string_view p_;
  const Command& c_;
  const Scanner& s_;
  std::size_t i_ = 0;
  std::size_t index_ = 0;
};

Header read_header(Scanner& scanner, const std::string& source) {
  Header h;
  Command c;
  const std::string_view bytes = scanner.bytes();
  const std::size_t first = bytes.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos || bytes.compare(first, 13, "$$HEADERSTART") != 0)
    throw Error(source + ": not a CLI file (no $$HEADERSTART at the start)");
  scanner.next(c);
  while (true) {
    if (!scanner.next_name(c)) throw Error(source + ": no $$HEADEREND (truncated header?)");
    if (c.name == "HEADEREND") {  // binary data may follow directly
      h.end = scanner.pos();
      return h;
    }
    if (c.name == "USERDATA") {
      // uid,len,data: `len` bytes of data that may contain anything, "$$" included.
      const std::size_t p = scanner.pos() + 1;
      const std::size_t comma1 = bytes.find(',', p);
      const std::size_t comma2 = comma1 == std::string_view::npos ? comma1 : bytes.find(',', comma1 + 1);
      if (comma2 == std::string_view::npos) scanner.fail_at_line(c.line, "$$USERDATA needs uid,len,data");
      long long len = -1;
      const auto [e, ec] = std::from_chars(bytes.data() + comma1 + 1, bytes.data() + comma2, len);
      if (ec != std::errc() || e != bytes.data() + comma2 || len < 0 ||
          static_cast<unsigned long long>(len) > bytes.size() - comma2 - 1)
        scanner.fail_at_line(c.line, "$$USERDATA: bad length");
      scanner.read_params(c, comma2 + 1 + static_cast<std::size_t>(len));
      continue;
    }
    scanner.read_params(c);
    Numbers numbers(c.params, c, scanner);
    if (c.name == "ASCII" || c.name == "BINARY") {
      if (h.format_seen && h.binary != (c.name == "BINARY")) scanner.fail_at_line(c.line, "both $$ASCII and $$BINARY");
      h.format_seen = true;
      h.binary = c.name == "BINARY";
    } else if (c.name == "UNITS") {
      const double u = numbers.next();
      numbers.expect_end();
      if (!(u > 0.0)) scanner.fail_at_line(c.line, "$$UNITS must be > 0");
      h.units_mm = u;
    } else if (c.name == "LAYERS") {
      h.layers = numbers.next_integer(0, std::numeric_limits<std::int32_t>::max(), "count");
      numbers.expect_end();
    } else if (c.name == "DIMENSION") {
      std::array<double, 6> d{};
      for (double& v : d) v = numbers.next();
      numbers.expect_end();
      h.dimension = d;
    } else if (c.name == "VERSION" || c.name == "DATE") {
      (void)numbers.next();
      numbers.expect_end();
    }
    // $$LABEL/id,text and unknown header commands are skipped.
  }
}

void check_layer_count(const Header& h, std::size_t found, const std::string& source) {
  if (h.layers && static_cast<long long>(found) != *h.layers)
    throw Error(source + ": header declares $$LAYERS/" + std::to_string(*h.layers) + " but the geometry has " +
                std::to_string(found) + " layers (truncated file?)");
}

LayerGeometry read_ascii(Scanner& scanner, const Header& h, double unit, const std::string& source) {
  LayerGeometry g;
  Command c;
  if (!scanner.next(c) || c.name != "GEOMETRYSTART") {
    if (c.name.empty()) throw Error(source + ": no $$GEOMETRYSTART after the header");
    scanner.fail_at_line(c.line, "expected $$GEOMETRYSTART, found $$" + std::string(c.name));
  }
  bool ended = false;
  while (scanner.next(c)) {
    Numbers n(c.params, c, scanner);
    if (c.name == "GEOMETRYEND") {
      ended = true;
      break;
    }
    if (c.name == "LAYER") {
      GeometryLayer layer;
      layer.z = n.next() * unit;
      if (!std::isfinite(layer.z)) n.fail("z out of range for $$UNITS");
      n.expect_end();
      g.layers.push_back(std::move(layer));
    } else if (c.name == "POLYLINE" || c.name == "HATCHES") {
      if (g.layers.empty()) scanner.fail_at_line(c.line, "$$" + std::string(c.name) + " before any $$LAYER");
      GeometryLayer& layer = g.layers.back();
      const auto id = static_cast<std::int32_t>(
          n.next_integer(std::numeric_limits<std::int32_t>::min(), std::numeric_limits<std::int32_t>::max(), "id"));
      if (c.name == "POLYLINE") {
        Polyline p;
        p.id = id;
        const long long dir = n.next_integer(0, 2, "dir");
        p.dir = static_cast<PolylineDir>(dir);
        const long long count = n.next_integer(0, std::numeric_limits<std::int32_t>::max(), "n");
        p.points.reserve(static_cast<std::size_t>(std::min<long long>(count, static_cast<long long>(c.params.size()))));
        for (long long k = 0; k < count; ++k) {
          const double x = n.next() * unit;
          const double y = n.next() * unit;
          if (!std::isfinite(x) || !std::isfinite(y)) n.fail("coordinate out of range for $$UNITS");
          p.points.emplace_back(x, y);
        }
        n.expect_end();
        layer.polylines.push_back(std::move(p));
      } else {
        Hatches hs;
        hs.id = id;
        const long long count = n.next_integer(0, std::numeric_limits<std::int32_t>::max(), "n");
        hs.ends.reserve(
            static_cast<std::size_t>(std::min<long long>(2 * count, static_cast<long long>(c.params.size()))));
        for (long long k = 0; k < 2 * count; ++k) {
          const double x = n.next() * unit;
          const double y = n.next() * unit;
          if (!std::isfinite(x) || !std::isfinite(y)) n.fail("coordinate out of range for $$UNITS");
          hs.ends.emplace_back(x, y);
        }
        n.expect_end();
        layer.hatches.push_back(std::move(hs));
      }
    }
    // CLI+ commands ($$POWER, $$SPEED, $$FOCUS, $$LABEL, ...) and other vendor commands are accepted and skipped.
  }
  if (!ended) throw Error(source + ": no $$GEOMETRYEND (truncated file?)");
  check_layer_count(h, g.layers.size(), source);
  return g;
}

class BinaryReader {
 public:
  BinaryReader(std::string_view bytes, std::size_t pos, const std::string& source)
      : b_(bytes), pos_(pos), source_(source) {}
  bool at_end() const { return pos_ >= b_.size(); }
  std::size_t pos() const { return pos_; }
  void need(std::size_t n, std::size_t command_offset, std::uint16_t ci) const {
    if (b_.size() - pos_ < n)
      throw Error(source_ + ": byte " + std::to_string(b_.size()) + ": file ends inside binary command " +
                  std::to_string(ci) + " that starts at byte " + std::to_string(command_offset) + " (needs " +
                  std::to_string(n) + " more bytes, " + std::to_string(b_.size() - pos_) + " left): truncated file");
  }
  std::uint16_t u16() {
    const auto* p = reinterpret_cast<const unsigned char*>(b_.data() + pos_);
    pos_ += 2;
    return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
  }
  std::int16_t i16() { return static_cast<std::int16_t>(u16()); }
  std::int32_t i32() {
    const auto* p = reinterpret_cast<const unsigned char*>(b_.data() + pos_);
    pos_ += 4;
    const std::uint32_t u = static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
                            (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
    return static_cast<std::int32_t>(u);
  }
  float f32() {
    const std::int32_t i = i32();
    float f;
    std::memcpy(&f, &i, sizeof f);
    return f;
  }
  [[noreturn]] void fail(std::size_t offset, const std::string& what) const {
    throw Error(source_ + ": byte " + std::to_string(offset) + ": " + what);
  }

 private:
  std::string_view b_;
  std::size_t pos_;
  const std::string& source_;
};

LayerGeometry read_binary(std::string_view bytes, const Header& h, double unit, const std::string& source) {
  std::size_t start = h.end;
  // A line break after $$HEADEREND is skipped: no command index has 0x0a or 0x0d as its low byte.
  while (start < bytes.size() && (bytes[start] == '\r' || bytes[start] == '\n')) ++start;
  // 16-bit coordinates are unsigned in the specification; files whose $$DIMENSION has negative x or y
  // (e.g. s_Cylinder_ex.cli) store them as two's complement, so read them signed then.
  const bool signed_short = h.dimension && ((*h.dimension)[0] < 0.0 || (*h.dimension)[1] < 0.0);
  BinaryReader r(bytes, start, source);
  LayerGeometry g;
  auto short_coord = [&] { return signed_short ? static_cast<double>(r.i16()) : static_cast<double>(r.u16()); };
  auto layer = [&](std::size_t at, std::uint16_t ci) -> GeometryLayer& {
    if (g.layers.empty()) r.fail(at, "binary command " + std::to_string(ci) + " before any layer command");
    return g.layers.back();
  };
  while (!r.at_end()) {
    const std::size_t at = r.pos();
    if (bytes.size() - at < 2) r.fail(at, "file ends inside a command index: truncated file");
    const std::uint16_t ci = r.u16();
    switch (ci) {
      case kLayerLong: {
        r.need(4, at, ci);
        GeometryLayer l;
        l.z = static_cast<double>(r.f32()) * unit;
        if (!std::isfinite(l.z)) r.fail(at, "layer z is not finite");
        g.layers.push_back(std::move(l));
        break;
      }
      case kLayerShort: {
        r.need(2, at, ci);
        GeometryLayer l;
        l.z = static_cast<double>(r.u16()) * unit;
        if (!std::isfinite(l.z)) r.fail(at, "layer z is not finite");
        g.layers.push_back(std::move(l));
        break;
      }
      case kPolylineShort:
      case kPolylineLong: {
        const bool is_long = ci == kPolylineLong;
        r.need(is_long ? 12 : 6, at, ci);
        Polyline p;
        long long dir = 0, n = 0;
        if (is_long) {
          p.id = r.i32();
          dir = r.i32();
          n = r.i32();
        } else {
          p.id = r.u16();
          dir = r.u16();
          n = r.u16();
        }
        if (dir < 0 || dir > 2) r.fail(at, "polyline direction " + std::to_string(dir) + " (must be 0, 1 or 2)");
        if (n < 0) r.fail(at, "negative point count " + std::to_string(n));
        p.dir = static_cast<PolylineDir>(dir);
        r.need(static_cast<std::size_t>(n) * (is_long ? 8 : 4), at, ci);
        GeometryLayer& l = layer(at, ci);
        p.points.resize(static_cast<std::size_t>(n));
        for (auto& pt : p.points) {
          const double x = is_long ? static_cast<double>(r.f32()) : short_coord();
          const double y = is_long ? static_cast<double>(r.f32()) : short_coord();
          pt = Vec2(x * unit, y * unit);
          if (!pt.allFinite()) r.fail(at, "polyline point is not finite");
        }
        l.polylines.push_back(std::move(p));
        break;
      }
      case kHatchesShort:
      case kHatchesLong: {
        const bool is_long = ci == kHatchesLong;
        r.need(is_long ? 8 : 4, at, ci);
        Hatches hs;
        long long n = 0;
        if (is_long) {
          hs.id = r.i32();
          n = r.i32();
        } else {
          hs.id = r.u16();
          n = r.u16();
        }
        if (n < 0) r.fail(at, "negative hatch count " + std::to_string(n));
        r.need(static_cast<std::size_t>(n) * (is_long ? 16 : 8), at, ci);
        GeometryLayer& l = layer(at, ci);
        hs.ends.resize(2 * static_cast<std::size_t>(n));
        for (auto& pt : hs.ends) {
          const double x = is_long ? static_cast<double>(r.f32()) : short_coord();
          const double y = is_long ? static_cast<double>(r.f32()) : short_coord();
          pt = Vec2(x * unit, y * unit);
          if (!pt.allFinite()) r.fail(at, "hatch end is not finite");
        }
        l.hatches.push_back(std::move(hs));
        break;
      }
      default:
        r.fail(at, "unknown binary command index " + std::to_string(ci) + " (not a CLI file, or corrupt)");
    }
  }
  check_layer_count(h, g.layers.size(), source);
  return g;
}

// ---- writing ----

void put_u16(std::string& out, std::uint16_t v) {
  out.push_back(static_cast<char>(v & 0xff));
  out.push_back(static_cast<char>(v >> 8));
}
void put_i32(std::string& out, std::int32_t v) {
  const auto u = static_cast<std::uint32_t>(v);
  for (int s = 0; s < 32; s += 8) out.push_back(static_cast<char>((u >> s) & 0xff));
}
void put_f32(std::string& out, double v, double unit) {
  const double units = v / unit;
  if (!std::isfinite(units) || std::abs(units) > static_cast<double>(std::numeric_limits<float>::max()))
    throw Error("CLI writer: coordinate " + std::to_string(v) + " m does not fit a 32-bit real");
  const float f = static_cast<float>(units);
  std::int32_t i;
  std::memcpy(&i, &f, sizeof i);
  put_i32(out, i);
}

std::string shortest(double v) {
  std::array<char, 64> buf{};
  const auto [end, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  if (ec != std::errc()) throw Error("cannot format number");
  return std::string(buf.data(), end);
}

class AsciiNumber {
 public:
  explicit AsciiNumber(double unit_m) : unit_(unit_m) {
    // Enough decimals that one step of the last digit is at most 0.1 nm.
    decimals_ = static_cast<int>(std::clamp(std::ceil(std::log10(unit_m / 1e-10)), 0.0, 12.0));
  }
  void put(std::string& out, double metres) const {
    const double v = metres / unit_;
    if (!std::isfinite(v)) throw Error("CLI writer: coordinate " + std::to_string(metres) + " m is not finite");
    std::array<char, 64> buf{};
    const int len = std::snprintf(buf.data(), buf.size(), "%.*f", decimals_, v);
    if (len <= 0 || len >= static_cast<int>(buf.size()))
      throw Error("CLI writer: coordinate " + std::to_string(metres) + " m too large for the units");
    std::string_view s(buf.data(), static_cast<std::size_t>(len));
    if (s.find('.') != std::string_view::npos) {
      while (s.back() == '0') s.remove_suffix(1);
      if (s.back() == '.') s.remove_suffix(1);
    }
    if (s == "-0") s = "0";
    out += s;
  }

 private:
  double unit_;
  int decimals_;
};

}  // namespace

LayerGeometry parse_cli(std::string_view bytes, const std::string& source_name) {
  std::string_view body = bytes;
  if (body.substr(0, 3) == "\xEF\xBB\xBF") body = body.substr(3);  // a UTF-8 byte-order mark is tolerated
  Scanner s(body, source_name);
  const Header h = read_header(s, source_name);
  if (!h.format_seen) throw Error(source_name + ": header has neither $$ASCII nor $$BINARY");
  if (!h.units_mm) throw Error(source_name + ": header has no $$UNITS");
  const double unit = *h.units_mm * 1e-3;  // m per CLI unit
  if (h.binary) return read_binary(body, h, unit, source_name);
  return read_ascii(s, h, unit, source_name);
}

LayerGeometry read_cli(const std::filesystem::path& path) {
  const std::string bytes = lpbf::read_text_file(path);
  return parse_cli(bytes, path == "-" ? std::string("<stdin>") : path.string());
}

std::string format_cli(const LayerGeometry& geometry, const CliWriteOptions& options) {
  if (!(options.units_mm > 0.0) || !std::isfinite(options.units_mm))
    throw Error("CLI writer: units_mm must be > 0 (got " + std::to_string(options.units_mm) + ")");
  const double unit = options.units_mm * 1e-3;
  std::map<std::int32_t, bool> ids;
  double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  bool any = false;
  auto extend = [&](const Vec2& p, double z) {
    const double v[3] = {p.x(), p.y(), z};
    for (int k = 0; k < 3; ++k) {
      lo[k] = any ? std::min(lo[k], v[k]) : v[k];
      hi[k] = any ? std::max(hi[k], v[k]) : v[k];
    }
    any = true;
  };
  for (std::size_t li = 0; li < geometry.layers.size(); ++li) {
    const GeometryLayer& l = geometry.layers[li];
    for (const Polyline& p : l.polylines) {
      const int dir = static_cast<int>(p.dir);
      if (dir < 0 || dir > 2)
        throw Error("CLI writer: polyline direction " + std::to_string(dir) + " (layer " + std::to_string(li + 1) +
                    ")");
      ids[p.id] = true;
      for (const Vec2& q : p.points) extend(q, l.z);
    }
    for (const Hatches& h : l.hatches) {
      if (h.ends.size() % 2 != 0)
        throw Error("CLI writer: hatch set with an odd number of end points (layer " + std::to_string(li + 1) + ")");
      ids[h.id] = true;
      for (const Vec2& q : h.ends) extend(q, l.z);
    }
  }
  std::string out;
  out += "$$HEADERSTART\n";
  out += options.binary ? "$$BINARY\n" : "$$ASCII\n";
  out += "$$UNITS/" + shortest(options.units_mm) + "\n";
  out += "$$VERSION/200\n";
  for (const auto& [id, used] : ids) out += "$$LABEL/" + std::to_string(id) + ",part" + std::to_string(id) + "\n";
  {
    char buf[256];
    std::snprintf(buf, sizeof buf, "$$DIMENSION/%.6f,%.6f,%.6f,%.6f,%.6f,%.6f\n", lo[0] * 1e3, lo[1] * 1e3, lo[2] * 1e3,
                  hi[0] * 1e3, hi[1] * 1e3, hi[2] * 1e3);
    out += buf;
  }
  out += "$$LAYERS/" + std::to_string(geometry.layers.size()) + "\n";
  out += "$$HEADEREND";
  if (options.binary) {
    for (const GeometryLayer& l : geometry.layers) {
      put_u16(out, kLayerLong);
      put_f32(out, l.z, unit);
      for (const Polyline& p : l.polylines) {
        if (p.points.size() > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
          throw Error("CLI writer: polyline too long for the binary format");
        put_u16(out, kPolylineLong);
        put_i32(out, p.id);
        put_i32(out, static_cast<std::int32_t>(p.dir));
        put_i32(out, static_cast<std::int32_t>(p.points.size()));
        for (const Vec2& q : p.points) {
          put_f32(out, q.x(), unit);
          put_f32(out, q.y(), unit);
        }
      }
      for (const Hatches& h : l.hatches) {
        if (h.ends.size() / 2 > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
          throw Error("CLI writer: hatch set too large for the binary format");
        put_u16(out, kHatchesLong);
        put_i32(out, h.id);
        put_i32(out, static_cast<std::int32_t>(h.ends.size() / 2));
        for (const Vec2& q : h.ends) {
          put_f32(out, q.x(), unit);
          put_f32(out, q.y(), unit);
        }
      }
    }
    return out;
  }
  const AsciiNumber num(unit);
  out += "\n$$GEOMETRYSTART\n";
  for (const GeometryLayer& l : geometry.layers) {
    out += "$$LAYER/";
    num.put(out, l.z);
    out += '\n';
    for (const Polyline& p : l.polylines) {
      out += "$$POLYLINE/" + std::to_string(p.id) + "," + std::to_string(static_cast<int>(p.dir)) + "," +
             std::to_string(p.points.size());
      for (const Vec2& q : p.points) {
        out += ',';
        num.put(out, q.x());
        out += ',';
        num.put(out, q.y());
      }
      out += '\n';
    }
    for (const Hatches& h : l.hatches) {
      out += "$$HATCHES/" + std::to_string(h.id) + "," + std::to_string(h.ends.size() / 2);
      for (const Vec2& q : h.ends) {
        out += ',';
        num.put(out, q.x());
        out += ',';
        num.put(out, q.y());
      }
      out += '\n';
    }
  }
  out += "$$GEOMETRYEND\n";
  return out;
}

void write_cli(const std::filesystem::path& path, const LayerGeometry& geometry, const CliWriteOptions& options) {
  lpbf::write_text_file(path, format_cli(geometry, options));
}

LaserPath to_laser_path(const LayerGeometry& geometry, const BuildStyles& styles) {
  for (const double v : {styles.contour_speed, styles.hatch_speed, styles.jump_speed})
    if (!(v > 0.0) || !std::isfinite(v))
      throw Error("build styles: speeds must be > 0 (got " + std::to_string(v) + " m/s)");
  for (const double v : {styles.contour_power, styles.hatch_power})
    if (!(v >= 0.0) || !std::isfinite(v))
      throw Error("build styles: powers must be >= 0 (got " + std::to_string(v) + " W)");
  LaserPath out;
  out.layers.reserve(geometry.layers.size());
  Vec2 pos = Vec2::Zero();
  for (std::size_t li = 0; li < geometry.layers.size(); ++li) {
    const GeometryLayer& g = geometry.layers[li];
    LaserLayer layer;
    layer.index = static_cast<std::int32_t>(li + 1);
    layer.z = g.z;
    layer.start = pos;
    auto jump = [&](const Vec2& to) {
      if (layer.moves.empty() || to != pos)
        layer.moves.push_back(LaserMove{MoveKind::jump, to, 0.0, styles.jump_speed, 0.0});
      pos = to;
    };
    auto expose = [&](const Vec2& to, double power, double speed) {
      layer.moves.push_back(LaserMove{MoveKind::expose, to, power, speed, 0.0});
      pos = to;
    };
    for (const Polyline& p : g.polylines) {
      if (p.points.size() < 2) continue;  // a single point exposes nothing
      jump(p.points.front());
      for (std::size_t k = 1; k < p.points.size(); ++k) expose(p.points[k], styles.contour_power, styles.contour_speed);
    }
    for (const Hatches& h : g.hatches) {
      if (h.ends.size() % 2 != 0)
        throw Error("hatch set with an odd number of end points (layer " + std::to_string(li + 1) + ")");
      for (std::size_t k = 0; k + 1 < h.ends.size(); k += 2) {
        jump(h.ends[k]);
        expose(h.ends[k + 1], styles.hatch_power, styles.hatch_speed);
      }
    }
    out.layers.push_back(std::move(layer));
  }
  return out;
}

}  // namespace lpbf::io
