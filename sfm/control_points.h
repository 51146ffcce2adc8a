// Ground control points and checkpoints against the final model (issue 15
// item 4): each point is intersected (DLT) from the registered images that
// see it, and its error against the given coordinates is reported per axis,
// as Pix4D and Metashape users expect; checkpoints were held out of the
// adjustment, so theirs is an independent accuracy figure.
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"
#include "io/gcp.h"

namespace evortho {

struct ControlPointOptions {
  // Sigma of the given GCP coordinates (m): east/north, up.
  double sigma_h_m = 0.02;
  double sigma_v_m = 0.03;
  bool Check(std::string* error) const;
};

// Adds the points of a gcp_list.txt to scene.control_points (checkpoint =
// held out), matching image names against Scene::images names (and their
// file names without folder). Returns the number of observations matched;
// rows naming an unknown image are skipped with a warning.
int AddControlPoints(const ControlPointOptions& options, const GcpFile& file, bool checkpoint,
                     Scene* scene);

struct ControlPointError {
  std::string name;
  bool checkpoint = false;
  int views = 0;  // registered images used
  Eigen::Vector3d error_m =
      Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());  // model - given, ENU
};

struct ControlPointSummary {
  std::vector<ControlPointError> points;
  int gcps_evaluated = 0, checkpoints_evaluated = 0;
  Eigen::Vector3d gcp_rmse_m = Eigen::Vector3d::Zero();  // X (east), Y (north), Z (up)
  Eigen::Vector3d checkpoint_rmse_m = Eigen::Vector3d::Zero();
  std::string BriefReport() const;
};

// Points seen by >= 2 registered images (pose_source kSfm or kGiven).
ControlPointSummary EvaluateControlPoints(const Scene& scene);

}  // namespace evortho
