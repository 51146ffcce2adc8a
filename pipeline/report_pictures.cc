// WriteBuildReport step: the overlap map and the camera positions over a
// preview of the mosaic (pipeline/report_internal.h).
#include <algorithm>
#include <cmath>

#include <gdal_priv.h>
#include <opencv2/imgproc.hpp>

#include "core/statistics.h"
#include "io/geotiff.h"
#include "io/image_io.h"
#include "pipeline/report_internal.h"

namespace evortho::report_internal {
namespace {

// Mosaic grid: pixel (col,row) -> UTM.
struct Grid {
  double x0, y0, dx, dy;  // top-left corner, pixel size (dy < 0)
  int width, height;
};

// Number of frames that see each cell of a coarse grid over the mosaic.
cv::Mat OverlapCounts(const Scene& scene, const Grid& g, int cols, int rows) {
  cv::Mat counts(rows, cols, CV_16U, cv::Scalar(0));
  const double ground = scene.ground_up_m.value_or(0.0);
  const double sx = double(g.width) / cols, sy = double(g.height) / rows;
#pragma omp parallel for schedule(dynamic)
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const double e = g.x0 + (c + 0.5) * sx * g.dx;
      const double n = g.y0 + (r + 0.5) * sy * g.dy;
      Eigen::Vector3d enu = scene.site.EnuFromUtm(Eigen::Vector3d(e, n, 0));
      enu.z() = ground;
      int k = 0;
      for (const auto& im : scene.images) {
        if (!im.HasPose()) continue;
        const Camera& cam = scene.cameras.at(im.camera_id);
        const Eigen::Vector3d p = im.cam_from_world * enu;
        if (p.z() <= 0) continue;
        const Eigen::Vector2d px = cam.ImgFromCam(p);
        if (px.x() >= 0 && px.y() >= 0 && px.x() <= cam.width - 1 && px.y() <= cam.height - 1) ++k;
      }
      counts.at<uint16_t>(r, c) = static_cast<uint16_t>(std::min(k, 65535));
    }
  }
  return counts;
}

cv::Mat ReadPreview(const std::string& path, int cols, int rows, cv::Mat* alpha) {
  EnsureGdalRegistered();
  GDALDatasetUniquePtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER));
  if (!ds) return {};
  const int bands = ds->GetRasterCount();
  if (bands < 1) return {};
  // UInt16 mosaics are read as such and stretched for viewing (a Byte read
  // would clamp them to 255).
  const bool u16 = ds->GetRasterBand(1)->GetRasterDataType() == GDT_UInt16;
  std::vector<cv::Mat> ch;
  for (int b = 1; b <= bands; ++b) {
    cv::Mat m(rows, cols, u16 ? CV_16U : CV_8U);
    GDALRasterIOExtraArg extra;
    INIT_RASTERIO_EXTRA_ARG(extra);
    extra.eResampleAlg = GRIORA_Average;
    if (ds->GetRasterBand(b)->RasterIO(GF_Read, 0, 0, ds->GetRasterXSize(), ds->GetRasterYSize(),
                                       m.data, cols, rows, u16 ? GDT_UInt16 : GDT_Byte, 0, 0,
                                       &extra) != CE_None)
      return {};
    ch.push_back(m);
  }
  if (u16 && (bands == 2 || bands >= 4)) {
    cv::Mat a = ch[bands == 2 ? 1 : 3] > 0;
    std::vector<cv::Mat> colour(ch.begin(), ch.begin() + (bands == 2 ? 1 : 3));
    cv::Mat merged;
    cv::merge(colour, merged);
    cv::split(StretchForDisplay(merged, a), colour);
    for (size_t k = 0; k < colour.size(); ++k) ch[k] = colour[k];
    ch[bands == 2 ? 1 : 3] = a;
  } else if (u16) {
    for (auto& m : ch) m = StretchForDisplay(m);
  }
  cv::Mat bgr;
  if (bands >= 4) {
    *alpha = ch[3];
    cv::merge(std::vector<cv::Mat>{ch[2], ch[1], ch[0]}, bgr);
  } else if (bands == 2) {
    *alpha = ch[1];
    cv::cvtColor(ch[0], bgr, cv::COLOR_GRAY2BGR);
  } else {
    *alpha = cv::Mat(rows, cols, CV_8U, cv::Scalar(255));
    cv::merge(std::vector<cv::Mat>(3, ch[0]), bgr);
  }
  return bgr;
}

}  // namespace

double WriteReportPictures(const BuildSummary& s, const Scene& scene,
                           const std::string& mosaic_path, const ReportFigures& f) {
  const std::string& overlap_png = f.overlap_png;
  const std::string& cameras_png = f.cameras_png;
  const OrthoSummary& o = s.ortho;
  Grid g{o.geotransform[0], o.geotransform[3], o.geotransform[1],
         o.geotransform[5], o.width,           o.height};
  const double scale = 512.0 / std::max(1, std::max(o.width, o.height));
  const int cols = std::max(1, static_cast<int>(std::round(o.width * std::min(1.0, scale))));
  const int rows = std::max(1, static_cast<int>(std::round(o.height * std::min(1.0, scale))));
  double median_overlap = std::nan("");
  if (o.width > 0 && o.height > 0) {
    const int oc = std::max(1, cols / 4), orows = std::max(1, rows / 4);
    cv::Mat counts = OverlapCounts(scene, g, oc, orows);
    std::vector<double> seen;
    for (int r = 0; r < counts.rows; ++r)
      for (int c = 0; c < counts.cols; ++c)
        if (counts.at<uint16_t>(r, c) > 0) seen.push_back(counts.at<uint16_t>(r, c));
    median_overlap = Median(seen);
    cv::Mat vis8;
    counts.convertTo(vis8, CV_8U, 255.0 / 10.0);  // 10+ frames = top of the ramp
    cv::Mat colour;
    cv::applyColorMap(vis8, colour, cv::COLORMAP_VIRIDIS);
    colour.setTo(cv::Scalar(255, 255, 255), counts == 0);
    cv::resize(colour, colour, cv::Size(cols, rows), 0, 0, cv::INTER_NEAREST);
    for (int k = 1; k <= 10; ++k) {  // legend
      cv::Mat swatch(1, 1, CV_8U, cv::Scalar(std::min(255, k * 255 / 10)));
      cv::Mat sc;
      cv::applyColorMap(swatch, sc, cv::COLORMAP_VIRIDIS);
      const cv::Vec3b v = sc.at<cv::Vec3b>(0, 0);
      cv::rectangle(colour, cv::Rect(4 + (k - 1) * 14, 4, 14, 10), cv::Scalar(v[0], v[1], v[2]),
                    cv::FILLED);
    }
    cv::putText(colour, "1..10+ frames", cv::Point(4, 28), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0), 1);
    WriteImageAtomic(overlap_png, colour);

    cv::Mat alpha;
    cv::Mat preview =
        ReadPreview(o.output_path.empty() ? mosaic_path : o.output_path, cols, rows, &alpha);
    if (!preview.empty()) {
      preview.setTo(cv::Scalar(255, 255, 255), alpha == 0);
      for (const auto& im : scene.images) {
        if (!im.HasPose()) continue;
        const Eigen::Vector3d utm = scene.site.UtmFromEnu(CenterInWorld(im.cam_from_world));
        const cv::Point p(static_cast<int>((utm.x() - g.x0) / g.dx * cols / g.width),
                          static_cast<int>((utm.y() - g.y0) / g.dy * rows / g.height));
        if (im.prior.valid) {
          const Eigen::Vector3d gu = scene.site.UtmFromEnu(im.prior.position_in_world);
          const cv::Point q(static_cast<int>((gu.x() - g.x0) / g.dx * cols / g.width),
                            static_cast<int>((gu.y() - g.y0) / g.dy * rows / g.height));
          cv::line(preview, p, q, cv::Scalar(0, 0, 255), 1, cv::LINE_AA);
        }
        const cv::Scalar colour = im.pose_source == PoseSource::kSfm     ? cv::Scalar(0, 200, 0)
                                  : im.pose_source == PoseSource::kGiven ? cv::Scalar(255, 128, 0)
                                                                         : cv::Scalar(0, 140, 255);
        cv::circle(preview, p, 3, colour, cv::FILLED, cv::LINE_AA);
      }
      WriteImageAtomic(cameras_png, preview);
    }
  }
  return median_overlap;
}

}  // namespace evortho::report_internal
