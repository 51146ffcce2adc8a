#include "sfm/initialization.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <map>
#include <numeric>

#include "core/attitude.h"
#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "sfm/layout_internal.h"

namespace evortho {

bool HasGnssPosition(const Image& im) {
  return im.prior.valid && im.prior.position_in_world.allFinite();
}

bool InitializationOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "initialization: " + m;
    return false;
  };
  if (max_matches_per_pair < 2) return fail("max_matches_per_pair must be >= 2");
  if (!(gnss_sigma_m > 0)) return fail("gnss_sigma_m must be > 0");
  if (irls_iterations < 1) return fail("irls_iterations must be >= 1");
  if (!(huber_k > 0)) return fail("huber_k must be > 0");
  if (min_component_size < 2) return fail("min_component_size must be >= 2");
  if (!(min_anchor_sigma_m > 0)) return fail("min_anchor_sigma_m must be > 0");
  if (!(anchor_tilt_deg >= 0 && anchor_tilt_deg < 45))
    return fail("anchor_tilt_deg must be in [0, 45)");
  if (!(max_pair_residual_sigmas > 0)) return fail("max_pair_residual_sigmas must be > 0");
  if (!(min_pair_residual_fraction >= 0)) return fail("min_pair_residual_fraction must be >= 0");
  return true;
}

Eigen::Matrix3d NadirWorldFromCam(double heading_deg) {
  return WorldFromCamRotation(Attitude{heading_deg, -90, 0});
}

std::vector<std::vector<int>> PairGraphComponents(int n,
                                                  const std::vector<TwoViewGeometry>& geometries,
                                                  std::vector<std::vector<int>>* adjacency) {
  std::vector<int> comp(n, -1);
  std::vector<std::vector<int>>& adj = *adjacency;
  adj.assign(n, {});
  for (const auto& g : geometries) {
    adj[g.image_a].push_back(g.image_b);
    adj[g.image_b].push_back(g.image_a);
  }
  std::vector<std::vector<int>> components;
  for (int s = 0; s < n; ++s) {
    if (comp[s] >= 0 || adj[s].empty()) continue;
    std::vector<int> members{s};
    comp[s] = static_cast<int>(components.size());
    for (size_t k = 0; k < members.size(); ++k)
      for (int nb : adj[members[k]])
        if (comp[nb] < 0) {
          comp[nb] = comp[s];
          members.push_back(nb);
        }
    std::sort(members.begin(), members.end());
    components.push_back(members);
  }
  std::sort(components.begin(), components.end(),
            [](const auto& x, const auto& y) { return x.size() > y.size(); });
  return components;
}

std::vector<LayoutMatch> CollectLayoutMatches(const InitializationOptions& options,
                                              const std::vector<ImageFeatures>& features,
                                              const std::vector<TwoViewGeometry>& geometries,
                                              const Scene& scene, const std::map<int, int>& local) {
  std::vector<LayoutMatch> matches;
  for (const auto& g : geometries) {
    auto ia = local.find(g.image_a), ib = local.find(g.image_b);
    if (ia == local.end() || ib == local.end() || g.inliers.empty()) continue;
    const Camera& ca = scene.cameras.at(scene.images[g.image_a].camera_id);
    const Camera& cb = scene.cameras.at(scene.images[g.image_b].camera_id);
    const size_t count = std::min<size_t>(options.max_matches_per_pair, g.inliers.size());
    for (size_t s = 0; s < count; ++s) {
      const auto& mt = g.inliers[s * g.inliers.size() / count];
      const Eigen::Vector2f& pa = features[g.image_a].keypoints[mt.first];
      const Eigen::Vector2f& pb = features[g.image_b].keypoints[mt.second];
      const Eigen::Vector3d ra = ca.CamFromImg(pa.cast<double>());
      const Eigen::Vector3d rb = cb.CamFromImg(pb.cast<double>());
      matches.push_back({ia->second, ib->second, static_cast<size_t>(&g - geometries.data()),
                         Eigen::Vector2d(ra.x(), -ra.y()), Eigen::Vector2d(rb.x(), -rb.y())});
    }
  }
  return matches;
}

namespace {

// Layout of one component's images (scene indices).
struct PlacedImage {
  int i = 0;
  double height = 0, heading_deg = 0;
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
};

struct ComponentPlacement {
  std::vector<PlacedImage> images;
  double match_sigma = 0;
};

// The layout of one component: free IRLS, then with GNSS the similarity to
// the fixes and the anchored pass.
ComponentPlacement LayoutComponent(const InitializationOptions& options,
                                   const std::vector<ImageFeatures>& features,
                                   const std::vector<TwoViewGeometry>& geometries,
                                   const Scene& scene_in, const std::vector<int>& members,
                                   const std::vector<std::vector<int>>& adj, bool use_gnss) {
  const Scene* scene = &scene_in;
  std::map<int, int> local;
  for (size_t k = 0; k < members.size(); ++k) local[members[k]] = static_cast<int>(k);
  const int m = static_cast<int>(members.size());
  LayoutProblem problem;
  problem.m = m;
  problem.matches = CollectLayoutMatches(options, features, geometries, *scene, local);
  const std::vector<LayoutMatch>& matches = problem.matches;
  // Reference image (no GNSS): the best connected one.
  int ref = 0;
  for (int k = 1; k < m; ++k)
    if (adj[members[k]].size() > adj[members[ref]].size()) ref = k;
  problem.ref = ref;

  // Robust scale of match residuals (units of the reference height).
  LayoutState state;
  state.weights.assign(matches.size(), 1.0);
  state.x = Eigen::VectorXd::Zero(4 * m);
  Eigen::VectorXd& x = state.x;
  // Local indices with GNSS and their receiver sigma (m).
  for (int k = 0; k < m; ++k) {
    const Image& im = scene->images[members[k]];
    if (!HasGnssPosition(im)) continue;
    problem.idx.push_back(k);
    problem.gnss.push_back(im.prior.position_in_world);
    const double sh = std::hypot(im.prior.sigma_m.x(), im.prior.sigma_m.y()) / std::sqrt(2.0);
    problem.gnss_sigma.push_back(std::isfinite(sh) && sh > 0 ? sh : options.gnss_sigma_m);
  }
  problem.pair_size.assign(geometries.size(), 0);
  for (const auto& mt : matches) problem.pair_size[mt.pair] += 1;
  SolveLayoutIrls(options, problem, options.irls_iterations, false, &state);
  // With GNSS: the 2D similarity (complex s, tau: g -> s g + tau) that
  // maps layout centres to GNSS positions, robust (Huber IRLS), then
  // applied to every image: m_i -> s m_i, t_i -> s t_i + tau.
  if (use_gnss) {
    const std::complex<double> s = MapLayoutToGnss(options, problem, &x);
    state.sigma *= std::abs(s);
    if (options.anchor_to_gnss && problem.idx.size() >= 3) {
      const double floor_m = PrepareGnssAnchors(options, geometries, *scene, local, x, &problem);
      const double h_scale = problem.h_scale;
      const Eigen::VectorXd x_first = x;
      SolveLayoutIrls(options, problem, options.irls_iterations, true, &state);
      const std::vector<double>& weights = state.weights;
      {
        int accepted_matches = 0;
        for (double wgt : weights) accepted_matches += wgt > 0;
        LogDebug("init", Str() << "component of " << m << " images anchored to GNSS: "
                               << accepted_matches << " of " << matches.size()
                               << " matches in accepted pairs, anchor sigma >= " << floor_m
                               << " m, height scale " << h_scale << " m");
      }
      // Images left without an accepted pair keep their first-pass
      // placement (their similarity is otherwise undetermined).
      std::vector<int> accepted(m, 0);
      for (size_t k = 0; k < matches.size(); ++k)
        if (weights[k] > 0) ++accepted[matches[k].a], ++accepted[matches[k].b];
      for (int k = 0; k < m; ++k)
        if (accepted[k] == 0) x.segment<4>(4 * k) = x_first.segment<4>(4 * k);
    }
  }
  ComponentPlacement out;
  out.match_sigma = state.sigma;
  for (int k = 0; k < m; ++k) {
    const double a = x(4 * k), b = x(4 * k + 1);
    const double h = std::hypot(a, b);
    if (!(h > 0) || !std::isfinite(h)) continue;
    out.images.push_back({members[k], h, std::atan2(-b, a) * 180.0 / M_PI,
                          Eigen::Vector2d(x(4 * k + 2), x(4 * k + 3))});
  }
  return out;
}

}  // namespace

InitializationSummary InitializePoses(const InitializationOptions& options,
                                      const std::vector<ImageFeatures>& features,
                                      const std::vector<TwoViewGeometry>& geometries, Scene* scene,
                                      std::vector<char>* initialized) {
  std::string err;
  if (!options.Check(&err)) throw Error(err);
  Timer timer;
  InitializationSummary summary;
  const int n = static_cast<int>(scene->images.size());
  initialized->assign(n, 0);

  // Connected components of the verified-pair graph.
  std::vector<std::vector<int>> adj;
  const std::vector<std::vector<int>> components = PairGraphComponents(n, geometries, &adj);
  int num_gnss_total = 0;
  for (const auto& im : scene->images) num_gnss_total += HasGnssPosition(im);
  summary.used_gnss = num_gnss_total >= 2;

  std::vector<double> heights(n, 0), headings(n, 0);
  std::vector<Eigen::Vector2d> centers(n, Eigen::Vector2d::Zero());
  std::vector<double> gnss_sq, match_sigmas;
  for (size_t c = 0; c < components.size(); ++c) {
    const auto& members = components[c];
    if (static_cast<int>(members.size()) < options.min_component_size) continue;
    int comp_gnss = 0;
    for (int i : members) comp_gnss += HasGnssPosition(scene->images[i]);
    const bool use_gnss = summary.used_gnss && comp_gnss >= 2;
    // Without GNSS only the largest component can be placed (arbitrary frame).
    if (!use_gnss && c > 0) continue;
    const ComponentPlacement placed =
        LayoutComponent(options, features, geometries, *scene, members, adj, use_gnss);
    match_sigmas.push_back(placed.match_sigma);
    for (const PlacedImage& p : placed.images) {
      const int i = p.i;
      heights[i] = p.height;
      headings[i] = p.heading_deg;
      centers[i] = p.center;
      (*initialized)[i] = 1;
      if (use_gnss && HasGnssPosition(scene->images[i]))
        gnss_sq.push_back(
            (centers[i] - scene->images[i].prior.position_in_world.head<2>()).squaredNorm());
    }
    ++summary.num_components;
    summary.largest_component =
        std::max<int>(summary.largest_component, static_cast<int>(members.size()));
  }

  // Ground height from GNSS up minus the layout height.
  std::vector<double> ground_samples, hs;
  for (int i = 0; i < n; ++i) {
    if (!(*initialized)[i]) continue;
    hs.push_back(heights[i]);
    if (summary.used_gnss && HasGnssPosition(scene->images[i]))
      ground_samples.push_back(scene->images[i].prior.position_in_world.z() - heights[i]);
  }
  summary.ground_up_m = ground_samples.empty() ? 0.0 : Median(ground_samples, 0);
  summary.median_height_m = Median(hs, 0);
  for (int i = 0; i < n; ++i) {
    if (!(*initialized)[i]) continue;
    Image& im = scene->images[i];
    // Nadir at the layout's heading; given attitudes are applied after
    // the layout (sfm/given_attitudes.h).
    const Eigen::Matrix3d world_from_cam = NadirWorldFromCam(headings[i]);
    const Eigen::Vector3d center(centers[i].x(), centers[i].y(), summary.ground_up_m + heights[i]);
    const Eigen::Quaterniond q_cw(world_from_cam.transpose());
    im.cam_from_world = Rigid3d(q_cw, -(q_cw * center));
    ++summary.num_initialized;
  }
  double sq = 0;
  for (double v : gnss_sq) sq += v;
  summary.gnss_rms_m = gnss_sq.empty() ? 0 : std::sqrt(sq / gnss_sq.size());
  summary.match_sigma_m = match_sigmas.empty() ? 0 : match_sigmas[0];
  summary.seconds = timer.ElapsedSeconds();
  LogInfo("init", Str() << summary.num_initialized << " of " << n
                        << " images placed by the layout (" << summary.num_components
                        << " component(s), largest " << summary.largest_component
                        << (summary.used_gnss ? ", GNSS" : ", no GNSS") << "), ground up "
                        << summary.ground_up_m << " m, median height " << summary.median_height_m
                        << ", GNSS horizontal RMS " << summary.gnss_rms_m << " m, "
                        << summary.seconds << " s");
  return summary;
}

}  // namespace evortho
