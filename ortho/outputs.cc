// Side outputs of the orthomosaic: PNG preview, footprints and seamlines
// GeoJSON (coordinates in the mosaic's UTM CRS, named by a "crs" member as
// GDAL/QGIS read it; RFC 7946 readers that insist on WGS84 will not).
#include <fstream>
#include <map>
#include <utility>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "io/image_io.h"
#include "ortho/ortho_internal.h"

namespace evortho::ortho_internal {
namespace {

nlohmann::json CrsMember(int epsg) {
  return {{"type", "name"},
          {"properties", {{"name", "urn:ogc:def:crs:EPSG::" + std::to_string(epsg)}}}};
}

void WriteJsonAtomic(const std::string& path, const nlohmann::json& j) {
  WriteTextFileAtomic(path, j.dump(1) + "\n");
}

}  // namespace

void WritePreview(const std::string& path, const cv::Mat& preview_in) {
  cv::Mat preview = preview_in;
  if (preview.depth() == CV_16U) {
    // An 8-bit PNG for viewing: colour stretched over the covered pixels.
    std::vector<cv::Mat> p;
    cv::split(preview, p);
    const cv::Mat alpha = p.back() > 0;
    p.pop_back();
    cv::Mat colour;
    cv::merge(p, colour);
    p.clear();
    cv::split(StretchForDisplay(colour, alpha), p);
    p.push_back(alpha);
    cv::merge(p, preview);
  }
  cv::Mat bgra;
  if (preview.channels() == 2) {
    std::vector<cv::Mat> p;
    cv::split(preview, p);
    cv::Mat v[] = {p[0], p[0], p[0], p[1]};
    cv::merge(v, 4, bgra);
  } else {
    bgra = preview;
  }
  WriteImageAtomic(path, bgra);
}

void WriteFootprintsGeoJson(const std::string& path, const Scene& scene,
                            const std::vector<FrameInfo>& frames, int epsg) {
  nlohmann::json features = nlohmann::json::array();
  for (const auto& f : frames) {
    if (f.footprint_enu.size() < 3) continue;
    nlohmann::json ring = nlohmann::json::array();
    for (const auto& p : f.footprint_enu) {
      const Eigen::Vector3d u = scene.site.UtmFromEnu(p);
      ring.push_back({u.x(), u.y()});
    }
    ring.push_back(ring.front());
    const Image& im = scene.images[f.image_index];
    features.push_back({{"type", "Feature"},
                        {"properties", {{"image_id", im.image_id}, {"name", im.name}}},
                        {"geometry", {{"type", "Polygon"}, {"coordinates", {ring}}}}});
  }
  WriteJsonAtomic(
      path, {{"type", "FeatureCollection"}, {"crs", CrsMember(epsg)}, {"features", features}});
}

void WriteSeamlinesGeoJson(const std::string& path, const OrthoGrid& grid, const cv::Mat& labels,
                           int step, int epsg) {
  // Boundaries between cells of different source frames, as unit segments
  // of the decimated label grid grouped per frame pair.
  std::map<std::pair<int, int>, nlohmann::json> lines;
  auto corner = [&](int cx, int cy) {
    return nlohmann::json::array({grid.x0 + static_cast<double>(cx) * step * grid.res,
                                  grid.y0 - static_cast<double>(cy) * step * grid.res});
  };
  auto add = [&](int a, int b, nlohmann::json seg) {
    auto key = std::make_pair(std::min(a, b), std::max(a, b));
    auto& j = lines[key];
    if (j.is_null()) j = nlohmann::json::array();
    j.push_back(std::move(seg));
  };
  for (int r = 0; r < labels.rows; ++r)
    for (int c = 0; c < labels.cols; ++c) {
      const int a = labels.at<uint16_t>(r, c);
      if (a == 0) continue;
      if (c + 1 < labels.cols) {
        const int b = labels.at<uint16_t>(r, c + 1);
        if (b != 0 && b != a) add(a, b, {corner(c + 1, r), corner(c + 1, r + 1)});
      }
      if (r + 1 < labels.rows) {
        const int b = labels.at<uint16_t>(r + 1, c);
        if (b != 0 && b != a) add(a, b, {corner(c, r + 1), corner(c + 1, r + 1)});
      }
    }
  nlohmann::json features = nlohmann::json::array();
  for (auto& [key, segs] : lines)
    features.push_back(
        {{"type", "Feature"},
         {"properties", {{"image_index_a", key.first - 1}, {"image_index_b", key.second - 1}}},
         {"geometry", {{"type", "MultiLineString"}, {"coordinates", segs}}}});
  WriteJsonAtomic(
      path, {{"type", "FeatureCollection"}, {"crs", CrsMember(epsg)}, {"features", features}});
}

}  // namespace evortho::ortho_internal
