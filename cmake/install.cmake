# Installation: shared libraries, headers under include/evortho/<layer>/,
# the umbrella header include/evortho/evortho.h, and the CMake package
# (evorthoConfig.cmake with the imported target evortho::evortho).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# evortho::evortho = every layer.
add_library(evortho_all INTERFACE)
set_target_properties(evortho_all PROPERTIES EXPORT_NAME evortho)
target_link_libraries(evortho_all INTERFACE evortho_pipeline evortho_sim evortho_eval evortho_ortho
  evortho_events evortho_sfm evortho_io evortho_core)
target_include_directories(evortho_all INTERFACE $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)

install(TARGETS evortho_core evortho_io evortho_events evortho_sim evortho_sfm evortho_ortho
  evortho_eval evortho_pipeline evortho_all
  EXPORT evorthoTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
foreach(layer core io events sim sfm ortho eval pipeline)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${layer}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/evortho/${layer}
    FILES_MATCHING PATTERN "*.h" PATTERN "*_internal.h" EXCLUDE)
endforeach()
install(FILES ${PROJECT_SOURCE_DIR}/pipeline/evortho.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/evortho)
install(EXPORT evorthoTargets NAMESPACE evortho:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/evortho)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/evorthoConfig.cmake.in
  ${PROJECT_BINARY_DIR}/evorthoConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/evortho)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/evorthoConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/evorthoConfig.cmake ${PROJECT_BINARY_DIR}/evorthoConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/evortho)
# The learned event-reconstruction model (events/reconstruction.h LearnedModelSpec).
install(FILES ${PROJECT_SOURCE_DIR}/models/recon_unet.onnx DESTINATION ${CMAKE_INSTALL_DATADIR}/evortho/models)
