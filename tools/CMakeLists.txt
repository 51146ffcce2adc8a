add_executable(evortho
  main.cc
  option_checks.cc
  terminal_sink.cc
  cmd_build.cc
  cmd_compare.cc
  cmd_demo.cc
  cmd_eval.cc
  cmd_eval_poses.cc
  cmd_inspect.cc
  cmd_prepare.cc
  cmd_run_plan.cc
  cmd_simulate.cc
  cmd_survey.cc
  cmd_sync.cc
)
target_compile_options(evortho PRIVATE ${EVORTHO_WARNINGS})
target_compile_definitions(evortho PRIVATE EVORTHO_VERSION="${PROJECT_VERSION}")
target_include_directories(evortho PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(evortho PRIVATE
  evortho_pipeline evortho_sim evortho_eval evortho_ortho evortho_events evortho_sfm evortho_io
  evortho_core CLI11::CLI11 nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
install(TARGETS evortho RUNTIME DESTINATION bin)
