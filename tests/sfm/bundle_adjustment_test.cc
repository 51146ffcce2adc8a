#include "sfm/bundle_adjustment.h"

#include <memory>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/logging.h"
#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

// A scene with true poses set and its true points/observations.
struct Fixture {
  Scene scene;
  std::vector<Rigid3d> truth;
  std::vector<Eigen::Vector3d> points;
  std::vector<BaObservation> obs;
};

Fixture MakeFixture(double relief_m = 6, int num_points = 400) {
  Fixture f;
  testing::SyntheticSurvey s;
  s.texture_px = 64;  // pixels are not used here
  s.tilt_deg = 8;
  f.scene = testing::RenderSurvey(s, &f.truth);
  for (size_t i = 0; i < f.truth.size(); ++i) {
    f.scene.images[i].cam_from_world = f.truth[i];
    f.scene.images[i].pose_source = PoseSource::kDirect;
  }
  testing::MakeObservations(f.scene, num_points, relief_m, 3, &f.points, &f.obs);
  f.scene.points.resize(f.points.size());
  for (size_t p = 0; p < f.points.size(); ++p) f.scene.points[p].xyz = f.points[p];
  return f;
}

// Perturbs poses (centres by sigma_c m, rotations by ~sigma_r deg) and points.
void Perturb(Fixture* f, double sigma_c, double sigma_r_deg, double sigma_p, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 1);
  for (auto& im : f->scene.images) {
    const Eigen::Vector3d c =
        CenterInWorld(im.cam_from_world) + sigma_c * Eigen::Vector3d(n(rng), n(rng), n(rng));
    const Eigen::Vector3d aa = sigma_r_deg * M_PI / 180 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    const Eigen::Quaterniond dq(Eigen::AngleAxisd(aa.norm(), aa.normalized()));
    const Eigen::Quaterniond q = (dq * im.cam_from_world.rotation).normalized();
    im.cam_from_world = Rigid3d(q, -(q * c));
  }
  for (auto& p : f->scene.points) p.xyz += sigma_p * Eigen::Vector3d(n(rng), n(rng), n(rng));
}

double MaxCenterError(const Fixture& f) {
  double e = 0;
  for (size_t i = 0; i < f.truth.size(); ++i)
    e = std::max(
        e, (CenterInWorld(f.scene.images[i].cam_from_world) - CenterInWorld(f.truth[i])).norm());
  return e;
}

double MaxRotationErrorDeg(const Fixture& f) {
  double e = 0;
  for (size_t i = 0; i < f.truth.size(); ++i)
    e = std::max(e,
                 RotationAngleDeg(f.scene.images[i].cam_from_world.rotation, f.truth[i].rotation));
  return e;
}

BundleAdjustmentOptions FixedIntrinsics() {
  BundleAdjustmentOptions o;
  o.refine_focal = o.refine_principal_point = o.refine_distortion = false;
  return o;
}

TEST(BundleAdjustment, RecoversPosesAndPointsFromPerturbation) {
  Fixture f = MakeFixture();
  Perturb(&f, 0.5, 0.5, 0.3, 1);
  // GNSS priors = truth with 2 cm sigma.
  for (auto& im : f.scene.images) im.prior.sigma_m = Eigen::Vector3d::Constant(0.02);
  const std::vector<char> active(f.scene.images.size(), 1);
  const auto s = BundleAdjust(FixedIntrinsics(), f.obs, active, f.scene.cameras, &f.scene);
  ASSERT_TRUE(s.success) << s.message;
  EXPECT_GT(s.initial_rmse_px, 5.0);
  EXPECT_LT(s.final_rmse_px, 1e-3);
  EXPECT_LT(MaxCenterError(f), 1e-3);
  EXPECT_LT(MaxRotationErrorDeg(f), 1e-3);
  double pe = 0;
  for (size_t p = 0; p < f.points.size(); ++p)
    pe = std::max(pe, (f.scene.points[p].xyz - f.points[p]).norm());
  EXPECT_LT(pe, 1e-3);
  EXPECT_EQ(s.num_gnss_priors, static_cast<int>(f.scene.images.size()));
}

// A sink that asks to stop from its `after`-th poll on.
class CancelAfterPolls : public ProgressSink {
 public:
  explicit CancelAfterPolls(int after) : after_(after) {}
  void Log(LogLevel, const std::string&, const std::string&) override {}
  void Progress(const std::string&, int64_t, int64_t) override {}
  bool IsCancelled() const override { return ++polls_ >= after_; }
  int polls() const { return polls_; }

 private:
  int after_;
  mutable int polls_ = 0;
};

TEST(BundleAdjustment, LongSolveStopsWithinAnIterationOfACancellation) {
  Fixture f = MakeFixture();
  Perturb(&f, 0.5, 0.5, 0.3, 1);
  for (auto& im : f.scene.images) im.prior.sigma_m = Eigen::Vector3d::Constant(0.02);
  const std::vector<char> active(f.scene.images.size(), 1);
  const Scene before = f.scene;
  BundleAdjustmentOptions o = FixedIntrinsics();
  o.max_iterations = 500;
  auto sink = std::make_shared<CancelAfterPolls>(3);
  SetSink(sink);
  EXPECT_THROW(BundleAdjust(o, f.obs, active, f.scene.cameras, &f.scene), Cancelled);
  SetSink(std::make_shared<StderrSink>());
  // Polled once per iteration: stopped at the third, not after the solve.
  EXPECT_EQ(sink->polls(), 4);
  for (size_t i = 0; i < f.scene.images.size(); ++i)
    EXPECT_EQ(f.scene.images[i].cam_from_world.translation,
              before.images[i].cam_from_world.translation);
}

TEST(BundleAdjustment, GnssPriorWeightingFollowsSigma) {
  // One camera's GNSS is 1 m off. With a tight sigma the camera follows the
  // GNSS and the images disagree; with a loose sigma images win.
  for (double sigma : {0.001, 10.0}) {
    Fixture f = MakeFixture();
    f.scene.images[3].prior.position_in_world += Eigen::Vector3d(1.0, 0, 0);
    for (auto& im : f.scene.images) im.prior.sigma_m = Eigen::Vector3d::Constant(sigma);
    BundleAdjustmentOptions o = FixedIntrinsics();
    o.gnss_loss = RobustLoss::kTrivial;
    const std::vector<char> active(f.scene.images.size(), 1);
    const auto s = BundleAdjust(o, f.obs, active, f.scene.cameras, &f.scene);
    ASSERT_TRUE(s.success);
    // Shift of camera 3 relative to the block (the block as a whole may
    // move: GNSS sets the gauge).
    auto dx = [&](int i) {
      return (CenterInWorld(f.scene.images[i].cam_from_world) - CenterInWorld(f.truth[i])).x();
    };
    double others = 0;
    for (int i = 0; i < static_cast<int>(f.truth.size()); ++i) others += i == 3 ? 0 : dx(i);
    const double shift = dx(3) - others / (f.truth.size() - 1);
    if (sigma < 0.01) {
      EXPECT_GT(shift, 0.9) << "tight prior must pull the camera";
      EXPECT_GT(s.final_rmse_px, 0.1) << "and the images disagree";
    } else {
      // The block may move as a whole (GNSS sets the gauge) but not bend.
      EXPECT_LT(std::abs(shift), 0.05);
      EXPECT_LT(s.final_rmse_px, 0.01) << "loose prior must not bend the block";
    }
  }
}

TEST(BundleAdjustment, ImageSigmaWeighsImagesAgainstGnss) {
  // 0.1 px image noise and 2 cm white GNSS noise: at the default 1 px the
  // centres follow the GNSS noise; weighted at the true 0.1 px the images
  // hold the block and the centres come closer to the truth. The a
  // posteriori sigma recovers the 0.1 px.
  double rms_default = 0, rms_weighted = 0;
  for (double sigma_px : {1.0, 0.1}) {
    Fixture f = MakeFixture();
    std::mt19937 rng(7);
    std::normal_distribution<double> n(0, 1);
    for (auto& o : f.obs) o.pixel += 0.1 * Eigen::Vector2d(n(rng), n(rng));
    for (auto& im : f.scene.images) {
      im.prior.position_in_world += 0.02 * Eigen::Vector3d(n(rng), n(rng), n(rng));
      im.prior.sigma_m = Eigen::Vector3d::Constant(0.02);
    }
    BundleAdjustmentOptions o = FixedIntrinsics();
    o.gnss_bias_knot_s = 0;
    o.reprojection_sigma_px = sigma_px;
    const std::vector<char> active(f.scene.images.size(), 1);
    const auto s = BundleAdjust(o, f.obs, active, f.scene.cameras, &f.scene);
    ASSERT_TRUE(s.success) << s.message;
    EXPECT_NEAR(s.final_sigma_px, 0.1, 0.015) << "a posteriori sigma at " << sigma_px << " px";
    // Centre errors after removing the common shift (the GNSS datum).
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    std::vector<Eigen::Vector3d> d;
    for (size_t i = 0; i < f.truth.size(); ++i) {
      d.push_back(CenterInWorld(f.scene.images[i].cam_from_world) - CenterInWorld(f.truth[i]));
      mean += d.back() / f.truth.size();
    }
    double sq = 0;
    for (const auto& e : d) sq += (e - mean).squaredNorm();
    (sigma_px == 1.0 ? rms_default : rms_weighted) = std::sqrt(sq / d.size());
  }
  EXPECT_LT(rms_weighted, 0.7 * rms_default) << rms_weighted << " vs " << rms_default;
}

TEST(BundleAdjustment, OpticalAxisPriorHoldsTheTilt) {
  // A prior axis 3 deg off the true one: tight, camera 2 follows it (and the
  // images disagree); loose, the images win.
  for (double sigma_deg : {1e-4, 100.0}) {
    Fixture f = MakeFixture();
    for (auto& im : f.scene.images) im.prior.sigma_m = Eigen::Vector3d::Constant(0.02);
    const Eigen::Vector3d true_axis = f.truth[2].rotation.conjugate() * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d prior_axis =
        Eigen::AngleAxisd(3 * M_PI / 180, Eigen::Vector3d::UnitX()) * true_axis;
    BundleAdjustmentOptions o = FixedIntrinsics();
    o.optical_axis_priors[2] = prior_axis;
    o.optical_axis_prior_sigma_deg = sigma_deg;
    const std::vector<char> active(f.scene.images.size(), 1);
    const auto s = BundleAdjust(o, f.obs, active, f.scene.cameras, &f.scene);
    ASSERT_TRUE(s.success) << s.message;
    const Eigen::Vector3d axis =
        f.scene.images[2].cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
    const double to_prior = std::acos(std::min(1.0, axis.dot(prior_axis))) * 180 / M_PI;
    const double to_truth = std::acos(std::min(1.0, axis.dot(true_axis))) * 180 / M_PI;
    if (sigma_deg < 1) {
      EXPECT_LT(to_prior, 0.01);
      EXPECT_GT(s.final_rmse_px, 0.1);
    } else {
      EXPECT_LT(to_truth, 0.01);
    }
  }
  BundleAdjustmentOptions bad;
  bad.optical_axis_prior_sigma_deg = 0;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
}

TEST(BundleAdjustment, UnknownGnssSigmaUsesOptionAndFloor) {
  BundleAdjustmentOptions o;
  GnssPrior p;
  EXPECT_EQ(GnssSigma(o, p), Eigen::Vector3d::Constant(3.0));
  p.sigma_m = Eigen::Vector3d(0.02, 0.02, 0.05);
  EXPECT_EQ(GnssSigma(o, p), Eigen::Vector3d(0.02, 0.02, 0.05));
  o.gnss_min_sigma_m = Eigen::Vector3d(1, 1, 2);
  EXPECT_EQ(GnssSigma(o, p), Eigen::Vector3d(1, 1, 2));
}

TEST(BundleAdjustment, RobustLossResistsInjectedOutliers) {
  double err_robust = 0, err_plain = 0;
  for (RobustLoss loss : {RobustLoss::kCauchy, RobustLoss::kTrivial}) {
    Fixture f = MakeFixture();
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(-40, 40);
    // 8 % gross outliers.
    for (size_t k = 0; k < f.obs.size(); k += 12) f.obs[k].pixel += Eigen::Vector2d(u(rng), u(rng));
    Perturb(&f, 0.3, 0.3, 0.2, 2);
    BundleAdjustmentOptions o = FixedIntrinsics();
    o.loss = loss;
    o.gnss_sigma_m = 0.5;
    const std::vector<char> active(f.scene.images.size(), 1);
    ASSERT_TRUE(BundleAdjust(o, f.obs, active, f.scene.cameras, &f.scene).success);
    (loss == RobustLoss::kCauchy ? err_robust : err_plain) = MaxCenterError(f);
  }
  EXPECT_LT(err_robust, 0.02);
  EXPECT_GT(err_plain, 2 * err_robust);
}

TEST(BundleAdjustment, RecoversIntrinsics) {
  Fixture f = MakeFixture(/*relief_m=*/15, /*num_points=*/800);
  Camera truth_cam = f.scene.cameras.at(1);
  truth_cam.distortion = DistortionModel::kRadTan;
  truth_cam.coeffs = {-0.05, 0.01, 0, 0};
  truth_cam.cx += 4;
  truth_cam.cy -= 3;
  // Observations with the true (distorted) camera.
  f.scene.cameras[1] = truth_cam;
  for (auto& o : f.obs) {
    const Eigen::Vector3d pc = f.truth[o.image_idx] * f.points[o.point_idx];
    o.pixel = truth_cam.ImgFromCam(pc);
  }
  // Start from a camera 3 % off in focal, centred, without distortion.
  Camera start = testing::RenderSurvey(testing::SyntheticSurvey{}, &f.truth).cameras.at(1);
  start.fx *= 1.03;
  start.fy *= 1.03;
  f.scene.cameras[1] = start;
  for (auto& im : f.scene.images) im.prior.sigma_m = Eigen::Vector3d::Constant(0.01);
  BundleAdjustmentOptions o;
  o.focal_prior_sigma_rel = 0.1;
  o.max_iterations = 200;
  const std::vector<char> active(f.scene.images.size(), 1);
  const auto s = BundleAdjust(o, f.obs, active, f.scene.cameras, &f.scene);
  ASSERT_TRUE(s.success);
  const Camera& c = f.scene.cameras.at(1);
  EXPECT_NEAR(c.fx, truth_cam.fx, 0.002 * truth_cam.fx);
  EXPECT_NEAR(c.cx, truth_cam.cx, 0.5);
  EXPECT_NEAR(c.cy, truth_cam.cy, 0.5);
  EXPECT_NEAR(c.coeffs[0], -0.05, 0.005);
  EXPECT_LT(s.final_rmse_px, 0.01);
}

TEST(BundleAdjustment, CalibratedCameraHeldFixed) {
  // Observations from the true camera; the intrinsics flags say "refine",
  // but the camera is listed as calibrated: it must not move, and the poses
  // must still converge.
  Fixture f = MakeFixture(/*relief_m=*/15, /*num_points=*/800);
  const Camera truth_cam = f.scene.cameras.at(1);
  Perturb(&f, 0.3, 0.5, 0.2, 11);
  for (auto& im : f.scene.images) im.prior.sigma_m = Eigen::Vector3d::Constant(0.01);
  BundleAdjustmentOptions o;
  o.calibrated_camera_ids = {1};  // principal point held by default
  o.max_iterations = 200;
  const std::vector<char> active(f.scene.images.size(), 1);
  const auto s = BundleAdjust(o, f.obs, active, f.scene.cameras, &f.scene);
  ASSERT_TRUE(s.success);
  const Camera& c = f.scene.cameras.at(1);
  EXPECT_EQ(c.fx, truth_cam.fx);
  EXPECT_EQ(c.cx, truth_cam.cx);
  EXPECT_EQ(c.cy, truth_cam.cy);
  for (size_t k = 0; k < c.coeffs.size(); ++k) EXPECT_EQ(c.coeffs[k], truth_cam.coeffs[k]);
  EXPECT_LT(MaxCenterError(f), 0.02);
  EXPECT_LT(s.final_rmse_px, 0.01);
}

TEST(BundleAdjustment, CalibratedCameraRefinesOnlyPrincipalPoint) {
  // The calibration's principal point is 0.8 px off the true one: it is
  // recovered, while the (correct) focal length and distortion stay put.
  Fixture f = MakeFixture(/*relief_m=*/15, /*num_points=*/800);
  const Camera truth_cam = f.scene.cameras.at(1);
  Camera start = truth_cam;
  start.cx += 0.8;
  start.cy -= 0.6;
  f.scene.cameras[1] = start;
  for (auto& im : f.scene.images) im.prior.sigma_m = Eigen::Vector3d::Constant(0.01);
  BundleAdjustmentOptions o;
  o.calibrated_camera_ids = {1};
  o.refine_calibrated_principal_point = true;
  o.max_iterations = 200;
  const std::vector<char> active(f.scene.images.size(), 1);
  const auto s = BundleAdjust(o, f.obs, active, f.scene.cameras, &f.scene);
  ASSERT_TRUE(s.success);
  const Camera& c = f.scene.cameras.at(1);
  EXPECT_EQ(c.fx, truth_cam.fx);
  for (size_t k = 0; k < c.coeffs.size(); ++k) EXPECT_EQ(c.coeffs[k], truth_cam.coeffs[k]);
  EXPECT_NEAR(c.cx, truth_cam.cx, 0.05);
  EXPECT_NEAR(c.cy, truth_cam.cy, 0.05);
  EXPECT_LT(s.final_rmse_px, 0.01);
}

TEST(BundleAdjustment, GnssBiasModelTakesUpADriftingReceiver) {
  // Exact images; the fixes drift linearly in time from -0.3 to +0.3 m east
  // (claimed 0.3 m). Over two strips such a drift is largely a rotation and
  // scale of the block, which no model can tell from the datum, so the knots
  // take up only part of it (measured RMS 0.063 m of 0.17); with exact fixes
  // they stay at zero.
  auto run = [](double drift_m, Fixture* out) {
    Fixture f = MakeFixture(/*relief_m=*/6, /*num_points=*/400);
    const size_t n = f.scene.images.size();
    for (size_t i = 0; i < n; ++i) {
      auto& im = f.scene.images[i];
      im.t_s = static_cast<double>(i);
      const double u = 2.0 * i / (n - 1) - 1;  // -1 .. 1
      im.prior.valid = true;
      im.prior.position_in_world = CenterInWorld(f.truth[i]) + Eigen::Vector3d(drift_m * u, 0, 0);
      im.prior.sigma_m = Eigen::Vector3d::Constant(0.3);
    }
    BundleAdjustmentOptions o = FixedIntrinsics();
    o.gnss_bias_knot_s = 1;
    o.gnss_bias_tau_s = 60;
    o.max_iterations = 200;
    const std::vector<char> active(n, 1);
    const auto s = BundleAdjust(o, f.obs, active, f.scene.cameras, &f.scene);
    EXPECT_TRUE(s.success);
    EXPECT_EQ(s.num_gnss_bias_knots, static_cast<int>(n) + 1);
    *out = f;
    return s.gnss_bias_rms_m;
  };
  Fixture drifting, steady;
  const double rms_drift = run(0.3, &drifting), rms_steady = run(0.0, &steady);
  EXPECT_GT(rms_drift, 0.04);
  EXPECT_LT(rms_drift, 0.3 / std::sqrt(3.0) + 0.02);
  EXPECT_LT(rms_steady, 0.01);
  EXPECT_LT(MaxCenterError(steady), 0.01);
  BundleAdjustmentOptions bad;
  bad.gnss_bias_fraction = 1.0;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("gnss_bias"), std::string::npos);
}

TEST(BundleAdjustment, GnssBiasCannotAbsorbAScaleOfTheFixes) {
  // The fixes say the block is 3 % larger horizontally at the same height;
  // the images with their held focal length say it is not. A bias free to
  // grow with the distance from the centre would take that up (and hide a
  // scale error of the map); with the constraint it cannot, and the
  // residual conflict stays in the GNSS misfit where it is reported.
  auto run = [](double scale_sigma, double* centre_scale) {
    // Every other image 15 m higher: vertical baselines let the images tell
    // scale from a shift of the ground, so they resist the fixes' stretch.
    Fixture f;
    testing::SyntheticSurvey sv;
    sv.texture_px = 64;
    sv.tilt_deg = 8;
    f.scene = testing::RenderSurvey(sv, &f.truth);
    for (size_t i = 0; i < f.truth.size(); ++i) {
      if (i % 2) {
        const Eigen::Vector3d c = CenterInWorld(f.truth[i]) + Eigen::Vector3d(0, 0, 15);
        f.truth[i] = Rigid3d(f.truth[i].rotation, -(f.truth[i].rotation * c));
      }
      f.scene.images[i].cam_from_world = f.truth[i];
      f.scene.images[i].pose_source = PoseSource::kDirect;
    }
    testing::MakeObservations(f.scene, 400, 6, 3, &f.points, &f.obs);
    f.scene.points.resize(f.points.size());
    for (size_t p = 0; p < f.points.size(); ++p) f.scene.points[p].xyz = f.points[p];
    const size_t n = f.scene.images.size();
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const auto& t : f.truth) centroid += CenterInWorld(t);
    centroid /= static_cast<double>(n);
    for (size_t i = 0; i < n; ++i) {
      auto& im = f.scene.images[i];
      im.t_s = static_cast<double>(i);
      Eigen::Vector3d d = CenterInWorld(f.truth[i]) - centroid;
      d.head<2>() *= 1.03;
      im.prior.valid = true;
      im.prior.position_in_world = centroid + d;
      im.prior.sigma_m = Eigen::Vector3d::Constant(0.3);
    }
    BundleAdjustmentOptions o = FixedIntrinsics();
    o.gnss_bias_knot_s = 1;
    o.gnss_bias_tau_s = 60;
    o.gnss_bias_scale_sigma = scale_sigma;
    o.max_iterations = 200;
    const std::vector<char> active(n, 1);
    const auto s = BundleAdjust(o, f.obs, active, f.scene.cameras, &f.scene);
    EXPECT_TRUE(s.success) << s.message;
    double num = 0, den = 0;
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d d0 = (CenterInWorld(f.truth[i]) - centroid).head<2>();
      num += d0.norm();
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (size_t j = 0; j < n; ++j) c += CenterInWorld(f.scene.images[j].cam_from_world);
      den += (CenterInWorld(f.scene.images[i].cam_from_world) - c / n).head<2>().norm();
    }
    *centre_scale = den / num;
    return s.gnss_bias_scale;
  };
  double held_scale = 0, free_scale = 0;
  const double held = run(1e-4, &held_scale);
  const double free = run(1e6, &free_scale);
  EXPECT_LT(std::abs(held), 1e-4) << held;
  // Without the constraint the bias does take up part of the 3 % (measured
  // 1.0e-3; held 4e-6), and the camera layout follows the fixes less
  // (1.0245 against 1.0256): the test can fail.
  EXPECT_GT(std::abs(free), 5e-4) << free;
  EXPECT_GT(held_scale, free_scale);
  std::printf("bias scale held %.2e free %.2e, centre layout scale held %.4f free %.4f\n", held,
              free, held_scale, free_scale);
}

TEST(BundleAdjustment, BadOptionsReportedNotThrown) {
  Fixture f = MakeFixture();
  BundleAdjustmentOptions o;
  o.loss_scale_px = -1;
  const std::vector<char> active(f.scene.images.size(), 1);
  const auto s = BundleAdjust(o, f.obs, active, f.scene.cameras, &f.scene);
  EXPECT_FALSE(s.success);
  EXPECT_NE(s.message.find("loss_scale_px"), std::string::npos);
  BundleAdjustmentOptions zero_sigma;
  zero_sigma.reprojection_sigma_px = 0;
  std::string why;
  EXPECT_FALSE(zero_sigma.Check(&why));
  EXPECT_NE(why.find("reprojection_sigma_px"), std::string::npos);
}

}  // namespace
}  // namespace evortho
