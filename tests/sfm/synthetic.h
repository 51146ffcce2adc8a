// Synthetic SfM scenes with exact truth: a textured ground plane seen by
// nadir-ish cameras along a lawnmower pattern. Images are rendered exactly
// by the plane homography, so a pipeline run on them can be checked
// against the true poses.
#pragma once

#include <random>
#include <vector>

#include <opencv2/core.hpp>

#include "core/scene.h"
#include "sfm/bundle_adjustment.h"
#include "sfm/features.h"
#include "sfm/tracks.h"

namespace evortho::testing {

struct SyntheticSurvey {
  int strips = 2;
  int per_strip = 6;
  double height_m = 40;
  double spacing_m = 8;     // along-strip
  double strip_gap_m = 14;  // across
  double tilt_deg = 2;      // random tilt (uniform +-)
  int width = 480, height = 360;
  double hfov_deg = 60;
  double texture_m = 90;  // square texture extent on the ground
  int texture_px = 2048;
  uint32_t seed = 7;
  // > 0: the ground texture is one tile of this size (texture px) repeated,
  // a heavily repetitive ground (crop rows, plot grids).
  int tile_px = 0;
  // Strip rendered from another texture (seed + 1): it matches no other
  // strip, a separate component on a line (-1 = none).
  int foreign_strip = -1;
  // Image (0-based) pitched forward by oblique_deg more than the others.
  int oblique_image = -1;
  double oblique_deg = 0;
};

// The texture ground truth (8-bit gray) used by RenderSurvey.
cv::Mat MakeTexture(int size_px, uint32_t seed);

// Scene with cameras, true poses (pose_source kNone: the truth is in
// `truth`), GNSS priors = true centres, and in-memory rendered pixels.
Scene RenderSurvey(const SyntheticSurvey& survey, std::vector<Rigid3d>* truth);

// Blurs (sigma, px) and adds Gaussian noise (sigma, grey levels; seeded) to
// an 8-bit image: a weak exposure whose matches drown among junk.
void DegradeImage(double blur_px, double noise_sigma, uint32_t seed, cv::Mat* image);

// Scene with one image per pose (cam_from_world; times_s the image times),
// rendered from the survey's texture on the ground z = 0 (its size, field
// of view, texture and seed; not its layout). GNSS priors = true centres.
Scene RenderPoses(const SyntheticSurvey& survey, const std::vector<Rigid3d>& cam_from_world,
                  const std::vector<double>& times_s);

// A random 3D point cloud with relief seen by the scene's true poses:
// observations (noise-free) for bundle-adjustment tests.
void MakeObservations(const Scene& scene, int num_points, double relief_m, uint32_t seed,
                      std::vector<Eigen::Vector3d>* points,
                      std::vector<BaObservation>* observations);

// Features (one keypoint per observation, at its pixel) and one track per
// point, from observations such as MakeObservations gives.
void MakeTracks(size_t num_images, size_t num_points,
                const std::vector<BaObservation>& observations,
                std::vector<ImageFeatures>* features, std::vector<Track>* tracks);

// A scene with the survey's cameras at their true poses (pose_source
// kDirect, GNSS priors = true centres; no pixels), its points and their
// observations: for the tests of the SfM stages.
struct StageFixture {
  Scene scene;
  std::vector<Rigid3d> truth;
  std::vector<Eigen::Vector3d> points;
  std::vector<BaObservation> observations;
  std::vector<ImageFeatures> features;
  std::vector<Track> tracks;
};
StageFixture MakeStageFixture(const SyntheticSurvey& survey, int num_points, double relief_m,
                              uint32_t seed);

}  // namespace evortho::testing
