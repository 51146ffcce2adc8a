# Benchmarks (not tests): figures go to docs/.
add_executable(sfm_bench sfm_bench.cc)
target_compile_options(sfm_bench PRIVATE ${EVORTHO_WARNINGS})
target_link_libraries(sfm_bench PRIVATE evortho_sfm evortho_io evortho_core)
add_executable(bench_reconstruction bench_reconstruction.cc)
target_compile_options(bench_reconstruction PRIVATE ${EVORTHO_WARNINGS})
target_link_libraries(bench_reconstruction PRIVATE evortho_events)
add_executable(eval_prepare eval_prepare.cc)
target_compile_options(eval_prepare PRIVATE ${EVORTHO_WARNINGS})
target_link_libraries(eval_prepare PRIVATE evortho_pipeline evortho_sim evortho_eval evortho_events evortho_io opencv_imgproc)
add_executable(bench_event_io bench_event_io.cc)
target_compile_options(bench_event_io PRIVATE ${EVORTHO_WARNINGS})
target_link_libraries(bench_event_io PRIVATE evortho_io evortho_core)
add_executable(event_count_image event_count_image.cc)
target_compile_options(event_count_image PRIVATE ${EVORTHO_WARNINGS})
target_link_libraries(event_count_image PRIVATE evortho_io evortho_core opencv_core)
add_executable(ortho_bench ortho_bench.cc)
target_compile_options(ortho_bench PRIVATE ${EVORTHO_WARNINGS})
# libtiff: the warped layers for enblend carry XPOSITION/YPOSITION tags.
find_package(TIFF REQUIRED)
target_link_libraries(ortho_bench PRIVATE evortho_ortho evortho_io evortho_core opencv_imgcodecs opencv_imgproc CLI11::CLI11 TIFF::TIFF)
add_executable(dsm_bench dsm_bench.cc)
target_compile_options(dsm_bench PRIVATE ${EVORTHO_WARNINGS})
target_link_libraries(dsm_bench PRIVATE evortho_ortho evortho_sfm evortho_io evortho_core CLI11::CLI11)
# Bags: MCAP read throughput / memory, sequence folder -> bag (test writers).
add_executable(bench_bag bench_bag.cc ../tests/testing/sequence_bag.cc ../tests/io/mcap_writer.cc)
target_compile_options(bench_bag PRIVATE ${EVORTHO_WARNINGS})
target_include_directories(bench_bag PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_bag PRIVATE evortho_events evortho_io evortho_core opencv_imgcodecs zstd lz4 ${EVORTHO_LIBDEFLATE})
# Matching diagnostic (issue 22): per-pair counts, FLANN against brute force.
add_executable(matching_diagnostic matching_diagnostic.cc)
target_compile_options(matching_diagnostic PRIVATE ${EVORTHO_WARNINGS})
target_link_libraries(matching_diagnostic PRIVATE evortho_sfm evortho_io evortho_core OpenMP::OpenMP_CXX)
# Soak (issue 18): N builds of a synthetic survey in one process, RSS and
# equality per run (the test-suite version is tests/e2e/soak_test).
add_executable(soak_bench soak_bench.cc ../tests/e2e/repro_build.cc ../tests/sfm/synthetic.cc)
target_compile_options(soak_bench PRIVATE ${EVORTHO_WARNINGS})
target_include_directories(soak_bench PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(soak_bench PRIVATE evortho_pipeline evortho_sfm evortho_core CLI11::CLI11 GDAL::GDAL
  nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX opencv_imgproc)
# Invalid events for scripts/reliability_cases.sh (issue 18).
add_executable(make_invalid_events make_invalid_events.cc)
target_compile_options(make_invalid_events PRIVATE ${EVORTHO_WARNINGS})
target_include_directories(make_invalid_events PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(make_invalid_events PRIVATE evortho_io evortho_core hdf5::hdf5 ${HDF5_C_LIBRARIES})
# Seam step and moving-car ghost area of a mosaic (issue 21, docs/ortho.md).
add_executable(mosaic_seams_ghosts mosaic_seams_ghosts.cc)
target_compile_options(mosaic_seams_ghosts PRIVATE ${EVORTHO_WARNINGS})
target_link_libraries(mosaic_seams_ghosts PRIVATE evortho_io evortho_core opencv_imgproc opencv_imgcodecs)
