// The stage file: every field round-trips; VTK's own vtkHDFReader opens it; bad files are refused by name.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <vtkDataArray.h>
#include <vtkHDFReader.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkUnstructuredGrid.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "core/error.hpp"
#include "io/stage_file.hpp"
#include "support/test_support.hpp"

using lpbf::State;
using lpbf::Vec3;
namespace io = lpbf::io;

namespace {

io::StageFile sample_file(std::size_t n) {
  io::StageFile f;
  f.stage = "scan";
  f.material = "316L";
  f.provenance = {"lpbf-test", "0.1.0", "abc123", "2026-12-14T10:00:00Z", "lpbf-test --x 'a b'",
                  {"e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855  in.vtkhdf"}, 42};
  f.box.lo = Vec3(-1e-3, -1e-3, -1e-4);
  f.box.hi = Vec3(1e-3, 1e-3, 5e-4);
  f.box.periodic = {true, true, false};
  f.layer = {3, 1e-4, 3e-4, 0.0};
  for (std::size_t i = 0; i < n; ++i) {
    const double s = static_cast<double>(i);
    f.particles.add(Vec3(1e-5 * s, -2e-5 * s, 3e-6 * s), 1e-5 + 1e-8 * s, 1e-10 * (1 + s), 300.0 + s,
                    static_cast<State>(i % 4), static_cast<std::int64_t>(1000 + i), static_cast<std::int32_t>(i % 5),
                    static_cast<std::int32_t>(i % 2));
    f.particles.velocity.back() = Vec3(s, -s, 0.5 * s);
    f.particles.peak_temperature.back() = 2000.0 + s;
  }
  f.bonds.pairs = {{1000, 1001}, {1001, 1002}};
  f.bonds.solidification_temperature = {1675.0, 1690.5};
  io::Observable tmax;
  tmax.step = {0, 10, 20};
  tmax.time = {0.0, 1e-5, 2e-5};
  tmax.value = {303.0, 1500.0, 2500.0};
  tmax.unit = "K";
  f.observables["max_temperature"] = tmax;
  io::Observable probes;
  probes.step = {0, 1};
  probes.time = {0.0, 1e-6};
  probes.value = {303.0, 304.0, 305.0, 306.0};
  probes.columns = 2;
  probes.unit = "K";
  f.observables["probe_temperature"] = probes;
  f.parameters = "power = \"45W\"\nspeed = \"0.12m/s\"\n";
  return f;
}

void write_plain_hdf5(const std::filesystem::path& path) {
  hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  hsize_t n = 4;
  hid_t space = H5Screate_simple(1, &n, nullptr);
  hid_t d = H5Dcreate2(file, "data", H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  double v[4] = {1, 2, 3, 4};
  H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v);
  H5Dclose(d);
  H5Sclose(space);
  H5Fclose(file);
}

void set_schema_major(const std::filesystem::path& path, int major) {
  hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  hid_t a = H5Aopen(file, "lpbf_schema_version", H5P_DEFAULT);
  int v[2] = {major, 0};
  H5Awrite(a, H5T_NATIVE_INT, v);
  H5Aclose(a);
  H5Fclose(file);
}

std::string error_of(const std::filesystem::path& path) {
  try {
    io::read_stage_file(path);
  } catch (const lpbf::Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(StageFile, EveryFieldRoundTrips) {
  lpbf::test::TempDir dir;
  const auto path = dir / "bed.vtkhdf";
  const auto written = sample_file(257);
  io::write_stage_file(path, written);
  const auto read = io::read_stage_file(path);

  EXPECT_EQ(read.stage, written.stage);
  EXPECT_EQ(read.material, written.material);
  EXPECT_EQ(read.schema_version[0], io::schema_major);
  EXPECT_EQ(read.provenance.tool, written.provenance.tool);
  EXPECT_EQ(read.provenance.tool_version, written.provenance.tool_version);
  EXPECT_EQ(read.provenance.git_sha, written.provenance.git_sha);
  EXPECT_EQ(read.provenance.created, written.provenance.created);
  EXPECT_EQ(read.provenance.command_line, written.provenance.command_line);
  EXPECT_EQ(read.provenance.inputs, written.provenance.inputs);
  EXPECT_EQ(read.provenance.seed, written.provenance.seed);
  EXPECT_EQ(read.box.lo, written.box.lo);
  EXPECT_NEAR((read.box.hi - written.box.hi).norm(), 0.0, 1e-18);
  EXPECT_EQ(read.box.periodic, written.box.periodic);
  EXPECT_EQ(read.layer.index, written.layer.index);
  EXPECT_DOUBLE_EQ(read.layer.thickness, written.layer.thickness);
  EXPECT_DOUBLE_EQ(read.layer.top, written.layer.top);
  EXPECT_DOUBLE_EQ(read.layer.substrate_top, written.layer.substrate_top);

  const auto& a = written.particles;
  const auto& b = read.particles;
  ASSERT_EQ(b.size(), a.size());
  EXPECT_EQ(b.position, a.position);
  EXPECT_EQ(b.velocity, a.velocity);
  EXPECT_EQ(b.radius, a.radius);
  EXPECT_EQ(b.mass, a.mass);
  EXPECT_EQ(b.temperature, a.temperature);
  EXPECT_EQ(b.peak_temperature, a.peak_temperature);
  EXPECT_EQ(b.id, a.id);
  EXPECT_EQ(b.species, a.species);
  EXPECT_EQ(b.layer, a.layer);
  EXPECT_EQ(b.state, a.state);

  EXPECT_EQ(read.bonds.pairs, written.bonds.pairs);
  EXPECT_EQ(read.bonds.solidification_temperature, written.bonds.solidification_temperature);
  ASSERT_EQ(read.observables.size(), 2u);
  for (const auto& [name, o] : written.observables) {
    const auto& r = read.observables.at(name);
    EXPECT_EQ(r.step, o.step) << name;
    EXPECT_EQ(r.time, o.time) << name;
    EXPECT_EQ(r.value, o.value) << name;
    EXPECT_EQ(r.columns, o.columns) << name;
    EXPECT_EQ(r.unit, o.unit) << name;
  }
  EXPECT_EQ(read.parameters, written.parameters);
  EXPECT_EQ(io::read_stage_name(path), "scan");
}

TEST(StageFile, EmptyBedRoundTrips) {
  lpbf::test::TempDir dir;
  io::StageFile f;
  f.stage = "deposit";
  io::write_stage_file(dir / "empty.vtkhdf", f);
  const auto read = io::read_stage_file(dir / "empty.vtkhdf");
  EXPECT_EQ(read.particles.size(), 0u);
  EXPECT_TRUE(read.parameters.empty());
}

TEST(StageFile, VtkHdfReaderSeesPointsAndTemperature) {
  lpbf::test::TempDir dir;
  const auto path = dir / "bed.vtkhdf";
  const auto written = sample_file(123);
  io::write_stage_file(path, written);
  vtkNew<vtkHDFReader> reader;
  ASSERT_TRUE(reader->CanReadFile(path.c_str()));
  reader->SetFileName(path.c_str());
  reader->Update();
  auto* grid = vtkUnstructuredGrid::SafeDownCast(reader->GetOutput());
  ASSERT_NE(grid, nullptr);
  EXPECT_EQ(grid->GetNumberOfPoints(), 123);
  EXPECT_EQ(grid->GetNumberOfCells(), 123);
  auto* temperature = grid->GetPointData()->GetArray("temperature");
  ASSERT_NE(temperature, nullptr);
  ASSERT_EQ(temperature->GetNumberOfTuples(), 123);
  for (vtkIdType i = 0; i < 123; i += 17) EXPECT_DOUBLE_EQ(temperature->GetTuple1(i), written.particles.temperature[i]);
  double x[3];
  grid->GetPoint(50, x);
  EXPECT_DOUBLE_EQ(x[0], written.particles.position[50].x());
  EXPECT_DOUBLE_EQ(x[2], written.particles.position[50].z());
  EXPECT_NE(grid->GetPointData()->GetArray("state"), nullptr);
  EXPECT_NE(grid->GetPointData()->GetArray("radius"), nullptr);
}

TEST(StageFile, MissingFileIsRefusedByName) {
  lpbf::test::TempDir dir;
  const auto message = error_of(dir / "nope.vtkhdf");
  EXPECT_NE(message.find("nope.vtkhdf"), std::string::npos);
  EXPECT_NE(message.find("no such file"), std::string::npos) << message;
}

TEST(StageFile, EmptyFileIsRefused) {
  lpbf::test::TempDir dir;
  std::ofstream(dir / "empty.vtkhdf").close();
  EXPECT_NE(error_of(dir / "empty.vtkhdf").find("empty"), std::string::npos);
}

TEST(StageFile, TruncatedFileIsRefused) {
  lpbf::test::TempDir dir;
  const auto path = dir / "bed.vtkhdf";
  io::write_stage_file(path, sample_file(5000));
  std::filesystem::resize_file(path, std::filesystem::file_size(path) / 2);
  const auto message = error_of(path);
  EXPECT_NE(message.find("bed.vtkhdf"), std::string::npos);
  EXPECT_FALSE(message.empty());
}

TEST(StageFile, TextFileIsNotHdf5) {
  lpbf::test::TempDir dir;
  std::ofstream(dir / "notes.vtkhdf") << "just some text\n";
  EXPECT_NE(error_of(dir / "notes.vtkhdf").find("not an HDF5 file"), std::string::npos);
}

TEST(StageFile, PlainHdf5FromAnotherProgramIsRefused) {
  lpbf::test::TempDir dir;
  write_plain_hdf5(dir / "other.h5");
  const auto message = error_of(dir / "other.h5");
  EXPECT_NE(message.find("not an lpbf stage file"), std::string::npos) << message;
}

TEST(StageFile, NewerSchemaMajorVersionIsRefused) {
  lpbf::test::TempDir dir;
  const auto path = dir / "future.vtkhdf";
  io::write_stage_file(path, sample_file(3));
  set_schema_major(path, io::schema_major + 1);
  const auto message = error_of(path);
  EXPECT_NE(message.find("newer"), std::string::npos) << message;
  EXPECT_NE(message.find("future.vtkhdf"), std::string::npos) << message;
}

TEST(StageFile, InvalidParticlesAreNotWritten) {
  lpbf::test::TempDir dir;
  auto f = sample_file(4);
  f.particles.radius[2] = -1.0;
  EXPECT_THROW(io::write_stage_file(dir / "bad.vtkhdf", f), lpbf::Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.vtkhdf"));
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 0u);
}

// A dataset is deflated when a sample of it deflates to 2/3 or less (hdf5_writer.hpp, worth_deflating): random
// positions (float64, 1.1:1) are stored as they are, a bed at one temperature and its states deflated; both read
// back exactly and keep ParaView's view.
TEST(StageFile, OnlyDatasetsThatDeflateWellAreDeflated) {
  lpbf::test::TempDir dir;
  const auto path = dir / "bed.vtkhdf";
  io::StageFile f = sample_file(0);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1e-3);
  for (int i = 0; i < 20000; ++i)
    f.particles.add(Vec3(u(rng), u(rng), u(rng)), 1.5e-5, 1e-10, 303.0, State::powder, 1000 + i, 0, 0);
  io::write_stage_file(path, f);
  auto filters = [&](const char* name) {
    hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    hid_t d = H5Dopen2(file, name, H5P_DEFAULT);
    hid_t plist = H5Dget_create_plist(d);
    const int n = H5Pget_nfilters(plist);
    H5Pclose(plist);
    H5Dclose(d);
    H5Fclose(file);
    return n;
  };
  EXPECT_EQ(filters("/VTKHDF/Points"), 0);
  EXPECT_EQ(filters("/VTKHDF/PointData/temperature"), 2);  // shuffle + deflate
  EXPECT_EQ(filters("/VTKHDF/PointData/state"), 2);
  const auto read = io::read_stage_file(path);
  EXPECT_EQ(read.particles.position, f.particles.position);
  EXPECT_EQ(read.particles.temperature, f.particles.temperature);
  EXPECT_EQ(read.particles.state, f.particles.state);
}
