# Tests for tools/ (see tests/CMakeLists.txt: evortho_test)
