// lpbf::data_dir(): $LPBF_DATA_DIR first, else an installed share/lpbf/data beside the executable (tested on a real
// install in tests/tools/install_test.cpp), else the source tree's data/ (a build tree, as here).
#include "core/data_dir.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <optional>
#include <string>

namespace {

class DataDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (const char* old = std::getenv("LPBF_DATA_DIR")) saved_ = old;
  }
  void TearDown() override {
    if (saved_) {
      ::setenv("LPBF_DATA_DIR", saved_->c_str(), 1);
    } else {
      ::unsetenv("LPBF_DATA_DIR");
    }
  }
  std::optional<std::string> saved_;
};

TEST_F(DataDirTest, TheEnvironmentComesFirst) {
  ::setenv("LPBF_DATA_DIR", "/somewhere/data", 1);
  const auto d = lpbf::data_dir();
  EXPECT_EQ(d.path, "/somewhere/data");
  EXPECT_EQ(d.origin, "LPBF_DATA_DIR");
}

TEST_F(DataDirTest, ABuildTreeUsesTheSourceTreesData) {
  ::unsetenv("LPBF_DATA_DIR");
  const auto d = lpbf::data_dir();
  EXPECT_EQ(d.origin, "source tree");
  EXPECT_EQ(d.path, std::filesystem::path(LPBF_SOURCE_DIR) / "data");
  ::setenv("LPBF_DATA_DIR", "", 1);  // empty counts as unset
  EXPECT_EQ(lpbf::data_dir().origin, "source tree");
}

}  // namespace
