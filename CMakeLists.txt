# lpbf — laser powder-bed fusion with the Discrete Element Method (Leclerc & Chams 2022).
# One build for everything: the library liblpbf, one executable per stage in build/bin, the tests.
cmake_minimum_required(VERSION 3.25)
project(lpbf VERSION 0.1.0 LANGUAGES C CXX)  # C is needed by find_package(VTK)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)  # CGAL is very slow in Debug
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

find_program(CCACHE ccache)
if(CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE})
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CGAL REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(ZLIB REQUIRED)  # lib/io: whether a dataset is worth deflating (hdf5_writer.hpp); libhdf5-dev pulls in zlib1g-dev
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel IOHDF IOImage ImagingCore)
find_package(GTest REQUIRED)
find_package(Threads REQUIRED)

# The project's own code compiles clean with these; third-party headers come in as SYSTEM.
set(LPBF_WARNINGS -Wall -Wextra -Wpedantic)
# GCC 12 reports a false -Wrestrict inside libstdc++'s std::string operator+ at -O2 (GCC bug 105329).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  list(APPEND LPBF_WARNINGS -Wno-restrict)
endif()

# Version and git sha for the provenance attributes of every stage file.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE LPBF_GIT_SHA OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT LPBF_GIT_SHA)
  set(LPBF_GIT_SHA "unknown")
endif()
configure_file(lib/core/version.hpp.in ${CMAKE_BINARY_DIR}/generated/core/version.hpp @ONLY)

# Install layout (cmake --install build --prefix PREFIX; docs/INSTALL.md): the tools in PREFIX/bin, data, workflows
# and pipelines in PREFIX/share/lpbf, docs in PREFIX/share/doc/lpbf. An installed tool finds its data relative to its
# own executable (LPBF_DATA_FROM_BIN, lib/core/data_dir.cpp), so the prefix can move.
include(GNUInstallDirs)
set(LPBF_INSTALL_SHAREDIR ${CMAKE_INSTALL_DATADIR}/lpbf)
foreach(dir CMAKE_INSTALL_BINDIR LPBF_INSTALL_SHAREDIR)
  if(IS_ABSOLUTE "${${dir}}")
    set(${dir}_FULL "${${dir}}")
  else()
    set(${dir}_FULL "/PREFIX/${${dir}}")  # any common root: only the relative path between the two counts
  endif()
endforeach()
file(RELATIVE_PATH LPBF_DATA_FROM_BIN "${CMAKE_INSTALL_BINDIR_FULL}" "${LPBF_INSTALL_SHAREDIR_FULL}/data")
file(RELATIVE_PATH LPBF_BIN_FROM_SHARE "${LPBF_INSTALL_SHAREDIR_FULL}" "${CMAKE_INSTALL_BINDIR_FULL}")

add_subdirectory(lib)
add_subdirectory(tools)

install(TARGETS ${LPBF_TOOLS} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY data/ DESTINATION ${LPBF_INSTALL_SHAREDIR}/data)
# The workflows, run from any directory with make -f PREFIX/share/lpbf/Makefile.workflow (outputs under the current
# directory); installed.mk marks the copy as installed and says where the tools are.
install(FILES Makefile.workflow DESTINATION ${LPBF_INSTALL_SHAREDIR})
install(DIRECTORY pipelines/ DESTINATION ${LPBF_INSTALL_SHAREDIR}/pipelines USE_SOURCE_PERMISSIONS
        PATTERN "*_test.*" EXCLUDE PATTERN "__pycache__" EXCLUDE)
install(DIRECTORY scripts/ DESTINATION ${LPBF_INSTALL_SHAREDIR}/scripts USE_SOURCE_PERMISSIONS
        PATTERN "*_test.*" EXCLUDE)
configure_file(cmake/installed.mk.in ${CMAKE_BINARY_DIR}/generated/installed.mk @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/generated/installed.mk DESTINATION ${LPBF_INSTALL_SHAREDIR})
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(FILES README.md CHANGELOG.md CITATION.cff LICENSE DESTINATION ${CMAKE_INSTALL_DOCDIR})

# Our own switch: a dependency's config (seen with Debian's packages) may set BUILD_TESTING=OFF in the cache.
option(LPBF_BUILD_TESTS "Build the GoogleTest suite" ON)
if(LPBF_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

option(LPBF_BUILD_BENCHMARKS "Build the Google Benchmark kernels in bench/" OFF)
add_subdirectory(bench)  # the workflows' programs always; the kernels with LPBF_BUILD_BENCHMARKS
