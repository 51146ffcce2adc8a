#include "pipeline/frame_quality.h"

#include <cmath>
#include <filesystem>
#include <map>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "events/remap.h"
#include "io/csv.h"
#include "io/image_io.h"
#include "io/kalibr.h"

namespace evortho {
namespace fs = std::filesystem;

bool FrameQualityOptions::Check(std::string* error) const {
  if (erode_px < 0 || erode_px > 100) {
    *error = "frame quality: erode_px must be in [0, 100]";
    return false;
  }
  return ssim.Check(error);
}

std::string FrameQualitySummary::BriefReport() const {
  char buf[160];
  std::snprintf(buf, sizeof(buf),
                "%zu frames: PSNR %.2f dB, SSIM %.3f (means after a per-frame "
                "affine intensity fit)",
                frames.size(), mean_psnr_db, mean_ssim);
  return buf;
}

cv::Mat FitIntensityAffine(const cv::Mat& x8, const cv::Mat& y8, const cv::Mat& mask) {
  EVORTHO_CHECK(x8.type() == CV_8U && y8.type() == CV_8U && x8.size() == y8.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int64_t n = 0;
  for (int r = 0; r < x8.rows; ++r) {
    const uint8_t* x = x8.ptr<uint8_t>(r);
    const uint8_t* y = y8.ptr<uint8_t>(r);
    const uint8_t* m = mask.empty() ? nullptr : mask.ptr<uint8_t>(r);
    for (int c = 0; c < x8.cols; ++c) {
      if (m && !m[c]) continue;
      sx += x[c];
      sy += y[c];
      sxx += double(x[c]) * x[c];
      sxy += double(x[c]) * y[c];
      ++n;
    }
  }
  cv::Mat out;
  if (n == 0) return cv::Mat::zeros(x8.size(), CV_8U);
  const double var = sxx - sx * sx / n;
  const double a = var > 1e-9 ? (sxy - sx * sy / n) / var : 0.0;
  const double b = (sy - a * sx) / n;
  x8.convertTo(out, CV_8U, a, b);
  return out;
}

FrameQualitySummary EvaluateFrames(const FrameQualityOptions& options,
                                   const std::string& frames_dir, const std::string& seq_dir) {
  std::string error;
  if (!options.Check(&error)) throw Error(error);
  const Camera cam0 = ReadKalibrCamchain(seq_dir + "/calib.yaml")[0].camera;
  const cv::Mat undistort = UndistortMap(cam0, PinholeOf(cam0));
  const std::string truth_dir = seq_dir + "/truth/cam0";
  const CsvTable truth_table = CsvTable::Read(truth_dir + "/frames.csv");
  // Frame times are written with 6 decimals on both sides: key on 0.1 ms.
  std::map<long long, std::string> truth_files;
  for (size_t r = 0; r < truth_table.NumRows(); ++r) {
    truth_files[std::llround(truth_table.GetDouble(r, truth_table.Column("t")) * 1e4)] =
        truth_table.GetString(r, truth_table.Column("file"));
  }
  const fs::path rgb_dir = fs::path(frames_dir).parent_path() / "rgb";
  const bool have_rgb = fs::exists(rgb_dir / "frames.csv");
  const CsvTable frames = CsvTable::Read(frames_dir + "/frames.csv");
  FrameQualitySummary summary;
  const size_t first = options.skip_first && frames.NumRows() > 1 ? 1 : 0;
  for (size_t r = first; r < frames.NumRows(); ++r) {
    FrameScore score;
    score.file = frames.GetString(r, frames.Column("file"));
    score.t_s = frames.GetDouble(r, frames.Column("t"));
    const auto it = truth_files.find(std::llround(score.t_s * 1e4));
    if (it == truth_files.end()) {
      throw Error(Str() << "no truth frame at t = " << score.t_s << " s",
                  truth_dir + "/frames.csv");
    }
    cv::Mat valid;
    const cv::Mat truth =
        ApplyRemap(GrayOf(ReadImage(truth_dir + "/" + it->second)), undistort, &valid);
    cv::Mat mask = valid.clone();
    if (have_rgb) {
      const cv::Mat rgb_valid = GrayOf(ReadImage((rgb_dir / score.file).string())) > 0;
      cv::bitwise_and(mask, rgb_valid, mask);
    }
    if (options.erode_px > 0) cv::erode(mask, mask, cv::Mat(), cv::Point(-1, -1), options.erode_px);
    const cv::Mat gray = GrayOf(ReadImage(frames_dir + "/" + score.file));
    if (gray.size() != truth.size()) {
      throw Error(Str() << "frame is " << gray.cols << "x" << gray.rows << ", the truth "
                        << truth.cols << "x" << truth.rows,
                  frames_dir + "/" + score.file);
    }
    const cv::Mat fit = FitIntensityAffine(gray, truth, mask);
    score.psnr_db = PsnrFromMse(MeanSquaredError(fit, truth, mask));
    score.ssim = MeanSsim(fit, truth, mask, options.ssim);
    summary.mean_psnr_db += score.psnr_db;
    summary.mean_ssim += score.ssim;
    summary.frames.push_back(score);
  }
  if (!summary.frames.empty()) {
    summary.mean_psnr_db /= summary.frames.size();
    summary.mean_ssim /= summary.frames.size();
  }
  return summary;
}

}  // namespace evortho
