#include "events/remap.h"

#include <opencv2/imgproc.hpp>

namespace evortho {

cv::Mat GroundPlaneRemapMap(const Camera& target, const Camera& source,
                            const Rigid3d& source_from_target, double range_m) {
  cv::Mat map(target.height, target.width, CV_32FC2);
  const Eigen::Matrix3d R = source_from_target.rotation.toRotationMatrix();
  const Eigen::Vector3d t = source_from_target.translation;
#pragma omp parallel for schedule(static)
  for (int y = 0; y < target.height; ++y) {
    cv::Vec2f* row = map.ptr<cv::Vec2f>(y);
    for (int x = 0; x < target.width; ++x) {
      // Ray with z = 1, so the ground point at depth range_m is ray * range.
      const Eigen::Vector3d ray = target.CamFromImg(Eigen::Vector2d(x, y));
      const Eigen::Vector3d p_source = R * (ray * range_m) + t;
      if (p_source.z() <= 1e-9) {
        row[x] = cv::Vec2f(-1.f, -1.f);
        continue;
      }
      const Eigen::Vector2d px = source.ImgFromCam(p_source);
      row[x] = cv::Vec2f(static_cast<float>(px.x()), static_cast<float>(px.y()));
    }
  }
  return map;
}

cv::Mat UndistortMap(const Camera& distorted, const Camera& pinhole) {
  cv::Mat map(pinhole.height, pinhole.width, CV_32FC2);
#pragma omp parallel for schedule(static)
  for (int y = 0; y < pinhole.height; ++y) {
    cv::Vec2f* row = map.ptr<cv::Vec2f>(y);
    for (int x = 0; x < pinhole.width; ++x) {
      const Eigen::Vector3d ray = pinhole.CamFromImg(Eigen::Vector2d(x, y));
      const Eigen::Vector2d px = distorted.ImgFromCam(ray);
      row[x] = cv::Vec2f(static_cast<float>(px.x()), static_cast<float>(px.y()));
    }
  }
  return map;
}

Camera PinholeOf(const Camera& camera) {
  Camera pinhole = camera;
  pinhole.distortion = DistortionModel::kNone;
  pinhole.coeffs = {0, 0, 0, 0};
  return pinhole;
}

cv::Mat ApplyRemap(const cv::Mat& source_image, const cv::Mat& map, cv::Mat* valid) {
  cv::Mat out;
  cv::remap(source_image, out, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar::all(0));
  if (valid != nullptr) {
    // Valid only where all four bilinear taps lie inside the source.
    *valid = cv::Mat(map.size(), CV_8U);
    const float xmax = static_cast<float>(source_image.cols - 1);
    const float ymax = static_cast<float>(source_image.rows - 1);
    for (int y = 0; y < map.rows; ++y) {
      const cv::Vec2f* m = map.ptr<cv::Vec2f>(y);
      uint8_t* v = valid->ptr<uint8_t>(y);
      for (int x = 0; x < map.cols; ++x) {
        v[x] = (m[x][0] >= 0 && m[x][1] >= 0 && m[x][0] <= xmax && m[x][1] <= ymax) ? 255 : 0;
      }
    }
  }
  return out;
}

}  // namespace evortho
