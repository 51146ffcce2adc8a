#include "sfm/stage_keys.h"

#include <gtest/gtest.h>

#include "sfm/reconstruction.h"
#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

TEST(StageKeys, EveryInputAndOptionThatMattersChangesTheKey) {
  testing::SyntheticSurvey survey;
  survey.texture_px = 64;
  std::vector<Rigid3d> truth;
  const Scene scene = testing::RenderSurvey(survey, &truth);
  const SfmOptions options;
  const uint64_t matches = MatchStageKey(options, scene), sfm = SfmResultKey(options, scene);
  EXPECT_NE(matches, sfm);
  EXPECT_EQ(MatchStageKey(options, scene), matches);  // repeatable

  // Thread counts and the work folder do not change a result.
  SfmOptions same = options;
  same.features.num_threads = same.matching.num_threads = 3;
  same.work_dir = "/elsewhere";
  same.read_cache = false;
  EXPECT_EQ(SfmResultKey(same, scene), sfm);
  EXPECT_EQ(MatchStageKey(same, scene), matches);

  SfmOptions ratio = options;
  ratio.matching.ratio = 0.75;
  EXPECT_NE(MatchStageKey(ratio, scene), matches);
  EXPECT_NE(SfmResultKey(ratio, scene), sfm);
  // A bundle option changes the SfM result, not the matches.
  SfmOptions bundle = options;
  bundle.bundle.max_iterations += 1;
  EXPECT_EQ(MatchStageKey(bundle, scene), matches);
  EXPECT_NE(SfmResultKey(bundle, scene), sfm);
  SfmOptions ground = options;
  ground.bundle.ground_up_m = -30;
  EXPECT_NE(SfmResultKey(ground, scene), sfm);

  auto changed = [&](auto edit) {
    Scene s = scene;
    edit(&s);
    return MatchStageKey(options, s) != matches && SfmResultKey(options, s) != sfm;
  };
  EXPECT_TRUE(changed([](Scene* s) { s->images[3].prior.position_in_world.x() += 0.01; }));
  EXPECT_TRUE(changed([](Scene* s) { s->images[3].prior.sigma_m.z() = 0.5; }));
  EXPECT_TRUE(changed([](Scene* s) { s->images[2].attitude = Attitude{10, -90, 0}; }));
  EXPECT_TRUE(changed([](Scene* s) { s->images[1].range_m = 40; }));
  EXPECT_TRUE(changed([](Scene* s) { s->cameras.begin()->second.fx *= 1.01; }));
  EXPECT_TRUE(changed([](Scene* s) { s->images[0].pixels.at<uint8_t>(5, 5) ^= 1; }));
  EXPECT_TRUE(changed([](Scene* s) { s->ground_up_m = 1.0; }));
}

}  // namespace
}  // namespace evortho
