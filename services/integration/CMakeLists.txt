add_library(flatsight_integration_shell STATIC src/mapping.cpp)
target_include_directories(flatsight_integration_shell PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(flatsight_integration_shell PUBLIC flatsight::pipeline flatsight::idl)
flatsight_set_warnings(flatsight_integration_shell)

add_executable(flatsight-integration src/main.cpp)
target_link_libraries(flatsight-integration PRIVATE
  flatsight_integration_shell flatsight::dds flatsight::common flatsight::geometry CLI11::CLI11)
flatsight_set_warnings(flatsight-integration)

# `cmake --install build` puts the service in <prefix>/bin (deploy/systemd/ expects /usr/local/bin).
install(TARGETS flatsight-integration RUNTIME DESTINATION bin)
