#include "sfm/sfm_outputs.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "io/poses_csv.h"
#include "tests/sfm/synthetic.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

std::string Slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(WriteSfmOutputs, TheWorkFolderHoldsTheModel) {
  testing::StageFixture f = testing::MakeStageFixture({}, 30, 2, 41);
  for (auto& im : f.scene.images) im.pose_source = PoseSource::kSfm;
  for (size_t t = 0; t < f.points.size(); ++t) {
    Point3D p;
    p.xyz = f.points[t];
    for (const TrackObservation& o : f.tracks[t])
      p.track.push_back({f.scene.images[o.image_idx].image_id, o.keypoint_idx});
    f.scene.points.push_back(p);
  }
  testing::TempDir tmp;
  const std::string dir = tmp.Join("work/nested");  // created
  WriteSfmOutputs(dir, f.scene, f.features, "{\"success\": true}");
  for (const char* name : {"sparse/cameras.txt", "sparse/images.txt", "sparse/points3D.txt",
                           "sparse.ply", "poses.csv", "sfm_summary.json"})
    EXPECT_TRUE(std::filesystem::is_regular_file(dir + "/" + name)) << name;
  EXPECT_EQ(Slurp(dir + "/sfm_summary.json"), "{\"success\": true}\n");
  // The poses read back are the scene's.
  Scene back = f.scene;
  for (auto& im : back.images) im.cam_from_world = Rigid3d();
  const ReadPosesSummary rs = ReadPoses(ReadPosesOptions(), dir + "/poses.csv", &back);
  EXPECT_EQ(rs.num_matched, static_cast<int>(f.scene.images.size()));
  for (size_t i = 0; i < back.images.size(); ++i)
    EXPECT_LT((CenterInWorld(back.images[i].cam_from_world) -
               CenterInWorld(f.scene.images[i].cam_from_world))
                  .norm(),
              1e-3);
  // No temporaries left behind.
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

TEST(WriteSfmOutputs, WithoutASiteThereAreNoPosesCsv) {
  testing::StageFixture f = testing::MakeStageFixture({}, 10, 2, 42);
  f.scene.site = SiteFrame();
  testing::TempDir tmp;
  WriteSfmOutputs(tmp.path(), f.scene, f.features, "{}");
  EXPECT_TRUE(std::filesystem::is_regular_file(tmp.Join("sparse.ply")));
  EXPECT_FALSE(std::filesystem::exists(tmp.Join("poses.csv")));
}

}  // namespace
}  // namespace evortho
