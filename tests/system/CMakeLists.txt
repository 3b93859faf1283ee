add_library(flatsight_test_support STATIC ../support/process.cpp)
target_include_directories(flatsight_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../support)
flatsight_set_warnings(flatsight_test_support)

add_executable(dds_peer dds_peer.cpp)
target_link_libraries(dds_peer PRIVATE flatsight::dds)
flatsight_set_warnings(dds_peer)
set_target_properties(dds_peer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

flatsight_add_test(NAME system_dds_types SOURCES dds_types_test.cpp
  LIBS flatsight_test_support LABELS system TIMEOUT 600)
target_compile_definitions(system_dds_types PRIVATE DDS_PEER="$<TARGET_FILE:dds_peer>")
add_dependencies(system_dds_types dds_peer flatsight)

flatsight_add_test(NAME system_acquisition SOURCES acquisition_test.cpp
  LIBS flatsight_test_support flatsight::dds LABELS system TIMEOUT 300)
add_dependencies(system_acquisition flatsight-acquisition)

flatsight_add_test(NAME system_extraction_service SOURCES extraction_service_test.cpp
  LIBS flatsight_test_support flatsight::dds flatsight::sim LABELS system TIMEOUT 600)
add_dependencies(system_extraction_service flatsight flatsight-extraction)

flatsight_add_test(NAME system_chain_services SOURCES chain_services_test.cpp
  LIBS flatsight_test_support flatsight::dds LABELS system TIMEOUT 600)
add_dependencies(system_chain_services flatsight flatsight-acquisition flatsight-extraction flatsight-integration)

flatsight_add_test(NAME system_hmi_bridge SOURCES hmi_bridge_test.cpp
  LIBS flatsight_test_support flatsight::dds LABELS system TIMEOUT 600)
add_dependencies(system_hmi_bridge flatsight-hmi-bridge)
