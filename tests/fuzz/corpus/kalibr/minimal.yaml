cam0:
  camera_model: pinhole
  intrinsics: [8, 8, 3.5, 3.5]
  distortion_model: none
  distortion_coeffs: []
  resolution: [8, 8]
