# Tests for sim/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(sim_test
  camera_test.cc
  cars_test.cc
  end_to_end_test.cc
  sensors_test.cc
  LIBS evortho_sim evortho_events evortho_io hdf5::hdf5 ${HDF5_C_LIBRARIES} nlohmann_json::nlohmann_json opencv_imgcodecs)
target_include_directories(sim_test PRIVATE ${HDF5_INCLUDE_DIRS})
# The named steps of Simulate (fast).
evortho_test(sim_steps_test simulate_steps_test.cc
  LIBS evortho_sim evortho_io nlohmann_json::nlohmann_json)
