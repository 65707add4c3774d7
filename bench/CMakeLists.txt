# Benchmarks and accuracy programs; results in docs/BENCHMARKS.md. Always built: the programs the workflows run
# (stability_map: `make -f Makefile.workflow tradeoff`). With -DLPBF_BUILD_BENCHMARKS=ON also the Google
# Benchmark kernels (conduction_bench, pathio_bench) and the plain programs (own main) after them.
add_executable(stability_map stability_map.cpp)
target_link_libraries(stability_map PRIVATE lpbf)
set_target_properties(stability_map PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
if(NOT LPBF_BUILD_BENCHMARKS)
  return()
endif()
find_package(benchmark REQUIRED)
foreach(name conduction_bench pathio_bench)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE lpbf benchmark::benchmark)
endforeach()
foreach(name scan_scaling slice_bench slice_accuracy pathio_accuracy)
  add_executable(${name} ${name}.cpp)
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  target_link_libraries(${name} PRIVATE lpbf)
endforeach()
