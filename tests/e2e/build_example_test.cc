// End to end: `evortho build` on the embedded real example (20 caliterra
// images, EXIF GPS only) writes a georeferenced GeoTIFF where the GPS says.
#include <gtest/gtest.h>

#include <filesystem>

#include <gdal_priv.h>
#include <ogr_spatialref.h>

#include "io/frames_folder.h"
#include "sfm/direct_georeferencing.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {
namespace fs = std::filesystem;
using testing::CliPath;
using testing::RunCommand;
using testing::SourceDir;
using testing::TempDir;

TEST(BuildExample, DirectModeGeoTiffLiesWhereTheGpsSays) {
  TempDir tmp;
  const std::string frames = SourceDir() + "/examples/caliterra";
  const std::string out = tmp.Join("mosaic.tif");
  std::string log;
  const int rc = RunCommand(
      CliPath() + " build " + frames + " -o " + out + " --mode direct --resolution 0.25", &log);
  ASSERT_EQ(rc, 0) << log;
  ASSERT_TRUE(fs::exists(out)) << log;

  GDALAllRegister();
  GDALDatasetUniquePtr ds(GDALDataset::Open(out.c_str(), GDAL_OF_RASTER));
  ASSERT_TRUE(ds);
  // CRS: UTM 14N for this Texas site.
  const OGRSpatialReference* srs = ds->GetSpatialRef();
  ASSERT_TRUE(srs);
  ASSERT_TRUE(srs->GetAuthorityCode(nullptr));
  EXPECT_STREQ(srs->GetAuthorityCode(nullptr), "32614");
  // North-up geotransform at the requested resolution.
  double gt[6];
  ASSERT_EQ(ds->GetGeoTransform(gt), CE_None);
  EXPECT_NEAR(gt[1], 0.25, 1e-9);
  EXPECT_NEAR(gt[5], -0.25, 1e-9);
  EXPECT_EQ(gt[2], 0.0);
  EXPECT_EQ(gt[4], 0.0);
  // Colour + alpha, tiled, compressed.
  ASSERT_EQ(ds->GetRasterCount(), 4);
  EXPECT_EQ(ds->GetRasterBand(4)->GetColorInterpretation(), GCI_AlphaBand);
  int bx = 0, by = 0;
  ds->GetRasterBand(1)->GetBlockSize(&bx, &by);
  EXPECT_EQ(bx, 512);
  EXPECT_EQ(by, 512);
  const char* comp = ds->GetMetadataItem("COMPRESSION", "IMAGE_STRUCTURE");
  ASSERT_TRUE(comp);
  EXPECT_STREQ(comp, "DEFLATE");

  // Extent: contains every camera position, and equals the union of the
  // frames' ground footprints (direct poses, image corners through the
  // camera onto the estimated ground) within 2 m.
  FramesFolderOptions o;
  o.verify_pixels = false;
  Scene scene = LoadFramesFolder(frames, o);
  DirectGeoreference(DirectGeorefOptions(), &scene);
  const double x0 = gt[0], y1 = gt[3];
  const double x1 = x0 + gt[1] * ds->GetRasterXSize(), y0 = y1 + gt[5] * ds->GetRasterYSize();
  double fx0 = 1e300, fx1 = -1e300, fy0 = 1e300, fy1 = -1e300;
  for (const auto& im : scene.images) {
    const Eigen::Vector3d utm = scene.site.UtmFromGeodetic(im.prior.geodetic);
    EXPECT_GT(utm.x(), x0);
    EXPECT_LT(utm.x(), x1);
    EXPECT_GT(utm.y(), y0);
    EXPECT_LT(utm.y(), y1);
    const Camera& cam = scene.cameras.at(im.camera_id);
    const Rigid3d world_from_cam = im.cam_from_world.Inverse();
    for (const auto& px :
         {Eigen::Vector2d(0, 0), Eigen::Vector2d(cam.width - 1, 0),
          Eigen::Vector2d(cam.width - 1, cam.height - 1), Eigen::Vector2d(0, cam.height - 1)}) {
      const Eigen::Vector3d ray = world_from_cam.rotation * cam.CamFromImg(px);
      const Eigen::Vector3d c = world_from_cam.translation;
      const double s = (*scene.ground_up_m - c.z()) / ray.z();
      const Eigen::Vector3d g = scene.site.UtmFromEnu(c + s * ray);
      fx0 = std::min(fx0, g.x());
      fx1 = std::max(fx1, g.x());
      fy0 = std::min(fy0, g.y());
      fy1 = std::max(fy1, g.y());
    }
  }
  EXPECT_NEAR(x0, fx0, 2.0);
  EXPECT_NEAR(x1, fx1, 2.0);
  EXPECT_NEAR(y0, fy0, 2.0);
  EXPECT_NEAR(y1, fy1, 2.0);

  // The centre pixel under the middle camera is covered (alpha 255).
  const auto& mid = scene.images[scene.images.size() / 2];
  const Eigen::Vector3d c = scene.site.UtmFromGeodetic(mid.prior.geodetic);
  const int px = static_cast<int>((c.x() - x0) / gt[1]);
  const int py = static_cast<int>((c.y() - y1) / gt[5]);
  uint8_t alpha = 0;
  ASSERT_EQ(ds->GetRasterBand(4)->RasterIO(GF_Read, px, py, 1, 1, &alpha, 1, 1, GDT_Byte, 0, 0),
            CE_None);
  EXPECT_EQ(alpha, 255);
  // No temporary files left beside the output.
  for (const auto& e : fs::directory_iterator(tmp.path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

TEST(BuildExample, BadInputsFailCleanlyWithoutOutput) {
  TempDir tmp;
  const std::string out = tmp.Join("m.tif");
  std::string log;
  EXPECT_EQ(RunCommand(CliPath() + " build " + tmp.Join("nope") + " -o " + out, &log), 1);
  EXPECT_NE(log.find("nope"), std::string::npos) << log;
  EXPECT_NE(log.find("not found"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_NE(RunCommand(CliPath() + " build " + SourceDir() + "/examples/caliterra -o " + out +
                           " --resolution -3",
                       &log),
            0);
  EXPECT_NE(log.find("--resolution"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(RunCommand(CliPath() + " build " + SourceDir() + "/examples/caliterra -o " +
                           tmp.Join("no/such/dir/m.tif"),
                       &log),
            1);
  EXPECT_NE(log.find("output folder"), std::string::npos) << log;
}

}  // namespace
}  // namespace evortho
