// Parts of the bundle-adjustment problem: parameter blocks and the
// reprojection residuals of the images and the ground control points.
#include <cmath>

#include "core/error.h"
#include "sfm/bundle_costs_internal.h"
#include "sfm/bundle_problem_internal.h"

namespace evortho {

void InitBundleBlocks(const BundleAdjustmentOptions& options,
                      const std::vector<BaObservation>& observations,
                      const std::vector<char>& image_active, Scene* scene, BundleProblem* bp) {
  const int n_images = static_cast<int>(scene->images.size());
  // Points with >= 2 active observations take part.
  bp->active_obs_count.assign(scene->points.size(), 0);
  for (const auto& o : observations) {
    EVORTHO_CHECK(o.image_idx >= 0 && o.image_idx < n_images);
    EVORTHO_CHECK(o.point_idx >= 0 && o.point_idx < static_cast<int>(scene->points.size()));
    if (image_active[o.image_idx]) ++bp->active_obs_count[o.point_idx];
  }
  bp->q_cw.resize(n_images);
  bp->centers.resize(n_images);
  for (int i = 0; i < n_images; ++i) {
    const Rigid3d& p = scene->images[i].cam_from_world;
    bp->q_cw[i] = {p.rotation.w(), p.rotation.x(), p.rotation.y(), p.rotation.z()};
    bp->centers[i] = CenterInWorld(p);
  }
  for (auto& [id, cam] : scene->cameras) {
    if (cam.distortion == DistortionModel::kNone && options.refine_distortion) {
      cam.distortion = DistortionModel::kRadTan;
      cam.coeffs = {0, 0, 0, 0};
    }
    IntrinsicsFromCamera(cam, bp->intrinsics[id].data());
  }
  bp->image_used.assign(n_images, 0);
}

void AddReprojectionResiduals(const BundleAdjustmentOptions& options,
                              const std::vector<BaObservation>& observations,
                              const std::vector<char>& image_active, Scene* scene,
                              BundleProblem* bp, ceres::Problem* problem) {
  for (const auto& o : observations) {
    if (!image_active[o.image_idx] || bp->active_obs_count[o.point_idx] < 2) continue;
    const Image& im = scene->images[o.image_idx];
    const Camera& cam = scene->cameras.at(im.camera_id);
    const double e = ObservationErrorPx(*scene, o);
    bp->initial_sq += std::isfinite(e) ? e * e : 1e6;
    ++bp->num_residuals;
    problem->AddResidualBlock(ReprojectionCost::Create(o.pixel, cam.distortion, cam.fy / cam.fx,
                                                       cam.coeffs[2], cam.coeffs[3]),
                              ReprojectionLoss(options), bp->q_cw[o.image_idx].data(),
                              bp->centers[o.image_idx].data(), bp->intrinsics[im.camera_id].data(),
                              scene->points[o.point_idx].xyz.data());
    bp->image_used[o.image_idx] = 1;
    bp->cameras_used.insert(im.camera_id);
  }
}

int AddControlPoints(const Scene& scene, BundleProblem* bp, ceres::Problem* problem) {
  const int n_images = static_cast<int>(scene.images.size());
  int num_control_points = 0;
  // Their given position with its sigma, seen by the active images
  // (checkpoints stay out: they are only evaluated).
  bp->gcp_xyz.assign(scene.control_points.size(), Eigen::Vector3d::Zero());
  for (size_t c = 0; c < scene.control_points.size(); ++c) {
    const ControlPoint& cp = scene.control_points[c];
    if (cp.checkpoint) continue;
    bp->gcp_xyz[c] = cp.position_in_world;
    int seen = 0;
    for (const ControlPoint::Observation& o : cp.observations) {
      if (o.image_idx < 0 || o.image_idx >= n_images || !bp->image_used[o.image_idx]) continue;
      const Image& im = scene.images[o.image_idx];
      const Camera& cam = scene.cameras.at(im.camera_id);
      problem->AddResidualBlock(ReprojectionCost::Create(o.pixel, cam.distortion, cam.fy / cam.fx,
                                                         cam.coeffs[2], cam.coeffs[3]),
                                // Measured by hand and trusted: no robust loss, which would give up
                                // exactly the GCPs that disagree most with a biased GNSS datum.
                                nullptr, bp->q_cw[o.image_idx].data(),
                                bp->centers[o.image_idx].data(),
                                bp->intrinsics[im.camera_id].data(), bp->gcp_xyz[c].data());
      ++seen;
    }
    if (seen == 0) continue;
    problem->AddResidualBlock(new ceres::AutoDiffCostFunction<PositionPriorCost, 3, 3>(
                                  new PositionPriorCost(cp.position_in_world, cp.sigma_m)),
                              nullptr, bp->gcp_xyz[c].data());
    ++num_control_points;
  }
  return num_control_points;
}

}  // namespace evortho
