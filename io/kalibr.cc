#include "io/kalibr.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "core/error.h"
#include "io/image_io.h"

namespace evortho {
namespace {

std::vector<double> ReadNumbers(const YAML::Node& node, const std::string& path,
                                const std::string& key, size_t expected) {
  if (!node || !node.IsSequence()) throw Error("missing or not a list", path, key);
  std::vector<double> out;
  for (const auto& v : node) {
    if (v.IsSequence()) {
      for (const auto& w : v) out.push_back(w.as<double>());
    } else {
      out.push_back(v.as<double>());
    }
  }
  if (expected && out.size() != expected)
    throw Error(
        "expected " + std::to_string(expected) + " numbers, found " + std::to_string(out.size()),
        path, key);
  for (double d : out)
    if (!std::isfinite(d)) throw Error("value is NaN or infinite", path, key);
  return out;
}

Rigid3d ReadTransform(const YAML::Node& node, const std::string& path, const std::string& key) {
  const auto v = ReadNumbers(node, path, key, 16);
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = v[r * 4 + c];
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3 || R.determinant() < 0)
    throw Error("rotation part is not a rotation matrix", path, key);
  return Rigid3d::FromMatrix(m);
}

void EmitTransform(YAML::Emitter& out, const std::string& key, const Rigid3d& t) {
  const Eigen::Matrix4d m = t.ToMatrix();
  out << YAML::Key << key << YAML::Value << YAML::BeginSeq;
  for (int r = 0; r < 4; ++r) {
    out << YAML::Flow << YAML::BeginSeq;
    for (int c = 0; c < 4; ++c) out << m(r, c);
    out << YAML::EndSeq;
  }
  out << YAML::EndSeq;
}

}  // namespace

std::vector<KalibrCamera> ParseKalibrCamchain(const std::string& text, const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw Error(std::string("invalid YAML: ") + e.what(), path);
  }
  if (!root || !root.IsMap()) throw Error("not a Kalibr camchain (expected cam0: ...)", path);
  std::vector<KalibrCamera> cams;
  for (int i = 0;; ++i) {
    const std::string name = "cam" + std::to_string(i);
    const YAML::Node node = root[name];
    if (!node) break;
    try {
      KalibrCamera kc;
      kc.name = name;
      const std::string model =
          node["camera_model"] ? node["camera_model"].as<std::string>() : "pinhole";
      if (model != "pinhole")
        throw Error("unsupported camera_model '" + model + "' (only pinhole)", path,
                    name + ".camera_model");
      const auto k = ReadNumbers(node["intrinsics"], path, name + ".intrinsics", 4);
      const auto res = ReadNumbers(node["resolution"], path, name + ".resolution", 2);
      Camera& cam = kc.camera;
      cam.camera_id = i;
      cam.fx = k[0];
      cam.fy = k[1];
      cam.cx = k[2];
      cam.cy = k[3];
      // Checked before the cast: a double beyond int is undefined behaviour.
      for (int j = 0; j < 2; ++j)
        if (!(res[j] >= 1 && res[j] <= 65536 && res[j] == std::floor(res[j])))
          throw Error("resolution must be two whole numbers of pixels in [1, 65536]", path,
                      name + ".resolution");
      cam.width = static_cast<int>(res[0]);
      cam.height = static_cast<int>(res[1]);
      const std::string dist =
          node["distortion_model"] ? node["distortion_model"].as<std::string>() : "none";
      try {
        cam.distortion = DistortionModelFromName(dist);
      } catch (const Error& e) {
        throw Error(e.message(), path, name + ".distortion_model");
      }
      if (cam.distortion != DistortionModel::kNone) {
        const auto d = ReadNumbers(node["distortion_coeffs"], path, name + ".distortion_coeffs", 4);
        for (int j = 0; j < 4; ++j) cam.coeffs[j] = d[j];
      }
      std::string why;
      if (!cam.IsValid(&why)) throw Error(why, path, name);
      if (node["T_cn_cnm1"])
        kc.cn_from_cnm1 = ReadTransform(node["T_cn_cnm1"], path, name + ".T_cn_cnm1");
      if (node["T_cam_imu"])
        kc.cam_from_imu = ReadTransform(node["T_cam_imu"], path, name + ".T_cam_imu");
      if (node["rostopic"]) kc.rostopic = node["rostopic"].as<std::string>();
      cams.push_back(kc);
    } catch (const YAML::Exception& e) {
      throw Error(std::string("invalid value: ") + e.what(), path, name);
    }
  }
  if (cams.empty()) throw Error("no cam0 entry (not a Kalibr camchain)", path, "cam0");
  return cams;
}

std::vector<KalibrCamera> ReadKalibrCamchain(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw Error("cannot open camera calibration file", path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ParseKalibrCamchain(ss.str(), path);
}

std::string FormatKalibrCamchain(const std::vector<KalibrCamera>& cameras) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  for (size_t i = 0; i < cameras.size(); ++i) {
    const KalibrCamera& kc = cameras[i];
    const Camera& c = kc.camera;
    out << YAML::Key << ("cam" + std::to_string(i)) << YAML::Value << YAML::BeginMap;
    if (kc.cam_from_imu) EmitTransform(out, "T_cam_imu", *kc.cam_from_imu);
    if (kc.cn_from_cnm1) EmitTransform(out, "T_cn_cnm1", *kc.cn_from_cnm1);
    out << YAML::Key << "camera_model" << YAML::Value << "pinhole";
    out << YAML::Key << "intrinsics" << YAML::Value << YAML::Flow << YAML::BeginSeq << c.fx << c.fy
        << c.cx << c.cy << YAML::EndSeq;
    out << YAML::Key << "distortion_model" << YAML::Value << DistortionModelName(c.distortion);
    out << YAML::Key << "distortion_coeffs" << YAML::Value << YAML::Flow << YAML::BeginSeq;
    if (c.distortion != DistortionModel::kNone)
      for (double d : c.coeffs) out << d;
    out << YAML::EndSeq;
    out << YAML::Key << "resolution" << YAML::Value << YAML::Flow << YAML::BeginSeq << c.width
        << c.height << YAML::EndSeq;
    if (!kc.rostopic.empty()) out << YAML::Key << "rostopic" << YAML::Value << kc.rostopic;
    out << YAML::EndMap;
  }
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

void WriteKalibrCamchain(const std::string& path, const std::vector<KalibrCamera>& cameras) {
  WriteTextFileAtomic(path, FormatKalibrCamchain(cameras));
}

}  // namespace evortho
