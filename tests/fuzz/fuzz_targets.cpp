// The fuzz targets' entry functions (fuzz_targets.hpp). Readers' errors are swallowed; every check below that
// fails throws FuzzFailure, which escapes like any other unexpected exception.
#include "fuzz/fuzz_targets.hpp"

#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/error.hpp"
#include "core/units.hpp"
#include "geometry/mesh.hpp"
#include "io/cli_format.hpp"
#include "io/gcode.hpp"
#include "io/stage_file.hpp"

namespace lpbf::fuzz {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw FuzzFailure(what);
}

// LPBF_FUZZ_VERBOSE=1 prints the reader's message for each refused input (to see what a reproducer exercises).
void refused(const Error& e) {
  static const bool verbose = std::getenv("LPBF_FUZZ_VERBOSE") != nullptr;
  if (verbose) std::fprintf(stderr, "refused: %s\n", e.what());
}

std::string_view as_text(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// ---- STL ----

void check_mesh_indices(const geometry::TriangleMesh& mesh, const geometry::StlInfo& info) {
  require(mesh.body.size() == mesh.faces.size(), "STL: one body index per face");
  require(info.triangles == mesh.faces.size(), "STL: StlInfo::triangles differs from the faces read");
  for (const auto& v : mesh.vertices) require(v.allFinite(), "STL: a non-finite vertex was accepted");
  for (const auto& f : mesh.faces)
    for (const auto i : f)
      require(i >= 0 && static_cast<std::size_t>(i) < mesh.vertices.size(), "STL: face index out of range");
  for (const auto b : mesh.body)
    require(b >= 0 && static_cast<std::size_t>(b) < mesh.body_count, "STL: body index out of range");
}

// ---- laser paths (G-code and CLI) ----

void check_laser_path(const io::LaserPath& path, const char* reader) {
  const std::string who(reader);
  for (const auto& layer : path.layers) {
    require(std::isfinite(layer.z) && layer.start.allFinite(), who + ": non-finite layer z or start");
    for (const auto& m : layer.moves) {
      require(m.to.allFinite(), who + ": a move to a non-finite point");
      require(std::isfinite(m.power) && m.power >= 0.0, who + ": a move with negative or non-finite power");
      require(std::isfinite(m.duration) && m.duration >= 0.0, who + ": a negative or non-finite dwell");
      if (m.kind != io::MoveKind::dwell)
        require(std::isfinite(m.speed) && m.speed > 0.0, who + ": a move with speed <= 0 or non-finite");
    }
  }
}

// What writing a path as G-code and reading it back must keep: the exposures and dwells one for one, and the extent
// of every point and z to the writer's precision (1 nm; a huge value exactly). The reader may add jumps (to a layer's
// start), so jumps are not counted.
struct PathSummary {
  std::size_t exposures = 0, dwells = 0;
  std::array<double, 6> extent{HUGE_VAL, HUGE_VAL, HUGE_VAL, -HUGE_VAL, -HUGE_VAL, -HUGE_VAL};  // x, y, z lo; hi

  explicit PathSummary(const io::LaserPath& path) {
    auto add = [&](double v, int k) {
      extent[k] = std::min(extent[k], v);
      extent[k + 3] = std::max(extent[k + 3], v);
    };
    for (const auto& layer : path.layers) {
      add(layer.z, 2);
      add(layer.start.x(), 0);
      add(layer.start.y(), 1);
      for (const auto& m : layer.moves) {
        exposures += m.kind == io::MoveKind::expose;
        dwells += m.kind == io::MoveKind::dwell;
        add(m.to.x(), 0);
        add(m.to.y(), 1);
      }
    }
  }
  bool same_as(const PathSummary& o) const {
    if (exposures != o.exposures || dwells != o.dwells) return false;
    for (int k = 0; k < 6; ++k)
      if (!(extent[k] == o.extent[k] || std::abs(extent[k] - o.extent[k]) <= 1e-9 + 1e-12 * std::abs(extent[k])))
        return false;
    return true;
  }
};

void check_geometry(const io::LayerGeometry& g) {
  for (const auto& layer : g.layers) {
    require(std::isfinite(layer.z), "CLI: non-finite layer z");
    for (const auto& p : layer.polylines) {
      require(static_cast<int>(p.dir) >= 0 && static_cast<int>(p.dir) <= 2, "CLI: polyline dir out of range");
      for (const auto& q : p.points) require(q.allFinite(), "CLI: a non-finite polyline point was accepted");
    }
    for (const auto& h : layer.hatches) {
      require(h.ends.size() % 2 == 0, "CLI: a hatch with one end");
      for (const auto& q : h.ends) require(q.allFinite(), "CLI: a non-finite hatch end was accepted");
    }
  }
}

// ---- stage file (structure-aware) ----

// The fuzzer's bytes as a stream of choices; zeros once they run out, so an empty input is the valid file.
class Bytes {
 public:
  Bytes(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  std::uint8_t u8() { return i_ < size_ ? data_[i_++] : 0; }
  std::uint64_t u64() {
    std::uint64_t v = 0;
    for (int k = 0; k < 8; ++k) v |= static_cast<std::uint64_t>(u8()) << (8 * k);
    return v;
  }
  double f64() { return std::bit_cast<double>(u64()); }
  std::string text(std::size_t max) {
    std::string s(u8() % (max + 1), '\0');
    for (auto& c : s) c = static_cast<char>(u8());
    return s;
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t i_ = 0;
};

// RAII for the ids the generator makes.
struct Id {
  hid_t id;
  herr_t (*close)(hid_t);
  ~Id() {
    if (id >= 0) close(id);
  }
};

// What can happen to one dataset: the first value (0) leaves it as a valid file has it; bytes past the last
// mutation also mean none, so most random bytes give a valid dataset and the reader gets past it.
enum Mutation : std::uint8_t {
  none,
  missing,
  group_instead,     // a group where a dataset belongs
  dangling_link,     // a soft link to nothing: H5Lexists says yes, opening fails
  scalar_space,      // one element, no dimensions
  null_space,        // H5S_NULL: no elements at all
  other_rank,        // rank 2 for 1 and the other way round; rank 1 of several elements for a scalar
  rank3,
  other_rows,        // a different number of rows (particles, bonds, samples)
  other_cols,        // a different number of columns
  fixed_string,      // a fixed-length string dataset of the same shape
  vlen_string,       // variable-length strings
  other_type,        // float32, int8, big-endian uint64, big-endian float64 or opaque bytes
  huge,              // 2^20..2^49 rows (or columns), chunked and never written (a few bytes in the file)
  poison,            // NaN, infinities, negative, huge and raw values
  empty,             // zero rows
  mutation_count
};

enum class Kind { f64, i64, i32, u8, text };

struct Dataset {
  std::string path;
  Kind kind;
  hsize_t rows;       // ignored when scalar
  hsize_t cols;       // 0: rank 1
  bool scalar;        // H5S_SCALAR (the /layer values, the text datasets)
  const char* unit;   // nullptr: none
  double base;        // valid value of element j: base + step * j
  double step;
  std::string text;   // for Kind::text
};

class StageWriter {
 public:
  StageWriter(hid_t file, Bytes& in) : file_(file), in_(in) {}

  void group(const char* path) {
    const auto m = static_cast<Mutation>(in_.u8());
    if (m == missing) return;
    if (m == dangling_link) {
      H5Lcreate_soft("/nowhere", file_, path, H5P_DEFAULT, H5P_DEFAULT);
      return;
    }
    if (m == group_instead) {  // here: a dataset where the group belongs
      Id space{H5Screate(H5S_SCALAR), H5Sclose};
      Id d{H5Dcreate2(file_, path, H5T_IEEE_F64LE, space.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose};
      return;
    }
    Id g{H5Gcreate2(file_, path, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
  }

  void dataset(const Dataset& spec) {
    auto m = static_cast<Mutation>(in_.u8());
    if (m >= mutation_count) m = none;
    if (m == missing) return;
    if (m == group_instead) {
      Id g{H5Gcreate2(file_, spec.path.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
      return;
    }
    if (m == dangling_link) {
      H5Lcreate_soft("/nowhere", file_, spec.path.c_str(), H5P_DEFAULT, H5P_DEFAULT);
      return;
    }
    // Shape.
    int rank = spec.scalar ? 0 : spec.cols == 0 ? 1 : 2;
    hsize_t dims[3] = {spec.scalar ? 1 : spec.rows, spec.cols, 2};
    bool null = false, chunked_unwritten = false;
    switch (m) {
      case scalar_space: rank = 0; break;
      case null_space: null = true; break;
      case other_rank:
        if (rank == 0) {
          rank = 1;
          dims[0] = 2 + in_.u8() % 4;
        } else if (rank == 1) {
          rank = 2;
          dims[1] = 1 + in_.u8() % 4;
        } else {
          rank = 1;
        }
        break;
      case rank3:
        rank = 3;
        dims[1] = std::max<hsize_t>(dims[1], 1);
        break;
      case other_rows:
        rank = std::max(rank, 1);
        dims[0] = in_.u8() % 16;
        break;
      case other_cols:
        rank = 2;
        dims[1] = in_.u8() % 6;
        break;
      case huge: {  // rows, or (bit 7) columns of a rank-2 dataset
        rank = std::max(rank, 1);
        const std::uint8_t b = in_.u8();
        dims[rank == 2 && (b & 0x80) ? 1 : 0] = hsize_t{1} << (20 + (b & 0x7f) % 30);
        if (rank == 2) dims[1] = std::max<hsize_t>(dims[1], 1);
        chunked_unwritten = true;
        break;
      }
      case empty:
        rank = std::max(rank, 1);
        dims[0] = 0;
        if (rank == 2) dims[1] = std::max<hsize_t>(dims[1], 1);
        break;
      default: break;
    }
    hsize_t elements = 1;
    for (int k = 0; k < rank; ++k) elements *= dims[k];
    if (null) elements = 0;
    Id space{null ? H5Screate(H5S_NULL) : rank == 0 ? H5Screate(H5S_SCALAR) : H5Screate_simple(rank, dims, nullptr),
             H5Sclose};
    Id plist{H5Pcreate(H5P_DATASET_CREATE), H5Pclose};
    if (chunked_unwritten) {
      hsize_t chunk[3];
      for (int k = 0; k < 3; ++k) chunk[k] = std::clamp<hsize_t>(dims[k], 1, 1024);
      H5Pset_chunk(plist.id, rank, chunk);
    }

    // Type and data.
    Kind kind = spec.kind;
    if (m == fixed_string || m == vlen_string) kind = Kind::text;
    if (spec.kind == Kind::text && m == other_type) kind = Kind::u8;  // a number where text belongs
    if (kind == Kind::text) {
      text_dataset(spec, space.id, plist.id, elements, m == vlen_string, chunked_unwritten);
      return;
    }
    std::vector<double> values(chunked_unwritten ? 0 : elements);
    for (std::size_t j = 0; j < values.size(); ++j) values[j] = spec.base + spec.step * static_cast<double>(j);
    if (m == poison)
      for (auto& v : values) v = poisoned(v);
    hid_t file_type = kind == Kind::f64   ? H5T_IEEE_F64LE
                      : kind == Kind::i64 ? H5T_STD_I64LE
                      : kind == Kind::i32 ? H5T_STD_I32LE
                                          : H5T_STD_U8LE;
    Id opaque{-1, H5Tclose};
    if (m == other_type && spec.kind != Kind::text) {
      switch (in_.u8() % 5) {
        case 0: file_type = H5T_IEEE_F32LE; break;
        case 1: file_type = H5T_STD_I8LE; break;
        case 2: file_type = H5T_STD_U64BE; break;
        case 3: file_type = H5T_IEEE_F64BE; break;
        default:
          opaque.id = H5Tcreate(H5T_OPAQUE, 8);
          H5Tset_tag(opaque.id, "lpbf fuzz");
          file_type = opaque.id;
      }
    }
    Id d{H5Dcreate2(file_, spec.path.c_str(), file_type, space.id, H5P_DEFAULT, plist.id, H5P_DEFAULT), H5Dclose};
    if (d.id < 0) return;
    if (!values.empty()) {
      if (opaque.id >= 0) {
        H5Dwrite(d.id, opaque.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data());
      } else if (kind == Kind::f64) {
        H5Dwrite(d.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data());
      } else {
        std::vector<std::int64_t> ints(values.size());
        for (std::size_t j = 0; j < ints.size(); ++j)
          ints[j] = m == poison ? static_cast<std::int64_t>(in_.u64()) : static_cast<std::int64_t>(values[j]);
        H5Dwrite(d.id, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, ints.data());
      }
    }
    if (spec.unit) attribute_string(d.id, "unit", spec.unit);
  }

  // A string attribute, possibly mutated. `valid` is what a good file holds.
  void attribute_string(hid_t obj, const char* name, const std::string& valid) {
    auto m = static_cast<Mutation>(in_.u8());
    if (m >= mutation_count) m = none;
    switch (m) {
      case missing: return;
      case other_type: {  // an integer where a string belongs
        const std::int64_t v = 7;
        Id space{H5Screate(H5S_SCALAR), H5Sclose};
        Id a{H5Acreate2(obj, name, H5T_STD_I64LE, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
        if (a.id >= 0) H5Awrite(a.id, H5T_NATIVE_INT64, &v);
        return;
      }
      case null_space: {
        Id type{fixed_type(4), H5Tclose};
        Id space{H5Screate(H5S_NULL), H5Sclose};
        Id a{H5Acreate2(obj, name, type.id, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
        return;
      }
      case vlen_string:
      case other_rank:
      case other_rows: {  // variable-length, or an array of several strings where one belongs
        const bool vlen = m == vlen_string || (in_.u8() & 1);
        const hsize_t n = m == vlen_string ? 1 : 2 + in_.u8() % 6;
        string_attribute(obj, name, std::vector<std::string>(n, valid), vlen, m != vlen_string);
        return;
      }
      case poison: {  // other text: empty, long, binary
        string_attribute(obj, name, {in_.text(40)}, false, false);
        return;
      }
      default: string_attribute(obj, name, {valid}, false, false);
    }
  }

  // An array of fixed-length strings (boundary, inputs), possibly mutated.
  void attribute_strings(hid_t obj, const char* name, std::vector<std::string> valid) {
    auto m = static_cast<Mutation>(in_.u8());
    if (m >= mutation_count) m = none;
    switch (m) {
      case missing: return;
      case scalar_space: string_attribute(obj, name, {valid.empty() ? "" : valid.front()}, false, false); return;
      case vlen_string: string_attribute(obj, name, valid, true, true); return;
      case other_rows: valid.resize(in_.u8() % 8, "periodic"); break;
      case poison:
        for (auto& s : valid) s = in_.text(12);
        break;
      case other_type: {
        const std::int32_t v[3] = {1, 2, 3};
        const hsize_t n = 3;
        Id space{H5Screate_simple(1, &n, nullptr), H5Sclose};
        Id a{H5Acreate2(obj, name, H5T_STD_I32LE, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
        if (a.id >= 0) H5Awrite(a.id, H5T_NATIVE_INT32, v);
        return;
      }
      default: break;
    }
    string_attribute(obj, name, valid, false, true);
  }

  // An integer array attribute (lpbf_schema_version, seed), possibly mutated.
  void attribute_ints(hid_t obj, const char* name, hid_t file_type, std::vector<std::int64_t> valid) {
    auto m = static_cast<Mutation>(in_.u8());
    if (m >= mutation_count) m = none;
    switch (m) {
      case missing: return;
      case fixed_string:
      case vlen_string: string_attribute(obj, name, {"1.1"}, m == vlen_string, false); return;
      case null_space: {
        Id space{H5Screate(H5S_NULL), H5Sclose};
        Id a{H5Acreate2(obj, name, file_type, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
        return;
      }
      case other_rows: valid.resize(in_.u8() % 5, 1); break;
      case poison:
        for (auto& v : valid) v = static_cast<std::int8_t>(in_.u8());  // other schema versions: 2.0, 0.9, -1.3
        break;
      case other_type: file_type = H5T_IEEE_F64LE; break;
      default: break;
    }
    if (valid.empty()) {
      Id space{H5Screate(H5S_NULL), H5Sclose};
      Id a{H5Acreate2(obj, name, file_type, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
      return;
    }
    const hsize_t n = valid.size();
    Id space{m == scalar_space ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), H5Sclose};
    Id a{H5Acreate2(obj, name, file_type, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
    if (a.id >= 0) H5Awrite(a.id, H5T_NATIVE_INT64, valid.data());
  }

  // A member of /particles/bed that is not a dataset: the reader must skip it.
  void odd_member(const char* path) {
    switch (in_.u8() % 4) {
      case 0: {
        Id g{H5Gcreate2(file_, path, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
        break;
      }
      case 1: {
        Id t{H5Tcopy(H5T_NATIVE_DOUBLE), H5Tclose};
        H5Tcommit2(file_, path, t.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
        break;
      }
      case 2: H5Lcreate_soft("/nowhere", file_, path, H5P_DEFAULT, H5P_DEFAULT); break;
      default: H5Lcreate_soft("/particles/bed/radius", file_, path, H5P_DEFAULT, H5P_DEFAULT); break;
    }
  }

 private:
  double poisoned(double v) {
    switch (in_.u8() % 10) {
      case 0: return std::nan("");
      case 1: return HUGE_VAL;
      case 2: return -HUGE_VAL;
      case 3: return -1.0;
      case 4: return 0.0;
      case 5: return 1e308;
      case 6: return in_.f64();
      case 7: return 4.9e-324;
      default: return v;
    }
  }

  static hid_t fixed_type(std::size_t size) {
    const hid_t t = H5Tcopy(H5T_C_S1);
    H5Tset_size(t, std::max<std::size_t>(size, 1));
    H5Tset_strpad(t, H5T_STR_NULLPAD);
    return t;
  }

  void string_attribute(hid_t obj, const char* name, const std::vector<std::string>& values, bool vlen,
                        bool array) {
    std::size_t width = 1;
    for (const auto& v : values) width = std::max(width, v.size());
    Id type{vlen ? H5Tcopy(H5T_C_S1) : fixed_type(width), H5Tclose};
    if (vlen) H5Tset_size(type.id, H5T_VARIABLE);
    const hsize_t n = values.size();
    Id space{array ? H5Screate_simple(1, &n, nullptr) : H5Screate(H5S_SCALAR), H5Sclose};
    Id a{H5Acreate2(obj, name, type.id, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
    if (a.id < 0 || values.empty()) return;
    if (vlen) {
      std::vector<const char*> ptrs;
      for (const auto& v : values) ptrs.push_back(v.c_str());
      H5Awrite(a.id, type.id, ptrs.data());
    } else {
      std::string buffer(width * values.size(), '\0');
      for (std::size_t i = 0; i < values.size(); ++i) buffer.replace(i * width, values[i].size(), values[i]);
      H5Awrite(a.id, type.id, buffer.data());
    }
  }

  void text_dataset(const Dataset& spec, hid_t space, hid_t plist, hsize_t elements, bool vlen, bool unwritten) {
    const std::string value = spec.kind == Kind::text ? spec.text : std::string("3.5");
    Id type{vlen ? H5Tcopy(H5T_C_S1) : fixed_type(value.size()), H5Tclose};
    if (vlen) H5Tset_size(type.id, H5T_VARIABLE);
    Id d{H5Dcreate2(file_, spec.path.c_str(), type.id, space, H5P_DEFAULT, plist, H5P_DEFAULT), H5Dclose};
    if (d.id < 0 || unwritten || elements == 0) return;
    if (vlen) {
      std::vector<const char*> ptrs(elements, value.c_str());
      H5Dwrite(d.id, type.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data());
    } else {
      const std::size_t width = std::max<std::size_t>(value.size(), 1);
      std::string buffer(width * elements, '\0');
      for (hsize_t i = 0; i < elements; ++i) buffer.replace(i * width, value.size(), value);
      H5Dwrite(d.id, type.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer.data());
    }
  }

  hid_t file_;
  Bytes& in_;
};

// Writes the stage file the bytes describe: a valid one for no bytes (or zeros).
void write_fuzzed_stage_file(const std::string& path, Bytes& in) {
  Id file{H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose};
  if (file.id < 0) throw std::runtime_error("fuzz_stage_file: cannot create " + path);
  StageWriter w(file.id, in);
  const hid_t root = file.id;
  const hsize_t n = in.u8() % 5;  // particles

  w.attribute_string(root, "Conventions", "H5MD-1.1 VTKHDF-1.0 lpbf-1.1");
  w.attribute_ints(root, "lpbf_schema_version", H5T_STD_I32LE, {io::schema_major, io::schema_minor});
  static const char* const stages[] = {"deposit", "scrape", "scan", "cool", "extract", "stress"};
  w.attribute_string(root, "stage", stages[in.u8() % 6]);
  for (const char* name : {"tool", "tool_version", "git_sha", "created", "command_line", "material"})
    w.attribute_string(root, name, name);
  w.attribute_strings(root, "inputs", {"e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855  in.stl"});
  w.attribute_ints(root, "seed", H5T_STD_U64LE, {42});

  w.group("/particles");
  w.group("/particles/bed");
  w.group("/particles/bed/box");
  {
    Id box{H5Gopen2(root, "/particles/bed/box", H5P_DEFAULT), H5Gclose};
    if (box.id >= 0) w.attribute_strings(box.id, "boundary", {"periodic", "periodic", "none"});
  }
  w.dataset({"/particles/bed/box/edges", Kind::f64, 3, 0, false, "m", 1e-3, 0.0, {}});
  w.dataset({"/particles/bed/box/offset", Kind::f64, 3, 0, false, "m", 0.0, 0.0, {}});
  w.dataset({"/particles/bed/position", Kind::f64, n, 3, false, "m", 1e-5, 1e-5, {}});
  w.dataset({"/particles/bed/velocity", Kind::f64, n, 3, false, "m s-1", 0.0, 0.0, {}});
  w.dataset({"/particles/bed/radius", Kind::f64, n, 0, false, "m", 2e-5, 1e-6, {}});
  w.dataset({"/particles/bed/mass", Kind::f64, n, 0, false, "kg", 2e-10, 0.0, {}});
  w.dataset({"/particles/bed/temperature", Kind::f64, n, 0, false, "K", 300.0, 10.0, {}});
  w.dataset({"/particles/bed/peak_temperature", Kind::f64, n, 0, false, "K", 300.0, 20.0, {}});
  w.dataset({"/particles/bed/id", Kind::i64, n, 0, false, nullptr, 0.0, 1.0, {}});
  w.dataset({"/particles/bed/species", Kind::i32, n, 0, false, nullptr, 0.0, 0.0, {}});
  w.dataset({"/particles/bed/layer", Kind::i32, n, 0, false, nullptr, 1.0, 0.0, {}});
  w.dataset({"/particles/bed/state", Kind::u8, n, 0, false, nullptr, 0.0, 1.0, {}});
  // Extra per-particle arrays (the stress stage's), and members that are not datasets.
  for (int k = 0, count = in.u8() % 3; k < count; ++k)
    w.dataset({"/particles/bed/extra" + std::to_string(k), Kind::f64, n, static_cast<hsize_t>(in.u8() % 4), false,
               "Pa", 1e6, 1.0, {}});
  if (in.u8() % 4 == 1) w.odd_member("/particles/bed/odd");

  w.group("/layer");
  w.dataset({"/layer/index", Kind::i64, 0, 0, true, nullptr, 1.0, 0.0, {}});
  w.dataset({"/layer/thickness", Kind::f64, 0, 0, true, "m", 3e-5, 0.0, {}});
  w.dataset({"/layer/top", Kind::f64, 0, 0, true, "m", 3e-5, 0.0, {}});
  w.dataset({"/layer/substrate_top", Kind::f64, 0, 0, true, "m", 0.0, 0.0, {}});

  const hsize_t bonds = in.u8() % 4;
  w.group("/contacts");
  w.group("/contacts/bonds");
  w.dataset({"/contacts/bonds/pairs", Kind::i64, bonds, 2, false, nullptr, 0.0, 1.0, {}});
  w.dataset({"/contacts/bonds/solidification_temperature", Kind::f64, bonds, 0, false, "K", 1700.0, 0.0, {}});

  if (in.u8() & 1) {
    const hsize_t springs = in.u8() % 4;
    w.group("/mechanics");
    w.group("/mechanics/springs");
    w.dataset({"/mechanics/springs/pairs", Kind::i64, springs, 2, false, nullptr, 0.0, 1.0, {}});
    w.dataset({"/mechanics/springs/offset", Kind::f64, springs, 0, false, "m", 0.0, 1e-9, {}});
    w.dataset({"/mechanics/springs/plastic", Kind::f64, springs, 0, false, "m", 0.0, 0.0, {}});
    w.dataset({"/mechanics/calibration", Kind::text, 0, 0, true, nullptr, 0.0, 0.0, "{\"model\": \"fuzz\"}"});
  }

  w.group("/observables");
  for (int k = 0, count = in.u8() % 3; k < count; ++k) {
    const std::string base = "/observables/obs" + std::to_string(k);
    const hsize_t samples = in.u8() % 4;
    w.group(base.c_str());
    w.dataset({base + "/step", Kind::i64, samples, 0, false, nullptr, 0.0, 1.0, {}});
    w.dataset({base + "/time", Kind::f64, samples, 0, false, "s", 0.0, 1e-3, {}});
    w.dataset({base + "/value", Kind::f64, samples, static_cast<hsize_t>(in.u8() % 3), false, "J", 1.0, 1.0, {}});
  }

  w.group("/parameters");
  w.dataset({"/parameters/config", Kind::text, 0, 0, true, nullptr, 0.0, 0.0, "[deposit]\nseed = 42\n"});
}

std::string stage_temp_path() {
  return (std::filesystem::temp_directory_path() / ("lpbf-fuzz-stage-" + std::to_string(::getpid()) + ".h5"))
      .string();
}

}  // namespace

int fuzz_stl(const std::uint8_t* data, std::size_t size) {
  geometry::StlInfo info;
  geometry::TriangleMesh mesh;
  try {
    mesh = geometry::parse_stl(as_text(data, size), 1e-3, "fuzz.stl", &info);
  } catch (const Error& e) {
    refused(e);
    return 0;
  }
  check_mesh_indices(mesh, info);
  return 0;
}

int fuzz_gcode(const std::uint8_t* data, std::size_t size) {
  const std::string_view text = as_text(data, size);
  for (const bool lenient : {false, true}) {
    io::GcodeReadOptions options;
    options.ignore_unknown = lenient;
    options.source_name = "fuzz.gcode";
    io::LaserPath path;
    try {
      path = io::parse_gcode(text, options);
    } catch (const Error& e) {
      refused(e);
      continue;
    }
    check_laser_path(path, "G-code");
    // What the writer makes of what was read must read back.
    std::string written;
    try {
      written = io::format_gcode(path, "fuzz");
    } catch (const Error& e) {
      refused(e);
      return 0;
    }
    io::LaserPath again;
    try {
      again = io::parse_gcode(written, options);
    } catch (const Error& e) {
      throw FuzzFailure(std::string("G-code: the writer's output does not read back: ") + e.what());
    }
    require(PathSummary(path).same_as(PathSummary(again)),
            "G-code: the writer's output reads back as another path (exposures, dwells or extent differ)");
    return 0;
  }
  return 0;
}

int fuzz_cli(const std::uint8_t* data, std::size_t size) {
  io::LayerGeometry geometry;
  try {
    geometry = io::parse_cli(as_text(data, size), "fuzz.cli");
  } catch (const Error& e) {
    refused(e);
    return 0;
  }
  check_geometry(geometry);
  check_laser_path(io::to_laser_path(geometry, io::BuildStyles{}), "CLI");
  return 0;
}

int fuzz_units(const std::uint8_t* data, std::size_t size) {
  const std::string_view text = as_text(data, size);
  try {
    const units::Quantity q = units::parse(text);
    require(std::isfinite(q.value), "units: parse returned a non-finite value for '" + std::string(text) + "'");
    (void)units::si_unit(q.dimension);
    (void)units::format_si(q.value, q.dimension);
  } catch (const UsageError& e) {
    refused(e);
  }
  static constexpr units::Dimension dimensions[] = {units::length, units::speed, units::power,
                                                    units::specific_heat, units::angle};
  const units::Dimension expected = dimensions[size % std::size(dimensions)];
  try {
    require(std::isfinite(units::parse_as(text, expected, "--fuzz")), "units: parse_as returned a non-finite value");
  } catch (const UsageError& e) {
    refused(e);
  }
  try {
    for (const double v : units::parse_list_as(text, expected, "--fuzz"))
      require(std::isfinite(v), "units: parse_list_as returned a non-finite value");
  } catch (const UsageError& e) {
    refused(e);
  }
  return 0;
}

int fuzz_stage_file(const std::uint8_t* data, std::size_t size) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::string path = stage_temp_path();
  struct Remove {  // also when a check below throws
    const std::string& path;
    ~Remove() { std::remove(path.c_str()); }
  } remove_at_end{path};
  {
    Bytes in(data, size);
    write_fuzzed_stage_file(path, in);
  }
  require(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL) == 0, "stage file: the generator left HDF5 objects open");
  try {
    const io::StageFile f = io::read_stage_file(path);
    f.particles.validate();
    for (const auto& [key, a] : f.point_data)
      require(a.columns > 0 && a.values.size() == f.particles.size() * a.columns,
              "stage file: extra array '" + key + "' read with the wrong size");
    for (const auto& [key, o] : f.observables)
      require(o.step.size() == o.time.size() && o.value.size() == o.time.size() * o.columns,
              "stage file: observable '" + key + "' read with inconsistent lengths");
    require(f.bonds.pairs.size() == f.bonds.solidification_temperature.size(), "stage file: bonds read unpaired");
    require(f.springs.offset.size() == f.springs.pairs.size() && f.springs.plastic.size() == f.springs.pairs.size(),
            "stage file: springs read unpaired");
    if (std::getenv("LPBF_FUZZ_VERBOSE"))
      std::fprintf(stderr, "read: %zu particles, %zu extra arrays, %zu bonds, %zu springs, %zu observables\n",
                   f.particles.size(), f.point_data.size(), f.bonds.pairs.size(), f.springs.pairs.size(),
                   f.observables.size());
  } catch (const Error& e) {
    refused(e);
  }
  require(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL) == 0, "stage file: read_stage_file left HDF5 objects open");
  try {
    (void)io::read_stage_name(path);
  } catch (const Error& e) {
    refused(e);
  }
  require(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL) == 0, "stage file: read_stage_name left HDF5 objects open");
  return 0;
}

std::span<const FuzzTarget> fuzz_targets() {
  static constexpr FuzzTarget targets[] = {{"stl", fuzz_stl},
                                           {"gcode", fuzz_gcode},
                                           {"cli", fuzz_cli},
                                           {"units", fuzz_units},
                                           {"stage_file", fuzz_stage_file}};
  return targets;
}

}  // namespace lpbf::fuzz
