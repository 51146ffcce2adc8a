#include "sfm/rotation_averaging.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <random>

#include "core/error.h"
#include "sfm/initialization.h"
#include "sfm/pair_selection.h"
#include "sfm/reconstruction.h"
#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

// The world rotation G (cam_from_world_estimated ~ cam_from_world_true * G)
// that best explains `estimated`: relative rotations fix rotations only up
// to it (the gauge). Chordal mean of the per-image G_i.
Eigen::Quaterniond GaugeRotation(const std::vector<Eigen::Quaterniond>& estimated,
                                 const std::vector<Eigen::Quaterniond>& truth) {
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < truth.size(); ++i)
    sum += (truth[i].conjugate() * estimated[i]).toRotationMatrix();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1;
    r = u * svd.matrixV().transpose();
  }
  return Eigen::Quaterniond(r);
}

// Max over images of the rotation error after removing the gauge.
double MaxGaugeFreeErrorDeg(const std::vector<Eigen::Quaterniond>& estimated,
                            const std::vector<Eigen::Quaterniond>& truth) {
  const Eigen::Quaterniond g = GaugeRotation(estimated, truth);
  double worst = 0;
  for (size_t i = 0; i < truth.size(); ++i)
    worst = std::max(worst, RotationAngleDeg(estimated[i], truth[i] * g));
  return worst;
}

double MaxErrorDeg(const std::vector<Eigen::Quaterniond>& estimated,
                   const std::vector<Eigen::Quaterniond>& truth) {
  double worst = 0;
  for (size_t i = 0; i < truth.size(); ++i)
    worst = std::max(worst, RotationAngleDeg(estimated[i], truth[i]));
  return worst;
}

std::vector<Eigen::Quaterniond> Rotations(const Scene& scene) {
  std::vector<Eigen::Quaterniond> q;
  for (const auto& im : scene.images) q.push_back(im.cam_from_world.rotation);
  return q;
}

std::vector<Eigen::Quaterniond> Rotations(const std::vector<Rigid3d>& poses) {
  std::vector<Eigen::Quaterniond> q;
  for (const auto& p : poses) q.push_back(p.rotation);
  return q;
}

// A rendered planar survey with +-5 deg tilts, matched and laid out by the
// real pipeline stages (nadir rotations with the layout heading). Shared by
// the tests of this file (features and matching are the slow part).
class TiltedSurvey : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    testing::SyntheticSurvey s;
    s.tilt_deg = 5;
    s.seed = 11;
    scene_ = new Scene(testing::RenderSurvey(s, &truth_));
    for (auto& im : scene_->images) im.prior.sigma_m = Eigen::Vector3d::Constant(0.02);
    FeatureOptions fo;
    fo.min_features = 1500;
    features_ = new std::vector<ImageFeatures>;
    ExtractFeatures(fo, *scene_, "", features_);
    const auto pairs = SelectPairs(PairSelectionOptions(), *scene_, nullptr);
    geometries_ =
        new std::vector<TwoViewGeometry>(MatchPairs(MatchingOptions(), *features_, pairs, nullptr));
    InitializationOptions io;
    init_ = InitializePoses(io, *features_, *geometries_, scene_, &active_);
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete features_;
    delete geometries_;
  }
  static Scene* scene_;
  static std::vector<Rigid3d> truth_;
  static std::vector<ImageFeatures>* features_;
  static std::vector<TwoViewGeometry>* geometries_;
  static std::vector<char> active_;
  static InitializationSummary init_;
};
Scene* TiltedSurvey::scene_ = nullptr;
std::vector<Rigid3d> TiltedSurvey::truth_;
std::vector<ImageFeatures>* TiltedSurvey::features_ = nullptr;
std::vector<TwoViewGeometry>* TiltedSurvey::geometries_ = nullptr;
std::vector<char> TiltedSurvey::active_;
InitializationSummary TiltedSurvey::init_;

TEST_F(TiltedSurvey, NadirStartIsDegreesOff) {
  ASSERT_EQ(init_.num_initialized, static_cast<int>(truth_.size()));
  // The test is only meaningful if the start is far from the truth, also
  // up to the gauge.
  EXPECT_GT(MaxErrorDeg(Rotations(*scene_), Rotations(truth_)), 4.0);
  EXPECT_GT(MaxGaugeFreeErrorDeg(Rotations(*scene_), Rotations(truth_)), 3.0);
}

TEST_F(TiltedSurvey, HomographyBranchGivesTrueRelativeRotations) {
  RelativeRotationSummary rs;
  const auto pairs = EstimateRelativeRotations(RelativeRotationOptions(), *scene_, *features_,
                                               *geometries_, active_, init_.ground_up_m, &rs);
  ASSERT_GE(rs.num_estimated, 15);
  EXPECT_EQ(rs.num_homography, rs.num_estimated) << "planar scene";
  EXPECT_EQ(rs.num_failed, 0);
  std::vector<double> rot_err, normal_err;
  for (const auto& p : pairs) {
    const Eigen::Quaterniond truth_b_from_a =
        truth_[p.image_b].rotation * truth_[p.image_a].rotation.conjugate();
    rot_err.push_back(RotationAngleDeg(p.b_from_a, truth_b_from_a));
    if (p.normal_in_a.squaredNorm() > 0) {
      const Eigen::Vector3d down = truth_[p.image_a].rotation * Eigen::Vector3d(0, 0, -1);
      normal_err.push_back(std::acos(std::min(1.0, p.normal_in_a.dot(down))) * 180 / M_PI);
    }
  }
  std::sort(rot_err.begin(), rot_err.end());
  EXPECT_LT(rot_err[rot_err.size() / 2], 0.05) << "median relative rotation error (deg)";
  // The worst pairs (small overlap, few inliers) are a few tenths off; the
  // matching is not bit-reproducible across runs (randomised FLANN trees).
  EXPECT_LT(rot_err[rot_err.size() * 9 / 10], 0.2) << "90th percentile (deg)";
  EXPECT_LT(rot_err.back(), 0.5) << "max relative rotation error (deg)";
  ASSERT_GE(normal_err.size(), 5u);
  std::sort(normal_err.begin(), normal_err.end());
  EXPECT_LT(normal_err[normal_err.size() / 2], 1.0) << "median plane normal error (deg)";
}

TEST_F(TiltedSurvey, AveragedRotationsMatchTruthUpToGauge) {
  Scene scene = *scene_;
  RotationAveragingOptions o;
  const auto s = RefineRotations(o, *features_, *geometries_, active_, init_.ground_up_m, &scene);
  ASSERT_TRUE(s.success) << s.message;
  EXPECT_EQ(s.num_images, static_cast<int>(truth_.size()));
  EXPECT_EQ(s.num_pairs_rejected, 0);
  EXPECT_GT(s.median_residual_before_deg, 2.0);
  EXPECT_LT(s.median_residual_after_deg, 0.1);
  // Relative rotations only: the global rotation stays at the mean of the
  // nadir start, every other degree of freedom is the truth.
  const double gauge_free = MaxGaugeFreeErrorDeg(Rotations(scene), Rotations(truth_));
  std::printf("max rotation error up to the gauge: %.3f deg (start %.3f)\n", gauge_free,
              MaxGaugeFreeErrorDeg(Rotations(*scene_), Rotations(truth_)));
  EXPECT_LT(gauge_free, 0.2);
  // Centres: each principal ray still meets the ground where the layout
  // put it, which for tilted cameras is closer to the true centre.
  double before = 0, after = 0;
  for (size_t i = 0; i < truth_.size(); ++i) {
    const Eigen::Vector3d c = CenterInWorld(truth_[i]);
    before += (CenterInWorld(scene_->images[i].cam_from_world) - c).head<2>().squaredNorm();
    after += (CenterInWorld(scene.images[i].cam_from_world) - c).head<2>().squaredNorm();
  }
  EXPECT_LT(after, before) << "horizontal centre error (sum of squares, m^2)";
}

TEST_F(TiltedSurvey, LevellingWithGroundNormalsFixesTheGauge) {
  Scene scene = *scene_;
  RotationAveragingOptions o;
  o.level_with_ground_normals = true;
  const auto s = RefineRotations(o, *features_, *geometries_, active_, init_.ground_up_m, &scene);
  ASSERT_TRUE(s.success) << s.message;
  EXPECT_GT(s.level_correction_deg, 0.0);
  // Level ground: the measured plane normals fix the tilt part of the
  // gauge; heading stays with the layout, which is accurate.
  const double levelled = MaxErrorDeg(Rotations(scene), Rotations(truth_));
  std::printf("max rotation error after levelling: %.3f deg (start %.3f)\n", levelled,
              MaxErrorDeg(Rotations(*scene_), Rotations(truth_)));
  EXPECT_LT(levelled, 0.3);  // measured 0.19 deg: limited by the plane normals
}

TEST_F(TiltedSurvey, GivenAttitudesAreHeld) {
  Scene scene = *scene_;
  scene.images[0].attitude = Attitude{90, -90, 0};
  const Eigen::Quaterniond before = scene.images[0].cam_from_world.rotation;
  RotationAveragingOptions o;
  o.hold_given_attitudes = true;
  const auto s = RefineRotations(o, *features_, *geometries_, active_, init_.ground_up_m, &scene);
  ASSERT_TRUE(s.success);
  EXPECT_EQ(s.num_images, static_cast<int>(truth_.size()) - 1);
  EXPECT_LT(RotationAngleDeg(scene.images[0].cam_from_world.rotation, before), 1e-9);
}

// The hook in RunSfm (on by default) on the +-5 deg survey: the whole
// pipeline still recovers the truth.
TEST_F(TiltedSurvey, PipelineWithRotationAveraging) {
  Scene scene = *scene_;
  SfmOptions o;
  o.features.min_features = 1500;
  ASSERT_TRUE(o.refine_rotations);
  const SfmSummary s = RunSfm(o, &scene);
  ASSERT_TRUE(s.success) << s.message;
  EXPECT_TRUE(s.rotation_averaging.success);
  EXPECT_GT(s.rotation_averaging.num_pairs_used, 20);
  EXPECT_EQ(s.num_registered, static_cast<int>(truth_.size()));
  EXPECT_LT(s.rmse_px, 0.5);
  EXPECT_LT(MaxErrorDeg(Rotations(scene), Rotations(truth_)), 0.1);
}

// Synthetic measurements: a block of 12 cameras, every pair within 3 steps
// measured with 0.05 deg noise, some pairs corrupted by 15-40 deg.
TEST(AverageRotations, CorruptedPairsAreRejected) {
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 0.05 * M_PI / 180);
  std::uniform_real_distribution<double> tilt(-5, 5);
  auto random_rotation = [&](double sigma_deg) {
    Eigen::Vector3d axis(tilt(rng), tilt(rng), tilt(rng));
    axis.normalize();
    return Eigen::Quaterniond(Eigen::AngleAxisd(sigma_deg * M_PI / 180, axis));
  };
  const int n = 12;
  std::vector<Eigen::Quaterniond> truth, start;
  for (int i = 0; i < n; ++i) {
    truth.push_back(
        Eigen::Quaterniond(Eigen::AngleAxisd(tilt(rng) * M_PI / 180, Eigen::Vector3d::UnitX()) *
                           Eigen::AngleAxisd(tilt(rng) * M_PI / 180, Eigen::Vector3d::UnitY()) *
                           Eigen::AngleAxisd(0.3 * i, Eigen::Vector3d::UnitZ())));
    start.push_back(truth.back() * random_rotation(5.0));
  }
  std::vector<RelativeRotation> pairs;
  std::vector<char> corrupted;
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n && b <= a + 3; ++b) {
      RelativeRotation p;
      p.image_a = a;
      p.image_b = b;
      p.num_inliers = 200 + 50 * (a % 3);
      const Eigen::Vector3d e(noise(rng), noise(rng), noise(rng));
      p.b_from_a = Eigen::Quaterniond(Eigen::AngleAxisd(e.norm(), e.normalized())) * truth[b] *
                   truth[a].conjugate();
      const bool bad = pairs.size() % 6 == 2;  // 6 of 33 pairs
      if (bad) p.b_from_a = random_rotation(15 + 5 * (a % 6)) * p.b_from_a;
      corrupted.push_back(bad);
      pairs.push_back(p);
    }
  int num_bad = 0;
  for (char c : corrupted) num_bad += c;
  ASSERT_GE(num_bad, 4);
  std::vector<Eigen::Quaterniond> q = start;
  std::vector<char> used;
  const auto s =
      AverageRotations(RotationAveragingOptions(), pairs, std::vector<char>(n, 1), &q, &used);
  ASSERT_TRUE(s.success) << s.message;
  EXPECT_EQ(s.num_pairs_rejected, num_bad);
  for (size_t k = 0; k < pairs.size(); ++k)
    EXPECT_EQ(used[k], !corrupted[k]) << "pair " << pairs[k].image_a << "-" << pairs[k].image_b;
  EXPECT_LT(MaxGaugeFreeErrorDeg(q, truth), 0.15);  // 0.087 deg noise per pair
  EXPECT_LT(s.median_residual_after_deg, 0.15);
  EXPECT_GT(MaxGaugeFreeErrorDeg(start, truth), 2.0);

  // Without the robust loss and rejection, the corrupted pairs bend the
  // block: the robust result is what makes the difference.
  RotationAveragingOptions plain;
  plain.loss_scale_deg = 1e4;  // Cauchy is quadratic far beyond any residual
  plain.max_residual_deg = 180;
  std::vector<Eigen::Quaterniond> q_plain = start;
  AverageRotations(plain, pairs, std::vector<char>(n, 1), &q_plain);
  EXPECT_GT(MaxGaugeFreeErrorDeg(q_plain, truth), 1.0);
}

// Essential-matrix branch: a scene with 15 m relief at 40 m, 0.3 px noise.
TEST(EstimateRelativeRotation, EssentialBranchWithRelief) {
  Camera cam = PinholeFromFov(640, 480, 60);
  const Eigen::Quaterniond qa(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()) *
                              Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()));
  const Eigen::Quaterniond qb =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.07, Eigen::Vector3d(0.3, 1, 0.2).normalized())) * qa;
  const Eigen::Vector3d ca(0, 0, 40), cb(10, 2, 41);
  const Rigid3d a(qa, -(qa * ca)), b(qb, -(qb * cb));
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(-15, 15), uz(0, 15);
  std::normal_distribution<double> px_noise(0, 0.3);
  ImageFeatures fa, fb;
  TwoViewGeometry geo;
  while (fa.size() < 300) {
    const Eigen::Vector3d X(ux(rng) + 5, ux(rng), uz(rng));
    const Eigen::Vector3d pa = a * X, pb = b * X;
    if (pa.z() <= 0 || pb.z() <= 0) continue;
    const Eigen::Vector2d ia = cam.ImgFromCam(pa), ib = cam.ImgFromCam(pb);
    if ((ia.array() < 0).any() || (ib.array() < 0).any() || ia.x() > 639 || ib.x() > 639 ||
        ia.y() > 479 || ib.y() > 479)
      continue;
    geo.inliers.push_back({static_cast<int>(fa.size()), static_cast<int>(fb.size())});
    fa.keypoints.push_back((ia + Eigen::Vector2d(px_noise(rng), px_noise(rng))).cast<float>());
    fb.keypoints.push_back((ib + Eigen::Vector2d(px_noise(rng), px_noise(rng))).cast<float>());
  }
  geo.model = TwoViewModel::kFundamental;
  geo.num_fundamental_inliers = 300;
  geo.num_homography_inliers = 120;  // a homography explains only part
  RelativeRotation r;
  std::string why;
  const Eigen::Vector3d down(0, 0, -1);
  ASSERT_TRUE(EstimateRelativeRotation(RelativeRotationOptions(), cam, cam, fa, fb, geo,
                                       Eigen::Quaterniond::Identity(), qa * down, qb * down, &r,
                                       &why))
      << why;
  EXPECT_EQ(r.model, TwoViewModel::kFundamental);
  EXPECT_GT(r.num_inliers, 250);
  EXPECT_LT(RotationAngleDeg(r.b_from_a, qb * qa.conjugate()), 0.1);
  // Too few inliers is refused, not guessed.
  geo.inliers.resize(10);
  EXPECT_FALSE(EstimateRelativeRotation(RelativeRotationOptions(), cam, cam, fa, fb, geo,
                                        Eigen::Quaterniond::Identity(), qa * down, qb * down, &r,
                                        &why));
  EXPECT_EQ(why, "few inliers");
}

TEST(RotationAveragingOptions, InvalidOptionsThrow) {
  RotationAveragingOptions o;
  std::string err;
  EXPECT_TRUE(o.Check(&err)) << err;
  o.loss_scale_deg = 0;
  EXPECT_FALSE(o.Check(&err));
  std::vector<Eigen::Quaterniond> q(2, Eigen::Quaterniond::Identity());
  EXPECT_THROW(AverageRotations(o, {}, std::vector<char>(2, 1), &q), Error);
  o = RotationAveragingOptions();
  o.relative.min_inliers = 3;
  EXPECT_FALSE(o.Check(&err));
  o = RotationAveragingOptions();
  q[1].coeffs().setConstant(std::nan(""));
  EXPECT_THROW(AverageRotations(o, {}, std::vector<char>(2, 1), &q), Error);
}

}  // namespace
}  // namespace evortho
