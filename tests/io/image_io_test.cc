// Image decoding (truncated / corrupt files are named errors, decoder
// warnings reach the caller) and the temporaries of atomic writes.
#include "io/image_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {
namespace fs = std::filesystem;
using testing::TempDir;

std::string ReadBytes(const std::string& path) { return testing::ReadTextFile(path); }

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary);
  f << bytes;
}

// A textured colour image (noise compresses to a long scan).
cv::Mat Texture(int w, int h) {
  cv::Mat img(h, w, CV_8UC3);
  cv::RNG rng(7);
  rng.fill(img, cv::RNG::UNIFORM, 0, 256);
  return img;
}

std::string ErrorOf(const std::string& path) {
  try {
    ReadImage(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ImageIo, JpegDecodesLikeOpenCv) {
  TempDir tmp;
  const std::string path = tmp.Join("a.jpg");
  ASSERT_TRUE(cv::imwrite(path, Texture(96, 64)));
  std::vector<std::string> warnings;
  const cv::Mat ours = ReadImage(path, &warnings);
  const cv::Mat theirs = cv::imread(path, cv::IMREAD_UNCHANGED | cv::IMREAD_IGNORE_ORIENTATION);
  ASSERT_EQ(ours.type(), CV_8UC3);
  ASSERT_EQ(ours.size(), theirs.size());
  EXPECT_EQ(cv::norm(ours, theirs, cv::NORM_INF), 0.0);
  EXPECT_TRUE(warnings.empty());
  // Gray JPEGs stay single-channel.
  cv::Mat gray;
  cv::cvtColor(Texture(40, 30), gray, cv::COLOR_BGR2GRAY);
  ASSERT_TRUE(cv::imwrite(tmp.Join("g.jpg"), gray));
  EXPECT_EQ(ReadImage(tmp.Join("g.jpg")).type(), CV_8UC1);
}

TEST(ImageIo, TruncatedJpegIsANamedError) {
  TempDir tmp;
  const std::string full = tmp.Join("full.jpg");
  ASSERT_TRUE(cv::imwrite(full, Texture(256, 192)));
  const std::string bytes = ReadBytes(full);
  const std::string half = tmp.Join("half.jpg");
  WriteBytes(half, bytes.substr(0, bytes.size() / 2));
  // OpenCV alone returns a grey-filled image for it.
  EXPECT_FALSE(cv::imread(half).empty());
  const std::string err = ErrorOf(half);
  EXPECT_NE(err.find("half.jpg"), std::string::npos) << err;
  EXPECT_NE(err.find("truncated JPEG"), std::string::npos) << err;
  // Header only: libjpeg's fatal error, named.
  WriteBytes(tmp.Join("stub.jpg"), bytes.substr(0, 20));
  EXPECT_NE(ErrorOf(tmp.Join("stub.jpg")).find("stub.jpg"), std::string::npos);
  WriteBytes(tmp.Join("empty.jpg"), "");
  EXPECT_NE(ErrorOf(tmp.Join("empty.jpg")).find("empty image file"), std::string::npos);
}

TEST(ImageIo, CorruptJpegDataIsAWarning) {
  TempDir tmp;
  const std::string path = tmp.Join("c.jpg");
  ASSERT_TRUE(cv::imwrite(path, Texture(128, 96)));
  std::string bytes = ReadBytes(path);
  // Extraneous bytes before the EOI marker: libjpeg warns, decodes the rest.
  bytes.insert(bytes.size() - 2, std::string("\x12\x34\x56", 3));
  WriteBytes(path, bytes);
  std::vector<std::string> warnings;
  const cv::Mat img = ReadImage(path, &warnings);
  EXPECT_EQ(img.cols, 128);
  ASSERT_FALSE(warnings.empty());
  EXPECT_NE(warnings[0].find("libjpeg: Corrupt JPEG data"), std::string::npos) << warnings[0];
}

TEST(ImageIo, TruncatedPngAndTiffAreErrors) {
  TempDir tmp;
  for (const char* ext : {"png", "tif"}) {
    const std::string full = tmp.Join(std::string("full.") + ext);
    ASSERT_TRUE(cv::imwrite(full, Texture(256, 192)));
    const std::string bytes = ReadBytes(full);
    const std::string half = tmp.Join(std::string("half.") + ext);
    WriteBytes(half, bytes.substr(0, bytes.size() / 2));
    const std::string err = ErrorOf(half);
    EXPECT_NE(err.find(half), std::string::npos) << ext << ": " << err;
    EXPECT_NE(err.find("cannot decode"), std::string::npos) << ext << ": " << err;
  }
}

TEST(ImageIo, StaleTemporariesOfDeadRunsAreRemoved) {
  TempDir tmp;
  // The pid of a process that has ended.
  std::string pid_text;
  testing::RunCommand("sh -c 'echo $$'", &pid_text);
  const long dead = std::stol(pid_text);
  const std::string out = tmp.Join("m.tif");
  const std::string stale = tmp.Join(".m.tif.tmp" + std::to_string(dead) + ".tif");
  const std::string stale_cog = tmp.Join(".m.tif.gtiff.tif.tmp" + std::to_string(dead) + ".tif");
  const std::string live = TemporaryPathFor(out);  // this process: still writing
  const std::string other = tmp.Join(".n.tif.tmp" + std::to_string(dead) + ".tif");
  for (const std::string& p : {stale, stale_cog, live, other}) WriteBytes(p, "x");
  EXPECT_EQ(live, tmp.Join(".m.tif.tmp" + std::to_string(::getpid()) + ".tif"));
  const std::vector<std::string> removed = RemoveStaleTemporaries(out);
  EXPECT_EQ(removed.size(), 2u);
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_FALSE(fs::exists(stale_cog));
  EXPECT_TRUE(fs::exists(live));
  EXPECT_TRUE(fs::exists(other));  // another output's
  // A folder: every stale temporary in it.
  EXPECT_EQ(RemoveStaleTemporaries(tmp.path()).size(), 1u);
  EXPECT_FALSE(fs::exists(other));
  EXPECT_TRUE(fs::exists(live));
}

TEST(ImageIo, CommitOntoAFolderNamesTheReason) {
  // The message used to end in "Success" (the error code of the cleanup).
  TempDir tmp;
  fs::create_directories(tmp.Join("out.tif/inner"));
  const std::string t = TemporaryPathFor(tmp.Join("out.tif"));
  WriteBytes(t, "x");
  try {
    CommitTemporary(t, tmp.Join("out.tif"));
    ADD_FAILURE() << "renamed onto a folder";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).find("Success"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("out.tif"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(t));
}

}  // namespace
}  // namespace evortho

namespace evortho {
namespace {

TEST(ImageIo, StretchForDisplayFillsTheEightBitScaleFromANarrowRange) {
  // A thermal-like ramp 20000..24000 (4001 values) over the valid pixels.
  cv::Mat img(1, 4001, CV_16UC1);
  for (int c = 0; c < img.cols; ++c) img.at<uint16_t>(0, c) = static_cast<uint16_t>(20000 + c);
  cv::Mat valid(img.size(), CV_8U, cv::Scalar(255));
  valid(cv::Rect(0, 0, 10, 1)).setTo(0);  // excluded from the percentiles, 0 out
  const cv::Mat out = StretchForDisplay(img, valid, 0.0, 100.0);
  ASSERT_EQ(out.type(), CV_8UC1);
  EXPECT_EQ(out.at<uchar>(0, 5), 0);
  EXPECT_EQ(out.at<uchar>(0, 10), 0);      // the valid minimum
  EXPECT_EQ(out.at<uchar>(0, 4000), 255);  // the maximum
  EXPECT_NEAR(out.at<uchar>(0, 2005), 128, 1);
  // 8-bit images are returned unchanged.
  const cv::Mat eight(3, 3, CV_8UC3, cv::Scalar(1, 2, 3));
  EXPECT_EQ(StretchForDisplay(eight).data, eight.data);
}

}  // namespace
}  // namespace evortho
