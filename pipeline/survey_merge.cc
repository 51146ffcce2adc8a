// Part gains and the tile merge of a split-merge survey (see survey_merge.h).
#include "pipeline/survey_merge.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "io/image_io.h"
#include "pipeline/survey_internal.h"
#include "pipeline/survey_plan.h"

namespace evortho {
namespace fs = std::filesystem;
using survey_internal::BuiltPart;
using survey_internal::ReadBuiltParts;
using survey_internal::ReadPartWindow;

bool PartGainsOptions::Check(std::string* error) const {
  if (sample_step_px < 1 || sample_step_px > 1024) {
    if (error) *error = "sample step must be in [1, 1024] px";
    return false;
  }
  if (!(prior_weight > 0) || !std::isfinite(prior_weight)) {
    if (error) *error = "prior weight must be finite and > 0";
    return false;
  }
  return true;
}

bool MergeTileOptions::Check(std::string* error) const {
  if (!std::isfinite(blend_width_m) || edge_feather_px < 1 || edge_feather_px > 4096) {
    if (error) *error = "blend width must be finite and the edge feather in [1, 4096] px";
    return false;
  }
  return true;
}

namespace {

// Sums of both parts' pixels where both have full alpha, per channel.
struct PairSums {
  int a = 0, b = 0;
  double n = 0;
  std::array<double, 3> sum_a{0, 0, 0}, sum_b{0, 0, 0};
};

std::optional<PairSums> OverlapSums(const BuiltPart& pa, const BuiltPart& pb, int channels,
                                    int step, int strip_rows) {
  const cv::Rect common = pa.common_rect & pb.common_rect;
  if (common.empty()) return std::nullopt;
  PairSums s;
  s.a = pa.index;
  s.b = pb.index;
  for (int y0 = common.y; y0 < common.y + common.height; y0 += strip_rows) {
    const cv::Rect strip(common.x, y0, common.width,
                         std::min(strip_rows, common.y + common.height - y0));
    const cv::Mat ia = ReadPartWindow(pa, strip), ib = ReadPartWindow(pb, strip);
    const int ch = channels + 1;
    for (int r = (step - (strip.y % step)) % step; r < strip.height; r += step) {
      const uchar* ra = ia.ptr<uchar>(r);
      const uchar* rb = ib.ptr<uchar>(r);
      for (int c = (step - (strip.x % step)) % step; c < strip.width; c += step) {
        if (ra[c * ch + channels] < 255 || rb[c * ch + channels] < 255) continue;
        s.n += 1;
        for (int k = 0; k < channels; ++k) {
          s.sum_a[k] += ra[c * ch + k];
          s.sum_b[k] += rb[c * ch + k];
        }
      }
    }
  }
  if (s.n < 16) return std::nullopt;
  return s;
}

// Log-gain least squares: g_a * mean_a = g_b * mean_b on every pair.
PartGains SolveGains(const std::vector<PairSums>& pairs, int num_parts, int channels,
                     double prior_weight) {
  PartGains g;
  g.channels = channels;
  g.num_pairs = static_cast<int>(pairs.size());
  g.gains.assign(num_parts, {1.0, 1.0, 1.0});
  if (pairs.empty()) return g;
  double mean_n = 0;
  for (const auto& p : pairs) mean_n += p.n / pairs.size();
  for (int c = 0; c < channels; ++c) {
    Eigen::MatrixXd A = Eigen::MatrixXd::Identity(num_parts, num_parts) * prior_weight * mean_n;
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(num_parts);
    for (const auto& p : pairs) {
      const double ma = p.sum_a[c] / p.n, mb = p.sum_b[c] / p.n;
      if (!(ma > 1 && mb > 1)) continue;
      const double y = std::log(mb / ma);
      g.max_step_before = std::max(g.max_step_before, std::abs(mb / ma - 1));
      A(p.a, p.a) += p.n;
      A(p.b, p.b) += p.n;
      A(p.a, p.b) -= p.n;
      A(p.b, p.a) -= p.n;
      rhs(p.a) += p.n * y;
      rhs(p.b) -= p.n * y;
    }
    const Eigen::VectorXd l = A.ldlt().solve(rhs);
    for (int k = 0; k < num_parts; ++k) g.gains[k][c] = std::exp(l(k));
  }
  for (const auto& p : pairs)
    for (int c = 0; c < channels; ++c) {
      const double ma = g.gains[p.a][c] * p.sum_a[c], mb = g.gains[p.b][c] * p.sum_b[c];
      if (ma > 0 && mb > 0) g.max_step_after = std::max(g.max_step_after, std::abs(mb / ma - 1));
    }
  return g;
}

void WriteGains(const PartGains& g, const std::string& path) {
  nlohmann::json gains = nlohmann::json::array();
  for (const auto& v : g.gains) gains.push_back(nlohmann::json::array({v[0], v[1], v[2]}));
  const nlohmann::json j = {{"channels", g.channels},
                            {"gains", gains},
                            {"num_pairs", g.num_pairs},
                            {"max_step_before", g.max_step_before},
                            {"max_step_after", g.max_step_after}};
  WriteTextFileAtomic(path, j.dump(1) + "\n");
}

}  // namespace

PartGains BalanceParts(const PartGainsOptions& options, const std::string& plan_dir) {
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "balance options");
  const SurveyPlan plan = ReadSurveyPlan(plan_dir);
  const std::vector<BuiltPart> parts = ReadBuiltParts(plan, plan_dir);
  const int channels = parts.front().channels;
  std::vector<PairSums> pairs;
  for (size_t a = 0; a < parts.size(); ++a)
    for (size_t b = a + 1; b < parts.size(); ++b)
      if (auto s = OverlapSums(parts[a], parts[b], channels, options.sample_step_px,
                               plan.grid.tile_size_px))
        pairs.push_back(*s);
  const PartGains g =
      SolveGains(pairs, static_cast<int>(parts.size()), channels, options.prior_weight);
  WriteGains(g, plan_dir + "/part_gains.json");
  LogInfo("balance", Str() << g.num_pairs << " overlapping part pairs; largest level step "
                           << 100 * g.max_step_before << " % -> " << 100 * g.max_step_after
                           << " %");
  return g;
}

PartGains ReadOrBalanceParts(const std::string& plan_dir) {
  const std::string path = plan_dir + "/part_gains.json";
  std::ifstream in(path);
  if (!in) return BalanceParts(PartGainsOptions(), plan_dir);
  PartGains g;
  try {
    nlohmann::json j;
    in >> j;
    g.channels = j.at("channels").get<int>();
    for (const auto& v : j.at("gains")) g.gains.push_back({v.at(0), v.at(1), v.at(2)});
    g.num_pairs = j.at("num_pairs").get<int>();
    g.max_step_before = j.at("max_step_before").get<double>();
    g.max_step_after = j.at("max_step_after").get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("not a part gains file: ") + e.what(), path);
  }
  return g;
}

namespace {

// Signed distance (m) of a point into a core rectangle (negative outside);
// infinite sides are not borders.
double SignedDistanceIntoCore(double e, double n, const std::array<double, 4>& core) {
  const double dx = std::max({core[0] - e, 0.0, e - core[2]});
  const double dy = std::max({core[1] - n, 0.0, n - core[3]});
  if (dx > 0 || dy > 0) return -std::hypot(dx, dy);
  return std::min({e - core[0], core[2] - e, n - core[1], core[3] - n});
}

// Adds part `p`'s weighted pixels of `tile` (read with `margin` px) to the
// accumulators (CV_32FC(channels) and CV_32F).
void AccumulatePart(const BuiltPart& p, const SurveyPlan& plan, const cv::Rect& tile, int margin,
                    const std::array<double, 3>& gain, double blend_width_m, cv::Mat* sum,
                    cv::Mat* weight) {
  const cv::Rect window(tile.x - margin, tile.y - margin, tile.width + 2 * margin,
                        tile.height + 2 * margin);
  const cv::Mat img = ReadPartWindow(p, window);
  const int ch = p.channels;
  cv::Mat alpha;
  cv::extractChannel(img, alpha, ch);
  cv::Mat dist;
  cv::distanceTransform(alpha > 0, dist, cv::DIST_L2, 3);
  const PlanGrid& g = plan.grid;
  const auto& core = plan.parts[p.index].core_m;
  for (int r = 0; r < tile.height; ++r) {
    const uchar* px = img.ptr<uchar>(r + margin) + margin * (ch + 1);
    const float* d = dist.ptr<float>(r + margin) + margin;
    float* s = sum->ptr<float>(r);
    float* w = weight->ptr<float>(r);
    const double n = g.y0_m - (tile.y + r + 0.5) * g.resolution_m;
    for (int c = 0; c < tile.width; ++c) {
      const uchar a = px[c * (ch + 1) + ch];
      if (a == 0) continue;
      const double e = g.x0_m + (tile.x + c + 0.5) * g.resolution_m;
      const double ramp =
          std::clamp(0.5 + SignedDistanceIntoCore(e, n, core) / blend_width_m, 0.0, 1.0);
      const float wk = static_cast<float>(
          a / 255.0 * std::min(1.0, static_cast<double>(d[c]) / margin) * std::max(1e-3, ramp));
      for (int k = 0; k < ch; ++k)
        s[c * ch + k] += wk * static_cast<float>(gain[k]) * px[c * (ch + 1) + k];
      w[c] += wk;
    }
  }
}

}  // namespace

MergeTileSummary MergeTile(const MergeTileOptions& options, const std::string& plan_dir, int tile) {
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "merge-tile options");
  const SurveyPlan plan = ReadSurveyPlan(plan_dir);
  const PlanGrid& g = plan.grid;
  if (tile < 0 || tile >= g.num_tiles())
    throw Error(Str() << "tile " << tile << " is not in the plan (0.." << g.num_tiles() - 1 << ")",
                plan_dir + "/plan.json", "grid");
  const int ts = g.tile_size_px;
  const cv::Rect tile_rect(cv::Rect((tile % g.tiles_x()) * ts, (tile / g.tiles_x()) * ts, ts, ts) &
                           cv::Rect(0, 0, g.width_px, g.height_px));
  const int margin = options.edge_feather_px;
  const cv::Rect with_margin(tile_rect.x - margin, tile_rect.y - margin,
                             tile_rect.width + 2 * margin, tile_rect.height + 2 * margin);
  // Only the parts whose (aligned) mosaic meets the tile are opened.
  const std::vector<BuiltPart> parts = ReadBuiltParts(plan, plan_dir, with_margin);
  PartGains gains;
  if (options.apply_gains) gains = ReadOrBalanceParts(plan_dir);
  const double blend_m = options.blend_width_m > 0 ? options.blend_width_m : 0.5 * plan.overlap_m;
  const int ch = parts.empty() ? 3 : parts.front().channels;
  cv::Mat sum(tile_rect.size(), CV_32FC(ch), cv::Scalar::all(0));
  cv::Mat weight(tile_rect.size(), CV_32F, cv::Scalar(0));
  MergeTileSummary s;
  s.tile = tile;
  for (const BuiltPart& p : parts) {
    const std::array<double, 3> gain =
        options.apply_gains && p.index < static_cast<int>(gains.gains.size())
            ? gains.gains[p.index]
            : std::array<double, 3>{1, 1, 1};
    AccumulatePart(p, plan, tile_rect, margin, gain, blend_m, &sum, &weight);
    ++s.num_parts;
  }
  fs::create_directories(plan_dir + "/tiles");
  std::error_code ec;
  fs::remove(PlanTilePath(plan_dir, tile), ec);
  fs::remove(PlanTileEmptyPath(plan_dir, tile), ec);
  cv::Mat out(tile_rect.size(), CV_8UC(ch + 1), cv::Scalar::all(0));
  for (int r = 0; r < out.rows; ++r) {
    const float* sr = sum.ptr<float>(r);
    const float* wr = weight.ptr<float>(r);
    uchar* o = out.ptr<uchar>(r);
    for (int c = 0; c < out.cols; ++c) {
      if (!(wr[c] > 0)) continue;
      for (int k = 0; k < ch; ++k)
        o[c * (ch + 1) + k] = cv::saturate_cast<uchar>(sr[c * ch + k] / wr[c]);
      o[c * (ch + 1) + ch] = 255;
      ++s.covered_pixels;
    }
  }
  if (s.covered_pixels == 0) {
    s.path = PlanTileEmptyPath(plan_dir, tile);
    WriteTextFileAtomic(s.path, "");
    return s;
  }
  GeoTiffWriterOptions go;
  go.tile_size = ts;
  go.alpha = true;
  const GeoTransform gt = {g.x0_m + tile_rect.x * g.resolution_m,
                           g.resolution_m,
                           0,
                           g.y0_m - tile_rect.y * g.resolution_m,
                           0,
                           -g.resolution_m};
  s.path = PlanTilePath(plan_dir, tile);
  WriteGeoTiff(s.path, out, gt, CrsFromEpsg(g.epsg), go);
  return s;
}

}  // namespace evortho
