#include "sfm/adjust_in_rounds.h"

#include "core/logging.h"
#include "sfm/round_options.h"

namespace evortho {

RoundsResult AdjustInRounds(const SfmOptions& options, int first, const RoundInputs& in,
                            Scene* work_scene, TrackModel* model,
                            BundleAdjustmentOptions* ba_options,
                            std::vector<BundleAdjustmentSummary>* rounds) {
  Scene& work = *work_scene;
  BundleAdjustmentOptions& ba = *ba_options;
  const std::vector<char>& active = *in.active;
  const int n = static_cast<int>(work.images.size());
  const int num_rounds = static_cast<int>(options.round_thresholds_px.size());
  RoundsResult result;
  ProgressCounter progress("bundle", num_rounds - first);
  for (int r = first; r < num_rounds; ++r) {
    ThrowIfCancelled();
    const double threshold = options.round_thresholds_px[r];
    TriangulateTracks(options.triangulation, threshold, *in.features, active, &work, model);
    // Images with too few observations sit this round out.
    std::vector<int> per_image(n, 0);
    for (const auto& o : model->observations) ++per_image[o.image_idx];
    std::vector<char> in_ba(n, 0);
    for (int i = 0; i < n; ++i) in_ba[i] = active[i] && per_image[i] >= 6;
    ba = RoundOptions(options, ba, r, work.calibrated_camera_ids);
    BundleAdjustmentSummary bs =
        BundleAdjust(ba, model->observations, in_ba, *in.camera_priors, &work);
    if (!bs.success) {
      result.outcome = RoundsOutcome::kBundleFailed;
      result.message = bs.message;
      return result;
    }
    rounds->push_back(bs);
    for (size_t p = 0; p < work.points.size(); ++p)
      model->states[model->point_track[p]].xyz = work.points[p].xyz;
    UpdateRoundWeights(options, r, bs, work, active, &ba);
    progress.Step();
  }
  progress.Finish();
  // Final model: observations within the last threshold.
  TriangulateTracks(options.triangulation, options.round_thresholds_px.back(), *in.features, active,
                    &work, model);
  return result;
}

}  // namespace evortho
