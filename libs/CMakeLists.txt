# Pure libraries: std, Eigen, OpenCV, zlib (and small header-only helpers) only. No DDS, no Modbus:
# tests/checks/check_libs_pure.sh enforces it.
add_subdirectory(common)
add_subdirectory(geometry)
add_subdirectory(sim)
add_subdirectory(stripe)
add_subdirectory(flatness)
add_subdirectory(pipeline)
add_subdirectory(recording)
