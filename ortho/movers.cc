// Moving objects in the overlaps (ortho/movers.h).
#include "ortho/movers.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace evortho {

bool MoverOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "movers: " + m;
    return false;
  };
  if (!(threshold_levels > 0) || !std::isfinite(threshold_levels))
    return fail("threshold_levels must be > 0");
  if (!(agree_levels > 0) || !(agree_levels <= threshold_levels))
    return fail("agree_levels must be in (0, threshold_levels]");
  if (!(min_width_m >= 0) || !std::isfinite(min_width_m)) return fail("min_width_m must be >= 0");
  if (!(margin_m >= 0) || !std::isfinite(margin_m)) return fail("margin_m must be >= 0");
  return true;
}

namespace {

inline float Dist2(const float* a, const float* b, int ch) {
  float s = 0;
  for (int i = 0; i < ch; ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return s;
}

// Per-pixel state of the frames that see it (and whether they feed its blend).
struct PixelViews {
  int n = 0;
  int idx[64];
  bool feeds[64];
  const float* px[64];
};

cv::Mat Ellipse(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
}

// Median reference of the views (n >= 3) into ref.
void MedianOf(const PixelViews& v, int ch, float* ref) {
  float tmp[64];
  for (int c = 0; c < ch; ++c) {
    for (int k = 0; k < v.n; ++k) tmp[k] = v.px[k][c];
    std::nth_element(tmp, tmp + v.n / 2, tmp + v.n);
    ref[c] = tmp[v.n / 2];
  }
}

}  // namespace

cv::Mat ResolveMovers(const MoverOptions& o, const std::vector<cv::Mat>& images,
                      const std::vector<cv::Mat>& seen, double levels_per_value, double res_m,
                      int blend_radius_px, cv::Mat* label_io) {
  cv::Mat& label = *label_io;
  cv::Mat mask = cv::Mat::zeros(label.size(), CV_8U);
  const int n_img = static_cast<int>(images.size());
  if (!o.enabled || n_img < 2) return mask;
  const int ch = images[0].channels();
  const float t = static_cast<float>(o.threshold_levels / levels_per_value);
  const float t2 = t * t;
  const float a2 = static_cast<float>(std::pow(o.agree_levels / levels_per_value, 2));
  // Where each frame feeds the blend: its labels dilated by the blend radius.
  std::vector<cv::Mat> feeds(n_img);
  const cv::Mat disk = Ellipse(std::max(1, blend_radius_px));
  for (int k = 0; k < n_img; ++k) {
    cv::dilate(label == k, feeds[k], disk);
    feeds[k] &= seen[k];
  }
  auto gather = [&](int r, int c, PixelViews* v) {
    v->n = 0;
    for (int k = 0; k < n_img && v->n < 64; ++k) {
      if (!seen[k].at<uchar>(r, c)) continue;
      v->idx[v->n] = k;
      v->feeds[v->n] = feeds[k].at<uchar>(r, c) != 0;
      v->px[v->n] = images[k].ptr<float>(r) + c * ch;
      ++v->n;
    }
  };
  // 1. Disagreement.
  cv::Mat disagree = cv::Mat::zeros(label.size(), CV_8U);
  PixelViews v;
  float ref[4];
  for (int r = 0; r < label.rows; ++r) {
    for (int c = 0; c < label.cols; ++c) {
      gather(r, c, &v);
      if (v.n < 2) continue;
      // Cheap bound first: the per-channel range over the views.
      float range2 = 0;
      for (int cc = 0; cc < ch; ++cc) {
        float lo = v.px[0][cc], hi = lo;
        for (int k = 1; k < v.n; ++k) lo = std::min(lo, v.px[k][cc]), hi = std::max(hi, v.px[k][cc]);
        range2 += (hi - lo) * (hi - lo);
      }
      if (range2 <= t2) continue;
      bool bad = false;
      if (v.n == 2) {
        bad = true;  // range2 is their distance
      } else {
        // Only the frames feeding the pixel matter; all that see it vote.
        MedianOf(v, ch, ref);
        for (int k = 0; k < v.n && !bad; ++k) bad = v.feeds[k] && Dist2(v.px[k], ref, ch) > t2;
      }
      if (bad) disagree.at<uchar>(r, c) = 255;
    }
  }
  // 2. Opening (thin disagreement is not a mover), then the margin.
  const int open_r = static_cast<int>(std::floor(0.5 * o.min_width_m / res_m));
  if (open_r >= 1) cv::morphologyEx(disagree, disagree, cv::MORPH_OPEN, Ellipse(open_r));
  // Blobs smaller than (3 min_width_m)^2 are not cars either: the static
  // simulated survey has a few such spots that would change its mosaic.
  const double min_area_px = std::pow(3 * o.min_width_m / res_m, 2);
  if (min_area_px > 1) {
    cv::Mat cc, stats, centroids;
    const int n = cv::connectedComponentsWithStats(disagree, cc, stats, centroids, 8, CV_32S);
    std::vector<uchar> keep(n, 0);
    for (int i = 1; i < n; ++i) keep[i] = stats.at<int>(i, cv::CC_STAT_AREA) >= min_area_px;
    for (int r = 0; r < cc.rows; ++r) {
      const int* l = cc.ptr<int>(r);
      uchar* d = disagree.ptr<uchar>(r);
      for (int c = 0; c < cc.cols; ++c) d[c] = keep[l[c]] ? d[c] : 0;
    }
  }
  if (cv::countNonZero(disagree) == 0) return mask;
  // At least half the blend radius: the coarse pyramid levels of the frame
  // that shows the car spread it that far into blended neighbours.
  const int margin_r = std::max({1, static_cast<int>(std::lround(o.margin_m / res_m)),
                                 blend_radius_px / 2});
  cv::dilate(disagree, mask, Ellipse(margin_r));
  // 3. One agreeing frame per pixel inside the mask.
  cv::Mat out = label.clone();
  for (int r = 0; r < label.rows; ++r) {
    const uchar* m = mask.ptr<uchar>(r);
    for (int c = 0; c < label.cols; ++c) {
      if (!m[c] || label.at<int>(r, c) < 0) continue;
      // Candidates: every sampled frame that sees the pixel.
      gather(r, c, &v);
      if (v.n < 2) continue;
      auto agrees = [&](int k) {
        for (int i = 0; i < v.n; ++i)
          if (v.idx[i] == k) return v.n == 2 ? Dist2(v.px[0], v.px[1], ch) <= t2
                                             : Dist2(v.px[i], ref, ch) <= a2;
        return false;
      };
      int choice = -1;
      if (v.n == 2) {
        // Two frames: where they disagree the earlier one, else keep
        // the neighbour's or the seam's frame.
        if (Dist2(v.px[0], v.px[1], ch) > t2) choice = v.idx[0];
      } else {
        MedianOf(v, ch, ref);
      }
      if (choice < 0) {
        const int left = c > 0 && m[c - 1] ? out.at<int>(r, c - 1) : -1;
        const int up = r > 0 && mask.at<uchar>(r - 1, c) ? out.at<int>(r - 1, c) : -1;
        for (int cand : {label.at<int>(r, c), left, up})
          if (cand >= 0 && agrees(cand)) {
            choice = cand;
            break;
          }
      }
      if (choice < 0) {
        float best = 1e30f;
        for (int i = 0; i < v.n; ++i) {
          const float d = Dist2(v.px[i], ref, ch);
          if (d < best) best = d, choice = v.idx[i];
        }
      }
      out.at<int>(r, c) = choice;
    }
  }
  label = out;
  // 4. A frame now labelled in the mask feeds the blend around it too: where
  // it disagrees with the composite there, no blending either.
  for (int k = 0; k < n_img; ++k) {
    cv::Mat fed;
    cv::dilate(label == k, fed, disk);
    fed &= seen[k] & ~feeds[k] & ~mask;
    for (int r = 0; r < label.rows; ++r) {
      const uchar* f = fed.ptr<uchar>(r);
      const int* l = label.ptr<int>(r);
      for (int c = 0; c < label.cols; ++c) {
        if (!f[c] || l[c] < 0 || l[c] == k) continue;
        const float* a = images[k].ptr<float>(r) + c * ch;
        const float* b = images[l[c]].ptr<float>(r) + c * ch;
        if (Dist2(a, b, ch) > t2) mask.at<uchar>(r, c) = 255;
      }
    }
  }
  return mask;
}

}  // namespace evortho
