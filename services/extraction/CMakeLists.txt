add_library(flatsight_extraction_shell STATIC src/mapping.cpp src/settings.cpp)
target_include_directories(flatsight_extraction_shell PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(flatsight_extraction_shell
  PUBLIC flatsight::pipeline flatsight::idl opencv_core
  PRIVATE flatsight::common flatsight::recording)
flatsight_set_warnings(flatsight_extraction_shell)

add_executable(flatsight-extraction src/main.cpp)
target_link_libraries(flatsight-extraction PRIVATE
  flatsight_extraction_shell flatsight::dds flatsight::common CLI11::CLI11)
flatsight_set_warnings(flatsight-extraction)

# `cmake --install build` puts the service in <prefix>/bin (deploy/systemd/ expects /usr/local/bin).
install(TARGETS flatsight-extraction RUNTIME DESTINATION bin)
