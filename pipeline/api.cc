#include "pipeline/evortho.h"

namespace evortho {

const char* Version() { return EVORTHO_VERSION_STRING; }

BuildSummary BuildMosaicFromFrames(const BuildOptions& options, const Camera& camera,
                                   const std::vector<Frame>& frames,
                                   const std::string& output_path) {
  std::string why;
  if (!camera.IsValid(&why)) throw Error(why, "", "camera");
  if (frames.empty()) throw Error("no frames given", "", "frames");
  Scene scene;
  Camera cam = camera;
  cam.camera_id = 1;
  scene.cameras[1] = cam;
  double lat = 0, lon = 0, alt_min = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    const std::string where =
        "frame " + std::to_string(i) + (f.name.empty() ? "" : " (" + f.name + ")");
    if (f.image.empty()) throw Error("empty image", where, "image");
    if (f.image.cols != cam.width || f.image.rows != cam.height)
      throw Error("image size differs from the camera resolution", where, "image");
    if (f.image.depth() != CV_8U && f.image.depth() != CV_16U)
      throw Error("image must be 8- or 16-bit", where, "image");
    CheckGeodetic(f.gnss, where);
    lat += f.gnss.lat_deg;
    lon += f.gnss.lon_deg;
    alt_min = std::min(alt_min, f.gnss.alt_m);
  }
  scene.site = SiteFrame(Geodetic{lat / frames.size(), lon / frames.size(), alt_min});
  for (size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    Image im;
    im.image_id = static_cast<int>(i) + 1;
    im.camera_id = 1;
    im.name = f.name.empty() ? "frame_" + std::to_string(i) : f.name;
    im.t_s = f.t_s;
    im.pixels = f.image;
    im.prior.valid = true;
    im.prior.geodetic = f.gnss;
    im.prior.position_in_world = scene.site.EnuFromGeodetic(f.gnss);
    im.prior.sigma_m = Eigen::Vector3d(f.h_acc_m, f.h_acc_m, f.v_acc_m);
    im.attitude = f.attitude;
    scene.images.push_back(std::move(im));
  }
  return BuildMosaicFromScene(options, std::move(scene), output_path);
}

BuildSummary BuildMosaic(const CallContext& context, const BuildOptions& options,
                         const std::string& frames_dir, const std::string& output_path) {
  const ScopedCallContext scoped(context);
  return BuildMosaic(options, frames_dir, output_path);
}

BuildSummary BuildMosaicFromScene(const CallContext& context, const BuildOptions& options,
                                  Scene scene, const std::string& output_path, Scene* final_scene) {
  const ScopedCallContext scoped(context);
  return BuildMosaicFromScene(options, std::move(scene), output_path, final_scene);
}

BuildSummary BuildMosaicFromFrames(const CallContext& context, const BuildOptions& options,
                                   const Camera& camera, const std::vector<Frame>& frames,
                                   const std::string& output_path) {
  const ScopedCallContext scoped(context);
  return BuildMosaicFromFrames(options, camera, frames, output_path);
}

PrepareSummary Prepare(const CallContext& context, const PrepareOptions& options,
                       Recording& recording, const std::string& out_dir) {
  const ScopedCallContext scoped(context);
  return Prepare(options, recording, out_dir);
}

PrepareSummary Prepare(const CallContext& context, const PrepareOptions& options,
                       const std::string& recording_path, const std::string& out_dir) {
  const ScopedCallContext scoped(context);
  return Prepare(options, recording_path, out_dir);
}

}  // namespace evortho
