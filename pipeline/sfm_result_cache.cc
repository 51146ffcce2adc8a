#include "pipeline/sfm_result_cache.h"

#include "core/error.h"

namespace evortho {
namespace {

constexpr char kMagic[9] = "EVSFMRS2";

void PutStrings(const std::vector<std::string>& v, CacheWriter* w) {
  w->Put<uint64_t>(v.size());
  for (const auto& s : v) w->PutString(s);
}

std::vector<std::string> GetStrings(CacheReader* r) {
  const uint64_t n = r->GetCount(sizeof(uint64_t));
  std::vector<std::string> v;
  for (uint64_t i = 0; i < n && r->ok(); ++i) v.push_back(r->GetString());
  return v;
}

void PutReport(const SfmReport& s, CacheWriter* w) {
  w->Put(s.ran);
  w->Put(s.success);
  w->PutString(s.message);
  for (int v :
       {s.num_images, s.num_registered, s.num_neighbour_poses, s.num_axis_outliers, s.num_points,
        s.median_keypoints, s.median_matches, s.num_verified_pairs, s.num_pairs_recovered_by_priors,
        s.num_pairs_tried_by_priors, s.num_pairs_recovered_by_model, s.num_pairs_tried_by_model,
        s.num_registered_by_pnp})
    w->Put<int32_t>(v);
  for (double v :
       {s.rmse_px, s.mean_track_length, s.gnss_rms_h_m, s.gnss_rms_v_m, s.focal_initial_px,
        s.focal_final_px, s.scale_sigma_percent, s.horizontal_sigma_m, s.height_sigma_m,
        s.ground_height_sigma_m, s.horizontal_95_m, s.seconds})
    w->Put(v);
  w->Put(s.datum_valid);
  PutStrings(s.unregistered, w);
  w->Put<uint64_t>(s.unregistered_images.size());
  for (const UnregisteredImage& u : s.unregistered_images) {
    w->PutString(u.name);
    w->Put(u.reason);
    w->PutString(u.detail);
    w->Put(u.overlap_with_registered);
    w->Put<uint64_t>(u.pairs.size());
    for (const auto& p : u.pairs) {
      w->PutString(p.partner);
      w->Put(p.stage);
      w->Put(p.outcome);
      w->Put<int32_t>(p.num_putative);
      w->Put<int32_t>(p.num_inliers);
    }
  }
  PutStrings({s.datum_source, s.scale_sources, s.datum_advice, s.given_attitudes, s.json}, w);
  PutStrings(s.attitude_contradictions, w);
}

SfmReport GetReport(CacheReader* r) {
  SfmReport s;
  s.ran = r->Get<bool>();
  s.success = r->Get<bool>();
  s.message = r->GetString();
  for (int* v :
       {&s.num_images, &s.num_registered, &s.num_neighbour_poses, &s.num_axis_outliers,
        &s.num_points, &s.median_keypoints, &s.median_matches, &s.num_verified_pairs,
        &s.num_pairs_recovered_by_priors, &s.num_pairs_tried_by_priors,
        &s.num_pairs_recovered_by_model, &s.num_pairs_tried_by_model, &s.num_registered_by_pnp})
    *v = r->Get<int32_t>();
  for (double* v :
       {&s.rmse_px, &s.mean_track_length, &s.gnss_rms_h_m, &s.gnss_rms_v_m, &s.focal_initial_px,
        &s.focal_final_px, &s.scale_sigma_percent, &s.horizontal_sigma_m, &s.height_sigma_m,
        &s.ground_height_sigma_m, &s.horizontal_95_m, &s.seconds})
    *v = r->Get<double>();
  s.datum_valid = r->Get<bool>();
  s.unregistered = GetStrings(r);
  const uint64_t n = r->GetCount(3 * sizeof(uint64_t));
  for (uint64_t i = 0; i < n && r->ok(); ++i) {
    UnregisteredImage u;
    u.name = r->GetString();
    u.reason = r->Get<UnregisteredReason>();
    u.detail = r->GetString();
    u.overlap_with_registered = r->Get<double>();
    const uint64_t np = r->GetCount(sizeof(uint64_t));
    for (uint64_t k = 0; k < np && r->ok(); ++k) {
      UnregisteredImage::Pair p;
      p.partner = r->GetString();
      p.stage = r->Get<MatchStage>();
      p.outcome = r->Get<PairOutcome>();
      p.num_putative = r->Get<int32_t>();
      p.num_inliers = r->Get<int32_t>();
      u.pairs.push_back(std::move(p));
    }
    s.unregistered_images.push_back(std::move(u));
  }
  std::vector<std::string> texts = GetStrings(r);
  if (texts.size() != 5) texts.resize(5);
  s.datum_source = texts[0];
  s.scale_sources = texts[1];
  s.datum_advice = texts[2];
  s.given_attitudes = texts[3];
  s.json = texts[4];
  s.attitude_contradictions = GetStrings(r);
  return s;
}

// Direct georeferencing's summary when SfM ran it (stage 3a).
void PutDirect(const DirectGeorefSummary* d, CacheWriter* w) {
  w->Put(d != nullptr);
  if (!d) return;
  for (int v :
       {d->images_posed, d->images_with_attitude, d->pairs_measured, d->pairs_height, d->pairs_zoom,
        d->heights_from_image_motion, d->heights_refused, d->frames_vertical_motion})
    w->Put<int32_t>(v);
  w->Put(d->motion_source);
  w->Put(d->ground_source);
  w->Put(d->positions_smoothed);
  for (double v :
       {d->gnss_white_noise_m, d->ground_up_m, d->ground_scatter_m, d->median_agl_m, d->seconds})
    w->Put(v);
  w->PutVector(d->frames);
}

bool GetDirect(CacheReader* r, DirectGeorefSummary* d) {
  if (!r->Get<bool>()) return false;
  for (int* v : {&d->images_posed, &d->images_with_attitude, &d->pairs_measured, &d->pairs_height,
                 &d->pairs_zoom, &d->heights_from_image_motion, &d->heights_refused,
                 &d->frames_vertical_motion})
    *v = r->Get<int32_t>();
  d->motion_source = r->Get<ImageMotionSource>();
  d->ground_source = r->Get<GroundSource>();
  d->positions_smoothed = r->Get<bool>();
  for (double* v : {&d->gnss_white_noise_m, &d->ground_up_m, &d->ground_scatter_m, &d->median_agl_m,
                    &d->seconds})
    *v = r->Get<double>();
  d->frames = r->GetVector<DirectFrame>();
  return true;
}

// Plain records of the scene parts SfM changes.
struct CachedImage {
  int32_t index = 0;  // into the scene SfM was given
  PoseSource pose_source = PoseSource::kNone;
  double rotation[4] = {0, 0, 0, 1};  // x, y, z, w
  double translation[3] = {0, 0, 0};
};

struct CachedCamera {
  int32_t camera_id = 0, width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  DistortionModel distortion = DistortionModel::kNone;
  double coeffs[4] = {0, 0, 0, 0};
};

}  // namespace

void WriteSfmResultCache(const std::string& path, uint64_t key, const SfmReport& report,
                         const Scene& before, const Scene& after,
                         const DirectGeorefSummary* direct) {
  CacheWriter w;
  PutReport(report, &w);
  PutDirect(direct, &w);
  w.Put(report.success);
  if (report.success) {
    std::vector<CachedCamera> cameras;
    for (const auto& [id, c] : after.cameras) {
      CachedCamera cc;
      cc.camera_id = id;
      cc.width = c.width;
      cc.height = c.height;
      cc.fx = c.fx;
      cc.fy = c.fy;
      cc.cx = c.cx;
      cc.cy = c.cy;
      cc.distortion = c.distortion;
      for (int k = 0; k < 4; ++k) cc.coeffs[k] = c.coeffs[k];
      cameras.push_back(cc);
    }
    w.PutVector(cameras);
    std::vector<CachedImage> images;
    size_t from = 0;
    for (const Image& im : after.images) {
      while (from < before.images.size() &&
             (before.images[from].image_id != im.image_id || before.images[from].name != im.name))
        ++from;
      if (from == before.images.size())
        throw Error("SfM result cache: an image not in the input: " + im.name, path);
      CachedImage ci;
      ci.index = static_cast<int32_t>(from++);
      ci.pose_source = im.pose_source;
      const auto& q = im.cam_from_world.rotation.coeffs();
      for (int k = 0; k < 4; ++k) ci.rotation[k] = q[k];
      for (int k = 0; k < 3; ++k) ci.translation[k] = im.cam_from_world.translation[k];
      images.push_back(ci);
    }
    w.PutVector(images);
    w.Put<uint64_t>(after.points.size());
    for (const Point3D& p : after.points) {
      for (int k = 0; k < 3; ++k) w.Put(p.xyz[k]);
      for (int k = 0; k < 3; ++k) w.Put(p.color[k]);
      w.Put(p.error_px);
      w.PutVector(p.track);
    }
    w.Put(after.ground_up_m.has_value());
    w.Put(after.ground_up_m.value_or(0.0));
  }
  WriteStageCache(path, kMagic, key, w.bytes());
}

CacheReadOutcome ReadSfmResultCache(const std::string& path, uint64_t key, SfmReport* report,
                                    Scene* scene, std::string* why,
                                    std::optional<DirectGeorefSummary>* direct) {
  std::string payload;
  const CacheReadOutcome outcome = ReadStageCache(path, kMagic, key, &payload, why);
  if (outcome != CacheReadOutcome::kOk) return outcome;
  auto malformed = [&]() {
    if (why) *why = "malformed content";
    return CacheReadOutcome::kCorrupt;
  };
  CacheReader r(payload);
  SfmReport rep = GetReport(&r);
  DirectGeorefSummary cached_direct;
  const bool has_direct = GetDirect(&r, &cached_direct);
  const bool success = r.Get<bool>();
  Scene out;
  if (success) {
    out = *scene;
    out.cameras.clear();
    for (const CachedCamera& cc : r.GetVector<CachedCamera>()) {
      Camera c;
      c.camera_id = cc.camera_id;
      c.width = cc.width;
      c.height = cc.height;
      c.fx = cc.fx;
      c.fy = cc.fy;
      c.cx = cc.cx;
      c.cy = cc.cy;
      c.distortion = cc.distortion;
      for (int k = 0; k < 4; ++k) c.coeffs[k] = cc.coeffs[k];
      out.cameras[cc.camera_id] = c;
    }
    out.images.clear();
    for (const CachedImage& ci : r.GetVector<CachedImage>()) {
      if (ci.index < 0 || ci.index >= static_cast<int>(scene->images.size())) return malformed();
      Image im = scene->images[ci.index];
      im.pose_source = ci.pose_source;
      im.cam_from_world.rotation.coeffs() << ci.rotation[0], ci.rotation[1], ci.rotation[2],
          ci.rotation[3];
      for (int k = 0; k < 3; ++k) im.cam_from_world.translation[k] = ci.translation[k];
      out.images.push_back(std::move(im));
    }
    const uint64_t n = r.GetCount(3 * sizeof(double));
    out.points.clear();
    for (uint64_t i = 0; i < n && r.ok(); ++i) {
      Point3D p;
      for (int k = 0; k < 3; ++k) p.xyz[k] = r.Get<double>();
      for (int k = 0; k < 3; ++k) p.color[k] = r.Get<uint8_t>();
      p.error_px = r.Get<double>();
      p.track = r.GetVector<TrackElement>();
      out.points.push_back(std::move(p));
    }
    const bool has_ground = r.Get<bool>();
    const double ground = r.Get<double>();
    out.ground_up_m = has_ground ? std::optional<double>(ground) : std::nullopt;
  }
  if (!r.ok() || !r.AtEnd()) return malformed();
  if (has_direct && cached_direct.frames.size() != scene->images.size()) return malformed();
  *report = std::move(rep);
  if (success) *scene = std::move(out);
  if (direct) {
    direct->reset();
    if (has_direct) *direct = std::move(cached_direct);
  }
  return CacheReadOutcome::kOk;
}

}  // namespace evortho
