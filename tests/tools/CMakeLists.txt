# Tests for tools/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(docs_in_sync_test docs_in_sync_test.cc LIBS evortho_core)
# The installed package works for an external project (find_package(evortho)).
add_test(NAME install_consumer
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(install_consumer PROPERTIES TIMEOUT 600)
