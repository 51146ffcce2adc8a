#include "sfm/direct_georeferencing.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/Dense>
#include <Eigen/Sparse>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "io/image_io.h"
#include "sfm/gnss_noise.h"

namespace evortho {
namespace {

constexpr const char* kStage = "direct";
constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double WrapDeg(double a) {
  while (a > 180) a -= 360;
  while (a <= -180) a += 360;
  return a;
}

// 1.4826 x the median absolute deviation from the median (0 when empty).
double RobustSigma(const std::vector<double>& v) {
  if (v.empty()) return 0;
  const double m = Median(v);
  std::vector<double> dev;
  dev.reserve(v.size());
  for (double x : v) dev.push_back(std::abs(x - m));
  return 1.4826 * Median(dev);
}

// A value with its weight (inverse variance, up to a factor).
struct Weighted {
  double value = 0;
  double weight = 1;
};

// The value at half the total weight (upper side), NaN when empty.
double WeightedMedian(std::vector<Weighted> v) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end(),
            [](const Weighted& a, const Weighted& b) { return a.value < b.value; });
  double total = 0;
  for (const Weighted& w : v) total += w.weight;
  double sum = 0;
  for (const Weighted& w : v) {
    sum += w.weight;
    if (sum >= 0.5 * total) return w.value;
  }
  return v.back().value;
}

struct Features {
  std::vector<cv::KeyPoint> keypoints;  // on the downscaled copy
  cv::Mat descriptors;
  // Keypoints undistorted, as pinhole pixels relative to the principal
  // point (focal (fx + fy) / 2): lens distortion shrinks the motion towards
  // the corners (barrel), which read as a flying height several % too high.
  std::vector<cv::Point2f> ideal;
};

Features Detect(const Image& im, const Camera& cam, int size_px) {
  const cv::Mat raw = im.pixels.empty() ? ReadImage(im.path) : im.pixels;
  cv::Mat gray;
  if (raw.depth() == CV_16U) {
    // Percentile stretch rather than 1/257: a narrow 16-bit range (thermal)
    // would leave a few grey levels to detect on.
    cv::Mat g16 = raw;
    if (raw.channels() == 3) cv::cvtColor(raw, g16, cv::COLOR_BGR2GRAY);
    if (raw.channels() == 4) cv::cvtColor(raw, g16, cv::COLOR_BGRA2GRAY);
    gray = StretchForDisplay(g16);
  } else {
    gray = ToGray8(raw);
  }
  Features f;
  const int long_side = std::max(gray.cols, gray.rows);
  if (long_side > size_px) {
    const double scale = double(long_side) / size_px;
    cv::resize(gray, gray, cv::Size(), 1 / scale, 1 / scale, cv::INTER_AREA);
  }
  cv::Ptr<cv::CLAHE> clahe = cv::createCLAHE(2.0, cv::Size(8, 8));
  clahe->apply(gray, gray);
  // 3000 features on an 800 x 600 copy, fewer on smaller frames (brute-force
  // matching costs the square).
  const int count = std::clamp(static_cast<int>(3000.0 * gray.total() / (800 * 600)), 1000, 3000);
  cv::Ptr<cv::ORB> orb = cv::ORB::create(count);
  orb->detectAndCompute(gray, cv::noArray(), f.keypoints, f.descriptors);
  const double focal = 0.5 * (cam.fx + cam.fy);
  const double to_full = double(long_side) / std::max(gray.cols, gray.rows);
  f.ideal.reserve(f.keypoints.size());
  for (const cv::KeyPoint& k : f.keypoints) {
    const Eigen::Vector3d ray = cam.CamFromImg(Eigen::Vector2d(k.pt.x * to_full, k.pt.y * to_full));
    f.ideal.emplace_back(focal * ray.x() / ray.z(), focal * ray.y() / ray.z());
  }
  return f;
}

using PairMotion = DirectPairMotion;

std::optional<PairMotion> FitMotion(const std::vector<cv::Point2f>& pa,
                                    const std::vector<cv::Point2f>& pb) {
  if (pa.size() < 20 || pa.size() != pb.size()) return std::nullopt;
  std::vector<uchar> inliers;
  const cv::Mat A = cv::estimateAffinePartial2D(pa, pb, inliers, cv::RANSAC, 3.0);
  if (A.empty() || cv::countNonZero(inliers) < 20) return std::nullopt;
  PairMotion m;  // the principal point is the origin: its flow is the translation
  m.centre_flow = Eigen::Vector2d(A.at<double>(0, 2), A.at<double>(1, 2));
  m.scale = std::hypot(A.at<double>(0, 0), A.at<double>(1, 0));
  m.rotation_deg = std::atan2(A.at<double>(1, 0), A.at<double>(0, 0)) * 180 / kPi;
  if (!(m.scale > 0.2 && m.scale < 5) || !m.centre_flow.allFinite()) return std::nullopt;
  return m;
}

std::optional<PairMotion> MeasurePairMotion(const Features& a, const Features& b) {
  if (a.descriptors.rows < 20 || b.descriptors.rows < 20) return std::nullopt;
  cv::BFMatcher matcher(cv::NORM_HAMMING);
  std::vector<std::vector<cv::DMatch>> knn;
  matcher.knnMatch(a.descriptors, b.descriptors, knn, 2);
  std::vector<cv::Point2f> pa, pb;
  for (const auto& m : knn) {
    if (m.size() == 2 && m[0].distance < 0.8 * m[1].distance) {
      pa.push_back(a.ideal[m[0].queryIdx]);
      pb.push_back(b.ideal[m[0].trainIdx]);
    }
  }
  return FitMotion(pa, pb);
}

// Image indices by time (stable for equal times).
std::vector<size_t> TimeOrder(const std::vector<Image>& images) {
  std::vector<size_t> order(images.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return images[a].t_s < images[b].t_s; });
  return order;
}

// Least-squares polynomial (degree 1 or 2) in time through one coordinate
// of the GNSS positions of the images within +-half_window_s of image
// order[k]: its value and slope at that image's time. With `widen`, fewer
// than three images in the window take the nearest one on each side;
// otherwise the fit needs degree + 2 images.
struct LocalFit {
  bool ok = false;
  double value = 0, slope = 0;
};
LocalFit LocalPolyFit(const std::vector<Image>& images, const std::vector<size_t>& order, size_t k,
                      double half_window_s, int axis, int degree, bool widen) {
  LocalFit fit;
  const double t0 = images[order[k]].t_s;
  if (!std::isfinite(t0)) return fit;
  size_t lo = k, hi = k;
  while (lo > 0 && images[order[lo - 1]].t_s >= t0 - half_window_s) --lo;
  while (hi + 1 < order.size() && images[order[hi + 1]].t_s <= t0 + half_window_s) ++hi;
  if (widen && hi - lo < 2) {
    lo = k > 0 ? std::min(lo, k - 1) : lo;
    hi = std::max(hi, std::min(order.size() - 1, k + 1));
  }
  const int n = static_cast<int>(hi - lo + 1);
  if (n < (widen ? 2 : degree + 2)) return fit;
  Eigen::MatrixXd A(n, degree + 1);
  Eigen::VectorXd b(n);
  double t_min = 0, t_max = 0;
  for (int r = 0; r < n; ++r) {
    const Image& im = images[order[lo + r]];
    const double dt = im.t_s - t0;
    t_min = std::min(t_min, dt);
    t_max = std::max(t_max, dt);
    for (int c = 0; c <= degree; ++c) A(r, c) = std::pow(dt, c);
    b[r] = im.prior.position_in_world[axis];
  }
  if (!(t_max - t_min >= 0.5) || n < degree + 1) return fit;  // a span of 0.5 s at least
  const Eigen::VectorXd x = A.colPivHouseholderQr().solve(b);
  if (!x.allFinite()) return fit;
  fit.ok = true;
  fit.value = x[0];
  fit.slope = x[1];
  return fit;
}

// GNSS vertical speed of each image (NaN where unknown).
std::vector<double> GnssVerticalSpeeds(const DirectGeorefOptions& options,
                                       const std::vector<Image>& images,
                                       const std::vector<size_t>& order) {
  std::vector<double> speed(images.size(), kNaN);
  for (size_t k = 0; k < order.size(); ++k) {
    const LocalFit f =
        LocalPolyFit(images, order, k, 0.5 * options.vertical_speed_window_s, 2, 1, true);
    if (f.ok) speed[order[k]] = f.slope;
  }
  return speed;
}

// Horizontal GNSS positions smoothed by a local quadratic over
// smoothing_window_s (a line would cut the speed ramps at the line ends;
// raw where the window holds fewer than four images, or with `smooth`
// false): the white noise of a consumer receiver is a metre between fixes,
// and a noisy baseline is a biased one (|b + n| > |b| on average), which
// made flying heights from image motion 15 % too high.
std::vector<Eigen::Vector2d> SmoothedPositions(const DirectGeorefOptions& options,
                                               const std::vector<Image>& images,
                                               const std::vector<size_t>& order, bool smooth) {
  std::vector<Eigen::Vector2d> out(images.size());
  for (size_t k = 0; k < order.size(); ++k) {
    const size_t i = order[k];
    out[i] = images[i].prior.position_in_world.head<2>();
    if (!smooth) continue;
    const double half = 0.5 * options.smoothing_window_s;
    const LocalFit x = LocalPolyFit(images, order, k, half, 0, 2, false);
    const LocalFit y = LocalPolyFit(images, order, k, half, 1, 2, false);
    if (x.ok && y.ok) out[i] = Eigen::Vector2d(x.value, y.value);
  }
  return out;
}

struct MeasuredPair {
  size_t a = 0, b = 0;  // a before b in time
  PairMotion motion;
};

// Step 1: ORB features on downscaled copies and the similarity of each frame
// to its next `pair_neighbours` frames in time.
std::vector<MeasuredPair> MeasureImageMotion(const DirectGeorefOptions& options,
                                             const Scene& scene) {
  const auto& images = scene.images;
  std::vector<Features> feats(images.size());
  std::vector<char> failed(images.size(), 0);
  {
    ProgressCounter progress("direct/features", static_cast<int64_t>(images.size()));
#pragma omp parallel for schedule(dynamic)
    for (size_t i = 0; i < images.size(); ++i) {
      if (progress.sink()->IsCancelled()) continue;  // no throw inside OpenMP: skip, throw after
      try {
        feats[i] =
            Detect(images[i], scene.cameras.at(images[i].camera_id), options.motion_image_size_px);
      } catch (const Error&) {
        failed[i] = 1;
      }
      progress.Step();
    }
  }
  ThrowIfCancelled();
  const std::vector<std::pair<int, int>> pairs = ImageMotionPairs(options, scene);
  std::vector<std::optional<PairMotion>> motions(pairs.size());
#pragma omp parallel for schedule(dynamic)
  for (size_t p = 0; p < pairs.size(); ++p) {
    const auto [a, b] = pairs[p];
    if (failed[a] || failed[b]) continue;
    motions[p] = MeasurePairMotion(feats[a], feats[b]);
  }
  std::vector<MeasuredPair> out;
  for (size_t p = 0; p < pairs.size(); ++p)
    if (motions[p]) out.push_back({pairs[p].first, pairs[p].second, *motions[p]});
  return out;
}

// What the measured pairs say about each image.
struct MotionEstimates {
  // Yaw of image b's top from the flow direction against the GNSS baseline,
  // with its sigma (deg): about atan(baseline noise / baseline).
  struct YawObservation {
    size_t b = 0;
    double yaw_deg = 0, sigma_deg = 0;
  };
  std::vector<YawObservation> yaw;
  // Per image: flying heights, weighted by the squared baseline (the GNSS
  // noise of a baseline is about the same for all, so a height's relative
  // error is inversely proportional to it: a stationary turn's pairs with a
  // metre of noise for a baseline are worth little).
  std::vector<std::vector<Weighted>> height_m;
  std::vector<Weighted> pair_ground_up_m;  // per height pair: GNSS up - height
};

// Step 2: yaw from the flow direction against the GNSS baseline, flying
// heights from pairs without a scale change (H_b = f B / flow, H_a = scale
// H_b) whose frames are not climbing. Climbing pairs measure only vertical
// motion (read later from their scale).
MotionEstimates InterpretImageMotion(const DirectGeorefOptions& options, const Scene& scene,
                                     const std::vector<MeasuredPair>& pairs,
                                     const std::vector<Eigen::Vector2d>& xy,
                                     double baseline_noise_m,
                                     const std::vector<char>& gnss_vertical,
                                     DirectGeorefSummary* summary) {
  const auto& images = scene.images;
  MotionEstimates e;
  e.height_m.resize(images.size());
  for (const MeasuredPair& p : pairs) {
    ++summary->pairs_measured;
    const Camera& cam = scene.cameras.at(images[p.a].camera_id);
    const Eigen::Vector2d base = xy[p.b] - xy[p.a];
    const double bl = base.norm();
    const Eigen::Vector2d& flow = p.motion.centre_flow;
    const double zoom_px = std::abs(p.motion.scale - 1) * 0.5 * std::hypot(cam.width, cam.height);
    const bool zoom = flow.norm() < options.min_translation_over_zoom * zoom_px;
    if (zoom) ++summary->pairs_zoom;
    // A zoom-like pair's flow is noise: its rotation still chains the yaw.
    if (zoom || bl < options.min_pair_baseline_m || flow.norm() < 2.0) continue;
    const double beta = std::atan2(base.x(), base.y()) * 180 / kPi;
    // Nadir camera with image top at yaw psi: flow ∝ (-sin(b-psi), cos(b-psi)).
    const double psi = WrapDeg(beta - std::atan2(-flow.x(), flow.y()) * 180 / kPi);
    // The flow is in b's image: it gives b's yaw.
    e.yaw.push_back({p.b, psi, std::min(45.0, std::atan2(baseline_noise_m, bl) * 180 / kPi)});
    if (gnss_vertical[p.a] || gnss_vertical[p.b]) continue;
    const double f = 0.5 * (cam.fx + cam.fy);
    const double h_b = f * bl / flow.norm();
    const double h_a = p.motion.scale * h_b;
    const double w = bl * bl;
    e.height_m[p.a].push_back({h_a, w});
    e.height_m[p.b].push_back({h_b, w});
    e.pair_ground_up_m.push_back({0.5 * (images[p.a].prior.position_in_world.z() - h_a +
                                         images[p.b].prior.position_in_world.z() - h_b),
                                  w});
    ++summary->pairs_height;
  }
  return e;
}

// Step 3a: the yaw of every image without a given attitude, by least
// squares over the yaw observations (noisy: a few degrees) and the image
// rotations between pairs (precise: yaw_b = yaw_a - rotation), Huber-
// weighted; each image's circular mean of observations is the start. A
// frame's own observations alone left the frames of a line rotated by
// several degrees against each other under consumer GNSS. NaN = no data.
std::vector<double> SolveYaws(const DirectGeorefOptions& options, const Scene& scene,
                              const std::vector<MeasuredPair>& pairs,
                              const MotionEstimates& motion) {
  const auto& images = scene.images;
  const size_t n = images.size();
  std::vector<double> yaw(n, kNaN);
  {
    std::vector<double> s(n, 0), c(n, 0);
    for (const auto& o : motion.yaw) {
      const double w = 1 / (o.sigma_deg * o.sigma_deg);
      s[o.b] += w * std::sin(o.yaw_deg * kPi / 180);
      c[o.b] += w * std::cos(o.yaw_deg * kPi / 180);
    }
    for (size_t i = 0; i < n; ++i)
      if (s[i] != 0 || c[i] != 0) yaw[i] = std::atan2(s[i], c[i]) * 180 / kPi;
  }
  // Frames without an observation start from a neighbour through the pair rotation.
  for (bool changed = true; changed;) {
    changed = false;
    for (const MeasuredPair& p : pairs) {
      if (images[p.a].attitude || images[p.b].attitude) continue;
      if (std::isnan(yaw[p.b]) && !std::isnan(yaw[p.a])) {
        yaw[p.b] = WrapDeg(yaw[p.a] - p.motion.rotation_deg);
        changed = true;
      }
      if (std::isnan(yaw[p.a]) && !std::isnan(yaw[p.b])) {
        yaw[p.a] = WrapDeg(yaw[p.b] + p.motion.rotation_deg);
        changed = true;
      }
    }
  }
  std::vector<int> var(n, -1);
  int nv = 0;
  for (size_t i = 0; i < n; ++i)
    if (!images[i].attitude && !std::isnan(yaw[i])) var[i] = nv++;
  if (nv == 0) return yaw;
  for (int iteration = 0; iteration < 4; ++iteration) {
    std::vector<Eigen::Triplet<double>> h;
    Eigen::VectorXd g = Eigen::VectorXd::Zero(nv);
    // A residual r (deg) with sigma s on a + (or -) b: Huber beyond 2 sigma.
    auto add = [&](int i, int j, double r, double s) {
      double w = 1 / (s * s);
      if (std::abs(r) > 2 * s) w *= 2 * s / std::abs(r);
      h.emplace_back(i, i, w);
      g[i] -= w * r;
      if (j < 0) return;
      h.emplace_back(j, j, w);
      h.emplace_back(i, j, -w);
      h.emplace_back(j, i, -w);
      g[j] += w * r;
    };
    for (const auto& o : motion.yaw)
      if (var[o.b] >= 0) add(var[o.b], -1, WrapDeg(yaw[o.b] - o.yaw_deg), o.sigma_deg);
    for (const MeasuredPair& p : pairs)
      if (var[p.a] >= 0 && var[p.b] >= 0)
        add(var[p.b], var[p.a], WrapDeg(yaw[p.b] - yaw[p.a] + p.motion.rotation_deg),
            options.pair_rotation_sigma_deg);
    for (int i = 0; i < nv; ++i) h.emplace_back(i, i, 1e-9);  // gauge of isolated frames
    Eigen::SparseMatrix<double> H(nv, nv);
    H.setFromTriplets(h.begin(), h.end());
    const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(H);
    if (solver.info() != Eigen::Success) break;
    const Eigen::VectorXd step = solver.solve(g);
    if (!step.allFinite()) break;
    for (size_t i = 0; i < n; ++i)
      if (var[i] >= 0) yaw[i] = WrapDeg(yaw[i] + step[var[i]]);
    if (step.cwiseAbs().maxCoeff() < 1e-3) break;
  }
  return yaw;
}

// Step 3b: orientation from the given attitude, else nadir with the yaw from
// image motion, else the track heading; position at `xy` (smoothed or raw
// GNSS) and the GNSS height.
void OrientImages(const std::vector<double>& yaw_deg, const std::vector<Eigen::Vector2d>& xy,
                  const std::vector<size_t>& order, Scene* scene, DirectGeorefSummary* summary) {
  auto& images = scene->images;
  std::vector<double> track_heading(images.size(), kNaN);
  for (size_t k = 0; k < order.size(); ++k) {
    const size_t lo = order[k == 0 ? 0 : k - 1];
    const size_t hi = order[std::min(order.size() - 1, k + 1)];
    const Eigen::Vector3d d =
        images[hi].prior.position_in_world - images[lo].prior.position_in_world;
    if (d.head<2>().norm() > 0.1) track_heading[order[k]] = std::atan2(d.x(), d.y()) * 180 / kPi;
  }
  for (size_t i = 0; i < images.size(); ++i) {
    Image& im = images[i];
    Attitude att;
    if (im.attitude) {
      att = *im.attitude;
      ++summary->images_with_attitude;
    } else {
      att.pitch_deg = -90;
      att.roll_deg = 0;
      if (std::isfinite(yaw_deg[i]))
        att.yaw_deg = yaw_deg[i];
      else if (std::isfinite(track_heading[i]))
        att.yaw_deg = track_heading[i];
      else
        att.yaw_deg = 0;
    }
    const Eigen::Matrix3d world_from_cam = WorldFromCamRotation(att);
    const Eigen::Vector3d centre(xy[i].x(), xy[i].y(), im.prior.position_in_world.z());
    const Rigid3d world_from_cam_pose(Eigen::Quaterniond(world_from_cam), centre);
    im.cam_from_world = world_from_cam_pose.Inverse();
    im.pose_source = PoseSource::kDirect;
    ++summary->images_posed;
  }
}

// Step 4: the ground height, from the first source that has it.
void EstimateGround(const DirectGeorefOptions& options, const Scene& scene,
                    const MotionEstimates& motion, DirectGeorefSummary* summary) {
  std::vector<double> rel_ground, range_ground, cam_up;
  for (const auto& im : scene.images) {
    if (im.prior.relative_altitude_m)
      rel_ground.push_back(im.prior.position_in_world.z() - *im.prior.relative_altitude_m);
    // The range is along the optical axis: the height for a nadir camera.
    if (im.HasRange()) range_ground.push_back(im.prior.position_in_world.z() - im.range_m);
    cam_up.push_back(im.prior.position_in_world.z());
  }
  if (options.ground_alt_m) {
    summary->ground_source = GroundSource::kGroundAlt;
    // ENU up at the site centre equals altitude minus the origin altitude.
    summary->ground_up_m = *options.ground_alt_m - scene.site.origin().alt_m;
  } else if (range_ground.size() >= 3) {
    summary->ground_source = GroundSource::kRange;
    summary->ground_up_m = Median(range_ground);
  } else if (!rel_ground.empty()) {
    summary->ground_source = GroundSource::kRelativeAltitude;
    summary->ground_up_m = Median(rel_ground);
  } else if (motion.pair_ground_up_m.size() >= 3) {
    summary->ground_source = GroundSource::kImageMotion;
    summary->ground_up_m = WeightedMedian(motion.pair_ground_up_m);
    std::vector<double> ground;
    for (const Weighted& g : motion.pair_ground_up_m) ground.push_back(g.value);
    summary->ground_scatter_m = RobustSigma(ground);
  } else {
    summary->ground_source = GroundSource::kFallback;
    summary->ground_up_m = Median(cam_up) - options.fallback_agl_m;
    LogWarning(kStage, Str() << "cannot estimate the ground height from the data; assuming "
                             << options.fallback_agl_m
                             << " m below the median camera height (use --ground-alt)");
  }
}

// Step 5: vertical speed from the image scale between neighbours (the
// height ratio over the time between them, at the frames' GNSS height
// above the ground), and the frames climbing or descending too fast: by the
// image scale where measured, else by the GNSS vertical speed.
void FlagVerticalMotion(const DirectGeorefOptions& options, const Scene& scene,
                        const std::vector<MeasuredPair>& pairs, DirectGeorefSummary* summary) {
  const auto& images = scene.images;
  std::vector<std::vector<double>> image_speed(images.size());
  for (const MeasuredPair& p : pairs) {
    const double dt = images[p.b].t_s - images[p.a].t_s;
    if (!(dt > 0)) continue;
    const double agl = std::max(1.0, 0.5 * (images[p.a].prior.position_in_world.z() +
                                            images[p.b].prior.position_in_world.z()) -
                                         summary->ground_up_m);
    const double v = -agl * std::log(p.motion.scale) / dt;
    image_speed[p.a].push_back(v);
    image_speed[p.b].push_back(v);
  }
  for (size_t i = 0; i < images.size(); ++i) {
    DirectFrame& f = summary->frames[i];
    if (!image_speed[i].empty()) f.image_vertical_speed_mps = Median(image_speed[i]);
    const double limit = options.max_vertical_speed_mps;
    // The image scale is the direct measurement; a consumer receiver's
    // altitude jumps by metres (examples/caliterra: 2.5 m/s over frames
    // whose scale says 0.06 m/s).
    const double speed = std::isfinite(f.image_vertical_speed_mps) ? f.image_vertical_speed_mps
                                                                   : f.vertical_speed_mps;
    f.vertical_motion = limit > 0 && std::abs(speed) > limit;
    if (!f.vertical_motion) continue;
    if (++summary->frames_vertical_motion <= 3)
      LogInfo(kStage, Str() << images[i].name << ": climbing or descending (GNSS "
                            << f.vertical_speed_mps << " m/s, image scale "
                            << f.image_vertical_speed_mps << " m/s)");
  }
}

// Step 6: consumer GNSS altitude drifts by metres over a flight while the
// image scale does not: with the ground from image motion or the range
// finder, each level-flying camera's height above it is the reference one
// (its range, else GNSS) and the one measured by image motion (the pairs of
// the level frames within height_window_s), weighted by their sigmas; the
// image one's is the robust spread of those pairs (a turn's pairs, with a
// baseline of GNSS noise, spread widely). An image height farther from the
// reference than height_check_sigmas is refused.
void ApplyHeights(const DirectGeorefOptions& options, const MotionEstimates& motion,
                  const std::vector<size_t>& order, Scene* scene, DirectGeorefSummary* summary) {
  auto& images = scene->images;
  const double half = 0.5 * options.height_window_s;
  auto add_level = [&](size_t j, std::vector<Weighted>* heights) {
    if (summary->frames[j].vertical_motion) return;
    heights->insert(heights->end(), motion.height_m[j].begin(), motion.height_m[j].end());
  };
  for (size_t k = 0; k < order.size(); ++k) {
    const size_t i = order[k];
    DirectFrame& f = summary->frames[i];
    const Image& im = images[i];
    if (im.attitude) continue;
    const bool range = im.HasRange();
    const double ref_agl =
        range ? im.range_m : im.prior.position_in_world.z() - summary->ground_up_m;
    const double claimed = range ? im.range_sigma_m : im.prior.sigma_m.z();
    const double ref_sigma = std::isfinite(claimed) && claimed > 0
                                 ? claimed
                                 : (range ? options.range_sigma_m : options.gnss_sigma_v_m);
    std::vector<Weighted> heights;
    if (options.use_image_motion_heights && !f.vertical_motion) {
      add_level(i, &heights);
      for (size_t j = k; j-- > 0 && images[order[j]].t_s >= im.t_s - half;)
        add_level(order[j], &heights);
      for (size_t j = k + 1; j < order.size() && images[order[j]].t_s <= im.t_s + half; ++j)
        add_level(order[j], &heights);
    }
    double agl = ref_agl;
    if (!heights.empty()) {
      const double image_agl = WeightedMedian(heights);
      std::vector<Weighted> dev = heights;
      for (Weighted& d : dev) d.value = std::abs(d.value - image_agl);
      const double image_sigma = std::max(1.4826 * WeightedMedian(dev), 0.01 * image_agl);
      const double sigma = std::hypot(ref_sigma, image_sigma);
      if (std::abs(image_agl - ref_agl) > options.height_check_sigmas * sigma) {
        f.height_source = DirectHeightSource::kRefused;
        ++summary->heights_refused;
        LogInfo(kStage, Str() << im.name << ": flying height from image motion " << image_agl
                              << " m refused: " << (range ? "the range finder" : "GNSS")
                              << " puts it " << ref_agl << " m above the ground (sigma " << sigma
                              << " m)");
      } else {
        const double wr = 1 / (ref_sigma * ref_sigma), wi = 1 / (image_sigma * image_sigma);
        agl = (wr * ref_agl + wi * image_agl) / (wr + wi);
        f.height_source = DirectHeightSource::kImageMotion;
        ++summary->heights_from_image_motion;
      }
    }
    if (!range && f.height_source != DirectHeightSource::kImageMotion) continue;  // GNSS as it is
    if (range && f.height_source != DirectHeightSource::kImageMotion)
      f.height_source = DirectHeightSource::kRange;
    Rigid3d world_from_cam = images[i].cam_from_world.Inverse();
    world_from_cam.translation.z() = summary->ground_up_m + agl;
    images[i].cam_from_world = world_from_cam.Inverse();
  }
}

}  // namespace

const char* ImageMotionSourceName(ImageMotionSource source) {
  switch (source) {
    case ImageMotionSource::kNone:
      return "none";
    case ImageMotionSource::kOrb:
      return "ORB";
    case ImageMotionSource::kGivenPairs:
      return "SfM matches";
  }
  return "?";
}

std::vector<std::pair<int, int>> ImageMotionPairs(const DirectGeorefOptions& options,
                                                  const Scene& scene) {
  const auto& images = scene.images;
  const std::vector<size_t> order = TimeOrder(images);
  std::vector<std::pair<int, int>> pairs;
  for (size_t k = 0; k + 1 < order.size(); ++k) {
    const size_t end = std::min(order.size(), k + 1 + static_cast<size_t>(options.pair_neighbours));
    for (size_t j = k + 1; j < end; ++j) {
      const Image& a = images[order[k]];
      const Image& b = images[order[j]];
      if (a.camera_id != b.camera_id) continue;
      const Eigen::Vector3d base = b.prior.position_in_world - a.prior.position_in_world;
      if (base.head<2>().norm() > options.max_pair_baseline_m) continue;
      pairs.push_back({static_cast<int>(order[k]), static_cast<int>(order[j])});
    }
  }
  return pairs;
}

std::optional<DirectPairMotion> FitPairMotion(const std::vector<Eigen::Vector2f>& pa,
                                              const std::vector<Eigen::Vector2f>& pb) {
  std::vector<cv::Point2f> ca, cb;
  ca.reserve(pa.size());
  cb.reserve(pb.size());
  for (const Eigen::Vector2f& p : pa) ca.emplace_back(p.x(), p.y());
  for (const Eigen::Vector2f& p : pb) cb.emplace_back(p.x(), p.y());
  return FitMotion(ca, cb);
}

const char* GroundSourceName(GroundSource source) {
  switch (source) {
    case GroundSource::kGroundAlt:
      return "--ground-alt";
    case GroundSource::kRange:
      return "range finder";
    case GroundSource::kRelativeAltitude:
      return "relative altitude (XMP)";
    case GroundSource::kImageMotion:
      return "image motion";
    case GroundSource::kFallback:
      return "fallback (assumed flying height)";
  }
  return "?";
}

bool DirectGeorefOptions::Check(std::string* error) const {
  if (ground_alt_m && !std::isfinite(*ground_alt_m)) {
    *error = "ground altitude must be finite";
    return false;
  }
  if (motion_image_size_px < 100 || pair_neighbours < 1 || !(max_pair_baseline_m > 0) ||
      !(min_pair_baseline_m >= 0) || !(min_translation_over_zoom > 0) ||
      !(min_noise_to_smooth_m >= 0) || !(pair_rotation_sigma_deg > 0) ||
      !(height_check_sigmas > 0) || !(gnss_sigma_v_m > 0) || !(range_sigma_m > 0) ||
      !(max_vertical_speed_mps >= 0) || !(vertical_speed_window_s > 0) || !(height_window_s >= 0) ||
      !(smoothing_window_s >= 0) || !(fallback_agl_m > 0)) {
    *error = "invalid direct georeferencing options";
    return false;
  }
  return true;
}

DirectGeorefSummary DirectGeoreference(const DirectGeorefOptions& options, Scene* scene,
                                       const std::vector<DirectPairMotion>* motions) {
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "direct georeferencing options");
  Timer timer;
  DirectGeorefSummary summary;
  auto& images = scene->images;
  summary.frames.resize(images.size());
  const std::vector<size_t> order = TimeOrder(images);

  const std::vector<double> gnss_speed = GnssVerticalSpeeds(options, images, order);
  std::vector<char> gnss_vertical(images.size(), 0);
  for (size_t i = 0; i < images.size(); ++i) {
    summary.frames[i].vertical_speed_mps = gnss_speed[i];
    gnss_vertical[i] = options.max_vertical_speed_mps > 0 &&
                       std::abs(gnss_speed[i]) > options.max_vertical_speed_mps;
  }
  std::vector<MeasuredPair> pairs;
  if (options.use_image_motion && images.size() >= 2) {
    if (motions) {
      summary.motion_source = ImageMotionSource::kGivenPairs;
      for (const DirectPairMotion& m : *motions) {
        if (m.a < 0 || m.b < 0 || m.a >= static_cast<int>(images.size()) ||
            m.b >= static_cast<int>(images.size()))
          throw Error("direct georeferencing: a measured pair names no image", "", "pairs");
        pairs.push_back({static_cast<size_t>(m.a), static_cast<size_t>(m.b), m});
      }
    } else {
      summary.motion_source = ImageMotionSource::kOrb;
      pairs = MeasureImageMotion(options, *scene);
    }
  }
  // Smooth the track only where its white noise is above what the local
  // quadratic misses at speed ramps (RTK fixes are better raw).
  const GnssNoiseEstimate noise = EstimateGnssNoise(GnssNoiseOptions(), *scene);
  summary.gnss_white_noise_m = noise.valid ? noise.sigma_h_m : kNaN;
  summary.positions_smoothed = options.smoothing_window_s > 0 && noise.valid &&
                               noise.sigma_h_m >= options.min_noise_to_smooth_m;
  const std::vector<Eigen::Vector2d> xy =
      SmoothedPositions(options, images, order, summary.positions_smoothed);
  // Baseline noise for the yaw sigmas: two fixes' white noise, halved by the smoothing.
  const double baseline_noise_m = std::max(
      0.02, noise.valid ? std::sqrt(2.0) * noise.sigma_h_m * (summary.positions_smoothed ? 0.5 : 1)
                        : 0.5);
  const MotionEstimates motion =
      InterpretImageMotion(options, *scene, pairs, xy, baseline_noise_m, gnss_vertical, &summary);
  const std::vector<Eigen::Vector2d> pose_xy =
      options.smooth_positions ? xy : SmoothedPositions(options, images, order, false);
  OrientImages(SolveYaws(options, *scene, pairs, motion), pose_xy, order, scene, &summary);
  EstimateGround(options, *scene, motion, &summary);
  scene->ground_up_m = summary.ground_up_m;
  FlagVerticalMotion(options, *scene, pairs, &summary);
  if (summary.ground_source == GroundSource::kImageMotion ||
      summary.ground_source == GroundSource::kRange)
    ApplyHeights(options, motion, order, scene, &summary);

  std::vector<double> level_agl, all_agl;
  for (size_t i = 0; i < images.size(); ++i) {
    DirectFrame& f = summary.frames[i];
    f.agl_m = CenterInWorld(images[i].cam_from_world).z() - summary.ground_up_m;
    all_agl.push_back(f.agl_m);
    if (!f.vertical_motion) level_agl.push_back(f.agl_m);
  }
  summary.median_agl_m = Median(level_agl.empty() ? all_agl : level_agl);
  if (!(summary.median_agl_m > 1.0)) {
    throw Error(Str() << "estimated ground (" << GroundSourceName(summary.ground_source)
                      << ") lies above the cameras: median height above ground "
                      << summary.median_agl_m << " m; give --ground-alt");
  }
  summary.seconds = timer.ElapsedSeconds();
  LogInfo(kStage,
          Str() << summary.images_posed << " images posed (" << summary.images_with_attitude
                << " with given attitude, " << summary.heights_from_image_motion
                << " heights from image motion, " << summary.heights_refused
                << " refused against GNSS or range); " << summary.pairs_measured
                << " frame pairs measured by " << ImageMotionSourceName(summary.motion_source)
                << " (" << summary.pairs_height << " give the flying height, " << summary.pairs_zoom
                << " zoom-like: vertical motion); "
                << "GNSS white noise " << summary.gnss_white_noise_m << " m"
                << (summary.positions_smoothed ? " (track smoothed)" : "") << "; "
                << summary.frames_vertical_motion << " frames climbing or descending faster than "
                << options.max_vertical_speed_mps << " m/s; ground from "
                << GroundSourceName(summary.ground_source) << ": median flying height "
                << summary.median_agl_m << " m, in " << std::lround(1000 * summary.seconds)
                << " ms");  // no 1e-4 notation
  return summary;
}

}  // namespace evortho
