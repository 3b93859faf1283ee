# libs/flatness: fibres, eq. (9) integration, I-units, steepness, shape, flatness maps.
# compute_profile's passes (src/profile/, in the order it runs them) are inline templates in
# headers: each of its two builds in integration.cpp inlines them. analyse_shape's passes
# (src/shape/) are ordinary functions, built for the baseline only.
add_library(flatsight_flatness STATIC
  src/fibres.cpp
  src/integration.cpp
  src/profile/state.hpp
  src/profile/rows.hpp
  src/profile/rigid_motion.hpp
  src/profile/false_points.hpp
  src/profile/ends.hpp
  src/profile/coverage.hpp
  src/profile/eq9.hpp
  src/profile/waves.hpp
  src/profile/iunits.hpp
  src/map.cpp
  src/profile.cpp
  src/shape.cpp
  src/shape/passes.hpp
  src/shape/zones.cpp
  src/shape/legendre.cpp
  src/shape/decomposition.cpp
  src/shape/classify.cpp)
add_library(flatsight::flatness ALIAS flatsight_flatness)
target_include_directories(flatsight_flatness PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_flatness PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)
# The per-frame loops over the fibres are the hot spots of the profile computation; let them
# vectorise: no errno from sqrt, no floating-point traps (nothing here reads errno or the FP
# exception flags), and the loop vectoriser with its dynamic cost model (at -O2 GCC only
# vectorises loops that need no runtime checks or epilogue). compute_profile has a second build
# for x86-64-v3 (AVX2), used on processors that have it (integration.cpp); -ffp-contract=off keeps
# a * b + c two roundings there as in the baseline (no FMA contraction), so that both builds give
# the same profiles to the bit.
target_compile_options(flatsight_flatness PRIVATE
  -fno-math-errno -fno-trapping-math -ftree-vectorize -fvect-cost-model=dynamic -ffp-contract=off)
flatsight_set_warnings(flatsight_flatness)
