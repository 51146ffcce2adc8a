// Part of the bundle-adjustment problem: the shared intrinsics of each
// camera (f, cx, cy, k1, k2), held where asked and with priors on the rest
// against the focal/altitude ambiguity of nearly planar nadir blocks.
#include "sfm/bundle_costs_internal.h"
#include "sfm/bundle_problem_internal.h"

namespace evortho {

static_assert(kNumIntrinsics == 5, "BundleProblem::intrinsics holds f, cx, cy, k1, k2");

void AddIntrinsics(const BundleAdjustmentOptions& options,
                   const std::map<int, Camera>& camera_priors, const Scene& scene,
                   BundleProblem* bp, ceres::Problem* problem) {
  // Intrinsics: subset manifolds for what is held, priors for the rest.
  for (int id : bp->cameras_used) {
    double* x = bp->intrinsics[id].data();
    const Camera& cam = scene.cameras.at(id);
    const bool calibrated = options.calibrated_camera_ids.count(id) > 0;
    std::vector<int> constant;
    if (!options.refine_focal || calibrated) constant.push_back(0);
    if (!options.refine_principal_point ||
        (calibrated && !options.refine_calibrated_principal_point)) {
      constant.push_back(1);
      constant.push_back(2);
    }
    if (!options.refine_distortion || calibrated || cam.distortion == DistortionModel::kNone) {
      constant.push_back(3);
      constant.push_back(4);
    }
    if (constant.size() == kNumIntrinsics) {
      problem->SetParameterBlockConstant(x);
      continue;
    }
    if (!constant.empty())
      problem->SetManifold(x, new ceres::SubsetManifold(kNumIntrinsics, constant));
    auto it = camera_priors.find(id);
    double x0[kNumIntrinsics];
    IntrinsicsFromCamera(it != camera_priors.end() ? it->second : cam, x0);
    const double sigma[kNumIntrinsics] = {
        options.focal_prior_sigma_rel * x0[0], options.principal_point_prior_sigma_rel * cam.width,
        options.principal_point_prior_sigma_rel * cam.width, options.distortion_prior_sigma,
        options.distortion_prior_sigma};
    problem->AddResidualBlock(
        new ceres::AutoDiffCostFunction<IntrinsicsPriorCost, kNumIntrinsics, kNumIntrinsics>(
            new IntrinsicsPriorCost(x0, sigma)),
        nullptr, x);
  }
}

}  // namespace evortho
