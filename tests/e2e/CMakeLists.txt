# Tests for e2e/ (see tests/CMakeLists.txt: evortho_test)
