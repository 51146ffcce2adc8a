// The plan drawn as a PNG (evortho plan --show; see survey_plan.h).
#include <algorithm>
#include <cmath>
#include <map>

#include <opencv2/imgproc.hpp>

#include "pipeline/survey_plan.h"

namespace evortho {

cv::Scalar PlanPartColour(int part) {
  // Distinct, saturated hues (BGR), repeated beyond ten parts.
  static const cv::Scalar kColours[] = {{200, 80, 0},   {0, 140, 255}, {40, 170, 40}, {40, 40, 220},
                                        {170, 60, 150}, {90, 90, 140}, {180, 0, 200}, {128, 128, 0},
                                        {0, 200, 200},  {150, 150, 40}};
  return kColours[part % 10];
}

namespace {

// UTM -> picture pixel (continuous).
struct PictureFrame {
  const PlanGrid* grid;
  double scale;  // picture px per grid px
  cv::Point2d At(double e, double n) const {
    return {(e - grid->x0_m) / grid->resolution_m * scale,
            (grid->y0_m - n) / grid->resolution_m * scale};
  }
  cv::Rect RectOf(const std::array<double, 4>& box_m, const cv::Size& size) const {
    const double big = 1e12;
    auto clampv = [&](double v) { return std::isfinite(v) ? v : (v < 0 ? -big : big); };
    const cv::Point2d a =
        At(std::max(clampv(box_m[0]), grid->x0_m - 1), std::min(clampv(box_m[3]), grid->y0_m + 1));
    const cv::Point2d b =
        At(std::min(clampv(box_m[2]), grid->x0_m + grid->width_px * grid->resolution_m + 1),
           std::max(clampv(box_m[1]), grid->y0_m - grid->height_px * grid->resolution_m - 1));
    return cv::Rect(
               cv::Point(static_cast<int>(std::lround(a.x)), static_cast<int>(std::lround(a.y))),
               cv::Point(static_cast<int>(std::lround(b.x)), static_cast<int>(std::lround(b.y)))) &
           cv::Rect(cv::Point(0, 0), size);
  }
};

void DrawTiles(const PictureFrame& f, cv::Mat* pic) {
  const PlanGrid& g = *f.grid;
  const cv::Scalar gray(200, 200, 200);
  for (int i = 0; i <= g.tiles_x(); ++i) {
    const int x =
        std::min(pic->cols - 1, static_cast<int>(std::lround(i * g.tile_size_px * f.scale)));
    cv::line(*pic, {x, 0}, {x, pic->rows - 1}, gray, 1);
  }
  for (int j = 0; j <= g.tiles_y(); ++j) {
    const int y =
        std::min(pic->rows - 1, static_cast<int>(std::lround(j * g.tile_size_px * f.scale)));
    cv::line(*pic, {0, y}, {pic->cols - 1, y}, gray, 1);
  }
}

}  // namespace

cv::Mat DrawSurveyPlan(const SurveyPlan& plan,
                       const std::vector<std::array<double, 2>>& positions_m,
                       const std::vector<std::string>& names, int max_px) {
  const PlanGrid& g = plan.grid;
  const PictureFrame f{&g, std::min(1.0, static_cast<double>(std::max(16, max_px)) /
                                             std::max(g.width_px, g.height_px))};
  cv::Mat pic(std::max(1, static_cast<int>(std::lround(g.height_px * f.scale))),
              std::max(1, static_cast<int>(std::lround(g.width_px * f.scale))), CV_8UC3,
              cv::Scalar::all(255));
  // Cores tinted (30 % of the part's colour over white).
  for (const PlanPart& p : plan.parts) {
    const cv::Rect r = f.RectOf(p.core_m, pic.size());
    if (r.empty()) continue;
    cv::Mat roi = pic(r);
    cv::addWeighted(roi, 0.7, cv::Mat(roi.size(), roi.type(), PlanPartColour(p.index)), 0.3, 0,
                    roi);
  }
  DrawTiles(f, &pic);
  // Overlap regions: the core grown by the overlap, outlined.
  for (const PlanPart& p : plan.parts) {
    const auto& c = p.core_m;
    const double o = plan.overlap_m;
    const cv::Rect r = f.RectOf({c[0] - o, c[1] - o, c[2] + o, c[3] + o}, pic.size());
    if (!r.empty())
      cv::rectangle(pic, r.tl(), r.br() - cv::Point(1, 1), PlanPartColour(p.index), 2);
  }
  // Images: the part whose core holds them, ringed when shared.
  std::map<std::string, int> parts_of;
  for (const PlanPart& p : plan.parts)
    for (const std::string& name : p.images) ++parts_of[name];
  const int radius =
      std::max(1, static_cast<int>(std::lround(std::min(pic.cols, pic.rows) / 200.0)));
  for (size_t i = 0; i < positions_m.size(); ++i) {
    const double e = positions_m[i][0], n = positions_m[i][1];
    int owner = 0;
    for (const PlanPart& p : plan.parts)
      if (e >= p.core_m[0] && e < p.core_m[2] && n >= p.core_m[1] && n < p.core_m[3])
        owner = p.index;
    const cv::Point2d q = f.At(e, n);
    const cv::Point c(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
    const auto it = i < names.size() ? parts_of.find(names[i]) : parts_of.end();
    if (it != parts_of.end() && it->second > 1)
      cv::circle(pic, c, radius + 1, cv::Scalar(0, 0, 0), cv::FILLED);
    cv::circle(pic, c, radius, PlanPartColour(owner), cv::FILLED);
  }
  for (const PlanPart& p : plan.parts) {
    const cv::Rect r = f.RectOf(p.core_m, pic.size());
    if (r.empty()) continue;
    const std::string label = std::to_string(p.index);
    const double font = std::max(0.4, std::min(pic.cols, pic.rows) / 400.0);
    int base = 0;
    const cv::Size ts = cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, font, 2, &base);
    cv::putText(pic, label,
                cv::Point(r.x + (r.width - ts.width) / 2, r.y + (r.height + ts.height) / 2),
                cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(0, 0, 0), 2);
  }
  return pic;
}

}  // namespace evortho
