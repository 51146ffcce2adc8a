#include "io/poses_csv.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include <Eigen/Geometry>

#include "core/error.h"
#include "core/geodesy.h"
#include "core/logging.h"
#include "io/csv.h"

namespace evortho {
namespace {

std::string BaseName(const std::string& p) { return std::filesystem::path(p).filename().string(); }

}  // namespace

void WritePosesCsv(const Scene& scene, const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  for (const auto& im : scene.images) {
    if (!im.HasPose()) continue;
    const Eigen::Vector3d c = CenterInWorld(im.cam_from_world);
    const Eigen::Vector3d utm = scene.site.UtmFromEnu(c);
    const Eigen::Matrix3d world_from_cam =
        im.cam_from_world.rotation.conjugate().toRotationMatrix();
    const Eigen::Quaterniond q(EnuFromUtmRotation(scene.site, c).transpose() * world_from_cam);
    const char* source = im.pose_source == PoseSource::kSfm         ? "sfm"
                         : im.pose_source == PoseSource::kDirect    ? "direct"
                         : im.pose_source == PoseSource::kNeighbour ? "neighbour"
                                                                    : "given";
    rows.push_back({im.name, FormatDouble(utm.x()), FormatDouble(utm.y()), FormatDouble(utm.z()),
                    FormatDouble(q.w()), FormatDouble(q.x()), FormatDouble(q.y()),
                    FormatDouble(q.z()), source});
  }
  WriteCsvAtomic(path, {"file", "easting", "northing", "up", "qw", "qx", "qy", "qz", "source"},
                 rows);
}

bool ReadPosesOptions::Check(std::string* error) const {
  if (!(max_time_offset_s >= 0)) {
    if (error) *error = "poses: max_time_offset_s must be >= 0";
    return false;
  }
  return true;
}

ReadPosesSummary ReadPoses(const ReadPosesOptions& options, const std::string& path, Scene* scene) {
  std::string err;
  if (!options.Check(&err)) throw Error(err, path);
  if (!scene->site.valid()) throw Error("the scene has no site frame for UTM poses", path);
  const CsvTable table = CsvTable::Read(path);
  ReadPosesSummary summary;
  const bool by_name = table.HasColumn("file");
  summary.by_time = !by_name;
  if (!by_name && !table.HasColumn("t"))
    throw Error("pose file needs a 'file' or a 't' column", path, "header");
  const int ce = table.Column("easting"), cn = table.Column("northing"), cu = table.Column("up"),
            cqw = table.Column("qw"), cqx = table.Column("qx"), cqy = table.Column("qy"),
            cqz = table.Column("qz");
  const int csensor = table.HasColumn("sensor") ? table.Column("sensor") : -1;
  struct Row {
    std::string key;
    double t = 0;
    Eigen::Vector3d utm;
    Eigen::Quaterniond q;
  };
  std::vector<Row> rows;
  for (size_t r = 0; r < table.NumRows(); ++r) {
    if (!options.sensor.empty() && csensor >= 0 && table.GetString(r, csensor) != options.sensor)
      continue;
    Row row;
    if (by_name) {
      row.key = BaseName(table.GetString(r, table.Column("file")));
    } else {
      row.t = table.GetDouble(r, table.Column("t"));
    }
    row.utm =
        Eigen::Vector3d(table.GetDouble(r, ce), table.GetDouble(r, cn), table.GetDouble(r, cu));
    const Eigen::Vector4d qv(table.GetDouble(r, cqw), table.GetDouble(r, cqx),
                             table.GetDouble(r, cqy), table.GetDouble(r, cqz));
    if (std::abs(qv.norm() - 1.0) > 1e-3)
      throw Error(Str() << "quaternion is not unit (norm " << qv.norm() << ")", path,
                  table.Where(r, cqw));
    row.q = Eigen::Quaterniond(qv(0), qv(1), qv(2), qv(3)).normalized();
    if (!by_name && !rows.empty() && !(row.t > rows.back().t))
      throw Error("times must increase", path, table.Where(r, table.Column("t")));
    rows.push_back(row);
  }
  summary.num_rows = static_cast<int>(rows.size());
  auto set_pose = [&](Image& im, const Eigen::Vector3d& utm, const Eigen::Quaterniond& q_utm) {
    const Eigen::Vector3d c = scene->site.EnuFromUtm(utm);
    const Eigen::Matrix3d world_from_cam =
        EnuFromUtmRotation(scene->site, c) * q_utm.toRotationMatrix();
    const Eigen::Quaterniond q_cw(world_from_cam.transpose());
    im.cam_from_world = Rigid3d(q_cw, -(q_cw * c));
    im.pose_source = PoseSource::kGiven;
    ++summary.num_matched;
  };
  std::map<std::string, size_t> by_key;
  for (size_t r = 0; r < rows.size(); ++r) by_key[rows[r].key] = r;
  for (auto& im : scene->images) {
    if (by_name) {
      auto it = by_key.find(BaseName(im.name));
      if (it == by_key.end()) {
        summary.unmatched.push_back(im.name);
        continue;
      }
      set_pose(im, rows[it->second].utm, rows[it->second].q);
      continue;
    }
    if (!std::isfinite(im.t_s) || rows.empty()) {
      summary.unmatched.push_back(im.name);
      continue;
    }
    auto it = std::lower_bound(rows.begin(), rows.end(), im.t_s,
                               [](const Row& r, double t) { return r.t < t; });
    // Nearest row within the tolerance.
    const Row* nearest = nullptr;
    double best = options.max_time_offset_s;
    for (auto cand : {it, it == rows.begin() ? it : it - 1}) {
      if (cand == rows.end()) continue;
      const double d = std::abs(cand->t - im.t_s);
      if (d <= best) {
        best = d;
        nearest = &*cand;
      }
    }
    if (nearest) {
      set_pose(im, nearest->utm, nearest->q);
    } else if (options.interpolate && it != rows.begin() && it != rows.end()) {
      const Row& r0 = *(it - 1);
      const Row& r1 = *it;
      const double s = (im.t_s - r0.t) / (r1.t - r0.t);
      set_pose(im, (1 - s) * r0.utm + s * r1.utm, r0.q.slerp(s, r1.q));
    } else {
      summary.unmatched.push_back(im.name);
    }
  }
  LogInfo("poses", Str() << "read " << summary.num_rows << " poses from " << path << ": "
                         << summary.num_matched << " images matched "
                         << (by_name ? "by name" : "by time") << ", " << summary.unmatched.size()
                         << " without a pose");
  return summary;
}

}  // namespace evortho
