// Split-merge seams (issue 17 figures, docs/scale.md): for a built, aligned
// and merged plan and the single build of the same frames (same CRS and
// cell, any origin on the cell lattice):
//  - part vs part shift at the borders: phase correlation of the two parts'
//    mosaics in patches on their common core border, as built and through
//    the alignment (part_align.json), in input GSD;
//  - merged vs single shift in patches on the borders and inside the parts;
//  - exposure step: the ratio merged / single in strips either side of a
//    border, against the same across lines inside the parts.
//   survey_seams PLAN MERGED.tif SINGLE.tif INPUT_GSD_M
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "core/statistics.h"
#include "io/geotiff.h"
#include "pipeline/survey_internal.h"
#include "pipeline/survey_plan.h"

using namespace evortho;
using survey_internal::BuiltPart;

namespace {

constexpr int kPatch = 64;

cv::Mat Gray(const cv::Mat& bgra, cv::Mat* valid) {
  std::vector<cv::Mat> ch;
  cv::split(bgra, ch);
  cv::Mat g;
  cv::Mat bgr;
  cv::merge(std::vector<cv::Mat>(ch.begin(), ch.begin() + 3), bgr);
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  g.convertTo(g, CV_64F);
  if (valid) *valid = ch[3] == 255;
  return g;
}

// Shift (px) of b relative to a, or NaN when either is incomplete or flat.
double PatchShift(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat va, vb;
  const cv::Mat ga = Gray(a, &va), gb = Gray(b, &vb);
  if (cv::countNonZero(va) < va.total() || cv::countNonZero(vb) < vb.total()) return NAN;
  cv::Scalar m, sd;
  cv::meanStdDev(ga, m, sd);
  if (sd[0] < 4) return NAN;
  cv::Mat win;
  cv::createHanningWindow(win, ga.size(), CV_64F);
  double response = 0;
  const cv::Point2d s = cv::phaseCorrelate(ga, gb, win, &response);
  if (response < 0.1) return NAN;
  return std::hypot(s.x, s.y);
}

// A segment of common core border between parts a and b (plan-grid px).
struct Border {
  int a, b;
  bool vertical;  // a line of constant column
  double at_px;   // column (vertical) or row
  double from_px, to_px;
};

std::vector<Border> Borders(const SurveyPlan& plan) {
  const PlanGrid& g = plan.grid;
  auto col = [&](double e) { return (e - g.x0_m) / g.resolution_m; };
  auto row = [&](double n) { return (g.y0_m - n) / g.resolution_m; };
  auto clampc = [&](double v, double hi) { return std::clamp(v, 0.0, hi); };
  std::vector<Border> out;
  for (const PlanPart& a : plan.parts)
    for (const PlanPart& b : plan.parts) {
      if (a.index == b.index) continue;
      const auto &ca = a.core_m, &cb = b.core_m;
      if (std::isfinite(ca[2]) && ca[2] == cb[0]) {  // b east of a
        const double lo = std::max(ca[1], cb[1]), hi = std::min(ca[3], cb[3]);
        if (lo < hi)
          out.push_back({a.index, b.index, true, col(ca[2]), clampc(row(hi), g.height_px),
                         clampc(row(lo), g.height_px)});
      }
      if (std::isfinite(ca[3]) && ca[3] == cb[1]) {  // b north of a
        const double lo = std::max(ca[0], cb[0]), hi = std::min(ca[2], cb[2]);
        if (lo < hi)
          out.push_back({a.index, b.index, false, row(ca[3]), clampc(col(lo), g.width_px),
                         clampc(col(hi), g.width_px)});
      }
    }
  return out;
}

cv::Rect PatchAt(const Border& br, double along, double across_offset) {
  const double c = br.vertical ? br.at_px + across_offset : along;
  const double r = br.vertical ? along : br.at_px + across_offset;
  return cv::Rect(static_cast<int>(c) - kPatch / 2, static_cast<int>(r) - kPatch / 2, kPatch,
                  kPatch);
}

cv::Mat Window(const cv::Mat& raster, cv::Point origin, const cv::Rect& w) {
  cv::Mat out(w.size(), raster.type(), cv::Scalar::all(0));
  const cv::Rect src = (w - origin) & cv::Rect(0, 0, raster.cols, raster.rows);
  if (!src.empty()) raster(src).copyTo(out(src + origin - w.tl()));
  return out;
}

// Mean merged/single gray ratio in a strip (valid pixels of both).
double Ratio(const cv::Mat& merged, const cv::Mat& single) {
  cv::Mat vm, vs;
  const cv::Mat gm = Gray(merged, &vm), gs = Gray(single, &vs);
  const cv::Mat v = vm & vs & (gs > 8);
  if (cv::countNonZero(v) < 0.8 * v.total()) return NAN;
  return cv::mean(gm, v)[0] / cv::mean(gs, v)[0];
}

void Print(const char* what, std::vector<double> v, double scale, const char* unit) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  std::sort(v.begin(), v.end());
  if (v.empty()) {
    std::printf("%-52s no samples\n", what);
    return;
  }
  std::printf("%-52s median %.3f %s, p90 %.3f %s (%zu samples)\n", what, Median(v, 0) * scale, unit,
              v[std::min(v.size() - 1, v.size() * 9 / 10)] * scale, unit, v.size());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: survey_seams PLAN MERGED.tif SINGLE.tif INPUT_GSD_M\n");
    return 2;
  }
  const std::string plan_dir = argv[1];
  const double gsd = std::atof(argv[4]);
  const SurveyPlan plan = ReadSurveyPlan(plan_dir);
  const PlanGrid& g = plan.grid;
  const std::vector<BuiltPart> aligned = survey_internal::ReadBuiltParts(plan, plan_dir);
  std::vector<BuiltPart> raw = aligned;
  for (BuiltPart& p : raw) {
    p.resample = false;
    p.common_rect = p.rect;
  }
  const GeoRaster merged_r = GeoRaster::Open(argv[2]), single_r = GeoRaster::Open(argv[3]);
  const cv::Mat merged = merged_r.ReadAll(), single_full = single_r.ReadAll();
  const auto& sg = single_r.info().geotransform;
  const cv::Point single_origin(static_cast<int>(std::lround((sg[0] - g.x0_m) / g.resolution_m)),
                                static_cast<int>(std::lround((g.y0_m - sg[3]) / g.resolution_m)));
  const double px_to_gsd = g.resolution_m / gsd;
  std::vector<double> raw_shift, aligned_shift, merged_border, merged_inside;
  std::vector<double> step_border, step_inside;
  const double inside_px = (plan.overlap_m + 10) / g.resolution_m;
  const int strip = 32;
  for (const Border& br : Borders(plan)) {
    for (double t = br.from_px + kPatch; t + kPatch < br.to_px; t += kPatch) {
      const cv::Rect w = PatchAt(br, t, 0);
      raw_shift.push_back(PatchShift(survey_internal::ReadPartWindow(raw[br.a], w),
                                     survey_internal::ReadPartWindow(raw[br.b], w)));
      aligned_shift.push_back(PatchShift(survey_internal::ReadPartWindow(aligned[br.a], w),
                                         survey_internal::ReadPartWindow(aligned[br.b], w)));
      merged_border.push_back(
          PatchShift(Window(merged, {0, 0}, w), Window(single_full, single_origin, w)));
      for (double side : {-inside_px, inside_px}) {
        const cv::Rect wi = PatchAt(br, t, side);
        merged_inside.push_back(
            PatchShift(Window(merged, {0, 0}, wi), Window(single_full, single_origin, wi)));
      }
      // Strips of `strip` px either side of the line, 2 patches long.
      auto step_at = [&](double offset) {
        cv::Rect s1 = PatchAt(br, t, offset - strip / 2.0),
                 s2 = PatchAt(br, t, offset + strip / 2.0);
        for (cv::Rect* s : {&s1, &s2}) {
          if (br.vertical)
            s->width = strip, s->x += (kPatch - strip) / 2;
          else
            s->height = strip, s->y += (kPatch - strip) / 2;
        }
        const double r1 = Ratio(Window(merged, {0, 0}, s1), Window(single_full, single_origin, s1));
        const double r2 = Ratio(Window(merged, {0, 0}, s2), Window(single_full, single_origin, s2));
        return std::abs(r2 / r1 - 1);
      };
      step_border.push_back(step_at(0));
      step_inside.push_back(step_at(-inside_px));
      step_inside.push_back(step_at(inside_px));
    }
  }
  std::printf("borders: %zu segments; input GSD %.4f m, cell %.4f m\n", Borders(plan).size(), gsd,
              g.resolution_m);
  Print("part vs part at the borders, as built", raw_shift, px_to_gsd, "GSD");
  Print("part vs part at the borders, aligned", aligned_shift, px_to_gsd, "GSD");
  Print("merged vs single, patches on the borders", merged_border, px_to_gsd, "GSD");
  Print("merged vs single, patches inside the parts", merged_inside, px_to_gsd, "GSD");
  Print("exposure step merged/single across a border", step_border, 100, "%");
  Print("exposure step merged/single across a line inside", step_inside, 100, "%");
  return 0;
}
