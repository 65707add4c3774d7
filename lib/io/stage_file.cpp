// The stage file: H5MD 1.1 (de Buyl, Colberg & Höfling 2014, Comput. Phys. Commun. 185:1546) particles group plus
// a VTKHDF 1.0 UnstructuredGrid view of hard links, layout in docs/FORMAT.md. HDF5 C API with small RAII handles.
#include "io/stage_file.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numeric>
#include <sstream>
#include <system_error>

#include "core/atomic_file.hpp"
#include "io/hdf5_writer.hpp"
#include "core/error.hpp"

namespace fs = std::filesystem;

namespace lpbf::io {
namespace {

using hdf5::Handle;
using hdf5::Writer;

const double* flat(const std::vector<Vec3>& v) { return v.empty() ? nullptr : v.front().data(); }

constexpr std::array<const char*, 10> standard_fields{"position", "velocity", "radius", "mass", "temperature",
                                                     "peak_temperature", "id", "species", "layer", "state"};
bool is_standard_field(const std::string& key) {
  return key == "box" || std::find(standard_fields.begin(), standard_fields.end(), key) != standard_fields.end();
}

std::string conventions() {
  return "H5MD-1.1 VTKHDF-1.0 lpbf-" + std::to_string(schema_major) + "." + std::to_string(schema_minor);
}

void write_to(const fs::path& path, const std::string& name, const StageFile& f) {
  f.particles.validate();
  if (f.bonds.pairs.size() != f.bonds.solidification_temperature.size())
    throw Error(name + ": bonds and their solidification temperatures differ in number");
  for (const auto& [key, a] : f.point_data) {
    if (is_standard_field(key)) throw Error(name + ": extra particle array '" + key + "' shadows a standard field");
    if (a.columns == 0 || a.values.size() != f.particles.size() * a.columns)
      throw Error(name + ": extra particle array '" + key + "' has " + std::to_string(a.values.size()) +
                  " values, not one row per particle");
  }
  if (f.springs.offset.size() != f.springs.pairs.size() || f.springs.plastic.size() != f.springs.pairs.size())
    throw Error(name + ": springs and their offsets differ in number");
  const Writer w{name};
  Handle file(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
  if (!file.valid()) throw Error(name + ": cannot create HDF5 file");
  const hid_t root = file.get();

  // Root: conventions, schema version, stage and provenance.
  w.attr_string(root, "Conventions", conventions());
  w.attr_array(root, "lpbf_schema_version", H5T_STD_I32LE, H5T_NATIVE_INT, std::vector<int>{schema_major, schema_minor});
  w.attr_string(root, "stage", f.stage);
  w.attr_string(root, "tool", f.provenance.tool);
  w.attr_string(root, "tool_version", f.provenance.tool_version);
  w.attr_string(root, "git_sha", f.provenance.git_sha);
  w.attr_string(root, "created", f.provenance.created);
  w.attr_string(root, "command_line", f.provenance.command_line);
  w.attr_strings(root, "inputs", f.provenance.inputs);
  w.attr_array(root, "seed", H5T_STD_U64LE, H5T_NATIVE_UINT64, std::vector<std::uint64_t>{f.provenance.seed});
  w.attr_string(root, "material", f.material);

  // /h5md metadata and the units module.
  {
    Handle h5md = w.group(root, "h5md");
    w.attr_array(h5md.get(), "version", H5T_STD_I32LE, H5T_NATIVE_INT, std::vector<int>{1, 1});
    Handle author = w.group(h5md.get(), "author");
    w.attr_string(author.get(), "name", "lpbf");
    Handle creator = w.group(h5md.get(), "creator");
    w.attr_string(creator.get(), "name", f.provenance.tool.empty() ? "lpbf" : f.provenance.tool);
    w.attr_string(creator.get(), "version", f.provenance.tool_version);
    Handle modules = w.group(h5md.get(), "modules");
    Handle units = w.group(modules.get(), "units");
    w.attr_array(units.get(), "version", H5T_STD_I32LE, H5T_NATIVE_INT, std::vector<int>{1, 0});
    w.attr_string(units.get(), "system", "SI");
  }

  // /particles/bed: the particle store, one dataset per field.
  const Particles& p = f.particles;
  const hsize_t n = p.size();
  {
    Handle particles = w.group(root, "particles");
    Handle bed = w.group(particles.get(), "bed");
    {
      Handle box = w.group(bed.get(), "box");
      w.attr_array(box.get(), "dimension", H5T_STD_I32LE, H5T_NATIVE_INT, std::vector<int>{3});
      std::vector<std::string> boundary;
      for (bool periodic : f.box.periodic) boundary.push_back(periodic ? "periodic" : "none");
      w.attr_strings(box.get(), "boundary", boundary);
      const Vec3 edges = f.box.hi - f.box.lo;
      w.dataset(box.get(), "edges", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, edges.data(), 3, 0, "m");
      w.dataset(box.get(), "offset", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, f.box.lo.data(), 3, 0, "m");
    }
    std::vector<std::uint8_t> state(n);
    std::transform(p.state.begin(), p.state.end(), state.begin(), [](State s) { return static_cast<std::uint8_t>(s); });
    const hid_t g = bed.get();
    w.dataset(g, "position", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, flat(p.position), n, 3, "m");
    w.dataset(g, "velocity", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, flat(p.velocity), n, 3, "m s-1");
    w.dataset(g, "radius", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, p.radius.data(), n, 0, "m");
    w.dataset(g, "mass", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, p.mass.data(), n, 0, "kg");
    w.dataset(g, "temperature", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, p.temperature.data(), n, 0, "K");
    w.dataset(g, "peak_temperature", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, p.peak_temperature.data(), n, 0, "K");
    w.dataset(g, "id", H5T_STD_I64LE, H5T_NATIVE_INT64, p.id.data(), n, 0, nullptr);
    w.dataset(g, "species", H5T_STD_I32LE, H5T_NATIVE_INT32, p.species.data(), n, 0, nullptr);
    w.dataset(g, "layer", H5T_STD_I32LE, H5T_NATIVE_INT32, p.layer.data(), n, 0, nullptr);
    w.dataset(g, "state", H5T_STD_U8LE, H5T_NATIVE_UINT8, state.data(), n, 0, nullptr);
    Handle state_ds(H5Dopen2(g, "state", H5P_DEFAULT), H5Dclose);
    w.attr_string(state_ds.get(), "meaning", "0 powder, 1 molten, 2 consolidated, 3 substrate");
    for (const auto& [key, a] : f.point_data)
      w.dataset(g, key.c_str(), H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, a.values.data(), n, a.columns > 1 ? a.columns : 0,
                a.unit.empty() ? nullptr : a.unit.c_str());
  }

  // /layer: where the print stands.
  {
    Handle layer = w.group(root, "layer");
    w.scalar_int(layer.get(), "index", f.layer.index);
    w.scalar_double(layer.get(), "thickness", f.layer.thickness, "m");
    w.scalar_double(layer.get(), "top", f.layer.top, "m");
    w.scalar_double(layer.get(), "substrate_top", f.layer.substrate_top, "m");
  }

  // /contacts/bonds.
  {
    Handle contacts = w.group(root, "contacts");
    Handle bonds = w.group(contacts.get(), "bonds");
    const hsize_t m = f.bonds.pairs.size();
    w.dataset(bonds.get(), "pairs", H5T_STD_I64LE, H5T_NATIVE_INT64, m ? f.bonds.pairs.front().data() : nullptr, m, 2,
              nullptr);
    w.dataset(bonds.get(), "solidification_temperature", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
              f.bonds.solidification_temperature.data(), m, 0, "K");
  }

  // /mechanics: the stress stage's springs and calibration.
  if (!f.springs.pairs.empty() || !f.mechanics.empty()) {
    Handle mech = w.group(root, "mechanics");
    Handle springs = w.group(mech.get(), "springs");
    const hsize_t m = f.springs.pairs.size();
    w.dataset(springs.get(), "pairs", H5T_STD_I64LE, H5T_NATIVE_INT64, m ? f.springs.pairs.front().data() : nullptr, m,
              2, nullptr);
    w.dataset(springs.get(), "offset", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, f.springs.offset.data(), m, 0, "m");
    w.dataset(springs.get(), "plastic", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, f.springs.plastic.data(), m, 0, "m");
    w.text(mech.get(), "calibration", f.mechanics);
  }

  // /observables/<name>/{step,time,value}.
  {
    Handle observables = w.group(root, "observables");
    for (const auto& [key, obs] : f.observables) {
      const hsize_t samples = obs.time.size();
      if (obs.step.size() != samples || obs.value.size() != samples * std::max<std::size_t>(obs.columns, 1))
        throw Error(name + ": observable " + key + " has inconsistent step/time/value lengths");
      Handle g = w.group(observables.get(), key.c_str());
      w.dataset(g.get(), "step", H5T_STD_I64LE, H5T_NATIVE_INT64, obs.step.data(), samples, 0, nullptr);
      w.dataset(g.get(), "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, obs.time.data(), samples, 0, "s");
      w.dataset(g.get(), "value", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, obs.value.data(), samples,
                obs.columns > 1 ? obs.columns : 0, obs.unit.c_str());
    }
  }

  // /parameters: the effective configuration.
  {
    Handle parameters = w.group(root, "parameters");
    w.text(parameters.get(), "config", f.parameters);
    w.attr_string(parameters.get(), "format", "toml");
  }

  // /VTKHDF: UnstructuredGrid of VERTEX cells over hard links to /particles/bed.
  {
    Handle vtk = w.group(root, "VTKHDF");
    w.attr_array(vtk.get(), "Version", H5T_STD_I32LE, H5T_NATIVE_INT, std::vector<int>{1, 0});
    w.attr_string(vtk.get(), "Type", "UnstructuredGrid");
    const std::int64_t count = static_cast<std::int64_t>(n);
    for (const char* meta : {"NumberOfPoints", "NumberOfCells", "NumberOfConnectivityIds"})
      w.dataset(vtk.get(), meta, H5T_STD_I64LE, H5T_NATIVE_INT64, &count, 1, 0, nullptr);
    std::vector<std::int64_t> connectivity(n), offsets(n + 1);
    std::iota(connectivity.begin(), connectivity.end(), 0);
    std::iota(offsets.begin(), offsets.end(), 0);
    std::vector<std::uint8_t> types(n, 1);  // VTK_VERTEX
    w.dataset(vtk.get(), "Connectivity", H5T_STD_I64LE, H5T_NATIVE_INT64, connectivity.data(), n, 0, nullptr);
    w.dataset(vtk.get(), "Offsets", H5T_STD_I64LE, H5T_NATIVE_INT64, offsets.data(), n + 1, 0, nullptr);
    w.dataset(vtk.get(), "Types", H5T_STD_U8LE, H5T_NATIVE_UINT8, types.data(), n, 0, nullptr);
    w.link(root, "/particles/bed/position", "/VTKHDF/Points");
    Handle point_data = w.group(vtk.get(), "PointData");
    Handle cell_data = w.group(vtk.get(), "CellData");
    std::vector<std::string> linked(standard_fields.begin() + 1, standard_fields.end());
    for (const auto& entry : f.point_data) linked.push_back(entry.first);
    for (const auto& field : linked) {
      const std::string from = "/particles/bed/" + field;
      const std::string to = "/VTKHDF/PointData/" + field;
      w.link(root, from.c_str(), to.c_str());
    }
  }
  if (H5Fflush(root, H5F_SCOPE_GLOBAL) < 0 || !file.close()) throw Error(name + ": error closing HDF5 file");
}

// ---- reading ----

struct Reader {
  std::string file;
  hid_t root;

  [[noreturn]] void fail(const std::string& what) const { throw Error(file + ": " + what); }

  bool exists(const char* path) const { return H5Lexists(root, path, H5P_DEFAULT) > 0; }

  // The names of a group's members, in name order.
  std::vector<std::string> member_names(const char* group) const {
    Handle g(H5Gopen2(root, group, H5P_DEFAULT), H5Gclose);
    if (!g.valid()) fail(std::string("cannot open group ") + group);
    std::vector<std::string> names;
    H5Literate(
        g.get(), H5_INDEX_NAME, H5_ITER_INC, nullptr,
        [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
          static_cast<std::vector<std::string>*>(data)->push_back(name);
          return 0;
        },
        &names);
    return names;
  }

  std::string attr_string(hid_t obj, const char* name, bool required = true) const {
    if (H5Aexists(obj, name) <= 0) {
      if (required) fail(std::string("missing attribute '") + name + "'");
      return {};
    }
    Handle a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
    Handle type(H5Aget_type(a.get()), H5Tclose);
    if (H5Tget_class(type.get()) != H5T_STRING) fail(std::string("attribute '") + name + "' is not a string");
    Handle space(H5Aget_space(a.get()), H5Sclose);
    if (H5Sget_simple_extent_npoints(space.get()) != 1)
      fail(std::string("attribute '") + name + "' is not a single string");
    if (H5Tis_variable_str(type.get()) > 0) {
      Handle mem(H5Tcopy(H5T_C_S1), H5Tclose);
      H5Tset_size(mem.get(), H5T_VARIABLE);
      char* value = nullptr;
      if (H5Aread(a.get(), mem.get(), &value) < 0) fail(std::string("cannot read attribute '") + name + "'");
      std::string out = value ? value : "";
      H5free_memory(value);
      return out;
    }
    const std::size_t size = H5Tget_size(type.get());
    std::string out(size, '\0');
    if (H5Aread(a.get(), type.get(), out.data()) < 0) fail(std::string("cannot read attribute '") + name + "'");
    out.resize(std::strlen(out.c_str()));
    return out;
  }

  std::vector<std::string> attr_strings(hid_t obj, const char* name) const {
    std::vector<std::string> out;
    if (H5Aexists(obj, name) <= 0) return out;
    Handle a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
    Handle type(H5Aget_type(a.get()), H5Tclose);
    Handle space(H5Aget_space(a.get()), H5Sclose);
    const hssize_t n = H5Sget_simple_extent_npoints(space.get());
    if (n <= 0 || H5Tget_class(type.get()) != H5T_STRING || H5Tis_variable_str(type.get()) > 0) return out;
    const std::size_t width = H5Tget_size(type.get());
    std::string buffer(width * static_cast<std::size_t>(n), '\0');
    if (H5Aread(a.get(), type.get(), buffer.data()) < 0) fail(std::string("cannot read attribute '") + name + "'");
    for (hssize_t i = 0; i < n; ++i) {
      std::string s = buffer.substr(static_cast<std::size_t>(i) * width, width);
      s.resize(std::strlen(s.c_str()));
      out.push_back(s);
    }
    return out;
  }

  template <class T>
  std::vector<T> attr_array(hid_t obj, const char* name, hid_t mem_type) const {
    if (H5Aexists(obj, name) <= 0) fail(std::string("missing attribute '") + name + "'");
    Handle a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
    Handle space(H5Aget_space(a.get()), H5Sclose);
    const hssize_t n = H5Sget_simple_extent_npoints(space.get());
    std::vector<T> out(static_cast<std::size_t>(std::max<hssize_t>(n, 0)));
    if (n <= 0 || H5Aread(a.get(), mem_type, out.data()) < 0)
      fail(std::string("cannot read attribute '") + name + "'");
    return out;
  }

  // Reads a dataset of `rows` x `cols` into out (resized); checks the shape.
  template <class T>
  void dataset(const std::string& path, hid_t mem_type, std::vector<T>& out, hsize_t cols, hsize_t* rows_out) const {
    if (!exists(path.c_str())) fail("missing dataset " + path);
    Handle d(H5Dopen2(root, path.c_str(), H5P_DEFAULT), H5Dclose);
    if (!d.valid()) fail("cannot open dataset " + path);
    Handle space(H5Dget_space(d.get()), H5Sclose);
    const int rank = H5Sget_simple_extent_ndims(space.get());
    hsize_t dims[2] = {0, 0};
    if (rank < 0 || rank > 2) fail("dataset " + path + " has rank " + std::to_string(rank));
    H5Sget_simple_extent_dims(space.get(), dims, nullptr);
    const hsize_t want_rank = cols == 0 ? 1 : 2;
    if (static_cast<hsize_t>(rank) != want_rank || (cols != 0 && dims[1] != cols))
      fail("dataset " + path + " has the wrong shape");
    const hsize_t rows = dims[0];
    // A corrupt file can declare far more rows than it stores (chunks never written read as fill values): refuse
    // what the file could not hold even at deflate's best ratio (about 1000:1) instead of allocating it.
    hsize_t file_size = 0;
    H5Fget_filesize(root, &file_size);
    const hsize_t limit = (1100 * file_size + (hsize_t{64} << 20)) / H5Tget_size(mem_type);  // elements
    if (std::max<hsize_t>(cols, 1) > limit || rows > limit / std::max<hsize_t>(cols, 1))
      fail("dataset " + path + " declares " + std::to_string(rows) + " x " + std::to_string(std::max<hsize_t>(cols, 1)) +
           " values, more than the file can hold (corrupt?)");
    out.resize(static_cast<std::size_t>(rows * std::max<hsize_t>(cols, 1)));
    if (rows > 0 && H5Dread(d.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
      fail("cannot read dataset " + path + " (file truncated or corrupt?)");
    if (rows_out) *rows_out = rows;
  }

  std::string dataset_unit(const std::string& path) const {
    Handle d(H5Dopen2(root, path.c_str(), H5P_DEFAULT), H5Dclose);
    return d.valid() ? attr_string(d.get(), "unit", false) : std::string();
  }

  // A value read into one variable must be one element (scalar, or an array of one): HDF5 writes them all.
  void require_single(hid_t dataset, const std::string& path) const {
    Handle space(H5Dget_space(dataset), H5Sclose);
    const hssize_t n = H5Sget_simple_extent_npoints(space.get());
    if (n != 1) fail("dataset " + path + " holds " + std::to_string(n) + " values, not one");
  }

  double scalar_double(const std::string& path) const {
    std::vector<double> v;
    if (!exists(path.c_str())) fail("missing dataset " + path);
    Handle d(H5Dopen2(root, path.c_str(), H5P_DEFAULT), H5Dclose);
    if (!d.valid()) fail("cannot open dataset " + path);
    require_single(d.get(), path);
    double value = 0.0;
    if (H5Dread(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, &value) < 0)
      fail("cannot read " + path);
    return value;
  }

  std::int64_t scalar_int(const std::string& path) const {
    if (!exists(path.c_str())) fail("missing dataset " + path);
    Handle d(H5Dopen2(root, path.c_str(), H5P_DEFAULT), H5Dclose);
    if (!d.valid()) fail("cannot open dataset " + path);
    require_single(d.get(), path);
    std::int64_t value = 0;
    if (H5Dread(d.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, &value) < 0)
      fail("cannot read " + path);
    return value;
  }

  std::string text(const std::string& path) const {
    if (!exists(path.c_str())) return {};
    Handle d(H5Dopen2(root, path.c_str(), H5P_DEFAULT), H5Dclose);
    if (!d.valid()) fail("cannot open dataset " + path);
    Handle type(H5Dget_type(d.get()), H5Tclose);
    if (H5Tget_class(type.get()) != H5T_STRING) fail(path + " is not text");
    require_single(d.get(), path);
    if (H5Tis_variable_str(type.get()) > 0) {
      Handle mem(H5Tcopy(H5T_C_S1), H5Tclose);
      H5Tset_size(mem.get(), H5T_VARIABLE);
      char* value = nullptr;
      if (H5Dread(d.get(), mem.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, &value) < 0) fail("cannot read " + path);
      std::string out = value ? value : "";
      H5free_memory(value);
      return out;
    }
    std::string out(H5Tget_size(type.get()), '\0');
    if (H5Dread(d.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) fail("cannot read " + path);
    out.resize(std::strlen(out.c_str()));
    return out;
  }
};

// Opens a stage file for reading with the checks every reader needs; returns the file handle.
Handle open_checked(const fs::path& path) {
  const std::string name = path.string();
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(name + ": no such file");
  if (fs::is_directory(path, ec)) throw Error(name + ": is a directory");
  if (fs::file_size(path, ec) == 0) throw Error(name + ": file is empty");
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw Error(name + ": cannot open (permission denied?)");
  }
  if (H5Fis_hdf5(path.c_str()) <= 0) throw Error(name + ": not an HDF5 file (or its superblock is damaged)");
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!file.valid()) throw Error(name + ": cannot open as HDF5 (file truncated or corrupt)");
  const Reader r{name, file.get()};
  const std::string conv = r.attr_string(file.get(), "Conventions", false);
  if (conv.find("lpbf-") == std::string::npos || H5Aexists(file.get(), "lpbf_schema_version") <= 0)
    throw Error(name + ": not an lpbf stage file (HDF5 without the lpbf schema: no 'lpbf-' in its Conventions "
                       "attribute)");
  const auto version = r.attr_array<int>(file.get(), "lpbf_schema_version", H5T_NATIVE_INT);
  if (version.size() != 2) throw Error(name + ": malformed lpbf_schema_version attribute");
  if (version[0] > schema_major)
    throw Error(name + ": written with lpbf schema " + std::to_string(version[0]) + "." + std::to_string(version[1]) +
                ", newer than this lpbf reads (" + std::to_string(schema_major) + "." + std::to_string(schema_minor) +
                "); update lpbf");
  if (version[0] < schema_major)
    throw Error(name + ": written with the older lpbf schema " + std::to_string(version[0]) + "." +
                std::to_string(version[1]) + ", which this lpbf no longer reads");
  return file;
}

}  // namespace

void write_stage_file(const fs::path& path, const StageFile& file) {
  AtomicFile out(path);
  write_to(out.temp_path(), path.string(), file);
  out.commit();
}

std::string read_stage_name(const fs::path& path) {
  Handle file = open_checked(path);
  return Reader{path.string(), file.get()}.attr_string(file.get(), "stage");
}

StageFile read_stage_file(const fs::path& path) {
  Handle file = open_checked(path);
  const Reader r{path.string(), file.get()};
  const hid_t root = file.get();
  StageFile f;
  const auto version = r.attr_array<int>(root, "lpbf_schema_version", H5T_NATIVE_INT);
  f.schema_version = {version[0], version[1]};
  f.stage = r.attr_string(root, "stage");
  f.provenance.tool = r.attr_string(root, "tool", false);
  f.provenance.tool_version = r.attr_string(root, "tool_version", false);
  f.provenance.git_sha = r.attr_string(root, "git_sha", false);
  f.provenance.created = r.attr_string(root, "created", false);
  f.provenance.command_line = r.attr_string(root, "command_line", false);
  f.provenance.inputs = r.attr_strings(root, "inputs");
  if (H5Aexists(root, "seed") > 0) f.provenance.seed = r.attr_array<std::uint64_t>(root, "seed", H5T_NATIVE_UINT64)[0];
  f.material = r.attr_string(root, "material", false);

  // Box.
  {
    std::vector<double> edges, offset;
    r.dataset("/particles/bed/box/edges", H5T_NATIVE_DOUBLE, edges, 0, nullptr);
    if (r.exists("/particles/bed/box/offset"))
      r.dataset("/particles/bed/box/offset", H5T_NATIVE_DOUBLE, offset, 0, nullptr);
    else
      offset.assign(3, 0.0);
    if (edges.size() != 3 || offset.size() != 3) r.fail("box edges/offset must have 3 entries");
    Handle box(H5Gopen2(root, "/particles/bed/box", H5P_DEFAULT), H5Gclose);
    const auto boundary = r.attr_strings(box.get(), "boundary");
    if (boundary.size() != 3) r.fail("box boundary must have 3 entries");
    for (int k = 0; k < 3; ++k) {
      f.box.lo[k] = offset[k];
      f.box.hi[k] = offset[k] + edges[k];
      f.box.periodic[k] = boundary[k] == "periodic";
    }
  }

  // Particles.
  Particles& p = f.particles;
  hsize_t n = 0, rows = 0;  // rows: of the bond and observable datasets below
  std::vector<double> xyz;
  r.dataset("/particles/bed/position", H5T_NATIVE_DOUBLE, xyz, 3, &n);
  p.position.resize(n);
  for (hsize_t i = 0; i < n; ++i) p.position[i] = Vec3(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
  // Every other field: read, and check it has one row per particle.
  auto field = [&](const char* name, hid_t mem_type, auto& out, hsize_t cols) {
    hsize_t got = 0;
    r.dataset(std::string("/particles/bed/") + name, mem_type, out, cols, &got);
    if (got != n)
      r.fail(std::string("dataset /particles/bed/") + name + " has " + std::to_string(got) + " rows, position has " +
             std::to_string(n));
  };
  field("velocity", H5T_NATIVE_DOUBLE, xyz, 3);
  p.velocity.resize(n);
  for (hsize_t i = 0; i < n; ++i) p.velocity[i] = Vec3(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
  field("radius", H5T_NATIVE_DOUBLE, p.radius, 0);
  field("mass", H5T_NATIVE_DOUBLE, p.mass, 0);
  field("temperature", H5T_NATIVE_DOUBLE, p.temperature, 0);
  field("peak_temperature", H5T_NATIVE_DOUBLE, p.peak_temperature, 0);
  field("id", H5T_NATIVE_INT64, p.id, 0);
  field("species", H5T_NATIVE_INT32, p.species, 0);
  field("layer", H5T_NATIVE_INT32, p.layer, 0);
  std::vector<std::uint8_t> state;
  field("state", H5T_NATIVE_UINT8, state, 0);
  p.state.resize(n);
  for (hsize_t i = 0; i < n; ++i) {
    if (state[i] > 3) r.fail("particle " + std::to_string(p.id[i]) + " has unknown state " + std::to_string(state[i]));
    p.state[i] = static_cast<State>(state[i]);
  }
  if (r.dataset_unit("/particles/bed/position") != "m") r.fail("/particles/bed/position is not in metres");
  if (r.dataset_unit("/particles/bed/temperature") != "K") r.fail("/particles/bed/temperature is not in kelvin");
  try {
    p.validate();
  } catch (const Error& e) {
    r.fail(e.what());
  }

  // Layer.
  f.layer.index = static_cast<std::int32_t>(r.scalar_int("/layer/index"));
  f.layer.thickness = r.scalar_double("/layer/thickness");
  f.layer.top = r.scalar_double("/layer/top");
  f.layer.substrate_top = r.scalar_double("/layer/substrate_top");

  // Bonds.
  if (r.exists("/contacts") && r.exists("/contacts/bonds")) {
    std::vector<std::int64_t> pairs;
    hsize_t m = 0;
    r.dataset("/contacts/bonds/pairs", H5T_NATIVE_INT64, pairs, 2, &m);
    f.bonds.pairs.resize(m);
    for (hsize_t i = 0; i < m; ++i) f.bonds.pairs[i] = {pairs[2 * i], pairs[2 * i + 1]};
    r.dataset("/contacts/bonds/solidification_temperature", H5T_NATIVE_DOUBLE, f.bonds.solidification_temperature, 0,
              &rows);
    if (rows != m) r.fail("bond pairs and solidification temperatures differ in number");
  }

  // Extra per-particle arrays: every other dataset under /particles/bed with one row per particle.
  {
    for (const auto& key : r.member_names("/particles/bed")) {
      if (is_standard_field(key)) continue;
      const std::string path = "/particles/bed/" + key;
      {
        Handle obj(H5Oopen(root, path.c_str(), H5P_DEFAULT), H5Oclose);
        if (!obj.valid() || H5Iget_type(obj.get()) != H5I_DATASET) continue;
      }
      Handle d(H5Dopen2(root, path.c_str(), H5P_DEFAULT), H5Dclose);
      Handle space(H5Dget_space(d.get()), H5Sclose);
      hsize_t dims[2] = {0, 0};
      const int rank = H5Sget_simple_extent_ndims(space.get());
      if (rank < 1 || rank > 2) continue;
      H5Sget_simple_extent_dims(space.get(), dims, nullptr);
      if (dims[0] != n) r.fail("dataset " + path + " has " + std::to_string(dims[0]) + " rows, position has " + std::to_string(n));
      PointArray a;
      a.columns = rank == 2 ? dims[1] : 1;
      r.dataset(path, H5T_NATIVE_DOUBLE, a.values, rank == 2 ? dims[1] : 0, nullptr);
      for (double v : a.values)
        if (!std::isfinite(v)) r.fail("dataset " + path + " holds a value that is not finite");
      a.unit = r.dataset_unit(path);
      f.point_data.emplace(key, std::move(a));
    }
  }

  // The stress stage's state.
  if (r.exists("/mechanics") && r.exists("/mechanics/springs")) {
    std::vector<std::int64_t> pairs;
    hsize_t m = 0;
    r.dataset("/mechanics/springs/pairs", H5T_NATIVE_INT64, pairs, 2, &m);
    f.springs.pairs.resize(m);
    for (hsize_t i = 0; i < m; ++i) f.springs.pairs[i] = {pairs[2 * i], pairs[2 * i + 1]};
    r.dataset("/mechanics/springs/offset", H5T_NATIVE_DOUBLE, f.springs.offset, 0, &rows);
    if (rows != m) r.fail("springs and their offsets differ in number");
    r.dataset("/mechanics/springs/plastic", H5T_NATIVE_DOUBLE, f.springs.plastic, 0, &rows);
    if (rows != m) r.fail("springs and their plastic elongations differ in number");
    for (std::size_t i = 0; i < m; ++i)
      if (!std::isfinite(f.springs.offset[i]) || !std::isfinite(f.springs.plastic[i]))
        r.fail("spring " + std::to_string(i) + " has a rest offset that is not finite");
    f.mechanics = r.text("/mechanics/calibration");
  }

  // Observables.
  if (r.exists("/observables")) {
    for (const auto& key : r.member_names("/observables")) {
      const std::string base = "/observables/" + key;
      Observable o;
      hsize_t samples = 0;
      r.dataset(base + "/step", H5T_NATIVE_INT64, o.step, 0, &samples);
      r.dataset(base + "/time", H5T_NATIVE_DOUBLE, o.time, 0, &rows);
      if (rows != samples) r.fail("observable " + key + ": step and time differ in length");
      Handle d(H5Dopen2(root, (base + "/value").c_str(), H5P_DEFAULT), H5Dclose);
      if (!d.valid()) r.fail("observable " + key + " has no value dataset");
      Handle space(H5Dget_space(d.get()), H5Sclose);
      hsize_t dims[2] = {0, 0};
      const int rank = H5Sget_simple_extent_ndims(space.get());
      H5Sget_simple_extent_dims(space.get(), dims, nullptr);
      o.columns = rank == 2 ? dims[1] : 1;
      r.dataset(base + "/value", H5T_NATIVE_DOUBLE, o.value, rank == 2 ? dims[1] : 0, &rows);
      if (rows != samples) r.fail("observable " + key + ": value and time differ in length");
      o.unit = r.dataset_unit(base + "/value");
      f.observables.emplace(key, std::move(o));
    }
  }
  f.parameters = r.text("/parameters/config");
  return f;
}

}  // namespace lpbf::io
