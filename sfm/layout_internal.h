// The parts of InitializePoses (sfm/initialization.h): the verified-pair
// graph, the matches of a component, the linear layout solved by IRLS
// (free, then anchored to GNSS), the robust 2D similarity to GNSS and the
// anchors of the second pass. The unknowns of a component of m images are
// x = (a_k, b_k, tx_k, ty_k) for k < m: g = [a -b; b a] w + t. Internal to
// evortho_sfm (not installed).
#pragma once

#include <complex>
#include <map>
#include <vector>

#include <Eigen/Core>

#include "core/scene.h"
#include "sfm/features.h"
#include "sfm/initialization.h"
#include "sfm/matching.h"

namespace evortho {

struct LayoutMatch {
  int a, b;                // local indices within the component
  size_t pair;             // index into the geometries
  Eigen::Vector2d wa, wb;  // (x, -y) normalised
};

// One component's layout problem.
struct LayoutProblem {
  int m = 0;  // images
  std::vector<LayoutMatch> matches;
  std::vector<double> pair_size;  // matches per geometry
  int ref = 0;                    // gauge of the free pass (local index)
  // Images with GNSS: local index, GNSS position, receiver sigma (m).
  std::vector<int> idx;
  std::vector<Eigen::Vector3d> gnss;
  std::vector<double> gnss_sigma;
  // Anchored pass (PrepareGnssAnchors): sigma per GNSS image, the image
  // point below the camera, the scale constraint u_scale . x = c_scale and
  // the height scale for the pair test.
  std::vector<double> anchor_sigma;
  Eigen::Vector2d w_nadir = Eigen::Vector2d::Zero();
  Eigen::VectorXd u_scale;
  double c_scale = 0, h_scale = 0;
};

// The solution and its robust weights.
struct LayoutState {
  Eigen::VectorXd x;
  std::vector<double> weights;  // per match; 0 = rejected
  double sigma = 0.01;          // robust scale of the match residuals
};

bool HasGnssPosition(const Image& im);

// Connected components of the verified-pair graph, largest first (images
// without a verified pair are in none); `adjacency` per image.
std::vector<std::vector<int>> PairGraphComponents(int num_images,
                                                  const std::vector<TwoViewGeometry>& geometries,
                                                  std::vector<std::vector<int>>* adjacency);

// Up to max_matches_per_pair evenly sampled inliers of every pair within
// the component (`local`: scene index -> local index), undistorted.
std::vector<LayoutMatch> CollectLayoutMatches(const InitializationOptions& options,
                                              const std::vector<ImageFeatures>& features,
                                              const std::vector<TwoViewGeometry>& geometries,
                                              const Scene& scene, const std::map<int, int>& local);

// Ground distance between the two ends of each match under layout x.
std::vector<double> LayoutResiduals(const LayoutProblem& problem, const Eigen::VectorXd& x);

// IRLS passes. Free: the reference image fixes the gauge (a = 1, b = 0,
// t = 0). Anchored (x in metres): each GNSS image's nadir point on its
// GNSS position, the scale held by one constraint, and pairs that
// contradict the layout rejected whole.
void SolveLayoutIrls(const InitializationOptions& options, const LayoutProblem& problem,
                     int iterations, bool anchored, LayoutState* state);

// The robust (Huber IRLS) 2D similarity g -> s g + tau from the layout
// centres of the GNSS images to their GNSS positions, applied to every
// image (m_k -> s m_k, t_k -> s t_k + tau); returns s.
std::complex<double> MapLayoutToGnss(const InitializationOptions& options,
                                     const LayoutProblem& problem, Eigen::VectorXd* x);

// The anchors of the second pass from the first layout x (in metres): the
// nadir point, the scale constraint (heights from GNSS baselines of the
// component's pairs) and the anchor sigmas. Returns the anchor sigma floor
// (m).
double PrepareGnssAnchors(const InitializationOptions& options,
                          const std::vector<TwoViewGeometry>& geometries, const Scene& scene,
                          const std::map<int, int>& local, const Eigen::VectorXd& x,
                          LayoutProblem* problem);

}  // namespace evortho
