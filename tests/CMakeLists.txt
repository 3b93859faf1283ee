find_package(Catch2 2 REQUIRED)
add_library(flatsight_catch_main STATIC catch_main.cpp)
target_link_libraries(flatsight_catch_main PUBLIC Catch2::Catch2)

add_subdirectory(unit)
add_subdirectory(service)
add_subdirectory(checks)
add_subdirectory(system)
add_subdirectory(system/faults)
