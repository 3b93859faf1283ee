add_subdirectory(flatsight)
