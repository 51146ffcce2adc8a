// Seam step and moving-car ghost area of a mosaic (docs/ortho.md, issue 21):
//   mosaic_seams_ghosts MOSAIC.tif LABELS.tif TRUTH.tif [STATIC.tif [GHOSTS.png]]
// TRUTH.tif: the true orthophoto on the mosaic's grid (gdalwarp -te/-tr of
// the mosaic); LABELS.tif: `build --extras` <mosaic>.labels.tif; STATIC.tif:
// the mosaic of the same flight without the cars, by the same build.
// Seam step = mean over 4-neighbours p, q of different source frames of
// |(M - T)(p) - (M - T)(q)| (levels, mean over the colour channels; the
// texture's own change cancels). Ghost area = pixels whose colour differs
// from STATIC by > 40 levels in some channel, opened by a 3x3 square (edge
// noise of single pixels is not a car), in pixels and m^2.
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "io/geotiff.h"

int main(int argc, char** argv) {
  using namespace evortho;
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s MOSAIC.tif LABELS.tif TRUTH.tif [STATIC.tif]\n", argv[0]);
    return 2;
  }
  try {
    GeoRaster mr = GeoRaster::Open(argv[1]);
    const cv::Mat m = mr.ReadAll();
    const cv::Mat l = GeoRaster::Open(argv[2]).ReadAll();
    const cv::Mat t = GeoRaster::Open(argv[3]).ReadAll();
    if (m.depth() != CV_8U || m.channels() != 4) throw Error("expected an 8-bit RGBA mosaic", argv[1]);
    if (l.size() != m.size() || t.size() != m.size())
      throw Error("labels and truth must be on the mosaic's grid", argv[3]);
    const int tc = t.channels();
    auto diff = [&](int y, int x, int c) {
      const int tv = t.ptr<uchar>(y)[x * tc + std::min(c, tc - 1)];
      return static_cast<double>(m.ptr<uchar>(y)[x * 4 + c]) - tv;
    };
    auto valid = [&](int y, int x) {
      if (m.ptr<uchar>(y)[x * 4 + 3] == 0 || l.at<uint16_t>(y, x) == 0) return false;
      bool any = false;  // truth has data (not black outside its extent)
      for (int c = 0; c < tc; ++c) any |= t.ptr<uchar>(y)[x * tc + c] != 0;
      return any;
    };
    double sum = 0;
    int64_t pairs = 0;
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) {
        if (!valid(y, x)) continue;
        for (int k = 0; k < 2; ++k) {
          const int qx = x + (k == 0), qy = y + (k == 1);
          if (qx >= m.cols || qy >= m.rows || !valid(qy, qx)) continue;
          if (l.at<uint16_t>(qy, qx) == l.at<uint16_t>(y, x)) continue;
          double s = 0;
          for (int c = 0; c < 3; ++c) s += std::abs(diff(y, x, c) - diff(qy, qx, c));
          sum += s / 3;
          ++pairs;
        }
      }
    const double res = std::abs(mr.info().geotransform[1]);
    std::printf("seam step %.3f levels over %lld seam pairs\n", pairs ? sum / pairs : 0.0,
                static_cast<long long>(pairs));
    if (argc > 4) {
      const cv::Mat s = GeoRaster::Open(argv[4]).ReadAll();
      if (s.size() != m.size() || s.type() != m.type())
        throw Error("static mosaic must have the mosaic's grid and type", argv[4]);
      cv::Mat ghost = cv::Mat::zeros(m.size(), CV_8U);
      int64_t differ = 0;
      for (int y = 0; y < m.rows; ++y)
        for (int x = 0; x < m.cols; ++x) {
          const uchar* a = m.ptr<uchar>(y) + 4 * x;
          const uchar* b = s.ptr<uchar>(y) + 4 * x;
          differ += a[0] != b[0] || a[1] != b[1] || a[2] != b[2] || a[3] != b[3];
          if (!a[3] || !b[3]) continue;
          for (int c = 0; c < 3; ++c)
            if (std::abs(a[c] - b[c]) > 40) ghost.at<uchar>(y, x) = 255;
        }
      cv::morphologyEx(ghost, ghost, cv::MORPH_OPEN, cv::Mat::ones(3, 3, CV_8U));
      const int64_t n = cv::countNonZero(ghost);
      cv::Mat cc;
      const int blobs = n ? cv::connectedComponents(ghost, cc) - 1 : 0;
      std::printf("ghost area %lld px = %.2f m2 in %d blobs (pixels differing at all: %lld)\n",
                  static_cast<long long>(n), n * res * res, blobs, static_cast<long long>(differ));
      if (argc > 5) cv::imwrite(argv[5], ghost);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
