#include "sfm/model_io.h"

#include <filesystem>
#include <fstream>
#include <iomanip>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/geodesy.h"
#include "io/poses_csv.h"
#include "tests/sfm/synthetic.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

Scene PosedScene() {
  testing::SyntheticSurvey s;
  s.texture_px = 64;
  s.tilt_deg = 10;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  for (size_t i = 0; i < truth.size(); ++i) {
    scene.images[i].cam_from_world = truth[i];
    scene.images[i].pose_source = PoseSource::kSfm;
    scene.images[i].pixels.release();
  }
  Point3D p;
  p.xyz = Eigen::Vector3d(1, 2, 0.5);
  p.track = {{1, 0}, {2, 0}};
  scene.points.push_back(p);
  return scene;
}

int CountDataLines(const std::string& path) {
  std::ifstream f(path);
  std::string line;
  int n = 0;
  while (std::getline(f, line)) n += line.empty() || line[0] != '#';
  return n;
}

TEST(ModelIo, PosesCsvRoundTripByName) {
  testing::TempDir dir("sfm_model_io");
  const Scene scene = PosedScene();
  WritePosesCsv(scene, dir.Join("poses.csv"));
  Scene other = scene;
  for (auto& im : other.images) {
    im.cam_from_world = Rigid3d();
    im.pose_source = PoseSource::kNone;
  }
  const auto s = ReadPoses(ReadPosesOptions(), dir.Join("poses.csv"), &other);
  EXPECT_EQ(s.num_matched, static_cast<int>(scene.images.size()));
  for (size_t i = 0; i < scene.images.size(); ++i) {
    EXPECT_EQ(other.images[i].pose_source, PoseSource::kGiven);
    EXPECT_LT((CenterInWorld(other.images[i].cam_from_world) -
               CenterInWorld(scene.images[i].cam_from_world))
                  .norm(),
              1e-6);
    EXPECT_LT(RotationAngleDeg(other.images[i].cam_from_world.rotation,
                               scene.images[i].cam_from_world.rotation),
              1e-6);
  }
}

TEST(ModelIo, UtmRotationIsMeridianConvergence) {
  // Far from the central meridian of the zone the UTM grid is rotated
  // against true north: the camera's up axis must stay vertical and the
  // heading change by the convergence (about 1 deg at 30N, -97 = 2 deg off
  // the zone's central meridian -99).
  const SiteFrame site(Geodetic{30.0, -97.0, 100});
  const Eigen::Matrix3d r = EnuFromUtmRotation(site, Eigen::Vector3d::Zero());
  EXPECT_NEAR(r(2, 2), 1.0, 1e-6);
  const double conv_deg = std::atan2(r(1, 0), r(0, 0)) * 180 / M_PI;
  EXPECT_NEAR(std::abs(conv_deg), 2.0 * std::sin(30 * M_PI / 180), 0.02);  // dlon sin(lat)
}

TEST(ModelIo, ReadPosesByTimeWithSensorAndInterpolation) {
  testing::TempDir dir("sfm_model_io_t");
  Scene scene = PosedScene();
  const Eigen::Vector3d utm = scene.site.UtmFromEnu(Eigen::Vector3d(0, 0, 40));
  std::ofstream f(dir.Join("truth.csv"));
  f << "sensor,t,easting,northing,up,qw,qx,qy,qz\n" << std::setprecision(12);
  for (int k = 0; k <= 20; ++k)
    f << "rgb," << k << "," << utm.x() + k << "," << utm.y() << "," << utm.z() << ",0,1,0,0\n";
  f << "event,0.5,0,0,0,1,0,0,0\n";
  f.close();
  scene.images[0].t_s = 3.0;   // exact row
  scene.images[1].t_s = 3.25;  // interpolated
  scene.images[2].t_s = 99;    // outside
  ReadPosesOptions o;
  o.sensor = "rgb";
  const auto s = ReadPoses(o, dir.Join("truth.csv"), &scene);
  EXPECT_TRUE(s.by_time);
  EXPECT_EQ(s.num_rows, 21);
  EXPECT_NEAR(scene.site.UtmFromEnu(CenterInWorld(scene.images[0].cam_from_world)).x(), utm.x() + 3,
              1e-6);
  EXPECT_NEAR(scene.site.UtmFromEnu(CenterInWorld(scene.images[1].cam_from_world)).x(),
              utm.x() + 3.25, 1e-6);
  EXPECT_EQ(scene.images[2].pose_source, PoseSource::kSfm) << "unchanged";
  ASSERT_FALSE(s.unmatched.empty());
}

TEST(ModelIo, ReadPosesErrorsNameFileAndField) {
  testing::TempDir dir("sfm_model_io_e");
  Scene scene = PosedScene();
  testing::WriteTextFile(dir.Join("a.csv"), "file,easting,northing,up,qw,qx,qy\nx,1,2,3,1,0,0\n");
  EXPECT_THROW(ReadPoses(ReadPosesOptions(), dir.Join("a.csv"), &scene), Error);
  testing::WriteTextFile(dir.Join("b.csv"),
                         "file,easting,northing,up,qw,qx,qy,qz\nx,1,2,3,2,0,0,0\n");
  try {
    ReadPoses(ReadPosesOptions(), dir.Join("b.csv"), &scene);
    FAIL() << "non-unit quaternion accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("b.csv"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("quaternion"), std::string::npos);
  }
  EXPECT_THROW(ReadPoses(ReadPosesOptions(), dir.Join("missing.csv"), &scene), Error);
}

TEST(ModelIo, ColmapTextAndPlyAreConsistent) {
  testing::TempDir dir("sfm_model_io_c");
  const Scene scene = PosedScene();
  WriteColmapText(scene, nullptr, dir.Join("sparse"));
  WritePly(scene, dir.Join("sparse.ply"));
  EXPECT_EQ(CountDataLines(dir.Join("sparse/cameras.txt")), 1);
  EXPECT_EQ(CountDataLines(dir.Join("sparse/images.txt")),
            2 * static_cast<int>(scene.images.size()));
  EXPECT_EQ(CountDataLines(dir.Join("sparse/points3D.txt")), 1);
  std::ifstream pts(dir.Join("sparse/points3D.txt"));
  std::string line;
  while (std::getline(pts, line) && line[0] == '#') {
  }
  // id x y z r g b err (img idx)x2
  std::istringstream ss(line);
  double v;
  int count = 0;
  while (ss >> v) ++count;
  EXPECT_EQ(count, 8 + 4);
  const std::string ply = testing::ReadTextFile(dir.Join("sparse.ply"));
  EXPECT_NE(ply.find("element vertex 1"), std::string::npos);
}

}  // namespace
}  // namespace evortho
