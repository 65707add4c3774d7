# libFuzzer build of the readers' fuzz targets (issue 14), a project of its own so that only the reader sources
# are compiled, with clang and -fsanitize=fuzzer-no-link,address,undefined (the CGAL-heavy rest of lib/ is not
# needed). bench/fuzz.sh configures it in build-fuzz/:
#   CXX=clang++ CC=clang cmake -S tests/fuzz -B build-fuzz && cmake --build build-fuzz
# The entry functions (fuzz_targets.cpp) are also compiled into the normal test build (tests/CMakeLists.txt),
# where fuzz_corpus_test.cpp replays the corpora and regressions; the fuzz_<target>.cpp mains build only here.
cmake_minimum_required(VERSION 3.25)
project(lpbf_fuzz LANGUAGES C CXX)

if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "lpbf fuzzers need clang (libFuzzer): configure with CXX=clang++ CC=clang")
endif()
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)

get_filename_component(LPBF_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
set(LPBF_FUZZ_SANITIZERS address,undefined)
set(LPBF_FUZZ_COMPILE -fsanitize=fuzzer-no-link,${LPBF_FUZZ_SANITIZERS} -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g -Wall -Wextra -Wpedantic)

# The readers and what they need; nothing else of liblpbf.
add_library(lpbf_fuzz_readers STATIC
  ${LPBF_ROOT}/lib/core/atomic_file.cpp
  ${LPBF_ROOT}/lib/core/units.cpp
  ${LPBF_ROOT}/lib/geometry/stl.cpp
  ${LPBF_ROOT}/lib/io/cli_format.cpp
  ${LPBF_ROOT}/lib/io/gcode.cpp
  ${LPBF_ROOT}/lib/io/stage_file.cpp
  ${LPBF_ROOT}/lib/particles/particles.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_targets.cpp)
target_include_directories(lpbf_fuzz_readers PUBLIC ${LPBF_ROOT}/lib ${LPBF_ROOT}/tests)
target_include_directories(lpbf_fuzz_readers SYSTEM PUBLIC ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(lpbf_fuzz_readers PUBLIC ${HDF5_C_DEFINITIONS})
target_compile_options(lpbf_fuzz_readers PRIVATE ${LPBF_FUZZ_COMPILE})
target_link_libraries(lpbf_fuzz_readers PUBLIC Eigen3::Eigen ${HDF5_C_LIBRARIES})

foreach(target stl gcode cli units stage_file)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_compile_options(fuzz_${target} PRIVATE ${LPBF_FUZZ_COMPILE})
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer,${LPBF_FUZZ_SANITIZERS})
  target_link_libraries(fuzz_${target} PRIVATE lpbf_fuzz_readers)
endforeach()

# The GoogleTest replay of the corpora and regressions under the same sanitizers (no fuzzing): bench/fuzz.sh runs it
# before fuzzing; the normal test build has it as test_fuzz.
find_package(GTest)
if(GTest_FOUND)
  add_executable(fuzz_corpus_test fuzz_corpus_test.cpp)
  target_compile_options(fuzz_corpus_test PRIVATE ${LPBF_FUZZ_COMPILE})
  target_compile_definitions(fuzz_corpus_test PRIVATE LPBF_SOURCE_DIR="${LPBF_ROOT}")
  target_link_options(fuzz_corpus_test PRIVATE -fsanitize=fuzzer-no-link,${LPBF_FUZZ_SANITIZERS})
  target_link_libraries(fuzz_corpus_test PRIVATE lpbf_fuzz_readers GTest::gtest_main)
endif()
