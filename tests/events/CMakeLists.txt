# Tests for events/ (see tests/CMakeLists.txt: evortho_test)
