include(GoogleTest)

# CTest labels: `ctest -L fast` runs the unit tests, `ctest -L slow` the
# binaries that build whole mosaics, read the real sets or drive the CLI.
set(EVORTHO_SLOW_TESTS build_example_test compare_test cli_behaviour_test determinism_test soak_test
  resume_test recording_test prepare_test pipeline_test sfm_reconstruction_test sfm_rotation_averaging_test
  ortho_visibility_test sim_test survey_test learned_frames_test)

# evortho_test(NAME SOURCES... LIBS libs...): one GoogleTest executable.
function(evortho_test name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_compile_options(${name} PRIVATE ${EVORTHO_WARNINGS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} evortho_testing GTest::gtest GTest::gtest_main)
  set(label fast)
  if(name IN_LIST EVORTHO_SLOW_TESTS)
    set(label slow)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120
    PROPERTIES ENVIRONMENT "EVORTHO_CLI=$<TARGET_FILE:evortho>" LABELS ${label})
endfunction()

add_library(evortho_testing STATIC testing/testing.cc)
target_include_directories(evortho_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(evortho_testing PUBLIC evortho_core GTest::gtest)
target_compile_definitions(evortho_testing PUBLIC
  EVORTHO_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  EVORTHO_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
  EVORTHO_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")

add_subdirectory(core)
add_subdirectory(io)
add_subdirectory(events)
add_subdirectory(sim)
add_subdirectory(sfm)
add_subdirectory(ortho)
add_subdirectory(eval)
add_subdirectory(pipeline)
add_subdirectory(tools)
add_subdirectory(e2e)
if(NOT EVORTHO_FUZZ)
  add_subdirectory(fuzz)  # replay of the fuzz regressions and corpus
endif()
