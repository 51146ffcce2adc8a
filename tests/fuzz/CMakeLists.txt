# libFuzzer targets, one per parser (EVORTHO_FUZZ=ON, clang; see
# scripts/fuzz.sh and docs/reliability.md "Fuzzing"). Only the libraries the
# parsers live in (evortho_core, evortho_io) are instrumented.
include(${CMAKE_CURRENT_LIST_DIR}/targets.cmake)
if(NOT EVORTHO_FUZZ)
  # Normal (Release) build: replay the kept regression inputs and the seed
  # corpus of every target through the same entry points (no libFuzzer).
  foreach(t IN LISTS EVORTHO_FUZZ_TARGETS)
    add_executable(fuzz_replay_${t} ${t}_fuzzer.cc replay_main.cc fuzz_util.cc)
    target_compile_options(fuzz_replay_${t} PRIVATE ${EVORTHO_WARNINGS})
    target_include_directories(fuzz_replay_${t} PRIVATE ${PROJECT_SOURCE_DIR})
    target_link_libraries(fuzz_replay_${t} PRIVATE evortho_io)
    # regressions/<t> may not exist yet: the replay skips missing folders.
    add_test(NAME fuzz_replay.${t} COMMAND fuzz_replay_${t}
      ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t} ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${t})
    set_tests_properties(fuzz_replay.${t} PROPERTIES LABELS fast)
  endforeach()
  target_link_libraries(fuzz_replay_frames_folder PRIVATE opencv_imgcodecs)
  target_link_libraries(fuzz_replay_events_h5_layout PRIVATE hdf5::hdf5 ${HDF5_C_LIBRARIES})
  target_include_directories(fuzz_replay_events_h5_layout PRIVATE ${HDF5_INCLUDE_DIRS})
  # Writer of the hand-made HDF5 / MCAP / CDR seeds (run by hand, not by CI).
  add_executable(fuzz_make_seeds EXCLUDE_FROM_ALL make_seeds.cc ../io/m3ed_writer.cc)
  target_include_directories(fuzz_make_seeds PRIVATE ${PROJECT_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
  target_link_libraries(fuzz_make_seeds PRIVATE evortho_io evortho_mcap_writer GTest::gtest opencv_imgproc hdf5::hdf5
    ${HDF5_C_LIBRARIES})
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "EVORTHO_FUZZ=ON needs clang: -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang")
endif()
# UB aborts (no recovery) so that libFuzzer records it as a crash.
set(EVORTHO_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=undefined
  -fno-omit-frame-pointer)
foreach(lib evortho_core evortho_io)
  target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link ${EVORTHO_SANITIZERS})
endforeach()

add_library(evortho_fuzz_util STATIC fuzz_util.cc)
target_include_directories(evortho_fuzz_util PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(evortho_fuzz_util PRIVATE ${EVORTHO_SANITIZERS})
target_link_libraries(evortho_fuzz_util PUBLIC evortho_core)

# evortho_fuzzer(NAME [LIBS...]): fuzz_NAME from NAME_fuzzer.cc.
function(evortho_fuzzer name)
  add_executable(fuzz_${name} ${name}_fuzzer.cc)
  target_compile_options(fuzz_${name} PRIVATE ${EVORTHO_WARNINGS} -fsanitize=fuzzer ${EVORTHO_SANITIZERS})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer ${EVORTHO_SANITIZERS})
  target_link_libraries(fuzz_${name} PRIVATE evortho_fuzz_util evortho_io ${ARGN})
endfunction()

foreach(t IN LISTS EVORTHO_FUZZ_TARGETS)
  evortho_fuzzer(${t})
endforeach()
target_link_libraries(fuzz_frames_folder PRIVATE opencv_imgcodecs)
target_link_libraries(fuzz_events_h5_layout PRIVATE hdf5::hdf5 ${HDF5_C_LIBRARIES})
target_include_directories(fuzz_events_h5_layout PRIVATE ${HDF5_INCLUDE_DIRS})
