// STL reading and writing, placement, simple generated meshes. No CGAL here (see cgal_mesh.cpp).
#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numbers>
#include <sstream>
#include <unordered_map>

#include "core/error.hpp"
#include "geometry/mesh.hpp"

namespace lpbf::geometry {
namespace {

struct Vec3Hash {
  std::size_t operator()(const std::array<std::uint64_t, 3>& k) const {
    std::uint64_t h = 1469598103934665603ull;
    for (auto v : k) {
      h ^= v + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
    }
    return static_cast<std::size_t>(h);
  }
};

// Builds the indexed mesh: exactly equal coordinates are one vertex.
class MeshBuilder {
 public:
  explicit MeshBuilder(std::size_t expected) {
    map_.reserve(expected);
    mesh_.vertices.reserve(expected / 2 + 3);
    mesh_.faces.reserve(expected);
    mesh_.body.reserve(expected);
  }
  std::int32_t vertex(const Vec3& p) {
    const Vec3 q = p + Vec3::Zero();  // -0.0 -> +0.0 so that the bit patterns agree
    std::array<std::uint64_t, 3> key{std::bit_cast<std::uint64_t>(q.x()), std::bit_cast<std::uint64_t>(q.y()),
                                     std::bit_cast<std::uint64_t>(q.z())};
    auto [it, inserted] = map_.try_emplace(key, static_cast<std::int32_t>(mesh_.vertices.size()));
    if (inserted) mesh_.vertices.push_back(q);
    return it->second;
  }
  void face(const Vec3& a, const Vec3& b, const Vec3& c, std::int32_t body) {
    mesh_.faces.push_back({vertex(a), vertex(b), vertex(c)});
    mesh_.body.push_back(body);
  }
  TriangleMesh take(std::size_t bodies) {
    mesh_.body_count = std::max<std::size_t>(bodies, 1);
    return std::move(mesh_);
  }

 private:
  std::unordered_map<std::array<std::uint64_t, 3>, std::int32_t, Vec3Hash> map_;
  TriangleMesh mesh_;
};

float read_f32(const char* p) {
  std::uint32_t u;
  std::memcpy(&u, p, 4);
  if constexpr (std::endian::native == std::endian::big) u = __builtin_bswap32(u);
  return std::bit_cast<float>(u);
}

std::uint32_t read_u32(const char* p) {
  std::uint32_t u;
  std::memcpy(&u, p, 4);
  if constexpr (std::endian::native == std::endian::big) u = __builtin_bswap32(u);
  return u;
}

bool starts_with_solid(std::string_view bytes) {
  std::size_t i = 0;
  while (i < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[i]))) ++i;
  if (bytes.size() - i < 5) return false;
  for (int k = 0; k < 5; ++k)
    if (std::tolower(static_cast<unsigned char>(bytes[i + k])) != "solid"[k]) return false;
  return true;
}

std::string lower(std::string_view s) {
  std::string r(s);
  for (auto& c : r) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return r;
}

TriangleMesh parse_binary(std::string_view bytes, double scale, std::size_t n, const std::string& name,
                          StlInfo* info) {
  MeshBuilder builder(n);
  const char* p = bytes.data() + 84;
  for (std::size_t t = 0; t < n; ++t, p += 50) {
    Vec3 v[3];
    for (int k = 0; k < 3; ++k) {
      v[k] = Vec3(read_f32(p + 12 + 12 * k), read_f32(p + 16 + 12 * k), read_f32(p + 20 + 12 * k)) * scale;
      if (!v[k].allFinite())  // NaN or infinity in the file, as the ASCII reader refuses them
        throw Error(name + ": malformed binary STL: triangle " + std::to_string(t + 1) + " (byte " +
                    std::to_string(84 + 50 * t) + ") has a coordinate that is not finite");
    }
    builder.face(v[0], v[1], v[2], 0);
  }
  if (info) *info = {true, n, 1};
  return builder.take(1);
}

TriangleMesh parse_ascii(std::string_view text, double scale, const std::string& name, StlInfo* info) {
  MeshBuilder builder(text.size() / 200 + 16);
  std::size_t pos = 0, line_no = 0;
  std::int32_t body = -1;
  std::size_t solids = 0, triangles = 0;
  Vec3 v[3];
  int nv = 0;
  auto fail = [&](const std::string& what) {
    throw Error(name + ":" + std::to_string(line_no) + ": malformed ASCII STL: " + what);
  };
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    std::size_t b = 0;
    while (b < line.size() && std::isspace(static_cast<unsigned char>(line[b]))) ++b;
    std::size_t e = b;
    while (e < line.size() && !std::isspace(static_cast<unsigned char>(line[e]))) ++e;
    if (b == e) continue;
    const std::string keyword = lower(line.substr(b, e - b));
    if (keyword == "solid") {
      ++solids;
      ++body;
      nv = 0;
    } else if (keyword == "vertex") {
      if (body < 0) {  // vertices before any "solid": accept as one body
        body = 0;
        solids = 1;
      }
      double c[3];
      std::size_t q = e;
      for (double& x : c) {
        while (q < line.size() && std::isspace(static_cast<unsigned char>(line[q]))) ++q;
        std::size_t r = q;
        while (r < line.size() && !std::isspace(static_cast<unsigned char>(line[r]))) ++r;
        if (q == r) fail("vertex needs three coordinates");
        auto [ptr, ec] = std::from_chars(line.data() + q, line.data() + r, x);
        if (ec != std::errc{} || ptr != line.data() + r || !std::isfinite(x))
          fail("bad coordinate '" + std::string(line.substr(q, r - q)) + "'");
        q = r;
      }
      if (nv == 3) fail("facet with more than three vertices");
      v[nv++] = Vec3(c[0], c[1], c[2]) * scale;
    } else if (keyword == "endloop") {
      if (nv != 3) fail("loop with " + std::to_string(nv) + " vertices (STL facets are triangles)");
      builder.face(v[0], v[1], v[2], body);
      ++triangles;
      nv = 0;
    } else if (keyword == "facet" || keyword == "outer" || keyword == "endfacet" || keyword == "endsolid") {
      // normals are recomputed from the vertex order; names are ignored
    } else {
      fail("unexpected '" + keyword + "'");
    }
  }
  if (nv != 0) fail("file ends inside a facet");
  if (info) *info = {false, triangles, solids};
  return builder.take(solids);
}

}  // namespace

StlUnits parse_stl_units(std::string_view name) {
  if (name == "mm") return StlUnits::mm;
  if (name == "m") return StlUnits::m;
  if (name == "um" || name == "\u00b5m") return StlUnits::um;
  if (name == "in") return StlUnits::in;
  throw UsageError("--stl-units: unknown unit '" + std::string(name) + "' (mm, m, um or in)");
}

double stl_unit_scale(StlUnits units) {
  switch (units) {
    case StlUnits::mm:
      return 1e-3;
    case StlUnits::m:
      return 1.0;
    case StlUnits::um:
      return 1e-6;
    case StlUnits::in:
      return 0.0254;
  }
  return 1e-3;
}

TriangleMesh parse_stl(std::string_view bytes, double scale, const std::string& name, StlInfo* info) {
  if (bytes.size() >= 84) {
    const std::size_t n = read_u32(bytes.data() + 80);
    if (84 + 50 * n == bytes.size()) return parse_binary(bytes, scale, n, name, info);
    if (!starts_with_solid(bytes)) {
      if (84 + 50 * n < bytes.size()) return parse_binary(bytes, scale, n, name, info);  // trailing bytes: tolerated
      throw Error(name + ": truncated binary STL (header says " + std::to_string(n) + " triangles, " +
                  std::to_string(84 + 50 * n) + " bytes expected, file has " + std::to_string(bytes.size()) + ")");
    }
  }
  if (!starts_with_solid(bytes)) {
    if (bytes.empty()) {
      if (info) *info = {false, 0, 0};
      return TriangleMesh{};
    }
    throw Error(name + ": not an STL file (neither ASCII 'solid ...' nor a binary STL of matching size)");
  }
  return parse_ascii(bytes, scale, name, info);
}

TriangleMesh read_stl(const std::filesystem::path& path, StlUnits units, StlInfo* info) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open STL file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw Error(path.string() + ": read error");
  const std::string bytes = std::move(ss).str();
  return parse_stl(bytes, stl_unit_scale(units), path.string(), info);
}

void write_stl_binary(const std::filesystem::path& path, const TriangleMesh& mesh, double scale_to_file) {
  std::string out(84 + 50 * mesh.faces.size(), '\0');
  const char header[] = "lpbf binary STL";
  std::memcpy(out.data(), header, sizeof header - 1);
  auto put_u32 = [&](std::size_t at, std::uint32_t v) { std::memcpy(out.data() + at, &v, 4); };
  auto put_f32 = [&](std::size_t at, double v) {
    const float f = static_cast<float>(v);
    std::memcpy(out.data() + at, &f, 4);
  };
  put_u32(80, static_cast<std::uint32_t>(mesh.faces.size()));
  for (std::size_t t = 0; t < mesh.faces.size(); ++t) {
    const std::size_t at = 84 + 50 * t;
    const auto& f = mesh.faces[t];
    const Vec3 &a = mesh.vertices[f[0]], &b = mesh.vertices[f[1]], &c = mesh.vertices[f[2]];
    Vec3 n = (b - a).cross(c - a);
    if (n.norm() > 0) n.normalize();
    for (int k = 0; k < 3; ++k) put_f32(at + 4 * k, n[k]);
    for (int v = 0; v < 3; ++v)
      for (int k = 0; k < 3; ++k) put_f32(at + 12 + 12 * v + 4 * k, mesh.vertices[f[v]][k] * scale_to_file);
  }
  std::ofstream file(path, std::ios::binary);
  file.write(out.data(), static_cast<std::streamsize>(out.size()));
  file.close();
  if (!file) throw Error(path.string() + ": cannot write STL file");
}

double signed_volume(const TriangleMesh& mesh) {
  double v = 0.0;
  for (const auto& f : mesh.faces) v += mesh.vertices[f[0]].dot(mesh.vertices[f[1]].cross(mesh.vertices[f[2]]));
  return v / 6.0;
}

Bounds bounds(const TriangleMesh& mesh) {
  Bounds b;
  if (mesh.vertices.empty()) return b;
  b.lo = b.hi = mesh.vertices.front();
  for (const auto& f : mesh.faces)
    for (auto i : f) {
      b.lo = b.lo.cwiseMin(mesh.vertices[i]);
      b.hi = b.hi.cwiseMax(mesh.vertices[i]);
    }
  return b;
}

Placement parse_placement(std::string_view name) {
  if (name == "keep") return Placement::keep;
  if (name == "origin") return Placement::origin;
  if (name == "center" || name == "centre") return Placement::center;
  throw UsageError("--place: unknown placement '" + std::string(name) + "' (origin, center or keep)");
}

void place_mesh(TriangleMesh& mesh, Placement placement, const Vec2& offset) {
  if (mesh.faces.empty()) return;
  const Bounds b = bounds(mesh);
  Vec3 shift(0.0, 0.0, -b.lo.z());
  if (placement == Placement::origin) {
    shift.x() = -b.lo.x();
    shift.y() = -b.lo.y();
  } else if (placement == Placement::center) {
    shift.x() = -0.5 * (b.lo.x() + b.hi.x());
    shift.y() = -0.5 * (b.lo.y() + b.hi.y());
  }
  shift.x() += offset.x();
  shift.y() += offset.y();
  for (auto& v : mesh.vertices) v += shift;
}

TriangleMesh make_sphere(double radius, std::size_t triangles, const Vec3& centre) {
  // UV sphere: n_lat rings, n_lon = 2 n_lat segments; 2 n_lon (n_lat - 1) triangles.
  const std::size_t n_lat = std::max<std::size_t>(3, static_cast<std::size_t>(std::sqrt(triangles / 4.0)));
  const std::size_t n_lon = 2 * n_lat;
  TriangleMesh m;
  m.vertices.push_back(centre + Vec3(0, 0, -radius));
  for (std::size_t i = 1; i < n_lat; ++i) {
    const double z = -radius * std::cos(std::numbers::pi * i / n_lat);
    const double r = radius * std::sin(std::numbers::pi * i / n_lat);
    for (std::size_t j = 0; j < n_lon; ++j) {
      const double phi = 2 * std::numbers::pi * j / n_lon;
      m.vertices.push_back(centre + Vec3(r * std::cos(phi), r * std::sin(phi), z));
    }
  }
  m.vertices.push_back(centre + Vec3(0, 0, radius));
  const auto ring = [&](std::size_t i, std::size_t j) {
    return static_cast<std::int32_t>(1 + (i - 1) * n_lon + (j % n_lon));
  };
  const auto south = 0;
  const auto north = static_cast<std::int32_t>(m.vertices.size() - 1);
  for (std::size_t j = 0; j < n_lon; ++j) m.faces.push_back({south, ring(1, j + 1), ring(1, j)});
  for (std::size_t i = 1; i + 1 < n_lat; ++i)
    for (std::size_t j = 0; j < n_lon; ++j) {
      m.faces.push_back({ring(i, j), ring(i, j + 1), ring(i + 1, j + 1)});
      m.faces.push_back({ring(i, j), ring(i + 1, j + 1), ring(i + 1, j)});
    }
  for (std::size_t j = 0; j < n_lon; ++j) m.faces.push_back({north, ring(n_lat - 1, j), ring(n_lat - 1, j + 1)});
  m.body.assign(m.faces.size(), 0);
  return m;
}

TriangleMesh make_box(const Vec3& lo, const Vec3& hi) {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(), i & 4 ? hi.z() : lo.z());
  // outward-oriented quads split into triangles
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.faces.push_back({q[0], q[1], q[2]});
    m.faces.push_back({q[0], q[2], q[3]});
  }
  m.body.assign(m.faces.size(), 0);
  return m;
}

}  // namespace lpbf::geometry
