#include "sfm/round_options.h"

#include <algorithm>
#include <cmath>

#include "core/logging.h"

namespace evortho {
namespace {

constexpr const char* kStage = "sfm";

}  // namespace

GnssNoiseEstimate WeighGnssFromTrack(const SfmOptions& options, const Scene& work,
                                     BundleAdjustmentOptions* ba_options) {
  BundleAdjustmentOptions& ba = *ba_options;
  if (options.estimate_gnss_noise_from_track && ba.use_gnss_prior) {
    const GnssNoiseEstimate ge = EstimateGnssNoise(options.gnss_noise, work);
    if (ge.valid && 2 * ge.images_with_claimed_accuracy < ge.images_with_gnss) {
      const double f = GnssWhiteFraction(ba);
      ba.gnss_sigma_m = ge.sigma_h_m / f;
      ba.gnss_sigma_v_m = ge.sigma_v_m / f;
      LogInfo(kStage, Str() << ge.BriefReport() << ": positions without accuracy get "
                            << ba.gnss_sigma_m << " m horizontal, " << ba.gnss_sigma_v_m
                            << " m vertical");
      return ge;
    }
  }
  return GnssNoiseEstimate();
}

BundleAdjustmentOptions RoundOptions(const SfmOptions& options,
                                     const BundleAdjustmentOptions& carried, int r,
                                     const std::set<int>& calibrated_camera_ids) {
  BundleAdjustmentOptions ba = carried;
  const int num_rounds = static_cast<int>(options.round_thresholds_px.size());
  const double threshold = options.round_thresholds_px[r];
  const bool intrinsics = r >= options.refine_intrinsics_from_round;
  ba.refine_focal = options.bundle.refine_focal && intrinsics;
  ba.refine_principal_point = options.bundle.refine_principal_point && intrinsics;
  ba.refine_distortion = options.bundle.refine_distortion && intrinsics;
  if (!options.refine_calibrated_intrinsics)
    ba.calibrated_camera_ids.insert(calibrated_camera_ids.begin(), calibrated_camera_ids.end());
  ba.loss_scale_px = std::max(options.bundle.loss_scale_px, threshold / 8.0);
  ba.max_iterations = r + 1 < num_rounds ? std::min(options.early_round_max_iterations,
                                                    options.bundle.max_iterations)
                                         : options.bundle.max_iterations;
  ba.function_tolerance = r + 1 < num_rounds ? std::max(options.early_round_function_tolerance,
                                                        options.bundle.function_tolerance)
                                             : options.bundle.function_tolerance;
  return ba;
}

int GnssMisfitRms(const Scene& work, const std::vector<char>& active, Eigen::Vector3d* rms) {
  Eigen::Vector3d sq = Eigen::Vector3d::Zero();
  int count = 0;
  for (size_t i = 0; i < work.images.size(); ++i) {
    const auto& p = work.images[i].prior;
    if (!active[i] || !p.valid || !p.position_in_world.allFinite()) continue;
    sq += (CenterInWorld(work.images[i].cam_from_world) - p.position_in_world).cwiseAbs2();
    ++count;
  }
  *rms = count ? Eigen::Vector3d((sq / count).cwiseSqrt()) : Eigen::Vector3d::Zero();
  return count;
}

void UpdateRoundWeights(const SfmOptions& options, int r, const BundleAdjustmentSummary& bs,
                        const Scene& work, const std::vector<char>& active,
                        BundleAdjustmentOptions* ba_options) {
  BundleAdjustmentOptions& ba = *ba_options;
  if (options.estimate_reprojection_sigma && bs.final_sigma_px > 0) {
    ba.reprojection_sigma_px = std::clamp(bs.final_sigma_px, options.min_reprojection_sigma_px,
                                          options.max_reprojection_sigma_px);
    LogDebug(kStage, Str() << "round " << r + 1 << ": image coordinate sigma "
                           << ba.reprojection_sigma_px << " px for the next round");
  }
  if (options.estimate_gnss_sigma && ba.use_gnss_prior) {
    Eigen::Vector3d rms;
    if (GnssMisfitRms(work, active, &rms) >= 3) {
      const double h = std::sqrt(0.5 * (rms.x() * rms.x() + rms.y() * rms.y()));
      ba.gnss_min_sigma_m =
          options.bundle.gnss_min_sigma_m.cwiseMax(Eigen::Vector3d(h, h, rms.z()));
    }
  }
}

}  // namespace evortho
