#include "sfm/initialization.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <map>
#include <numeric>

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include "core/attitude.h"
#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"

namespace evortho {
namespace {

struct LayoutMatch {
  int a, b;              // local indices within the component
  size_t pair;           // index into the geometries
  Eigen::Vector2d wa, wb;  // (x, -y) normalised
};

bool HasGnss(const Image& im) {
  return im.prior.valid && im.prior.position_in_world.allFinite();
}

}  // namespace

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
  if (!(anchor_tilt_deg >= 0 && anchor_tilt_deg < 45)) return fail("anchor_tilt_deg must be in [0, 45)");
  if (!(max_pair_residual_sigmas > 0)) return fail("max_pair_residual_sigmas must be > 0");
  if (!(min_pair_residual_fraction >= 0)) return fail("min_pair_residual_fraction must be >= 0");
  return true;
}

Eigen::Matrix3d NadirWorldFromCam(double heading_deg) {
  return WorldFromCamRotation(Attitude{heading_deg, -90, 0});
}

InitializationSummary InitializePoses(const InitializationOptions& options,
                                      const std::vector<ImageFeatures>& features,
                                      const std::vector<TwoViewGeometry>& geometries,
                                      Scene* scene, std::vector<char>* initialized) {
  std::string err;
  if (!options.Check(&err)) throw Error(err);
  Timer timer;
  InitializationSummary summary;
  const int n = static_cast<int>(scene->images.size());
  initialized->assign(n, 0);

  // Connected components of the verified-pair graph.
  std::vector<int> comp(n, -1);
  std::vector<std::vector<int>> adj(n);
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
  int num_gnss_total = 0;
  for (const auto& im : scene->images) num_gnss_total += HasGnss(im);
  summary.used_gnss = num_gnss_total >= 2;

  std::vector<double> heights(n, 0), headings(n, 0);
  std::vector<Eigen::Vector2d> centers(n, Eigen::Vector2d::Zero());
  std::vector<double> gnss_sq, match_sigmas;
  for (size_t c = 0; c < components.size(); ++c) {
    const auto& members = components[c];
    if (static_cast<int>(members.size()) < options.min_component_size) continue;
    int comp_gnss = 0;
    for (int i : members) comp_gnss += HasGnss(scene->images[i]);
    const bool use_gnss = summary.used_gnss && comp_gnss >= 2;
    // Without GNSS only the largest component can be placed (arbitrary frame).
    if (!use_gnss && c > 0) continue;
    std::map<int, int> local;
    for (size_t k = 0; k < members.size(); ++k) local[members[k]] = static_cast<int>(k);
    const int m = static_cast<int>(members.size());

    std::vector<LayoutMatch> matches;
    for (const auto& g : geometries) {
      auto ia = local.find(g.image_a), ib = local.find(g.image_b);
      if (ia == local.end() || ib == local.end() || g.inliers.empty()) continue;
      const Camera& ca = scene->cameras.at(scene->images[g.image_a].camera_id);
      const Camera& cb = scene->cameras.at(scene->images[g.image_b].camera_id);
      const size_t count = std::min<size_t>(options.max_matches_per_pair, g.inliers.size());
      for (size_t s = 0; s < count; ++s) {
        const auto& mt = g.inliers[s * g.inliers.size() / count];
        const Eigen::Vector2f& pa = features[g.image_a].keypoints[mt.first];
        const Eigen::Vector2f& pb = features[g.image_b].keypoints[mt.second];
        const Eigen::Vector3d ra = ca.CamFromImg(pa.cast<double>());
        const Eigen::Vector3d rb = cb.CamFromImg(pb.cast<double>());
        matches.push_back({ia->second, ib->second, static_cast<size_t>(&g - geometries.data()),
                           Eigen::Vector2d(ra.x(), -ra.y()),
                           Eigen::Vector2d(rb.x(), -rb.y())});
      }
    }
    // Reference image (no GNSS): the best connected one.
    int ref = 0;
    for (int k = 1; k < m; ++k)
      if (adj[members[k]].size() > adj[members[ref]].size()) ref = k;

    // Robust scale of match residuals (units of the reference height).
    double sigma = 0.01;
    std::vector<double> weights(matches.size(), 1.0);
    Eigen::VectorXd x = Eigen::VectorXd::Zero(4 * m);
    // Local indices with GNSS and their receiver sigma (m).
    std::vector<int> idx;
    std::vector<double> gnss_sigma;
    for (int k = 0; k < m; ++k) {
      const Image& im = scene->images[members[k]];
      if (!HasGnss(im)) continue;
      idx.push_back(k);
      const double sh = std::hypot(im.prior.sigma_m.x(), im.prior.sigma_m.y()) / std::sqrt(2.0);
      gnss_sigma.push_back(std::isfinite(sh) && sh > 0 ? sh : options.gnss_sigma_m);
    }
    // Image point below the camera (normalised (x, -y)), shared by the
    // component: the layout maps it to the camera's horizontal position.
    Eigen::Vector2d w_nadir = Eigen::Vector2d::Zero();
    // IRLS passes. Free: the reference image fixes the gauge (a = 1, b = 0,
    // t = 0). Anchored (after the similarity to GNSS, x in metres): t_i ~
    // GNSS_i fix the gauge, and pairs that contradict the GNSS layout (false
    // matches of weak night frames placed images tens of metres off) are
    // rejected whole.
    auto residuals = [&]() {
      std::vector<double> res(matches.size());
      for (size_t k = 0; k < matches.size(); ++k) {
        const auto& mt = matches[k];
        auto ground = [&](int i, const Eigen::Vector2d& w) {
          const double a = x(4 * i), b = x(4 * i + 1);
          return Eigen::Vector2d(a * w.x() - b * w.y() + x(4 * i + 2),
                                 b * w.x() + a * w.y() + x(4 * i + 3));
        };
        res[k] = (ground(mt.a, mt.wa) - ground(mt.b, mt.wb)).norm();
      }
      return res;
    };
    std::vector<double> anchor_sigma;
    Eigen::VectorXd u_scale;
    std::vector<double> pair_size(geometries.size(), 0);
    for (const auto& mt : matches) pair_size[mt.pair] += 1;
    double c_scale = 0, h_scale = 0;
    auto irls = [&](int iterations, bool anchored) {
      for (int iter = 0; iter < iterations; ++iter) {
        std::vector<Eigen::Triplet<double>> trip;
        Eigen::VectorXd rhs = Eigen::VectorXd::Zero(4 * m);
        trip.reserve(matches.size() * 64 + 16 * m);
        auto add_block = [&](int r0, int c0, const Eigen::Matrix4d& blk) {
          for (int r = 0; r < 4; ++r)
            for (int cc = 0; cc < 4; ++cc)
              if (blk(r, cc) != 0) trip.emplace_back(r0 + r, c0 + cc, blk(r, cc));
        };
        for (size_t k = 0; k < matches.size(); ++k) {
          if (weights[k] <= 0) continue;
          const auto& mt = matches[k];
          Eigen::Matrix<double, 2, 4> Aa, Ab;
          Aa << mt.wa.x(), -mt.wa.y(), 1, 0, mt.wa.y(), mt.wa.x(), 0, 1;
          Ab << mt.wb.x(), -mt.wb.y(), 1, 0, mt.wb.y(), mt.wb.x(), 0, 1;
          // Anchored: each pair weighs as one match (its matches share the
          // errors of the planar model), else the matches outweigh the
          // anchors and the layout shrinks towards its centre.
          const double w = weights[k] / (sigma * sigma) / (anchored ? pair_size[mt.pair] : 1);
          add_block(4 * mt.a, 4 * mt.a, w * Aa.transpose() * Aa);
          add_block(4 * mt.b, 4 * mt.b, w * Ab.transpose() * Ab);
          add_block(4 * mt.a, 4 * mt.b, -w * Aa.transpose() * Ab);
          add_block(4 * mt.b, 4 * mt.a, -w * Ab.transpose() * Aa);
        }
        for (int k = 0; k < m; ++k)  // tiny Tikhonov term: isolated unknowns
          for (int d = 0; d < 4; ++d) trip.emplace_back(4 * k + d, 4 * k + d, 1e-9);
        if (anchored) {
          Eigen::Matrix<double, 2, 4> An;
          An << w_nadir.x(), -w_nadir.y(), 1, 0, w_nadir.y(), w_nadir.x(), 0, 1;
          for (size_t q = 0; q < idx.size(); ++q) {
            const int k = idx[q];
            const auto& g = scene->images[members[k]].prior.position_in_world;
            const double w = 1.0 / (anchor_sigma[q] * anchor_sigma[q]);
            add_block(4 * k, 4 * k, w * An.transpose() * An);
            rhs.segment<4>(4 * k) += w * An.transpose() * g.head<2>();
          }
        } else {
          // Gauge: the reference image at a = 1, b = 0, t = 0. (Soft GNSS
          // priors before the scale is known would let the layout shrink.)
          const double w_ref = 1e8;
          for (int d = 0; d < 4; ++d) trip.emplace_back(4 * ref + d, 4 * ref + d, w_ref);
          rhs(4 * ref) += w_ref;
        }
        Eigen::SparseMatrix<double> N(4 * m, 4 * m);
        N.setFromTriplets(trip.begin(), trip.end());
        Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(N);
        if (solver.info() != Eigen::Success) break;
        x = solver.solve(rhs);
        if (anchored) {
          // Scale gauge: ground residuals shrink with the layout, so the
          // mean height along each image's first-layout heading is held at
          // the median first-layout height (one linear constraint, exact by
          // a rank-one correction).
          const Eigen::VectorXd v = solver.solve(u_scale);
          const double uv = u_scale.dot(v);
          if (uv > 0) x -= v * ((u_scale.dot(x) - c_scale) / uv);
        }
        // Residuals -> robust sigma (MAD) and Huber weights.
        const std::vector<double> res = residuals();
        // The robust spread of these residuals sets the Huber weights and
        // the pair test. Anchored, the sigma of the normal equations stays
        // that of the first layout: re-estimated, it would follow a
        // shrinking layout down and shrink it further.
        const double spread = std::max(1e-9, 1.4826 * Median(res, 0) / std::sqrt(2.0) * 1.2);
        if (!anchored) sigma = spread;
        for (size_t k = 0; k < matches.size(); ++k) {
          const double r = res[k] / (spread * std::sqrt(2.0));
          weights[k] = r <= options.huber_k ? 1.0 : options.huber_k / r;
        }
        if (anchored) {
          // A pair whose median residual is far beyond the others' is false.
          std::vector<std::vector<double>> per_pair(geometries.size());
          for (size_t k = 0; k < matches.size(); ++k) per_pair[matches[k].pair].push_back(res[k]);
          std::vector<double> pair_median(geometries.size(), 0);
          for (size_t p = 0; p < geometries.size(); ++p)
            if (!per_pair[p].empty()) pair_median[p] = Median(per_pair[p], 0);
          for (size_t k = 0; k < matches.size(); ++k)
            if (pair_median[matches[k].pair] >
                std::max(options.max_pair_residual_sigmas * spread,
                         options.min_pair_residual_fraction * h_scale))
              weights[k] = 0;
        }
      }
    };
    irls(options.irls_iterations, false);
    // With GNSS: the 2D similarity (complex s, tau: g -> s g + tau) that
    // maps layout centres to GNSS positions, robust (Huber IRLS), then
    // applied to every image: m_i -> s m_i, t_i -> s t_i + tau.
    if (use_gnss) {
      std::vector<double> wk(idx.size(), 1.0);
      std::complex<double> s(1, 0), tau(0, 0);
      for (int iter = 0; iter < 6; ++iter) {
        std::complex<double> zc(0, 0), gc(0, 0);
        double wsum = 0;
        for (size_t q = 0; q < idx.size(); ++q) {
          const int k = idx[q];
          const auto& g = scene->images[members[k]].prior.position_in_world;
          zc += wk[q] * std::complex<double>(x(4 * k + 2), x(4 * k + 3));
          gc += wk[q] * std::complex<double>(g.x(), g.y());
          wsum += wk[q];
        }
        zc /= wsum;
        gc /= wsum;
        std::complex<double> num(0, 0);
        double den = 0;
        for (size_t q = 0; q < idx.size(); ++q) {
          const int k = idx[q];
          const auto& g = scene->images[members[k]].prior.position_in_world;
          const std::complex<double> z = std::complex<double>(x(4 * k + 2), x(4 * k + 3)) - zc;
          num += wk[q] * std::conj(z) * (std::complex<double>(g.x(), g.y()) - gc);
          den += wk[q] * std::norm(z);
        }
        if (!(den > 0)) break;
        s = num / den;
        tau = gc - s * zc;
        std::vector<double> res;
        for (int k : idx) {
          const auto& g = scene->images[members[k]].prior.position_in_world;
          res.push_back(std::abs(s * std::complex<double>(x(4 * k + 2), x(4 * k + 3)) + tau -
                                 std::complex<double>(g.x(), g.y())));
        }
        const double scale = std::max(1e-6, 1.4826 * Median(res, 0));
        for (size_t q = 0; q < idx.size(); ++q) {
          const double r = res[q] / scale;
          wk[q] = r <= options.huber_k ? 1.0 : options.huber_k / r;
        }
      }
      for (int k = 0; k < m; ++k) {
        const std::complex<double> mk = s * std::complex<double>(x(4 * k), x(4 * k + 1));
        const std::complex<double> tk =
            s * std::complex<double>(x(4 * k + 2), x(4 * k + 3)) + tau;
        x(4 * k) = mk.real();
        x(4 * k + 1) = mk.imag();
        x(4 * k + 2) = tk.real();
        x(4 * k + 3) = tk.imag();
      }
      sigma *= std::abs(s);
      if (options.anchor_to_gnss && idx.size() >= 3) {
        std::vector<double> wx, wy, hs;
        for (int k : idx) {
          const double a = x(4 * k), b = x(4 * k + 1), n2 = a * a + b * b;
          if (!(n2 > 0)) continue;
          const Eigen::Vector2d d =
              scene->images[members[k]].prior.position_in_world.head<2>() - x.segment<2>(4 * k + 2);
          wx.push_back((a * d.x() + b * d.y()) / n2);
          wy.push_back((-b * d.x() + a * d.y()) / n2);
          hs.push_back(std::sqrt(n2));
        }
        w_nadir = Eigen::Vector2d(Median(wx, 0), Median(wy, 0));
        std::vector<double> all_h;
        for (int k = 0; k < m; ++k) all_h.push_back(x.segment<2>(4 * k).norm());
        // Height from GNSS baselines: per pair, the first layout's baseline
        // in units of the pair's height is scale-free and local, so GNSS
        // baseline / that ratio is the height even where the layout drifted.
        std::vector<double> pair_h;
        for (const auto& g : geometries) {
          auto ia = local.find(g.image_a), ib = local.find(g.image_b);
          if (ia == local.end() || ib == local.end()) continue;
          const Image& A = scene->images[g.image_a];
          const Image& B = scene->images[g.image_b];
          if (!HasGnss(A) || !HasGnss(B)) continue;
          const double baseline_m =
              (A.prior.position_in_world - B.prior.position_in_world).head<2>().norm();
          const double h_layout = 0.5 * (all_h[ia->second] + all_h[ib->second]);
          const double ratio =
              (x.segment<2>(4 * ia->second + 2) - x.segment<2>(4 * ib->second + 2)).norm() / h_layout;
          if (baseline_m > 3 * gnss_sigma[0] && baseline_m > 0.5 && ratio > 1e-3 && std::isfinite(ratio))
            pair_h.push_back(baseline_m / ratio);
        }
        const double h_med = pair_h.size() >= 3 ? Median(pair_h, 0) : Median(all_h, 0);
        h_scale = h_med;
        u_scale = Eigen::VectorXd::Zero(4 * m);
        c_scale = 0;
        for (int k = 0; k < m; ++k) {
          if (!(all_h[k] > 0)) continue;
          u_scale.segment<2>(4 * k) = x.segment<2>(4 * k) / all_h[k];
          c_scale += h_med;
        }
        // Tilts move the nadir point by about height x tilt per image.
        const double floor_m = std::max(options.min_anchor_sigma_m,
                                        Median(hs, 0) * std::tan(options.anchor_tilt_deg * M_PI / 180));
        for (double sg : gnss_sigma) anchor_sigma.push_back(std::max(sg, floor_m));
        const Eigen::VectorXd x_first = x;
        irls(options.irls_iterations, true);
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
    match_sigmas.push_back(sigma);
    for (int k = 0; k < m; ++k) {
      const int i = members[k];
      const double a = x(4 * k), b = x(4 * k + 1);
      const double h = std::hypot(a, b);
      if (!(h > 0) || !std::isfinite(h)) continue;
      heights[i] = h;
      headings[i] = std::atan2(-b, a) * 180.0 / M_PI;
      centers[i] = Eigen::Vector2d(x(4 * k + 2), x(4 * k + 3));
      (*initialized)[i] = 1;
      if (use_gnss && HasGnss(scene->images[i]))
        gnss_sq.push_back((centers[i] - scene->images[i].prior.position_in_world.head<2>())
                              .squaredNorm());
    }
    ++summary.num_components;
    summary.largest_component = std::max<int>(summary.largest_component, m);
  }

  // Ground height from GNSS up minus the layout height.
  std::vector<double> ground_samples, hs;
  for (int i = 0; i < n; ++i) {
    if (!(*initialized)[i]) continue;
    hs.push_back(heights[i]);
    if (summary.used_gnss && HasGnss(scene->images[i]))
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
    const Eigen::Vector3d center(centers[i].x(), centers[i].y(),
                                 summary.ground_up_m + heights[i]);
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
                        << summary.ground_up_m << " m, median height "
                        << summary.median_height_m << ", GNSS horizontal RMS "
                        << summary.gnss_rms_m << " m, " << summary.seconds << " s");
  return summary;
}

}  // namespace evortho
