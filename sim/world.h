// Simulated worlds for `evortho simulate`: a reflectance (albedo) field on the
// ground plus optional building heights, and the light falling on it.
//
// Frames: the simulation works in a Euclidean frame of ground metres whose
// axes are those of a projected CRS (UTM for the procedural world, the
// raster's CRS for --world FILE) at the origin:
//   x = (easting - origin_easting) / k, y = (northing - origin_northing) / k,
//   z = height - origin_height (z = 0 is the ground), with k the CRS's point
//   scale at the origin (SimScene::grid_scale; UTM 0.9996-1.0010). A raster
//   world keeps its pixels as texture: one raster metre per world metre.
// Everything in the world is a function of (x, y) so that any resolution can
// be generated on demand from the seed; a tile pyramid (SimTextureCache)
// caches band-limited samples for fast rendering.
//
// Procedural texture: value-noise fBm (Perlin, "An image synthesizer",
// SIGGRAPH 1985; Musgrave et al., "Texturing & Modeling") with octaves cut at
// the sampling footprint (band limiting instead of supersampling), plus vector
// features (roads with lane marks, roofs, tree canopies, gravel patches).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace evortho {

// Linear RGB reflectance in [0, 1].
using Albedo = Eigen::Vector3f;

// An axis-aligned building (box) in the grid frame.
struct SimBuilding {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // footprint, metres
  double height_m = 0;                    // roof height above ground
  Albedo roof{0.3f, 0.3f, 0.3f};
  bool glare = false;  // metal/glass roof: specular glare in the hdr light
};

struct SimRoad {
  Eigen::Vector2d a, b;  // centre line end points, metres
  double width_m = 7;
};

// A car: a flat textured rectangle on the ground driving along a road at a
// constant speed in its lane (drive on the right). Where it leaves the
// feature area it re-enters at the other end (outside every view).
struct SimCar {
  int road = 0;
  double s0_m = 0;         // position along the road's inside part at t = 0
  double speed_mps = 10;   // > 0; the lane gives the direction
  int lane = 1;            // +1: from a to b (right of the centre line), -1: back
  double length_m = 4.5, width_m = 1.9;
  Albedo body{0.5f, 0.5f, 0.5f};
};

// Where a car is at one time: centre, unit heading, the car.
struct SimCarPose {
  Eigen::Vector2d centre, heading;
  const SimCar* car = nullptr;
};

// What lies where: vector features generated from the seed over an area.
struct SimWorldOptions {
  // "procedural", "checkerboard" (tests: squares of checker_size_m, black and
  // white, no noise) or a GDAL raster path with a projected CRS.
  std::string kind = "procedural";
  uint64_t seed = 1;
  // Area (grid frame) in which features are placed, metres.
  double x_min = -150, x_max = 150, y_min = -150, y_max = 150;
  // Number of procedural buildings with heights (0: roofs drawn flat only).
  int buildings = 0;
  // Checkerboard square size, metres.
  double checker_size_m = 1.0;
  // Moving cars on the procedural roads (drawn from a generator of their own
  // so that the rest of the world does not change with their number).
  int cars = 0;
  // Car speeds are uniform in [car_speed_min_mps, car_speed_max_mps].
  double car_speed_min_mps = 5, car_speed_max_mps = 15;

  bool Check(std::string* error) const;
};

// The ground reflectance and heights. Thread-safe for concurrent reads.
class SimWorld {
 public:
  // Throws evortho::Error for an unreadable raster / non-projected CRS.
  explicit SimWorld(const SimWorldOptions& options);
  ~SimWorld();

  const SimWorldOptions& options() const { return options_; }

  // Reflectance at ground position (x, y) averaged over a footprint of about
  // `footprint_m` (noise octaves finer than that are left out).
  Albedo AlbedoAt(double x, double y, double footprint_m) const;

  // Height of the surface (ground 0 or a roof), metres.
  double HeightAt(double x, double y) const;

  // Intersects a ray (origin, unit direction, world grid frame) with ground
  // and buildings. Returns false if the ray does not hit (points upwards).
  // On a hit: *hit = point, *roof = building index or -1 (ground/wall -2).
  bool Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, Eigen::Vector3d* hit,
                 int* surface) const;

  // Glare mask in [0, 1] at (x, y): wet pavement / metal roofs that the hdr
  // light makes far brighter than the RGB range.
  float GlareAt(double x, double y) const;

  const std::vector<SimBuilding>& buildings() const { return buildings_; }
  const std::vector<SimRoad>& roads() const { return roads_; }
  const std::vector<SimCar>& cars() const { return cars_; }
  // Every car at time t (s, the flight clock).
  std::vector<SimCarPose> CarsAt(double t_s) const;
  // Reflectance of the car covering ground point (x, y) among `poses`;
  // false where no car is.
  static bool CarAlbedoAt(const std::vector<SimCarPose>& poses, double x, double y, Albedo* albedo);
  // Lamp positions (night light), on the ground.
  const std::vector<Eigen::Vector2d>& lamps() const { return lamps_; }

  // For --world FILE: CRS of the raster (WKT) and grid origin (raster centre,
  // projected coordinates). Empty CRS for procedural worlds.
  const std::string& raster_crs() const { return raster_crs_; }
  Eigen::Vector2d raster_origin() const { return raster_origin_; }

 private:
  struct Raster;
  // Construction steps. The procedural ones draw from one generator, in
  // this order: roads (and lamps), roofs, trees and gravel.
  void LoadRaster();
  void PlaceRoads(std::mt19937_64& rng, std::uniform_real_distribution<double>& uni);
  void PlaceRoofs(std::mt19937_64& rng, std::uniform_real_distribution<double>& uni);
  void PlaceTreesAndGravel(std::mt19937_64& rng, std::uniform_real_distribution<double>& uni);
  void BuildSpatialHash();
  void PlaceCars();
  // Part [s_min, s_max] (m from road.a) of a road inside the feature area.
  void RoadInterval(const SimRoad& road, double* s_min, double* s_max) const;
  // Distance (m) from p to the nearest road edge (< 0 on a road).
  double RoadDistance(const Eigen::Vector2d& p) const;
  Albedo ProceduralAlbedo(double x, double y, double footprint_m) const;
  SimWorldOptions options_;
  std::vector<SimBuilding> buildings_;
  std::vector<SimRoad> roads_;
  std::vector<SimCar> cars_;
  std::vector<Eigen::Vector2d> lamps_;
  std::vector<Eigen::Vector3d> trees_;   // x, y, radius
  std::vector<Eigen::Vector3d> gravel_;  // x, y, radius
  // Spatial hash over features: cell -> indices (buildings, trees).
  double cell_m_ = 10;
  std::unordered_map<int64_t, std::vector<int>> building_cells_;
  std::unordered_map<int64_t, std::vector<int>> tree_cells_;
  std::unique_ptr<Raster> raster_;
  std::string raster_crs_;
  Eigen::Vector2d raster_origin_{0, 0};
};

// Light conditions. Radiance = albedo * irradiance(x, y) (relative units,
// day = 1), with glare for hdr.
enum class SimLight { kDay, kHdr, kDusk, kNight };
SimLight SimLightFromName(const std::string& name);  // throws evortho::Error
std::string SimLightName(SimLight light);

// Linear RGB radiance at a ground point under a light (relative units: a
// white surface in daylight = 1).
Eigen::Vector3f RadianceAt(const SimWorld& world, SimLight light, double x, double y,
                           double footprint_m, int surface);

// Tile pyramid over a field f(x, y, footprint) -> linear RGB (for example
// SimWorld::AlbedoAt times the light): level l has texel size
// base_texel_m * 2^l; tiles are generated on demand (each texel band-limited
// to its size) and evicted by LRU. Sample() picks the finest level whose
// texel is not larger than the footprint and interpolates bilinearly. Values
// are stored log-encoded in 16 bit (relative step 3e-4, range 1e-7..44).
// Thread-safe.
class SimTextureCache {
 public:
  using Field = std::function<Eigen::Vector3f(double x, double y, double footprint_m)>;
  SimTextureCache(Field field, double base_texel_m, int max_tiles = 1500);
  Albedo Sample(double x, double y, double footprint_m) const;
  double base_texel_m() const { return base_texel_m_; }

 private:
  static constexpr int kTile = 128;
  struct Tile {
    std::vector<uint16_t> rgb;  // kTile*kTile*3, log-encoded
  };
  std::shared_ptr<const Tile> GetTile(int level, int64_t tx, int64_t ty) const;
  Field field_;
  uint64_t id_;  // unique per instance (per-thread memo key)
  double base_texel_m_;
  size_t max_tiles_;
  mutable std::mutex mutex_;
  mutable std::unordered_map<uint64_t, std::pair<std::shared_ptr<const Tile>, uint64_t>> tiles_;
  mutable uint64_t clock_ = 0;
};

}  // namespace evortho
