# liblpbf: every module of lib/ in one library. Sources are picked up per module directory, so a new
# kernel is a new file, not an edit here. Only lib/io includes HDF5, only lib/geometry includes CGAL,
# only lib/render includes VTK (see docs/ARCHITECTURE.md).
set(LPBF_MODULES core cli io particles physics mechanics geometry stages render)
set(LPBF_SOURCES)
foreach(module ${LPBF_MODULES})
  file(GLOB module_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cpp)
  list(APPEND LPBF_SOURCES ${module_sources})
endforeach()

# Clipper (polygon offsets for the beam compensation); Debian's libpolyclipping-dev ships no CMake config.
find_library(POLYCLIPPING_LIBRARY polyclipping REQUIRED)
find_path(POLYCLIPPING_INCLUDE_DIR polyclipping/clipper.hpp REQUIRED)

# The sources that include CGAL build apart: CGAL's interface adds -frounding-math, which its filtered predicates
# need but which stops GCC from vectorising any loop with a square root (the DEM and thermal kernels).
set(LPBF_CGAL_SOURCES)
foreach(source ${LPBF_SOURCES})
  file(STRINGS ${source} cgal_includes REGEX "^#include <CGAL/")
  if(cgal_includes)
    list(APPEND LPBF_CGAL_SOURCES ${source})
  endif()
endforeach()
list(REMOVE_ITEM LPBF_SOURCES ${LPBF_CGAL_SOURCES})
add_library(lpbf_cgal OBJECT ${LPBF_CGAL_SOURCES})
target_include_directories(lpbf_cgal PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
target_compile_options(lpbf_cgal PRIVATE ${LPBF_WARNINGS})
target_link_libraries(lpbf_cgal PRIVATE CGAL::CGAL Eigen3::Eigen)

# CHOLMOD (SuiteSparse, Debian's libsuitesparse-dev): the supernodal Cholesky that preconditions the stress
# stage's equilibrium. Optional: without it the stage falls back to incomplete Cholesky (slower on large parts).
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
find_library(CHOLMOD_LIBRARY cholmod)
find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig)  # SuiteSparse_config: CHOLMOD's allocator (body.cpp)

add_library(lpbf STATIC ${LPBF_SOURCES})
if(CHOLMOD_INCLUDE_DIR AND CHOLMOD_LIBRARY AND SUITESPARSECONFIG_LIBRARY)
  target_include_directories(lpbf SYSTEM PRIVATE ${CHOLMOD_INCLUDE_DIR})
  target_compile_definitions(lpbf PRIVATE LPBF_HAVE_CHOLMOD=1)
  target_link_libraries(lpbf PRIVATE ${CHOLMOD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY})
  message(STATUS "lpbf: CHOLMOD found (${CHOLMOD_LIBRARY})")
else()
  message(STATUS "lpbf: CHOLMOD not found; the stress stage uses incomplete Cholesky")
endif()
target_include_directories(lpbf PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/generated>)
# No errno from the math functions and no floating-point traps (lpbf never enables them): lets GCC inline sqrt and
# turn the selects of the contact law into blends, so the DEM's contact loop runs in SIMD lanes.
target_compile_options(lpbf PRIVATE ${LPBF_WARNINGS} -fno-math-errno -fno-trapping-math)
# Where core/data_dir.cpp looks for the data after $LPBF_DATA_DIR: an installed share/lpbf/data, relative to the
# executable's directory (LPBF_DATA_FROM_BIN, from the install layout), then the source tree's data/.
target_compile_definitions(lpbf PRIVATE LPBF_DATA_DIR="${CMAKE_SOURCE_DIR}/data"
                                        LPBF_DATA_FROM_BIN="${LPBF_DATA_FROM_BIN}")
target_link_libraries(lpbf
  PUBLIC Eigen3::Eigen CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE lpbf_cgal ${POLYCLIPPING_LIBRARY} ${HDF5_C_LIBRARIES} ZLIB::ZLIB tomlplusplus::tomlplusplus ${VTK_LIBRARIES})
target_include_directories(lpbf SYSTEM PRIVATE ${HDF5_C_INCLUDE_DIRS} ${POLYCLIPPING_INCLUDE_DIR})
target_compile_definitions(lpbf PRIVATE ${HDF5_C_DEFINITIONS})
