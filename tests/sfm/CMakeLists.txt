# Tests for sfm/ (see tests/CMakeLists.txt: evortho_test)
