#include "sfm/reconstruction.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "core/attitude.h"
#include "core/error.h"
#include "sfm/model_io.h"
#include "tests/sfm/synthetic.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

SfmOptions FastOptions() {
  SfmOptions o;
  o.features.min_features = 1500;
  return o;
}

// Similarity (scale, R, t) aligning `a` to `b` (Umeyama); returns RMS.
double AlignedRms(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
  Eigen::Matrix3Xd A(3, a.size()), B(3, b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    A.col(i) = a[i];
    B.col(i) = b[i];
  }
  const Eigen::Matrix4d T = Eigen::umeyama(A, B, true);
  double sq = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const Eigen::Vector3d p = (T * a[i].homogeneous()).head<3>();
    sq += (p - b[i]).squaredNorm();
  }
  return std::sqrt(sq / a.size());
}

TEST(Reconstruction, SyntheticSurveyWithPreciseGnss) {
  testing::SyntheticSurvey s;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  for (auto& im : scene.images) im.prior.sigma_m = Eigen::Vector3d::Constant(0.02);
  testing::TempDir work("sfm_recon");
  SfmOptions o = FastOptions();
  o.work_dir = work.path();
  const SfmSummary summary = RunSfm(o, &scene);
  ASSERT_TRUE(summary.success) << summary.message;
  EXPECT_EQ(summary.num_registered, static_cast<int>(truth.size()));
  EXPECT_LT(summary.rmse_px, 0.5);
  EXPECT_GT(summary.num_points, 1000);
  double sq = 0, max_rot = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    EXPECT_EQ(scene.images[i].pose_source, PoseSource::kSfm);
    sq += (CenterInWorld(scene.images[i].cam_from_world) - CenterInWorld(truth[i])).squaredNorm();
    max_rot = std::max(
        max_rot, RotationAngleDeg(scene.images[i].cam_from_world.rotation, truth[i].rotation));
  }
  EXPECT_LT(std::sqrt(sq / truth.size()), 0.03) << "centre RMSE vs truth (m)";
  EXPECT_LT(max_rot, 0.1);
  ASSERT_TRUE(scene.ground_up_m.has_value());
  EXPECT_NEAR(*scene.ground_up_m, 0.0, 0.05);
  EXPECT_NEAR(scene.cameras.at(1).fx, testing::RenderSurvey(s, &truth).cameras.at(1).fx, 2.0);
  // Outputs in the work folder.
  for (const char* f : {"sparse/cameras.txt", "sparse/images.txt", "sparse/points3D.txt",
                        "sparse.ply", "poses.csv", "sfm_summary.json", "features"})
    EXPECT_TRUE(std::filesystem::exists(work.Join(f))) << f;
  // A second run reads the feature cache.
  Scene again = testing::RenderSurvey(s, &truth);
  const SfmSummary s2 = RunSfm(o, &again);
  EXPECT_EQ(s2.features.num_cached, static_cast<int>(truth.size()));
  EXPECT_TRUE(s2.success);
}

TEST(Reconstruction, WithoutGnssUpToSimilarity) {
  testing::SyntheticSurvey s;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  for (auto& im : scene.images) im.prior = GnssPrior();
  const SfmSummary summary = RunSfm(FastOptions(), &scene);
  ASSERT_TRUE(summary.success) << summary.message;
  EXPECT_EQ(summary.num_registered, static_cast<int>(truth.size()));
  EXPECT_LT(summary.rmse_px, 0.5);
  std::vector<Eigen::Vector3d> est, tru;
  for (size_t i = 0; i < truth.size(); ++i) {
    est.push_back(CenterInWorld(scene.images[i].cam_from_world));
    tru.push_back(CenterInWorld(truth[i]));
  }
  EXPECT_LT(AlignedRms(est, tru), 0.1) << "after similarity alignment (m)";
}

TEST(Reconstruction, UnmatchableFrameIsPosedFromItsNeighbourKeepsDirectPoseOrIsDropped) {
  testing::SyntheticSurvey s;
  std::vector<Rigid3d> truth;
  enum Mode { kNeighbour, kDirect, kDrop };
  for (Mode mode : {kNeighbour, kDirect, kDrop}) {
    Scene scene = testing::RenderSurvey(s, &truth);
    // Frame 4 becomes pure noise (e.g. a lens cap, motion blur), with a
    // direct pose turned 20 deg and 3 m off.
    cv::randu(scene.images[4].pixels, 0, 255);
    scene.images[4].pose_source = PoseSource::kDirect;
    const Eigen::Quaterniond q_off =
        truth[4].rotation * Eigen::Quaterniond(Eigen::AngleAxisd(0.35, Eigen::Vector3d::UnitZ()));
    const Rigid3d direct(q_off, -(q_off * (CenterInWorld(truth[4]) + Eigen::Vector3d(0, 0, 3))));
    scene.images[4].cam_from_world = direct;
    ASSERT_TRUE(std::isfinite(scene.images[4].t_s));
    SfmOptions o = FastOptions();
    o.drop_unregistered = mode == kDrop;
    if (mode == kDirect) o.neighbour_pose_max_gap_s = 0;
    const SfmSummary summary = RunSfm(o, &scene);
    ASSERT_TRUE(summary.success) << summary.message;
    EXPECT_EQ(summary.num_registered, static_cast<int>(truth.size()) - 1);
    ASSERT_EQ(summary.unregistered.size(), 1u);
    EXPECT_EQ(summary.unregistered[0], "img_5.png");
    if (mode == kDrop) {
      EXPECT_EQ(scene.images.size(), truth.size() - 1);
      EXPECT_EQ(scene.FindImage(5), nullptr);
    } else if (mode == kDirect) {
      ASSERT_EQ(scene.images.size(), truth.size());
      EXPECT_EQ(scene.images[4].pose_source, PoseSource::kDirect);
      EXPECT_EQ(scene.images[4].cam_from_world.translation, direct.translation);
      EXPECT_EQ(summary.num_neighbour_poses, 0);
    } else {
      // GNSS position (the synthetic GNSS is the truth) and a neighbour's
      // attitude (same strip, same heading): close to the truth.
      ASSERT_EQ(scene.images.size(), truth.size());
      EXPECT_EQ(scene.images[4].pose_source, PoseSource::kNeighbour);
      EXPECT_EQ(summary.num_neighbour_poses, 1);
      EXPECT_LT((CenterInWorld(scene.images[4].cam_from_world) - CenterInWorld(truth[4])).norm(),
                0.1);
      EXPECT_LT(RotationAngleDeg(scene.images[4].cam_from_world.rotation, truth[4].rotation), 2.0);
    }
  }
}

// The last frame of a strip, unmatchable and taken closer in time to the
// first frame of the next strip (flown the other way): it must take the
// attitude of its own strip's neighbour, not one 180 deg off in yaw.
TEST(Reconstruction, UnregisteredFrameAtATurnIsPosedFromItsOwnLeg) {
  testing::SyntheticSurvey s;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  const int last = s.per_strip - 1;  // index 5, t = 6
  cv::randu(scene.images[last].pixels, 0, 255);
  scene.images[last].t_s =
      last + 1.2;  // 1.2 s after its own neighbour, 0.8 s before the next strip
  const SfmSummary summary = RunSfm(FastOptions(), &scene);
  ASSERT_TRUE(summary.success) << summary.message;
  ASSERT_EQ(summary.unregistered.size(), 1u);
  const Image& im = scene.images[last];
  EXPECT_EQ(im.pose_source, PoseSource::kNeighbour);
  EXPECT_LT(RotationAngleDeg(im.cam_from_world.rotation, truth[last].rotation), 6.0);
  EXPECT_LT((CenterInWorld(im.cam_from_world) - CenterInWorld(truth[last])).norm(), 0.1);
}

// A strip that matches no other (here: another texture; on the event
// surveys, the transit legs) is a component of its own whose centres lie on
// a line, so GNSS cannot see its roll about that line. Its given attitudes
// are rolled 8 deg about the line (an IMU roll error): the images and GNSS
// agree with that roll, only the ground's tilt does not. RunSfm must level
// the component about its line and keep it registered.
TEST(Reconstruction, StripComponentRolledAboutItsLineIsLevelled) {
  testing::SyntheticSurvey s;
  s.strips = 3;
  s.foreign_strip = 2;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  const Eigen::Matrix3d roll =
      Eigen::AngleAxisd(8 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();
  std::vector<int> strip;
  for (size_t i = 0; i < truth.size(); ++i) {
    scene.images[i].prior.sigma_m = Eigen::Vector3d::Constant(0.02);
    if (static_cast<int>(i) / s.per_strip != s.foreign_strip) continue;
    strip.push_back(static_cast<int>(i));
    const Eigen::Matrix3d world_from_cam = truth[i].rotation.toRotationMatrix().transpose();
    scene.images[i].attitude = AttitudeFromWorldFromCam(roll * world_from_cam);
  }
  const SfmSummary summary = RunSfm(FastOptions(), &scene);
  ASSERT_TRUE(summary.success) << summary.message;
  EXPECT_EQ(summary.num_registered, static_cast<int>(truth.size()));
  EXPECT_EQ(summary.num_levelled_components, 1);
  for (int i : strip) {
    EXPECT_EQ(scene.images[i].pose_source, PoseSource::kSfm) << i;
    EXPECT_LT(RotationAngleDeg(scene.images[i].cam_from_world.rotation, truth[i].rotation), 1.0)
        << i;
    EXPECT_LT((CenterInWorld(scene.images[i].cam_from_world) - CenterInWorld(truth[i])).norm(), 0.1)
        << i;
  }
  for (size_t i = 0; i < truth.size(); ++i) {
    if (static_cast<int>(i) / s.per_strip == s.foreign_strip) continue;
    EXPECT_LT(RotationAngleDeg(scene.images[i].cam_from_world.rotation, truth[i].rotation), 0.2)
        << i;
  }
}

// An image that looks far away from the others of its camera is set aside
// (weak night blocks fold onto false matches looking 45-95 deg sideways):
// here a true 15 deg oblique against a 10 deg limit, so that the same frame
// can be checked registered when the check is off.
TEST(Reconstruction, ImageLookingAwayFromItsCameraIsSetAside) {
  testing::SyntheticSurvey s;
  s.oblique_image = 2;
  s.oblique_deg = 15;
  std::vector<Rigid3d> truth;
  for (double limit : {10.0, 0.0}) {
    Scene scene = testing::RenderSurvey(s, &truth);
    for (auto& im : scene.images) im.prior.sigma_m = Eigen::Vector3d::Constant(0.02);
    SfmOptions o = FastOptions();
    o.max_axis_deviation_deg = limit;
    const SfmSummary summary = RunSfm(o, &scene);
    ASSERT_TRUE(summary.success) << summary.message;
    const Image& im = scene.images[2];
    if (limit > 0) {
      EXPECT_EQ(summary.num_axis_outliers, 1);
      EXPECT_EQ(summary.num_registered, static_cast<int>(truth.size()) - 1);
      ASSERT_EQ(summary.unregistered.size(), 1u);
      EXPECT_EQ(summary.unregistered[0], im.name);
      // Posed from its neighbour: the GNSS position, a nadir attitude.
      EXPECT_EQ(im.pose_source, PoseSource::kNeighbour);
      EXPECT_LT((CenterInWorld(im.cam_from_world) - CenterInWorld(truth[2])).norm(), 0.1);
      EXPECT_NEAR(RotationAngleDeg(im.cam_from_world.rotation, truth[2].rotation), 15, 4);
    } else {
      EXPECT_EQ(summary.num_axis_outliers, 0);
      EXPECT_EQ(summary.num_registered, static_cast<int>(truth.size()));
      EXPECT_EQ(im.pose_source, PoseSource::kSfm);
      EXPECT_LT(RotationAngleDeg(im.cam_from_world.rotation, truth[2].rotation), 0.2);
    }
  }
}

TEST(Reconstruction, FailureLeavesSceneUntouched) {
  testing::SyntheticSurvey s;
  s.per_strip = 3;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  for (auto& im : scene.images) {
    cv::randu(im.pixels, 0, 255);
    im.pose_source = PoseSource::kDirect;
  }
  const Scene before = scene;
  const SfmSummary summary = RunSfm(FastOptions(), &scene);
  EXPECT_FALSE(summary.success);
  EXPECT_FALSE(summary.message.empty());
  EXPECT_EQ(scene.points.size(), 0u);
  for (size_t i = 0; i < scene.images.size(); ++i) {
    EXPECT_EQ(scene.images[i].pose_source, PoseSource::kDirect);
    EXPECT_EQ(scene.images[i].cam_from_world.translation,
              before.images[i].cam_from_world.translation);
  }
}

TEST(Reconstruction, GnssContradictingTheImagesIsImplausible) {
  // The receiver claims 2 cm, but half of the positions are 6 m off: no
  // block fits both, so the model is refused (the caller falls back to
  // direct georeferencing) instead of being reported as a success.
  testing::SyntheticSurvey s;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  for (size_t i = 0; i < scene.images.size(); ++i) {
    auto& im = scene.images[i];
    im.prior.sigma_m = Eigen::Vector3d::Constant(0.02);
    if (i % 2) im.prior.position_in_world.x() += 6.0;
    im.pose_source = PoseSource::kDirect;
  }
  const Scene before = scene;
  const SfmSummary summary = RunSfm(FastOptions(), &scene);
  EXPECT_FALSE(summary.success);
  EXPECT_NE(summary.message.find("implausible"), std::string::npos) << summary.message;
  for (size_t i = 0; i < scene.images.size(); ++i) {
    EXPECT_EQ(scene.images[i].pose_source, PoseSource::kDirect);
    EXPECT_EQ(scene.images[i].cam_from_world.translation,
              before.images[i].cam_from_world.translation);
  }
  // The same scene with honest consumer-grade sigmas is accepted.
  Scene honest = before;
  for (auto& im : honest.images) im.prior.sigma_m = Eigen::Vector3d::Constant(3.0);
  EXPECT_TRUE(RunSfm(FastOptions(), &honest).success);
}

TEST(Reconstruction, FocalFarFromItsPriorIsImplausible) {
  // A start focal 10 % off is pulled back by the images, beyond a tiny limit.
  testing::SyntheticSurvey s;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  for (auto& im : scene.images) im.prior.sigma_m = Eigen::Vector3d::Constant(0.02);
  SfmOptions o = FastOptions();
  o.max_focal_change = 1e-6;
  o.bundle.focal_prior_sigma_rel = 0.5;
  scene.cameras.at(1).fx *= 1.1;
  scene.cameras.at(1).fy *= 1.1;
  const SfmSummary summary = RunSfm(o, &scene);
  EXPECT_FALSE(summary.success);
  EXPECT_NE(summary.message.find("focal length moved"), std::string::npos) << summary.message;
}

TEST(Reconstruction, OpticalAxesTurnedFarFromTheInitialAttitudesIsImplausible) {
  // Given attitudes: the true ones tilted 1 deg about the camera x axis.
  // SfM turns the axes back by about 1 deg: accepted under the default
  // limit, refused under a 0.5 deg one.
  testing::SyntheticSurvey s;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  const Eigen::Matrix3d tilt =
      Eigen::AngleAxisd(1.0 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();
  for (size_t i = 0; i < scene.images.size(); ++i) {
    auto& im = scene.images[i];
    im.prior.sigma_m = Eigen::Vector3d::Constant(0.02);
    const Eigen::Matrix3d world_from_cam = truth[i].rotation.conjugate().toRotationMatrix();
    im.attitude = AttitudeFromWorldFromCam(world_from_cam * tilt);
  }
  Scene strict = scene;
  const SfmSummary ok = RunSfm(FastOptions(), &scene);
  ASSERT_TRUE(ok.success) << ok.message;
  SfmOptions o = FastOptions();
  o.max_attitude_change_deg = 0.5;
  const SfmSummary refused = RunSfm(o, &strict);
  EXPECT_FALSE(refused.success);
  EXPECT_NE(refused.message.find("optical axes turned"), std::string::npos) << refused.message;
}

TEST(Reconstruction, InvalidInputThrows) {
  Scene scene;
  Image im;
  im.name = "a.png";
  im.camera_id = 42;
  scene.images.push_back(im);
  EXPECT_THROW(RunSfm(SfmOptions(), &scene), Error);
  SfmOptions bad;
  bad.round_thresholds_px.clear();
  std::string err;
  EXPECT_FALSE(bad.Check(&err));
  EXPECT_THROW(RunSfm(bad, &scene), Error);
  SfmOptions bad_axis;
  bad_axis.max_axis_deviation_deg = -1;
  EXPECT_FALSE(bad_axis.Check(&err));
  EXPECT_NE(err.find("max_axis_deviation_deg"), std::string::npos) << err;
}

}  // namespace
}  // namespace evortho
