// BuildOrthomosaic step 1: the frames of the mosaic (ortho/ortho_internal.h).
#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "io/exif.h"
#include "io/image_io.h"
#include "ortho/ortho_internal.h"

namespace evortho::ortho_internal {

std::vector<FrameInfo> CollectFrames(const OrthoOptions& options, const Scene& scene,
                                     const Surface& surface, OrthoSummary* out,
                                     std::vector<double>* gsds_out) {
  OrthoSummary& summary = *out;
  std::vector<double>& gsds = *gsds_out;
  // Footprints on the surface's plane, or over the DSM height range, whose
  // extremes bound where rays can land.
  const double plane_up = surface.plane()[0];
  double z_lo = plane_up, z_hi = plane_up;
  if (surface.is_dsm()) {
    double mn, mx;
    cv::Mat h = surface.grid().heights.clone();
    cv::Mat valid = h == h;
    h.setTo(0, ~valid);
    cv::minMaxLoc(h, &mn, &mx, nullptr, nullptr, valid);
    const double off = scene.site.origin().alt_m;
    z_lo = std::min(z_lo, mn - off);
    z_hi = std::max(z_hi, mx - off);
  }
  std::vector<FrameInfo> frames;
  for (int i = 0; i < static_cast<int>(scene.images.size()); ++i) {
    const Image& im = scene.images[i];
    auto cam_it = scene.cameras.find(im.camera_id);
    if (!im.HasPose() || cam_it == scene.cameras.end()) {
      ++summary.num_frames_skipped;
      continue;
    }
    FrameInfo f;
    f.image_index = i;
    f.camera = &cam_it->second;
    f.R = im.cam_from_world.rotation.toRotationMatrix();
    f.t = im.cam_from_world.translation;
    f.center = CenterInWorld(im.cam_from_world);
    if (!f.R.allFinite() || !f.t.allFinite()) {
      ++summary.num_frames_skipped;
      LogWarning("ortho", Str() << im.name << ": non-finite pose, skipped");
      continue;
    }
    std::vector<Eigen::Vector3d> poly;
    for (double z : {z_lo, z_hi}) {
      auto p =
          FootprintOnPlane(*f.camera, im.cam_from_world, z, options.max_footprint_range_factor);
      poly.insert(poly.end(), p.begin(), p.end());
    }
    if (poly.empty()) {
      ++summary.num_frames_skipped;
      LogWarning("ortho", Str() << im.name << ": does not see the ground, skipped");
      continue;
    }
    f.footprint_enu = FootprintOnPlane(*f.camera, im.cam_from_world, plane_up,
                                       options.max_footprint_range_factor);
    for (const auto& p : poly) {
      const Eigen::Vector3d u = scene.site.UtmFromEnu(p);
      f.utm_min = f.utm_min.cwiseMin(u.head<2>());
      f.utm_max = f.utm_max.cwiseMax(u.head<2>());
    }
    const double gsd = GroundSampleDistance(*f.camera, im.cam_from_world, plane_up);
    if (std::isfinite(gsd)) gsds.push_back(gsd);
    const int ch = im.pixels.empty() ? -1 : im.pixels.channels();
    f.channels_hint = ch;
    frames.push_back(f);
  }
  if (frames.empty()) throw Error("no frame with a pose sees the ground: nothing to mosaic");
  return frames;
}

int MosaicChannels(const Scene& scene, const std::vector<FrameInfo>& frames) {
  bool any_colour = false;
  // Colour or gray output: gray only when every input is gray. Reading one
  // header per file would be cheaper; decoding is what the cache does anyway.
  for (auto& f : frames) {
    int ch = f.channels_hint;
    if (ch < 0) {
      const Image& im = scene.images[f.image_index];
      ch = ReadImage(im.path).channels();
    }
    if (ch >= 3) {
      any_colour = true;
      break;
    }
  }
  const int out_ch = any_colour ? 3 : 1;
  return out_ch;
}

int MosaicDepth(const Scene& scene, const std::vector<FrameInfo>& frames) {
  // Headers only (GDAL): the frames are decoded later, one at a time.
  int depth = -1;
  std::string first;
  for (const FrameInfo& f : frames) {
    const Image& im = scene.images[f.image_index];
    const std::string where = im.path.empty() ? im.name : im.path;
    int d = -1;
    if (!im.pixels.empty()) {
      d = im.pixels.depth();
    } else {
      const int bits = ReadExif(im.path).bits_per_sample;
      d = bits == 8 ? CV_8U : bits == 16 ? CV_16U : -1;
    }
    if (d != CV_8U && d != CV_16U)
      throw Error("unsupported pixel depth for a mosaic (8- or 16-bit expected)", where,
                  "bit depth");
    if (depth < 0) {
      depth = d;
      first = where;
    } else if (d != depth) {
      throw Error(Str() << "image is " << (d == CV_16U ? 16 : 8) << "-bit but " << first << " is "
                        << (depth == CV_16U ? 16 : 8)
                        << "-bit: one bit depth per mosaic (convert the frames or build them "
                           "separately)",
                  where, "bit depth");
    }
  }
  return depth < 0 ? CV_8U : depth;
}

}  // namespace evortho::ortho_internal
