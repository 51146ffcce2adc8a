// SSIM of mosaics inside the areas where an RGB mosaic fails (issue 19,
// item 4): every mosaic is registered to the reference (geo, as `evortho
// compare` does) and its SSIM map against the reference computed over the
// pixels valid in both; the map is then averaged over
//   - the saturated mask: pixels of the registered RGB mosaic with any
//     channel >= LEVEL (default 250), and
//   - the failed mask: pixels where the RGB mosaic's own SSIM map is < 0.2,
//   - and both (saturated and failed),
// both restricted to pixels valid in every mosaic. Prints one Markdown row
// per mosaic: mask areas (share of the common valid area), mean SSIM inside.
// Usage: eval_masked [--level N] LABEL REFERENCE RGB.tif [OTHER.tif ...]
#include <cstdio>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "eval/evaluation.h"
#include "eval/metrics.h"

using namespace evortho;

int main(int argc, char** argv) {
  int level = 250;
  if (argc > 2 && std::string(argv[1]) == "--level") {
    level = std::stoi(argv[2]);
    argv += 2;
    argc -= 2;
  }
  if (argc < 4) {
    std::fprintf(stderr, "usage: eval_masked [--level N] LABEL REFERENCE RGB.tif [OTHER.tif ...]\n");
    return 2;
  }
  try {
    const std::string label = argv[1], ref = argv[2];
    EvalOptions eo;
    eo.keep_registered = true;
    std::vector<EvalSummary> s;
    for (int i = 3; i < argc; ++i) {
      s.push_back(EvaluateFiles(eo, argv[i], ref));
      if (!s.back().ok()) throw std::runtime_error(std::string(argv[i]) + ": " + s.back().reason);
    }
    cv::Mat common = s[0].registered_valid & s[0].reference_valid;
    for (const EvalSummary& e : s) common &= e.registered_valid;
    std::vector<cv::Mat> maps;
    for (const EvalSummary& e : s) {
      cv::Mat map;
      MeanSsim(GrayOf(e.registered), GrayOf(e.reference), e.registered_valid & e.reference_valid,
               eo.ssim, nullptr, &map);
      maps.push_back(map);
    }
    // Pixels whose SSIM window was counted in every map.
    cv::Mat counted = common.clone();
    for (const cv::Mat& m : maps) counted &= (m != 0);
    cv::Mat sat = s[0].registered.clone();
    std::vector<cv::Mat> ch;
    cv::split(sat, ch);
    cv::Mat sat_mask = cv::Mat::zeros(sat.size(), CV_8U);
    for (const cv::Mat& c : ch) sat_mask |= (c >= level);
    sat_mask &= counted;
    const cv::Mat failed = (maps[0] < 0.2f) & counted;
    const cv::Mat both = failed & sat_mask;
    const double n = cv::countNonZero(counted);
    std::printf("| sequence | mosaic | saturated area %% | SSIM in saturated | RGB SSIM<0.2 area %% | SSIM there | saturated and RGB SSIM<0.2 area %% | SSIM there | SSIM (all) |\n|---|---|---|---|---|---|---|---|---|\n");
    for (size_t i = 0; i < s.size(); ++i) {
      const double in_sat = cv::countNonZero(sat_mask) ? cv::mean(maps[i], sat_mask)[0] : NAN;
      const double in_failed = cv::countNonZero(failed) ? cv::mean(maps[i], failed)[0] : NAN;
      const double in_both = cv::countNonZero(both) ? cv::mean(maps[i], both)[0] : NAN;
      std::printf("| %s | %s | %.2f | %.3f | %.2f | %.3f | %.2f | %.3f | %.3f |\n", label.c_str(),
                  argv[3 + i], 100.0 * cv::countNonZero(sat_mask) / n, in_sat,
                  100.0 * cv::countNonZero(failed) / n, in_failed,
                  100.0 * cv::countNonZero(both) / n, in_both, cv::mean(maps[i], counted)[0]);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval_masked: %s\n", e.what());
    return 1;
  }
  return 0;
}
