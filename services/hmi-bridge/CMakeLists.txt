# The PLC bridge. The Modbus side (register map, image, server, client, configuration) is a
# library without DDS, so that its unit tests and the request fuzzer need no participant.
add_library(flatsight_hmi_bridge_modbus STATIC
  src/register_map.cpp
  src/bridge_state.cpp
  src/modbus_server.cpp
  src/modbus_client.cpp
  src/config.cpp)
add_library(flatsight::hmi_bridge_modbus ALIAS flatsight_hmi_bridge_modbus)
target_include_directories(flatsight_hmi_bridge_modbus PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(flatsight_hmi_bridge_modbus
  PUBLIC flatsight::common nlohmann_json::nlohmann_json PkgConfig::MODBUS Threads::Threads)
flatsight_set_warnings(flatsight_hmi_bridge_modbus)

add_executable(flatsight-hmi-bridge src/main.cpp src/mapping.cpp)
target_link_libraries(flatsight-hmi-bridge PRIVATE
  flatsight::hmi_bridge_modbus flatsight::dds flatsight::pipeline CLI11::CLI11)
flatsight_set_warnings(flatsight-hmi-bridge)

# `cmake --install build` puts the service in <prefix>/bin (deploy/systemd/ expects /usr/local/bin).
install(TARGETS flatsight-hmi-bridge RUNTIME DESTINATION bin)
