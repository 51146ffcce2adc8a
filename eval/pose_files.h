// Pose evaluation from files, the library side of `evortho eval-poses`: a
// frames folder, the poses a build estimated (WORK/poses.csv) and known
// poses (the simulator's truth/poses.csv, an RTK/INS log) read onto the
// folder's images and compared by EvaluatePoses (eval/pose_evaluation.h).
#pragma once

#include <limits>
#include <string>

#include <nlohmann/json.hpp>

#include "eval/pose_evaluation.h"
#include "io/poses_csv.h"

namespace evortho {

struct PoseFilesOptions {
  // Kalibr camchain; empty = camera.yaml in the folder.
  std::string camera_path;
  // GNSS file; empty = geo.csv/geo.txt in the folder, else EXIF.
  std::string gnss_path;
  // Rows of this sensor in the truth file (simulator: events = cam0,
  // rgb = cam1); empty = all rows.
  std::string truth_sensor;
  // Ground heights in the poses' height datum (m; the build's report.json
  // output.ground_alt_m, the simulator's ground_height_m); both or neither.
  double estimated_ground_alt_m = std::numeric_limits<double>::quiet_NaN();
  double true_ground_alt_m = std::numeric_limits<double>::quiet_NaN();
  PoseEvalOptions eval;
  bool Check(std::string* error) const;
};

struct PoseFilesSummary {
  int num_images = 0;          // images in the frames folder
  ReadPosesSummary estimated;  // rows of the estimated file matched to images
  ReadPosesSummary truth;
  PoseEvalSummary eval;
};

// Reads both pose files onto the images of `frames_dir` and compares them.
// Throws evortho::Error naming the files (and the truth sensor) when they
// cannot be compared.
PoseFilesSummary EvaluatePoseFiles(const PoseFilesOptions& options, const std::string& frames_dir,
                                   const std::string& estimated_path,
                                   const std::string& truth_path);

// The figures and per-image errors: "absolute" always, "after_similarity"
// only when aligned (non-finite figures as null).
nlohmann::json PoseEvalJson(const PoseEvalSummary& summary);

}  // namespace evortho
