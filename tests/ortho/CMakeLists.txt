# Tests for ortho/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(ortho_test orthomosaic_test.cc exposure_test.cc dsm_test.cc surface_test.cc synthetic_scene.cc LIBS evortho_ortho)
evortho_test(ortho_seams_test seams_test.cc synthetic_scene.cc LIBS evortho_ortho)
evortho_test(ortho_frame_selection_test frame_selection_test.cc LIBS evortho_ortho)
evortho_test(ortho_visibility_test visibility_test.cc synthetic_scene.cc LIBS evortho_ortho)
# Unit tests of the blend and of the named steps of BuildOrthomosaic.
evortho_test(ortho_steps_test blend_test.cc mosaic_steps_test.cc view_gsd_test.cc synthetic_scene.cc LIBS evortho_ortho)
# Bit depth and band count of the mosaic (16-bit, single band, mixed depths).
evortho_test(ortho_bit_depth_test bit_depth_test.cc synthetic_scene.cc LIBS evortho_ortho)
evortho_test(ortho_movers_test movers_test.cc synthetic_scene.cc LIBS evortho_ortho)
