// Direct georeferencing on rendered flights with exact truth: a climb is
// zoom between frames (it measures vertical motion, not height), climbing
// frames are flagged for the mosaic, and a flying height from image motion
// that disagrees with GNSS is refused.
#include "sfm/direct_georeferencing.h"

#include <random>

#include <gtest/gtest.h>

#include "core/attitude.h"
#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

Rigid3d NadirEast(const Eigen::Vector3d& center) {
  const Eigen::Quaterniond q(WorldFromCamRotation(Attitude{90.0, -90.0, 0.0}).transpose());
  return Rigid3d(q, -(q * center));
}

struct Flight {
  std::vector<Rigid3d> poses;
  std::vector<double> times_s;
  std::vector<bool> climbing;  // true vertical speed 3 m/s
};

// A vertical climb from 8 m to 40 m at 3 m/s above x = -20 m, then a level
// line east at 8 m/s; a frame every 0.5 s.
Flight ClimbThenLine() {
  Flight f;
  double t = 0;
  for (double z = 8; z < 40; z += 1.5, t += 0.5) {
    f.poses.push_back(NadirEast({-20, 0, z}));
    f.times_s.push_back(t);
    f.climbing.push_back(true);
  }
  for (double x = -20; x <= 20; x += 4, t += 0.5) {
    f.poses.push_back(NadirEast({x, 0, 40}));
    f.times_s.push_back(t);
    f.climbing.push_back(false);
  }
  return f;
}

testing::SyntheticSurvey Look() {
  testing::SyntheticSurvey s;
  s.width = 400;
  s.height = 300;
  return s;
}

TEST(DirectGeoreference, ClimbIsVerticalMotionNotHeight) {
  const Flight f = ClimbThenLine();
  Scene scene = testing::RenderPoses(Look(), f.poses, f.times_s);
  // Consumer-like horizontal white noise: a climb pair has a GNSS
  // "baseline" of a metre or two and only zoom between its images.
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 0.7);
  for (Image& im : scene.images) {
    im.prior.position_in_world.x() += noise(rng);
    im.prior.position_in_world.y() += noise(rng);
  }
  const DirectGeorefSummary s = DirectGeoreference(DirectGeorefOptions(), &scene);
  EXPECT_EQ(s.ground_source, GroundSource::kImageMotion);
  EXPECT_STREQ(GroundSourceName(s.ground_source), "image motion");
  EXPECT_NEAR(s.ground_up_m, 0.0, 0.8);  // 2 % of the flying height
  EXPECT_GT(s.pairs_zoom, 15);
  ASSERT_EQ(s.frames.size(), scene.images.size());
  for (size_t i = 0; i < scene.images.size(); ++i) {
    const double t = f.times_s[i];
    const double top_s = 32.0 / 3.0;  // end of the climb
    if (f.climbing[i] && t < top_s - 2) {
      EXPECT_TRUE(s.frames[i].vertical_motion) << i;
      EXPECT_NEAR(s.frames[i].vertical_speed_mps, 3.0, 0.3) << i;
    }
    if (!f.climbing[i] && t > top_s + 2.5) {
      EXPECT_FALSE(s.frames[i].vertical_motion) << i;
      EXPECT_NEAR(s.frames[i].agl_m, 40.0, 2.0) << i;
    }
    if (f.climbing[i] && !std::isnan(s.frames[i].image_vertical_speed_mps) && t < top_s - 2) {
      EXPECT_NEAR(s.frames[i].image_vertical_speed_mps, 3.0, 0.6) << i;
    }
  }
}

TEST(DirectGeoreference, HeightThatDisagreesWithGnssIsRefused) {
  // A level line at 40 m whose frames 6-10 look down on a roof 15 m high
  // (rendered from 25 m above the texture): image motion measures 25 m
  // there, GNSS 40 m above the ground.
  Flight f;
  for (int k = 0; k < 16; ++k) {
    const bool roof = k >= 6 && k <= 10;
    f.poses.push_back(NadirEast({-30.0 + 4 * k, 0, roof ? 25.0 : 40.0}));
    f.times_s.push_back(0.5 * k);
  }
  Scene scene = testing::RenderPoses(Look(), f.poses, f.times_s);
  for (Image& im : scene.images) im.prior.position_in_world.z() = 40;
  const DirectGeorefSummary s = DirectGeoreference(DirectGeorefOptions(), &scene);
  ASSERT_EQ(s.ground_source, GroundSource::kImageMotion);
  EXPECT_NEAR(s.ground_up_m, 0.0, 0.8);
  for (int k = 7; k <= 9; ++k) {
    EXPECT_EQ(s.frames[k].height_source, DirectHeightSource::kRefused) << k;
    EXPECT_NEAR(CenterInWorld(scene.images[k].cam_from_world).z(), 40.0, 1e-9) << k;  // GNSS
  }
  EXPECT_GE(s.heights_refused, 3);
  for (int k : {0, 1, 2, 13, 14, 15}) {
    EXPECT_EQ(s.frames[k].height_source, DirectHeightSource::kImageMotion) << k;
    EXPECT_NEAR(s.frames[k].agl_m, 40.0, 1.2) << k;
  }
  // The image scale changes at the roof's edges as in a climb: only there
  // may a frame be flagged.
  for (int k = 0; k < 16; ++k) {
    if (k != 5 && k != 6 && k != 10 && k != 11) {
      EXPECT_FALSE(s.frames[k].vertical_motion) << k;
    }
  }
}

TEST(DirectGeoreference, OptionsAreChecked) {
  std::string why;
  DirectGeorefOptions o;
  EXPECT_TRUE(o.Check(&why));
  o.min_translation_over_zoom = 0;
  EXPECT_FALSE(o.Check(&why));
  o = DirectGeorefOptions();
  o.max_vertical_speed_mps = -1;
  EXPECT_FALSE(o.Check(&why));
  o = DirectGeorefOptions();
  o.pair_neighbours = 0;
  EXPECT_FALSE(o.Check(&why));
}

}  // namespace
}  // namespace evortho
