// Ground control points: gcp_list.txt parsing with its error cases, GCPs in
// the bundle adjustment fixing a biased GNSS datum, checkpoints evaluated.
#include "sfm/control_points.h"

#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"
#include "io/gcp.h"
#include "sfm/bundle_adjustment.h"
#include "tests/sfm/synthetic.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

std::string Write(const testing::TempDir& dir, const std::string& name, const std::string& text) {
  const std::string p = dir.Join(name);
  std::ofstream(p) << text;
  return p;
}

TEST(GcpFile, ParsesOdmFormatsAndNamesEveryError) {
  testing::TempDir dir;
  const GcpFile f = ReadGcpFile(Write(dir, "gcp.txt",
                                      "WGS84 UTM 14N\n"
                                      "# comment\n"
                                      "544256.7 5320919.9 5 3044 2622 IMG_0525.jpg gcp1\n"
                                      "544256.7 5320919.9 5 4193 1552 IMG_0585.jpg gcp1\n"
                                      "544157.7 5320899.2 5.5 1606 2599 IMG_0535.jpg\n"));
  ASSERT_EQ(f.observations.size(), 3u);
  EXPECT_EQ(f.PointNames().size(), 2u);
  EXPECT_EQ(f.observations[0].gcp_name, "gcp1");
  EXPECT_EQ(f.observations[2].gcp_name, "544157.7 5320899.2 5.5");
  EXPECT_NEAR(f.observations[0].geodetic.lat_deg, 48.0, 0.1);  // UTM 14N near 48 N
  EXPECT_NEAR(f.observations[0].geodetic.lon_deg, -98.4, 0.1);
  EXPECT_EQ(f.observations[0].geodetic.alt_m, 5);
  EXPECT_EQ(f.observations[1].pixel_from_corner, Eigen::Vector2d(4193, 1552));
  // EPSG and PROJ forms.
  EXPECT_EQ(ReadGcpFile(Write(dir, "e.txt", "EPSG:32614\n544256.7 5320919.9 5 1 2 a.jpg\n"))
                .observations.size(),
            1u);
  EXPECT_EQ(ReadGcpFile(Write(dir, "p.txt",
                              "+proj=utm +zone=14 +datum=WGS84 +units=m +no_defs\n"
                              "544256.7 5320919.9 5 1 2 a.jpg\n"))
                .observations.size(),
            1u);
  auto fails = [&](const std::string& text, const std::string& needle) {
    try {
      ReadGcpFile(Write(dir, "bad.txt", text));
      ADD_FAILURE() << "no error for: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.txt"), std::string::npos) << e.what();
    }
  };
  fails("", "empty");
  fails("NOT A CRS\n1 2 3 4 5 a.jpg\n", "unknown projection");
  fails("EPSG:32614\n544256 5320919 5 1 2\n", "line 2");
  fails("EPSG:32614\n544256 5320919 x 1 2 a.jpg\n", "geo_z");
  fails("EPSG:32614\n544256 5320919 5 -1 2 a.jpg\n", "negative pixel");
  fails("EPSG:32614\n544256 nan 5 1 2 a.jpg\n", "geo_y");
  fails("EPSG:32614\n# only a comment\n", "no ground control point rows");
  EXPECT_THROW(ReadGcpFile(dir.Join("missing.txt")), Error);
}

// The synthetic survey with GNSS biased by metres and stretched 1 %; three
// ground points as GCPs and two as checkpoints.
struct Block {
  Scene scene;
  std::vector<Rigid3d> truth;
  std::vector<Eigen::Vector3d> points;
  std::vector<BaObservation> obs;
};

Block MakeBlock(int gcps, int checkpoints) {
  Block b;
  testing::SyntheticSurvey s;
  s.texture_px = 64;
  s.tilt_deg = 8;
  b.scene = testing::RenderSurvey(s, &b.truth);
  for (size_t i = 0; i < b.truth.size(); ++i) {
    b.scene.images[i].cam_from_world = b.truth[i];
    b.scene.images[i].pose_source = PoseSource::kDirect;
  }
  testing::MakeObservations(b.scene, 400, 6, 3, &b.points, &b.obs);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& t : b.truth) centroid += CenterInWorld(t);
  centroid /= static_cast<double>(b.truth.size());
  for (size_t i = 0; i < b.truth.size(); ++i) {
    Image& im = b.scene.images[i];
    im.prior.valid = true;
    im.prior.position_in_world =
        centroid + 1.01 * (CenterInWorld(b.truth[i]) - centroid) + Eigen::Vector3d(2, -1.5, 3);
    im.prior.sigma_m = Eigen::Vector3d(1.5, 1.5, 3);
  }
  // Control points: the best-seen true points, spread over the block.
  std::vector<int> views(b.points.size(), 0);
  for (const auto& o : b.obs) ++views[o.point_idx];
  std::vector<int> order(b.points.size());
  for (size_t p = 0; p < order.size(); ++p) order[p] = static_cast<int>(p);
  std::sort(order.begin(), order.end(), [&](int a, int c) { return views[a] > views[c]; });
  std::vector<int> chosen;
  for (int p : order) {
    bool far = true;
    for (int q : chosen) far &= (b.points[p] - b.points[q]).head<2>().norm() > 25;
    if (far) chosen.push_back(p);
    if (static_cast<int>(chosen.size()) == gcps + checkpoints) break;
  }
  for (size_t k = 0; k < chosen.size(); ++k) {
    ControlPoint cp;
    cp.name = "p" + std::to_string(k);
    cp.checkpoint = static_cast<int>(k) >= gcps;
    cp.position_in_world = b.points[chosen[k]];
    for (const auto& o : b.obs)
      if (o.point_idx == chosen[k]) cp.observations.push_back({o.image_idx, o.pixel});
    b.scene.control_points.push_back(cp);
  }
  b.scene.points.resize(b.points.size());
  for (size_t p = 0; p < b.points.size(); ++p)
    b.scene.points[p].xyz = b.points[p] + Eigen::Vector3d(2, -1.5, 3);
  for (size_t i = 0; i < b.truth.size(); ++i) {
    const Eigen::Vector3d c = b.scene.images[i].prior.position_in_world;
    const Eigen::Quaterniond q = b.truth[i].rotation;
    b.scene.images[i].cam_from_world = Rigid3d(q, -(q * c));
  }
  return b;
}

double CentreRmse(const Block& b) {
  double sq = 0;
  for (size_t i = 0; i < b.truth.size(); ++i)
    sq +=
        (CenterInWorld(b.scene.images[i].cam_from_world) - CenterInWorld(b.truth[i])).squaredNorm();
  return std::sqrt(sq / b.truth.size());
}

TEST(ControlPoints, GcpsFixABiasedGnssDatumAndCheckpointsMeasureIt) {
  auto run = [](int gcps, ControlPointSummary* cps) {
    Block b = MakeBlock(gcps, 2);
    BundleAdjustmentOptions o;
    o.refine_focal = o.refine_principal_point = o.refine_distortion = false;
    // One fix a second: the bias model takes up the receiver's offset.
    for (size_t i = 0; i < b.scene.images.size(); ++i)
      b.scene.images[i].t_s = static_cast<double>(i);
    o.max_iterations = 200;
    const std::vector<char> active(b.scene.images.size(), 1);
    const BundleAdjustmentSummary s = BundleAdjust(o, b.obs, active, b.scene.cameras, &b.scene);
    EXPECT_TRUE(s.success) << s.message;
    EXPECT_EQ(s.num_control_points, gcps);
    for (Image& im : b.scene.images) im.pose_source = PoseSource::kSfm;
    *cps = EvaluateControlPoints(b.scene);
    return CentreRmse(b);
  };
  ControlPointSummary with, without;
  const double rmse_with = run(3, &with), rmse_without = run(0, &without);
  std::printf("centre RMSE with 3 GCPs %.4f m, without %.4f m; checkpoints %s / %s\n", rmse_with,
              rmse_without, with.BriefReport().c_str(), without.BriefReport().c_str());
  // Measured: centres 3.91 -> 0.11 m, checkpoints 3.6 m -> X 0.9, Y 0.7,
  // Z 6.5 cm. What is left is the claimed 1.5 m GNSS, still weighed against
  // three GCPs 25 m apart (a slight tilt about them).
  EXPECT_GT(rmse_without, 1.0);  // the GNSS bias moves the block
  EXPECT_LT(rmse_with, 0.2);
  ASSERT_EQ(with.checkpoints_evaluated, 2);
  EXPECT_LT(with.checkpoint_rmse_m.head<2>().norm(), 0.03);
  EXPECT_LT(with.checkpoint_rmse_m.norm(), 0.1);
  EXPECT_GT(without.checkpoint_rmse_m.norm(), 1.0);
  EXPECT_EQ(with.gcps_evaluated, 3);
}

}  // namespace
}  // namespace evortho
