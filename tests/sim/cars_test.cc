// Moving cars of the simulator against their definition: positions at two
// times are speed x time apart along the road, inside the set speed range;
// a nadir render at time t shows the car's paint at the car's centre and
// the static ground there without cars (NaN time) or once it has moved on;
// the world's other features do not depend on the number of cars.
#include <cmath>

#include <gtest/gtest.h>

#include "core/camera.h"
#include "sim/camera.h"
#include "sim/world.h"

namespace evortho {
namespace {

SimWorldOptions CarWorld(int cars) {
  SimWorldOptions wo;
  wo.seed = 5;
  wo.x_min = wo.y_min = -100;
  wo.x_max = wo.y_max = 100;
  wo.cars = cars;
  return wo;
}

TEST(SimCars, MoveAlongTheirRoadAtTheSetSpeed) {
  const SimWorld world(CarWorld(12));
  ASSERT_EQ(world.cars().size(), 12u);
  const double t1 = 3.0, t2 = 3.4;
  const auto a = world.CarsAt(t1), b = world.CarsAt(t2);
  ASSERT_EQ(a.size(), b.size());
  int checked = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const SimCar& car = *a[i].car;
    EXPECT_GE(car.speed_mps, 5.0);
    EXPECT_LE(car.speed_mps, 15.0);
    const Eigen::Vector2d d = b[i].centre - a[i].centre;
    if (d.norm() > 2 * car.speed_mps * (t2 - t1)) continue;  // wrapped at the area edge
    ++checked;
    EXPECT_NEAR(d.norm() / (t2 - t1), car.speed_mps, 1e-6) << "car " << i;
    EXPECT_NEAR(d.normalized().dot(a[i].heading), 1.0, 1e-9) << "drives forwards";
    // On its road, in a lane right of the centre line.
    const SimRoad& road = world.roads()[car.road];
    const Eigen::Vector2d dir = (road.b - road.a).normalized();
    const Eigen::Vector2d rel = a[i].centre - road.a;
    const double off = rel.x() * dir.y() - rel.y() * dir.x();  // right of a->b
    EXPECT_NEAR(off, car.lane * 0.25 * road.width_m, 1e-6);
  }
  EXPECT_GE(checked, 10);
}

TEST(SimCars, RenderedWhereTheyAreAndNotInTheStaticWorld) {
  const SimWorld world(CarWorld(6));
  const SimWorld no_cars(CarWorld(0));
  ASSERT_EQ(world.roads().size(), no_cars.roads().size());
  for (size_t i = 0; i < world.roads().size(); ++i)
    EXPECT_EQ(world.roads()[i].a, no_cars.roads()[i].a) << "cars change the world";
  const auto cache = MakeRadianceCache(world, SimLight::kDay, 0.02);
  const Camera cam = PinholeFromFov(64, 64, 20);
  SimRenderer renderer(world, *cache, cam);
  const double t = 2.0;
  int seen = 0;
  for (const SimCarPose& p : world.CarsAt(t)) {
    if (std::abs(p.centre.x()) > 90 || std::abs(p.centre.y()) > 90) continue;
    // Nadir camera 20 m above the car (cam z down, x east, y south).
    Rigid3d w;
    w.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
    w.translation = Eigen::Vector3d(p.centre.x(), p.centre.y(), 20);
    // Centre pixel lies on the roof (between the windows): paint x 1.15.
    const cv::Vec3f with = renderer.RenderRgb(w, t).at<cv::Vec3f>(32, 32);
    const cv::Vec3f without = renderer.RenderRgb(w).at<cv::Vec3f>(32, 32);
    const cv::Vec3f later = renderer.RenderRgb(w, t + 2.0).at<cv::Vec3f>(32, 32);
    Albedo roof;
    ASSERT_TRUE(SimWorld::CarAlbedoAt({p}, p.centre.x(), p.centre.y(), &roof));
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(with[c], roof[c], 1e-4);
      EXPECT_NEAR(without[c], later[c], 0.02) << "the ground once the car has moved on";
    }
    EXPECT_GT(cv::norm(with - without), 0.02);
    ++seen;
  }
  EXPECT_GE(seen, 3);
}

}  // namespace
}  // namespace evortho
