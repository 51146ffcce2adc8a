# Tests for ortho/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(ortho_test orthomosaic_test.cc exposure_test.cc synthetic_scene.cc LIBS evortho_ortho)
