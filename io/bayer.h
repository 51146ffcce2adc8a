// Raw Bayer frames: the reference rig stores its RGB camera's frames as
// single-channel PNGs of the colour-filter mosaic, with no pattern named
// (issue 14 item 5). Demosaic with OpenCV, and detect both whether a
// single-channel frame is a mosaic at all and which of the four layouts it
// has.
//
// Naming: a pattern is named as in ROS `sensor_msgs/Image` encodings
// (`bayer_rggb8`): the 2x2 top-left block read row by row. OpenCV names its
// COLOR_Bayer*2BGR codes differently (by the second row's middle pair):
// ROS RGGB is OpenCV BayerBG, BGGR is BayerRG, GRBG is BayerGB, GBRG is
// BayerGR (checked by tests/io/bayer_test.cc, which mosaics known colours).
//
// Detection follows the frequency view of a colour-filter array (Alleysson,
// Suesstrunk, Herault, "Linear demosaicing inspired by the human visual
// system", IEEE TIP 2005; Dubois, "Frequency-domain methods for demosaicking
// of Bayer-sampled color images", IEEE SPL 2005): a mosaic is luminance
// plus chrominance modulated onto the Nyquist carriers,
//   m(i, j) = L + C1 (-1)^(i+j) + C2r (-1)^i + C2c (-1)^j,
// where for G on the anti-diagonal (RGGB/BGGR) C2r = C2c = +-(R - B)/4 and
// for G on the main diagonal (GRBG/GBRG) C2r = -C2c. Multiplying by each
// carrier and low-passing with a binomial filter (which also cancels the
// leakage of locally linear luminance) recovers c1, c2r, c2c. In a mosaic
// c2r and c2c are the same signal up to sign (that is the two green phases
// being equal); in a gray image or in noise they are unrelated residues of
// texture or noise at two different frequencies.
#pragma once

#include <string>

#include <opencv2/core.hpp>

namespace evortho {

enum class BayerPattern { kNone, kRGGB, kBGGR, kGRBG, kGBRG };

// "RGGB", "BGGR", "GRBG", "GBRG" or "none".
const char* BayerPatternName(BayerPattern pattern);

// The OpenCV cv::COLOR_Bayer*2BGR code for the pattern (edge-aware variant
// when `edge_aware`); -1 for kNone.
int OpenCvBayerToBgrCode(BayerPattern pattern, bool edge_aware);

// Demosaics a CV_8UC1 or CV_16UC1 mosaic into BGR of the same depth with
// OpenCV's edge-aware interpolation (cvtColor COLOR_Bayer*2BGR_EA). kNone
// returns the frame as gray BGR. Throws evortho::Error on other types.
cv::Mat Demosaic(const cv::Mat& mosaic, BayerPattern pattern);

// The scores DetectBayer decides on (see the header comment).
struct BayerScores {
  // Uncentred cosine of the demodulated (pi, 0) and (0, pi) carriers:
  // near +1 for RGGB/BGGR, -1 for GRBG/GBRG, near 0 without a mosaic.
  double carrier_cosine = 0;
  // RMS of those carriers (R - B chroma) and of the (pi, pi) carrier (G vs
  // R + B chroma), both relative to the standard deviation of the low-passed
  // luminance.
  double rb_chroma_rel = 0;
  double g_chroma_rel = 0;
  // Red-vs-blue cues of the chosen pattern (>= 0 when they agree with it):
  // ln(mean R / mean B), and corr(detail of R, detail of green at the R
  // sites) - the same for B.
  double red_blue_log_ratio = 0;
  double red_blue_detail_diff = 0;
};

struct BayerDetection {
  bool is_mosaic = false;
  BayerPattern pattern = BayerPattern::kNone;
  BayerScores scores;
  std::string reason;  // one line for the log and the report
};

struct BayerDetectionOptions {
  // |carrier_cosine| at or above this is a mosaic (the two green phases
  // agree); gray images and noise measure < 0.3, mosaics of real aerial
  // textures > 0.9 (tests/io/bayer_test.cc).
  double min_carrier_cosine = 0.6;
  // ...and the R - B chroma must stand out of the luminance by this much
  // (relative RMS), so that a flat, nearly gray frame is not called a mosaic
  // on a few grey levels of difference.
  double min_rb_chroma_rel = 0.01;
  // Red vs blue is decided by the detail correlation when the two differ by
  // at least this much, else by brightness. Measured on the test crops:
  // 0.05-0.21 on sharp, saturated scenes (right every time), <= 0.011 on
  // soft, low-chroma JPEG crops where its sign is noise.
  double min_detail_correlation_diff = 0.025;
  bool Check(std::string* error) const;
};

// Decides whether a single-channel frame (CV_8UC1, CV_16UC1 or CV_32FC1, at
// least 16x16) is a Bayer mosaic and which pattern it has:
//  1. mosaic: |carrier_cosine| >= min_carrier_cosine and
//     rb_chroma_rel >= min_rb_chroma_rel;
//  2. green diagonal: the sign of carrier_cosine (the phase pair that agrees
//     best is green);
//  3. red vs blue: of the two non-green phases, red is the one whose detail
//     (high-pass) correlates better with the green interpolated at its own
//     sites, when that difference is >= min_detail_correlation_diff: blue
//     is the noisiest, haziest and least in focus of the three channels, and
//     a correlation does not care about channel gains or black level, so
//     this also holds on raw frames without white balance. When the detail
//     cue is unclear, the brighter phase is red: nadir outdoor scenes
//     (vegetation, soil, roofs; no sky in view) reflect more red than blue
//     once white-balanced. Both are priors fitted on few scenes (4 crops
//     here): a frame of a blue scene can flip them; the reason line says
//     which cue decided and with what margin, and --bayer overrides.
// A multi-channel frame is reported as no mosaic (already colour).
BayerDetection DetectBayer(const cv::Mat& single_channel,
                           const BayerDetectionOptions& options = BayerDetectionOptions());

// The --bayer option: "auto" (detect), "none", or a pattern named by the
// letters of its first row as in ROS: "RG" = RGGB, "BG" = BGGR, "GR" = GRBG,
// "GB" = GBRG. Also accepts the four-letter names and ROS encodings
// ("rggb", "bayer_rggb8", "bayer_gbrg16"); case-insensitive. "auto" returns
// kNone and sets *detect (the caller runs DetectBayer); without `detect`,
// "auto" is an error rather than a silent "none". *detect is false for every
// other value. Throws evortho::Error naming the valid values otherwise.
BayerPattern ParseBayerOption(const std::string& value, bool* detect = nullptr);

}  // namespace evortho
