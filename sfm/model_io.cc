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
          f.out() << "PINHOLE " << c.width << " " << c.height << " " << c.fx << " " << c.fy << " "
                  << cx << " " << cy;
          break;
        case DistortionModel::kRadTan:
          f.out() << "OPENCV " << c.width << " " << c.height << " " << c.fx << " " << c.fy << " "
                  << cx << " " << cy;
          for (double k : c.coeffs) f.out() << " " << k;
          break;
        case DistortionModel::kEquidistant:
          f.out() << "OPENCV_FISHEYE " << c.width << " " << c.height << " " << c.fx << " " << c.fy
                  << " " << cx << " " << cy;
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
      f.out() << im.image_id << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " "
              << t.x() << " " << t.y() << " " << t.z() << " " << im.camera_id << " " << im.name
              << "\n";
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
    f.out() << p.xyz.x() << " " << p.xyz.y() << " " << p.xyz.z() << " " << int(p.color(0)) << " "
            << int(p.color(1)) << " " << int(p.color(2)) << "\n";
  f.Commit();
}

}  // namespace evortho
