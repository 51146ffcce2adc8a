// The parts of the bundle-adjustment problem builder
// (sfm/bundle_problem_internal.h), each on a small scene with known truth.
#include "sfm/bundle_problem_internal.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

struct Built {
  testing::StageFixture f;
  BundleAdjustmentOptions options;
  std::vector<char> active;
  BundleProblem bp;
  ceres::Problem problem;
};

// True poses and points; images 1..12 at t = 1..12 s with GNSS at their centres.
void Build(Built* b, bool with_residuals = true) {
  b->f = testing::MakeStageFixture({}, 150, 4, 51);
  b->f.scene.points.clear();
  for (const auto& x : b->f.points) {
    Point3D p;
    p.xyz = x;
    b->f.scene.points.push_back(p);
  }
  if (b->active.empty()) b->active.assign(b->f.scene.images.size(), 1);
  InitBundleBlocks(b->options, b->f.observations, b->active, &b->f.scene, &b->bp);
  if (with_residuals)
    AddReprojectionResiduals(b->options, b->f.observations, b->active, &b->f.scene, &b->bp,
                             &b->problem);
}

TEST(BundleProblem, BlocksStartAtTheScenesPoses) {
  Built b;
  Build(&b, false);
  for (size_t i = 0; i < b.f.truth.size(); ++i) {
    EXPECT_LT((b.bp.centers[i] - CenterInWorld(b.f.truth[i])).norm(), 1e-9);
    const Eigen::Quaterniond q(b.bp.q_cw[i][0], b.bp.q_cw[i][1], b.bp.q_cw[i][2], b.bp.q_cw[i][3]);
    EXPECT_LT(RotationAngleDeg(q, b.f.truth[i].rotation), 1e-9);
  }
  const Camera& cam = b.f.scene.cameras.begin()->second;
  const auto& x = b.bp.intrinsics.at(b.f.scene.cameras.begin()->first);
  EXPECT_EQ(x[0], cam.fx);
  EXPECT_EQ(x[1], cam.cx);
  EXPECT_EQ(x[2], cam.cy);
  EXPECT_NE(cam.distortion, DistortionModel::kNone);  // refined distortion needs a model
  std::vector<int> count(b.f.points.size(), 0);
  for (const auto& o : b.f.observations) ++count[o.point_idx];
  EXPECT_EQ(b.bp.active_obs_count, count);
}

TEST(BundleProblem, ReprojectionResidualsOfActiveImagesOnly) {
  Built all;
  Build(&all);
  EXPECT_EQ(all.bp.num_residuals, static_cast<int>(all.f.observations.size()));
  EXPECT_EQ(all.problem.NumResidualBlocks(), all.bp.num_residuals);
  EXPECT_LT(all.bp.initial_sq, 1e-12);  // true poses and points
  EXPECT_EQ(all.bp.image_used, std::vector<char>(all.f.scene.images.size(), 1));
  Built some;
  some.active.assign(12, 1);
  some.active[0] = some.active[5] = 0;
  Build(&some);
  int expected = 0;
  std::vector<int> count(some.f.points.size(), 0);
  for (const auto& o : some.f.observations) count[o.point_idx] += some.active[o.image_idx];
  for (const auto& o : some.f.observations)
    expected += some.active[o.image_idx] && count[o.point_idx] >= 2;
  EXPECT_EQ(some.bp.num_residuals, expected);
  EXPECT_EQ(some.bp.image_used[0], 0);
  EXPECT_EQ(some.bp.image_used[1], 1);
}

TEST(BundleProblem, ControlPointsSeenByUsedImagesJoinCheckpointsDoNot) {
  Built b;
  Build(&b);
  for (int k = 0; k < 3; ++k) {
    ControlPoint cp;
    cp.name = "gcp" + std::to_string(k);
    cp.position_in_world = b.f.points[k];
    cp.sigma_m = Eigen::Vector3d(0.02, 0.02, 0.03);
    cp.checkpoint = k == 2;
    for (const auto& o : b.f.observations)
      if (o.point_idx == k) cp.observations.push_back({o.image_idx, o.pixel});
    b.f.scene.control_points.push_back(cp);
  }
  b.f.scene.control_points[1].observations.clear();  // seen by nobody
  const int before = b.problem.NumResidualBlocks();
  EXPECT_EQ(AddControlPoints(b.f.scene, &b.bp, &b.problem), 1);
  EXPECT_EQ(b.problem.NumResidualBlocks() - before,
            static_cast<int>(b.f.scene.control_points[0].observations.size()) + 1);
}

TEST(BundleProblem, BiasKnotsSpanTheTimedFixes) {
  Built b;
  Build(&b);  // t = 1..12 s, knots every 10 s: 3 knots
  const int before = b.problem.NumResidualBlocks();
  AddGnssBiasKnots(b.options, b.f.scene, 0, &b.bp, &b.problem);
  ASSERT_EQ(b.bp.bias_knots.size(), 3u);
  EXPECT_EQ(b.bp.t_first, 1.0);
  // First-knot prior, no-scale constraint, two Gauss-Markov steps.
  EXPECT_EQ(b.problem.NumResidualBlocks() - before, 4);
  // A bias equal at every knot is a shift, not a scale.
  ASSERT_EQ(b.bp.bias_scale_c.size(), 3u);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& c : b.bp.bias_scale_c) sum += c;
  EXPECT_LT(sum.norm(), 1e-12);
  // Three control points fix the scale: no constraint.
  Built gcp;
  Build(&gcp);
  const int before_gcp = gcp.problem.NumResidualBlocks();
  AddGnssBiasKnots(gcp.options, gcp.f.scene, 3, &gcp.bp, &gcp.problem);
  EXPECT_EQ(gcp.problem.NumResidualBlocks() - before_gcp, 3);
  // Bias model off.
  Built off;
  off.options.gnss_bias_knot_s = 0;
  Build(&off);
  AddGnssBiasKnots(off.options, off.f.scene, 0, &off.bp, &off.problem);
  EXPECT_TRUE(off.bp.bias_knots.empty());
}

TEST(BundleProblem, PosePriorsFromGnssElseAGauge) {
  Built b;
  b.options.optical_axis_priors[3] = Eigen::Vector3d(0, 0, -1);
  Build(&b);
  AddGnssBiasKnots(b.options, b.f.scene, 0, &b.bp, &b.problem);
  int before = b.problem.NumResidualBlocks();
  EXPECT_EQ(AddPosePriors(b.options, b.f.scene, &b.bp, &b.problem), 12);
  EXPECT_EQ(b.problem.NumResidualBlocks() - before, 12 + 1);
  Built gauge;
  gauge.options.use_gnss_prior = false;
  Build(&gauge);
  before = gauge.problem.NumResidualBlocks();
  EXPECT_EQ(AddPosePriors(gauge.options, gauge.f.scene, &gauge.bp, &gauge.problem), 0);
  EXPECT_EQ(gauge.problem.NumResidualBlocks() - before, 12);  // one gauge prior each
  Built held;
  held.options.refine_poses = false;
  Build(&held);
  before = held.problem.NumResidualBlocks();
  EXPECT_EQ(AddPosePriors(held.options, held.f.scene, &held.bp, &held.problem), 0);
  EXPECT_EQ(held.problem.NumResidualBlocks(), before);
  EXPECT_TRUE(held.problem.IsParameterBlockConstant(held.bp.centers[0].data()));
}

TEST(BundleProblem, IntrinsicsOfCalibratedCamerasAreHeld) {
  Built b;
  Build(&b);
  const int id = b.f.scene.cameras.begin()->first;
  int before = b.problem.NumResidualBlocks();
  AddIntrinsics(b.options, b.f.scene.cameras, b.f.scene, &b.bp, &b.problem);
  EXPECT_EQ(b.problem.NumResidualBlocks() - before, 1);  // the prior
  EXPECT_FALSE(b.problem.IsParameterBlockConstant(b.bp.intrinsics.at(id).data()));
  Built cal;
  cal.options.calibrated_camera_ids = {id};
  Build(&cal);
  before = cal.problem.NumResidualBlocks();
  AddIntrinsics(cal.options, cal.f.scene.cameras, cal.f.scene, &cal.bp, &cal.problem);
  EXPECT_EQ(cal.problem.NumResidualBlocks(), before);
  EXPECT_TRUE(cal.problem.IsParameterBlockConstant(cal.bp.intrinsics.at(id).data()));
  Built pp;
  pp.options.refine_principal_point = false;
  Build(&pp);
  AddIntrinsics(pp.options, pp.f.scene.cameras, pp.f.scene, &pp.bp, &pp.problem);
  EXPECT_NE(pp.problem.GetManifold(pp.bp.intrinsics.at(id).data()), nullptr);
}

}  // namespace
}  // namespace evortho
