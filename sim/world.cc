#include "sim/world.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <random>

#include "core/error.h"
#include "core/logging.h"
#include "io/geotiff.h"

namespace evortho {
namespace {

// ---- hashing and noise ------------------------------------------------------

inline uint64_t Mix64(uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Uniform in [-1, 1] for an integer lattice point.
inline float LatticeValue(int64_t i, int64_t j, uint64_t seed) {
  const uint64_t h = Mix64(
      seed ^ Mix64(static_cast<uint64_t>(i) * 0x632be59bd9b4e019ULL ^ static_cast<uint64_t>(j)));
  return static_cast<float>((h >> 40) * (1.0 / 8388608.0) - 1.0);
}

inline double Fade(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }

// Value noise with quintic interpolation, wavelength 1.
float ValueNoise(double x, double y, uint64_t seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int64_t i = static_cast<int64_t>(fx), j = static_cast<int64_t>(fy);
  const double u = Fade(x - fx), v = Fade(y - fy);
  const float a = LatticeValue(i, j, seed), b = LatticeValue(i + 1, j, seed);
  const float c = LatticeValue(i, j + 1, seed), d = LatticeValue(i + 1, j + 1, seed);
  return static_cast<float>((a + (b - a) * u) * (1 - v) + (c + (d - c) * u) * v);
}

// fBm from wavelength `largest_m` down to the footprint; octaves with
// wavelength below 2 footprints are faded out (band limiting). About [-1, 1].
float Fbm(double x, double y, double largest_m, double smallest_m, double footprint_m,
          uint64_t seed, float gain = 0.55f) {
  float sum = 0, norm = 0, amp = 1;
  double wl = largest_m;
  int octave = 0;
  while (wl >= smallest_m * 0.999) {
    const double ratio = wl / (2.0 * footprint_m);  // >= 1: fully resolved
    const float w = static_cast<float>(std::clamp((ratio - 0.5) / 0.5, 0.0, 1.0));
    norm += amp;
    if (w > 0) {
      // Rotate each octave a little to hide the lattice axes.
      const double ang = 0.7 * octave;
      const double ca = std::cos(ang), sa = std::sin(ang);
      const double rx = (ca * x - sa * y) / wl, ry = (sa * x + ca * y) / wl;
      sum += amp * w * ValueNoise(rx, ry, seed + 131 * octave);
    }
    amp *= gain;
    wl *= 0.5;
    ++octave;
  }
  return norm > 0 ? sum / norm * 1.6f : 0.0f;
}

inline float SmoothStep(float e0, float e1, float x) {
  const float t = std::clamp((x - e0) / (e1 - e0), 0.0f, 1.0f);
  return t * t * (3 - 2 * t);
}

// Coverage of a feature with signed distance d (negative inside) at a
// footprint: antialiased edge.
inline float Coverage(double d, double footprint_m) {
  const double w = std::max(footprint_m, 1e-4);
  return static_cast<float>(std::clamp(0.5 - d / w, 0.0, 1.0));
}

inline int64_t CellKey(int64_t cx, int64_t cy) { return (cx << 32) ^ (cy & 0xffffffffLL); }

double DistToSegment(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                     double* along) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  double t = len2 > 0 ? (p - a).dot(ab) / len2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  *along = t * std::sqrt(len2);
  return (p - (a + t * ab)).norm();
}

inline Albedo Lerp(const Albedo& a, const Albedo& b, float t) { return a + (b - a) * t; }

inline float SrgbToLinear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

}  // namespace

// ---- options ----------------------------------------------------------------

bool SimWorldOptions::Check(std::string* error) const {
  if (kind.empty()) {
    *error = "world kind is empty";
    return false;
  }
  if (!(x_max > x_min) || !(y_max > y_min) || !std::isfinite(x_min) || !std::isfinite(x_max) ||
      !std::isfinite(y_min) || !std::isfinite(y_max)) {
    *error = "world area is empty or not finite";
    return false;
  }
  if (buildings < 0 || buildings > 10000) {
    *error = "buildings must be in [0, 10000]";
    return false;
  }
  if (cars < 0 || cars > 100000) {
    *error = "cars must be in [0, 100000]";
    return false;
  }
  if (!(car_speed_min_mps > 0) || !(car_speed_max_mps >= car_speed_min_mps) ||
      !(car_speed_max_mps < 1000)) {
    *error = "car speeds must satisfy 0 < min <= max < 1000 m/s";
    return false;
  }
  if (!(checker_size_m > 0)) {
    *error = "checker_size_m must be > 0";
    return false;
  }
  return true;
}

SimLight SimLightFromName(const std::string& name) {
  if (name == "day") return SimLight::kDay;
  if (name == "hdr") return SimLight::kHdr;
  if (name == "dusk") return SimLight::kDusk;
  if (name == "night") return SimLight::kNight;
  throw Error("unknown light '" + name + "' (day|hdr|dusk|night)", "", "--light");
}

std::string SimLightName(SimLight light) {
  switch (light) {
    case SimLight::kDay:
      return "day";
    case SimLight::kHdr:
      return "hdr";
    case SimLight::kDusk:
      return "dusk";
    case SimLight::kNight:
      return "night";
  }
  return "day";
}

// ---- raster world -----------------------------------------------------------

struct SimWorld::Raster {
  cv::Mat linear;  // CV_32FC3, RGB linear reflectance
  GeoTransform gt{};
  double pixel_m = 1;
};

// A GDAL raster with a projected CRS: the flight is centred on it.
void SimWorld::LoadRaster() {
  GeoRaster raster = GeoRaster::Open(options_.kind);
  const RasterInfo& info = raster.info();
  if (!info.has_geotransform || info.crs_wkt.empty()) {
    throw Error("raster has no georeferencing (geotransform + CRS)", options_.kind, "crs");
  }
  if (std::abs(info.geotransform[2]) > 1e-12 || std::abs(info.geotransform[4]) > 1e-12) {
    throw Error("rotated rasters are not supported", options_.kind, "geotransform");
  }
  cv::Mat img = raster.ReadAll(true);
  if (img.channels() == 4) {
    cv::Mat bgr;
    cv::Mat ch[4];
    cv::split(img, ch);
    cv::merge(std::vector<cv::Mat>{ch[0], ch[1], ch[2]}, bgr);
    img = bgr;
  } else if (img.channels() == 1) {
    cv::Mat bgr;
    cv::merge(std::vector<cv::Mat>{img, img, img}, bgr);
    img = bgr;
  } else if (img.channels() != 3) {
    throw Error("raster must have 1, 3 or 4 bands", options_.kind, "bands");
  }
  double scale = 1.0 / 255.0;
  if (img.depth() == CV_16U) scale = 1.0 / 65535.0;
  if (img.depth() == CV_32F || img.depth() == CV_64F) scale = 1.0;
  raster_ = std::make_unique<Raster>();
  img.convertTo(raster_->linear, CV_32FC3, scale);
  for (int r = 0; r < raster_->linear.rows; ++r) {
    auto* row = raster_->linear.ptr<cv::Vec3f>(r);
    for (int c = 0; c < raster_->linear.cols; ++c) {
      cv::Vec3f v = row[c];
      // BGR sRGB -> RGB linear.
      row[c] = cv::Vec3f(SrgbToLinear(std::clamp(v[2], 0.f, 1.f)),
                         SrgbToLinear(std::clamp(v[1], 0.f, 1.f)),
                         SrgbToLinear(std::clamp(v[0], 0.f, 1.f)));
    }
  }
  raster_->gt = info.geotransform;
  raster_->pixel_m = std::abs(info.geotransform[1]);
  raster_crs_ = info.crs_wkt;
  raster_origin_ = info.GeoFromPixel(0.5 * info.width, 0.5 * info.height);
  LogInfo("simulate", Str() << "world raster " << options_.kind << ": " << info.width << "x"
                            << info.height << " px, " << raster_->pixel_m << " m/px");
}

// Roads: long straight lines crossing the area near its centre, with lamps.
void SimWorld::PlaceRoads(std::mt19937_64& rng, std::uniform_real_distribution<double>& uni) {
  const double w = options_.x_max - options_.x_min;
  const double h = options_.y_max - options_.y_min;
  const int num_roads = 2 + static_cast<int>(uni(rng) * 2);
  for (int i = 0; i < num_roads; ++i) {
    const double ang = (i == 0 ? 0.1 : i * 1.3) + uni(rng) * 0.5;
    const Eigen::Vector2d dir(std::cos(ang), std::sin(ang));
    const Eigen::Vector2d normal(-dir.y(), dir.x());
    const Eigen::Vector2d centre(0.5 * (options_.x_min + options_.x_max),
                                 0.5 * (options_.y_min + options_.y_max));
    const Eigen::Vector2d c = centre + normal * ((uni(rng) - 0.5) * 0.6 * std::min(w, h));
    const double len = 2 * std::hypot(w, h);
    SimRoad road;
    road.a = c - dir * len * 0.5;
    road.b = c + dir * len * 0.5;
    road.width_m = 6 + uni(rng) * 3;
    roads_.push_back(road);
    // Lamps along the road, 25 m apart, on alternate sides.
    const int n = static_cast<int>(len / 25);
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector2d p =
          road.a + dir * (k * 25.0) + normal * ((k % 2 ? 1 : -1) * (road.width_m * 0.5 + 1));
      if (p.x() >= options_.x_min && p.x() <= options_.x_max && p.y() >= options_.y_min &&
          p.y() <= options_.y_max) {
        lamps_.push_back(p);
      }
    }
  }
}

double SimWorld::RoadDistance(const Eigen::Vector2d& p) const {
  double best = 1e30, along;
  for (const SimRoad& r : roads_) {
    best = std::min(best, DistToSegment(p, r.a, r.b, &along) - 0.5 * r.width_m);
  }
  return best;
}

// Buildings / flat pads: rectangles away from roads and from each other;
// the first options_.buildings have a height.
void SimWorld::PlaceRoofs(std::mt19937_64& rng, std::uniform_real_distribution<double>& uni) {
  const double w = options_.x_max - options_.x_min;
  const double h = options_.y_max - options_.y_min;
  auto rx = [&]() { return options_.x_min + uni(rng) * w; };
  auto ry = [&]() { return options_.y_min + uni(rng) * h; };
  auto road_distance = [&](const Eigen::Vector2d& p) { return RoadDistance(p); };
  const int num_pads = std::max(3, static_cast<int>(w * h / 2500.0));
  const int total = num_pads + options_.buildings;
  for (int i = 0, tries = 0; static_cast<int>(buildings_.size()) < total && tries < total * 50;
       ++tries) {
    SimBuilding b;
    const double bw = 6 + uni(rng) * 14, bh = 6 + uni(rng) * 12;
    const double cx = rx(), cy = ry();
    b.x0 = cx - bw / 2;
    b.x1 = cx + bw / 2;
    b.y0 = cy - bh / 2;
    b.y1 = cy + bh / 2;
    if (road_distance({cx, cy}) < 0.5 * std::hypot(bw, bh) + 2) continue;
    bool overlap = false;
    for (const SimBuilding& o : buildings_) {
      if (b.x0 < o.x1 + 3 && b.x1 > o.x0 - 3 && b.y0 < o.y1 + 3 && b.y1 > o.y0 - 3) {
        overlap = true;
        break;
      }
    }
    if (overlap) continue;
    const bool tall = i < options_.buildings;
    b.height_m = tall ? 4 + uni(rng) * 10 : 0;
    const double kind = uni(rng);
    if (kind < 0.35) {
      b.roof = Albedo(0.35f, 0.12f, 0.08f);  // red tiles
    } else if (kind < 0.65) {
      b.roof = Albedo(0.28f, 0.28f, 0.30f);  // grey
    } else if (kind < 0.85) {
      b.roof = Albedo(0.50f, 0.50f, 0.48f);  // concrete / light
    } else {
      b.roof = Albedo(0.20f, 0.16f, 0.12f);  // brown
    }
    b.glare = uni(rng) < 0.35;
    buildings_.push_back(b);
    ++i;
  }
}

// Trees (clustered by a woodland noise, off roads and roofs) and gravel.
void SimWorld::PlaceTreesAndGravel(std::mt19937_64& rng,
                                   std::uniform_real_distribution<double>& uni) {
  const double w = options_.x_max - options_.x_min;
  const double h = options_.y_max - options_.y_min;
  auto rx = [&]() { return options_.x_min + uni(rng) * w; };
  auto ry = [&]() { return options_.y_min + uni(rng) * h; };
  auto road_distance = [&](const Eigen::Vector2d& p) { return RoadDistance(p); };
  const int num_trees = static_cast<int>(w * h / 70.0);
  for (int i = 0; i < num_trees; ++i) {
    // Clustered: around cluster centres chosen from the hash of i / 8.
    Eigen::Vector2d p(rx(), ry());
    const double r = 1.5 + uni(rng) * 3.5;
    if (road_distance(p) < r + 1) continue;
    bool in_building = false;
    for (const SimBuilding& b : buildings_) {
      if (p.x() > b.x0 - r && p.x() < b.x1 + r && p.y() > b.y0 - r && p.y() < b.y1 + r) {
        in_building = true;
        break;
      }
    }
    if (in_building) continue;
    // Keep trees only where a low-frequency "woodland" noise is high.
    if (Fbm(p.x(), p.y(), 80, 20, 1, options_.seed + 5) < -0.1) continue;
    trees_.emplace_back(p.x(), p.y(), r);
  }
  const int num_gravel = std::max(2, static_cast<int>(w * h / 6000.0));
  for (int i = 0; i < num_gravel; ++i) {
    gravel_.emplace_back(rx(), ry(), 4 + uni(rng) * 10);
  }
}

// Spatial hash of the roofs and trees (cells of cell_m_).
void SimWorld::BuildSpatialHash() {
  auto add_box = [&](std::unordered_map<int64_t, std::vector<int>>* cells, double x0, double y0,
                     double x1, double y1, int idx) {
    for (int64_t cx = static_cast<int64_t>(std::floor(x0 / cell_m_));
         cx <= static_cast<int64_t>(std::floor(x1 / cell_m_)); ++cx) {
      for (int64_t cy = static_cast<int64_t>(std::floor(y0 / cell_m_));
           cy <= static_cast<int64_t>(std::floor(y1 / cell_m_)); ++cy) {
        (*cells)[CellKey(cx, cy)].push_back(idx);
      }
    }
  };
  for (int i = 0; i < static_cast<int>(buildings_.size()); ++i) {
    const SimBuilding& b = buildings_[i];
    add_box(&building_cells_, b.x0, b.y0, b.x1, b.y1, i);
  }
  for (int i = 0; i < static_cast<int>(trees_.size()); ++i) {
    const Eigen::Vector3d& t = trees_[i];
    add_box(&tree_cells_, t.x() - t.z(), t.y() - t.z(), t.x() + t.z(), t.y() + t.z(), i);
  }
}

// Steps: raster | (roads -> roofs -> trees and gravel -> spatial hash).
SimWorld::SimWorld(const SimWorldOptions& options) : options_(options) {
  std::string error;
  if (!options_.Check(&error)) throw Error(error, "", "world");
  std::mt19937_64 rng(Mix64(options_.seed * 7919 + 17));
  std::uniform_real_distribution<double> uni(0, 1);
  if (options_.kind != "procedural" && options_.kind != "checkerboard") {
    LoadRaster();
    return;
  }
  if (options_.kind == "checkerboard") return;
  PlaceRoads(rng, uni);
  PlaceRoofs(rng, uni);
  PlaceTreesAndGravel(rng, uni);
  BuildSpatialHash();
  PlaceCars();
  LogInfo("simulate", Str() << "procedural world seed " << options_.seed << ": " << roads_.size()
                            << " roads, " << buildings_.size() << " roofs (" << options_.buildings
                            << " with height), " << trees_.size() << " trees, " << lamps_.size()
                            << " lamps, " << cars_.size() << " cars");
}

SimWorld::~SimWorld() = default;

void SimWorld::RoadInterval(const SimRoad& road, double* s_min, double* s_max) const {
  // Liang-Barsky clip of the centre line against the feature area.
  const Eigen::Vector2d d = road.b - road.a;
  const double len = d.norm();
  double t0 = 0, t1 = 1;
  const double p[4] = {-d.x(), d.x(), -d.y(), d.y()};
  const double q[4] = {road.a.x() - options_.x_min, options_.x_max - road.a.x(),
                       road.a.y() - options_.y_min, options_.y_max - road.a.y()};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0) {
      if (q[i] < 0) t1 = -1;
      continue;
    }
    const double r = q[i] / p[i];
    if (p[i] < 0) t0 = std::max(t0, r);
    else t1 = std::min(t1, r);
  }
  *s_min = t0 * len;
  *s_max = std::max(t0, t1) * len;
}

// Cars: a generator of their own (the world stays the same for any count),
// spread evenly over the roads' inside parts, random lane, speed, colour.
void SimWorld::PlaceCars() {
  if (roads_.empty() || options_.cars == 0) return;
  std::mt19937_64 rng(Mix64(options_.seed * 104729 + 31));
  std::uniform_real_distribution<double> uni(0, 1);
  static const Albedo kPaints[] = {{0.80f, 0.80f, 0.78f}, {0.05f, 0.05f, 0.06f},
                                   {0.60f, 0.06f, 0.05f}, {0.08f, 0.15f, 0.55f},
                                   {0.45f, 0.46f, 0.48f}, {0.70f, 0.55f, 0.10f}};
  for (int i = 0; i < options_.cars; ++i) {
    SimCar car;
    car.road = i % static_cast<int>(roads_.size());
    double s_min, s_max;
    RoadInterval(roads_[car.road], &s_min, &s_max);
    car.s0_m = uni(rng) * std::max(0.0, s_max - s_min);
    car.speed_mps = options_.car_speed_min_mps +
                    uni(rng) * (options_.car_speed_max_mps - options_.car_speed_min_mps);
    car.lane = uni(rng) < 0.5 ? 1 : -1;
    car.length_m = 4.0 + uni(rng) * 1.0;
    car.width_m = 1.7 + uni(rng) * 0.3;
    car.body = kPaints[static_cast<int>(uni(rng) * 6) % 6];
    cars_.push_back(car);
  }
}

std::vector<SimCarPose> SimWorld::CarsAt(double t_s) const {
  std::vector<SimCarPose> poses;
  poses.reserve(cars_.size());
  for (const SimCar& car : cars_) {
    const SimRoad& road = roads_[car.road];
    double s_min, s_max;
    RoadInterval(road, &s_min, &s_max);
    const double span = s_max - s_min;
    if (span <= car.length_m) continue;
    const Eigen::Vector2d dir = (road.b - road.a).normalized();
    const Eigen::Vector2d right(dir.y(), -dir.x());
    double s = std::fmod(car.s0_m + car.speed_mps * t_s, span);
    if (s < 0) s += span;
    if (car.lane < 0) s = span - s;
    SimCarPose p;
    p.heading = car.lane > 0 ? dir : Eigen::Vector2d(-dir);
    p.centre = road.a + dir * (s_min + s) + right * (car.lane * 0.25 * road.width_m);
    p.car = &car;
    poses.push_back(p);
  }
  return poses;
}

bool SimWorld::CarAlbedoAt(const std::vector<SimCarPose>& poses, double x, double y,
                           Albedo* albedo) {
  for (const SimCarPose& p : poses) {
    const double dx = x - p.centre.x(), dy = y - p.centre.y();
    const double hl = 0.5 * p.car->length_m, hw = 0.5 * p.car->width_m;
    if (dx * dx + dy * dy > hl * hl + hw * hw) continue;
    const double u = dx * p.heading.x() + dy * p.heading.y();   // forwards
    const double v = -dx * p.heading.y() + dy * p.heading.x();  // left
    if (std::abs(u) > hl || std::abs(v) > hw) continue;
    // Texture: dark windscreen and rear window, lighter roof, dark rim.
    const double fu = u / p.car->length_m, fv = std::abs(v) / hw;
    Albedo a = p.car->body;
    if (fv > 0.88) a *= 0.55f;
    else if ((fu > 0.12 && fu < 0.28) || (fu > -0.38 && fu < -0.28)) a = Albedo(0.04f, 0.05f, 0.06f);
    else if (fu >= -0.28 && fu <= 0.12) a = (a * 1.15f).cwiseMin(0.9f);
    *albedo = a;
    return true;
  }
  return false;
}

Albedo SimWorld::AlbedoAt(double x, double y, double footprint_m) const {
  footprint_m = std::max(footprint_m, 1e-3);
  if (options_.kind == "checkerboard") {
    const double s = options_.checker_size_m;
    // Signed distance to the nearest square edge gives an antialiased edge.
    const double u = x / s, v = y / s;
    const bool odd =
        (static_cast<int64_t>(std::floor(u)) + static_cast<int64_t>(std::floor(v))) & 1;
    const double du = std::abs(u - std::round(u)) * s;
    const double dv = std::abs(v - std::round(v)) * s;
    const double d = std::min(du, dv);
    const float cov = std::clamp(static_cast<float>(d / footprint_m + 0.5), 0.f, 1.f);
    const float val = odd ? 0.9f : 0.05f;
    const float other = odd ? 0.05f : 0.9f;
    const float a = cov * val + (1 - cov) * 0.5f * (val + other);
    return Albedo(a, a, a);
  }
  if (raster_) {
    const Raster& r = *raster_;
    const double X = x + raster_origin_.x(), Y = y + raster_origin_.y();
    const double col = (X - r.gt[0]) / r.gt[1] - 0.5;
    const double row = (Y - r.gt[3]) / r.gt[5] - 0.5;
    const int c0 = static_cast<int>(std::floor(col)), r0 = static_cast<int>(std::floor(row));
    if (c0 < 0 || r0 < 0 || c0 + 1 >= r.linear.cols || r0 + 1 >= r.linear.rows) {
      return ProceduralAlbedo(x, y, footprint_m);
    }
    const float fc = static_cast<float>(col - c0), fr = static_cast<float>(row - r0);
    const cv::Vec3f a = r.linear.at<cv::Vec3f>(r0, c0), b = r.linear.at<cv::Vec3f>(r0, c0 + 1);
    const cv::Vec3f c = r.linear.at<cv::Vec3f>(r0 + 1, c0),
                    d = r.linear.at<cv::Vec3f>(r0 + 1, c0 + 1);
    const cv::Vec3f v = (a * (1 - fc) + b * fc) * (1 - fr) + (c * (1 - fc) + d * fc) * fr;
    // Procedural detail below the raster resolution (multiplicative).
    const float detail = 1.0f + 0.25f * Fbm(x, y, r.pixel_m, 0.01, footprint_m, options_.seed + 77);
    return Albedo(v[0], v[1], v[2]) * detail;
  }
  return ProceduralAlbedo(x, y, footprint_m);
}

Albedo SimWorld::ProceduralAlbedo(double x, double y, double fp) const {
  const uint64_t s = options_.seed * 1000003ULL;
  // Grass: lush to dry by a 30 m noise, brightness detail from 2 m to 1 cm.
  const float dry = SmoothStep(-0.4f, 0.6f, Fbm(x, y, 40, 5, fp, s + 1));
  Albedo col = Lerp(Albedo(0.06f, 0.13f, 0.04f), Albedo(0.17f, 0.18f, 0.08f), dry);
  // Grass clumps and their shadows: strong contrast from 2 m down to 1 cm
  // (what makes a real lawn fire events at any GSD).
  const float grass_detail = Fbm(x, y, 2.0, 0.01, fp, s + 2, 0.75f);
  col *= std::max(0.15f, 1.0f + 0.6f * grass_detail);
  // Mown stripes (lawn) in part of the area.
  const float stripe = 0.5f + 0.5f * static_cast<float>(std::sin((x * 0.8 + y * 0.6) / 1.5));
  col *= 1.0f + 0.08f * (stripe - 0.5f) * (fp < 0.8 ? 1.f : 0.f);
  // Bare soil patches.
  const float soil = SmoothStep(0.35f, 0.5f, Fbm(x, y, 25, 3, fp, s + 3));
  if (soil > 0) {
    const Albedo soil_col =
        Albedo(0.22f, 0.16f, 0.11f) * (1.0f + 0.3f * Fbm(x, y, 1.0, 0.01, fp, s + 4));
    col = Lerp(col, soil_col, soil);
  }
  const Eigen::Vector2d p(x, y);
  // Gravel.
  for (const Eigen::Vector3d& g : gravel_) {
    const double d = std::hypot(x - g.x(), y - g.y());
    if (d > g.z() + 2) continue;
    const double edge = d - g.z() * (1 + 0.2 * Fbm(x, y, 4, 1, fp, s + 5));
    const float cov = Coverage(edge, std::max(fp, 0.3));
    if (cov <= 0) continue;
    const float grain = Fbm(x, y, 0.2, 0.01, fp, s + 6, 0.8f);
    col = Lerp(col, Albedo(0.33f, 0.31f, 0.27f) * (1.0f + 0.45f * grain), cov);
  }
  // Trees: dark canopies with leaf clumps and a shadowed rim.
  const int64_t cx = static_cast<int64_t>(std::floor(x / cell_m_));
  const int64_t cy = static_cast<int64_t>(std::floor(y / cell_m_));
  if (auto it = tree_cells_.find(CellKey(cx, cy)); it != tree_cells_.end()) {
    for (int idx : it->second) {
      const Eigen::Vector3d& t = trees_[idx];
      const double d = std::hypot(x - t.x(), y - t.y());
      if (d > t.z() * 1.3) continue;
      const double edge = d - t.z() * (1 + 0.15 * Fbm(x, y, 1.5, 0.5, fp, s + 7 + idx));
      const float cov = Coverage(edge, std::max(fp, 0.1));
      if (cov <= 0) continue;
      const float clumps = Fbm(x, y, 0.8, 0.02, fp, s + 8, 0.65f);
      const float rim = static_cast<float>(std::clamp(d / t.z(), 0.0, 1.0));
      Albedo tree =
          Albedo(0.035f, 0.085f, 0.03f) * (1.0f + 0.5f * clumps) * (1.0f - 0.4f * rim * rim);
      col = Lerp(col, tree, cov);
    }
  }
  // Roads: asphalt with lane marks.
  for (const SimRoad& r : roads_) {
    double along;
    const double d = DistToSegment(p, r.a, r.b, &along);
    const double half = 0.5 * r.width_m;
    if (d > half + 1) continue;
    const float cov = Coverage(d - half, fp);
    if (cov <= 0) continue;
    Albedo asphalt =
        Albedo(0.075f, 0.075f, 0.08f) * (1.0f + 0.25f * Fbm(x, y, 3.0, 0.01, fp, s + 9, 0.7f));
    // Centre dashes: 3 m marks, 6 m gaps, 15 cm wide; edge lines 12 cm.
    const double dash_phase = std::fmod(along, 9.0);
    const double dash_d =
        std::max(std::abs(d) - 0.075, std::max(0.0, std::max(-dash_phase, dash_phase - 3.0)));
    const float dash = Coverage(dash_d, fp);
    const float edge_line = Coverage(std::abs(d - (half - 0.35)) - 0.06, fp);
    const float mark = std::max(dash, edge_line);
    asphalt = Lerp(asphalt, Albedo(0.75f, 0.75f, 0.72f), mark * 0.95f);
    // Parked cars: 4.5 x 1.8 m in the right lane, every ~23-40 m.
    const double slot = 31.0;
    const double car_idx = std::floor(along / slot);
    const uint64_t car_hash = Mix64(static_cast<uint64_t>(car_idx + 1e6) * 977 + s);
    if ((car_hash & 3) != 0) {
      const double centre = car_idx * slot + 5 + (car_hash >> 8) % 17;
      const double lane = 0.25 * r.width_m;
      const Eigen::Vector2d dir = (r.b - r.a).normalized();
      const double side = (p - r.a).x() * -dir.y() + (p - r.a).y() * dir.x();
      const double cd = std::max(std::abs(along - centre) - 2.25, std::abs(side + lane) - 0.9);
      const float car = Coverage(cd, fp);
      if (car > 0) {
        static const Albedo kCarColours[6] = {{0.6f, 0.6f, 0.62f},   {0.05f, 0.05f, 0.06f},
                                              {0.5f, 0.06f, 0.05f},  {0.08f, 0.15f, 0.4f},
                                              {0.75f, 0.75f, 0.75f}, {0.3f, 0.3f, 0.32f}};
        Albedo body = kCarColours[(car_hash >> 20) % 6];
        // Dark windscreen and rear window.
        const double u = along - centre;
        if (std::abs(u) > 0.6 && std::abs(u) < 1.3 && std::abs(side + lane) < 0.75) {
          body = Albedo(0.03f, 0.035f, 0.04f);
        }
        asphalt = Lerp(asphalt, body, car);
      }
    }
    col = Lerp(col, asphalt, cov);
  }
  // Roofs / pads.
  if (auto it = building_cells_.find(CellKey(cx, cy)); it != building_cells_.end()) {
    for (int idx : it->second) {
      const SimBuilding& b = buildings_[idx];
      const double dx = std::max(b.x0 - x, x - b.x1);
      const double dy = std::max(b.y0 - y, y - b.y1);
      const double sd = std::max(dx, dy);  // signed distance to the rectangle (inside < 0)
      const float cov = Coverage(sd, fp);
      if (cov <= 0) continue;
      // Corrugation / tile rows every 0.3 m, a darker parapet.
      const float rows = 0.5f + 0.5f * static_cast<float>(std::sin(2 * M_PI * (y - b.y0) / 0.3));
      const float rows_w = fp < 0.15 ? 1.f : 0.f;
      Albedo roof = b.roof * (1.0f + 0.12f * Fbm(x, y, 2.0, 0.01, fp, s + 10 + idx)) *
                    (1.0f + 0.15f * rows_w * (rows - 0.5f));
      const float parapet = Coverage(-sd - 0.4, fp);  // 1 inside, 0 on the rim
      roof *= 0.7f + 0.3f * parapet;
      col = Lerp(col, roof, cov);
    }
  }
  return col.cwiseMax(0.005f).cwiseMin(1.0f);
}

double SimWorld::HeightAt(double x, double y) const {
  if (options_.kind != "procedural") return 0;
  const int64_t cx = static_cast<int64_t>(std::floor(x / cell_m_));
  const int64_t cy = static_cast<int64_t>(std::floor(y / cell_m_));
  auto it = building_cells_.find(CellKey(cx, cy));
  if (it == building_cells_.end()) return 0;
  double h = 0;
  for (int idx : it->second) {
    const SimBuilding& b = buildings_[idx];
    if (x >= b.x0 && x <= b.x1 && y >= b.y0 && y <= b.y1) h = std::max(h, b.height_m);
  }
  return h;
}

bool SimWorld::Intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, Eigen::Vector3d* hit,
                         int* surface) const {
  if (d.z() >= -1e-9) return false;
  const double t_ground = -o.z() / d.z();
  *hit = o + t_ground * d;
  *surface = -1;
  if (options_.buildings <= 0 || buildings_.empty()) return t_ground > 0;
  // Candidate buildings: cells under the ray between z = 15 m and the ground.
  const double t_top = std::max(0.0, (15.0 - o.z()) / d.z());
  const Eigen::Vector3d top = o + t_top * d;
  const double x0 = std::min(top.x(), hit->x()), x1 = std::max(top.x(), hit->x());
  const double y0 = std::min(top.y(), hit->y()), y1 = std::max(top.y(), hit->y());
  double best_t = t_ground;
  for (int64_t cx = static_cast<int64_t>(std::floor(x0 / cell_m_));
       cx <= static_cast<int64_t>(std::floor(x1 / cell_m_)); ++cx) {
    for (int64_t cy = static_cast<int64_t>(std::floor(y0 / cell_m_));
         cy <= static_cast<int64_t>(std::floor(y1 / cell_m_)); ++cy) {
      auto it = building_cells_.find(CellKey(cx, cy));
      if (it == building_cells_.end()) continue;
      for (int idx : it->second) {
        const SimBuilding& b = buildings_[idx];
        if (b.height_m <= 0) continue;
        // Slab test against the box [x0,x1]x[y0,y1]x[0,h].
        double tmin = 0, tmax = best_t;
        const double lo[3] = {b.x0, b.y0, 0}, hi[3] = {b.x1, b.y1, b.height_m};
        int axis = -1;
        bool miss = false;
        for (int k = 0; k < 3 && !miss; ++k) {
          if (std::abs(d[k]) < 1e-12) {
            if (o[k] < lo[k] || o[k] > hi[k]) miss = true;
            continue;
          }
          double ta = (lo[k] - o[k]) / d[k], tb = (hi[k] - o[k]) / d[k];
          if (ta > tb) std::swap(ta, tb);
          if (ta > tmin) {
            tmin = ta;
            axis = k;
          }
          tmax = std::min(tmax, tb);
          if (tmin > tmax) miss = true;
        }
        if (miss || tmin >= best_t || axis < 0) continue;
        best_t = tmin;
        *surface = axis == 2 ? idx : -2 - idx;
      }
    }
  }
  *hit = o + best_t * d;
  return best_t > 0;
}

float SimWorld::GlareAt(double x, double y) const {
  if (options_.kind != "procedural") {
    // Raster / checkerboard: glare where a low-frequency noise peaks.
    return SmoothStep(0.55f, 0.7f, Fbm(x, y, 30, 8, 1, options_.seed + 99));
  }
  float g = 0;
  const int64_t cx = static_cast<int64_t>(std::floor(x / cell_m_));
  const int64_t cy = static_cast<int64_t>(std::floor(y / cell_m_));
  if (auto it = building_cells_.find(CellKey(cx, cy)); it != building_cells_.end()) {
    for (int idx : it->second) {
      const SimBuilding& b = buildings_[idx];
      if (b.glare && x >= b.x0 && x <= b.x1 && y >= b.y0 && y <= b.y1) g = 1;
    }
  }
  // Wet pavement: patches on the roads.
  const Eigen::Vector2d p(x, y);
  for (const SimRoad& r : roads_) {
    double along;
    if (DistToSegment(p, r.a, r.b, &along) < 0.5 * r.width_m) {
      g = std::max(g, SmoothStep(0.3f, 0.5f, Fbm(x, y, 12, 3, 1, options_.seed + 98)));
    }
  }
  return g;
}

Eigen::Vector3f RadianceAt(const SimWorld& world, SimLight light, double x, double y,
                           double footprint_m, int surface) {
  (void)footprint_m;
  (void)surface;
  switch (light) {
    case SimLight::kDay:
      return Eigen::Vector3f(1.0f, 1.0f, 1.0f);
    case SimLight::kHdr: {
      // Glare: 40x brighter than a white surface in daylight.
      const float g = world.GlareAt(x, y);
      return Eigen::Vector3f::Constant(1.0f + 40.0f * g);
    }
    case SimLight::kDusk:
      return Eigen::Vector3f(0.030f, 0.026f, 0.022f);
    case SimLight::kNight: {
      // Moonlight/sky glow plus sodium-like lamps (Gaussian pools, sigma 5 m).
      // Moonlight ~1/2500 of daylight; lamps 1/40 of daylight at their foot.
      Eigen::Vector3f e(0.00040f, 0.00043f, 0.00052f);
      for (const Eigen::Vector2d& l : world.lamps()) {
        const double d2 = (l.x() - x) * (l.x() - x) + (l.y() - y) * (l.y() - y);
        if (d2 > 400) continue;
        const float k = static_cast<float>(0.025 * std::exp(-d2 / (2 * 25.0)));
        e += k * Eigen::Vector3f(1.0f, 0.75f, 0.45f);
      }
      return e;
    }
  }
  return Eigen::Vector3f::Ones();
}

// ---- texture cache ----------------------------------------------------------

namespace {
uint64_t NextCacheId() {
  static std::atomic<uint64_t> next{1};
  return next++;
}
}  // namespace

namespace {
constexpr float kLogMin = -16.2f, kLogRange = 20.0f;
inline uint16_t EncodeLog(float v) {
  const float l = std::log(std::max(v, 1e-7f));
  return static_cast<uint16_t>(
      std::clamp((l - kLogMin) / kLogRange * 65535.f + 0.5f, 0.f, 65535.f));
}
// Decoding table: 65536 floats.
const std::vector<float>& DecodeTable() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (int i = 0; i < 65536; ++i) t[i] = std::exp(kLogMin + kLogRange * i / 65535.f);
    return t;
  }();
  return table;
}
}  // namespace

SimTextureCache::SimTextureCache(Field field, double base_texel_m, int max_tiles)
    : field_(std::move(field)),
      id_(NextCacheId()),
      base_texel_m_(base_texel_m),
      max_tiles_(max_tiles) {
  EVORTHO_CHECK(base_texel_m > 0 && max_tiles > 16);
}

std::shared_ptr<const SimTextureCache::Tile> SimTextureCache::GetTile(int level, int64_t tx,
                                                                      int64_t ty) const {
  const uint64_t key = (static_cast<uint64_t>(level) << 58) ^
                       ((static_cast<uint64_t>(tx) & 0x1fffffffULL) << 29) ^
                       (static_cast<uint64_t>(ty) & 0x1fffffffULL);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = tiles_.find(key);
    if (it != tiles_.end()) {
      it->second.second = ++clock_;
      return it->second.first;
    }
  }
  auto tile = std::make_shared<Tile>();
  tile->rgb.resize(kTile * kTile * 3);
  const double s = base_texel_m_ * std::ldexp(1.0, level);
  for (int j = 0; j < kTile; ++j) {
    for (int i = 0; i < kTile; ++i) {
      const double x = ((tx * kTile + i) + 0.5) * s;
      const double y = ((ty * kTile + j) + 0.5) * s;
      const Eigen::Vector3f a = field_(x, y, s);
      uint16_t* px = &tile->rgb[(j * kTile + i) * 3];
      for (int k = 0; k < 3; ++k) px[k] = EncodeLog(a[k]);
    }
  }
  std::lock_guard<std::mutex> lock(mutex_);
  auto [it, inserted] = tiles_.emplace(key, std::make_pair(tile, ++clock_));
  if (!inserted) return it->second.first;
  if (tiles_.size() > max_tiles_) {
    // Evict the least recently used quarter.
    std::vector<uint64_t> stamps;
    stamps.reserve(tiles_.size());
    for (const auto& kv : tiles_) stamps.push_back(kv.second.second);
    std::nth_element(stamps.begin(), stamps.begin() + stamps.size() / 4, stamps.end());
    const uint64_t cut = stamps[stamps.size() / 4];
    for (auto i = tiles_.begin(); i != tiles_.end();) {
      if (i->second.second < cut && i->first != key) {
        i = tiles_.erase(i);
      } else {
        ++i;
      }
    }
  }
  return tile;
}

Albedo SimTextureCache::Sample(double x, double y, double footprint_m) const {
  int level = 0;
  if (footprint_m > base_texel_m_) {
    level = std::clamp(static_cast<int>(std::floor(std::log2(footprint_m / base_texel_m_))), 0, 24);
  }
  const double s = base_texel_m_ * std::ldexp(1.0, level);
  const double u = x / s - 0.5, v = y / s - 0.5;
  const double fu = std::floor(u), fv = std::floor(v);
  const int64_t i0 = static_cast<int64_t>(fu), j0 = static_cast<int64_t>(fv);
  const float wu = static_cast<float>(u - fu), wv = static_cast<float>(v - fv);
  // Per-thread memo of the last tile used.
  struct Memo {
    uint64_t owner = 0;
    int level = -1;
    int64_t tx = 0, ty = 0;
    std::shared_ptr<const Tile> tile;
  };
  thread_local Memo memo;
  const std::vector<float>& table = DecodeTable();
  auto texel = [&](int64_t i, int64_t j) {
    const int64_t tx = i >= 0 ? i / kTile : -((-i - 1) / kTile) - 1;
    const int64_t ty = j >= 0 ? j / kTile : -((-j - 1) / kTile) - 1;
    if (memo.owner != id_ || memo.level != level || memo.tx != tx || memo.ty != ty) {
      memo.tile = GetTile(level, tx, ty);
      memo.owner = id_;
      memo.level = level;
      memo.tx = tx;
      memo.ty = ty;
    }
    const int li = static_cast<int>(i - tx * kTile), lj = static_cast<int>(j - ty * kTile);
    const uint16_t* p = &memo.tile->rgb[(lj * kTile + li) * 3];
    return Eigen::Vector3f(table[p[0]], table[p[1]], table[p[2]]);
  };
  const Eigen::Vector3f a = texel(i0, j0), b = texel(i0 + 1, j0);
  const Eigen::Vector3f c = texel(i0, j0 + 1), d = texel(i0 + 1, j0 + 1);
  const Eigen::Vector3f val = (a * (1 - wu) + b * wu) * (1 - wv) + (c * (1 - wu) + d * wu) * wv;
  return val;
}

}  // namespace evortho
