#include "sfm/model_io.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>

#include <Eigen/Dense>

#include "core/error.h"
#include "core/logging.h"
#include "io/csv.h"
#include "io/image_io.h"

namespace evortho {
namespace {

// Opens `path`'s temporary sibling for writing.
class AtomicTextFile {
 public:
  explicit AtomicTextFile(const std::string& path)
      : path_(path), tmp_(TemporaryPathFor(path)), out_(tmp_, std::ios::trunc) {
    if (!out_) throw Error("cannot write file", tmp_);
    out_ << std::setprecision(12);
  }
  std::ofstream& out() { return out_; }
  void Commit() {
    out_.close();
    if (!out_) throw Error("write failed", tmp_);
    CommitTemporary(tmp_, path_);
  }

 private:
  std::string path_, tmp_;
  std::ofstream out_;
};

std::string BaseName(const std::string& p) {
  return std::filesystem::path(p).filename().string();
}

}  // namespace

void WriteColmapText(const Scene& scene, const std::vector<ImageFeatures>* features,
                     const std::string& dir) {
  std::filesystem::create_directories(dir);
  if (features) EVORTHO_CHECK(features->size() == scene.images.size());
  {
    AtomicTextFile f(dir + "/cameras.txt");
    f.out() << "# Camera list with one line of data per camera:\n"
            << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
            << "# Number of cameras: " << scene.cameras.size() << "\n";
    for (const auto& [id, c] : scene.cameras) {
      f.out() << id << " ";
      const double cx = c.cx + 0.5, cy = c.cy + 0.5;
      switch (c.distortion) {
        case DistortionModel::kNone:
          f.out() << "PINHOLE " << c.width << " " << c.height << " " << c.fx << " " << c.fy
                  << " " << cx << " " << cy;
          break;
        case DistortionModel::kRadTan:
          f.out() << "OPENCV " << c.width << " " << c.height << " " << c.fx << " " << c.fy
                  << " " << cx << " " << cy;
          for (double k : c.coeffs) f.out() << " " << k;
          break;
        case DistortionModel::kEquidistant:
          f.out() << "OPENCV_FISHEYE " << c.width << " " << c.height << " " << c.fx << " "
                  << c.fy << " " << cx << " " << cy;
          for (double k : c.coeffs) f.out() << " " << k;
          break;
      }
      f.out() << "\n";
    }
    f.Commit();
  }
  // Per image: list of (x, y, point3D id) and the map (keypoint -> index).
  std::map<int, int> idx_of_id;
  for (size_t i = 0; i < scene.images.size(); ++i) idx_of_id[scene.images[i].image_id] = i;
  std::vector<std::vector<std::pair<int, int>>> obs(scene.images.size());  // (kp, point)
  for (size_t p = 0; p < scene.points.size(); ++p)
    for (const auto& te : scene.points[p].track) {
      auto it = idx_of_id.find(te.image_id);
      if (it != idx_of_id.end()) obs[it->second].emplace_back(te.point2D_idx, static_cast<int>(p));
    }
  // point2D index used in points3D.txt for (image idx, keypoint idx).
  std::vector<std::map<int, int>> p2d_index(scene.images.size());
  {
    AtomicTextFile f(dir + "/images.txt");
    int posed = 0;
    for (const auto& im : scene.images) posed += im.HasPose();
    f.out() << "# Image list with two lines of data per image:\n"
            << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
            << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
            << "# Number of images: " << posed << "\n";
    for (size_t i = 0; i < scene.images.size(); ++i) {
      const Image& im = scene.images[i];
      if (!im.HasPose()) continue;
      const auto& q = im.cam_from_world.rotation;
      const auto& t = im.cam_from_world.translation;
      f.out() << im.image_id << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z()
              << " " << t.x() << " " << t.y() << " " << t.z() << " " << im.camera_id << " "
              << im.name << "\n";
      if (features) {
        const ImageFeatures& fe = (*features)[i];
        std::vector<int> point_of(fe.size(), -1);
        for (const auto& [kp, p] : obs[i])
          if (kp >= 0 && kp < static_cast<int>(fe.size())) point_of[kp] = p;
        for (size_t k = 0; k < fe.size(); ++k) {
          if (k) f.out() << " ";
          f.out() << fe.keypoints[k].x() + 0.5 << " " << fe.keypoints[k].y() + 0.5 << " "
                  << (point_of[k] >= 0 ? point_of[k] + 1 : -1);
          p2d_index[i][static_cast<int>(k)] = static_cast<int>(k);
        }
      } else {
        const Camera& cam = scene.cameras.at(im.camera_id);
        int k = 0;
        for (const auto& [kp, p] : obs[i]) {
          const Eigen::Vector3d pc = im.cam_from_world * scene.points[p].xyz;
          const Eigen::Vector2d px = cam.ImgFromCam(pc);
          if (k) f.out() << " ";
          f.out() << px.x() + 0.5 << " " << px.y() + 0.5 << " " << p + 1;
          p2d_index[i][kp] = k++;
        }
      }
      f.out() << "\n";
    }
    f.Commit();
  }
  {
    AtomicTextFile f(dir + "/points3D.txt");
    f.out() << "# 3D point list with one line of data per point:\n"
            << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
            << "# Number of points: " << scene.points.size() << "\n";
    for (size_t p = 0; p < scene.points.size(); ++p) {
      const Point3D& pt = scene.points[p];
      f.out() << p + 1 << " " << pt.xyz.x() << " " << pt.xyz.y() << " " << pt.xyz.z() << " "
              << int(pt.color(0)) << " " << int(pt.color(1)) << " " << int(pt.color(2)) << " "
              << pt.error_px;
      for (const auto& te : pt.track) {
        auto it = idx_of_id.find(te.image_id);
        if (it == idx_of_id.end()) continue;
        auto jt = p2d_index[it->second].find(te.point2D_idx);
        if (jt == p2d_index[it->second].end()) continue;
        f.out() << " " << te.image_id << " " << jt->second;
      }
      f.out() << "\n";
    }
    f.Commit();
  }
}

void WritePly(const Scene& scene, const std::string& path) {
  AtomicTextFile f(path);
  f.out() << "ply\nformat ascii 1.0\ncomment evortho sparse cloud, local ENU (m)\n"
          << "element vertex " << scene.points.size() << "\n"
          << "property double x\nproperty double y\nproperty double z\n"
          << "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  for (const auto& p : scene.points)
    f.out() << p.xyz.x() << " " << p.xyz.y() << " " << p.xyz.z() << " " << int(p.color(0))
            << " " << int(p.color(1)) << " " << int(p.color(2)) << "\n";
  f.Commit();
}

Eigen::Matrix3d EnuFromUtmRotation(const SiteFrame& site, const Eigen::Vector3d& enu) {
  const Eigen::Vector3d utm = site.UtmFromEnu(enu);
  constexpr double kStep = 1.0;
  Eigen::Matrix3d m;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d(k) = kStep;
    m.col(k) = (site.EnuFromUtm(utm + d) - site.EnuFromUtm(utm - d)) / (2 * kStep);
  }
  // Nearest rotation (drops the UTM scale factor).
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) r = -r;
  return r;
}

void WritePosesCsv(const Scene& scene, const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  for (const auto& im : scene.images) {
    if (!im.HasPose()) continue;
    const Eigen::Vector3d c = CenterInWorld(im.cam_from_world);
    const Eigen::Vector3d utm = scene.site.UtmFromEnu(c);
    const Eigen::Matrix3d world_from_cam = im.cam_from_world.rotation.conjugate().toRotationMatrix();
    const Eigen::Quaterniond q(EnuFromUtmRotation(scene.site, c).transpose() * world_from_cam);
    const char* source = im.pose_source == PoseSource::kSfm      ? "sfm"
                         : im.pose_source == PoseSource::kDirect ? "direct"
                         : im.pose_source == PoseSource::kNeighbour ? "neighbour"
                                                                 : "given";
    rows.push_back({im.name, FormatDouble(utm.x()), FormatDouble(utm.y()),
                    FormatDouble(utm.z()), FormatDouble(q.w()), FormatDouble(q.x()),
                    FormatDouble(q.y()), FormatDouble(q.z()), source});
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

ReadPosesSummary ReadPoses(const ReadPosesOptions& options, const std::string& path,
                           Scene* scene) {
  std::string err;
  if (!options.Check(&err)) throw Error(err, path);
  if (!scene->site.valid()) throw Error("the scene has no site frame for UTM poses", path);
  const CsvTable table = CsvTable::Read(path);
  ReadPosesSummary summary;
  const bool by_name = table.HasColumn("file");
  summary.by_time = !by_name;
  if (!by_name && !table.HasColumn("t"))
    throw Error("pose file needs a 'file' or a 't' column", path, "header");
  const int ce = table.Column("easting"), cn = table.Column("northing"),
            cu = table.Column("up"), cqw = table.Column("qw"), cqx = table.Column("qx"),
            cqy = table.Column("qy"), cqz = table.Column("qz");
  const int csensor = table.HasColumn("sensor") ? table.Column("sensor") : -1;
  struct Row {
    std::string key;
    double t = 0;
    Eigen::Vector3d utm;
    Eigen::Quaterniond q;
  };
  std::vector<Row> rows;
  for (size_t r = 0; r < table.NumRows(); ++r) {
    if (!options.sensor.empty() && csensor >= 0 &&
        table.GetString(r, csensor) != options.sensor)
      continue;
    Row row;
    if (by_name) {
      row.key = BaseName(table.GetString(r, table.Column("file")));
    } else {
      row.t = table.GetDouble(r, table.Column("t"));
    }
    row.utm = Eigen::Vector3d(table.GetDouble(r, ce), table.GetDouble(r, cn),
                              table.GetDouble(r, cu));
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
    const Eigen::Matrix3d world_from_cam = EnuFromUtmRotation(scene->site, c) * q_utm.toRotationMatrix();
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
                         << (by_name ? "by name" : "by time") << ", "
                         << summary.unmatched.size() << " without a pose");
  return summary;
}

}  // namespace evortho
