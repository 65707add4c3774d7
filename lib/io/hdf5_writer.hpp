// HDF5 helpers shared by the writers of lib/io (stage files, scan-vector files): an RAII handle and a writer of
// groups, attributes and chunked/compressed datasets that turns every failure into an lpbf::Error naming the file.
// Internal to lib/io, the only code that includes HDF5.
#pragma once
#include <hdf5.h>
#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "core/error.hpp"

namespace lpbf::io::hdf5 {

// RAII for an HDF5 identifier; the closer is chosen per kind.
class Handle {
 public:
  Handle() = default;
  Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  Handle(Handle&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
  Handle& operator=(Handle&& o) noexcept {
    std::swap(id_, o.id_);
    std::swap(close_, o.close_);
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() {
    if (id_ >= 0 && close_) close_(id_);
  }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  // Closes now and reports failure (a failed close fails the write, as GDAL does).
  bool close() {
    herr_t status = 0;
    if (id_ >= 0 && close_) status = close_(id_);
    id_ = -1;
    return status >= 0;
  }

 private:
  hid_t id_ = -1;
  herr_t (*close_)(hid_t) = nullptr;
};

// Silences HDF5's own error printing for the lifetime of the process: every failure here becomes an lpbf::Error.
struct SilenceHdf5 {
  SilenceHdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }
};
inline const SilenceHdf5 silence_hdf5;

// Whether a dataset of `count` values of `size` bytes is worth HDF5's shuffle + deflate filters: when three samples
// of it (its start, middle and end, 4,096 values each), byte-shuffled as the filter does, deflate to at most 2/3 of
// their size at zlib's fastest level. Measured on the print's layer-6 bed (docs/FORMAT.md, "Compression"): its
// float64 fields (positions, temperatures, masses, radii) deflate only 1.2-1.7:1 and took 80 % of the writing's
// deflate time; the integer, state and constant fields deflate 4-800:1 in a few ms.
inline bool worth_deflating(const void* data, std::size_t count, std::size_t size) {
  constexpr std::size_t sample = 4096;
  if (count == 0 || size == 0) return false;
  if (count <= 3 * sample || size == 1) return true;  // small, or bytes: deflating costs nothing worth saving
  const auto* bytes = static_cast<const unsigned char*>(data);
  std::vector<unsigned char> shuffled(3 * sample * size);
  std::size_t at = 0;
  for (const std::size_t first : {std::size_t{0}, (count - sample) / 2, count - sample})
    for (std::size_t b = 0; b < size; ++b)
      for (std::size_t e = 0; e < sample; ++e) shuffled[at++] = bytes[(first + e) * size + b];
  uLongf packed = compressBound(static_cast<uLong>(shuffled.size()));
  std::vector<unsigned char> out(packed);
  if (compress2(out.data(), &packed, shuffled.data(), static_cast<uLong>(shuffled.size()), 1) != Z_OK) return true;
  return 3 * packed <= 2 * shuffled.size();
}

struct Writer {
  std::string file;  // for messages

  [[noreturn]] void fail(const std::string& what) const { throw Error(file + ": cannot write " + what); }

  Handle group(hid_t parent, const char* name) const {
    Handle g(H5Gcreate2(parent, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    if (!g.valid()) fail(std::string("group ") + name);
    return g;
  }

  void attr_string(hid_t obj, const char* name, const std::string& value) const {
    Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type.get(), std::max<std::size_t>(value.size(), 1));
    H5Tset_strpad(type.get(), H5T_STR_NULLPAD);
    Handle space(H5Screate(H5S_SCALAR), H5Sclose);
    Handle a(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    std::string padded = value.empty() ? std::string(1, '\0') : value;
    if (!a.valid() || H5Awrite(a.get(), type.get(), padded.data()) < 0) fail(std::string("attribute ") + name);
  }

  void attr_strings(hid_t obj, const char* name, const std::vector<std::string>& values) const {
    std::size_t width = 1;
    for (const auto& v : values) width = std::max(width, v.size());
    std::string buffer(width * std::max<std::size_t>(values.size(), 1), '\0');
    for (std::size_t i = 0; i < values.size(); ++i) std::memcpy(buffer.data() + i * width, values[i].data(), values[i].size());
    Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type.get(), width);
    H5Tset_strpad(type.get(), H5T_STR_NULLPAD);
    hsize_t n = values.size();
    Handle space(n == 0 ? H5Screate(H5S_NULL) : H5Screate_simple(1, &n, nullptr), H5Sclose);
    Handle a(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    if (!a.valid() || (n > 0 && H5Awrite(a.get(), type.get(), buffer.data()) < 0))
      fail(std::string("attribute ") + name);
  }

  template <class T>
  void attr_array(hid_t obj, const char* name, hid_t file_type, hid_t mem_type, const std::vector<T>& values) const {
    hsize_t n = values.size();
    Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose);
    Handle a(H5Acreate2(obj, name, file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    if (!a.valid() || H5Awrite(a.get(), mem_type, values.data()) < 0) fail(std::string("attribute ") + name);
  }

  // A dataset of `rows` x `cols` (cols = 0: rank 1), chunked when non-empty, and shuffled + deflated (level 4)
  // when it pays: see worth_deflating.
  void dataset(hid_t parent, const char* name, hid_t file_type, hid_t mem_type, const void* data, hsize_t rows,
               hsize_t cols, const char* unit) const {
    hsize_t dims[2] = {rows, cols};
    const int rank = cols == 0 ? 1 : 2;
    Handle space(H5Screate_simple(rank, dims, nullptr), H5Sclose);
    Handle plist(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    if (rows > 0) {
      hsize_t chunk[2] = {std::min<hsize_t>(rows, 65536), cols};
      H5Pset_chunk(plist.get(), rank, chunk);
      if (worth_deflating(data, rows * std::max<hsize_t>(cols, 1), H5Tget_size(mem_type))) {
        H5Pset_shuffle(plist.get());
        H5Pset_deflate(plist.get(), 4);
      }
    }
    Handle d(H5Dcreate2(parent, name, file_type, space.get(), H5P_DEFAULT, plist.get(), H5P_DEFAULT), H5Dclose);
    if (!d.valid()) fail(std::string("dataset ") + name);
    if (rows > 0 && H5Dwrite(d.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
      fail(std::string("dataset ") + name);
    if (unit) attr_string(d.get(), "unit", unit);
  }

  void scalar_double(hid_t parent, const char* name, double value, const char* unit) const {
    Handle space(H5Screate(H5S_SCALAR), H5Sclose);
    Handle d(H5Dcreate2(parent, name, H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
    if (!d.valid() || H5Dwrite(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, &value) < 0)
      fail(std::string("dataset ") + name);
    if (unit) attr_string(d.get(), "unit", unit);
  }

  void scalar_int(hid_t parent, const char* name, std::int64_t value) const {
    Handle space(H5Screate(H5S_SCALAR), H5Sclose);
    Handle d(H5Dcreate2(parent, name, H5T_STD_I64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
    if (!d.valid() || H5Dwrite(d.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, &value) < 0)
      fail(std::string("dataset ") + name);
  }

  void text(hid_t parent, const char* name, const std::string& value) const {
    Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type.get(), std::max<std::size_t>(value.size(), 1));
    H5Tset_strpad(type.get(), H5T_STR_NULLPAD);
    Handle space(H5Screate(H5S_SCALAR), H5Sclose);
    Handle d(H5Dcreate2(parent, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
    std::string padded = value.empty() ? std::string(1, '\0') : value;
    if (!d.valid() || H5Dwrite(d.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, padded.data()) < 0)
      fail(std::string("dataset ") + name);
  }

  void link(hid_t file, const char* from, const char* to) const {
    if (H5Lcreate_hard(file, from, file, to, H5P_DEFAULT, H5P_DEFAULT) < 0) fail(std::string("link ") + to);
  }
};

}  // namespace lpbf::io::hdf5
