flatsight_add_bench(bench_flatness SOURCES flatness_bench.cpp LIBS flatsight::flatness)
# The reference loops are compiled like libs/flatness, so that the ratios compare code, not flags.
target_compile_options(bench_flatness PRIVATE
  -fno-math-errno -fno-trapping-math -ftree-vectorize -fvect-cost-model=dynamic -ffp-contract=off)
