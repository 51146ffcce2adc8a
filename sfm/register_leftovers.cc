#include "sfm/register_leftovers.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>

#include <opencv2/calib3d.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "sfm/neighbour_poses.h"

namespace evortho {
namespace {

constexpr const char* kStage = "sfm";

// What the pass needs to know about the model.
struct ModelFacts {
  std::vector<char> registered;
  double ground_low_m = 0, ground_high_m = 0;
  bool has_offset = false;
  Eigen::Vector3d median_offset = Eigen::Vector3d::Zero();  // centre - GNSS
  double offset_rms_m = 0;                     // scatter of the offsets about their median
  std::map<int, Eigen::Vector3d> median_axis;  // per camera
  std::vector<int> neighbour;                  // registered neighbour in time, -1
};

ModelFacts Facts(const LeftoverOptions& o, const LeftoverInputs& in, const Scene& work,
                 const std::vector<char>& active) {
  const int n = static_cast<int>(work.images.size());
  ModelFacts f;
  std::vector<int> per_image(n, 0);
  std::vector<double> heights;
  for (size_t t = 0; t < in.tracks->size(); ++t) {
    const TrackState& s = (*in.states)[t];
    if (!s.valid) continue;
    heights.push_back(s.xyz.z());
    for (size_t k = 0; k < s.kept.size(); ++k) per_image[(*in.tracks)[t][k].image_idx] += s.kept[k];
  }
  f.registered.assign(n, 0);
  for (int i = 0; i < n; ++i) f.registered[i] = active[i] && per_image[i] >= in.min_observations;
  // The relief of the model, with a margin of a few percent of the height.
  std::vector<double> flying;
  std::vector<double> ox, oy, oz;
  std::map<int, std::vector<Eigen::Vector3d>> axes;
  for (int i = 0; i < n; ++i) {
    if (!f.registered[i]) continue;
    const Image& im = work.images[i];
    const Eigen::Vector3d c = CenterInWorld(im.cam_from_world);
    flying.push_back(c.z());
    axes[im.camera_id].push_back(OpticalAxisInWorld(im.cam_from_world));
    if (!im.prior.valid) continue;
    const Eigen::Vector3d o = c - im.prior.position_in_world;
    ox.push_back(o.x());
    oy.push_back(o.y());
    oz.push_back(o.z());
  }
  const double lo = Quantile(heights, 0.02, 0), hi = Quantile(heights, 0.98, 0);
  const double margin = 1.0 + 0.05 * std::max(0.0, Median(flying, hi) - hi);
  f.ground_low_m = lo - margin;
  f.ground_high_m = hi + margin;
  if (!ox.empty()) {
    f.has_offset = true;
    f.median_offset = Eigen::Vector3d(Median(ox), Median(oy), Median(oz));
    double sq = 0;
    for (size_t k = 0; k < ox.size(); ++k)
      sq += (Eigen::Vector3d(ox[k], oy[k], oz[k]) - f.median_offset).squaredNorm();
    f.offset_rms_m = std::sqrt(sq / ox.size());
  }
  for (const auto& [camera, list] : axes) {
    std::vector<double> xs, ys, zs;
    for (const auto& a : list) {
      xs.push_back(a.x());
      ys.push_back(a.y());
      zs.push_back(a.z());
    }
    f.median_axis[camera] = Eigen::Vector3d(Median(xs), Median(ys), Median(zs)).normalized();
  }
  f.neighbour = NearestRegisteredNeighbours(work, f.registered, o.neighbour_max_gap_s);
  return f;
}

PairPrediction Prediction(const Scene& work, int a, const Rigid3d& a_pose, int b,
                          const ModelFacts& f, double band_px) {
  PairPrediction p;
  p.camera_a = &work.cameras.at(work.images[a].camera_id);
  p.camera_b = &work.cameras.at(work.images[b].camera_id);
  p.a_from_world = a_pose;
  p.b_from_world = work.images[b].cam_from_world;
  p.ground_low_m = f.ground_low_m;
  p.ground_high_m = f.ground_high_m;
  p.band_px = band_px;
  return p;
}

// Keypoint -> track of image j (kept observations of valid tracks), -1.
std::vector<int> TrackOfKeypoint(const LeftoverInputs& in, int j) {
  std::vector<int> out((*in.features)[j].size(), -1);
  for (size_t t = 0; t < in.tracks->size(); ++t) {
    const TrackState& s = (*in.states)[t];
    if (!s.valid) continue;
    const Track& track = (*in.tracks)[t];
    for (size_t k = 0; k < track.size(); ++k)
      if (s.kept[k] && track[k].image_idx == j) out[track[k].keypoint_idx] = static_cast<int>(t);
  }
  return out;
}

PairAttempt AttemptOf(int a, int b, const TwoViewGeometry& g, const MatchingOptions& v) {
  PairAttempt at;
  at.image_a = std::min(a, b);
  at.image_b = std::max(a, b);
  at.stage = MatchStage::kModelGuided;
  at.outcome = OutcomeOf(g, v);
  at.num_putative = g.num_putative;
  at.num_inliers = std::max(g.num_homography_inliers, g.num_fundamental_inliers);
  return at;
}

// A geometry for the tracks, with image a < image b as BuildTracks expects
// of MatchPairs' output.
TwoViewGeometry Oriented(TwoViewGeometry g, int a, int b) {
  if (a > b) {
    std::swap(a, b);
    for (auto& m : g.inliers) std::swap(m.first, m.second);
    if (!g.F.empty()) g.F = g.F.t();
    if (!g.H.empty()) g.H = g.H.inv();
  }
  g.image_a = a;
  g.image_b = b;
  return g;
}

struct LeftoverResult {
  bool posed = false;
  Rigid3d pose;
  bool pnp_tried = false;
  bool decided = false;
  UnregisteredReason reason = UnregisteredReason::kPnpFailed;
  std::string detail;
  std::vector<TwoViewGeometry> geometries;
  std::vector<PairAttempt> attempts;
};

// Pose guesses for left-over image i: its model pose when it has one, its
// registered neighbour's, its direct pose shifted like the model.
std::vector<Rigid3d> PoseGuesses(const LeftoverInputs& in, const Scene& work,
                                 const std::vector<char>& active, const ModelFacts& f, int i) {
  std::vector<Rigid3d> guesses;
  if (active[i]) guesses.push_back(work.images[i].cam_from_world);
  if (f.neighbour[i] >= 0) guesses.push_back(PoseFromNeighbour(work, i, f.neighbour[i], nullptr));
  const Image& direct = in.direct->images[i];
  if (direct.HasPose()) {
    Eigen::Vector3d c = CenterInWorld(direct.cam_from_world);
    if (f.has_offset && direct.prior.valid) c = direct.prior.position_in_world + f.median_offset;
    const Eigen::Quaterniond q = direct.cam_from_world.rotation;
    const Rigid3d g(q, -(q * c));
    bool same = false;
    for (const auto& o : guesses)
      same |= RotationAngleDeg(o.rotation, q) < 2 && (CenterInWorld(o) - c).norm() < 1;
    if (!same) guesses.push_back(g);
  }
  return guesses;
}

// Registered images to match left-over image i with: its candidate pairs
// and others the guess predicts to overlap, by overlap, at most max_partners.
std::vector<int> Partners(const LeftoverOptions& o, const GuidedMatchingOptions& guided,
                          const LeftoverInputs& in, const Scene& work, const ModelFacts& f, int i,
                          const Rigid3d& guess) {
  std::set<int> candidates;
  for (const auto& [a, b] : *in.candidate_pairs) {
    if (a == i && f.registered[b]) candidates.insert(b);
    if (b == i && f.registered[a]) candidates.insert(a);
  }
  std::vector<std::pair<double, int>> ranked;
  for (size_t j = 0; j < work.images.size(); ++j) {
    if (!f.registered[j]) continue;
    const PairPrediction p = Prediction(work, i, guess, static_cast<int>(j), f, 0);
    const double overlap = std::max(PredictedOverlap(p), PredictedOverlap(p.Swapped()));
    const bool candidate = candidates.count(static_cast<int>(j)) > 0;
    if (overlap >= guided.min_overlap_fraction || candidate)
      ranked.push_back({overlap + (candidate ? 1.0 : 0.0), static_cast<int>(j)});
  }
  std::sort(ranked.begin(), ranked.end(), [](const auto& x, const auto& y) {
    return x.first != y.first ? x.first > y.first : x.second < y.second;
  });
  std::vector<int> out;
  for (size_t k = 0; k < ranked.size() && static_cast<int>(k) < o.max_partners; ++k)
    out.push_back(ranked[k].second);
  return out;
}

// Does a PnP pose agree with GNSS and with its camera's other axes?
bool Plausible(const LeftoverOptions& o, const Scene& work, const ModelFacts& f, int i,
               const Rigid3d& pose, std::string* why) {
  const Image& im = work.images[i];
  const Eigen::Vector3d c = CenterInWorld(pose);
  if (f.has_offset && im.prior.valid) {
    const double off = (c - im.prior.position_in_world - f.median_offset).norm();
    const double limit = o.max_centre_offset_m + 3 * f.offset_rms_m;
    if (off > limit) {
      *why = Str() << "centre " << off << " m from its shifted GNSS position (limit " << limit
                   << " m)";
      return false;
    }
  }
  if (c.z() <= f.ground_high_m) {
    *why = "centre below the model's ground";
    return false;
  }
  auto axis = f.median_axis.find(im.camera_id);
  if (axis != f.median_axis.end()) {
    const double dev =
        std::acos(std::clamp(OpticalAxisInWorld(pose).dot(axis->second), -1.0, 1.0)) * 180 / M_PI;
    if (dev > o.max_axis_deviation_deg) {
      *why = Str() << "optical axis " << dev << " deg from its camera's median";
      return false;
    }
  }
  return true;
}

LeftoverResult TryLeftover(const LeftoverOptions& o, const GuidedMatchingOptions& guided,
                           const MatchingOptions& verification, const LeftoverInputs& in,
                           const Scene& work, const std::vector<char>& active, const ModelFacts& f,
                           int i) {
  LeftoverResult r;
  auto decide = [&](UnregisteredReason reason, const std::string& detail) {
    r.decided = true;
    r.reason = reason;
    r.detail = detail;
    return r;
  };
  const std::vector<Rigid3d> guesses = PoseGuesses(in, work, active, f, i);
  if (guesses.empty())
    return decide(UnregisteredReason::kNo3dOverlap,
                  "no pose guess (no GNSS neighbour, no direct pose)");
  const std::vector<int> partners = Partners(o, guided, in, work, f, i, guesses.front());
  if (partners.empty())
    return decide(UnregisteredReason::kNo3dOverlap, "no registered image overlaps it");
  const auto& features = *in.features;
  const Camera& camera = work.cameras.at(work.images[i].camera_id);
  std::vector<std::vector<int>> track_of(partners.size());
  for (size_t p = 0; p < partners.size(); ++p) track_of[p] = TrackOfKeypoint(in, partners[p]);
  PnpResult best;
  std::vector<std::array<int, 3>> best_matches;
  int best_correspondences = 0;
  for (size_t g = 0; g < guesses.size() && !best.success; ++g) {
    const double height = CenterInWorld(guesses[g]).z() - f.ground_low_m;
    const double band = PriorBandPx(guided, camera, height);
    // keypoint of i -> (track, partner, its keypoint); a keypoint or track
    // seen twice keeps the first.
    std::map<int, std::array<int, 3>> source;
    std::set<int> used_tracks;
    for (size_t p = 0; p < partners.size(); ++p) {
      const int j = partners[p];
      std::vector<std::pair<int, int>> putative;
      const TwoViewGeometry geo =
          MatchGuided(guided, verification, features[i], features[j],
                      Prediction(work, i, guesses[g], j, f, band), nullptr, &putative);
      r.attempts.push_back(AttemptOf(i, j, geo, verification));
      for (const auto& [ki, kj] : geo.verified() ? geo.inliers : putative) {
        const int t = track_of[p][kj];
        if (t < 0 || source.count(ki) || used_tracks.count(t)) continue;
        source[ki] = {t, static_cast<int>(p), kj};
        used_tracks.insert(t);
      }
    }
    std::vector<Eigen::Vector3d> xs;
    std::vector<Eigen::Vector2d> pixels;
    std::vector<std::array<int, 3>> match_of;  // (keypoint of i, partner, its keypoint)
    for (const auto& [ki, src] : source) {
      xs.push_back((*in.states)[src[0]].xyz);
      pixels.push_back(features[i].keypoints[ki].cast<double>());
      match_of.push_back({ki, src[1], src[2]});
    }
    best_correspondences = std::max(best_correspondences, static_cast<int>(xs.size()));
    if (static_cast<int>(xs.size()) < o.min_pnp_inliers) continue;
    r.pnp_tried = true;
    const std::string& name = work.images[i].name;
    const uint64_t seed = Fnv1a64(name.data(), name.size(), 1469598103934665603ull + xs.size() + g);
    const PnpResult pnp = SolvePnpRansac(o, camera, xs, pixels, seed);
    if (pnp.num_inliers > best.num_inliers || pnp.success) {
      best = pnp;
      best_matches = match_of;
    }
  }
  if (!r.pnp_tried)
    return decide(UnregisteredReason::kNo3dOverlap,
                  Str() << best_correspondences << " 2D-3D correspondences with " << partners.size()
                        << " registered images (PnP needs " << o.min_pnp_inliers << ")");
  if (!best.success)
    return decide(UnregisteredReason::kPnpFailed, Str() << "PnP: " << best.num_inliers
                                                        << " inliers of "
                                                        << best.num_correspondences);
  std::string why;
  if (!Plausible(o, work, f, i, best.cam_from_world, &why))
    return decide(UnregisteredReason::kPnpImplausible,
                  Str() << "PnP: " << best.num_inliers << " inliers, but " << why);
  // Matched again in the narrow bands of the PnP pose; with the PnP
  // inliers (verified by the pose, not per pair), pairs for the tracks.
  r.posed = true;
  r.pose = best.cam_from_world;
  std::vector<std::set<std::pair<int, int>>> kept(partners.size());
  for (int k : best.inliers)
    kept[best_matches[k][1]].insert({best_matches[k][0], best_matches[k][2]});
  int verified = 0;
  for (size_t p = 0; p < partners.size(); ++p) {
    const int j = partners[p];
    TwoViewGeometry geo = MatchGuided(guided, verification, features[i], features[j],
                                      Prediction(work, i, r.pose, j, f, guided.model_band_px));
    r.attempts.push_back(AttemptOf(i, j, geo, verification));
    verified += geo.verified();
    if (geo.verified()) kept[p].insert(geo.inliers.begin(), geo.inliers.end());
    if (kept[p].empty()) continue;
    if (!geo.verified()) geo.model = TwoViewModel::kFundamental;  // consistent with both poses
    geo.inliers.assign(kept[p].begin(), kept[p].end());
    r.geometries.push_back(Oriented(std::move(geo), i, j));
  }
  r.detail = Str() << "PnP: " << best.num_inliers << " inliers of " << best.num_correspondences
                   << ", " << verified << " of " << partners.size()
                   << " pairs verified with its pose";
  return r;
}

// Lost candidate pairs of two registered images, matched in the model's
// narrow bands.
int RematchRegisteredPairs(const GuidedMatchingOptions& guided, const MatchingOptions& verification,
                           const LeftoverInputs& in, const Scene& work, const ModelFacts& f,
                           std::vector<TwoViewGeometry>* geometries, RegistrationLog* log,
                           LeftoverSummary* summary) {
  std::set<std::pair<int, int>> done;
  for (const auto& g : *geometries)
    done.insert({std::min(g.image_a, g.image_b), std::max(g.image_a, g.image_b)});
  for (const auto& at : log->attempts)
    if (at.stage == MatchStage::kModelGuided) done.insert({at.image_a, at.image_b});
  std::vector<std::pair<int, int>> todo;
  std::vector<PairPrediction> predictions;
  for (const auto& [a0, b0] : *in.candidate_pairs) {
    const int a = std::min(a0, b0), b = std::max(a0, b0);
    if (!f.registered[a] || !f.registered[b] || done.count({a, b})) continue;
    const PairPrediction p =
        Prediction(work, a, work.images[a].cam_from_world, b, f, guided.model_band_px);
    if (std::max(PredictedOverlap(p), PredictedOverlap(p.Swapped())) < guided.min_overlap_fraction)
      continue;
    todo.push_back({a, b});
    predictions.push_back(p);
  }
  const int m = static_cast<int>(todo.size());
  std::vector<TwoViewGeometry> results(m);
  const int threads = guided.num_threads > 0 ? guided.num_threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int k = 0; k < m; ++k)
    results[k] = MatchGuided(guided, verification, (*in.features)[todo[k].first],
                             (*in.features)[todo[k].second], predictions[k]);
  int added = 0;
  for (int k = 0; k < m; ++k) {
    log->attempts.push_back(AttemptOf(todo[k].first, todo[k].second, results[k], verification));
    if (!results[k].verified()) continue;
    geometries->push_back(Oriented(std::move(results[k]), todo[k].first, todo[k].second));
    ++added;
  }
  summary->num_pairs_rematched += m;
  summary->num_pairs_recovered += added;
  return added;
}

}  // namespace

bool LeftoverOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "leftover registration: " + m;
    return false;
  };
  if (max_passes < 0) return fail("max_passes must be >= 0");
  if (bundle_rounds < 1 || bundle_rounds_pairs_only < 1)
    return fail("bundle_rounds and bundle_rounds_pairs_only must be >= 1");
  if (max_partners < 1) return fail("max_partners must be >= 1");
  if (!(pnp_threshold_px > 0)) return fail("pnp_threshold_px must be > 0");
  if (!(pnp_confidence > 0 && pnp_confidence < 1)) return fail("pnp_confidence must be in (0, 1)");
  if (pnp_max_iterations < 1) return fail("pnp_max_iterations must be >= 1");
  if (min_pnp_inliers < 6) return fail("min_pnp_inliers must be >= 6");
  if (!(min_pnp_inlier_ratio >= 0 && min_pnp_inlier_ratio <= 1))
    return fail("min_pnp_inlier_ratio must be in [0, 1]");
  if (!(max_centre_offset_m >= 0)) return fail("max_centre_offset_m must be >= 0");
  if (!(neighbour_max_gap_s >= 0)) return fail("neighbour_max_gap_s must be >= 0");
  if (!(max_axis_deviation_deg > 0 && max_axis_deviation_deg <= 180))
    return fail("max_axis_deviation_deg must be in (0, 180]");
  return true;
}

PnpResult SolvePnpRansac(const LeftoverOptions& o, const Camera& camera,
                         const std::vector<Eigen::Vector3d>& xs,
                         const std::vector<Eigen::Vector2d>& pixels, uint64_t seed) {
  EVORTHO_CHECK(xs.size() == pixels.size());
  PnpResult r;
  r.num_correspondences = static_cast<int>(xs.size());
  if (xs.size() < 6) return r;
  // Centred points (conditioning), undistorted pixels of the pinhole K.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& x : xs) mean += x / double(xs.size());
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (size_t k = 0; k < xs.size(); ++k) {
    const Eigen::Vector3d x = xs[k] - mean;
    obj.emplace_back(x.x(), x.y(), x.z());
    const Eigen::Vector3d ray = camera.CamFromImg(pixels[k]);
    img.emplace_back(camera.fx * ray.x() / ray.z() + camera.cx,
                     camera.fy * ray.y() / ray.z() + camera.cy);
  }
  const cv::Mat K =
      (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  cv::UsacParams params;
  params.threshold = o.pnp_threshold_px;
  params.confidence = o.pnp_confidence;
  params.maxIterations = o.pnp_max_iterations;
  params.randomGeneratorState = static_cast<int>(seed & 0x7fffffff);
  cv::Mat rvec, tvec, inliers;
  cv::Mat K_io = K.clone();
  try {
    if (!cv::solvePnPRansac(obj, img, K_io, cv::noArray(), rvec, tvec, inliers, params)) return r;
  } catch (const cv::Exception&) {
    return r;
  }
  auto pose_of = [&]() {
    cv::Mat R;
    cv::Rodrigues(rvec, R);
    Eigen::Matrix3d Re;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) Re(a, b) = R.at<double>(a, b);
    const Eigen::Vector3d t(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
    return Rigid3d(Eigen::Quaterniond(Re), t - Re * mean);
  };
  auto inlier_ids = [&](const Rigid3d& pose) {
    std::vector<int> ids;
    for (size_t k = 0; k < xs.size(); ++k) {
      const Eigen::Vector3d pc = pose * xs[k];
      if (pc.z() > 0 && (camera.ImgFromCam(pc) - pixels[k]).norm() <= o.pnp_threshold_px)
        ids.push_back(static_cast<int>(k));
    }
    return ids;
  };
  rvec.convertTo(rvec, CV_64F);
  tvec.convertTo(tvec, CV_64F);
  std::vector<int> ids = inlier_ids(pose_of());
  if (ids.size() >= 6) {
    // Levenberg-Marquardt on the inliers of the RANSAC pose.
    std::vector<cv::Point3d> o_in;
    std::vector<cv::Point2d> i_in;
    for (int k : ids) {
      o_in.push_back(obj[k]);
      i_in.push_back(img[k]);
    }
    cv::solvePnPRefineLM(o_in, i_in, K, cv::noArray(), rvec, tvec);
    ids = inlier_ids(pose_of());
  }
  r.cam_from_world = pose_of();
  r.num_inliers = static_cast<int>(ids.size());
  r.inliers = ids;
  r.success = r.num_inliers >= o.min_pnp_inliers &&
              r.num_inliers >= o.min_pnp_inlier_ratio * r.num_correspondences;
  return r;
}

int RegisterLeftoversPass(const LeftoverOptions& o, const GuidedMatchingOptions& guided,
                          const MatchingOptions& verification, const LeftoverInputs& in,
                          Scene* work, std::vector<char>* active,
                          std::vector<TwoViewGeometry>* geometries, RegistrationLog* log,
                          LeftoverSummary* summary) {
  std::string err;
  if (!o.Check(&err) || !guided.Check(&err) || !verification.Check(&err)) throw Error(err);
  EVORTHO_CHECK(in.features && in.candidate_pairs && in.direct && in.tracks && in.states);
  Timer timer;
  const ModelFacts f = Facts(o, in, *work, *active);
  GuidedMatchingOptions go = guided;
  if (go.max_descriptor_distance <= 0)
    go.max_descriptor_distance =
        JunkDescriptorDistance(*in.features, *geometries, go.junk_distance_quantile);
  ++summary->passes;
  int added = 0;
  if (o.rematch_registered_pairs)
    added += RematchRegisteredPairs(go, verification, in, *work, f, geometries, log, summary);
  std::vector<int> leftovers;
  for (size_t i = 0; i < work->images.size(); ++i)
    if (!f.registered[i]) leftovers.push_back(static_cast<int>(i));
  if (summary->passes == 1) summary->num_leftovers = static_cast<int>(leftovers.size());
  const int m = static_cast<int>(leftovers.size());
  std::vector<LeftoverResult> results(m);
  const int threads = guided.num_threads > 0 ? guided.num_threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int k = 0; k < m; ++k)
    results[k] = TryLeftover(o, go, verification, in, *work, *active, f, leftovers[k]);
  for (int k = 0; k < m; ++k) {
    const int i = leftovers[k];
    LeftoverResult& r = results[k];
    log->attempts.insert(log->attempts.end(), r.attempts.begin(), r.attempts.end());
    summary->num_pnp_tried += r.pnp_tried;
    if (r.decided) {
      log->Decide(i, r.reason, r.detail);
      LogInfo(kStage, Str() << work->images[i].name << " left over: "
                            << UnregisteredReasonName(r.reason) << " (" << r.detail << ")");
      continue;
    }
    if (!r.posed) continue;
    // Explains it should the rounds still drop it.
    log->Decide(i, UnregisteredReason::kTooFewObservations, "posed by " + r.detail);
    work->images[i].cam_from_world = r.pose;
    (*active)[i] = 1;
    ++summary->num_registered_by_pnp;
    added += static_cast<int>(r.geometries.size());
    for (auto& g : r.geometries) geometries->push_back(std::move(g));
    LogInfo(kStage, Str() << work->images[i].name << " registered by " << r.detail);
  }
  summary->seconds += timer.ElapsedSeconds();
  LogInfo(kStage, Str() << "leftover pass " << summary->passes << ": " << m << " images left over, "
                        << summary->num_registered_by_pnp << " posed by PnP so far, "
                        << summary->num_pairs_recovered << " of " << summary->num_pairs_rematched
                        << " lost pairs of registered images recovered, " << added
                        << " pairs added, " << timer.ElapsedSeconds() << " s");
  return added;
}

}  // namespace evortho
