#include "ortho/pipeline.h"

#include "core/error.h"
#include "core/logging.h"

namespace evortho {

bool BuildOptions::Check(std::string* error) const {
  if (!direct.Check(error)) return false;
  if (!ortho.Check(error)) return false;
  return true;
}

BuildSummary BuildMosaicFromScene(const BuildOptions& options, Scene scene,
                                  const std::string& output_path) {
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "build options");
  Timer timer;
  BuildSummary summary;

  // 1. Direct georeferencing: always, as fallback and SfM initialisation.
  summary.direct = DirectGeoreference(options.direct, &scene);
  summary.mode_used = "direct";

  // 2. Structure from motion (next stage, wired when available).
  if (options.mode == BuildMode::kSfm) {
    LogWarning("build", "structure from motion is not available in this build; using direct georeferencing");
  }

  // 3. Orthomosaic.
  summary.ortho = BuildOrthomosaic(options.ortho, scene, output_path);
  summary.seconds = timer.ElapsedSeconds();
  summary.peak_rss_bytes = PeakRssBytes();
  return summary;
}

BuildSummary BuildMosaic(const BuildOptions& options, const std::string& frames_dir,
                         const std::string& output_path) {
  FramesFolderSummary input;
  Scene scene = LoadFramesFolder(frames_dir, options.input, &input);
  BuildSummary summary = BuildMosaicFromScene(options, std::move(scene), output_path);
  summary.input = input;
  return summary;
}

}  // namespace evortho
