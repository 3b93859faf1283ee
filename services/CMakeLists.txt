add_subdirectory(common)
add_subdirectory(extraction)
add_subdirectory(integration)
add_subdirectory(acquisition)
