evortho_test(core_test camera_test.cc geodesy_test.cc attitude_test.cc LIBS evortho_core)
