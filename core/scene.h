// The scene container passed between stages: cameras, images with poses and
// GNSS priors, and (after SfM) tracks and 3D points. World frame = the local
// ENU frame of `site` (metres).
#pragma once

#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/attitude.h"
#include "core/camera.h"
#include "core/geodesy.h"
#include "core/rigid3.h"

namespace evortho {

struct GnssPrior {
  bool valid = false;
  Geodetic geodetic;                                            // as read
  Eigen::Vector3d position_in_world = Eigen::Vector3d::Zero();  // ENU, m
  // Standard deviations east, north, up (m); NaN = unknown (use default).
  Eigen::Vector3d sigma_m = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  // Height above the take-off point when known (DJI RelativeAltitude).
  std::optional<double> relative_altitude_m;
};

// Why an image has the pose it has.
enum class PoseSource {
  kNone,       // no pose yet
  kDirect,     // direct georeferencing from GNSS + attitude/heading
  kSfm,        // registered by bundle adjustment
  kNeighbour,  // not registered: own GNSS position, offset and attitude of
               // the nearest registered image in time
  kGiven,      // from --poses
};

struct Image {
  int image_id = 0;
  int camera_id = 0;
  std::string name;                                       // file name within the frames folder
  std::string path;                                       // full path to read the pixels from
  double t_s = std::numeric_limits<double>::quiet_NaN();  // GNSS clock

  GnssPrior prior;
  std::optional<Attitude> attitude;  // given by CSV / XMP
  // Range finder reading at the image time: distance from the camera to the
  // ground along its optical axis (m) and its sigma (m); NaN = none
  // (frames.csv range, range_sigma; written by prepare).
  double range_m = std::numeric_limits<double>::quiet_NaN();
  double range_sigma_m = std::numeric_limits<double>::quiet_NaN();
  bool HasRange() const { return std::isfinite(range_m) && range_m > 0; }

  Rigid3d cam_from_world;
  PoseSource pose_source = PoseSource::kNone;
  bool HasPose() const { return pose_source != PoseSource::kNone; }

  // Optional in-memory pixels (library use); empty = read from `path`.
  cv::Mat pixels;
};

struct TrackElement {
  int image_id = 0;
  int point2D_idx = 0;  // index into that image's keypoints
};

struct Point3D {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();  // world (ENU), m
  Eigen::Matrix<uint8_t, 3, 1> color = Eigen::Matrix<uint8_t, 3, 1>::Zero();
  double error_px = 0;  // mean reprojection error
  std::vector<TrackElement> track;
};

// A ground control point or checkpoint (ODM gcp_list.txt), in the world
// frame, with the images that see it.
struct ControlPoint {
  std::string name;
  Eigen::Vector3d position_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma_m = Eigen::Vector3d(0.02, 0.02, 0.03);  // east, north, up
  bool checkpoint = false;  // held out of the adjustment, only evaluated
  struct Observation {
    int image_idx = 0;                                // into Scene::images
    Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // distorted, pixel centres at integers
  };
  std::vector<Observation> observations;
};

struct Scene {
  SiteFrame site;
  std::map<int, Camera> cameras;
  // Cameras whose intrinsics come from a calibration (Kalibr camchain)
  // rather than EXIF guesses: SfM keeps them fixed by default, because
  // self-calibrating a flat nadir block bends it (doming).
  std::set<int> calibrated_camera_ids;
  std::vector<Image> images;
  std::vector<Point3D> points;
  // Ground height in the world frame (m), when estimated.
  std::optional<double> ground_up_m;
  // Ground control points (in the adjustment) and checkpoints (held out).
  std::vector<ControlPoint> control_points;

  Image* FindImage(int image_id);
  const Image* FindImage(int image_id) const;
  int NumPosed() const;
};

}  // namespace evortho
