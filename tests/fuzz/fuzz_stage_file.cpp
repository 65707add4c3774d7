// libFuzzer entry for the stage_file target (tests/fuzz/fuzz_targets.hpp); built by tests/fuzz/CMakeLists.txt, run by
// bench/fuzz.sh.
#include "fuzz/fuzz_targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return lpbf::fuzz::fuzz_stage_file(data, size);
}
