// EvaluatePoses against exactly known perturbations: a similarity applied to
// the true block (must vanish after alignment, not before), a block at the
// wrong scale and height (absolute figures and layout scale), per-image
// centre offsets and rotations of known size, and the error cases.
#include "eval/pose_evaluation.h"

#include <cmath>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "core/error.h"

namespace evortho {
namespace {

Scene MakeBlock(int n) {
  Scene s;
  for (int i = 0; i < n; ++i) {
    Image im;
    im.image_id = i;
    im.name = "f" + std::to_string(i) + ".png";
    // A 4 x n/4 grid at 40 m, yawed per image, nadir-looking.
    const Eigen::Vector3d centre(10.0 * (i % 4), 12.0 * (i / 4), 40.0 + 0.3 * i);
    const Eigen::Quaterniond world_from_cam = Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitZ()) *
                                              Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX());
    im.cam_from_world.rotation = world_from_cam.conjugate();
    im.cam_from_world.translation = -(im.cam_from_world.rotation * centre);
    im.pose_source = PoseSource::kGiven;
    s.images.push_back(im);
  }
  return s;
}

void SetPose(Image* im, const Eigen::Quaterniond& world_from_cam, const Eigen::Vector3d& centre) {
  im->cam_from_world.rotation = world_from_cam.conjugate();
  im->cam_from_world.translation = -(im->cam_from_world.rotation * centre);
}

TEST(PoseEvaluation, SimilarityVanishesOnlyAfterAlignment) {
  const Scene truth = MakeBlock(12);
  Scene est = truth;
  const double scale = 1.07;
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.2, Eigen::Vector3d(0.1, 0.2, 1).normalized()));
  const Eigen::Vector3d t(15, -7, 3);
  for (Image& im : est.images) {
    const Rigid3d wfc = im.cam_from_world.Inverse();
    SetPose(&im, q * wfc.rotation, scale * (q * wfc.translation) + t);
  }
  PoseEvalOptions options;
  const PoseEvalSummary absolute = EvaluatePoses(options, est, truth);
  EXPECT_EQ(absolute.num_compared, 12);
  EXPECT_FALSE(absolute.aligned);
  EXPECT_GT(absolute.absolute.centre_rmse_m, 10.0);
  EXPECT_NEAR(absolute.absolute.rotation_median_deg, 0.2 * 180 / M_PI, 1e-6);
  EXPECT_NEAR(absolute.layout_scale, scale, 1e-9);

  options.align_similarity = true;
  const PoseEvalSummary aligned = EvaluatePoses(options, est, truth);
  ASSERT_TRUE(aligned.aligned);
  EXPECT_NEAR(aligned.alignment_scale, 1 / scale, 1e-9);
  EXPECT_LT(aligned.after_similarity.centre_rmse_m, 1e-9);
  EXPECT_LT(aligned.after_similarity.rotation_max_deg, 1e-6);
  // The absolute block is the same with or without the alignment.
  EXPECT_DOUBLE_EQ(aligned.absolute.centre_rmse_m, absolute.absolute.centre_rmse_m);
}

TEST(PoseEvaluation, KnownPerImageErrors) {
  const Scene truth = MakeBlock(8);
  Scene est = truth;
  // Image 3: 3 cm east and 4 cm up; image 5: rotated by 0.5 deg about x.
  {
    const Rigid3d wfc = est.images[3].cam_from_world.Inverse();
    SetPose(&est.images[3], wfc.rotation, wfc.translation + Eigen::Vector3d(0.03, 0, 0.04));
  }
  {
    const Rigid3d wfc = est.images[5].cam_from_world.Inverse();
    SetPose(&est.images[5],
            wfc.rotation * Eigen::AngleAxisd(0.5 * M_PI / 180, Eigen::Vector3d::UnitX()),
            wfc.translation);
  }
  est.images[7].pose_source = PoseSource::kNone;  // not registered: missing
  const PoseEvalSummary r = EvaluatePoses(PoseEvalOptions(), est, truth);
  const PoseErrorStats& s = r.absolute;
  EXPECT_EQ(r.num_compared, 7);
  ASSERT_EQ(r.missing.size(), 1u);
  EXPECT_EQ(r.missing[0], "f7.png");
  EXPECT_NEAR(s.per_image[3].centre_m, 0.05, 1e-9);
  EXPECT_NEAR(s.per_image[3].horizontal_m, 0.03, 1e-9);
  EXPECT_NEAR(s.per_image[3].vertical_m, 0.04, 1e-9);
  EXPECT_NEAR(s.per_image[5].rotation_deg, 0.5, 1e-6);
  EXPECT_NEAR(s.centre_rmse_m, std::sqrt(0.05 * 0.05 / 7), 1e-9);
  EXPECT_NEAR(s.rotation_max_deg, 0.5, 1e-6);
  EXPECT_NEAR(s.rotation_median_deg, 0.0, 1e-6);
  EXPECT_NEAR(s.height_bias_m, 0.04 / 7, 1e-12);
  EXPECT_NEAR(s.vertical_max_m, 0.04, 1e-12);
  EXPECT_NEAR(s.horizontal_max_m, 0.03, 1e-12);
}

// The issue-15 case: a sound block at the wrong scale (0.885) and 2 m too
// high. The absolute figures and the layout scale show it; the similarity
// block removes it, and says that it is after a fit.
TEST(PoseEvaluation, ScaleAndHeightErrorsAreAbsoluteNotAfterFit) {
  const Scene truth = MakeBlock(16);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Image& im : truth.images) centroid += im.cam_from_world.Inverse().translation;
  centroid /= double(truth.images.size());
  const double scale = 0.885;
  const Eigen::Vector3d up(0, 0, 2.0);
  Scene est = truth;
  double expected_sq = 0, expected_h_sq = 0;
  for (Image& im : est.images) {
    const Rigid3d wfc = im.cam_from_world.Inverse();
    const Eigen::Vector3d c = centroid + scale * (wfc.translation - centroid) + up;
    SetPose(&im, wfc.rotation, c);
    expected_sq += (c - wfc.translation).squaredNorm();
    expected_h_sq += (c - wfc.translation).head<2>().squaredNorm();
  }
  const double n = double(truth.images.size());
  PoseEvalOptions options;
  options.align_similarity = true;
  const PoseEvalSummary s = EvaluatePoses(options, est, truth);
  // Absolute: no fit.
  EXPECT_NEAR(s.layout_scale, 0.885, 1e-9);
  EXPECT_NEAR(s.layout_scale_ppm, -115000, 1e-3);
  EXPECT_NEAR(s.absolute.centre_rmse_m, std::sqrt(expected_sq / n), 1e-9);
  EXPECT_NEAR(s.absolute.horizontal_rmse_m, std::sqrt(expected_h_sq / n), 1e-9);
  EXPECT_GT(s.absolute.horizontal_rmse_m, 1.0);  // 11.5 % of a 30 x 36 m block
  // Heights: 2 m up plus the scaled height spread about the centroid (mean 0).
  EXPECT_NEAR(s.absolute.height_bias_m, 2.0, 1e-9);
  EXPECT_GT(s.absolute.vertical_median_m, 1.9);
  EXPECT_LT(s.absolute.rotation_max_deg, 1e-6);
  // After the similarity: nothing left.
  ASSERT_TRUE(s.aligned);
  EXPECT_NEAR(s.alignment_scale, 1 / 0.885, 1e-9);
  EXPECT_LT(s.after_similarity.centre_max_m, 1e-9);
  EXPECT_NEAR(s.after_similarity.height_bias_m, 0.0, 1e-9);
  const std::string report = s.BriefReport();
  EXPECT_EQ(report.rfind("absolute (no fit): 16/16 images compared: centre RMSE", 0), 0u) << report;
  EXPECT_NE(report.find("layout scale (similarity truth -> estimate, not applied): 0.885"),
            std::string::npos)
      << report;
  EXPECT_NE(report.find("\nafter a similarity fit"), std::string::npos) << report;
  // Without --similarity there is no after-fit block.
  const PoseEvalSummary plain = EvaluatePoses(PoseEvalOptions(), est, truth);
  EXPECT_EQ(plain.BriefReport().find("after a similarity"), std::string::npos);
  EXPECT_NEAR(plain.layout_scale, 0.885, 1e-9);
}

// The whole block 3 m too high over a ground mapped 3 m too high (a GNSS
// vertical bias a range finder cannot see): the heights above ground agree,
// the height and the ground are off by the same 3 m. Then the cameras 2 %
// too high above a correct ground: ratio 1.02.
TEST(PoseEvaluation, HeightAboveGroundSeparatesDatumFromScale) {
  const Scene truth = MakeBlock(12);
  Scene est = truth;
  for (Image& im : est.images) {
    const Rigid3d wfc = im.cam_from_world.Inverse();
    SetPose(&im, wfc.rotation, wfc.translation + Eigen::Vector3d(0, 0, 3));
  }
  PoseEvalOptions o;
  EXPECT_FALSE(EvaluatePoses(o, est, truth).above_ground.measured);
  o.true_ground_up_m = 5;
  std::string why;
  EXPECT_FALSE(o.Check(&why));  // one ground height alone
  o.estimated_ground_up_m = 8;
  const PoseEvalSummary datum = EvaluatePoses(o, est, truth);
  ASSERT_TRUE(datum.above_ground.measured);
  EXPECT_NEAR(datum.absolute.height_bias_m, 3.0, 1e-9);
  EXPECT_NEAR(datum.above_ground.bias_m, 0.0, 1e-9);
  EXPECT_NEAR(datum.above_ground.rmse_m, 0.0, 1e-9);
  EXPECT_NEAR(datum.above_ground.scale, 1.0, 1e-12);
  EXPECT_NEAR(datum.above_ground.ground_error_m, 3.0, 1e-12);
  EXPECT_NE(datum.BriefReport().find("height above ground"), std::string::npos);

  Scene high = truth;
  for (Image& im : high.images) {
    const Rigid3d wfc = im.cam_from_world.Inverse();
    const double agl = wfc.translation.z() - 5;
    SetPose(&im, wfc.rotation, wfc.translation + Eigen::Vector3d(0, 0, 0.02 * agl));
  }
  o.estimated_ground_up_m = 5;
  const PoseEvalSummary scaled = EvaluatePoses(o, high, truth);
  EXPECT_NEAR(scaled.above_ground.scale, 1.02, 1e-9);
  EXPECT_NEAR(scaled.above_ground.ground_error_m, 0.0, 1e-12);
  EXPECT_GT(scaled.above_ground.bias_m, 0.02 * 35);
  EXPECT_GE(scaled.above_ground.max_m, scaled.above_ground.rmse_m);
}

TEST(PoseEvaluation, MismatchedScenesAreErrors) {
  const Scene truth = MakeBlock(5);
  Scene other = truth;
  other.images[2].name = "x.png";
  EXPECT_THROW(EvaluatePoses(PoseEvalOptions(), other, truth), Error);
  Scene fewer = truth;
  fewer.images.pop_back();
  EXPECT_THROW(EvaluatePoses(PoseEvalOptions(), fewer, truth), Error);
  Scene none = truth;
  for (Image& im : none.images) im.pose_source = PoseSource::kNone;
  EXPECT_THROW(EvaluatePoses(PoseEvalOptions(), none, truth), Error);
}

}  // namespace
}  // namespace evortho
