// The bad-input matrix (issue 14): every tool that reads a stage file, given each broken one (missing, empty,
// truncated, HDF5 from another program, a newer schema, a field missing, of the wrong shape or length, NaN or
// infinite values, a text file), and the readers of text inputs (G-code into lpbf-scan, STL into lpbf-slice and
// lpbf-extract), given malformed ones. Each case must end with exit 1, exactly one error line on stderr that names
// the file (and, for text, the line), no output file (nothing new in the directory), and every input unchanged
// (byte for byte). A wrong stage per tool: the same, with the stage named.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <sstream>
#include <vector>

#include "io/stage_file.hpp"
#include "support/scan_fixtures.hpp"
#include "support/test_support.hpp"

using namespace lpbf;
namespace fs = std::filesystem;

namespace {

// Every file in the directory with its bytes: compared before and after a run (inputs unchanged, nothing added).
std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::directory_iterator(dir)) files[e.path().filename().string()] = test::slurp(e.path());
  return files;
}

// A bed of 6 x 4 columns of 10 µm, 2 rows of substrate and 2 of powder (tests/support/scan_fixtures.hpp), of `stage`.
io::StageFile small_bed(const std::string& stage) {
  io::StageFile f = test::lattice_bed(6, 4, 2, 2, 10e-6);
  f.stage = stage;
  return f;
}

// Opens a stage file for writing with HDF5 and applies `edit` to it.
void edit_h5(const fs::path& path, const std::function<void(hid_t)>& edit) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(file, 0) << path;
  edit(file);
  H5Fclose(file);
}

void write_doubles(hid_t file, const char* name, const std::vector<hsize_t>& dims, const std::vector<double>& v) {
  if (H5Lexists(file, name, H5P_DEFAULT) > 0) H5Ldelete(file, name, H5P_DEFAULT);
  const hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  const hid_t set = H5Dcreate2(file, name, H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Dwrite(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Dclose(set);
  H5Sclose(space);
}

// Overwrites one value of an existing dataset of doubles (keeping its attributes, e.g. the unit).
void poke_double(hid_t file, const char* name, std::size_t index, double value) {
  const hid_t set = H5Dopen2(file, name, H5P_DEFAULT);
  const hid_t space = H5Dget_space(set);
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  std::vector<double> v(static_cast<std::size_t>(n));
  H5Dread(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  v.at(index) = value;
  H5Dwrite(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(space);
  H5Dclose(set);
}

struct BrokenFile {
  const char* name;     // the case
  const char* message;  // a fragment the error must hold (besides the file's name)
  std::function<void(const fs::path& good, const fs::path& out)> make;  // writes `out` from the valid file `good`
};

const std::vector<BrokenFile>& broken_stage_files() {
  static const std::vector<BrokenFile> cases = {
      {"missing", "no such file", [](const fs::path&, const fs::path&) {}},
      {"empty", "file is empty", [](const fs::path&, const fs::path& out) { std::ofstream(out, std::ios::binary); }},
      {"truncated", "", [](const fs::path& good, const fs::path& out) {
         const std::string bytes = test::slurp(good);
         std::ofstream(out, std::ios::binary) << bytes.substr(0, bytes.size() * 3 / 5);
       }},
      {"text", "not an HDF5 file",
       [](const fs::path&, const fs::path& out) { std::ofstream(out) << "G21 G90\nG1 X1 Y1 F600\n"; }},
      {"foreign-hdf5", "not an lpbf stage file", [](const fs::path&, const fs::path& out) {
         const hid_t f = H5Fcreate(out.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
         write_doubles(f, "/data", {3}, {1, 2, 3});
         H5Fclose(f);
       }},
      {"newer-schema", "newer than this lpbf reads", [](const fs::path& good, const fs::path& out) {
         fs::copy_file(good, out);
         edit_h5(out, [](hid_t f) {
           const hid_t a = H5Aopen(f, "lpbf_schema_version", H5P_DEFAULT);
           const int v[2] = {99, 0};
           H5Awrite(a, H5T_NATIVE_INT, v);
           H5Aclose(a);
         });
       }},
      {"field-missing", "missing dataset /particles/bed/radius", [](const fs::path& good, const fs::path& out) {
         fs::copy_file(good, out);
         edit_h5(out, [](hid_t f) { H5Ldelete(f, "/particles/bed/radius", H5P_DEFAULT); });
       }},
      {"wrong-shape", "wrong shape", [](const fs::path& good, const fs::path& out) {
         fs::copy_file(good, out);
         edit_h5(out, [](hid_t f) { write_doubles(f, "/particles/bed/velocity", {96}, std::vector<double>(96, 0.0)); });
       }},
      {"wrong-length", "rows, position has 96", [](const fs::path& good, const fs::path& out) {
         fs::copy_file(good, out);
         edit_h5(out, [](hid_t f) { write_doubles(f, "/particles/bed/mass", {95}, std::vector<double>(95, 1e-12)); });
       }},
      {"nan-temperature", "temperature", [](const fs::path& good, const fs::path& out) {
         fs::copy_file(good, out);
         edit_h5(out, [](hid_t f) { poke_double(f, "/particles/bed/temperature", 7, std::nan("")); });
       }},
      {"infinite-radius", "radius", [](const fs::path& good, const fs::path& out) {
         fs::copy_file(good, out);
         edit_h5(out, [](hid_t f) {
           poke_double(f, "/particles/bed/radius", 3, std::numeric_limits<double>::infinity());
         });
       }},
      {"nan-position", "non-finite position", [](const fs::path& good, const fs::path& out) {
         fs::copy_file(good, out);
         edit_h5(out, [](hid_t f) { poke_double(f, "/particles/bed/position", 10, std::nan("")); });
       }},
  };
  return cases;
}

// One stage-reading tool: its name and the arguments around the input (IN) and the output (OUT).
struct StageTool {
  const char* tool;
  const char* arguments;  // with IN and OUT placeholders
  bool writes = true;
};

const StageTool stage_tools[] = {
    {"lpbf-scrape", "IN -o OUT"},
    {"lpbf-scan", "IN --gcode GCODE -o OUT"},
    {"lpbf-cool", "IN -o OUT"},
    {"lpbf-extract", "IN -o OUT"},
    {"lpbf-stress", "IN -o OUT"},
    {"lpbf-deposit", "IN -o OUT --extent 60um,40um"},
    {"lpbf-info", "IN", false},
};

std::string substitute(std::string s, const std::map<std::string, std::string>& values) {
  for (const auto& [key, value] : values)
    for (std::size_t at; (at = s.find(key)) != std::string::npos;) s.replace(at, key.size(), value);
  return s;
}

// Runs `tool arguments` in `dir` and checks the contract of a refused input; `named` must appear in the message.
void expect_refused(const test::TempDir& dir, const std::string& tool, const std::string& arguments,
                    const std::string& named, const std::string& fragment, const std::string& label) {
  const auto before = snapshot(dir.path());
  const auto r = test::run_tool(tool, arguments);
  EXPECT_EQ(r.exit_code, 1) << label << ": " << r.err;
  const std::string prefix = tool + ": error: ";
  EXPECT_EQ(r.err.rfind(prefix, 0), 0u) << label << ": " << r.err;
  std::size_t lines = 0;
  for (char c : r.err) lines += c == '\n';
  EXPECT_EQ(lines, 1u) << label << ": one message, got: " << r.err;
  EXPECT_NE(r.err.find(named), std::string::npos) << label << ": the message must name " << named << ": " << r.err;
  if (!fragment.empty()) {
    EXPECT_NE(r.err.find(fragment), std::string::npos) << label << ": " << r.err;
  }
  EXPECT_EQ(snapshot(dir.path()), before) << label << ": an input changed or an output was written";
}

const char* track_gcode = "G21 G90\n;LAYER:1 Z:0.02\nG0 X0.01 Y0\nM3 S5\nG1 X0.05 Y0 F30000\nM5\n";

}  // namespace

TEST(BadInput, every_stage_tool_refuses_every_broken_stage_file_with_one_message_and_no_output) {
  test::TempDir dir;
  const fs::path good = dir / "good.vtkhdf";
  io::write_stage_file(good, small_bed("scrape"));
  std::ofstream(dir / "track.gcode") << track_gcode;
  // The valid file passes where it is the right stage: the refusals below are the broken files'.
  ASSERT_EQ(test::run_tool("lpbf-info", good.string()).exit_code, 0);
  for (const auto& c : broken_stage_files()) {
    const fs::path in = dir / (std::string(c.name) + ".vtkhdf");
    c.make(good, in);
    for (const auto& t : stage_tools) {
      const std::string out = (dir / "out.vtkhdf").string();
      const std::string args = substitute(
          t.arguments, {{"IN", in.string()}, {"OUT", out}, {"GCODE", (dir / "track.gcode").string()}});
      expect_refused(dir, t.tool, args, in.filename().string(), c.message, std::string(t.tool) + " " + c.name);
    }
  }
}

// A file of the wrong stage: each tool names the stage it got.
TEST(BadInput, each_tool_refuses_a_stage_file_of_the_wrong_stage_naming_it) {
  test::TempDir dir;
  std::ofstream(dir / "track.gcode") << track_gcode;
  const struct {
    const char* tool;
    const char* arguments;
    const char* stage;
  } cases[] = {
      {"lpbf-scrape", "IN -o OUT", "scan"},
      {"lpbf-scan", "IN --gcode GCODE -o OUT", "deposit"},
      {"lpbf-cool", "IN -o OUT", "scrape"},
      {"lpbf-extract", "IN -o OUT", "scrape"},
      {"lpbf-stress", "IN --previous IN -o OUT", "cool"},
      {"lpbf-deposit", "IN -o OUT", "stress"},
  };
  for (const auto& c : cases) {
    const fs::path in = dir / (std::string("a-") + c.stage + ".vtkhdf");
    if (!fs::exists(in)) io::write_stage_file(in, small_bed(c.stage));
    const std::string args = substitute(c.arguments, {{"IN", in.string()},
                                                      {"OUT", (dir / "out.vtkhdf").string()},
                                                      {"GCODE", (dir / "track.gcode").string()}});
    expect_refused(dir, c.tool, args, in.filename().string(), c.stage, std::string(c.tool) + " given " + c.stage);
  }
}

// Malformed G-code into lpbf-scan: each error names the G-code file and the line.
TEST(BadInput, scan_refuses_malformed_gcode_naming_the_file_and_line) {
  test::TempDir dir;
  io::write_stage_file(dir / "bed.vtkhdf", small_bed("scrape"));
  const struct {
    const char* name;
    const char* line;  // line 4 of the file
    const char* fragment;
  } cases[] = {
      {"unknown-command", "G99 X0.05", "G99"},
      {"non-numeric", "G1 Xabc Y0.02 F30000", "X"},
      {"missing-number", "G1 X Y0.02 F30000", "X"},
      {"zero-feed", "G1 X0.05 Y0.02 F0", "feed"},
      {"negative-feed", "G1 X0.05 Y0.02 F-600", "feed"},
      {"no-feed", "G1 X0.05 Y0.02", "feed"},
      {"negative-dwell", "G4 P-5", "dwell"},
      {"unknown-m", "M999", "M999"},
  };
  for (const auto& c : cases) {
    const fs::path g = dir / (std::string(c.name) + ".gcode");
    std::ofstream(g) << "G21 G90\n;LAYER:1 Z:0.02\nM3 S5\n" << c.line << "\nM5\n";
    expect_refused(dir, "lpbf-scan",
                   (dir / "bed.vtkhdf").string() + " --gcode " + g.string() + " -o " + (dir / "out.vtkhdf").string(),
                   g.filename().string() + ":4", c.fragment, std::string("G-code ") + c.name);
  }
}

// Malformed STL into lpbf-slice and lpbf-extract (--stl): missing, empty, a binary header promising more triangles
// than the file holds, ASCII that stops inside a facet, non-numeric coordinates. The third-party broken meshes
// (shared, soup, teapot, empty) are in slice_tool_test's mesh-check cases.
TEST(BadInput, slice_and_extract_refuse_malformed_stl_naming_the_file) {
  test::TempDir dir;
  io::write_stage_file(dir / "cooled.vtkhdf", small_bed("cool"));
  auto binary_stl = [](std::uint32_t promised, std::uint32_t held) {
    std::string s(80, ' ');
    s.append(reinterpret_cast<const char*>(&promised), 4);
    s.append(std::string(50 * held, '\0'));
    return s;
  };
  const struct {
    const char* name;
    std::string bytes;
    const char* fragment;
  } cases[] = {
      {"empty", "", ""},
      {"binary-truncated", binary_stl(100, 3), ""},
      {"ascii-cut", "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0", ""},
      {"ascii-garbage", "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 zero 0\n", ""},
      {"header-only", std::string(40, 'x'), ""},
  };
  for (const auto& c : cases) {
    const fs::path stl = dir / (std::string(c.name) + ".stl");
    std::ofstream(stl, std::ios::binary) << c.bytes;
    expect_refused(dir, "lpbf-slice", stl.string() + " -o " + (dir / "out.gcode").string(), stl.filename().string(),
                   c.fragment, std::string("slice ") + c.name);
    expect_refused(dir, "lpbf-extract",
                   (dir / "cooled.vtkhdf").string() + " --stl " + stl.string() + " -o " + (dir / "part.vtkhdf").string(),
                   stl.filename().string(), c.fragment, std::string("extract ") + c.name);
  }
  expect_refused(dir, "lpbf-slice", (dir / "absent.stl").string() + " -o " + (dir / "out.gcode").string(),
                 "absent.stl", "", "slice missing");
}
