// The residuals of BundleAdjust (sfm/bundle_adjustment.h) as Ceres cost
// functions, and the losses around them. Internal to evortho_sfm (not
// installed): the parts of the problem builder (sfm/bundle_problem_internal.h)
// and their tests include it.
#pragma once

#include <cmath>
#include <vector>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <Eigen/Core>

#include "core/camera.h"
#include "sfm/bundle_adjustment.h"

namespace evortho {

// Intrinsics block: f, cx, cy, k1, k2. fy = f * aspect; the remaining two
// distortion coefficients stay fixed.
inline constexpr int kNumIntrinsics = 5;

struct ReprojectionCost {
  ReprojectionCost(const Eigen::Vector2d& obs, DistortionModel model, double aspect, double c2,
                   double c3)
      : obs_(obs), model_(model), aspect_(aspect), c2_(c2), c3_(c3) {}

  template <typename T>
  bool operator()(const T* q_cw, const T* center, const T* intr, const T* X, T* residual) const {
    const T d[3] = {X[0] - center[0], X[1] - center[1], X[2] - center[2]};
    T p[3];
    ceres::QuaternionRotatePoint(q_cw, d, p);
    // Points behind the camera give a large but finite residual.
    const T z = p[2] > T(1e-6) ? p[2] : T(1e-6);
    const T u = p[0] / z, v = p[1] / z;
    const T coeffs[4] = {intr[3], intr[4], T(c2_), T(c3_)};
    T ud = T(0), vd = T(0);
    DistortNormalized(model_, coeffs, u, v, &ud, &vd);
    residual[0] = intr[0] * ud + intr[1] - T(obs_.x());
    residual[1] = intr[0] * T(aspect_) * vd + intr[2] - T(obs_.y());
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& obs, DistortionModel model,
                                     double aspect, double c2, double c3) {
    return new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, kNumIntrinsics, 3>(
        new ReprojectionCost(obs, model, aspect, c2, c3));
  }

  Eigen::Vector2d obs_;
  DistortionModel model_;
  double aspect_, c2_, c3_;
};

// (optical axis in the world - prior axis) / sigma: a weak attitude prior
// that holds the tilt, not the heading.
struct AxisPriorCost {
  AxisPriorCost(const Eigen::Vector3d& axis_in_world, double sigma_rad)
      : axis_(axis_in_world.normalized()), inv_sigma_(1.0 / sigma_rad) {}
  template <typename T>
  bool operator()(const T* q_cw, T* residual) const {
    const T q_wc[4] = {q_cw[0], -q_cw[1], -q_cw[2], -q_cw[3]};
    const T z[3] = {T(0), T(0), T(1)};
    T a[3];
    ceres::UnitQuaternionRotatePoint(q_wc, z, a);
    for (int k = 0; k < 3; ++k) residual[k] = (a[k] - T(axis_(k))) * T(inv_sigma_);
    return true;
  }
  Eigen::Vector3d axis_;
  double inv_sigma_;
};

// (C - C_prior) / sigma per axis.
struct PositionPriorCost {
  PositionPriorCost(const Eigen::Vector3d& prior, const Eigen::Vector3d& sigma)
      : prior_(prior), inv_sigma_(sigma.cwiseInverse()) {}
  template <typename T>
  bool operator()(const T* center, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = (center[k] - T(prior_(k))) * T(inv_sigma_(k));
    return true;
  }
  Eigen::Vector3d prior_, inv_sigma_;
};

// Position prior with a time-correlated GNSS bias b(t), linear between two
// knots: (C - g + (1 - w) b_k + w b_k1) / sigma_white (g = truth + b + white).
struct BiasedPositionPriorCost {
  BiasedPositionPriorCost(const Eigen::Vector3d& prior, const Eigen::Vector3d& sigma, double w)
      : prior_(prior), inv_sigma_(sigma.cwiseInverse()), w_(w) {}
  template <typename T>
  bool operator()(const T* center, const T* b0, const T* b1, T* r) const {
    for (int k = 0; k < 3; ++k)
      r[k] = (center[k] - T(prior_(k)) + T(1 - w_) * b0[k] + T(w_) * b1[k]) * T(inv_sigma_(k));
    return true;
  }
  Eigen::Vector3d prior_, inv_sigma_;
  double w_;
};

// No scale in the bias: (sum_k c_k . b_k) / sigma, where c_k collects, over
// the images interpolated from knot k, weight * (fix - centroid) / (N * mean
// radius), so the residual is the mean radial bias over the mean radius.
class BiasScaleCost : public ceres::CostFunction {
 public:
  BiasScaleCost(std::vector<Eigen::Vector3d> coefficients, double sigma)
      : c_(std::move(coefficients)), inv_sigma_(1 / sigma) {
    set_num_residuals(1);
    for (size_t k = 0; k < c_.size(); ++k) mutable_parameter_block_sizes()->push_back(3);
  }
  bool Evaluate(double const* const* b, double* r, double** jac) const override {
    double sum = 0;
    for (size_t k = 0; k < c_.size(); ++k)
      sum += c_[k].dot(Eigen::Vector3d(b[k][0], b[k][1], b[k][2]));
    r[0] = sum * inv_sigma_;
    if (jac) {
      for (size_t k = 0; k < c_.size(); ++k)
        if (jac[k])
          for (int a = 0; a < 3; ++a) jac[k][a] = c_[k](a) * inv_sigma_;
    }
    return true;
  }

 private:
  std::vector<Eigen::Vector3d> c_;
  double inv_sigma_;
};

// First-order Gauss-Markov prior between consecutive bias knots:
// (b1 - phi b0) / (sigma sqrt(1 - phi^2)).
struct GaussMarkovCost {
  GaussMarkovCost(double phi, const Eigen::Vector3d& sigma)
      : phi_(phi), inv_sigma_(sigma.cwiseInverse() / std::sqrt(std::max(1e-12, 1 - phi * phi))) {}
  template <typename T>
  bool operator()(const T* b0, const T* b1, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = (b1[k] - T(phi_) * b0[k]) * T(inv_sigma_(k));
    return true;
  }
  double phi_;
  Eigen::Vector3d inv_sigma_;
};

// Intrinsics prior: (x - x0) / sigma for each of the 5 parameters.
struct IntrinsicsPriorCost {
  IntrinsicsPriorCost(const double* x0, const double* sigma) {
    for (int k = 0; k < kNumIntrinsics; ++k) {
      x0_[k] = x0[k];
      inv_sigma_[k] = 1.0 / sigma[k];
    }
  }
  template <typename T>
  bool operator()(const T* x, T* r) const {
    for (int k = 0; k < kNumIntrinsics; ++k) r[k] = (x[k] - T(x0_[k])) * T(inv_sigma_[k]);
    return true;
  }
  double x0_[kNumIntrinsics], inv_sigma_[kNumIntrinsics];
};

inline ceres::LossFunction* MakeLoss(RobustLoss loss, double scale) {
  switch (loss) {
    case RobustLoss::kTrivial:
      return nullptr;
    case RobustLoss::kHuber:
      return new ceres::HuberLoss(scale);
    case RobustLoss::kSoftL1:
      return new ceres::SoftLOneLoss(scale);
    case RobustLoss::kCauchy:
      return new ceres::CauchyLoss(scale);
  }
  return nullptr;
}

// The robust loss in pixels, weighted by 1/sigma^2.
inline ceres::LossFunction* ReprojectionLoss(const BundleAdjustmentOptions& o) {
  ceres::LossFunction* loss = MakeLoss(o.loss, o.loss_scale_px);
  if (o.reprojection_sigma_px == 1.0) return loss;
  return new ceres::ScaledLoss(loss, 1.0 / (o.reprojection_sigma_px * o.reprojection_sigma_px),
                               ceres::TAKE_OWNERSHIP);
}

inline void IntrinsicsFromCamera(const Camera& c, double* x) {
  x[0] = c.fx;
  x[1] = c.cx;
  x[2] = c.cy;
  x[3] = c.coeffs[0];
  x[4] = c.coeffs[1];
}

}  // namespace evortho
