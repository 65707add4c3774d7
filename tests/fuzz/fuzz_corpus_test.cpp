// Replays every seed of tests/fuzz/corpus/<target>/ and every reproducer of tests/fuzz/regressions/<target>/ through
// the fuzz targets' entry functions (fuzz_targets.hpp), so that the normal and the sanitizer test builds keep each
// crash the fuzzers found (bench/fuzz.sh, docs/validation/fuzzing.md) as a regression test. A file passes when the
// reader accepts it or refuses it with an lpbf::Error; a FuzzFailure, any other exception or a crash fails.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "fuzz/fuzz_targets.hpp"

namespace lpbf::fuzz {
namespace {

namespace fs = std::filesystem;

const fs::path fuzz_dir = fs::path(LPBF_SOURCE_DIR) / "tests" / "fuzz";

std::vector<fs::path> files_in(const fs::path& dir) {
  std::vector<fs::path> files;
  if (fs::is_directory(dir))
    for (const auto& entry : fs::directory_iterator(dir))
      if (entry.is_regular_file() && entry.path().filename().string().front() != '.') files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  return files;
}

std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void replay(const FuzzTarget& target, const fs::path& file) {
  SCOPED_TRACE(file.string());
  const std::string bytes = slurp(file);
  try {
    target.run(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  } catch (const std::exception& e) {
    ADD_FAILURE() << target.name << ": " << file.filename().string() << ": " << e.what();
  }
}

TEST(FuzzCorpus, EveryTargetHasSeeds) {
  for (const FuzzTarget& target : fuzz_targets())
    EXPECT_FALSE(files_in(fuzz_dir / "corpus" / target.name).empty()) << target.name;
}

TEST(FuzzCorpus, SeedsPass) {
  for (const FuzzTarget& target : fuzz_targets())
    for (const fs::path& file : files_in(fuzz_dir / "corpus" / target.name)) replay(target, file);
}

TEST(FuzzCorpus, RegressionsPass) {
  for (const FuzzTarget& target : fuzz_targets())
    for (const fs::path& file : files_in(fuzz_dir / "regressions" / target.name)) replay(target, file);
}

// An empty input is valid for every target (an empty STL, G-code with no moves, the valid stage file) or an error.
TEST(FuzzCorpus, EmptyInputPasses) {
  for (const FuzzTarget& target : fuzz_targets()) EXPECT_NO_THROW(target.run(nullptr, 0)) << target.name;
}

}  // namespace
}  // namespace lpbf::fuzz
