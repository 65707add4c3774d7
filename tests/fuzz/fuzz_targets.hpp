// Fuzz targets for the toolkit's readers (issue 14): STL, G-code, CLI, the unit parser and the stage file.
// Each entry takes the fuzzer's bytes, runs one reader on them and checks what a reader must guarantee:
// an lpbf::Error (or UsageError) is the expected outcome of bad input and is swallowed; anything else that
// escapes (std::bad_alloc, std::out_of_range, a FuzzFailure from a broken invariant below) and every crash,
// sanitizer report, leak or hang is a bug. The libFuzzer mains (fuzz_<target>.cpp, built by tests/fuzz's own
// CMake project, bench/fuzz.sh) and the GoogleTest replay of the corpora and regressions
// (fuzz_corpus_test.cpp, in the normal and sanitizer test builds) call the same functions.
#pragma once
#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>

namespace lpbf::fuzz {

// A reader returned something it must never return (a non-finite coordinate, a face index out of range,
// HDF5 objects left open, ...): a bug, reported like a crash.
struct FuzzFailure : std::logic_error {
  using std::logic_error::logic_error;
};

int fuzz_stl(const std::uint8_t* data, std::size_t size);    // parse_stl on the bytes
int fuzz_gcode(const std::uint8_t* data, std::size_t size);  // parse_gcode, then format_gcode of the result
int fuzz_cli(const std::uint8_t* data, std::size_t size);    // parse_cli (ASCII or binary), then to_laser_path
int fuzz_units(const std::uint8_t* data, std::size_t size);  // units::parse, parse_as, parse_list_as
// Structure-aware: the bytes choose mutations of a small valid stage file (missing or mistyped datasets and
// attributes, wrong ranks and shapes, NaN and infinite values, other schema versions, huge declared sizes),
// written with the HDF5 C API to a per-process file under /tmp, then read_stage_file and read_stage_name.
int fuzz_stage_file(const std::uint8_t* data, std::size_t size);

struct FuzzTarget {
  const char* name;  // the directory under tests/fuzz/corpus and tests/fuzz/regressions
  int (*run)(const std::uint8_t*, std::size_t);
};
std::span<const FuzzTarget> fuzz_targets();

}  // namespace lpbf::fuzz
