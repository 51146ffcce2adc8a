// Quality of `evortho prepare` outputs against the simulator's true intensity
// at the event camera (sim/simulator.h RenderTruthIntensity through the
// undistorted pinhole): per frames folder of PREP, each frame's gray image is
// fitted to the truth by an affine intensity map (least squares a*x + b over
// the pixels the RGB remap covers), then PSNR and SSIM (eval/metrics.h) are
// averaged over frames. Prints a Markdown table; optionally writes a montage
// (truth | rgb | events | fused_...) of one frame.
// Usage: eval_prepare [--prepare METHOD] SEQ PREP [label] [montage.png]
//   --prepare METHOD first runs Prepare() (default options, that method) and
//   prints its summary, so the library can be measured without the CLI.
//   eval_prepare --simulate PRESET LIGHT SEQ simulates a sequence first.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "eval/metrics.h"
#include "events/remap.h"
#include "io/csv.h"
#include "io/image_io.h"
#include "io/kalibr.h"
#include "pipeline/prepare.h"
#include "sim/simulator.h"

using namespace evortho;
namespace fs = std::filesystem;

namespace {

// a*x + b fitted to y over mask, returned as 8 bit.
cv::Mat AffineFit(const cv::Mat& x8, const cv::Mat& y8, const cv::Mat& mask) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int64_t n = 0;
  for (int r = 0; r < x8.rows; ++r) {
    const uint8_t* x = x8.ptr<uint8_t>(r);
    const uint8_t* y = y8.ptr<uint8_t>(r);
    const uint8_t* m = mask.ptr<uint8_t>(r);
    for (int c = 0; c < x8.cols; ++c) {
      if (!m[c]) continue;
      sx += x[c];
      sy += y[c];
      sxx += double(x[c]) * x[c];
      sxy += double(x[c]) * y[c];
      ++n;
    }
  }
  const double var = sxx - sx * sx / n;
  const double a = var > 1e-9 ? (sxy - sx * sy / n) / var : 0.0;
  const double b = (sy - a * sx) / n;
  cv::Mat out;
  x8.convertTo(out, CV_8U, a, b);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 5 && std::string(argv[1]) == "--simulate") {
    SimulatorOptions so;
    ApplySimulatorPreset(argv[2], &so);
    so.light = argv[3];
    std::printf("%s\n", Simulate(so, argv[4]).BriefReport().c_str());
    return 0;
  }
  std::string method;
  if (argc > 2 && std::string(argv[1]) == "--prepare") {
    method = argv[2];
    argv += 2;
    argc -= 2;
  }
  if (argc < 3) {
    std::fprintf(stderr, "usage: eval_prepare SEQ PREP [label] [montage.png]\n");
    return 2;
  }
  const std::string seq = argv[1], prep = argv[2];
  const std::string label = argc > 3 ? argv[3] : "";
  const std::string montage_path = argc > 4 ? argv[4] : "";
  try {
    if (!method.empty()) {
      PrepareOptions po;
      po.reconstruction.method = method;
      const PrepareSummary ps = Prepare(po, seq, prep);
      std::printf("prepare: %s\n", ps.BriefReport().c_str());
      for (const auto& [stage, sec] : ps.seconds) std::printf("  %s: %.2f s\n", stage.c_str(), sec);
    }
    const Camera cam0 = ReadKalibrCamchain(seq + "/calib.yaml")[0].camera;
    const Camera pinhole = PinholeOf(cam0);
    // Prefer the truth frames the simulator wrote with the sequence (always
    // consistent with it) over re-rendering with the current library.
    std::map<long long, std::string> truth_files;
    const std::string truth_dir = seq + "/truth/cam0";
    if (fs::exists(truth_dir + "/frames.csv")) {
      const CsvTable tf = CsvTable::Read(truth_dir + "/frames.csv");
      for (size_t r = 0; r < tf.NumRows(); ++r)
        truth_files[std::llround(tf.GetDouble(r, tf.Column("t")) * 1e4)] =
            tf.GetString(r, tf.Column("file"));
    }
    const cv::Mat undistort = UndistortMap(cam0, pinhole);
    const CsvTable frames = CsvTable::Read(prep + "/rgb/frames.csv");
    std::vector<std::string> folders = {"rgb", "events"};
    for (const auto& e : fs::directory_iterator(prep)) {
      const std::string n = e.path().filename().string();
      if (e.is_directory() && n.rfind("fused_", 0) == 0) folders.push_back(n);
    }
    std::sort(folders.begin() + 2, folders.end());
    std::vector<double> psnr(folders.size(), 0), ssim(folders.size(), 0);
    SsimOptions so;
    const size_t montage_row = frames.NumRows() / 2;
    std::vector<cv::Mat> tiles;
    int used = 0;
    // Frame 0 lacks event history at the start of the stream: skipped.
    for (size_t r = frames.NumRows() > 1 ? 1 : 0; r < frames.NumRows(); ++r) {
      const std::string name = frames.GetString(r, 0);
      const double t = frames.GetDouble(r, 1);
      cv::Mat truth;
      auto it = truth_files.find(std::llround(t * 1e4));
      if (it != truth_files.end()) {
        truth = ApplyRemap(GrayOf(ReadImage(truth_dir + "/" + it->second)), undistort);
      } else {
        truth = RenderTruthIntensity(seq, t, &pinhole);
      }
      cv::Mat mask = GrayOf(ReadImage(prep + "/rgb/" + name)) > 0;
      cv::erode(mask, mask, cv::Mat(), cv::Point(-1, -1), 2);
      if (r == montage_row) tiles.push_back(truth);
      for (size_t f = 0; f < folders.size(); ++f) {
        const cv::Mat gray = GrayOf(ReadImage(prep + "/" + folders[f] + "/" + name));
        const cv::Mat fit = AffineFit(gray, truth, mask);
        psnr[f] += PsnrFromMse(MeanSquaredError(fit, truth, mask));
        ssim[f] += MeanSsim(fit, truth, mask, so);
        if (r == montage_row) tiles.push_back(ReadImage(prep + "/" + folders[f] + "/" + name));
      }
      ++used;
    }
    std::printf("| light | image | PSNR (dB) | SSIM | frames |\n|---|---|---|---|---|\n");
    for (size_t f = 0; f < folders.size(); ++f) {
      std::printf("| %s | %s | %.2f | %.3f | %d |\n", label.c_str(), folders[f].c_str(),
                  psnr[f] / used, ssim[f] / used, used);
    }
    if (!montage_path.empty() && !tiles.empty()) {
      std::vector<cv::Mat> row;
      for (cv::Mat t : tiles) {
        if (t.channels() == 1) cv::cvtColor(t, t, cv::COLOR_GRAY2BGR);
        cv::putText(t, row.empty() ? std::string("truth") : folders[row.size() - 1],
                    cv::Point(3, 14), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 255, 255), 1);
        row.push_back(t);
      }
      // Two rows for readability.
      const size_t half = (row.size() + 1) / 2;
      while (row.size() < 2 * half) row.push_back(cv::Mat::zeros(row[0].size(), row[0].type()));
      cv::Mat top, bottom, all;
      cv::hconcat(std::vector<cv::Mat>(row.begin(), row.begin() + half), top);
      cv::hconcat(std::vector<cv::Mat>(row.begin() + half, row.end()), bottom);
      cv::vconcat(top, bottom, all);
      WriteImageAtomic(montage_path, all);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval_prepare: %s\n", e.what());
    return 1;
  }
  return 0;
}
