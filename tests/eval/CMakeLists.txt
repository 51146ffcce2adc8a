# Tests for eval/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(eval_test metrics_test.cc registration_test.cc evaluation_test.cc shift_by_height_test.cc
  LIBS evortho_eval evortho_io opencv_imgproc opencv_imgcodecs)
evortho_test(eval_pose_evaluation_test pose_evaluation_test.cc pose_files_test.cc
  LIBS evortho_eval evortho_io evortho_core opencv_imgcodecs)
