#include "sfm/stage_keys.h"

#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "io/stage_cache.h"
#include "sfm/reconstruction.h"

namespace evortho {
namespace {

// Bumped when a stage's algorithm changes what it computes from the same
// inputs and options (older caches are then stale).
constexpr uint64_t kAlgorithmVersion = 1;

// Every field of the option structs (generated from the headers, then
// kept by hand: a new field must be added here; thread counts left out).
void Key(CacheKeyBuilder* k, const FeatureOptions& o);
void Key(CacheKeyBuilder* k, const PairSelectionOptions& o);
void Key(CacheKeyBuilder* k, const MatchingOptions& o);
void Key(CacheKeyBuilder* k, const GuidedMatchingOptions& o);
void Key(CacheKeyBuilder* k, const TrackOptions& o);
void Key(CacheKeyBuilder* k, const InitializationOptions& o);
void Key(CacheKeyBuilder* k, const GivenAttitudeOptions& o);
void Key(CacheKeyBuilder* k, const RelativeRotationOptions& o);
void Key(CacheKeyBuilder* k, const RotationAveragingOptions& o);
void Key(CacheKeyBuilder* k, const TriangulationOptions& o);
void Key(CacheKeyBuilder* k, const BundleAdjustmentOptions& o);
void Key(CacheKeyBuilder* k, const LeftoverOptions& o);
void Key(CacheKeyBuilder* k, const GnssNoiseOptions& o);
void Key(CacheKeyBuilder* k, const DatumUncertaintyOptions& o);
void Key(CacheKeyBuilder* k, const DirectGeorefOptions& o);
void Key(CacheKeyBuilder* k, const SfmOptions& o);
void Key(CacheKeyBuilder* k, const Camera& c);
void Key(CacheKeyBuilder* k, const Geodetic& g);
void Key(CacheKeyBuilder* k, const Rigid3d& r);
void Key(CacheKeyBuilder* k, const Eigen::Vector3d& v);

template <typename T, typename = std::enable_if_t<std::is_arithmetic_v<T> || std::is_enum_v<T>>>
void Key(CacheKeyBuilder* k, T v) {
  k->Add(v);
}
void Key(CacheKeyBuilder* k, const std::string& s) { k->Add(s); }
template <typename T>
void Key(CacheKeyBuilder* k, const std::vector<T>& v) {
  k->Add(v.size());
  for (const auto& x : v) Key(k, x);
}
template <typename T>
void Key(CacheKeyBuilder* k, const std::set<T>& v) {
  k->Add(v.size());
  for (const auto& x : v) Key(k, x);
}
template <typename T>
void Key(CacheKeyBuilder* k, const std::optional<T>& v) {
  k->Add(v.has_value());
  if (v) Key(k, *v);
}
void Key(CacheKeyBuilder* k, const Eigen::Vector3d& v) {
  for (int i = 0; i < 3; ++i) k->Add(v[i]);
}
void Key(CacheKeyBuilder* k, const Eigen::Vector2d& v) {
  for (int i = 0; i < 2; ++i) k->Add(v[i]);
}
template <typename K, typename V>
void Key(CacheKeyBuilder* k, const std::map<K, V>& m) {
  k->Add(m.size());
  for (const auto& [key, value] : m) {
    Key(k, key);
    Key(k, value);
  }
}

void Key(CacheKeyBuilder* k, const FeatureOptions& o) {  // sfm/features.h
  Key(k, o.type);                                        // FeatureType
  Key(k, o.root_sift);                                   // bool
  Key(k, o.features_per_megapixel);                      // double
  Key(k, o.min_features);                                // int
  Key(k, o.max_features);                                // int
  Key(k, o.working_megapixels);                          // double
  Key(k, o.max_image_size_px);                           // int
  Key(k, o.contrast);                                    // ContrastNormalization
  Key(k, o.stretch_low_percent);                         // double
  Key(k, o.stretch_high_percent);                        // double
  Key(k, o.clahe_clip_limit);                            // double
  Key(k, o.clahe_tile_grid);                             // int
  Key(k, o.sift_contrast_threshold);                     // double
  Key(k, o.sift_edge_threshold);                         // double
  Key(k, o.sift_octave_layers);                          // int
  Key(k, o.sift_sigma);                                  // double
  Key(k, o.orb_scale_factor);                            // double
  Key(k, o.orb_levels);                                  // int
  Key(k, o.orb_fast_threshold);                          // int
  Key(k, o.akaze_threshold);                             // double
}

void Key(CacheKeyBuilder* k, const PairSelectionOptions& o) {  // sfm/pair_selection.h
  Key(k, o.num_neighbors);                                     // int
  Key(k, o.max_distance_m);                                    // double
  Key(k, o.num_sequential);                                    // int
}

void Key(CacheKeyBuilder* k, const MatchingOptions& o) {  // sfm/matching.h
  Key(k, o.ratio);                                        // double
  Key(k, o.mutual_check);                                 // bool
  Key(k, o.kd_trees);                                     // int
  Key(k, o.lsh_tables);                                   // int
  Key(k, o.lsh_key_bits);                                 // int
  Key(k, o.lsh_probe_level);                              // int
  Key(k, o.min_checks);                                   // int
  Key(k, o.checks_per_1000_descriptors);                  // double
  Key(k, o.brute_force);                                  // bool
  Key(k, o.ransac_method);                                // int
  Key(k, o.ransac_threshold_px);                          // double
  Key(k, o.ransac_confidence);                            // double
  Key(k, o.ransac_max_iterations);                        // int
  Key(k, o.min_inliers);                                  // int
  Key(k, o.min_inlier_ratio);                             // double
}

void Key(CacheKeyBuilder* k, const GuidedMatchingOptions& o) {  // sfm/guided_matching.h
  Key(k, o.ratio);                                              // double
  Key(k, o.mutual_check);                                       // bool
  Key(k, o.model_band_px);                                      // double
  Key(k, o.prior_position_sigma_m);                             // double
  Key(k, o.prior_attitude_sigma_deg);                           // double
  Key(k, o.prior_num_sigmas);                                   // double
  Key(k, o.max_band_fraction);                                  // double
  Key(k, o.prior_relief_fraction);                              // double
  Key(k, o.coarse_band_px);                                     // double
  Key(k, o.coarse_max_keypoints);                               // int
  Key(k, o.fine_band_px);                                       // double
  Key(k, o.ratio_min_radius_px);                                // double
  Key(k, o.max_descriptor_distance);                            // double
  Key(k, o.junk_distance_quantile);                             // double
  Key(k, o.min_overlap_fraction);                               // double
}

void Key(CacheKeyBuilder* k, const TrackOptions& o) {  // sfm/tracks.h
  Key(k, o.min_length);                                // int
}

void Key(CacheKeyBuilder* k, const InitializationOptions& o) {  // sfm/initialization.h
  Key(k, o.max_matches_per_pair);                               // int
  Key(k, o.gnss_sigma_m);                                       // double
  Key(k, o.irls_iterations);                                    // int
  Key(k, o.huber_k);                                            // double
  Key(k, o.min_component_size);                                 // int
  Key(k, o.anchor_to_gnss);                                     // bool
  Key(k, o.anchor_tilt_deg);                                    // double
  Key(k, o.min_anchor_sigma_m);                                 // double
  Key(k, o.max_pair_residual_sigmas);                           // double
  Key(k, o.min_pair_residual_fraction);                         // double
}

void Key(CacheKeyBuilder* k, const GivenAttitudeOptions& o) {  // sfm/given_attitudes.h
  Key(k, o.use);                                               // bool
  Key(k, o.max_heading_difference_deg);                        // double
  Key(k, o.max_tilt_from_nadir_deg);                           // double
  Key(k, o.keep_given_heading);                                // bool
}

void Key(CacheKeyBuilder* k, const RelativeRotationOptions& o) {  // sfm/rotation_averaging.h
  Key(k, o.min_inliers);                                          // int
  Key(k, o.min_baseline_ratio);                                   // double
  Key(k, o.homography_inlier_fraction);                           // double
  Key(k, o.ransac_threshold_px);                                  // double
  Key(k, o.ransac_confidence);                                    // double
}

void Key(CacheKeyBuilder* k, const RotationAveragingOptions& o) {  // sfm/rotation_averaging.h
  Key(k, o.relative);                                              // RelativeRotationOptions
  Key(k, o.loss_scale_deg);                                        // double
  Key(k, o.prior_sigma_deg);                                       // double
  Key(k, o.max_weight_ratio);                                      // double
  Key(k, o.max_residual_deg);                                      // double
  Key(k, o.max_rounds);                                            // int
  Key(k, o.hold_given_attitudes);                                  // bool
  Key(k, o.level_with_ground_normals);                             // bool
  Key(k, o.min_level_pairs);                                       // int
  Key(k, o.keep_principal_ground_point);                           // bool
  Key(k, o.max_iterations);                                        // int
}

void Key(CacheKeyBuilder* k, const TriangulationOptions& o) {  // sfm/triangulation.h
  Key(k, o.min_angle_deg);                                     // double
  Key(k, o.max_error_px);                                      // double
}

void Key(CacheKeyBuilder* k, const BundleAdjustmentOptions& o) {  // sfm/bundle_adjustment.h
  Key(k, o.loss);                                                 // RobustLoss
  Key(k, o.loss_scale_px);                                        // double
  Key(k, o.reprojection_sigma_px);                                // double
  Key(k, o.use_gnss_prior);                                       // bool
  Key(k, o.gnss_sigma_m);                                         // double
  Key(k, o.gnss_sigma_v_m);                                       // double
  Key(k, o.gnss_min_sigma_m);                                     // Eigen::Vector3d
  Key(k, o.gnss_bias_knot_s);                                     // double
  Key(k, o.gnss_bias_fraction);                                   // double
  Key(k, o.gnss_bias_tau_s);                                      // double
  Key(k, o.gnss_bias_scale_sigma);                                // double
  Key(k, o.optical_axis_priors);                                  // std::map<int, Eigen::Vector3d>
  Key(k, o.optical_axis_prior_sigma_deg);                         // double
  Key(k, o.use_range_prior);                                      // bool
  Key(k, o.use_relative_altitude);                                // bool
  Key(k, o.relative_altitude_sigma_m);                            // double
  Key(k, o.relative_altitude_offset_sigma_m);                     // double
  Key(k, o.ground_up_m);                                          // std::optional<double>
  Key(k, o.ground_up_sigma_m);                                    // double
  Key(k, o.ground_points_per_image);                              // int
  Key(k, o.ground_point_radius);                                  // double
  Key(k, o.height_loss_scale);                                    // double
  Key(k, o.gnss_loss);                                            // RobustLoss
  Key(k, o.gnss_loss_scale);                                      // double
  Key(k, o.gauge_sigma_m);                                        // double
  Key(k, o.refine_poses);                                         // bool
  Key(k, o.refine_points);                                        // bool
  Key(k, o.refine_focal);                                         // bool
  Key(k, o.refine_principal_point);                               // bool
  Key(k, o.refine_distortion);                                    // bool
  Key(k, o.calibrated_camera_ids);                                // std::set<int>
  Key(k, o.refine_calibrated_principal_point);                    // bool
  Key(k, o.focal_prior_sigma_rel);                                // double
  Key(k, o.principal_point_prior_sigma_rel);                      // double
  Key(k, o.distortion_prior_sigma);                               // double
  Key(k, o.max_iterations);                                       // int
  Key(k, o.function_tolerance);                                   // double
}

void Key(CacheKeyBuilder* k, const LeftoverOptions& o) {  // sfm/register_leftovers.h
  Key(k, o.max_passes);                                   // int
  Key(k, o.bundle_rounds);                                // int
  Key(k, o.bundle_rounds_pairs_only);                     // int
  Key(k, o.rematch_registered_pairs);                     // bool
  Key(k, o.max_partners);                                 // int
  Key(k, o.neighbour_max_gap_s);                          // double
  Key(k, o.pnp_threshold_px);                             // double
  Key(k, o.pnp_confidence);                               // double
  Key(k, o.pnp_max_iterations);                           // int
  Key(k, o.min_pnp_inliers);                              // int
  Key(k, o.min_pnp_inlier_ratio);                         // double
  Key(k, o.max_centre_offset_m);                          // double
  Key(k, o.max_axis_deviation_deg);                       // double
}

void Key(CacheKeyBuilder* k, const GnssNoiseOptions& o) {  // sfm/gnss_noise.h
  Key(k, o.window);                                        // int
  Key(k, o.min_fits);                                      // int
  Key(k, o.floor_m);                                       // double
}

void Key(CacheKeyBuilder* k, const DatumUncertaintyOptions& o) {  // sfm/datum_uncertainty.h
  Key(k, o.orange_scale_sigma);                                   // double
  Key(k, o.red_scale_sigma);                                      // double
}

void Key(CacheKeyBuilder* k, const DirectGeorefOptions& o) {  // sfm/direct_georeferencing.h
  Key(k, o.ground_alt_m);                                     // std::optional<double>
  Key(k, o.use_image_motion);                                 // bool
  Key(k, o.motion_image_size_px);                             // int
  Key(k, o.pair_neighbours);                                  // int
  Key(k, o.max_pair_baseline_m);                              // double
  Key(k, o.min_pair_baseline_m);                              // double
  Key(k, o.smoothing_window_s);                               // double
  Key(k, o.min_noise_to_smooth_m);                            // double
  Key(k, o.smooth_positions);                                 // bool
  Key(k, o.pair_rotation_sigma_deg);                          // double
  Key(k, o.min_translation_over_zoom);                        // double
  Key(k, o.use_image_motion_heights);                         // bool
  Key(k, o.height_window_s);                                  // double
  Key(k, o.height_check_sigmas);                              // double
  Key(k, o.gnss_sigma_v_m);                                   // double
  Key(k, o.range_sigma_m);                                    // double
  Key(k, o.max_vertical_speed_mps);                           // double
  Key(k, o.vertical_speed_window_s);                          // double
  Key(k, o.fallback_agl_m);                                   // double
}

// Stage 3a's options: only when it runs (they change the direct poses,
// hence the guided matches and everything after).
void KeyDirect(CacheKeyBuilder* k, const SfmOptions& o) {
  Key(k, o.direct_from_matches);
  if (o.direct_from_matches) Key(k, o.direct);
}

void Key(CacheKeyBuilder* k, const SfmOptions& o) {  // sfm/reconstruction.h
  KeyDirect(k, o);
  Key(k, o.features);                        // FeatureOptions
  Key(k, o.pairs);                           // PairSelectionOptions
  Key(k, o.matching);                        // MatchingOptions
  Key(k, o.guided_prior_matching);           // bool
  Key(k, o.guided);                          // GuidedMatchingOptions
  Key(k, o.tracks);                          // TrackOptions
  Key(k, o.init);                            // InitializationOptions
  Key(k, o.given_attitudes);                 // GivenAttitudeOptions
  Key(k, o.refine_rotations);                // bool
  Key(k, o.rotation_averaging);              // RotationAveragingOptions
  Key(k, o.triangulation);                   // TriangulationOptions
  Key(k, o.bundle);                          // BundleAdjustmentOptions
  Key(k, o.leftovers);                       // LeftoverOptions
  Key(k, o.round_thresholds_px);             // std::vector<double>
  Key(k, o.refine_intrinsics_from_round);    // int
  Key(k, o.refine_calibrated_intrinsics);    // bool
  Key(k, o.early_round_max_iterations);      // int
  Key(k, o.early_round_function_tolerance);  // double
  Key(k, o.estimate_gnss_sigma);             // bool
  Key(k, o.estimate_gnss_noise_from_track);  // bool
  Key(k, o.gnss_noise);                      // GnssNoiseOptions
  Key(k, o.datum);                           // DatumUncertaintyOptions
  Key(k, o.estimate_reprojection_sigma);     // bool
  Key(k, o.min_reprojection_sigma_px);       // double
  Key(k, o.max_reprojection_sigma_px);       // double
  Key(k, o.min_observations_per_image);      // int
  Key(k, o.min_registered_fraction);         // double
  Key(k, o.max_focal_change);                // double
  Key(k, o.max_gnss_misfit_factor);          // double
  Key(k, o.max_gnss_misfit_offset_m);        // double
  Key(k, o.max_attitude_change_deg);         // double
  Key(k, o.max_axis_deviation_deg);          // double
  Key(k, o.drop_unregistered);               // bool
  Key(k, o.neighbour_pose_max_gap_s);        // double
}

void Key(CacheKeyBuilder* k, const Camera& c) {
  Key(k, c.camera_id);
  Key(k, c.width);
  Key(k, c.height);
  for (double v : {c.fx, c.fy, c.cx, c.cy}) Key(k, v);
  Key(k, c.distortion);
  for (double v : c.coeffs) Key(k, v);
}

void Key(CacheKeyBuilder* k, const Geodetic& g) {
  for (double v : {g.lat_deg, g.lon_deg, g.alt_m}) Key(k, v);
}

void Key(CacheKeyBuilder* k, const Rigid3d& r) {
  for (double v : r.rotation.coeffs()) Key(k, v);
  Key(k, r.translation);
}

// What SfM reads of the scene: each image's feature key, priors and
// initial pose, the cameras, points, ground height and control points.
void SceneKey(CacheKeyBuilder* k, const FeatureOptions& features, const Scene& s) {
  Key(k, s.site.valid());
  if (s.site.valid()) Key(k, s.site.origin());
  Key(k, s.cameras);
  Key(k, s.calibrated_camera_ids);
  Key(k, s.images.size());
  for (const Image& im : s.images) {
    Key(k, ImageFeatureCacheKey(features, im));
    Key(k, im.image_id);
    Key(k, im.camera_id);
    Key(k, im.name);
    Key(k, im.t_s);
    Key(k, im.prior.valid);
    Key(k, im.prior.geodetic);
    Key(k, im.prior.position_in_world);
    Key(k, im.prior.sigma_m);
    Key(k, im.prior.relative_altitude_m);
    Key(k, im.attitude.has_value());
    if (im.attitude)
      for (double v : {im.attitude->yaw_deg, im.attitude->pitch_deg, im.attitude->roll_deg})
        Key(k, v);
    Key(k, im.range_m);
    Key(k, im.range_sigma_m);
    Key(k, im.cam_from_world);
    Key(k, im.pose_source);
  }
  Key(k, s.points.size());
  for (const Point3D& p : s.points) Key(k, p.xyz);
  Key(k, s.ground_up_m);
  Key(k, s.control_points.size());
  for (const ControlPoint& c : s.control_points) {
    Key(k, c.name);
    Key(k, c.position_in_world);
    Key(k, c.sigma_m);
    Key(k, c.checkpoint);
    Key(k, c.observations.size());
    for (const auto& o : c.observations) {
      Key(k, o.image_idx);
      Key(k, o.pixel);
    }
  }
}

}  // namespace

uint64_t MatchStageKey(const SfmOptions& options, const Scene& scene) {
  CacheKeyBuilder k;
  Key(&k, std::string("matches"));
  Key(&k, kAlgorithmVersion);
  SceneKey(&k, options.features, scene);
  Key(&k, options.features);
  Key(&k, options.pairs);
  Key(&k, options.matching);
  Key(&k, options.guided_prior_matching);
  Key(&k, options.guided);
  KeyDirect(&k, options);
  return k.value();
}

uint64_t SfmResultKey(const SfmOptions& options, const Scene& scene) {
  CacheKeyBuilder k;
  Key(&k, std::string("sfm"));
  Key(&k, kAlgorithmVersion);
  SceneKey(&k, options.features, scene);
  Key(&k, options);
  return k.value();
}

}  // namespace evortho
