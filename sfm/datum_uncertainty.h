// How well the map's datum is fixed (issue 15 item 3): the images fix the
// block's shape; its position, height and scale come from the camera
// position priors and the camera-to-ground priors. Under the adjustment's
// own GNSS error model (white part sigma_w per fix, a bias of sigma_b that
// is first-order Gauss-Markov in time with correlation time tau, so
// rho_ij = exp(-|t_i - t_j| / tau)), the least-squares scale and shift of
// the fixes against the block have, with d_i the horizontal offsets of the
// fixes from their centroid and D = sum |d_i|^2:
//   scale      var = (sigma_w^2 D + sigma_b^2 sum_ij rho_ij d_i.d_j) / D^2
//   position   var = sigma_w^2 / N + sigma_b^2 sum_ij rho_ij / N^2
// (without image times all fixes share one bias). A distance d from the
// camera to the ground measured with sigma s gives the scale to s / d
// (range finder; relative altitude with its flight offset; a given ground
// height against the GNSS heights); independent sources combine as
// 1 / var = sum 1 / var_k. The ground height combines the vertical position
// with the scale times the flying height. Figures are 1 sigma; 95 %
// horizontal = 2.45 sigma (2D normal). Calibrated against the true error
// over seeds in tests/sfm/height_priors_test.cc.
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"
#include "sfm/bundle_adjustment.h"

namespace evortho {

enum class DatumCheck { kGood, kOrange, kRed };
const char* DatumCheckName(DatumCheck check);  // "good", "orange", "red"

struct DatumUncertainty {
  bool valid = false;
  int fixes = 0;
  int bias_periods = 0;  // flight duration in correlation times, rounded up
  double sigma_white_h_m = 0, sigma_bias_h_m = 0;  // the model used
  double sigma_white_v_m = 0, sigma_bias_v_m = 0;
  double scale_sigma = 0;  // relative (0.01 = 1 %), all sources
  // The scale sigma each source alone would give (0 = source absent):
  // GNSS layout, range finder, relative altitude, known ground height.
  // Independent sources combine as 1 / sigma^2 = sum of 1 / sigma_k^2.
  double scale_sigma_gnss = 0;
  double scale_sigma_range = 0;
  double scale_sigma_relative_altitude = 0;
  double scale_sigma_ground_height = 0;
  int ranged_images = 0;
  double horizontal_sigma_m = 0;       // datum position, per axis
  double height_sigma_m = 0;           // vertical datum
  double ground_height_sigma_m = 0;    // height of the ground under the cameras
  double edge_horizontal_sigma_m = 0;  // at the farthest fix: position + scale
  double horizontal_95_m = 0;          // at the farthest fix, 95 %
  std::string gnss_source;  // "claimed by the receiver", "estimated from the track", "default"
  DatumCheck check = DatumCheck::kGood;
  std::string advice;  // what would tighten it (empty when good)
  std::string BriefReport() const;
  // "GNSS 2.1 %, range finder 0.04 %": what fixed the scale.
  std::string ScaleSourcesBrief() const;
};

struct DatumUncertaintyOptions {
  // Scale sigma above these turns the check orange / red.
  double orange_scale_sigma = 0.01;
  double red_scale_sigma = 0.03;
  bool Check(std::string* error) const;
};

// From the final adjustment's options (sigmas after variance component
// estimation) and the registered images (registered[i] != 0).
DatumUncertainty EstimateDatumUncertainty(const DatumUncertaintyOptions& options,
                                          const BundleAdjustmentOptions& final_bundle,
                                          const Scene& scene, const std::vector<char>& registered,
                                          const std::string& gnss_source);

}  // namespace evortho
