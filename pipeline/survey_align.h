// Split-merge surveys, step 2b: align the parts (issue 17 item 3). Each part
// is posed by its own SfM, held to the GNSS; two parts disagree a little
// where they meet. One 2D similarity per part (translation + scale + yaw in
// the plan's UTM, or translation only) is solved by linear least squares
// over the camera centres of the images two parts both posed:
//   S_a(c_a(i)) = S_b(c_b(i))          for every shared image i,
// with every image's GNSS position as a weak gauge (S_k(c_k(i)) = g(i),
// weight gnss_weight relative to a shared image) so the whole stays at the
// GNSS mean instead of one arbitrary part (or one part held fixed). A few Huber-weighted re-solves
// keep one badly posed shared image from bending a part.
//
// S_k maps part k's frame into the common one: the merge (survey_merge.h)
// resamples a part's mosaic through S_k^-1 when it moves a pixel by more than
// kMinResamplePx, so balance and the tiles see the aligned mosaics. Only the
// horizontal is corrected (an orthomosaic's pixels); the vertical residual
// at shared images is reported, not used.
//
// PLAN/part_align.json: model, the transforms, and the residual at shared
// images before and after.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace evortho {

enum class PartAlignModel {
  kNone,         // identity for every part (to compare, or to switch it off)
  kTranslation,  // 2 unknowns per part
  kSimilarity,   // 4: translation, scale and yaw about the part's centroid
};

struct PartAlignOptions {
  PartAlignModel model = PartAlignModel::kSimilarity;
  // Weight of one image's GNSS position against one shared image: the
  // parts already fit the GNSS, so it is a gauge, not a pull.
  double gnss_weight = 0.01;
  // Gauge: -1 = the GNSS mean (every image's GNSS position with
  // gnss_weight); K = part K held fixed (GNSS not read when gnss_weight is 0).
  int fixed_part = -1;
  // Huber threshold for the shared images (m); a residual beyond it counts
  // linearly. <= 0 = no robust re-weighting.
  double huber_m = 0.1;
  bool Check(std::string* error) const;
};

// x_common = ref_m + [a -b; b a] (x_part - ref_m) + t_m (horizontal, m).
struct PartTransform {
  Eigen::Vector2d ref_m = Eigen::Vector2d::Zero();
  double a = 1, b = 0;
  Eigen::Vector2d t_m = Eigen::Vector2d::Zero();
  Eigen::Vector2d Apply(const Eigen::Vector2d& x) const;
  Eigen::Vector2d Inverse(const Eigen::Vector2d& x) const;
  double scale() const;
  double yaw_rad() const;
};

// Below this displacement (px) anywhere in a part, its mosaic is used as it
// is (resampling blurs a little; a hundredth of a pixel is not worth it).
constexpr double kMinResamplePx = 0.02;

struct PartAlignment {
  PartAlignModel model = PartAlignModel::kNone;
  std::vector<PartTransform> transforms;  // per part
  int shared_pairs = 0;                   // (image, part pair) constraints
  int gnss_images = 0;
  // Horizontal distance between the two parts' centres of a shared image (m).
  double before_median_m = 0, before_max_m = 0;
  double after_median_m = 0, after_max_m = 0;
};

// Camera centres (plan UTM, m) per part, by image name: the solver's input.
using PartCentres = std::vector<std::map<std::string, Eigen::Vector2d>>;

// The least-squares solve alone (exposed for tests).
PartAlignment SolvePartAlignment(const PartAlignOptions& options, const PartCentres& centres,
                                 const std::map<std::string, Eigen::Vector2d>& gnss_m);

// Reads every part's poses.csv (SfM-posed images) and the folder's GNSS,
// solves, writes PLAN/part_align.json. Throws evortho::Error naming the part
// that is not built.
PartAlignment AlignParts(const PartAlignOptions& options, const std::string& plan_dir);

// PLAN/part_align.json, or solved (default options) and written when missing.
PartAlignment ReadOrAlignParts(const std::string& plan_dir);

std::string PartAlignModelName(PartAlignModel model);

}  // namespace evortho
