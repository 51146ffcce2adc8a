#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "io/csv.h"
#include "io/gnss.h"
#include "io/input_checks.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

using testing::TempDir;
using testing::WriteTextFile;

// Expects an evortho::Error whose message contains every needle.
template <typename F>
void ExpectError(F f, std::vector<std::string> needles) {
  try {
    f();
    FAIL() << "no error thrown";
  } catch (const Error& e) {
    for (const auto& n : needles)
      EXPECT_NE(std::string(e.what()).find(n), std::string::npos)
          << "message '" << e.what() << "' lacks '" << n << "'";
  }
}

TEST(Csv, ParsesWithCommentsBlankLinesAndSpaces) {
  const CsvTable t = CsvTable::Parse("# comment\nfile, t\n\na.png, 1.5\n b.png ,2\n", "f.csv");
  ASSERT_EQ(t.NumRows(), 2u);
  EXPECT_EQ(t.GetString(1, t.Column("file")), "b.png");
  EXPECT_DOUBLE_EQ(t.GetDouble(0, t.Column("t")), 1.5);
  EXPECT_EQ(t.LineNumber(1), 5);
}

TEST(Csv, ErrorsNameFileLineAndColumn) {
  ExpectError([] { CsvTable::Parse("file,t\na.png,abc\n", "f.csv").GetDouble(0, 1); },
              {"f.csv", "line 2", "column 't'", "not a number"});
  ExpectError([] { CsvTable::Parse("file,t\na.png,nan\n", "f.csv").GetDouble(0, 1); },
              {"f.csv", "NaN"});
  ExpectError([] { CsvTable::Parse("file,t\na.png\n", "f.csv"); }, {"f.csv", "line 2", "columns"});
  ExpectError([] { CsvTable::Parse("file,t\n", "f.csv").Column("lat"); }, {"f.csv", "'lat'"});
  ExpectError([] { CsvTable::Read("/nonexistent/x.csv"); }, {"/nonexistent/x.csv"});
  ExpectError([] { CsvTable::Parse("", "e.csv"); }, {"e.csv", "empty"});
}

TEST(Csv, WriteReadRoundTrip) {
  TempDir dir;
  const std::string path = dir.Join("out.csv");
  WriteCsvAtomic(path, {"a", "b"}, {{"1", FormatDouble(0.1)}, {"2", FormatDouble(1e-300)}});
  const CsvTable t = CsvTable::Read(path);
  EXPECT_EQ(t.GetDouble(0, 1), 0.1);
  EXPECT_EQ(t.GetDouble(1, 1), 1e-300);
}

TEST(Gnss, TrackWithAccuracyAndInterpolation) {
  TempDir dir;
  const std::string path = dir.Join("gnss.csv");
  WriteTextFile(
      path,
      "t,lat,lon,alt,h_acc,v_acc\n0,39.0,-75.0,100,0.02,0.04\n1,39.001,-75.002,110,0.04,0.08\n");
  const GnssFile g = ReadGnssFile(path);
  ASSERT_EQ(g.kind, GnssFile::Kind::kTrack);
  ASSERT_EQ(g.track.size(), 2u);
  const auto s = InterpolateTrack(g.track, 0.25);
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->geodetic.lat_deg, 39.00025, 1e-12);
  EXPECT_NEAR(s->geodetic.lon_deg, -75.0005, 1e-12);
  EXPECT_NEAR(s->geodetic.alt_m, 102.5, 1e-12);
  EXPECT_NEAR(s->h_acc_m, 0.025, 1e-12);
  EXPECT_FALSE(InterpolateTrack(g.track, 1.5));
  EXPECT_FALSE(InterpolateTrack(g.track, -0.1));
}

TEST(Gnss, PerImageWithAttitude) {
  TempDir dir;
  const std::string path = dir.Join("geo.csv");
  WriteTextFile(path,
                "file,lat,lon,alt,yaw,pitch,roll\nframes/"
                "a.png,39,-75,100,10,-90,1\nb.png,39.1,-75,100,20,-85,0\n");
  const GnssFile g = ReadGnssFile(path);
  ASSERT_EQ(g.kind, GnssFile::Kind::kPerImage);
  ASSERT_EQ(g.images.count("a.png"), 1u);
  ASSERT_TRUE(g.images.at("b.png").attitude);
  EXPECT_DOUBLE_EQ(g.images.at("b.png").attitude->pitch_deg, -85);
  EXPECT_TRUE(std::isnan(g.images.at("a.png").h_acc_m));
}

TEST(Gnss, GeoTxtWgs84AndUtm) {
  TempDir dir;
  const std::string p1 = dir.Join("geo.txt");
  WriteTextFile(
      p1,
      "EPSG:4326\nIMG_1.JPG -98.09 30.17 350 0 -90 0 1.5 3\nIMG_2.JPG -98.091 30.171 351\n"
      "IMG_3.JPG -98.092 30.172 352 0 0 0 2 4\n");
  const GnssFile g = ReadGnssFile(p1);
  ASSERT_EQ(g.kind, GnssFile::Kind::kGeoTxt);
  EXPECT_NEAR(g.images.at("IMG_1.JPG").geodetic.lat_deg, 30.17, 1e-12);
  EXPECT_NEAR(g.images.at("IMG_1.JPG").geodetic.lon_deg, -98.09, 1e-12);
  EXPECT_DOUBLE_EQ(g.images.at("IMG_1.JPG").h_acc_m, 1.5);
  EXPECT_TRUE(g.images.at("IMG_1.JPG").attitude);
  EXPECT_FALSE(g.images.at("IMG_2.JPG").attitude);
  // ODM: "camera angles can be set to 0 if they are not available".
  EXPECT_FALSE(g.images.at("IMG_3.JPG").attitude);
  EXPECT_DOUBLE_EQ(g.images.at("IMG_3.JPG").h_acc_m, 2);
  // UTM 18N: the central meridian -75 at the equator is (500000, 0).
  const std::string p2 = dir.Join("geo_utm.txt");
  WriteTextFile(p2, "EPSG:32618\nA.jpg 500000 0 10\n");
  const GnssFile u = ReadGnssFile(p2);
  EXPECT_NEAR(u.images.at("A.jpg").geodetic.lon_deg, -75.0, 1e-9);
  EXPECT_NEAR(u.images.at("A.jpg").geodetic.lat_deg, 0.0, 1e-9);
}

TEST(Gnss, BadInputsAreClearErrors) {
  TempDir dir;
  auto write = [&](const std::string& name, const std::string& text) {
    WriteTextFile(dir.Join(name), text);
    return dir.Join(name);
  };
  const auto nonmono = write("a.csv", "t,lat,lon,alt\n0,39,-75,1\n0,39,-75,1\n");
  ExpectError([&] { ReadGnssFile(nonmono); }, {"a.csv", "line 3", "increasing"});
  const auto nan = write("b.csv", "t,lat,lon,alt\n0,nan,-75,1\n");
  ExpectError([&] { ReadGnssFile(nan); }, {"b.csv", "line 2", "lat"});
  const auto range = write("c.csv", "file,lat,lon,alt\nx.png,95,-75,1\n");
  ExpectError([&] { ReadGnssFile(range); }, {"c.csv", "line 2", "lat"});
  const auto missing = write("d.csv", "t,lat,alt\n0,39,1\n");
  ExpectError([&] { ReadGnssFile(missing); }, {"d.csv", "'lon'"});
  const auto neither = write("e.csv", "time,lat,lon,alt\n0,39,-75,1\n");
  ExpectError([&] { ReadGnssFile(neither); }, {"e.csv", "'t'", "'file'"});
  const auto crs = write("geo.txt", "EPSG:999999\nA.jpg 1 2 3\n");
  ExpectError([&] { ReadGnssFile(crs); }, {"geo.txt", "CRS"});
  ExpectError([&] { ReadGnssFile(dir.Join("none.csv")); }, {"none.csv"});
}

TEST(Gnss, WrongSeparatorAndDegreesUnderAProjectedCrs) {
  TempDir dir;
  auto write = [&](const std::string& name, const std::string& text) {
    WriteTextFile(dir.Join(name), text);
    return dir.Join(name);
  };
  // A semicolon CSV used to be read as geo.txt: "unknown CRS 't;lat;lon;alt'".
  const auto semi = write("semi.csv", "t;lat;lon;alt\n0;39;-75;1\n");
  ExpectError([&] { ReadGnssFile(semi); }, {"semi.csv", "line 1", "separated by ';'"});
  const auto tabs = write("tabs.csv", "file\tlat\tlon\talt\nA.jpg\t39\t-75\t1\n");
  ExpectError([&] { ReadGnssFile(tabs); }, {"tabs.csv", "separated by '\\t'"});
  ExpectError([&] { CsvTable::Parse("file;t\na.png;1\n", "frames.csv"); },
              {"frames.csv", "line 1", "separated by ';'"});
  // Longitude/latitude under a UTM code used to land near the equator, exit 0.
  const auto degrees =
      write("geo.txt", "EPSG:32614\nA.jpg -98.09 30.17 350\nB.jpg -98.091 30.171 351\n");
  ExpectError([&] { ReadGnssFile(degrees); },
              {"geo.txt", "line 2", "look like degrees", "EPSG:4326"});
  // Real UTM values (and degrees under EPSG:4326) still read.
  const auto utm =
      write("geo_utm.txt", "EPSG:32614\nA.jpg 591000 3338000 350\nB.jpg 591010 3338000 350\n");
  EXPECT_EQ(ReadGnssFile(utm).images.size(), 2u);
}

TEST(InputChecks, CameraPositionsAsAWhole) {
  std::vector<Geodetic> spread = {{30.17, -98.09, 350}, {30.171, -98.09, 352}};
  EXPECT_TRUE(CheckCameraPositions(spread).empty());
  // One position in every row (2 cm apart at most).
  std::vector<Geodetic> same = {
      {30.17, -98.09, 350}, {30.17, -98.09, 351}, {30.1700002, -98.09, 350}};
  const auto p = CheckCameraPositions(same);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_NE(p[0].find("all 3 camera positions lie within"), std::string::npos) << p[0];
  // Altitudes from mixed references, and no altitude at all.
  std::vector<Geodetic> mixed = {{30.17, -98.09, 350}, {30.171, -98.09, 9350}};
  EXPECT_NE(CheckCameraPositions(mixed).at(0).find("altitudes span 9000 m"), std::string::npos);
  std::vector<Geodetic> zero = {{30.17, -98.09, 0}, {30.171, -98.09, 0}};
  EXPECT_NE(CheckCameraPositions(zero).at(0).find("exactly 0 m"), std::string::npos);
}

TEST(InputChecks, DuplicateImageRows) {
  const CsvTable t = CsvTable::Parse("file,t\na.png,1\nb.png,2\nsub/a.png,3\n", "frames.csv");
  ExpectError([&] { RefuseDuplicateImageRows(t, 0); },
              {"frames.csv", "line 4", "a.png is listed twice", "line 2"});
  EXPECT_NO_THROW(
      RefuseDuplicateImageRows(CsvTable::Parse("file,t\na.png,1\nb.png,2\n", "f.csv"), 0));
}

}  // namespace
}  // namespace evortho
