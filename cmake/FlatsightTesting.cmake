# Test registration helpers (Catch2 v2, as shipped by Debian).
#
# flatsight_add_test(NAME <name> SOURCES <files...> LIBS <targets...> [LABELS <labels...>]
#                    [TIMEOUT <seconds>])
#   builds one Catch2 executable linked with the shared Catch2 main and registers it with CTest.
#   Tests run with the build's bin/ directory in FLATSIGHT_BIN_DIR and the source tree in
#   FLATSIGHT_SOURCE_DIR, so system tests can start the real binaries.
function(flatsight_add_test)
  cmake_parse_arguments(T "" "NAME;TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT T_NAME OR NOT T_SOURCES)
    message(FATAL_ERROR "flatsight_add_test: NAME and SOURCES are required")
  endif()
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE flatsight_catch_main ${T_LIBS})
  flatsight_set_warnings(${T_NAME})
  set_target_properties(${T_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_test(NAME ${T_NAME} COMMAND ${T_NAME})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  set_tests_properties(${T_NAME} PROPERTIES
    TIMEOUT ${T_TIMEOUT}
    LABELS "${T_LABELS}"
    ENVIRONMENT "FLATSIGHT_BIN_DIR=${CMAKE_BINARY_DIR}/bin;FLATSIGHT_SOURCE_DIR=${PROJECT_SOURCE_DIR};FLATSIGHT_REALDATA_DIR=${PROJECT_SOURCE_DIR}/../shared/realdata")
endfunction()
