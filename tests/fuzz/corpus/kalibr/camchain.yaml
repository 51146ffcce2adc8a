cam0:
  camera_model: pinhole
  intrinsics: [1700.5, 1701.2, 1024.3, 768.1]
  distortion_model: radtan
  distortion_coeffs: [-0.1, 0.02, 0.001, -0.0005]
  resolution: [2048, 1536]
  rostopic: /flir/image_raw
  T_cam_imu:
  - [1.0, 0.0, 0.0, 0.01]
  - [0.0, 1.0, 0.0, 0.02]
  - [0.0, 0.0, 1.0, 0.03]
  - [0.0, 0.0, 0.0, 1.0]
cam1:
  camera_model: pinhole
  intrinsics: [1000, 1000, 640, 360]
  distortion_model: equidistant
  distortion_coeffs: [0.01, 0.0, 0.0, 0.0]
  resolution: [1280, 720]
  T_cn_cnm1:
  - [0.99995, -0.0099998, 0.0, 0.05]
  - [0.0099998, 0.99995, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
