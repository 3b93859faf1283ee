add_subdirectory(acquisition)
add_subdirectory(extraction)
add_subdirectory(common)
add_subdirectory(hmi-bridge)
