#include "sfm/decide_registration.h"

#include <gtest/gtest.h>

namespace evortho {
namespace {

TEST(DecideRegistration, EnoughObservationsInAnActiveImageRegisterIt) {
  std::vector<BaObservation> obs;
  for (int k = 0; k < 25; ++k) obs.push_back({0, k, Eigen::Vector2d::Zero()});
  for (int k = 0; k < 19; ++k) obs.push_back({1, k, Eigen::Vector2d::Zero()});
  for (int k = 0; k < 30; ++k) obs.push_back({2, k, Eigen::Vector2d::Zero()});
  const std::vector<char> active = {1, 1, 0, 1};
  EXPECT_EQ(DecideRegistration(20, obs, active), (std::vector<char>{1, 0, 0, 0}));
  EXPECT_EQ(DecideRegistration(19, obs, active), (std::vector<char>{1, 1, 0, 0}));
}

TEST(DecideRegistration, CountNamesTheOthers) {
  Scene scene;
  for (const char* name : {"a.jpg", "b.jpg", "c.jpg"}) {
    Image im;
    im.name = name;
    scene.images.push_back(im);
  }
  std::vector<std::string> names = {"stale"};
  EXPECT_EQ(CountRegistered(scene, {1, 0, 1}, &names), 2);
  EXPECT_EQ(names, std::vector<std::string>{"b.jpg"});
}

TEST(DecideRegistration, SfmNeedsTwoImagesAndTheFraction) {
  EXPECT_FALSE(EnoughRegistered(1, 2, 0.3));
  EXPECT_TRUE(EnoughRegistered(2, 2, 0.3));
  EXPECT_FALSE(EnoughRegistered(2, 10, 0.3));
  EXPECT_TRUE(EnoughRegistered(3, 10, 0.3));
}

}  // namespace
}  // namespace evortho
