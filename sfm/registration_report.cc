#include "sfm/registration_report.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/logging.h"

namespace evortho {

std::string MatchStageName(MatchStage stage) {
  switch (stage) {
    case MatchStage::kUnguided:
      return "unguided";
    case MatchStage::kPriorGuided:
      return "guided by direct poses";
    case MatchStage::kModelGuided:
      return "guided by the model";
  }
  return "?";
}

std::string PairOutcomeName(PairOutcome outcome) {
  switch (outcome) {
    case PairOutcome::kVerified:
      return "verified";
    case PairOutcome::kNoPredictedOverlap:
      return "no predicted overlap";
    case PairOutcome::kTooFewPutative:
      return "too few putative matches";
    case PairOutcome::kFailedVerification:
      return "failed verification";
  }
  return "?";
}

std::string UnregisteredReasonName(UnregisteredReason reason) {
  switch (reason) {
    case UnregisteredReason::kNoFeatures:
      return "no features";
    case UnregisteredReason::kNoCandidatePairs:
      return "no candidate pairs";
    case UnregisteredReason::kNoVerifiedPair:
      return "no verified pair";
    case UnregisteredReason::kSmallComponent:
      return "small component";
    case UnregisteredReason::kTooFewObservations:
      return "too few observations";
    case UnregisteredReason::kNo3dOverlap:
      return "no 3D overlap";
    case UnregisteredReason::kPnpFailed:
      return "PnP failed";
    case UnregisteredReason::kPnpImplausible:
      return "PnP pose implausible";
    case UnregisteredReason::kComponentDropped:
      return "component dropped";
    case UnregisteredReason::kAxisOutlier:
      return "optical axis outlier";
  }
  return "?";
}

double OverlapWithImages(const Scene& scene, int i, const std::vector<char>& others,
                         double ground_up_m) {
  const Image& im = scene.images[i];
  const Camera& cam = scene.cameras.at(im.camera_id);
  const Eigen::Vector3d c = CenterInWorld(im.cam_from_world);
  if (!(c.z() > ground_up_m)) return 0;
  const Eigen::Quaterniond world_from_cam = im.cam_from_world.rotation.conjugate();
  constexpr int kGrid = 9;
  int inside = 0;
  for (int gy = 0; gy < kGrid; ++gy)
    for (int gx = 0; gx < kGrid; ++gx) {
      const Eigen::Vector2d x((cam.width - 1) * (gx + 0.5) / kGrid,
                              (cam.height - 1) * (gy + 0.5) / kGrid);
      const Eigen::Vector3d d = world_from_cam * cam.CamFromImg(x);
      if (d.z() > -1e-6) continue;
      const Eigen::Vector3d X = c + (ground_up_m - c.z()) / d.z() * d;
      for (size_t j = 0; j < scene.images.size(); ++j) {
        if (!others[j] || static_cast<int>(j) == i) continue;
        const Image& o = scene.images[j];
        const Camera& co = scene.cameras.at(o.camera_id);
        const Eigen::Vector3d pc = o.cam_from_world * X;
        if (pc.z() <= 1e-6) continue;
        const Eigen::Vector2d y = co.ImgFromCam(pc);
        if (y.x() >= 0 && y.y() >= 0 && y.x() <= co.width - 1 && y.y() <= co.height - 1) {
          ++inside;
          break;
        }
      }
    }
  return double(inside) / (kGrid * kGrid);
}

std::vector<UnregisteredImage> ExplainUnregistered(const ExplainInputs& in) {
  EVORTHO_CHECK(in.scene && in.registered && in.initialized && in.num_keypoints &&
                in.candidate_pairs && in.log);
  const Scene& scene = *in.scene;
  const int n = static_cast<int>(scene.images.size());
  std::vector<int> num_candidates(n, 0);
  for (const auto& [a, b] : *in.candidate_pairs) {
    ++num_candidates[a];
    ++num_candidates[b];
  }
  std::vector<UnregisteredImage> out;
  for (int i = 0; i < n; ++i) {
    if ((*in.registered)[i]) continue;
    UnregisteredImage u;
    u.name = scene.images[i].name;
    int verified = 0, best_inliers = 0;
    std::map<PairOutcome, int> by_outcome;
    for (const PairAttempt& at : in.log->attempts) {
      if (at.image_a != i && at.image_b != i) continue;
      const int other = at.image_a == i ? at.image_b : at.image_a;
      u.pairs.push_back(
          {scene.images[other].name, at.stage, at.outcome, at.num_putative, at.num_inliers});
      verified += at.outcome == PairOutcome::kVerified;
      best_inliers = std::max(best_inliers, at.num_inliers);
      ++by_outcome[at.outcome];
    }
    std::string tally;
    for (const auto& [outcome, count] : by_outcome)
      tally += Str() << (tally.empty() ? "" : ", ") << count << " " << PairOutcomeName(outcome);
    const std::string pairs_line = Str() << num_candidates[i] << " candidate pairs; "
                                         << u.pairs.size() << " attempts (" << tally << "), best "
                                         << best_inliers << " inliers";
    auto decided = in.log->decided.find(i);
    if (decided != in.log->decided.end()) {
      u.reason = decided->second.first;
      u.detail = decided->second.second + "; " + pairs_line;
    } else if ((*in.num_keypoints)[i] < in.min_keypoints) {
      u.reason = UnregisteredReason::kNoFeatures;
      u.detail = Str() << (*in.num_keypoints)[i] << " keypoints";
    } else if (num_candidates[i] == 0) {
      u.reason = UnregisteredReason::kNoCandidatePairs;
      u.detail = "pair selection found no neighbour";
    } else if (verified == 0) {
      u.reason = UnregisteredReason::kNoVerifiedPair;
      u.detail = pairs_line;
    } else if (!(*in.initialized)[i]) {
      u.reason = UnregisteredReason::kSmallComponent;
      u.detail = Str() << verified << " verified pairs, in a component too small to place; "
                       << pairs_line;
    } else {
      u.reason = UnregisteredReason::kTooFewObservations;
      u.detail = pairs_line;
    }
    if (scene.images[i].HasPose())
      u.overlap_with_registered = OverlapWithImages(scene, i, *in.registered, in.ground_up_m);
    const std::string line = Str()
                             << u.name << " not registered: " << UnregisteredReasonName(u.reason)
                             << " (" << u.detail << ")";
    if (u.overlap_with_registered >= in.overlap_warning_fraction)
      LogWarning("sfm", Str() << line << "; registered images see "
                              << std::lround(100 * u.overlap_with_registered) << " % of it");
    else
      LogInfo("sfm", line);
    out.push_back(std::move(u));
  }
  return out;
}

}  // namespace evortho
