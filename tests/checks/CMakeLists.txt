add_test(NAME check_libs_pure
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/check_libs_pure.sh ${PROJECT_SOURCE_DIR})
add_test(NAME check_no_generated_code
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/check_no_generated_code.sh ${PROJECT_SOURCE_DIR})
# The checks must catch what they look for: run them on a planted tree.
add_test(NAME check_checks_catch_violations
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/check_checks.sh ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(check_libs_pure check_no_generated_code check_checks_catch_violations
  PROPERTIES LABELS checks)
