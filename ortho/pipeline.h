// The `build` pipeline: frames folder -> direct georeferencing -> structure
// from motion (unless --mode direct) -> orthomosaic GeoTIFF -> quality report.
// Stages are numbered and skippable, each with its own options and summary.
#pragma once

#include <string>

#include "io/frames_folder.h"
#include "ortho/orthomosaic.h"
#include "sfm/direct_georeferencing.h"

namespace evortho {

enum class BuildMode {
  kDirect,  // GNSS + attitude only (documented fallback)
  kSfm,     // structure from motion seeded by GNSS (default)
};

struct BuildOptions {
  BuildMode mode = BuildMode::kSfm;
  FramesFolderOptions input;
  DirectGeorefOptions direct;
  OrthoOptions ortho;
  // Known poses (file,easting,northing,up,qw,qx,qy,qz or the simulator's
  // truth/poses.csv); skips SfM.
  std::string poses_path;
  // Work folder for caches and the SfM model; empty = <output>.work
  std::string work_dir;

  bool Check(std::string* error) const;
};

struct BuildSummary {
  FramesFolderSummary input;
  DirectGeorefSummary direct;
  OrthoSummary ortho;
  std::string mode_used;   // "direct", "sfm", "given poses"
  std::string sfm_report;  // brief SfM report when it ran
  int images_registered = 0;
  double seconds = 0;
  int64_t peak_rss_bytes = 0;
};

// Builds `output_path` (GeoTIFF) from the frames folder `frames_dir`.
BuildSummary BuildMosaic(const BuildOptions& options, const std::string& frames_dir,
                         const std::string& output_path);

// Same from a scene already in memory (library use: frames with positions).
BuildSummary BuildMosaicFromScene(const BuildOptions& options, Scene scene,
                                  const std::string& output_path);

}  // namespace evortho
