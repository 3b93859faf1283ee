# The recorder. Its logic (queues, compression workers, the writer thread, modes, paths, limits,
# configuration) is a library without DDS, tested without a participant; main.cpp is the DDS shell.
add_library(flatsight_recorder_core STATIC
  src/frame_cdr.cpp
  src/recorder.cpp
  src/config.cpp)
add_library(flatsight::recorder_core ALIAS flatsight_recorder_core)
target_include_directories(flatsight_recorder_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_recorder_core PUBLIC flatsight::recording flatsight::common Threads::Threads)
flatsight_set_warnings(flatsight_recorder_core)

add_executable(flatsight-recorder src/main.cpp)
target_link_libraries(flatsight-recorder PRIVATE flatsight::recorder_core flatsight::dds CLI11::CLI11)
target_compile_definitions(flatsight-recorder PRIVATE FLATSIGHT_VERSION="${PROJECT_VERSION}")
flatsight_set_warnings(flatsight-recorder)

# `cmake --install build` puts the service in <prefix>/bin (deploy/systemd/ expects /usr/local/bin).
install(TARGETS flatsight-recorder RUNTIME DESTINATION bin)
