#include "sfm/sfm_outputs.h"

#include <filesystem>

#include "io/image_io.h"
#include "io/poses_csv.h"
#include "sfm/model_io.h"

namespace evortho {

void WriteSfmOutputs(const std::string& work_dir, const Scene& scene,
                     const std::vector<ImageFeatures>& features, const std::string& summary_json) {
  std::filesystem::create_directories(work_dir);
  WriteColmapText(scene, &features, work_dir + "/sparse");
  WritePly(scene, work_dir + "/sparse.ply");
  if (scene.site.valid()) WritePosesCsv(scene, work_dir + "/poses.csv");
  const std::string json_path = work_dir + "/sfm_summary.json";
  WriteTextFileAtomic(json_path, summary_json + "\n");
}

}  // namespace evortho
