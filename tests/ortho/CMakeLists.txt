# Tests for ortho/ (see tests/CMakeLists.txt: evortho_test)
