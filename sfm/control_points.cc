#include "sfm/control_points.h"

#include <filesystem>
#include <map>

#include "core/error.h"
#include "core/logging.h"
#include "sfm/triangulation.h"

namespace evortho {

bool ControlPointOptions::Check(std::string* error) const {
  if (!(sigma_h_m > 0) || !(sigma_v_m > 0)) {
    *error = "GCP sigmas must be > 0";
    return false;
  }
  return true;
}

std::string ControlPointSummary::BriefReport() const {
  return Str() << gcps_evaluated << " GCPs (RMSE X " << gcp_rmse_m.x() << ", Y " << gcp_rmse_m.y()
               << ", Z " << gcp_rmse_m.z() << " m), " << checkpoints_evaluated
               << " checkpoints (RMSE X " << checkpoint_rmse_m.x() << ", Y "
               << checkpoint_rmse_m.y() << ", Z " << checkpoint_rmse_m.z() << " m)";
}

int AddControlPoints(const ControlPointOptions& options, const GcpFile& file, bool checkpoint,
                     Scene* scene) {
  std::string error;
  if (!options.Check(&error)) throw Error("control point options: " + error, file.path);
  if (!scene->site.valid())
    throw Error("ground control points need a site frame (GNSS positions)", file.path);
  std::map<std::string, int> by_name;
  for (size_t i = 0; i < scene->images.size(); ++i) {
    by_name[scene->images[i].name] = static_cast<int>(i);
    by_name[std::filesystem::path(scene->images[i].name).filename().string()] = static_cast<int>(i);
  }
  std::map<std::string, size_t> point_of;
  int matched = 0, unknown = 0;
  for (const GcpObservation& o : file.observations) {
    const auto im = by_name.find(o.image_name);
    if (im == by_name.end()) {
      ++unknown;
      continue;
    }
    auto it = point_of.find(o.gcp_name);
    if (it == point_of.end()) {
      ControlPoint cp;
      cp.name = o.gcp_name;
      cp.checkpoint = checkpoint;
      cp.position_in_world = scene->site.EnuFromGeodetic(o.geodetic);
      cp.sigma_m = Eigen::Vector3d(options.sigma_h_m, options.sigma_h_m, options.sigma_v_m);
      scene->control_points.push_back(cp);
      it = point_of.emplace(o.gcp_name, scene->control_points.size() - 1).first;
    }
    // gcp_list pixels count from the image corner; evortho's pixel centres
    // are at integers.
    scene->control_points[it->second].observations.push_back(
        {im->second, o.pixel_from_corner - Eigen::Vector2d(0.5, 0.5)});
    ++matched;
  }
  if (unknown > 0)
    LogWarning("gcp", Str() << file.path << ": " << unknown
                            << " rows name images that are not in the folder");
  if (matched == 0) throw Error("no row names an image of the frames folder", file.path);
  LogInfo("gcp", Str() << file.path << ": " << point_of.size()
                       << (checkpoint ? " checkpoints" : " GCPs") << ", " << matched
                       << " observations");
  return matched;
}

ControlPointSummary EvaluateControlPoints(const Scene& scene) {
  ControlPointSummary s;
  Eigen::Vector3d sq_gcp = Eigen::Vector3d::Zero(), sq_chk = Eigen::Vector3d::Zero();
  for (const ControlPoint& cp : scene.control_points) {
    ControlPointError e;
    e.name = cp.name;
    e.checkpoint = cp.checkpoint;
    std::vector<TriangulationView> views;
    for (const ControlPoint::Observation& o : cp.observations) {
      const Image& im = scene.images[o.image_idx];
      if (im.pose_source != PoseSource::kSfm && im.pose_source != PoseSource::kGiven) continue;
      views.push_back({&scene.cameras.at(im.camera_id), &im.cam_from_world, o.pixel});
    }
    e.views = static_cast<int>(views.size());
    Eigen::Vector3d x;
    if (views.size() >= 2 && TriangulateDlt(views, &x)) {
      e.error_m = x - cp.position_in_world;
      Eigen::Vector3d& sq = cp.checkpoint ? sq_chk : sq_gcp;
      sq += e.error_m.cwiseProduct(e.error_m);
      ++(cp.checkpoint ? s.checkpoints_evaluated : s.gcps_evaluated);
    }
    s.points.push_back(e);
  }
  if (s.gcps_evaluated) s.gcp_rmse_m = (sq_gcp / s.gcps_evaluated).cwiseSqrt();
  if (s.checkpoints_evaluated) s.checkpoint_rmse_m = (sq_chk / s.checkpoints_evaluated).cwiseSqrt();
  return s;
}

}  // namespace evortho
