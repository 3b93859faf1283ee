# Benchmarks (Google Benchmark). Each writes JSON with --benchmark_format=json or
# --benchmark_out=FILE; bench/run_all.sh runs them all and collects the JSON in build/bench/.
find_package(benchmark REQUIRED)

function(flatsight_add_bench name)
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE benchmark::benchmark ${B_LIBS})
  flatsight_set_warnings(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endfunction()

foreach(sub geometry sim stripe flatness accuracy services recording)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
