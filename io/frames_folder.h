// The frames-folder input contract (docs/formats.md): images + optional
// frames.csv (file,t) + optional camera.yaml (Kalibr) + positions from
// --gnss (track / per-image / geo.txt), geo.csv or geo.txt in the folder,
// or EXIF GPS. Produces a Scene with GNSS priors in the site's ENU frame.
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"

namespace evortho {

struct FramesFolderOptions {
  // GNSS file (track with t, per-image with file, or geo.txt); empty = look
  // for geo.csv / geo.txt in the folder, then EXIF GPS.
  std::string gnss_path;
  // Kalibr camchain (cam0 used); empty = camera.yaml in the folder, then EXIF.
  std::string camera_path;
  // Corrupt images / images without a position are errors instead of being
  // skipped with a warning.
  bool strict = false;
  // Decode every image fully to detect corrupt files (else header only).
  bool verify_pixels = true;
};

struct FramesFolderSummary {
  int images_found = 0;
  int images_loaded = 0;
  std::vector<std::string> skipped;  // "name: reason"
  std::string position_source;       // "gnss track", "per-image csv", "geo.txt", "exif"
  std::string camera_source;         // "kalibr <file>", "exif"
  double seconds = 0;
};

// Lists the image files of a folder, sorted by name.
std::vector<std::string> ListImageFiles(const std::string& dir);

// Loads the folder. Throws evortho::Error naming the file and field for bad
// input (missing folder, no images, bad CSV, frames outside the GNSS range,
// no positions at all, ...).
Scene LoadFramesFolder(const std::string& dir, const FramesFolderOptions& options,
                       FramesFolderSummary* summary = nullptr);

}  // namespace evortho
