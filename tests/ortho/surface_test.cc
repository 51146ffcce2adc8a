// Ground plane fit: a plane the points support is fitted; a plane through a
// small part of them (a tilted block, relief) is refused as weak and the
// median point height used instead.
#include "ortho/surface.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace evortho {
namespace {

Scene PointsScene(const std::vector<Eigen::Vector3d>& xyz) {
  Scene scene;
  for (const auto& p : xyz) {
    Point3D pt;
    pt.xyz = p;
    scene.points.push_back(pt);
  }
  return scene;
}

TEST(FitGroundPlane, FitsASlopeUnderOutliers) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-50, 50), tree(1, 15);
  std::normal_distribution<double> noise(0, 0.1);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 2000; ++i) {
    const double x = u(rng), y = u(rng);
    // 60 % ground on z = 2 + 0.05 x - 0.02 y, 40 % trees above it.
    const double ground = 2 + 0.05 * x - 0.02 * y;
    pts.emplace_back(x, y, ground + (i % 5 < 3 ? noise(rng) : tree(rng)));
  }
  const PlaneFitSummary s = FitGroundPlane(PlaneFitOptions(), PointsScene(pts));
  ASSERT_TRUE(s.fitted) << s.message;
  EXPECT_FALSE(s.weak);
  EXPECT_NEAR(s.plane[0], 2, 0.05);
  EXPECT_NEAR(s.plane[1], 0.05, 0.002);
  EXPECT_NEAR(s.plane[2], -0.02, 0.002);
  EXPECT_GT(s.num_inliers, 1100);
}

double MedianZ(const std::vector<Eigen::Vector3d>& pts) {
  std::vector<double> z;
  for (const auto& p : pts) z.push_back(p.z());
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  return z[z.size() / 2];
}

TEST(FitGroundPlane, APlaneThroughAFewPercentOfThePointsIsWeak) {
  // Heights spread over 10 m (relief, a noisy block): every plane holds
  // about a tenth of the points within 0.5 m.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-50, 50), h(-5, 5);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 3000; ++i) pts.emplace_back(u(rng), u(rng), 3 + h(rng));
  PlaneFitOptions o;
  o.min_inlier_fraction = 0;
  const PlaneFitSummary loose = FitGroundPlane(o, PointsScene(pts));
  ASSERT_TRUE(loose.fitted);  // what the fit did before the support rule
  EXPECT_LT(loose.num_inliers, 0.2 * pts.size());
  const PlaneFitSummary s = FitGroundPlane(PlaneFitOptions(), PointsScene(pts));
  EXPECT_FALSE(s.fitted);
  EXPECT_TRUE(s.weak);
  EXPECT_EQ(s.num_inliers, loose.num_inliers);
  EXPECT_NE(s.message.find("weak"), std::string::npos) << s.message;
  EXPECT_EQ(s.plane, Eigen::Vector3d(MedianZ(pts), 0, 0));
}

TEST(FitGroundPlane, ATiltedBlockFallsBackToTheMedianHeight) {
  // A block tilted 55 deg about the north axis (consumer GNSS altitude
  // drift): no plane within the 15 deg limit holds many of its points.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-50, 50);
  std::normal_distribution<double> noise(0, 0.2);
  const double slope = std::tan(55 * M_PI / 180);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 3000; ++i) {
    const double x = u(rng), y = u(rng);
    pts.emplace_back(x, y, -20 + slope * x + noise(rng));
  }
  const PlaneFitSummary s = FitGroundPlane(PlaneFitOptions(), PointsScene(pts));
  EXPECT_FALSE(s.fitted);
  EXPECT_EQ(s.plane, Eigen::Vector3d(MedianZ(pts), 0, 0)) << s.message;
}

// A DSM of a tilted plane: bilinear interpolation is exact for it inside the
// grid; NaN outside it and next to a no-data cell.
TEST(HeightGrid, InterpolatesAPlaneExactlyAndRefusesOutside) {
  HeightGrid g;
  g.x0 = 1000;
  g.y0 = 2000;
  g.cell_m = 2;
  g.heights.create(5, 6, CV_64F);
  auto plane = [](double e, double n) { return 10 + 0.1 * (e - 1000) - 0.05 * (2000 - n); };
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 6; ++c)
      g.heights.at<double>(r, c) = plane(g.x0 + (c + 0.5) * g.cell_m, g.y0 - (r + 0.5) * g.cell_m);
  for (double e : {1001.0, 1002.3, 1005.0, 1010.9})
    for (double n : {1999.0, 1996.2, 1991.1})
      EXPECT_NEAR(g.HeightAt(e, n), plane(e, n), 1e-9) << e << " " << n;
  EXPECT_TRUE(std::isnan(g.HeightAt(999.0, 1995)));   // west of the grid
  EXPECT_TRUE(std::isnan(g.HeightAt(1005, 2001.0)));  // north of it
  g.heights.at<double>(2, 2) = std::nan("");
  EXPECT_TRUE(std::isnan(g.HeightAt(1005.5, 1994.5)));  // next to the hole
  EXPECT_FALSE(std::isnan(g.HeightAt(1001, 1999)));     // far from it
}

TEST(Surface, PlaneAndDsmWithItsFallback) {
  const Surface p = Surface::Plane(3.0, 0.5, -0.25);
  EXPECT_FALSE(p.is_dsm());
  EXPECT_DOUBLE_EQ(p.PlaneUp(2, 4), 3.0 + 1.0 - 1.0);
  bool from_dsm = true;
  EXPECT_DOUBLE_EQ(p.Up(0, 0, 2, 4, 0, 0, &from_dsm), 3.0);
  EXPECT_FALSE(from_dsm);
  HeightGrid g;
  g.x0 = 0;
  g.y0 = 10;
  g.cell_m = 1;
  g.heights = cv::Mat(10, 10, CV_64F, cv::Scalar(107.0));
  const Surface d = Surface::Dsm(g, 1.5);
  EXPECT_TRUE(d.is_dsm());
  // Inside: ENU up at the cell = z_ref + (DSM height - h_ref).
  EXPECT_DOUBLE_EQ(d.Up(5, 5, 0, 0, 2.0, 100.0, &from_dsm), 9.0);
  EXPECT_TRUE(from_dsm);
  // Outside the DSM: the fallback plane.
  EXPECT_DOUBLE_EQ(d.Up(50, 5, 0, 0, 2.0, 100.0, &from_dsm), 1.5);
  EXPECT_FALSE(from_dsm);
}

}  // namespace
}  // namespace evortho
