// Simulated cameras against independent facts:
//  * a checkerboard world: projecting known square centres through the
//    written truth poses and calib.yaml (the files a user reads, with the
//    camera model of core/camera.h) lands on squares of the right colour in
//    the written images;
//  * ESIM: the events of a pixel, each worth +-C, add up to the change of
//    log intensity between the first and last render within C;
//  * the RGB sensor: mean level matches exposure * sensitivity * gain.
#include <cmath>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "io/kalibr.h"
#include "sim/camera.h"
#include "sim/flight.h"
#include "sim/simulator.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

struct PoseRow {
  std::string sensor;
  double t;
  Rigid3d world_from_cam;
};

std::vector<PoseRow> ReadPoses(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::vector<PoseRow> rows;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string f[9];
    for (auto& x : f) std::getline(ss, x, ',');
    PoseRow r;
    r.sensor = f[0];
    r.t = std::stod(f[1]);
    r.world_from_cam = Rigid3d(
        Eigen::Quaterniond(std::stod(f[5]), std::stod(f[6]), std::stod(f[7]), std::stod(f[8])),
        Eigen::Vector3d(std::stod(f[2]), std::stod(f[3]), std::stod(f[4])));
    rows.push_back(r);
  }
  return rows;
}

TEST(SimCamera, CheckerboardSquaresProjectWhereTheyAreRendered) {
  testing::TempDir dir("sim_checker");
  const std::string seq = dir.Join("seq");
  SimulatorOptions o;
  ApplySimulatorPreset("tiny", &o);
  o.world = "checkerboard";
  o.checker_size_m = 2.0;
  o.flight.line_length_m = 4;
  o.flight.vibration_deg = 0.5;  // visible attitude changes
  o.event_window_s = 0.01;       // events are not the point here
  o.event_window_every = 100;
  Simulate(o, seq);
  const auto cams = ReadKalibrCamchain(seq + "/calib.yaml");
  ASSERT_EQ(cams.size(), 2u);
  const auto poses = ReadPoses(seq + "/truth/poses.csv");
  ASSERT_FALSE(poses.empty());
  // Grid origin = UTM of the site; squares are aligned with the UTM grid.
  std::ifstream meta(seq + "/truth/meta.json");
  std::string text((std::istreambuf_iterator<char>(meta)), {});
  const size_t k = text.find("\"grid_origin\"");
  ASSERT_NE(k, std::string::npos);
  std::stringstream ss(text.substr(text.find('[', k) + 1));
  double ox, oy;
  char comma;
  ss >> ox >> comma >> oy;
  // Grid metres per ground metre (the world is in ground metres).
  const size_t ks = text.find("\"grid_scale\"");
  ASSERT_NE(ks, std::string::npos);
  const double grid_scale = std::stod(text.substr(text.find(':', ks) + 1));
  EXPECT_NEAR(grid_scale, 0.9996, 0.0004);
  int checked = 0, agree = 0;
  for (const PoseRow& p : poses) {
    const bool rgb = p.sensor == "rgb";
    const Camera& cam = cams[rgb ? 1 : 0].camera;
    // RGB frames (noisy) and the true event-camera intensity.
    std::ifstream frames(seq + (rgb ? "/rgb/frames.csv" : "/truth/cam0/frames.csv"));
    std::string line, name;
    std::getline(frames, line);
    while (std::getline(frames, line)) {
      const size_t c = line.find(',');
      if (std::abs(std::stod(line.substr(c + 1)) - p.t) < 1e-5) name = line.substr(0, c);
    }
    ASSERT_FALSE(name.empty());
    const cv::Mat img =
        cv::imread(seq + (rgb ? "/rgb/" : "/truth/cam0/") + name, cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(img.empty());
    Rigid3d world_from_cam = p.world_from_cam;
    world_from_cam.translation.x() = (world_from_cam.translation.x() - ox) / grid_scale;
    world_from_cam.translation.y() = (world_from_cam.translation.y() - oy) / grid_scale;
    const Rigid3d cam_from_world = world_from_cam.Inverse();
    const double s = o.checker_size_m;
    for (int i = -12; i <= 12; ++i) {
      for (int j = -12; j <= 12; ++j) {
        // Centre of square (i, j) in the world frame (height = ground).
        const Eigen::Vector3d x_world((i + 0.5) * s, (j + 0.5) * s, o.ground_height_m);
        const Eigen::Vector3d pc = cam_from_world * x_world;
        if (pc.z() <= 0) continue;
        const Eigen::Vector2d px = cam.ImgFromCam(pc);
        // Stay 4 px inside the image and away from the square edges: the
        // square spans s / (z / f) pixels.
        const double half = 0.5 * s * cam.fx / pc.z();
        if (half < 4) continue;
        if (px.x() < 4 || px.y() < 4 || px.x() > cam.width - 5 || px.y() > cam.height - 5) continue;
        const bool white = ((i + j) & 1) != 0;
        const int v = img.at<uint8_t>(static_cast<int>(std::lround(px.y())),
                                      static_cast<int>(std::lround(px.x())));
        ++checked;
        if (white ? v > 160 : v < 90) ++agree;
      }
    }
  }
  EXPECT_GT(checked, 500);
  EXPECT_EQ(agree, checked);
}

TEST(SimEvents, EventsIntegrateToTheLogIntensityChangeWithinC) {
  SimWorldOptions wo;
  wo.seed = 9;
  wo.x_min = wo.y_min = -80;
  wo.x_max = wo.y_max = 80;
  const SimWorld world(wo);
  const auto cache = MakeRadianceCache(world, SimLight::kDay, 0.05);
  const Camera cam = PinholeFromFov(96, 64, 64);
  SimRenderer renderer(world, *cache, cam);
  SimFlightOptions fo;
  fo.takeoff_agl_m = -1;
  fo.num_lines = 1;
  fo.line_length_m = 20;
  fo.altitude_m = 30;
  const SimFlight flight(fo, 71);
  SimEventOptions eo;
  eo.noise_rate_hz = 0;
  eo.refractory_s = 0;
  eo.contrast_sigma = 0.04;
  SimEventSensor sensor(cam.width, cam.height, eo, 5);
  const double t0 = 1.0, t1 = 1.4;
  const cv::Mat first = renderer.RenderLuminance(flight.WorldFromCam0(t0));
  sensor.Reset(first, t0);
  std::vector<Event> events;
  cv::Mat last;
  int steps = 0;
  for (double t = t0 + 0.002; t <= t1 + 1e-9; t += 0.002, ++steps) {
    last = renderer.RenderLuminance(flight.WorldFromCam0(t));
    sensor.Step(last, t, &events);
  }
  ASSERT_GT(events.size(), 2000u);
  std::vector<double> sum(cam.width * cam.height, 0);
  for (size_t i = 0; i < events.size(); ++i) {
    const Event& e = events[i];
    if (i > 0) ASSERT_LE(events[i - 1].t_us, e.t_us);
    ASSERT_GE(e.t_us, static_cast<int64_t>(t0 * 1e6));
    ASSERT_LE(e.t_us, static_cast<int64_t>(std::llround(t1 * 1e6)));
    const size_t k = static_cast<size_t>(e.y) * cam.width + e.x;
    sum[k] += e.p ? sensor.contrast_on()[k] : -static_cast<double>(sensor.contrast_off()[k]);
  }
  int bad = 0;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const size_t k = static_cast<size_t>(v) * cam.width + u;
      // Independent of the sensor's bookkeeping: log of the two renders.
      const double dlog = std::log(last.at<float>(v, u) + eo.log_eps) -
                          std::log(first.at<float>(v, u) + eo.log_eps);
      const double c = std::max(sensor.contrast_on()[k], sensor.contrast_off()[k]);
      if (std::abs(sum[k] - dlog) > c + 1e-4) ++bad;
    }
  }
  EXPECT_EQ(bad, 0);
}

TEST(SimEvents, HigherBiasGivesFewerEvents) {
  EXPECT_DOUBLE_EQ(ContrastFromBias(0), 0.15);
  EXPECT_DOUBLE_EQ(ContrastFromBias(50), 0.275);
  EXPECT_DOUBLE_EQ(ContrastFromBias(100), 0.40);
  // A luminance ramp in time: pixel (u) goes from 0.1 to 0.1 * e^(u / 10).
  int64_t prev = -1;
  for (double bias : {100.0, 50.0, 0.0}) {
    SimEventOptions eo;
    eo.contrast_on = eo.contrast_off = ContrastFromBias(bias);
    eo.contrast_sigma = 0;
    eo.noise_rate_hz = 0;
    eo.log_eps = 1e-12;
    SimEventSensor sensor(40, 1, eo, 1);
    cv::Mat a(1, 40, CV_32F, cv::Scalar(0.1)), b(1, 40, CV_32F);
    for (int u = 0; u < 40; ++u)
      b.at<float>(0, u) = static_cast<float>(0.1 * std::exp(u / 10.0 + 0.013));
    sensor.Reset(a, 0);
    std::vector<Event> ev;
    sensor.Step(b, 0.01, &ev);
    int64_t expected = 0;
    for (int u = 0; u < 40; ++u) {
      expected += static_cast<int64_t>(std::floor((u / 10.0 + 0.013) / eo.contrast_on));
    }
    EXPECT_EQ(static_cast<int64_t>(ev.size()), expected) << bias;
    EXPECT_GT(static_cast<int64_t>(ev.size()), prev);
    prev = static_cast<int64_t>(ev.size());
  }
}

TEST(SimRgb, MeanLevelFollowsExposureAndNightIsDark) {
  SimRgbOptions o;
  o.read_noise_e = 0;
  // Uniform radiance 0.1: level = 0.1 * sensitivity * exposure / full well
  // = target for exposure = 0.18 * 6000 / (1.5e6 * 0.1) = 7.2 ms.
  cv::Mat rad(64, 64, CV_32FC3, cv::Scalar(0.1, 0.1, 0.1));
  const SimExposure day = AutoExposure(o, 0.1);
  EXPECT_NEAR(day.exposure_s, 0.0072, 1e-9);
  EXPECT_DOUBLE_EQ(day.gain, 1.0);
  // Brighter than the range: exposure stops at 5 ms.
  EXPECT_DOUBLE_EQ(AutoExposure(o, 1.0).exposure_s, o.exposure_min_s);
  const cv::Mat img = RgbSensorImage(o, rad, day, 1);
  // Back to linear: mean level = target.
  double sum = 0;
  for (int r = 0; r < img.rows; ++r) {
    for (int c = 0; c < img.cols; ++c) {
      const double v = img.at<cv::Vec3b>(r, c)[1] / 255.0;
      sum += v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
    }
  }
  EXPECT_NEAR(sum / (img.rows * img.cols), o.target_level, 0.01);
  // Night: exposure and gain saturate, the image is dark.
  const SimExposure night = AutoExposure(o, 2e-4);
  EXPECT_DOUBLE_EQ(night.exposure_s, o.exposure_max_s);
  EXPECT_DOUBLE_EQ(night.gain, o.max_gain);
  cv::Mat dark(64, 64, CV_32FC3, cv::Scalar(2e-4, 2e-4, 2e-4));
  EXPECT_LT(cv::mean(RgbSensorImage(o, dark, night, 2))[1], 40);
}

}  // namespace
}  // namespace evortho
