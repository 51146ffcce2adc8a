#include "sfm/plausibility.h"

#include <gtest/gtest.h>

#include "core/attitude.h"
#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

struct Check {
  testing::StageFixture f = testing::MakeStageFixture({}, 10, 0, 1);
  std::map<int, Camera> priors = f.scene.cameras;
  std::vector<char> registered = std::vector<char>(f.scene.images.size(), 1);
  std::vector<char> trusted = std::vector<char>(f.scene.images.size(), 0);
  double gnss_rms_h_m = 0.1;
  PlausibilityCheck Run(const SfmOptions& o = SfmOptions()) {
    return CheckPlausibility(o,
                             {&f.scene, &priors, &registered, &registered, &trusted, gnss_rms_h_m});
  }
};

TEST(CheckPlausibility, TheTrueModelIsPlausible) {
  Check c;
  const PlausibilityCheck p = c.Run();
  EXPECT_EQ(p.outcome, PlausibilityOutcome::kPlausible);
  EXPECT_TRUE(p.message.empty());
}

TEST(CheckPlausibility, AFocalLengthFarFromItsPriorIsNot) {
  Check c;
  for (auto& [id, cam] : c.f.scene.cameras) cam.fx *= 1.25;  // > 20 %
  const PlausibilityCheck p = c.Run();
  EXPECT_EQ(p.outcome, PlausibilityOutcome::kFocalMoved);
  EXPECT_NE(p.message.find("focal length moved"), std::string::npos);
  for (auto& [id, cam] : c.f.scene.cameras) cam.fx = c.priors.at(id).fx * 1.15;
  EXPECT_EQ(c.Run().outcome, PlausibilityOutcome::kPlausible);
}

TEST(CheckPlausibility, CentresFarFromClaimedGnssAreNot) {
  Check c;
  c.gnss_rms_h_m = 1.5;
  EXPECT_EQ(c.Run().outcome, PlausibilityOutcome::kPlausible);  // no claimed accuracy: not checked
  for (auto& im : c.f.scene.images) im.prior.sigma_m = Eigen::Vector3d(0.02, 0.02, 0.05);
  // Limit 10 x 0.02 + 1 = 1.2 m.
  EXPECT_EQ(c.Run().outcome, PlausibilityOutcome::kGnssMisfit);
  c.gnss_rms_h_m = 1.1;
  EXPECT_EQ(c.Run().outcome, PlausibilityOutcome::kPlausible);
}

TEST(CheckPlausibility, AxesTurnedFromTrustedGivenAttitudesAreNot) {
  Check c;
  // Given attitudes 30 deg off the model's: only trusted ones count.
  for (auto& im : c.f.scene.images) {
    const Eigen::Matrix3d turn =
        Eigen::AngleAxisd(30 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();
    im.attitude =
        AttitudeFromWorldFromCam(turn * im.cam_from_world.rotation.conjugate().toRotationMatrix());
  }
  EXPECT_EQ(c.Run().outcome, PlausibilityOutcome::kPlausible);
  c.trusted.assign(c.trusted.size(), 1);
  const PlausibilityCheck p = c.Run();
  EXPECT_EQ(p.outcome, PlausibilityOutcome::kAttitudeTurned);
  const size_t at = p.message.find("optical axes turned by ");
  ASSERT_NE(at, std::string::npos) << p.message;
  EXPECT_NEAR(std::stod(p.message.substr(at + 23)), 30, 0.01) << p.message;
  SfmOptions loose;
  loose.max_attitude_change_deg = 35;
  EXPECT_EQ(c.Run(loose).outcome, PlausibilityOutcome::kPlausible);
}

}  // namespace
}  // namespace evortho
