// DJI XMP attitudes read from real JPEG files (a caliterra photo with its
// EXIF GPS, an XMP packet with drone-dji tags inserted) against camera
// poses written down directly in ENU.
#include "io/exif.h"

#include <cmath>
#include <fstream>
#include <iterator>
#include <sstream>

#include <gtest/gtest.h>

#include "core/attitude.h"
#include "io/frames_folder.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

constexpr double kRad = M_PI / 180;

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// An XMP packet as DJI writes it (attribute form, signed two decimals).
std::string DjiXmp(double gimbal_yaw, double gimbal_pitch, double gimbal_roll, double flight_yaw,
                   bool element_form = false) {
  auto num = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%+.2f", v);
    return std::string(buf);
  };
  std::ostringstream x;
  x << "<?xpacket begin=\"\xEF\xBB\xBF\" id=\"W5M0MpCehiHzreSzNTczkc9d\"?>\n"
    << "<x:xmpmeta xmlns:x=\"adobe:ns:meta/\"><rdf:RDF "
       "xmlns:rdf=\"http://www.w3.org/1999/02/22-rdf-syntax-ns#\">\n"
    << "<rdf:Description rdf:about=\"DJI Meta Data\" "
       "xmlns:drone-dji=\"http://www.dji.com/drone-dji/1.0/\"\n"
    << "   drone-dji:AbsoluteAltitude=\"+357.20\"\n"
    << "   drone-dji:RelativeAltitude=\"+40.10\"\n";
  if (!element_form) {
    x << "   drone-dji:GimbalRollDegree=\"" << num(gimbal_roll) << "\"\n"
      << "   drone-dji:GimbalYawDegree=\"" << num(gimbal_yaw) << "\"\n"
      << "   drone-dji:GimbalPitchDegree=\"" << num(gimbal_pitch) << "\"\n";
  }
  x << "   drone-dji:FlightRollDegree=\"+1.30\"\n"
    << "   drone-dji:FlightYawDegree=\"" << num(flight_yaw) << "\"\n"
    << "   drone-dji:FlightPitchDegree=\"-4.30\">\n";
  if (element_form) {
    x << "<drone-dji:GimbalRollDegree>" << num(gimbal_roll) << "</drone-dji:GimbalRollDegree>\n"
      << "<drone-dji:GimbalYawDegree>" << num(gimbal_yaw) << "</drone-dji:GimbalYawDegree>\n"
      << "<drone-dji:GimbalPitchDegree>" << num(gimbal_pitch) << "</drone-dji:GimbalPitchDegree>\n";
  }
  x << "</rdf:Description></rdf:RDF></x:xmpmeta>\n<?xpacket end=\"w\"?>";
  return x.str();
}

// Copies a JPEG and inserts `xmp` as an APP1 segment right after SOI.
void WriteJpegWithXmp(const std::string& src, const std::string& dst, const std::string& xmp) {
  const std::string jpeg = ReadBytes(src);
  ASSERT_GE(jpeg.size(), 2u);
  ASSERT_EQ(static_cast<unsigned char>(jpeg[0]), 0xFF);
  ASSERT_EQ(static_cast<unsigned char>(jpeg[1]), 0xD8);
  const std::string body = std::string("http://ns.adobe.com/xap/1.0/") + '\0' + xmp;
  const size_t len = body.size() + 2;
  ASSERT_LT(len, 65536u);
  std::string seg = "\xFF\xE1";
  seg += static_cast<char>(len >> 8);
  seg += static_cast<char>(len & 0xFF);
  seg += body;
  std::ofstream out(dst, std::ios::binary);
  out << jpeg.substr(0, 2) << seg << jpeg.substr(2);
}

// world_from_cam (ENU) of a camera given by its optical axis and the
// direction of its image top: x = image right, y = image down, z = axis.
Eigen::Matrix3d FromAxisAndTop(const Eigen::Vector3d& axis, const Eigen::Vector3d& top) {
  const Eigen::Vector3d z = axis.normalized();
  const Eigen::Vector3d y = -(top - top.dot(z) * z).normalized();
  Eigen::Matrix3d r;
  r.col(0) = y.cross(z);
  r.col(1) = y;
  r.col(2) = z;
  return r;
}

struct TruePose {
  double yaw, pitch, roll;  // what the gimbal writes
  Eigen::Matrix3d world_from_cam;
};

std::vector<TruePose> TruePoses() {
  const Eigen::Vector3d down(0, 0, -1), north(0, 1, 0), east(1, 0, 0);
  const double c = std::cos(30 * kRad), s = std::sin(30 * kRad);
  return {
      {0, -90, 0, FromAxisAndTop(down, north)},
      {90, -90, 0, FromAxisAndTop(down, east)},
      {180, -90, 0, FromAxisAndTop(down, -north)},
      {-90, -90, 0, FromAxisAndTop(down, -east)},
      // Nadir written with roll 180 (DJI H30T and others): image top south.
      {0, -90, 180, FromAxisAndTop(down, -north)},
      // Oblique -60 towards the north, and towards the east.
      {0, -60, 0, FromAxisAndTop(Eigen::Vector3d(0, s, -c), Eigen::Vector3d(0, c, s))},
      {90, -60, 0, FromAxisAndTop(Eigen::Vector3d(s, 0, -c), Eigen::Vector3d(c, 0, s))},
      // Looking north at the horizon, right side 10 deg down.
      {0, 0, 10,
       FromAxisAndTop(north, Eigen::Vector3d(std::sin(10 * kRad), 0, std::cos(10 * kRad)))},
  };
}

TEST(ExifXmp, DjiGimbalAttitudeGivesTheTrueCameraRotation) {
  testing::TempDir dir("exif_xmp");
  const std::string src = testing::SourceDir() + "/examples/caliterra/IMG_9362.jpg";
  int k = 0;
  for (const TruePose& p : TruePoses()) {
    for (bool element_form : {false, true}) {
      const std::string path = dir.Join("dji_" + std::to_string(k++) + ".jpg");
      // The aircraft heads 25 deg elsewhere: the camera's yaw is the gimbal's.
      WriteJpegWithXmp(src, path, DjiXmp(p.yaw, p.pitch, p.roll, p.yaw + 25, element_form));
      const ExifInfo e = ReadExif(path);
      ASSERT_TRUE(e.gps) << "EXIF GPS kept";
      ASSERT_TRUE(e.relative_altitude_m);
      EXPECT_NEAR(*e.relative_altitude_m, 40.1, 1e-9);
      ASSERT_TRUE(e.gimbal) << path;
      EXPECT_NEAR(e.gimbal->yaw_deg, p.yaw, 1e-9);
      EXPECT_NEAR(e.gimbal->pitch_deg, p.pitch, 1e-9);
      EXPECT_NEAR(e.gimbal->roll_deg, p.roll, 1e-9);
      ASSERT_TRUE(e.flight);
      EXPECT_NEAR(e.flight->yaw_deg, p.yaw + 25, 1e-9);
      EXPECT_NEAR(e.flight->pitch_deg, -4.3, 1e-9);
      EXPECT_NEAR(e.flight->roll_deg, 1.3, 1e-9);
      const Eigen::Matrix3d r = WorldFromCamRotation(*e.gimbal);
      EXPECT_LT((r - p.world_from_cam).norm(), 1e-6)
          << "yaw " << p.yaw << " pitch " << p.pitch << " roll " << p.roll << "\n"
          << r << "\nexpected\n"
          << p.world_from_cam;
    }
  }
}

TEST(ExifXmp, FramesFolderCarriesTheGimbalAttitude) {
  testing::TempDir dir("exif_xmp_folder");
  const std::string src_dir = testing::SourceDir() + "/examples/caliterra/";
  WriteJpegWithXmp(src_dir + "IMG_9362.jpg", dir.Join("IMG_9362.jpg"), DjiXmp(-90, -90, 0, 10));
  WriteJpegWithXmp(src_dir + "IMG_9363.jpg", dir.Join("IMG_9363.jpg"), DjiXmp(45, -60, 0, 40));
  const Scene scene = LoadFramesFolder(dir.path(), FramesFolderOptions());
  ASSERT_EQ(scene.images.size(), 2u);
  for (const Image& im : scene.images) {
    ASSERT_TRUE(im.attitude) << im.name;
    ASSERT_TRUE(im.prior.relative_altitude_m);
  }
  EXPECT_NEAR(scene.images[0].attitude->yaw_deg, -90, 1e-9);
  EXPECT_NEAR(scene.images[1].attitude->pitch_deg, -60, 1e-9);
}

TEST(ExifXmp, NoGimbalTagsNoAttitude) {
  testing::TempDir dir("exif_xmp_none");
  const std::string path = dir.Join("a.jpg");
  WriteJpegWithXmp(testing::SourceDir() + "/examples/caliterra/IMG_9362.jpg", path,
                   "<x:xmpmeta xmlns:x=\"adobe:ns:meta/\"><rdf:RDF/></x:xmpmeta>");
  const ExifInfo e = ReadExif(path);
  EXPECT_FALSE(e.gimbal);
  EXPECT_FALSE(e.flight);
  EXPECT_TRUE(e.gps);
}

TEST(ExifXmp, DjiRtkStandardDeviationsBecomeTheGnssSigma) {
  testing::TempDir dir("exif_xmp_rtk");
  const std::string src = testing::SourceDir() + "/examples/caliterra/IMG_9362.jpg";
  std::string xmp = DjiXmp(0, -90, 0, 0);
  const std::string rtk =
      "   drone-dji:RtkStdLon=\"0.01234\"\n   drone-dji:RtkStdLat=\"0.02100\"\n"
      "   drone-dji:RtkStdHgt=\"0.03500\"\n";
  xmp.insert(xmp.find("   drone-dji:AbsoluteAltitude"), rtk);
  WriteJpegWithXmp(src, dir.Join("IMG_9362.jpg"), xmp);
  const ExifInfo e = ReadExif(dir.Join("IMG_9362.jpg"));
  ASSERT_TRUE(e.gps_h_acc_m && e.gps_v_acc_m);
  EXPECT_DOUBLE_EQ(*e.gps_h_acc_m, 0.021);  // the larger of lon / lat
  EXPECT_DOUBLE_EQ(*e.gps_v_acc_m, 0.035);
  // A second image without RTK tags: no claimed accuracy (NaN = default).
  WriteJpegWithXmp(testing::SourceDir() + "/examples/caliterra/IMG_9363.jpg",
                   dir.Join("IMG_9363.jpg"), DjiXmp(0, -90, 0, 0));
  const Scene scene = LoadFramesFolder(dir.path(), FramesFolderOptions());
  ASSERT_EQ(scene.images.size(), 2u);
  EXPECT_DOUBLE_EQ(scene.images[0].prior.sigma_m.x(), 0.021);
  EXPECT_DOUBLE_EQ(scene.images[0].prior.sigma_m.z(), 0.035);
  EXPECT_TRUE(std::isnan(scene.images[1].prior.sigma_m.x()));
}

}  // namespace
}  // namespace evortho
