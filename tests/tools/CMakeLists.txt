# Tests for tools/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(docs_in_sync_test docs_in_sync_test.cc LIBS evortho_core)
# The defaults --help shows are the options structs' (tools/option_binder.h).
evortho_test(cli_defaults_test cli_defaults_test.cc LIBS evortho_pipeline)
# The installed package works for an external project (find_package(evortho)).
add_test(NAME install_consumer
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(install_consumer PROPERTIES TIMEOUT 600 LABELS slow)
# Layers: the table in docs/architecture.md against CMake and every #include,
# and the build refusing an upward include (sfm -> ortho) but not a permitted one.
evortho_test(layers_test layers_test.cc LIBS evortho_core)
foreach(probe upward permitted)
  add_library(${probe}_include_probe OBJECT EXCLUDE_FROM_ALL ${probe}_include_probe.cc)
  target_link_libraries(${probe}_include_probe PRIVATE evortho_sfm)
endforeach()
add_test(NAME Layers.UpwardIncludeDoesNotCompile
  COMMAND ${CMAKE_COMMAND} --build ${PROJECT_BINARY_DIR} --target upward_include_probe)
set_tests_properties(Layers.UpwardIncludeDoesNotCompile PROPERTIES
  PASS_REGULAR_EXPRESSION "ortho/orthomosaic.h: No such file or directory" LABELS fast)
add_test(NAME Layers.PermittedIncludeCompiles
  COMMAND ${CMAKE_COMMAND} --build ${PROJECT_BINARY_DIR} --target permitted_include_probe)
set_tests_properties(Layers.PermittedIncludeCompiles PROPERTIES LABELS fast)
# No library function over 150 lines unless tests/tools/long_functions_allowlist.txt
# lists it (and then it may not grow); the tool's own test on a fixture.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME FunctionLengths.Library
  COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/scripts/function_lengths.py --root ${PROJECT_SOURCE_DIR}
    --max-lines 150 --allowlist ${CMAKE_CURRENT_SOURCE_DIR}/long_functions_allowlist.txt)
add_test(NAME FunctionLengths.SelfTest
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/function_lengths_test.py)
set_tests_properties(FunctionLengths.Library FunctionLengths.SelfTest PROPERTIES LABELS fast)
