#include "sfm/register_leftovers.h"

#include <random>

#include <gtest/gtest.h>

#include "sfm/reconstruction.h"
#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

Rigid3d Turned(const Rigid3d& truth, double yaw_deg, const Eigen::Vector3d& offset_m) {
  // Heading error: a turn about the world vertical through the centre.
  const Eigen::Quaterniond yaw(Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitZ()));
  const Eigen::Quaterniond q = truth.rotation * yaw.conjugate();
  const Eigen::Vector3d c = CenterInWorld(truth) + offset_m;
  return Rigid3d(q, -(q * c));
}

TEST(SolvePnpRansac, RecoversAPoseFromCorrespondencesWithOutliers) {
  testing::SyntheticSurvey s;
  std::vector<Rigid3d> truth;
  const Scene scene = testing::RenderSurvey(s, &truth);
  const Camera& cam = scene.cameras.at(1);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-20, 20), z(0, 5), px(0, 480), noise(-0.3, 0.3);
  std::vector<Eigen::Vector3d> xs;
  std::vector<Eigen::Vector2d> pixels;
  while (xs.size() < 200) {
    const Eigen::Vector3d X(u(rng) + CenterInWorld(truth[3]).x(),
                            u(rng) + CenterInWorld(truth[3]).y(), z(rng));
    const Eigen::Vector3d pc = truth[3] * X;
    const Eigen::Vector2d p = cam.ImgFromCam(pc);
    if (p.x() < 0 || p.y() < 0 || p.x() > 479 || p.y() > 359) continue;
    xs.push_back(X);
    // 40 % outliers: random pixels.
    pixels.push_back(xs.size() % 5 < 2
                         ? Eigen::Vector2d(px(rng), px(rng) * 0.75)
                         : Eigen::Vector2d(p + Eigen::Vector2d(noise(rng), noise(rng))));
  }
  const LeftoverOptions o;
  const PnpResult r = SolvePnpRansac(o, cam, xs, pixels, 42);
  ASSERT_TRUE(r.success);
  EXPECT_GE(r.num_inliers, 115);
  EXPECT_LT((CenterInWorld(r.cam_from_world) - CenterInWorld(truth[3])).norm(), 0.1);
  EXPECT_LT(RotationAngleDeg(r.cam_from_world.rotation, truth[3].rotation), 0.2);
  // Same seed, same pose.
  const PnpResult again = SolvePnpRansac(o, cam, xs, pixels, 42);
  EXPECT_EQ(again.num_inliers, r.num_inliers);
  EXPECT_EQ(again.cam_from_world.translation, r.cam_from_world.translation);
  // Pure noise gives no pose.
  std::vector<Eigen::Vector2d> junk;
  for (size_t k = 0; k < xs.size(); ++k) junk.emplace_back(px(rng), px(rng) * 0.75);
  EXPECT_FALSE(SolvePnpRansac(o, cam, xs, junk, 42).success);
}

// One image is degraded (sensor noise, a blurred exposure): over the whole
// image its true matches do not pass the ratio test among the junk, and its
// direct heading is 40 deg off (weak image motion), so the bands of stage
// 3b miss. None of its pairs verifies and the first model leaves it out.
// Its pose guess from its neighbour in time (GNSS position, the neighbour's
// rotation) predicts where the model's points lie in it, PnP poses it and
// the last rounds adjust it: it is registered near its true pose. Without
// stage 6e it stays out, explained.
TEST(RegisterLeftovers, LateImageWhosePairsWereLostIsRegisteredByPnp) {
  testing::SyntheticSurvey s;
  s.tilt_deg = 0.5;
  std::vector<Rigid3d> truth;
  Scene base = testing::RenderSurvey(s, &truth);
  const int late = 3;
  testing::DegradeImage(1.5, 40, 5, &base.images[late].pixels);
  for (int passes : {2, 0}) {
    Scene scene = base;
    scene.ground_up_m = 0.0;
    std::mt19937 rng(11);
    std::normal_distribution<double> pos(0, 0.15);
    for (size_t i = 0; i < scene.images.size(); ++i) {
      auto& im = scene.images[i];
      im.prior.sigma_m = Eigen::Vector3d::Constant(0.05);
      im.pose_source = PoseSource::kDirect;
      im.cam_from_world = Turned(truth[i], static_cast<int>(i) == late ? 40.0 : 0.3 * (i % 3) - 0.3,
                                 Eigen::Vector3d(pos(rng), pos(rng), pos(rng)));
    }
    SfmOptions o;
    o.guided.prior_position_sigma_m = 0.3;
    o.guided.prior_attitude_sigma_deg = 1.0;
    o.leftovers.max_passes = passes;
    o.neighbour_pose_max_gap_s = 0;  // the fallback would hide a failure
    const SfmSummary summary = RunSfm(o, &scene);
    ASSERT_TRUE(summary.success) << summary.message;
    EXPECT_EQ(summary.init.num_initialized, static_cast<int>(truth.size()) - 1)
        << "the layout placed the late image";
    const Image& im = scene.images[late];
    if (passes > 0) {
      EXPECT_EQ(summary.num_registered, static_cast<int>(truth.size()));
      EXPECT_EQ(summary.leftovers.num_registered_by_pnp, 1);
      EXPECT_EQ(im.pose_source, PoseSource::kSfm);
      // A weak image (~40 observations): decimetres and tenths of a degree.
      EXPECT_LT((CenterInWorld(im.cam_from_world) - CenterInWorld(truth[late])).norm(), 0.3);
      EXPECT_LT(RotationAngleDeg(im.cam_from_world.rotation, truth[late].rotation), 0.5);
      EXPECT_TRUE(summary.unregistered_images.empty());
    } else {
      EXPECT_EQ(summary.num_registered, static_cast<int>(truth.size()) - 1);
      ASSERT_EQ(summary.unregistered_images.size(), 1u);
      const UnregisteredImage& u = summary.unregistered_images[0];
      EXPECT_EQ(u.name, im.name);
      EXPECT_EQ(u.reason, UnregisteredReason::kNoVerifiedPair) << u.detail;
      EXPECT_GT(u.overlap_with_registered, 0.5);
      EXPECT_FALSE(u.pairs.empty());
    }
  }
}

}  // namespace
}  // namespace evortho
