#include "sfm/given_attitudes.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/attitude.h"
#include "sfm/initialization.h"
#include "sfm/reconstruction.h"
#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

Eigen::Matrix3d WorldFromCam(const Rigid3d& cam_from_world) {
  return cam_from_world.rotation.conjugate().toRotationMatrix();
}

// The true attitude of a synthetic camera with its yaw turned.
Attitude TrueAttitudeTurned(const Rigid3d& truth, double yaw_error_deg) {
  Attitude a = AttitudeFromWorldFromCam(WorldFromCam(truth));
  a.yaw_deg += yaw_error_deg;
  return a;
}

// Six cameras placed by a "layout": nadir at the true heading, centre above
// the principal ground point. Given attitudes: tilted 5 deg, some headings
// far off.
TEST(GivenAttitudes, ImagesDecideTheHeadingGivenTiltKept) {
  Scene scene;
  const double ground = 10, h = 40;
  const std::vector<double> true_heading = {0, 30, 90, 170, -100, -45};
  const std::vector<double> yaw_error = {0, 2, 90, 180, -120, -3};
  std::vector<char> placed;
  for (size_t i = 0; i < true_heading.size(); ++i) {
    Image im;
    im.name = "img" + std::to_string(i);
    const Eigen::Vector3d c(10.0 * i, 0, ground + h);
    const Eigen::Quaterniond q(NadirWorldFromCam(true_heading[i]).transpose());
    im.cam_from_world = Rigid3d(q, -(q * c));
    im.attitude = Attitude{true_heading[i] + yaw_error[i], -85, 0};
    scene.images.push_back(im);
    placed.push_back(1);
  }
  Image unplaced;
  unplaced.name = "unplaced";
  unplaced.attitude = Attitude{0, -90, 0};
  scene.images.push_back(unplaced);
  placed.push_back(0);
  const Scene before = scene;
  const GivenAttitudeSummary s =
      ApplyGivenAttitudes(GivenAttitudeOptions(), placed, true, ground, &scene);
  EXPECT_EQ(s.num_given, 6);
  EXPECT_EQ(s.num_agree, 3);
  EXPECT_EQ(s.num_heading_contradicted, 3);
  ASSERT_EQ(s.contradicted.size(), 3u);
  EXPECT_EQ(s.contradicted[0].name, "img2");
  EXPECT_NEAR(s.contradicted[0].heading_difference_deg, 90, 1e-6);
  EXPECT_NEAR(std::abs(s.contradicted[1].heading_difference_deg), 180, 1e-6);
  EXPECT_NEAR(s.contradicted[2].heading_difference_deg, -120, 1e-6);
  EXPECT_NEAR(s.max_abs_difference_deg, 180, 1e-6);
  for (size_t i = 0; i < true_heading.size(); ++i) {
    const Eigen::Matrix3d r = WorldFromCam(scene.images[i].cam_from_world);
    // The true camera: the given tilt at the true heading.
    const Eigen::Matrix3d expected = WorldFromCamRotation(Attitude{true_heading[i], -85, 0});
    EXPECT_LT((r - expected).norm(), 1e-9) << i;
    EXPECT_EQ(s.trusted[i], std::abs(yaw_error[i]) <= 10) << i;
    // The principal ray still meets the ground where the layout put it.
    const Eigen::Vector3d c = CenterInWorld(scene.images[i].cam_from_world);
    const Eigen::Vector3d g = c + r.col(2) * ((c.z() - ground) / -r.col(2).z());
    EXPECT_LT((g - Eigen::Vector3d(10.0 * i, 0, ground)).norm(), 1e-9) << i;
    EXPECT_NEAR(c.z(), ground + h, 1e-9);
  }
  EXPECT_EQ(scene.images.back().cam_from_world.translation,
            before.images.back().cam_from_world.translation);
  EXPECT_FALSE(s.trusted.back());
}

// Without GNSS the layout's heading is arbitrary: the block takes the given
// headings' median difference; one image off by 60 deg stays contradicted.
TEST(GivenAttitudes, WithoutGnssTheGivenHeadingsOrientTheBlock) {
  Scene scene;
  std::vector<char> placed;
  const double gauge = 37;  // layout frame turned against north
  for (int i = 0; i < 5; ++i) {
    Image im;
    im.name = "img" + std::to_string(i);
    const double heading = 20.0 * i;
    const Eigen::Quaterniond q(NadirWorldFromCam(heading - gauge).transpose());
    im.cam_from_world = Rigid3d(q, -(q * Eigen::Vector3d(i, 0, 1)));
    im.attitude = Attitude{heading + (i == 3 ? 60.0 : 0.0), -90, 0};
    scene.images.push_back(im);
    placed.push_back(1);
  }
  const GivenAttitudeSummary s =
      ApplyGivenAttitudes(GivenAttitudeOptions(), placed, false, 0, &scene);
  EXPECT_NEAR(s.median_heading_difference_deg, gauge, 1e-6);
  ASSERT_EQ(s.num_heading_contradicted, 1);
  EXPECT_EQ(s.contradicted[0].name, "img3");
  EXPECT_NEAR(s.contradicted[0].heading_difference_deg, 60, 1e-6);
  for (int i = 0; i < 5; ++i)
    EXPECT_NEAR(std::remainder(
                    ImageHeadingDeg(WorldFromCam(scene.images[i].cam_from_world)) - 20.0 * i, 360),
                0, 1e-6)
        << i;
}

// A given camera looking at the horizon (a misread pitch, or ODM geo.txt
// angles 0 0 0 for "none") cannot be an image the nadir layout placed.
TEST(GivenAttitudes, AxisFarFromNadirIsNotUsed) {
  Scene scene;
  Image im;
  im.name = "a";
  const Eigen::Quaterniond q(NadirWorldFromCam(45).transpose());
  im.cam_from_world = Rigid3d(q, -(q * Eigen::Vector3d(0, 0, 40)));
  im.attitude = Attitude{0, 0, 0};
  scene.images.push_back(im);
  const Rigid3d before = im.cam_from_world;
  const GivenAttitudeSummary s = ApplyGivenAttitudes(GivenAttitudeOptions(), {1}, true, 0, &scene);
  EXPECT_EQ(s.num_tilt_contradicted, 1);
  ASSERT_EQ(s.contradicted.size(), 1u);
  EXPECT_EQ(s.contradicted[0].outcome, GivenAttitudeOutcome::kTiltContradicted);
  EXPECT_NEAR(s.contradicted[0].tilt_from_nadir_deg, 90, 1e-9);
  EXPECT_EQ(scene.images[0].cam_from_world.translation, before.translation);
  EXPECT_FALSE(s.trusted[0]);
}

TEST(GivenAttitudes, OptionsAreChecked) {
  GivenAttitudeOptions o;
  std::string err;
  EXPECT_TRUE(o.Check(&err));
  o.max_heading_difference_deg = 0;
  EXPECT_FALSE(o.Check(&err));
  EXPECT_NE(err.find("max_heading_difference_deg"), std::string::npos);
  SfmOptions so;
  so.given_attitudes.max_tilt_from_nadir_deg = -1;
  EXPECT_FALSE(so.Check(&err));
}

// The whole pipeline on the synthetic survey with gimbal attitudes whose
// yaw is wrong by 45-180 deg for four of twelve images (and 3 deg for the
// rest, a compass offset): every image registers at its true rotation, and
// the four are reported with how far off they were, and no image needs the
// left-over pass. Trusting the given heading (the behaviour before) drops
// images out of the first model: the left-over pass (PnP) has to bring
// them back.
TEST(GivenAttitudes, WrongXmpYawLosesAndEveryImageRegisters) {
  testing::SyntheticSurvey survey;
  std::vector<Rigid3d> truth;
  const Scene rendered = testing::RenderSurvey(survey, &truth);
  const std::map<int, double> wrong = {{1, 90}, {4, 180}, {7, -120}, {10, 45}};
  Scene scene = rendered;
  for (size_t i = 0; i < truth.size(); ++i) {
    const auto it = wrong.find(static_cast<int>(i));
    scene.images[i].attitude =
        TrueAttitudeTurned(truth[i], it == wrong.end() ? 3.0 : it->second + 3.0);
  }
  SfmOptions o;
  o.features.min_features = 1500;
  Scene trusted = scene;
  const SfmSummary s = RunSfm(o, &scene);
  ASSERT_TRUE(s.success) << s.message;
  EXPECT_EQ(s.num_registered, static_cast<int>(truth.size()));
  EXPECT_LT(s.rmse_px, 0.5);
  for (size_t i = 0; i < truth.size(); ++i) {
    EXPECT_EQ(scene.images[i].pose_source, PoseSource::kSfm) << i;
    EXPECT_LT(RotationAngleDeg(scene.images[i].cam_from_world.rotation, truth[i].rotation), 0.2)
        << i;
  }
  EXPECT_EQ(s.leftovers.num_leftovers, 0);
  const GivenAttitudeSummary& g = s.given_attitudes;
  EXPECT_EQ(g.num_given, static_cast<int>(truth.size()));
  EXPECT_EQ(g.num_heading_contradicted, static_cast<int>(wrong.size()));
  EXPECT_NEAR(g.median_heading_difference_deg, 3, 1.5);
  ASSERT_EQ(g.contradicted.size(), wrong.size());
  for (const auto& c : g.contradicted) {
    ASSERT_TRUE(wrong.count(c.image_idx)) << c.name;
    const double expected = wrong.at(c.image_idx) + 3;
    EXPECT_NEAR(std::remainder(c.heading_difference_deg - expected, 360), 0, 1.5) << c.name;
  }

  SfmOptions old = o;
  old.given_attitudes.keep_given_heading = true;
  old.rotation_averaging.hold_given_attitudes = true;
  const SfmSummary t = RunSfm(old, &trusted);
  EXPECT_TRUE(!t.success || t.leftovers.num_leftovers > 0)
      << "trusting the wrong headings registered " << t.num_registered << " in the first model";
}

}  // namespace
}  // namespace evortho
