// Orthomosaic by backward mapping, tile by tile (see orthomosaic.h).
// Backward (output-driven) mapping as in OpenREALM's grid projection and the
// classic differential rectification (Kraus, "Photogrammetry", vol. 1, 7.3).
#include "ortho/orthomosaic.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "io/image_io.h"
#include "ortho/ortho_internal.h"

namespace evortho {

bool OrthoOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  std::string why;
  if (!std::isfinite(resolution_m)) return fail("resolution must be finite");
  if (!dsm.Check(&why)) return fail(why);
  if (!visibility.Check(&why)) return fail(why);
  if (resolution_m > 100) return fail("resolution must be <= 100 m");
  if (resolution_m > 0 && resolution_m < 1e-4)
    return fail("resolution must be >= 0.1 mm (or <= 0 for auto)");
  if (!(oversampling_warn_factor >= 1)) return fail("oversampling_warn_factor must be >= 1");
  if (tile_size < 64 || tile_size % 16 != 0 || tile_size > 4096)
    return fail("tile_size must be a multiple of 16 in [64, 4096]");
  if (cache_mb < 16) return fail("cache_mb must be >= 16");
  if (!(max_footprint_range_factor > 0)) return fail("max_footprint_range_factor must be > 0");
  if (!(extent_margin_m >= 0)) return fail("extent_margin_m must be >= 0");
  if (num_threads < 0) return fail("num_threads must be >= 0");
  if (!plane_fit.Check(&why)) return fail(why);
  if (!blend.Check(&why)) return fail(why);
  if (!exposure.Check(&why)) return fail(why);
  if (!seams.Check(&why)) return fail(why);
  if (!movers.Check(&why)) return fail(why);
  if (!view_gsd.Check(&why)) return fail(why);
  if (blend.mode == BlendMode::kMultiband && tile_size % (1 << blend.levels) != 0)
    return fail("tile_size must be a multiple of 2^blend.levels");
  if (preview_max_px < 16) return fail("preview_max_px must be >= 16");
  if (imposed_grid.valid() &&
      !(imposed_grid.resolution_m >= 1e-4 && imposed_grid.epsg > 0 &&
        std::isfinite(imposed_grid.x0_m) && std::isfinite(imposed_grid.y0_m)))
    return fail("imposed grid: resolution must be >= 0.1 mm, EPSG and origin set");
  GeoTiffWriterOptions g = geotiff;
  g.tile_size = tile_size;
  if (!g.Check(&why)) return fail(why);
  return true;
}

std::string OrthoSummary::BriefReport() const {
  return Str() << width << "x" << height << " px at " << resolution_m << " m/px (EPSG:" << epsg
               << "), " << num_frames_used << " frames, " << num_tiles << " tiles ("
               << num_empty_tiles << " empty), " << frame_reads << " frame reads, surface "
               << surface << ", " << seconds << " s, peak RSS " << peak_rss_bytes / (1 << 20)
               << " MB";
}

double GroundSampleDistance(const Camera& camera, const Rigid3d& cam_from_world,
                            double ground_up_m) {
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  const Eigen::Vector3d c = world_from_cam.translation;
  const Eigen::Vector3d axis = world_from_cam.rotation * Eigen::Vector3d(0, 0, 1);
  if (!(axis.z() < -1e-6)) return std::numeric_limits<double>::quiet_NaN();
  const double range = (ground_up_m - c.z()) / axis.z();
  if (!(range > 0)) return std::numeric_limits<double>::quiet_NaN();
  // Footprint of one pixel on a plane seen at an angle: range / f / cos.
  const double cos_incidence = -axis.z();
  return range / (0.5 * (camera.fx + camera.fy)) / std::sqrt(cos_incidence);
}

namespace ortho_internal {

// ---------------------------------------------------------------- grid

Eigen::Vector2d OrthoGrid::UtmOfPixel(double col, double row) const {
  return Eigen::Vector2d(x0 + (col + 0.5) * res, y0 - (row + 0.5) * res);
}

Eigen::Vector2d OrthoGrid::PixelOfUtm(double e, double n) const {
  return Eigen::Vector2d((e - x0) / res - 0.5, (y0 - n) / res - 0.5);
}

void OrthoGrid::EnuField(const cv::Rect& region, cv::Mat* x, cv::Mat* y, cv::Mat* z_ref) const {
  // Nodes at global pixel coordinates multiple of kNodeStep, so that every
  // tiling interpolates from the same nodes (tile-border invariance).
  const int s = kNodeStep;
  const int n0c = FloorDiv(region.x, s), n0r = FloorDiv(region.y, s);
  const int n1c = FloorDiv(region.x + region.width - 1, s) + 1;
  const int n1r = FloorDiv(region.y + region.height - 1, s) + 1;
  const int nc = n1c - n0c + 1, nr = n1r - n0r + 1;
  cv::Mat nx(nr, nc, CV_64F), ny(nr, nc, CV_64F), nz(nr, nc, CV_64F);
  for (int j = 0; j < nr; ++j)
    for (int i = 0; i < nc; ++i) {
      const Eigen::Vector2d en = UtmOfPixel((n0c + i) * s, (n0r + j) * s);
      const Eigen::Vector3d enu = site.EnuFromUtm(Eigen::Vector3d(en.x(), en.y(), h_ref));
      nx.at<double>(j, i) = enu.x();
      ny.at<double>(j, i) = enu.y();
      nz.at<double>(j, i) = enu.z();
    }
  x->create(region.size(), CV_64F);
  y->create(region.size(), CV_64F);
  z_ref->create(region.size(), CV_64F);
  for (int r = 0; r < region.height; ++r) {
    const int gr = region.y + r;
    const int j = FloorDiv(gr, s) - n0r;
    const double fv = (gr - (j + n0r) * s) / static_cast<double>(s);
    double* px = x->ptr<double>(r);
    double* py = y->ptr<double>(r);
    double* pz = z_ref->ptr<double>(r);
    for (int c = 0; c < region.width; ++c) {
      const int gc = region.x + c;
      const int i = FloorDiv(gc, s) - n0c;
      const double fu = (gc - (i + n0c) * s) / static_cast<double>(s);
      auto lerp = [&](const cv::Mat& m) {
        return (1 - fv) * ((1 - fu) * m.at<double>(j, i) + fu * m.at<double>(j, i + 1)) +
               fv * ((1 - fu) * m.at<double>(j + 1, i) + fu * m.at<double>(j + 1, i + 1));
      };
      px[c] = lerp(nx);
      py[c] = lerp(ny);
      pz[c] = lerp(nz);
    }
  }
}

// ---------------------------------------------------------------- cache

ImageCache::ImageCache(const Scene& scene, const std::vector<FrameInfo>& frames, int out_channels,
                       int64_t budget_bytes, int out_depth)
    : scene_(scene),
      frames_(frames),
      out_channels_(out_channels),
      budget_bytes_(budget_bytes),
      out_depth_(out_depth) {}

std::shared_ptr<const cv::Mat> ImageCache::Get(int frame) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = entries_.find(frame);
    if (it != entries_.end()) {
      it->second.last_use = ++clock_;
      return it->second.image;
    }
  }
  // Decode outside the lock (several threads may decode different frames).
  const Image& im = scene_.images[frames_[frame].image_index];
  cv::Mat raw = im.pixels.empty() ? ReadImage(im.path) : im.pixels;
  auto img = std::make_shared<cv::Mat>(ConvertForMosaic(raw, out_channels_, im.path));
  if (img->depth() != out_depth_)
    throw Error(Str() << "image is " << (img->depth() == CV_16U ? 16 : 8)
                      << "-bit but the mosaic is " << (out_depth_ == CV_16U ? 16 : 8)
                      << "-bit (one bit depth per mosaic)",
                im.path.empty() ? im.name : im.path, "bit depth");
  const Camera& cam = *frames_[frame].camera;
  if (img->cols != cam.width || img->rows != cam.height)
    throw Error(Str() << "image is " << img->cols << "x" << img->rows << " but its camera says "
                      << cam.width << "x" << cam.height,
                im.path.empty() ? im.name : im.path, "resolution");
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = entries_.find(frame);
  if (it != entries_.end()) return it->second.image;  // raced: keep first
  ++reads_;
  const int64_t bytes = static_cast<int64_t>(img->total() * img->elemSize());
  entries_[frame] = Entry{img, ++clock_, bytes};
  used_bytes_ += bytes;
  while (used_bytes_ > budget_bytes_ && entries_.size() > 1) {
    auto oldest = entries_.end();
    for (auto e = entries_.begin(); e != entries_.end(); ++e)
      if (e->first != frame &&
          (oldest == entries_.end() || e->second.last_use < oldest->second.last_use))
        oldest = e;
    if (oldest == entries_.end()) break;
    used_bytes_ -= oldest->second.bytes;
    entries_.erase(oldest);  // users holding the shared_ptr keep it alive
  }
  return img;
}

int64_t ImageCache::reads() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return reads_;
}

cv::Mat ConvertForMosaic(const cv::Mat& raw, int out_channels, const std::string& path) {
  cv::Mat img = raw;
  if (img.depth() != CV_8U && img.depth() != CV_16U)
    throw Error("unsupported pixel depth (8 or 16 bit expected)", path);
  if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2BGR);
  if (out_channels == 3 && img.channels() == 1) cv::cvtColor(img, img, cv::COLOR_GRAY2BGR);
  if (out_channels == 1 && img.channels() == 3) cv::cvtColor(img, img, cv::COLOR_BGR2GRAY);
  if (img.channels() != out_channels)
    throw Error(Str() << "unsupported channel count " << raw.channels(), path);
  return img;
}

// ---------------------------------------------------------------- frames

std::vector<Eigen::Vector3d> FootprintOnPlane(const Camera& cam, const Rigid3d& cam_from_world,
                                              double plane_up_m, double max_range_factor) {
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  const Eigen::Vector3d c = world_from_cam.translation;
  const double height = c.z() - plane_up_m;
  std::vector<Eigen::Vector3d> poly;
  if (!(height > 0)) return poly;
  const double max_range = max_range_factor * height;
  const int n = 16;  // samples per side (distortion bends the border)
  std::vector<Eigen::Vector2d> border;
  const double w = cam.width - 1, h = cam.height - 1;
  for (int i = 0; i < n; ++i) border.emplace_back(w * i / n, 0);
  for (int i = 0; i < n; ++i) border.emplace_back(w, h * i / n);
  for (int i = 0; i < n; ++i) border.emplace_back(w - w * i / n, h);
  for (int i = 0; i < n; ++i) border.emplace_back(0, h - h * i / n);
  for (const auto& px : border) {
    const Eigen::Vector3d ray = world_from_cam.rotation * cam.CamFromImg(px);
    Eigen::Vector3d p;
    if (ray.z() < -1e-9) {
      const double t = (plane_up_m - c.z()) / ray.z();
      p = c + t * ray;
    } else {
      p = Eigen::Vector3d(c.x() + ray.x(), c.y() + ray.y(), plane_up_m);
      const double hn = std::hypot(ray.x(), ray.y());
      if (hn < 1e-12) continue;
      p.head<2>() = c.head<2>() + ray.head<2>() / hn * max_range;
    }
    Eigen::Vector2d d = p.head<2>() - c.head<2>();
    if (d.norm() > max_range) p.head<2>() = c.head<2>() + d.normalized() * max_range;
    poly.push_back(p);
  }
  return poly;
}

double LocalGsd(const FrameInfo& f, const Eigen::Vector3d& pc) {
  // J = d(u, v)/d(pc) * d(pc)/d(east, north) for the pinhole part; the GSD
  // is 1 / its smaller singular value: sigma_max sigma_min = |det J|,
  // sigma_max^2 + sigma_min^2 = |J|_F^2.
  const Camera& cam = *f.camera;
  const double iz = 1.0 / pc.z();
  const double a = cam.fx * iz, b = -cam.fx * pc.x() * iz * iz;
  const double d = cam.fy * iz, e = -cam.fy * pc.y() * iz * iz;
  const double j00 = a * f.R(0, 0) + b * f.R(2, 0), j01 = a * f.R(0, 1) + b * f.R(2, 1);
  const double j10 = d * f.R(1, 0) + e * f.R(2, 0), j11 = d * f.R(1, 1) + e * f.R(2, 1);
  const double fro2 = j00 * j00 + j01 * j01 + j10 * j10 + j11 * j11;
  const double det = std::abs(j00 * j11 - j01 * j10);
  const double smax =
      std::sqrt(0.5 * (fro2 + std::sqrt(std::max(0.0, fro2 * fro2 - 4 * det * det))));
  if (!(det > 0) || !(smax > 0)) return std::numeric_limits<double>::infinity();
  return smax / det;  // = 1 / sigma_min
}

void ProjectRegion(const FrameInfo& f, const cv::Mat& x, const cv::Mat& y, const cv::Mat& z,
                   int border_px, cv::Mat* map_x, cv::Mat* map_y, cv::Mat* score, cv::Mat* gsd_m) {
  const Camera& cam = *f.camera;
  map_x->create(x.size(), CV_32F);
  map_y->create(x.size(), CV_32F);
  score->create(x.size(), CV_32F);
  if (gsd_m) gsd_m->create(x.size(), CV_32F);
  const float kInvalid = -1e30f;
  const double umax = cam.width - 1 - border_px, vmax = cam.height - 1 - border_px;
  const double half_diag = 0.5 * std::hypot(cam.width, cam.height);
  const bool need_gsd = gsd_m || f.gsd_weight != 0 || std::isfinite(f.max_gsd_m);
  const Eigen::Matrix3d& R = f.R;
  const Eigen::Vector3d& t = f.t;
  for (int r = 0; r < x.rows; ++r) {
    const double* px = x.ptr<double>(r);
    const double* py = y.ptr<double>(r);
    const double* pz = z.ptr<double>(r);
    float* mx = map_x->ptr<float>(r);
    float* my = map_y->ptr<float>(r);
    float* sc = score->ptr<float>(r);
    float* g = gsd_m ? gsd_m->ptr<float>(r) : nullptr;
    for (int c = 0; c < x.cols; ++c) {
      const Eigen::Vector3d pw(px[c], py[c], pz[c]);
      const Eigen::Vector3d pc = R * pw + t;
      sc[c] = kInvalid;
      mx[c] = my[c] = -1.f;
      if (g) g[c] = 0.f;
      if (!(pc.z() > 1e-6) || !std::isfinite(pz[c])) continue;
      const Eigen::Vector2d uv = cam.ImgFromCam(pc);
      if (!(uv.x() >= border_px && uv.y() >= border_px && uv.x() <= umax && uv.y() <= vmax))
        continue;
      // Hidden behind the DSM (a building between the cell and the camera).
      if (f.occlusion && f.occlusion->Occluded(pw, f.center)) continue;
      const double gsd = need_gsd ? LocalGsd(f, pc) : 1.0;
      if (g) g[c] = static_cast<float>(std::min(gsd, 1e30));
      if (gsd > f.max_gsd_m) continue;  // too coarse: left to sharper views or transparent
      mx[c] = static_cast<float>(uv.x());
      my[c] = static_cast<float>(uv.y());
      // Most nadir ray first, then the nearest frame centre; finer GSD wins.
      const Eigen::Vector3d d = (pw - f.center).normalized();
      const double off_nadir = std::acos(std::clamp(-d.z(), -1.0, 1.0));
      const double du = uv.x() - cam.cx, dv = uv.y() - cam.cy;
      const double r_norm = std::sqrt(du * du + dv * dv) / half_diag;
      const double sharp = f.gsd_weight != 0 ? f.gsd_weight * std::log(gsd) : 0.0;
      sc[c] = static_cast<float>(-(off_nadir + 0.5 * r_norm + sharp));
    }
  }
}

OrthoGrid OrthoGrid::Coarsened(int factor) const {
  OrthoGrid cg = *this;
  cg.res = res * factor;
  cg.width = (width + factor - 1) / factor;
  cg.height = (height + factor - 1) / factor;
  return cg;
}

void GroundField(const OrthoGrid& grid, const Surface& surface, cv::Mat* x, cv::Mat* y,
                 cv::Mat* z) {
  cv::Mat z_ref;
  grid.EnuField(cv::Rect(0, 0, grid.width, grid.height), x, y, &z_ref);
  z->create(x->size(), CV_64F);
  for (int r = 0; r < grid.height; ++r)
    for (int c = 0; c < grid.width; ++c) {
      const Eigen::Vector2d en = grid.UtmOfPixel(c, r);
      z->at<double>(r, c) = surface.Up(en.x(), en.y(), x->at<double>(r, c), y->at<double>(r, c),
                                       z_ref.at<double>(r, c), grid.h_ref);
    }
}

void ProjectRegionSmooth(const FrameInfo& f, const cv::Rect& region, const cv::Mat& x,
                         const cv::Mat& y, const cv::Mat& z, int border_px, cv::Mat* map_x,
                         cv::Mat* map_y, cv::Mat* score, cv::Mat* gsd_m) {
  // Exact projections at the global node grid (every kNodeStep px); inside a
  // node cell whose four corners all see the frame, the image coordinates
  // and score are bilinear in the corners (the ground -> image map of a
  // plane is a smooth homography + distortion: the interpolation error over
  // 16 px is far below 0.01 px). Other cells are projected exactly.
  const int s = OrthoGrid::kNodeStep;
  const int c0 = FloorDiv(region.x + s - 1, s) * s - region.x;  // first node col
  const int r0 = FloorDiv(region.y + s - 1, s) * s - region.y;
  std::vector<int> cols, rows;
  for (int c = c0; c < region.width; c += s) cols.push_back(c);
  for (int r = r0; r < region.height; r += s) rows.push_back(r);
  map_x->create(x.size(), CV_32F);
  map_y->create(x.size(), CV_32F);
  score->create(x.size(), CV_32F);
  if (gsd_m) gsd_m->create(x.size(), CV_32F);
  const int nc = static_cast<int>(cols.size()), nr = static_cast<int>(rows.size());
  cv::Mat nmx, nmy, nsc, ngsd;
  if (nc >= 2 && nr >= 2) {
    cv::Mat sx(nr, nc, CV_64F), sy(nr, nc, CV_64F), sz(nr, nc, CV_64F);
    for (int j = 0; j < nr; ++j)
      for (int i = 0; i < nc; ++i) {
        sx.at<double>(j, i) = x.at<double>(rows[j], cols[i]);
        sy.at<double>(j, i) = y.at<double>(rows[j], cols[i]);
        sz.at<double>(j, i) = z.at<double>(rows[j], cols[i]);
      }
    ProjectRegion(f, sx, sy, sz, border_px, &nmx, &nmy, &nsc, gsd_m ? &ngsd : nullptr);
  }
  // Which pixels are covered by an interpolable cell.
  cv::Mat done(x.size(), CV_8U, cv::Scalar(0));
  for (int j = 0; j + 1 < nr; ++j)
    for (int i = 0; i + 1 < nc; ++i) {
      const float s00 = nsc.at<float>(j, i), s01 = nsc.at<float>(j, i + 1);
      const float s10 = nsc.at<float>(j + 1, i), s11 = nsc.at<float>(j + 1, i + 1);
      if (s00 <= -1e29f || s01 <= -1e29f || s10 <= -1e29f || s11 <= -1e29f) continue;
      const float u00 = nmx.at<float>(j, i), u01 = nmx.at<float>(j, i + 1);
      const float u10 = nmx.at<float>(j + 1, i), u11 = nmx.at<float>(j + 1, i + 1);
      const float v00 = nmy.at<float>(j, i), v01 = nmy.at<float>(j, i + 1);
      const float v10 = nmy.at<float>(j + 1, i), v11 = nmy.at<float>(j + 1, i + 1);
      float g00 = 0, g01 = 0, g10 = 0, g11 = 0;
      if (gsd_m) {
        g00 = ngsd.at<float>(j, i), g01 = ngsd.at<float>(j, i + 1);
        g10 = ngsd.at<float>(j + 1, i), g11 = ngsd.at<float>(j + 1, i + 1);
      }
      for (int r = rows[j]; r <= rows[j + 1]; ++r) {
        const float fv = static_cast<float>(r - rows[j]) / s;
        float* mx = map_x->ptr<float>(r);
        float* my = map_y->ptr<float>(r);
        float* sc = score->ptr<float>(r);
        float* g = gsd_m ? gsd_m->ptr<float>(r) : nullptr;
        uchar* d = done.ptr<uchar>(r);
        for (int c = cols[i]; c <= cols[i + 1]; ++c) {
          const float fu = static_cast<float>(c - cols[i]) / s;
          const float w00 = (1 - fu) * (1 - fv), w01 = fu * (1 - fv);
          const float w10 = (1 - fu) * fv, w11 = fu * fv;
          mx[c] = w00 * u00 + w01 * u01 + w10 * u10 + w11 * u11;
          my[c] = w00 * v00 + w01 * v01 + w10 * v10 + w11 * v11;
          sc[c] = w00 * s00 + w01 * s01 + w10 * s10 + w11 * s11;
          if (g) g[c] = w00 * g00 + w01 * g01 + w10 * g10 + w11 * g11;
          d[c] = 1;
        }
      }
    }
  // Exact projection of the rest, row runs at a time.
  for (int r = 0; r < x.rows; ++r) {
    const uchar* d = done.ptr<uchar>(r);
    int c = 0;
    while (c < x.cols) {
      if (d[c]) {
        ++c;
        continue;
      }
      int e = c;
      while (e < x.cols && !d[e]) ++e;
      const cv::Rect run(c, r, e - c, 1);
      cv::Mat rx = (*map_x)(run), ry = (*map_y)(run), rs = (*score)(run);
      cv::Mat rg = gsd_m ? (*gsd_m)(run) : cv::Mat();
      ProjectRegion(f, x(run), y(run), z(run), border_px, &rx, &ry, &rs, gsd_m ? &rg : nullptr);
      c = e;
    }
  }
}

}  // namespace ortho_internal

using namespace ortho_internal;

namespace {

// UTM bounding box of the posed frames' footprints on z = plane_up_m.
bool FootprintsExtentUtm(const OrthoOptions& options, const Scene& scene, double plane_up_m,
                         Eigen::Vector2d* lo, Eigen::Vector2d* hi) {
  bool any = false;
  for (const auto& im : scene.images) {
    auto cam = scene.cameras.find(im.camera_id);
    if (!im.HasPose() || cam == scene.cameras.end()) continue;
    for (const auto& p : FootprintOnPlane(cam->second, im.cam_from_world, plane_up_m,
                                          options.max_footprint_range_factor)) {
      const Eigen::Vector2d u = scene.site.UtmFromEnu(p).head<2>();
      *lo = any ? lo->cwiseMin(u) : u;
      *hi = any ? hi->cwiseMax(u) : u;
      any = true;
    }
  }
  return any;
}

}  // namespace

OrthoSummary BuildOrthomosaic(const OrthoOptions& options, const Scene& scene,
                              const std::string& output_path) {
  std::string why;
  if (!options.Check(&why)) throw Error("invalid ortho options: " + why);
  if (!scene.site.valid()) throw Error("scene has no site frame (no georeference)");
  const PlaneFitSummary fit = FitGroundPlane(options.plane_fit, scene);
  if (fit.fitted) {
    LogInfo("ortho", Str() << "ground plane fitted to " << fit.num_inliers << "/" << fit.num_points
                           << " points, rms " << fit.rms_m << " m");
  } else if (fit.weak) {
    LogWarning("ortho", Str() << "ground plane z = " << fit.plane[0] << " m (" << fit.message
                              << "; the points do not lie on one plane)");
  } else {
    LogInfo("ortho", Str() << "ground plane z = " << fit.plane[0] << " m (" << fit.message << ")");
  }
  Surface surface = Surface::Plane(fit.plane[0], fit.plane[1], fit.plane[2]);
  if (options.surface == SurfaceKind::kDsm) {
    HeightGrid grid;
    if (!options.dsm_path.empty()) {
      Eigen::Vector2d lo, hi;
      if (!FootprintsExtentUtm(options, scene, fit.plane[0], &lo, &hi))
        throw Error("no frame with a pose sees the ground: nothing to mosaic");
      grid = LoadDsm(options.dsm_path, scene.site, lo, hi, options.dsm.cell_m);
    } else {
      grid = BuildDsmFromPoints(options.dsm, scene);
    }
    surface = Surface::Dsm(std::move(grid), fit.plane[0]);
  }
  if (!options.write_dsm_path.empty()) {
    HeightGrid out = surface.grid();
    if (out.empty()) {
      // The plane, sampled at 1 m over the footprints.
      Eigen::Vector2d lo, hi;
      if (FootprintsExtentUtm(options, scene, fit.plane[0], &lo, &hi)) {
        out.cell_m = std::max(1.0, std::max(hi.x() - lo.x(), hi.y() - lo.y()) / 4096);
        out.x0 = std::floor(lo.x() / out.cell_m) * out.cell_m;
        out.y0 = std::ceil(hi.y() / out.cell_m) * out.cell_m;
        const int cols = static_cast<int>(std::ceil((hi.x() - out.x0) / out.cell_m));
        const int rows = static_cast<int>(std::ceil((out.y0 - lo.y()) / out.cell_m));
        out.heights.create(rows, cols, CV_64F);
        for (int r = 0; r < rows; ++r)
          for (int c = 0; c < cols; ++c) {
            const Eigen::Vector3d enu = scene.site.EnuFromUtm(
                Eigen::Vector3d(out.x0 + (c + 0.5) * out.cell_m, out.y0 - (r + 0.5) * out.cell_m,
                                scene.site.origin().alt_m + fit.plane[0]));
            out.heights.at<double>(r, c) = scene.site.origin().alt_m + fit.plane[0] +
                                           (surface.PlaneUp(enu.x(), enu.y()) - enu.z());
          }
      }
    }
    if (!out.empty()) {
      WriteDsm(options.write_dsm_path, out, scene.site.utm().Epsg());
      LogInfo("ortho", "surface written to " + options.write_dsm_path);
    }
  }
  return BuildOrthomosaic(options, scene, surface, output_path);
}

// Steps: frames -> resolution -> output grid (and occlusion) -> exposure ->
// seamlines -> tiles streamed to the GeoTIFF.
OrthoSummary BuildOrthomosaic(const OrthoOptions& options, const Scene& scene,
                              const Surface& surface, const std::string& output_path) {
  Timer timer;
  std::string why;
  if (!options.Check(&why)) throw Error("invalid ortho options: " + why);
  if (!scene.site.valid()) throw Error("scene has no site frame (no georeference)");
  OrthoSummary summary;
  summary.output_path = output_path;
  summary.epsg = scene.site.utm().Epsg();

  // 1. Frames: poses, cameras, footprints on the surface's plane (or the
  //    DSM height range, whose extremes bound where rays can land).
  const double plane_up = surface.plane()[0];
  std::vector<double> gsds;
  std::vector<FrameInfo> frames = CollectFrames(options, scene, surface, &summary, &gsds);
  const int out_ch = MosaicChannels(scene, frames);
  summary.bands = out_ch + 1;
  summary.bits_per_sample = MosaicDepth(scene, frames) == CV_16U ? 16 : 8;
  summary.num_frames_used = static_cast<int>(frames.size());

  // 2. Resolution.
  const double res = ChooseResolution(options, gsds, &summary);
  summary.resolution_m = res;

  // 3. Output grid over the union of the footprints, snapped to the cell.
  OrthoGrid grid = MakeOutputGrid(options, scene, plane_up, res, &frames);
  // Visibility: on a DSM a frame does not see the cells hidden from it
  // (candidates, exposure overlaps and seams all go through ProjectRegion).
  std::unique_ptr<DsmOcclusion> occlusion;
  if (surface.is_dsm() && options.visibility.enabled) {
    occlusion = std::make_unique<DsmOcclusion>(options.visibility, surface.grid(), scene.site);
    for (auto& f : frames) f.occlusion = occlusion.get();
  }
  const int threads = options.num_threads > 0 ? options.num_threads : omp_get_max_threads();
  // 3b. Local GSD in the view score; the cap (and the grid cropped to it).
  SelectViewsByGsd(options, scene, surface, threads, &grid, &frames, &summary);
  summary.width = grid.width;
  summary.height = grid.height;
  summary.geotransform = {grid.x0, res, 0, grid.y0, 0, -res};
  summary.ground_plane = surface.plane();
  summary.surface = surface.is_dsm() ? std::string(Str() << "dsm " << surface.grid().heights.cols
                                                         << "x" << surface.grid().heights.rows
                                                         << " @ " << surface.grid().cell_m << " m")
                                     : std::string(Str() << "plane z = " << surface.plane()[0]
                                                         << " + " << surface.plane()[1] << " x + "
                                                         << surface.plane()[2] << " y");
  LogInfo("ortho", Str() << frames.size() << " frames, output " << grid.width << "x" << grid.height
                         << " px at " << res << " m/px, EPSG:" << summary.epsg << ", surface "
                         << summary.surface);

  // 4. Exposure: gains from the overlaps on a coarse copy of the grid.
  if (options.exposure.enabled && frames.size() > 1)
    BalanceExposure(options, grid, surface, scene, out_ch, threads, &frames, &summary);

  // 5. Seamlines: one global coarse label map (refined by graph cut), so the
  //    mosaic does not depend on the tiling.
  CoarseSeamLabels coarse_seams;
  const bool use_seams = options.seams.mode == SeamMode::kGraphCut && frames.size() > 1;
  if (use_seams) {
    // Without mover handling the seams may cross disagreement too.
    SeamOptions seam_options = options.seams;
    if (!options.movers.enabled) seam_options.mover_cost = 0;
    coarse_seams = ComputeSeamLabels(grid, surface, frames, scene, out_ch, seam_options, threads,
                                     &summary.seams);
    const SeamSummary& ss = summary.seams;
    LogInfo("seams", Str() << "graph cut on " << ss.width << "x" << ss.height << " coarse cells ("
                           << ss.cell_px << " px), " << ss.num_layers << " frames, " << ss.num_moves
                           << " swap moves in " << ss.num_sweeps << " sweeps, "
                           << ss.num_cells_changed << " cells moved, seam cost " << ss.energy_before
                           << " -> " << ss.energy_after << " over " << ss.num_seam_edges_before
                           << " -> " << ss.num_seam_edges_after << " edges (" << ss.seconds
                           << " s)");
  }

  // 6. Tiles, rendered in parallel and streamed to the writer.
  StreamTiles(options, scene, grid, surface, frames, out_ch, use_seams ? &coarse_seams : nullptr,
              threads, output_path, &summary);
  if (occlusion) {
    const VisibilityStats vs = occlusion->stats();
    summary.occlusion_rays = vs.rays;
    summary.occluded_rays = vs.occluded;
    LogInfo("visibility", Str() << vs.rays << " occlusion tests, " << vs.occluded
                                << " cell-frame pairs hidden by the DSM");
  }
  summary.seconds = timer.ElapsedSeconds();
  summary.peak_rss_bytes = PeakRssBytes();
  LogInfo("ortho", summary.BriefReport());
  return summary;
}

}  // namespace evortho
