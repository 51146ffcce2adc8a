// How well the GNSS fixes the map's datum (issue 15 item 3): the images fix
// the block's shape; its position, height and scale come from the camera
// position priors. Under the adjustment's own GNSS error model (white part
// sigma_w per fix, a bias of sigma_b held over each correlation time tau)
// the least-squares datum has, with d_i the horizontal offsets of the fixes
// from their centroid, D = sum |d_i|^2 and D_j = sum over bias period j:
//   scale      var = sigma_w^2 / D + sigma_b^2 sum_j |D_j|^2 / D^2
//   position   var = sigma_w^2 / N + sigma_b^2 sum_j n_j^2 / N^2
// and the ground height combines the vertical position with the scale times
// the flying height. Figures are 1 sigma; 95 % horizontal = 2.45 sigma
// (2D normal). The bias periods need image times; without them the whole
// flight is one period (all fixes share one bias).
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
  int bias_periods = 0;
  double sigma_white_h_m = 0, sigma_bias_h_m = 0;  // the model used
  double sigma_white_v_m = 0, sigma_bias_v_m = 0;
  double scale_sigma = 0;            // relative (0.01 = 1 %)
  double horizontal_sigma_m = 0;     // datum position, per axis
  double height_sigma_m = 0;         // vertical datum
  double ground_height_sigma_m = 0;  // height of the ground under the cameras
  double edge_horizontal_sigma_m = 0;  // at the farthest fix: position + scale
  double horizontal_95_m = 0;          // at the farthest fix, 95 %
  std::string gnss_source;  // "claimed by the receiver", "estimated from the track", "default"
  DatumCheck check = DatumCheck::kGood;
  std::string advice;  // what would tighten it (empty when good)
  std::string BriefReport() const;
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
                                          const BundleAdjustmentOptions& final_bundle, const Scene& scene,
                                          const std::vector<char>& registered, const std::string& gnss_source);

}  // namespace evortho
