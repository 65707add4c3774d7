// The installed copy as a user meets it: cmake --install of this build into a temporary prefix, then the installed
// tools run from another directory find their data under PREFIX/share/lpbf/data (relative to the executable, not
// the source tree), and the installed Makefile.workflow runs the print from there with the installed tools and no
// build. A few seconds: one tiny deposit.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>

#include "support/test_support.hpp"

namespace fs = std::filesystem;

namespace {

struct Shell {
  int exit_code = -1;
  std::string out;  // stdout and stderr
};

// Runs `command` with sh in `cwd`, without LPBF_DATA_DIR (the lookup under test), stdout and stderr together.
Shell sh(const fs::path& cwd, const std::string& command) {
  const fs::path log = cwd / ".out";
  const std::string full = "cd '" + cwd.string() + "' && env -u LPBF_DATA_DIR sh -c '" + command + "' >'" +
                           log.string() + "' 2>&1";
  const int status = std::system(full.c_str());
  std::ifstream f(log);
  Shell r{WIFEXITED(status) ? WEXITSTATUS(status) : -1,
          std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>())};
  fs::remove(log);
  return r;
}

class Installed : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new lpbf::test::TempDir;
    prefix_ = (root_->path() / "prefix").string();
    fs::create_directories(root_->path() / "work");
    const fs::path build = fs::path(LPBF_BIN_DIR).parent_path();
    const Shell r = sh(root_->path(), "cmake --install \"" + build.string() + "\" --prefix \"" + prefix_ + "\"");
    install_ok_ = r.exit_code == 0;
    install_log_ = r.out;
  }
  static void TearDownTestSuite() {
    delete root_;
    root_ = nullptr;
  }
  void SetUp() override { ASSERT_TRUE(install_ok_) << install_log_; }
  static fs::path work() { return root_->path() / "work"; }

  static inline lpbf::test::TempDir* root_ = nullptr;
  static inline std::string prefix_, install_log_;
  static inline bool install_ok_ = false;
};

TEST_F(Installed, LaysOutToolsDataWorkflowsAndDocs) {
  const fs::path p = prefix_;
  for (const char* tool : {"lpbf-slice", "lpbf-deposit", "lpbf-scrape", "lpbf-scan", "lpbf-cool", "lpbf-extract",
                           "lpbf-stress", "lpbf-info", "lpbf-eagar-tsai"})
    EXPECT_TRUE(fs::exists(p / "bin" / tool)) << tool;
  for (const char* file : {"data/materials/316L.toml", "data/powders/316L-15-45.csv", "data/parts/cube-1x1x0.6mm.stl",
                           "data/cases/print/print.toml", "Makefile.workflow", "installed.mk", "pipelines/print.mk",
                           "pipelines/print_report.py", "pipelines/progress.sh", "pipelines/view.py"})
    EXPECT_TRUE(fs::exists(p / "share/lpbf" / file)) << file;
  EXPECT_TRUE(fs::exists(p / "share/doc/lpbf/FORMAT.md"));
  EXPECT_TRUE(fs::exists(p / "share/doc/lpbf/README.md"));
  EXPECT_FALSE(fs::exists(p / "share/lpbf/pipelines/tracks_test.py"));  // the source tree's own checks stay there
}

TEST_F(Installed, ToolsFindTheirDataUnderThePrefixFromAnyDirectory) {
  const std::string bin = prefix_ + "/bin/";
  const Shell dep = sh(work(), bin + "lpbf-deposit -o bed.vtkhdf --extent 0.3mm,0.3mm --layer-thickness 0.05mm "
                                     "--psd 316L-15-45 --material 316L --seed 3 --quiet");
  ASSERT_EQ(dep.exit_code, 0) << dep.out;
  const Shell info = sh(work(), bin + "lpbf-info --json bed.vtkhdf");
  ASSERT_EQ(info.exit_code, 0) << info.out;
  const auto j = nlohmann::json::parse(info.out);
  const std::string want = (fs::path(prefix_) / "share/lpbf/data/powders/316L-15-45.csv").lexically_normal().string();
  bool from_prefix = false;
  for (const auto& input : j["provenance"]["inputs"]) {
    const std::string s = input.get<std::string>();
    from_prefix = from_prefix || s.find(want) != std::string::npos;
    EXPECT_EQ(s.find(LPBF_SOURCE_DIR), std::string::npos) << "the source tree's data was used: " << s;
  }
  EXPECT_TRUE(from_prefix) << "no input " << want << " in " << j["provenance"].dump();

  // The material lookup: an unknown name is looked for, and the known ones listed, in the prefix's materials/.
  const Shell bad = sh(work(), bin + "lpbf-deposit -o bad.vtkhdf --extent 0.3mm,0.3mm --material NoSuchAlloy");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.out.find(prefix_ + "/share/lpbf/data/materials/NoSuchAlloy.toml"), std::string::npos) << bad.out;
  EXPECT_NE(bad.out.find("316L"), std::string::npos) << bad.out;

  // LPBF_DATA_DIR still comes first.
  const fs::path alt = work() / "alt-data";
  fs::create_directories(alt / "powders");
  fs::create_directories(alt / "materials");
  fs::copy_file(fs::path(prefix_) / "share/lpbf/data/powders/316L-15-45.csv", alt / "powders/316L-15-45.csv");
  fs::copy_file(fs::path(prefix_) / "share/lpbf/data/materials/316L.toml", alt / "materials/316L.toml");
  const Shell env = sh(work(), "LPBF_DATA_DIR=" + alt.string() + " " + bin +
                                   "lpbf-deposit -o env.vtkhdf --extent 0.3mm,0.3mm --layer-thickness 0.05mm --quiet");
  ASSERT_EQ(env.exit_code, 0) << env.out;
  const Shell env_info = sh(work(), bin + "lpbf-info --json env.vtkhdf");
  ASSERT_EQ(env_info.exit_code, 0) << env_info.out;
  EXPECT_NE(env_info.out.find((alt / "powders/316L-15-45.csv").string()), std::string::npos) << env_info.out;
}

TEST_F(Installed, MakefileWorkflowRunsThePrintFromAnotherDirectoryWithoutBuilding) {
  const std::string mk = prefix_ + "/share/lpbf/Makefile.workflow";
  const Shell dry = sh(work(), "make -n -f " + mk + " print");
  ASSERT_EQ(dry.exit_code, 0) << dry.out;
  EXPECT_EQ(dry.out.find("cmake"), std::string::npos) << dry.out;  // an installed copy never builds
  EXPECT_NE(dry.out.find(prefix_ + "/bin/lpbf-slice " + prefix_ + "/share/lpbf/data/parts/cube-1x1x0.6mm.stl --config " +
                         prefix_ + "/share/lpbf/data/cases/print/print.toml -o runs/print/part.gcode"),
            std::string::npos)
      << dry.out;  // the installed tools and data; the run under the current directory
  EXPECT_NE(dry.out.find("/usr/bin/python3 " + prefix_ + "/share/lpbf/pipelines/print_report.py runs/print 6"),
            std::string::npos)
      << dry.out;
  const Shell build = sh(work(), "make -f " + mk + " build");
  EXPECT_EQ(build.exit_code, 2) << build.out;
  EXPECT_NE(build.out.find("installed copy"), std::string::npos) << build.out;
}

}  // namespace
