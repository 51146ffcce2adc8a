#include "sfm/direct_georeferencing.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "io/image_io.h"

namespace evortho {
namespace {

constexpr const char* kStage = "direct";
constexpr double kPi = 3.14159265358979323846;

double WrapDeg(double a) {
  while (a > 180) a -= 360;
  while (a <= -180) a += 360;
  return a;
}

// Circular mean of angles in degrees.
double CircularMeanDeg(const std::vector<double>& a) {
  double s = 0, c = 0;
  for (double x : a) {
    s += std::sin(x * kPi / 180);
    c += std::cos(x * kPi / 180);
  }
  return std::atan2(s, c) * 180 / kPi;
}

struct Features {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  double scale = 1;  // full-resolution px per downscaled px
};

Features Detect(const Image& im, int size_px) {
  cv::Mat gray = ToGray8(im.pixels.empty() ? ReadImage(im.path) : im.pixels);
  Features f;
  const int long_side = std::max(gray.cols, gray.rows);
  if (long_side > size_px) {
    f.scale = double(long_side) / size_px;
    cv::resize(gray, gray, cv::Size(), 1 / f.scale, 1 / f.scale, cv::INTER_AREA);
  }
  cv::Ptr<cv::CLAHE> clahe = cv::createCLAHE(2.0, cv::Size(8, 8));
  clahe->apply(gray, gray);
  cv::Ptr<cv::ORB> orb = cv::ORB::create(3000);
  orb->detectAndCompute(gray, cv::noArray(), f.keypoints, f.descriptors);
  return f;
}

// Image flow (px, full resolution) of the image centre from a to b, or empty.
std::optional<Eigen::Vector2d> CentreFlow(const Features& a, const Features& b,
                                          const Camera& cam) {
  if (a.descriptors.rows < 20 || b.descriptors.rows < 20) return std::nullopt;
  cv::BFMatcher matcher(cv::NORM_HAMMING);
  std::vector<std::vector<cv::DMatch>> knn;
  matcher.knnMatch(a.descriptors, b.descriptors, knn, 2);
  std::vector<cv::Point2f> pa, pb;
  for (const auto& m : knn) {
    if (m.size() == 2 && m[0].distance < 0.8 * m[1].distance) {
      pa.push_back(a.keypoints[m[0].queryIdx].pt * a.scale);
      pb.push_back(b.keypoints[m[0].trainIdx].pt * b.scale);
    }
  }
  if (pa.size() < 20) return std::nullopt;
  std::vector<uchar> inliers;
  const cv::Mat A = cv::estimateAffinePartial2D(pa, pb, inliers, cv::RANSAC, 3.0);
  if (A.empty() || cv::countNonZero(inliers) < 20) return std::nullopt;
  const double cx = cam.cx, cy = cam.cy;
  const double x = A.at<double>(0, 0) * cx + A.at<double>(0, 1) * cy + A.at<double>(0, 2);
  const double y = A.at<double>(1, 0) * cx + A.at<double>(1, 1) * cy + A.at<double>(1, 2);
  return Eigen::Vector2d(x - cx, y - cy);
}

}  // namespace

bool DirectGeorefOptions::Check(std::string* error) const {
  if (ground_alt_m && !std::isfinite(*ground_alt_m)) {
    *error = "ground altitude must be finite";
    return false;
  }
  if (motion_image_size_px < 100 || !(max_pair_baseline_m > 0) ||
      !(fallback_agl_m > 0)) {
    *error = "invalid direct georeferencing options";
    return false;
  }
  return true;
}

DirectGeorefSummary DirectGeoreference(const DirectGeorefOptions& options, Scene* scene) {
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "direct georeferencing options");
  Timer timer;
  DirectGeorefSummary summary;
  auto& images = scene->images;
  std::vector<size_t> order(images.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return images[a].t_s < images[b].t_s; });

  // Track heading per image (bearing of the motion through it).
  std::vector<double> track_heading(images.size(), std::numeric_limits<double>::quiet_NaN());
  for (size_t k = 0; k < order.size(); ++k) {
    const size_t lo = order[k == 0 ? 0 : k - 1];
    const size_t hi = order[std::min(order.size() - 1, k + 1)];
    const Eigen::Vector3d d = images[hi].prior.position_in_world - images[lo].prior.position_in_world;
    if (d.head<2>().norm() > 0.1) track_heading[order[k]] = std::atan2(d.x(), d.y()) * 180 / kPi;
  }

  // Image motion between consecutive frames: yaw of the image top and the
  // flying height (H = f * baseline / flow).
  std::vector<std::vector<double>> yaw_estimates(images.size());
  std::vector<double> heights;  // camera height above ground per pair
  std::vector<double> cam_up_for_height;
  std::vector<std::vector<double>> image_heights(images.size());  // per image
  if (options.use_image_motion && images.size() >= 2) {
    std::vector<Features> feats(images.size());
    std::vector<char> failed(images.size(), 0);
    {
      ProgressCounter progress("direct/features", static_cast<int64_t>(images.size()));
#pragma omp parallel for schedule(dynamic)
      for (size_t i = 0; i < images.size(); ++i) {
        if (Sink().IsCancelled()) continue;  // no throw inside OpenMP: skip, throw after
        try {
          feats[i] = Detect(images[i], options.motion_image_size_px);
        } catch (const Error&) {
          failed[i] = 1;
        }
        progress.Step();
      }
    }
    ThrowIfCancelled();
    std::vector<std::pair<size_t, size_t>> pairs;
    for (size_t k = 0; k + 1 < order.size(); ++k) {
      for (size_t j = k + 1; j < std::min(order.size(), k + 3); ++j) pairs.push_back({order[k], order[j]});
    }
    std::vector<std::optional<Eigen::Vector2d>> flows(pairs.size());
#pragma omp parallel for schedule(dynamic)
    for (size_t p = 0; p < pairs.size(); ++p) {
      const auto [a, b] = pairs[p];
      if (failed[a] || failed[b]) continue;
      if (images[a].camera_id != images[b].camera_id) continue;
      const Eigen::Vector3d base = images[b].prior.position_in_world - images[a].prior.position_in_world;
      const double bl = base.head<2>().norm();
      if (bl < options.min_pair_baseline_m || bl > options.max_pair_baseline_m) continue;
      flows[p] = CentreFlow(feats[a], feats[b], scene->cameras.at(images[a].camera_id));
    }
    for (size_t p = 0; p < pairs.size(); ++p) {
      if (!flows[p] || flows[p]->norm() < 2.0) continue;
      const auto [a, b] = pairs[p];
      const Camera& cam = scene->cameras.at(images[a].camera_id);
      const Eigen::Vector3d base = images[b].prior.position_in_world - images[a].prior.position_in_world;
      const double beta = std::atan2(base.x(), base.y()) * 180 / kPi;
      const Eigen::Vector2d& flow = *flows[p];
      // Nadir camera with image top at yaw psi: flow ∝ (-sin(b-psi), cos(b-psi)).
      const double psi = WrapDeg(beta - std::atan2(-flow.x(), flow.y()) * 180 / kPi);
      yaw_estimates[a].push_back(psi);
      yaw_estimates[b].push_back(psi);
      const double f = 0.5 * (cam.fx + cam.fy);
      heights.push_back(f * base.head<2>().norm() / flow.norm());
      image_heights[a].push_back(heights.back());
      image_heights[b].push_back(heights.back());
      cam_up_for_height.push_back(0.5 * (images[a].prior.position_in_world.z() +
                                         images[b].prior.position_in_world.z()));
      ++summary.pairs_measured;
    }
  }

  // Orientation.
  for (size_t i = 0; i < images.size(); ++i) {
    Image& im = images[i];
    Attitude att;
    if (im.attitude) {
      att = *im.attitude;
      ++summary.images_with_attitude;
    } else {
      att.pitch_deg = -90;
      att.roll_deg = 0;
      if (!yaw_estimates[i].empty())
        att.yaw_deg = CircularMeanDeg(yaw_estimates[i]);
      else if (std::isfinite(track_heading[i]))
        att.yaw_deg = track_heading[i];
      else
        att.yaw_deg = 0;
    }
    const Eigen::Matrix3d world_from_cam = WorldFromCamRotation(att);
    const Rigid3d world_from_cam_pose(Eigen::Quaterniond(world_from_cam), im.prior.position_in_world);
    im.cam_from_world = world_from_cam_pose.Inverse();
    im.pose_source = PoseSource::kDirect;
    ++summary.images_posed;
  }

  // Ground height.
  std::vector<double> rel_ground;
  for (const auto& im : images)
    if (im.prior.relative_altitude_m) rel_ground.push_back(im.prior.position_in_world.z() - *im.prior.relative_altitude_m);
  std::vector<double> cam_up;
  for (const auto& im : images) cam_up.push_back(im.prior.position_in_world.z());
  if (options.ground_alt_m) {
    summary.ground_source = "--ground-alt";
    // ENU up at the site centre equals altitude minus the origin altitude.
    summary.ground_up_m = *options.ground_alt_m - scene->site.origin().alt_m;
  } else if (!rel_ground.empty()) {
    summary.ground_source = "relative altitude (XMP)";
    summary.ground_up_m = Median(rel_ground);
  } else if (heights.size() >= 3) {
    std::vector<double> ground;
    for (size_t k = 0; k < heights.size(); ++k) ground.push_back(cam_up_for_height[k] - heights[k]);
    summary.ground_source = Str() << "image motion (" << heights.size() << " pairs)";
    summary.ground_up_m = Median(ground);
  } else {
    summary.ground_source = "fallback (no data: assumed flying height)";
    summary.ground_up_m = Median(cam_up) - options.fallback_agl_m;
    LogWarning(kStage, Str() << "cannot estimate the ground height from the data; assuming "
                             << options.fallback_agl_m << " m below the median camera height (use --ground-alt)");
  }
  scene->ground_up_m = summary.ground_up_m;

  // Consumer GNSS altitude drifts by tens of metres over a flight while the
  // image scale does not: with the ground from image motion, place each
  // camera at its own measured flying height (median of its pairs).
  if (options.use_image_motion_heights && summary.ground_source.rfind("image motion", 0) == 0) {
    for (size_t i = 0; i < images.size(); ++i) {
      if (image_heights[i].empty() || images[i].attitude) continue;
      const double agl = Median(image_heights[i]);
      Rigid3d world_from_cam = images[i].cam_from_world.Inverse();
      world_from_cam.translation.z() = summary.ground_up_m + agl;
      images[i].cam_from_world = world_from_cam.Inverse();
      ++summary.heights_from_image_motion;
    }
  }
  cam_up.clear();
  for (const auto& im : images) cam_up.push_back(CenterInWorld(im.cam_from_world).z());
  summary.median_agl_m = Median(cam_up) - summary.ground_up_m;
  if (!(summary.median_agl_m > 1.0)) {
    throw Error(Str() << "estimated ground (" << summary.ground_source
                      << ") lies above the cameras: median height above ground "
                      << summary.median_agl_m << " m; give --ground-alt");
  }
  summary.seconds = timer.ElapsedSeconds();
  LogInfo(kStage, Str() << summary.images_posed << " images posed ("
                        << summary.images_with_attitude << " with given attitude, "
                        << summary.heights_from_image_motion << " heights from image motion, "
                        << summary.pairs_measured << " frame pairs measured); ground from "
                        << summary.ground_source << ": median flying height "
                        << summary.median_agl_m << " m, in " << summary.seconds << " s");
  return summary;
}

}  // namespace evortho
