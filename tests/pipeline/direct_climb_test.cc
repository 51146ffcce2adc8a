// build --mode direct on a simulated flight whose frames folder holds the
// take-off climb and the landing (issue 15): consumer GNSS (1.5 m
// horizontal, 2.5 m vertical, bias correlated over 60 s). The frames below
// --min-agl and the climbing ones are left out, and the mosaic has the
// flown footprint's extent (the climb frames, posed at cruise height, made
// it 5-7 times too large) and the right ground scale.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <Eigen/SVD>

#include "eval/evaluation.h"
#include "io/frames_folder.h"
#include "io/kalibr.h"
#include "pipeline/build.h"
#include "sim/simulator.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

SimulatorOptions ClimbFlight() {
  SimulatorOptions o;
  ApplySimulatorPreset("small", &o);
  o.seed = 1;
  o.gnss_noise = "consumer";
  o.flight.takeoff_agl_m = 4;  // climb through the 20 m limit
  o.flight.line_length_m = 30;
  o.rgb_rate_hz = 1.5;
  o.rgb_width = 320;
  o.rgb_height = 240;
  // Events are not used: one 2 ms window for the whole flight.
  o.event_window_s = 0.002;
  o.event_window_every = 100000;
  o.truth_frames = false;
  o.truth_gsd_m = 0.1;
  return o;
}

// Bounding box (grid frame, m) of the true RGB footprints on the ground.
Eigen::Vector4d FlownFootprint(const SimScene& sim, const std::vector<double>& times_s) {
  const SimulatorOptions& o = sim.options();
  const Camera cam = SimRgbCamera(o);
  Eigen::Vector4d box(1e9, 1e9, -1e9, -1e9);
  for (double t : times_s) {
    const Rigid3d world_from_cam = sim.WorldFromCam1(t);
    for (const Eigen::Vector2d& px :
         {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(cam.width - 0.5, -0.5),
          Eigen::Vector2d(cam.width - 0.5, cam.height - 0.5),
          Eigen::Vector2d(-0.5, cam.height - 0.5)}) {
      const Eigen::Vector3d d = world_from_cam.rotation * cam.CamFromImg(px);
      const Eigen::Vector3d c = world_from_cam.translation;
      const Eigen::Vector3d p = c + (-c.z() / d.z()) * d;
      box = Eigen::Vector4d(std::min(box[0], p.x()), std::min(box[1], p.y()),
                            std::max(box[2], p.x()), std::max(box[3], p.y()));
    }
  }
  return box;
}

TEST(DirectClimb, MosaicHasTheFlownExtentAndScaleWithoutTheClimbFrames) {
  testing::TempDir tmp("direct_climb");
  const SimulatorOptions so = ClimbFlight();
  const std::string seq = tmp.Join("seq");
  Simulate(so, seq);
  const SimScene sim(so);
  // The last frame may fall after the last 5 Hz GNSS fix: leave it out.
  {
    const std::string csv = testing::ReadTextFile(seq + "/rgb/frames.csv");
    std::istringstream in(csv);
    std::string line, kept;
    std::getline(in, line);
    kept = line + "\n";
    const double last_fix_s = std::floor(sim.flight().duration_s() * 5) / 5;
    while (std::getline(in, line))
      if (std::stod(line.substr(line.find(',') + 1)) <= last_fix_s) kept += line + "\n";
    testing::WriteTextFile(seq + "/rgb/frames.csv", kept);
  }
  // The RGB folder as a frames folder: its camera as cam0.
  KalibrCamera rgb{"cam0", SimRgbCamera(so), std::nullopt, std::nullopt, ""};
  WriteKalibrCamchain(seq + "/rgb/camera.yaml", {rgb});
  FramesFolderOptions fo;
  fo.gnss_path = seq + "/gnss.csv";
  Scene scene = LoadFramesFolder(seq + "/rgb", fo);

  // Truth: the height of each frame above the ground (z of the grid frame).
  std::vector<double> times, true_agl;
  for (const Image& im : scene.images) {
    times.push_back(im.t_s);
    true_agl.push_back(sim.WorldFromCam1(im.t_s).translation.z());
  }

  BuildOptions o;
  o.mode = BuildMode::kDirect;
  o.ortho.resolution_m = 0.25;
  o.write_report = false;
  o.work_dir = tmp.Join("work");
  const std::string mosaic = tmp.Join("m.tif");
  Scene posed;
  const BuildSummary b = BuildMosaicFromScene(o, scene, mosaic, &posed);

  // Frames below min-agl, and the climbs, are left out; the level lines are kept.
  const FrameSelectionSummary& sel = b.selection;
  ASSERT_TRUE(sel.applied);
  std::vector<char> left(scene.images.size(), 0);
  for (int i : sel.left_out) left[i] = 1;
  int low = 0, level = 0, level_kept = 0;
  for (size_t i = 0; i < scene.images.size(); ++i) {
    if (true_agl[i] < 17) {  // 3 m below the limit: GNSS cannot put it above
      ++low;
      EXPECT_TRUE(left[i]) << scene.images[i].name << " at " << true_agl[i] << " m";
    }
    if (std::abs(true_agl[i] - so.flight.altitude_m) < 0.01) {
      ++level;
      level_kept += !left[i];
    }
  }
  EXPECT_GE(low, 6);
  EXPECT_GE(sel.below_min_agl, low);
  EXPECT_GT(sel.vertical_motion, 0);  // climbing between 20 m and cruise height
  EXPECT_GE(level_kept, 0.9 * level);
  EXPECT_EQ(b.ortho.num_frames_used, sel.frames_posed - static_cast<int>(sel.left_out.size()));

  // Extent within 10 % of the flown footprint, per axis.
  const Eigen::Vector4d flown = FlownFootprint(sim, times);
  const double flown_e = flown[2] - flown[0], flown_n = flown[3] - flown[1];
  const double mosaic_e = b.ortho.width * b.ortho.resolution_m;
  const double mosaic_n = b.ortho.height * b.ortho.resolution_m;
  EXPECT_NEAR(mosaic_e / flown_e, 1.0, 0.10) << mosaic_e << " m mosaic, " << flown_e << " m flown";
  EXPECT_NEAR(mosaic_n / flown_n, 1.0, 0.10) << mosaic_n << " m mosaic, " << flown_n << " m flown";

  // Ground scale within 3 % against the true orthophoto.
  EvalOptions eo;
  const EvalSummary ev = EvaluateFiles(eo, mosaic, seq + "/truth/world.tif");
  ASSERT_TRUE(ev.ok()) << ev.reason;
  ASSERT_TRUE(ev.similarity.fitted);
  // The GNSS track's own distortion over the frames used (least-squares
  // affine truth -> GNSS, its singular values): direct georeferencing cannot
  // see it; a bias that moved between the lines stretches across them.
  Eigen::Vector2d gnss_stretch = Eigen::Vector2d::Ones();
  {
    std::vector<Eigen::Vector2d> a, g;
    for (size_t i = 0; i < scene.images.size(); ++i) {
      if (left[i]) continue;
      a.push_back(sim.WorldFromCam1(scene.images[i].t_s).translation.head<2>());
      g.push_back(scene.images[i].prior.position_in_world.head<2>());
    }
    Eigen::Vector2d ma = Eigen::Vector2d::Zero(), mg = Eigen::Vector2d::Zero();
    for (size_t k = 0; k < a.size(); ++k) ma += a[k] / a.size(), mg += g[k] / g.size();
    Eigen::Matrix2d aa = Eigen::Matrix2d::Zero(), ga = Eigen::Matrix2d::Zero();
    for (size_t k = 0; k < a.size(); ++k) {
      aa += (a[k] - ma) * (a[k] - ma).transpose();
      ga += (g[k] - mg) * (a[k] - ma).transpose();
    }
    gnss_stretch = Eigen::JacobiSVD<Eigen::Matrix2d>(ga * aa.inverse()).singularValues();
  }
  std::vector<double> ratio;
  for (size_t i = 0; i < scene.images.size(); ++i)
    if (!left[i]) ratio.push_back(b.direct.frames[i].agl_m / true_agl[i]);
  std::sort(ratio.begin(), ratio.end());
  // Direct georeferencing follows the GNSS track: seeds 3 and 5 of this
  // flight (tracks stretched 3 % and 7 % in one direction: the bias moved by
  // a metre between lines 15 m apart) come out 3.3 % and 3.5 % too large.
  EXPECT_NEAR(ev.similarity.scale, 1.0, 0.03)
      << "GNSS track stretch " << gnss_stretch.transpose() << ", flying height ratio median "
      << ratio[ratio.size() / 2] << " min " << ratio.front() << " max " << ratio.back()
      << ", ground " << b.direct.ground_up_m;
}

}  // namespace
}  // namespace evortho
