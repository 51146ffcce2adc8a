cmake_minimum_required(VERSION 3.18)
project(evortho VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: the pipeline is compute bound and Debug is 10x slower.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(EVORTHO_BUILD_TESTS "Build the GoogleTest suite" ON)
# libFuzzer targets of the parsers (tests/fuzz, clang only; scripts/fuzz.sh
# configures a separate sanitizer build with it).
option(EVORTHO_FUZZ "Build the libFuzzer targets with ASan/UBSan" OFF)
# Shared libraries: the installed package then carries only the public
# dependencies (Ceres, FLANN, HDF5, GDAL stay private).
option(BUILD_SHARED_LIBS "Build shared libraries" ON)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../lib;$ORIGIN")

set(EVORTHO_WARNINGS -Wall -Wextra -Wno-unused-parameter -Wno-sign-compare)

# Dependencies: Debian 12 packages only (see README).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d flann calib3d dnn)
find_package(GDAL REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(OpenMP REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
list(APPEND CMAKE_MODULE_PATH "/usr/share/cmake/geographiclib" "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
find_package(GeographicLib REQUIRED)

# Helper: a library of this project with warnings and repository-rooted includes.
# Layers (docs/architecture.md, "Layers"): a library sees the headers of its
# own folder and of the folders listed for it, nothing else. Its include root
# is a folder of symbolic links in the build tree, so an upward or sideways
# include does not compile. tests/tools/layers_test.cc checks this table
# against the docs and every #include of the tree.
set(EVORTHO_LAYERS_core core)
set(EVORTHO_LAYERS_io core io)
set(EVORTHO_LAYERS_events core io events)
set(EVORTHO_LAYERS_sim core io events sim)
set(EVORTHO_LAYERS_sfm core io sfm)
set(EVORTHO_LAYERS_ortho core io sfm ortho)
set(EVORTHO_LAYERS_eval core io eval)
set(EVORTHO_LAYERS_pipeline core io events sfm ortho eval pipeline)

function(evortho_library name layer)
  add_library(${name} ${ARGN})
  target_compile_options(${name} PRIVATE ${EVORTHO_WARNINGS})
  set(root ${PROJECT_BINARY_DIR}/layers/${layer})
  file(MAKE_DIRECTORY ${root})
  foreach(dir ${EVORTHO_LAYERS_${layer}})
    file(CREATE_LINK ${PROJECT_SOURCE_DIR}/${dir} ${root}/${dir} SYMBOLIC)
  endforeach()
  target_include_directories(${name} PUBLIC
    $<BUILD_INTERFACE:${root}>
    $<INSTALL_INTERFACE:include/evortho>)
endfunction()

# Layers, bottom to top: core <- io <- events, sfm <- ortho <- tools.
add_subdirectory(core)
add_subdirectory(io)
add_subdirectory(events)
add_subdirectory(sim)
add_subdirectory(sfm)
add_subdirectory(ortho)
add_subdirectory(eval)
add_subdirectory(pipeline)
add_subdirectory(tools)
include(cmake/install.cmake)
option(EVORTHO_BUILD_BENCH "Build the benchmarks in bench/ (plain executables)" ON)
if(EVORTHO_BUILD_BENCH AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt")
  add_subdirectory(bench)
endif()

if(EVORTHO_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(EVORTHO_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
