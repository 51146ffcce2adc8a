// Stage 5a' of SfM: given attitudes (DJI gimbal XMP, yaw/pitch/roll columns
// of a CSV or geo.txt) against the images, once the layout has placed the
// cameras (sfm/initialization.h).
//
// A drone gimbal measures its tilt against gravity but its heading only as
// well as the compass: several degrees off, sometimes far more (magnetic
// disturbance, declination, nadir frames written with the roll or the yaw
// turned by 90-180 deg). Held, a heading 3 deg off moves the corners of a
// 4000 px image by ~100 px: the first bundle round (24 px) keeps none of
// their tracks and the images fall out of the model. The layout measures
// every image's heading from its verified matches (and, with GNSS, the
// block's absolute heading), so the images decide the heading: a placed
// image keeps the tilt of its given attitude, turned about the vertical
// onto the layout's heading, and its camera centre moves so that its
// principal ray meets the ground where the layout put it. The given heading
// is only compared with the layout's and the difference reported. Without
// GNSS the layout's frame is arbitrary: the block takes the median
// difference (the given headings orient it) and each image is compared
// after that. A given optical axis far from nadir cannot belong to an
// image the nadir layout placed by its matches (a misread pitch, or geo.txt
// angles of 0 meaning "none"): that image keeps the layout's nadir
// rotation, and the attitude is reported as contradicted too.
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"

namespace evortho {

struct GivenAttitudeOptions {
  // Use Image::attitude at all (its tilt; see the file comment).
  bool use = true;
  // A given heading further than this (deg) from the images' is reported
  // as contradicted (after the block's median difference without GNSS).
  double max_heading_difference_deg = 10.0;
  // A given optical axis further than this (deg) from straight down is not
  // used for an image the nadir layout placed (the camera would see the
  // horizon with a 60 deg field of view).
  double max_tilt_from_nadir_deg = 60.0;
  // Keep the given heading instead of the images' (a trusted INS on a
  // rigid mount). Off: the images decide.
  bool keep_given_heading = false;
  bool Check(std::string* error) const;
};

enum class GivenAttitudeOutcome {
  kAgrees,               // heading within max_heading_difference_deg
  kHeadingContradicted,  // heading beyond it: the images' heading is used
  kTiltContradicted,     // optical axis far from nadir: not used at all
};
std::string GivenAttitudeOutcomeName(GivenAttitudeOutcome outcome);

struct GivenAttitudeCheck {
  int image_idx = -1;  // into scene.images
  std::string name;
  GivenAttitudeOutcome outcome = GivenAttitudeOutcome::kAgrees;
  // Given heading minus the images' (deg, (-180, 180]), after the block's
  // median difference when the layout has no absolute heading.
  double heading_difference_deg = 0;
  double tilt_from_nadir_deg = 0;  // of the given optical axis
};

struct GivenAttitudeSummary {
  int num_given = 0;  // placed images with a given attitude
  int num_agree = 0;
  int num_heading_contradicted = 0;
  int num_tilt_contradicted = 0;
  bool absolute_heading = false;  // the layout's heading is absolute (GNSS)
  // Median of given minus layout heading (deg): the systematic part
  // (compass, declination); the block's heading without GNSS.
  double median_heading_difference_deg = 0;
  // |given - images| per image (deg, after the block's median without GNSS).
  double median_abs_difference_deg = 0;
  double max_abs_difference_deg = 0;
  // One entry per image whose given attitude lost to the images.
  std::vector<GivenAttitudeCheck> contradicted;
  // Per scene image: its given attitude was used (tilt, and the heading
  // when keep_given_heading) and agrees with the images.
  std::vector<char> trusted;
  std::string BriefReport() const;
  std::string ToJson() const;
};

// For every image marked in `placed` (cameras set by the layout with a
// nadir rotation, sfm/initialization.h) that has Image::attitude: sets its
// rotation from the given attitude's tilt and the layout's heading (see the
// file comment) and checks the given heading. `absolute_heading`: the
// layout was aligned to GNSS. `ground_up_m`: the layout's ground height.
GivenAttitudeSummary ApplyGivenAttitudes(const GivenAttitudeOptions& options,
                                         const std::vector<char>& placed, bool absolute_heading,
                                         double ground_up_m, Scene* scene);

// Heading (deg clockwise from north) of the image top of a world_from_cam
// rotation: the horizontal direction of (optical axis - image down), which
// is the image top for a nadir view and the optical axis for a horizontal
// one.
double ImageHeadingDeg(const Eigen::Matrix3d& world_from_cam);

}  // namespace evortho
