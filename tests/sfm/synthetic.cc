#include "tests/sfm/synthetic.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/attitude.h"
#include "core/geodesy.h"

namespace evortho::testing {

cv::Mat MakeTexture(int size_px, uint32_t seed) {
  cv::RNG rng(seed);
  cv::Mat tex(size_px, size_px, CV_32F);
  tex.setTo(0);
  // Multi-scale noise: blobs of several sizes, like ground clutter.
  for (int octave = 0; octave < 5; ++octave) {
    const int cell = 4 << octave;
    cv::Mat small(size_px / cell + 2, size_px / cell + 2, CV_32F);
    rng.fill(small, cv::RNG::UNIFORM, -1.0, 1.0);
    cv::Mat up;
    cv::resize(small, up, cv::Size(), cell, cell, cv::INTER_CUBIC);
    tex += up(cv::Rect(0, 0, size_px, size_px)) * (1.0 / (1 + 0.3 * octave));
  }
  cv::Mat out;
  cv::normalize(tex, out, 0, 255, cv::NORM_MINMAX, CV_8U);
  return out;
}

Scene RenderSurvey(const SyntheticSurvey& s, std::vector<Rigid3d>* truth) {
  Scene scene;
  scene.site = SiteFrame(Geodetic{30.0, -97.0, 100.0});
  Camera cam = PinholeFromFov(s.width, s.height, s.hfov_deg);
  cam.camera_id = 1;
  scene.cameras[1] = cam;
  cv::Mat own_tex = MakeTexture(s.texture_px, s.seed);
  if (s.tile_px > 0) {
    const int reps = (s.texture_px + s.tile_px - 1) / s.tile_px;
    cv::repeat(MakeTexture(s.tile_px, s.seed), reps, reps, own_tex);
    own_tex = own_tex(cv::Rect(0, 0, s.texture_px, s.texture_px)).clone();
  }
  const cv::Mat foreign_tex =
      s.foreign_strip >= 0 ? MakeTexture(s.texture_px, s.seed + 1) : cv::Mat();
  const double m_per_px = s.texture_m / s.texture_px;
  std::mt19937 rng(s.seed);
  std::uniform_real_distribution<double> tilt(-s.tilt_deg, s.tilt_deg);
  truth->clear();
  int id = 1;
  const double x0 = -0.5 * (s.per_strip - 1) * s.spacing_m;
  const double y0 = -0.5 * (s.strips - 1) * s.strip_gap_m;
  for (int strip = 0; strip < s.strips; ++strip) {
    const cv::Mat& tex = strip == s.foreign_strip ? foreign_tex : own_tex;
    for (int k = 0; k < s.per_strip; ++k) {
      const int kk = strip % 2 ? s.per_strip - 1 - k : k;
      const Eigen::Vector3d center(x0 + kk * s.spacing_m, y0 + strip * s.strip_gap_m, s.height_m);
      // Heading along the strip (east or west), small tilts.
      Attitude att{strip % 2 ? 270.0 + tilt(rng) : 90.0 + tilt(rng), -90 + tilt(rng), tilt(rng)};
      if (id - 1 == s.oblique_image) att.pitch_deg += s.oblique_deg;
      const Eigen::Matrix3d world_from_cam = WorldFromCamRotation(att);
      const Eigen::Quaterniond q(world_from_cam.transpose());
      const Rigid3d cam_from_world(q, -(q * center));
      truth->push_back(cam_from_world);
      // Homography texture px -> image px for the ground plane z = 0.
      // World (X, Y) = ((u - c) * m, (c - v) * m) with u right, v down.
      const double c = 0.5 * (s.texture_px - 1);
      Eigen::Matrix3d world_from_tex;
      world_from_tex << m_per_px, 0, -c * m_per_px, 0, -m_per_px, c * m_per_px, 0, 0, 1;
      const Eigen::Matrix3d R = cam_from_world.rotation.toRotationMatrix();
      Eigen::Matrix3d P;
      P.col(0) = R.col(0);
      P.col(1) = R.col(1);
      P.col(2) = cam_from_world.translation;
      const Eigen::Matrix3d H = cam.K() * P * world_from_tex;
      cv::Mat Hcv(3, 3, CV_64F);
      for (int r = 0; r < 3; ++r)
        for (int cc = 0; cc < 3; ++cc) Hcv.at<double>(r, cc) = H(r, cc);
      Image im;
      im.image_id = id;
      im.camera_id = 1;
      im.name = "img_" + std::to_string(id) + ".png";
      im.t_s = id;
      cv::warpPerspective(tex, im.pixels, Hcv, cv::Size(s.width, s.height), cv::INTER_LINEAR,
                          cv::BORDER_REFLECT);
      im.prior.valid = true;
      im.prior.position_in_world = center;
      im.prior.geodetic = scene.site.GeodeticFromEnu(center);
      scene.images.push_back(im);
      ++id;
    }
  }
  return scene;
}

void DegradeImage(double blur_px, double noise_sigma, uint32_t seed, cv::Mat* image) {
  cv::GaussianBlur(*image, *image, cv::Size(0, 0), blur_px);
  cv::Mat noise(image->size(), CV_16SC(image->channels()));
  cv::RNG(seed).fill(noise, cv::RNG::NORMAL, 0, noise_sigma);
  cv::Mat sum;
  image->convertTo(sum, CV_16S);
  sum += noise;
  sum.convertTo(*image, CV_8U);
}

Scene RenderPoses(const SyntheticSurvey& s, const std::vector<Rigid3d>& cam_from_world,
                  const std::vector<double>& times_s) {
  Scene scene;
  scene.site = SiteFrame(Geodetic{30.0, -97.0, 100.0});
  Camera cam = PinholeFromFov(s.width, s.height, s.hfov_deg);
  cam.camera_id = 1;
  scene.cameras[1] = cam;
  const cv::Mat tex = MakeTexture(s.texture_px, s.seed);
  const double m_per_px = s.texture_m / s.texture_px;
  const double c = 0.5 * (s.texture_px - 1);
  Eigen::Matrix3d world_from_tex;  // texture px -> ground (X, Y, 1), as RenderSurvey
  world_from_tex << m_per_px, 0, -c * m_per_px, 0, -m_per_px, c * m_per_px, 0, 0, 1;
  for (size_t k = 0; k < cam_from_world.size(); ++k) {
    const Eigen::Matrix3d R = cam_from_world[k].rotation.toRotationMatrix();
    Eigen::Matrix3d P;
    P.col(0) = R.col(0);
    P.col(1) = R.col(1);
    P.col(2) = cam_from_world[k].translation;
    const Eigen::Matrix3d H = cam.K() * P * world_from_tex;
    cv::Mat Hcv(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int cc = 0; cc < 3; ++cc) Hcv.at<double>(r, cc) = H(r, cc);
    Image im;
    im.image_id = static_cast<int>(k) + 1;
    im.camera_id = 1;
    im.name = "img_" + std::to_string(k + 1) + ".png";
    im.t_s = times_s.at(k);
    cv::warpPerspective(tex, im.pixels, Hcv, cv::Size(s.width, s.height), cv::INTER_LINEAR,
                        cv::BORDER_REFLECT);
    const Eigen::Vector3d center = CenterInWorld(cam_from_world[k]);
    im.prior.valid = true;
    im.prior.position_in_world = center;
    im.prior.geodetic = scene.site.GeodeticFromEnu(center);
    scene.images.push_back(im);
  }
  return scene;
}

void MakeObservations(const Scene& scene, int num_points, double relief_m, uint32_t seed,
                      std::vector<Eigen::Vector3d>* points,
                      std::vector<BaObservation>* observations) {
  std::mt19937 rng(seed);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
  for (const auto& im : scene.images) {
    const Eigen::Vector3d c = CenterInWorld(im.cam_from_world);
    lo = lo.cwiseMin(c);
    hi = hi.cwiseMax(c);
  }
  std::uniform_real_distribution<double> ux(lo.x() - 15, hi.x() + 15), uy(lo.y() - 15, hi.y() + 15),
      uz(0, relief_m);
  points->clear();
  observations->clear();
  while (static_cast<int>(points->size()) < num_points) {
    const Eigen::Vector3d X(ux(rng), uy(rng), uz(rng));
    std::vector<BaObservation> obs;
    for (size_t i = 0; i < scene.images.size(); ++i) {
      const Image& im = scene.images[i];
      const Camera& cam = scene.cameras.at(im.camera_id);
      const Eigen::Vector3d pc = im.cam_from_world * X;
      if (pc.z() <= 0) continue;
      const Eigen::Vector2d px = cam.ImgFromCam(pc);
      if (px.x() < 0 || px.y() < 0 || px.x() > cam.width - 1 || px.y() > cam.height - 1) continue;
      obs.push_back({static_cast<int>(i), static_cast<int>(points->size()), px});
    }
    if (obs.size() < 2) continue;
    points->push_back(X);
    observations->insert(observations->end(), obs.begin(), obs.end());
  }
}

void MakeTracks(size_t num_images, size_t num_points,
                const std::vector<BaObservation>& observations,
                std::vector<ImageFeatures>* features, std::vector<Track>* tracks) {
  features->assign(num_images, ImageFeatures());
  tracks->assign(num_points, Track());
  for (const BaObservation& o : observations) {
    ImageFeatures& f = (*features)[o.image_idx];
    (*tracks)[o.point_idx].push_back({o.image_idx, static_cast<int>(f.keypoints.size())});
    f.keypoints.push_back(o.pixel.cast<float>());
    f.colors.push_back(Eigen::Matrix<uint8_t, 3, 1>(o.point_idx % 256, 0, 0));
    f.scales.push_back(2);
  }
}

StageFixture MakeStageFixture(const SyntheticSurvey& survey, int num_points, double relief_m,
                              uint32_t seed) {
  StageFixture f;
  SyntheticSurvey s = survey;
  s.texture_px = 64;  // pixels are not used
  f.scene = RenderSurvey(s, &f.truth);
  for (size_t i = 0; i < f.truth.size(); ++i) {
    f.scene.images[i].cam_from_world = f.truth[i];
    f.scene.images[i].pose_source = PoseSource::kDirect;
    f.scene.images[i].pixels = cv::Mat();
  }
  MakeObservations(f.scene, num_points, relief_m, seed, &f.points, &f.observations);
  MakeTracks(f.scene.images.size(), f.points.size(), f.observations, &f.features, &f.tracks);
  return f;
}

}  // namespace evortho::testing
