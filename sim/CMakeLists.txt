# The flight simulator: worlds, cameras (frames and events), sensors, flights.
evortho_library(evortho_sim sim
  camera.cc
  flight.cc
  sensors.cc
  world.cc
  simulator.cc
  simulate_event_stream.cc
  simulate_rgb_frames.cc
  simulate_sensor_logs.cc
  simulate_sync_files.cc
  simulate_truth_rasters.cc
)
target_link_libraries(evortho_sim PUBLIC evortho_events evortho_io evortho_core opencv_core
  PRIVATE OpenMP::OpenMP_CXX opencv_imgproc nlohmann_json::nlohmann_json)
