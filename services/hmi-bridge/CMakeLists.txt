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

# The coil archive (SQLite): a library of its own, for the bridge and `flatsight archive`.
find_package(SQLite3 REQUIRED)
add_library(flatsight_hmi_bridge_archive STATIC src/web/archive.cpp)
add_library(flatsight::hmi_bridge_archive ALIAS flatsight_hmi_bridge_archive)
target_include_directories(flatsight_hmi_bridge_archive PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src/web)
target_link_libraries(flatsight_hmi_bridge_archive
  PUBLIC flatsight::flatness PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json Threads::Threads)
flatsight_set_warnings(flatsight_hmi_bridge_archive)

# The operators' web page (HTTP, server-sent events, the archive's history), without DDS. The
# page's files are compiled in (embed_web.cmake), so the binary serves them from anywhere.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
set(FLATSIGHT_WEB_FILES index.html app.js style.css)
set(web_sources "")
foreach(f IN LISTS FLATSIGHT_WEB_FILES)
  list(APPEND web_sources ${CMAKE_CURRENT_SOURCE_DIR}/web/${f})
endforeach()
list(JOIN FLATSIGHT_WEB_FILES "," web_files)
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp
          -DFILES=${web_files} -DDIR=${CMAKE_CURRENT_SOURCE_DIR}/web
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_web.cmake
  DEPENDS ${web_sources} ${CMAKE_CURRENT_SOURCE_DIR}/embed_web.cmake
  COMMENT "Embedding the operators' page" VERBATIM)
add_library(flatsight_hmi_bridge_web STATIC
  src/web/live_hub.cpp src/web/web_server.cpp ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp)
add_library(flatsight::hmi_bridge_web ALIAS flatsight_hmi_bridge_web)
target_include_directories(flatsight_hmi_bridge_web PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src/web)
target_link_libraries(flatsight_hmi_bridge_web
  PUBLIC flatsight::hmi_bridge_archive flatsight::flatness nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE PkgConfig::HTTPLIB)
flatsight_set_warnings(flatsight_hmi_bridge_web)

add_executable(flatsight-hmi-bridge src/main.cpp src/mapping.cpp src/web_role.cpp)
target_link_libraries(flatsight-hmi-bridge PRIVATE
  flatsight::hmi_bridge_modbus flatsight::hmi_bridge_web flatsight::dds flatsight::pipeline CLI11::CLI11)
flatsight_set_warnings(flatsight-hmi-bridge)

# `cmake --install build` puts the service in <prefix>/bin (deploy/systemd/ expects /usr/local/bin).
install(TARGETS flatsight-hmi-bridge RUNTIME DESTINATION bin)
