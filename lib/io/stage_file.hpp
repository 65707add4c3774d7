// The file between stages (docs/FORMAT.md): one HDF5 file per stage snapshot that is at once an H5MD 1.1
// particle file and a VTKHDF 1.0 UnstructuredGrid of VERTEX cells, so ParaView/VTK 9.1 open it directly.
// /VTKHDF/Points and /VTKHDF/PointData/* are hard links to /particles/bed/*: nothing is stored twice.
// This module (lib/io/stage_file.cpp) is the only code that knows the layout; readers check the schema major
// version and refuse files from a newer schema or from other programs with a message naming the file.
#pragma once
#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "particles/particles.hpp"

namespace lpbf::io {

inline constexpr int schema_major = 1;
inline constexpr int schema_minor = 1;  // 1.1: /particles/bed extra arrays, /mechanics

struct Provenance {
  std::string tool;          // "lpbf-deposit"
  std::string tool_version;  // "0.1.0"
  std::string git_sha;
  std::string created;       // ISO-8601 UTC
  std::string command_line;
  std::vector<std::string> inputs;  // one entry per input: "<sha256>  <path>" (sha256sum's format)
  std::uint64_t seed = 0;
};

struct Box {
  Vec3 lo = Vec3::Zero();  // m
  Vec3 hi = Vec3::Zero();  // m
  std::array<bool, 3> periodic{false, false, false};
};

// Where the print stands: which layer the bed holds and where its top is, so the next stage knows.
struct LayerInfo {
  std::int32_t index = 0;     // 1-based layer index of the most recent powder layer (0: substrate only)
  double thickness = 0.0;     // m
  double top = 0.0;           // m, z of the top of the current layer (scrape height)
  double substrate_top = 0.0; // m, z of the substrate's top surface
};

// Solid bonds between consolidated particles (by id), with the temperature at which each bond formed
// (solidified): the stress-free temperature for the stress stage.
struct Bonds {
  std::vector<std::array<std::int64_t, 2>> pairs;
  std::vector<double> solidification_temperature;  // K
};

// An extra per-particle array a stage adds (the stress stage: stress, von_mises, displacement, plastic_strain):
// float64[N] (columns = 1) or float64[N, columns] under /particles/bed/<name>, linked under /VTKHDF/PointData so
// ParaView colours by it. Row i belongs to particle i. Stages that add or remove particles do not carry them.
struct PointArray {
  std::size_t columns = 1;
  std::string unit;  // "" for none
  std::vector<double> values;  // row-major [N, columns]
};

// The stress stage's state, carried from one layer's stress analysis to the next (/mechanics): the springs between
// particles (by id) with their inelastic rest offsets, and the model's calibration.
struct Springs {
  std::vector<std::array<std::int64_t, 2>> pairs;
  std::vector<double> offset;   // m, stress-free elongation set when the spring was born (the part had moved)
  std::vector<double> plastic;  // m, plastic elongation accumulated since
};

// A history: value has `columns` entries per sample (H5MD observable /observables/<name>/{step,time,value}).
struct Observable {
  std::vector<std::int64_t> step;
  std::vector<double> time;   // s
  std::vector<double> value;  // row-major [samples, columns]
  std::size_t columns = 1;
  std::string unit;
};

struct StageFile {
  std::string stage;  // the stage that wrote it: "deposit", "scrape", "scan", "cool", "extract", ...
  Provenance provenance;
  Box box;
  LayerInfo layer;
  Particles particles;
  Bonds bonds;
  std::map<std::string, Observable> observables;
  std::map<std::string, PointArray> point_data;  // extra per-particle arrays (see PointArray)
  Springs springs;                               // stress stage only
  std::string mechanics;                         // stress stage only: the model's calibration, JSON
  std::string parameters;  // the effective configuration of the writing tool, TOML
  std::string material;    // name of the material in data/materials (e.g. "316L")
  std::array<int, 2> schema_version{schema_major, schema_minor};  // as read from the file
};

// Writes atomically (temporary name in the same directory, then rename). Throws lpbf::Error.
void write_stage_file(const std::filesystem::path& path, const StageFile& file);

// Throws lpbf::Error naming the file and the problem: missing, empty, not HDF5, truncated, not an lpbf
// file, newer schema major version, inconsistent fields.
StageFile read_stage_file(const std::filesystem::path& path);

// The stage a file was written by, read from its attributes alone (cheap check for pipelines).
std::string read_stage_name(const std::filesystem::path& path);

}  // namespace lpbf::io
