// Bayer demosaicing and detection on real aerial textures (tests/data/bayer,
// see its README for sources and licences): each crop is mosaicked with each
// of the four patterns here, then detected and demosaicked back.
#include "io/bayer.h"

#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

const BayerPattern kPatterns[] = {BayerPattern::kRGGB, BayerPattern::kBGGR, BayerPattern::kGRBG,
                                  BayerPattern::kGBRG};

// BGR channel index (0 B, 1 G, 2 R) at phase (row & 1, col & 1), from the
// ROS name: the 2x2 block read row by row.
int ChannelAt(BayerPattern p, int row, int col) {
  const char* name = BayerPatternName(p);
  const char c = name[2 * (row & 1) + (col & 1)];
  return c == 'B' ? 0 : c == 'G' ? 1 : 2;
}

// Samples a BGR image (8 or 16 bit) through the colour-filter array.
cv::Mat Mosaic(const cv::Mat& bgr, BayerPattern p) {
  cv::Mat m(bgr.size(), CV_MAKETYPE(bgr.depth(), 1));
  for (int i = 0; i < bgr.rows; ++i) {
    for (int j = 0; j < bgr.cols; ++j) {
      const int k = ChannelAt(p, i, j);
      if (bgr.depth() == CV_8U) {
        m.at<uint8_t>(i, j) = bgr.at<cv::Vec3b>(i, j)[k];
      } else {
        m.at<uint16_t>(i, j) = bgr.at<cv::Vec3w>(i, j)[k];
      }
    }
  }
  return m;
}

// PSNR (dB) on 8-bit values, `border` pixels cropped (demosaicing has no
// neighbours there).
double Psnr(const cv::Mat& a, const cv::Mat& b, int border = 4) {
  const cv::Rect r(border, border, a.cols - 2 * border, a.rows - 2 * border);
  cv::Mat d;
  cv::absdiff(a(r), b(r), d);
  d.convertTo(d, CV_64F);
  const cv::Scalar per = cv::mean(d.mul(d));  // per channel
  const double m = (per[0] + per[1] + per[2]) / 3;
  return 10 * std::log10(255.0 * 255.0 / std::max(m, 1e-12));
}

// Demosaic PSNR floors per crop (dB): measured minus ~1.5 dB (8 bit, edge-
// aware). The sharp, saturated 0.35 m field plots lose most (fine colour
// rows at Nyquist); the soft, low-chroma JPEG crops least.
const std::map<std::string, double> kPsnrFloorDb = {{"caliterra_soil", 39},
                                                    {"caliterra_site", 40},
                                                    {"colorado_street", 26},
                                                    {"pix4d_fields", 21.5}};

struct Crop {
  std::string name;
  cv::Mat bgr;
};

std::vector<Crop> LoadCrops() {
  std::vector<Crop> crops;
  for (const char* n : {"caliterra_soil", "caliterra_site", "colorado_street", "pix4d_fields"}) {
    const std::string path = testing::TestDataDir() + "/bayer/" + n + ".png";
    cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
    EXPECT_FALSE(img.empty()) << path;
    if (!img.empty()) crops.push_back({n, img});
  }
  return crops;
}

cv::Mat AddNoise(const cv::Mat& img, double sigma, uint32_t seed) {
  cv::Mat f;
  img.convertTo(f, CV_32F);
  cv::Mat n(img.size(), f.type());
  cv::theRNG().state = seed;
  cv::randn(n, 0, sigma);
  cv::Mat out;
  cv::Mat sum = f + n;
  sum.convertTo(out, img.type());  // saturates
  return out;
}

TEST(Bayer, OpenCvCodesFollowRosNames) {
  // A flat colour: every interpolation returns it exactly in the interior,
  // so this checks the name mapping, not the interpolation.
  const cv::Mat bgr(16, 16, CV_8UC3, cv::Scalar(20, 130, 240));
  for (BayerPattern p : kPatterns) {
    const cv::Mat m = Mosaic(bgr, p);
    for (bool ea : {false, true}) {
      cv::Mat back;
      cv::cvtColor(m, back, OpenCvBayerToBgrCode(p, ea));
      const cv::Vec3b c = back.at<cv::Vec3b>(8, 8);
      EXPECT_EQ(c, cv::Vec3b(20, 130, 240)) << BayerPatternName(p) << " ea " << ea;
    }
  }
  // The trap named in the guide: ROS bayer_rggb8 is OpenCV BayerBG.
  cv::Mat back;
  cv::cvtColor(Mosaic(bgr, BayerPattern::kRGGB), back, cv::COLOR_BayerBG2BGR);
  EXPECT_EQ(back.at<cv::Vec3b>(8, 8), cv::Vec3b(20, 130, 240));
  cv::cvtColor(Mosaic(bgr, BayerPattern::kRGGB), back, cv::COLOR_BayerRG2BGR);
  EXPECT_EQ(back.at<cv::Vec3b>(8, 8), cv::Vec3b(240, 130, 20));  // R and B swapped
  EXPECT_EQ(OpenCvBayerToBgrCode(BayerPattern::kNone, true), -1);
}

TEST(Bayer, DetectsEachPatternAndDemosaicsRealTextures) {
  const auto crops = LoadCrops();
  ASSERT_EQ(crops.size(), 4u);
  for (const Crop& c : crops) {
    for (BayerPattern p : kPatterns) {
      const cv::Mat m = Mosaic(c.bgr, p);
      const BayerDetection d = DetectBayer(m);
      std::printf("%-16s %s: cos %+.3f rb %.3f g %.3f lnRB %+.3f detail %+.4f -> %s\n",
                  c.name.c_str(), BayerPatternName(p), d.scores.carrier_cosine,
                  d.scores.rb_chroma_rel, d.scores.g_chroma_rel, d.scores.red_blue_log_ratio,
                  d.scores.red_blue_detail_diff, BayerPatternName(d.pattern));
      EXPECT_TRUE(d.is_mosaic) << c.name << " " << d.reason;
      EXPECT_EQ(d.pattern, p) << c.name << " " << d.reason;
      const cv::Mat back = Demosaic(m, p);
      ASSERT_EQ(back.type(), CV_8UC3);
      const double psnr = Psnr(back, c.bgr);
      // R and B swapped: the natural-colour check the detector must pass.
      const BayerPattern swapped = p == BayerPattern::kRGGB   ? BayerPattern::kBGGR
                                   : p == BayerPattern::kBGGR ? BayerPattern::kRGGB
                                   : p == BayerPattern::kGRBG ? BayerPattern::kGBRG
                                                              : BayerPattern::kGRBG;
      const double psnr_swapped = Psnr(Demosaic(m, swapped), c.bgr);
      std::printf("%-16s %s: demosaic PSNR %.1f dB (R/B swapped %.1f)\n", c.name.c_str(),
                  BayerPatternName(p), psnr, psnr_swapped);
      EXPECT_GT(psnr, kPsnrFloorDb.at(c.name)) << c.name << " " << BayerPatternName(p);
      EXPECT_GT(psnr, psnr_swapped + 2) << c.name;  // measured 2.6-16 dB apart
    }
  }
}

TEST(Bayer, GrayImagesAndNoiseAreNotMosaics) {
  const auto crops = LoadCrops();
  for (const Crop& c : crops) {
    cv::Mat gray;
    cv::cvtColor(c.bgr, gray, cv::COLOR_BGR2GRAY);
    const BayerDetection d = DetectBayer(gray);
    std::printf("%-16s gray: cos %+.3f rb %.3f\n", c.name.c_str(), d.scores.carrier_cosine,
                d.scores.rb_chroma_rel);
    EXPECT_FALSE(d.is_mosaic) << c.name << " " << d.reason;
    EXPECT_EQ(d.pattern, BayerPattern::kNone);
    EXPECT_FALSE(DetectBayer(AddNoise(gray, 5, 3)).is_mosaic) << c.name;
    // Demosaicking "none" keeps the gray frame.
    const cv::Mat g3 = Demosaic(gray, BayerPattern::kNone);
    EXPECT_EQ(g3.type(), CV_8UC3);
    EXPECT_EQ(g3.at<cv::Vec3b>(10, 10)[2], gray.at<uint8_t>(10, 10));
  }
  // Gray noise, white and smooth, in 8 and 16 bit.
  for (uint32_t seed = 1; seed <= 5; ++seed) {
    cv::Mat noise(256, 256, CV_8UC1);
    cv::theRNG().state = seed;
    cv::randn(noise, 128, 40);
    const BayerDetection d = DetectBayer(noise);
    std::printf("noise %u: cos %+.3f rb %.3f\n", seed, d.scores.carrier_cosine,
                d.scores.rb_chroma_rel);
    EXPECT_FALSE(d.is_mosaic) << d.reason;
    cv::Mat smooth;
    cv::GaussianBlur(noise, smooth, cv::Size(0, 0), 1.0);
    EXPECT_FALSE(DetectBayer(smooth).is_mosaic);
    cv::Mat n16;
    noise.convertTo(n16, CV_16U, 257);
    EXPECT_FALSE(DetectBayer(n16).is_mosaic);
  }
  // Flat and colour frames; a tiny one.
  EXPECT_FALSE(DetectBayer(cv::Mat(64, 64, CV_8UC1, cv::Scalar(90))).is_mosaic);
  const BayerDetection colour = DetectBayer(crops[0].bgr);
  EXPECT_FALSE(colour.is_mosaic);
  EXPECT_NE(colour.reason.find("already colour"), std::string::npos);
  EXPECT_FALSE(DetectBayer(cv::Mat(8, 8, CV_8UC1, cv::Scalar(1))).is_mosaic);
  EXPECT_THROW(DetectBayer(cv::Mat(64, 64, CV_64FC1, cv::Scalar(1))), Error);
}

TEST(Bayer, SixteenBit) {
  for (const Crop& c : LoadCrops()) {
    // 12-bit data in 16-bit words, as machine-vision cameras write it.
    cv::Mat bgr16;
    c.bgr.convertTo(bgr16, CV_16UC3, 16);
    for (BayerPattern p : kPatterns) {
      const cv::Mat m = Mosaic(bgr16, p);
      ASSERT_EQ(m.type(), CV_16UC1);
      const BayerDetection d = DetectBayer(m);
      EXPECT_EQ(d.pattern, p) << c.name << " " << d.reason;
      const cv::Mat back = Demosaic(m, p);
      ASSERT_EQ(back.type(), CV_16UC3);
      cv::Mat back8;
      back.convertTo(back8, CV_8UC3, 1.0 / 16);
      EXPECT_GT(Psnr(back8, c.bgr), kPsnrFloorDb.at(c.name))
          << c.name << " " << BayerPatternName(p);
    }
  }
  EXPECT_THROW(Demosaic(cv::Mat(8, 8, CV_32FC1), BayerPattern::kRGGB), Error);
  EXPECT_THROW(Demosaic(cv::Mat(8, 8, CV_8UC3), BayerPattern::kRGGB), Error);
}

// Detection rate over all crops x patterns, clean and with sensor-like
// noise added to the mosaic (sigma in 8-bit levels), and false positives on
// the gray crops with the same noise.
TEST(Bayer, DetectionRateWithNoise) {
  const auto crops = LoadCrops();
  for (double sigma : {0.0, 2.0, 5.0, 10.0, 20.0}) {
    int right = 0, mosaic_found = 0, total = 0, false_pos = 0, gray_total = 0;
    for (const Crop& c : crops) {
      for (BayerPattern p : kPatterns) {
        for (uint32_t seed = 1; seed <= 3; ++seed) {
          const cv::Mat m = sigma > 0 ? AddNoise(Mosaic(c.bgr, p), sigma, seed) : Mosaic(c.bgr, p);
          const BayerDetection d = DetectBayer(m);
          ++total;
          mosaic_found += d.is_mosaic;
          right += d.pattern == p;
          if (d.pattern != p)
            std::printf("  miss: %s %s seed %u: %s\n", c.name.c_str(), BayerPatternName(p), seed,
                        d.reason.c_str());
          if (sigma == 0) break;  // deterministic
        }
      }
      cv::Mat gray;
      cv::cvtColor(c.bgr, gray, cv::COLOR_BGR2GRAY);
      for (uint32_t seed = 1; seed <= 3; ++seed) {
        false_pos += DetectBayer(sigma > 0 ? AddNoise(gray, sigma, seed) : gray).is_mosaic;
        ++gray_total;
      }
    }
    std::printf(
        "noise sigma %4.1f: pattern right %d/%d, mosaic found %d/%d, gray called "
        "mosaic %d/%d\n",
        sigma, right, total, mosaic_found, total, false_pos, gray_total);
    RecordProperty("rate_sigma_" + std::to_string(int(sigma)),
                   std::to_string(double(right) / total));
    EXPECT_EQ(false_pos, 0) << sigma;
    // Every mosaic is found at any noise; the pattern is right every time
    // up to sigma 2 and >= 85 % beyond (measured: see the printout).
    EXPECT_EQ(mosaic_found, total) << sigma;
    if (sigma <= 2) {
      EXPECT_EQ(right, total) << sigma;
    } else {
      EXPECT_GE(right, 0.85 * total) << sigma;
    }
  }
}

TEST(Bayer, ParseOption) {
  bool detect = false;
  EXPECT_EQ(ParseBayerOption("auto", &detect), BayerPattern::kNone);
  EXPECT_TRUE(detect);
  EXPECT_THROW(ParseBayerOption("auto"), Error);  // no silent "none"
  EXPECT_EQ(ParseBayerOption("none", &detect), BayerPattern::kNone);
  EXPECT_FALSE(detect);
  EXPECT_EQ(ParseBayerOption("RG", &detect), BayerPattern::kRGGB);
  EXPECT_FALSE(detect);
  EXPECT_EQ(ParseBayerOption("bg"), BayerPattern::kBGGR);
  EXPECT_EQ(ParseBayerOption("GR"), BayerPattern::kGRBG);
  EXPECT_EQ(ParseBayerOption("GB"), BayerPattern::kGBRG);
  EXPECT_EQ(ParseBayerOption("bayer_rggb8"), BayerPattern::kRGGB);
  EXPECT_EQ(ParseBayerOption("bayer_gbrg16"), BayerPattern::kGBRG);
  EXPECT_EQ(ParseBayerOption("GRBG"), BayerPattern::kGRBG);
  EXPECT_THROW(ParseBayerOption("RB"), Error);
  EXPECT_THROW(ParseBayerOption(""), Error);
  BayerDetectionOptions o;
  std::string err;
  EXPECT_TRUE(o.Check(&err));
  o.min_carrier_cosine = 0;
  EXPECT_FALSE(o.Check(&err));
}

}  // namespace
}  // namespace evortho
