# Benchmarks (not tests): figures go to docs/.
add_executable(sfm_bench sfm_bench.cc)
target_compile_options(sfm_bench PRIVATE ${EVORTHO_WARNINGS})
target_link_libraries(sfm_bench PRIVATE evortho_sfm evortho_io evortho_core)
