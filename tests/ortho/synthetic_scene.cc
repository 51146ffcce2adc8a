#include "tests/ortho/synthetic_scene.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "core/attitude.h"
#include "io/geotiff.h"

namespace evortho::testing {

double TextureAt(double e, double n, int ch) {
  // Smooth (band-limited at the test GSDs) but not periodic on the site.
  const double a = std::sin(2 * M_PI * e / (3.1 + ch)) * std::cos(2 * M_PI * n / 2.3);
  const double b = std::sin(2 * M_PI * (e + 0.7 * n) / 7.7 + ch);
  return 128 + 55 * a + 40 * b;
}

SiteFrame SyntheticSite() { return SiteFrame(Geodetic{30.27, -97.74, 200.0}); }

cv::Mat RenderGround(const SiteFrame& site, const Camera& cam, const Rigid3d& cam_from_world,
                     bool gray, double gain, const std::function<double(double, double)>& height_up,
                     const std::function<double(double, double)>& pixel_gain,
                     const Sample16Map* map16) {
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  const Eigen::Vector3d c = world_from_cam.translation;
  cv::Mat img(cam.height, cam.width, CV_MAKETYPE(map16 ? CV_16U : CV_8U, gray ? 1 : 3));
  auto u16 = [&](double value) {
    return cv::saturate_cast<uint16_t>(map16->offset + map16->scale * value);
  };
  const double frame_gain = gain;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d ray = world_from_cam.rotation * cam.CamFromImg(Eigen::Vector2d(u, v));
      // Ray / height-field intersection by fixed-point iteration on z.
      double z = height_up(c.x(), c.y());
      Eigen::Vector3d p = c;
      for (int it = 0; it < 50; ++it) {
        const double t = (z - c.z()) / ray.z();
        p = c + t * ray;
        const double z_new = height_up(p.x(), p.y());
        if (std::abs(z_new - z) < 1e-6) break;
        z = z_new;
      }
      const Eigen::Vector3d utm = site.UtmFromEnu(p);
      const double gain = pixel_gain ? frame_gain * pixel_gain(2.0 * (u + 0.5) / cam.width - 1,
                                                               2.0 * (v + 0.5) / cam.height - 1)
                                     : frame_gain;
      if (gray) {
        const double g = 0.114 * TextureAt(utm.x(), utm.y(), 0) +
                         0.587 * TextureAt(utm.x(), utm.y(), 1) +
                         0.299 * TextureAt(utm.x(), utm.y(), 2);
        if (map16)
          img.at<uint16_t>(v, u) = u16(g * gain);
        else
          img.at<uchar>(v, u) = cv::saturate_cast<uchar>(g * gain);
      } else if (map16) {
        cv::Vec3w& px = img.at<cv::Vec3w>(v, u);
        for (int ch = 0; ch < 3; ++ch) px[ch] = u16(TextureAt(utm.x(), utm.y(), ch) * gain);
      } else {
        cv::Vec3b& px = img.at<cv::Vec3b>(v, u);
        for (int ch = 0; ch < 3; ++ch)
          px[ch] = cv::saturate_cast<uchar>(TextureAt(utm.x(), utm.y(), ch) * gain);
      }
    }
  return img;
}

Scene MakeSyntheticScene(const SyntheticSceneOptions& o) {
  Scene scene;
  scene.site = SyntheticSite();
  Camera cam = PinholeFromFov(o.width, o.height, o.hfov_deg);
  cam.camera_id = 1;
  if (o.k1 != 0) {
    cam.distortion = DistortionModel::kRadTan;
    cam.coeffs = {o.k1, 0, 0, 0};
  }
  scene.cameras[1] = cam;
  scene.ground_up_m = o.ground_up_m;
  int id = 1;
  for (int r = 0; r < o.rows; ++r)
    for (int c = 0; c < o.cols; ++c) {
      Image im;
      im.image_id = id;
      im.camera_id = 1;
      im.name = "frame" + std::to_string(id) + ".png";
      const Eigen::Vector3d center((c - 0.5 * (o.cols - 1)) * o.spacing_x_m,
                                   (r - 0.5 * (o.rows - 1)) * o.spacing_y_m,
                                   o.ground_up_m + o.altitude_m);
      const Eigen::Matrix3d world_from_cam = WorldFromCamRotation(Attitude{o.yaw_deg, -90, 0});
      const Eigen::Matrix3d cam_from_world = world_from_cam.transpose();
      im.cam_from_world = Rigid3d(Eigen::Quaterniond(cam_from_world), -(cam_from_world * center));
      im.pose_source = PoseSource::kGiven;
      const double gain = o.gains.empty() ? 1.0 : o.gains[(id - 1) % o.gains.size()];
      const double up = o.ground_up_m;
      std::function<double(double, double)> field;
      if (o.gain_field) {
        const int k = id - 1;
        field = [&o, k](double u, double v) { return o.gain_field(k, u, v); };
      }
      const Sample16Map map16{o.value_offset, o.value_scale};
      im.pixels = RenderGround(
          scene.site, cam, im.cam_from_world, o.gray, gain, [up](double, double) { return up; },
          field, o.sixteen_bit ? &map16 : nullptr);
      scene.images.push_back(im);
      ++id;
    }
  return scene;
}

double MeanSeamStep(const std::string& mosaic_path, const std::string& labels_path,
                    int64_t* num_pairs, bool relative) {
  GeoRaster mr = GeoRaster::Open(mosaic_path);
  const cv::Mat m = mr.ReadAll();
  const cv::Mat l = GeoRaster::Open(labels_path).ReadAll();
  const RasterInfo& info = mr.info();
  const int ch = m.channels() - 1;
  auto err = [&](int x, int y, int c) {
    const Eigen::Vector2d en = info.GeoFromPixel(x + 0.5, y + 0.5);
    const double m_value = m.ptr<uchar>(y)[x * m.channels() + c];
    const double t_value = TextureAt(en.x(), en.y(), c);
    return relative ? 128 * m_value / std::max(t_value, 16.0) : m_value - t_value;
  };
  double sum = 0;
  int64_t n = 0;
  for (int y = 0; y + 1 < m.rows; ++y)
    for (int x = 0; x + 1 < m.cols; ++x) {
      const int a = l.at<uint16_t>(y, x);
      if (a == 0) continue;
      for (auto [dx, dy] : {std::pair{1, 0}, std::pair{0, 1}}) {
        const int b = l.at<uint16_t>(y + dy, x + dx);
        if (b == 0 || b == a) continue;
        for (int c = 0; c < ch; ++c) sum += std::abs(err(x, y, c) - err(x + dx, y + dy, c));
        n += ch;
      }
    }
  if (num_pairs) *num_pairs = n / std::max(1, ch);
  return n ? sum / n : 0;
}

Scene TwoNadirFrames(const std::string& prefix, double spacing_m,
                     const std::function<double(double, double, int, int)>& world,
                     const std::function<Eigen::Vector3d(int)>& render_offset) {
  Scene scene;
  scene.site = SyntheticSite();
  Camera cam = PinholeFromFov(320, 240, 70);
  cam.camera_id = 1;
  scene.cameras[1] = cam;
  scene.ground_up_m = 0;
  for (int k = 0; k < 2; ++k) {
    Image im;
    im.image_id = k + 1;
    im.camera_id = 1;
    im.name = prefix + std::to_string(k) + ".png";
    const Eigen::Matrix3d cfw = WorldFromCamRotation(Attitude{0, -90, 0}).transpose();
    const Eigen::Vector3d center((k - 0.5) * spacing_m, 0, 30);
    im.cam_from_world = Rigid3d(Eigen::Quaterniond(cfw), -(cfw * center));
    im.pose_source = PoseSource::kGiven;
    const Eigen::Vector3d truth = center + (render_offset ? render_offset(k) : Eigen::Vector3d::Zero());
    const Rigid3d wfc = Rigid3d(Eigen::Quaterniond(cfw), -(cfw * truth)).Inverse();
    im.pixels.create(cam.height, cam.width, CV_8UC3);
    for (int v = 0; v < cam.height; ++v)
      for (int u = 0; u < cam.width; ++u) {
        const Eigen::Vector3d ray = wfc.rotation * cam.CamFromImg(Eigen::Vector2d(u, v));
        const Eigen::Vector3d p = truth + (-truth.z() / ray.z()) * ray;
        for (int ch = 0; ch < 3; ++ch)
          im.pixels.at<cv::Vec3b>(v, u)[ch] = cv::saturate_cast<uchar>(world(p.x(), p.y(), ch, k));
      }
    scene.images.push_back(im);
  }
  return scene;
}

OrthoOptions SmallOptions() {
  OrthoOptions o;
  o.resolution_m = 0.2;
  o.tile_size = 128;
  o.num_threads = 2;
  return o;
}

}  // namespace evortho::testing
