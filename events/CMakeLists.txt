evortho_library(evortho_events
  placeholder.cc
)
target_link_libraries(evortho_events PUBLIC evortho_io evortho_core
  PRIVATE OpenMP::OpenMP_CXX)
