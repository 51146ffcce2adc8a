# Tests for io/ (see tests/CMakeLists.txt: evortho_test)
