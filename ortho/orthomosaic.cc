// Orthomosaic by backward mapping, tile by tile (see orthomosaic.h).
// Backward (output-driven) mapping as in OpenREALM's grid projection and the
// classic differential rectification (Kraus, "Photogrammetry", vol. 1, 7.3).
#include "ortho/orthomosaic.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstring>
#include <fstream>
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
  if (!(oversampling_warn_factor >= 1))
    return fail("oversampling_warn_factor must be >= 1");
  if (tile_size < 64 || tile_size % 16 != 0 || tile_size > 4096)
    return fail("tile_size must be a multiple of 16 in [64, 4096]");
  if (cache_mb < 16) return fail("cache_mb must be >= 16");
  if (!(max_footprint_range_factor > 0))
    return fail("max_footprint_range_factor must be > 0");
  if (!(extent_margin_m >= 0)) return fail("extent_margin_m must be >= 0");
  if (num_threads < 0) return fail("num_threads must be >= 0");
  if (!plane_fit.Check(&why)) return fail(why);
  if (!blend.Check(&why)) return fail(why);
  if (!exposure.Check(&why)) return fail(why);
  if (!seams.Check(&why)) return fail(why);
  if (blend.mode == BlendMode::kMultiband && tile_size % (1 << blend.levels) != 0)
    return fail("tile_size must be a multiple of 2^blend.levels");
  if (preview_max_px < 16) return fail("preview_max_px must be >= 16");
  GeoTiffWriterOptions g = geotiff;
  g.tile_size = tile_size;
  if (!g.Check(&why)) return fail(why);
  return true;
}

std::string OrthoSummary::BriefReport() const {
  return Str() << width << "x" << height << " px at " << resolution_m
               << " m/px (EPSG:" << epsg << "), " << num_frames_used
               << " frames, " << num_tiles << " tiles (" << num_empty_tiles
               << " empty), " << frame_reads << " frame reads, surface "
               << surface << ", " << seconds << " s, peak RSS "
               << peak_rss_bytes / (1 << 20) << " MB";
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

void OrthoGrid::EnuField(const cv::Rect& region, cv::Mat* x, cv::Mat* y,
                         cv::Mat* z_ref) const {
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

ImageCache::ImageCache(const Scene& scene, const std::vector<FrameInfo>& frames,
                       int out_channels, int64_t budget_bytes)
    : scene_(scene), frames_(frames), out_channels_(out_channels),
      budget_bytes_(budget_bytes) {}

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
  const Camera& cam = *frames_[frame].camera;
  if (img->cols != cam.width || img->rows != cam.height)
    throw Error(Str() << "image is " << img->cols << "x" << img->rows
                      << " but its camera says " << cam.width << "x" << cam.height,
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

cv::Mat ConvertForMosaic(const cv::Mat& raw, int out_channels,
                         const std::string& path) {
  cv::Mat img = raw;
  if (img.depth() == CV_16U) img.convertTo(img, CV_8U, 1.0 / 257.0);
  else if (img.depth() != CV_8U)
    throw Error("unsupported pixel depth (8 or 16 bit expected)", path);
  if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2BGR);
  if (out_channels == 3 && img.channels() == 1) cv::cvtColor(img, img, cv::COLOR_GRAY2BGR);
  if (out_channels == 1 && img.channels() == 3) cv::cvtColor(img, img, cv::COLOR_BGR2GRAY);
  if (img.channels() != out_channels)
    throw Error(Str() << "unsupported channel count " << raw.channels(), path);
  return img;
}

// ---------------------------------------------------------------- frames

std::vector<Eigen::Vector3d> FootprintOnPlane(const Camera& cam,
                                              const Rigid3d& cam_from_world,
                                              double plane_up_m,
                                              double max_range_factor) {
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

void ProjectRegion(const FrameInfo& f, const cv::Mat& x, const cv::Mat& y,
                   const cv::Mat& z, int border_px, cv::Mat* map_x,
                   cv::Mat* map_y, cv::Mat* score) {
  const Camera& cam = *f.camera;
  map_x->create(x.size(), CV_32F);
  map_y->create(x.size(), CV_32F);
  score->create(x.size(), CV_32F);
  const float kInvalid = -1e30f;
  const double umax = cam.width - 1 - border_px, vmax = cam.height - 1 - border_px;
  const double half_diag = 0.5 * std::hypot(cam.width, cam.height);
  const Eigen::Matrix3d& R = f.R;
  const Eigen::Vector3d& t = f.t;
  for (int r = 0; r < x.rows; ++r) {
    const double* px = x.ptr<double>(r);
    const double* py = y.ptr<double>(r);
    const double* pz = z.ptr<double>(r);
    float* mx = map_x->ptr<float>(r);
    float* my = map_y->ptr<float>(r);
    float* sc = score->ptr<float>(r);
    for (int c = 0; c < x.cols; ++c) {
      const Eigen::Vector3d pw(px[c], py[c], pz[c]);
      const Eigen::Vector3d pc = R * pw + t;
      sc[c] = kInvalid;
      mx[c] = my[c] = -1.f;
      if (!(pc.z() > 1e-6) || !std::isfinite(pz[c])) continue;
      const Eigen::Vector2d uv = cam.ImgFromCam(pc);
      if (!(uv.x() >= border_px && uv.y() >= border_px && uv.x() <= umax &&
            uv.y() <= vmax))
        continue;
      // Hidden behind the DSM (a building between the cell and the camera).
      if (f.occlusion && f.occlusion->Occluded(pw, f.center)) continue;
      mx[c] = static_cast<float>(uv.x());
      my[c] = static_cast<float>(uv.y());
      // Most nadir ray first, then the nearest frame centre.
      const Eigen::Vector3d d = (pw - f.center).normalized();
      const double off_nadir = std::acos(std::clamp(-d.z(), -1.0, 1.0));
      const double du = uv.x() - cam.cx, dv = uv.y() - cam.cy;
      const double r_norm = std::sqrt(du * du + dv * dv) / half_diag;
      sc[c] = static_cast<float>(-(off_nadir + 0.5 * r_norm));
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

std::vector<OverlapStats> CollectOverlaps(const OrthoGrid& grid,
                                          const Surface& surface,
                                          const std::vector<FrameInfo>& frames,
                                          const Scene& scene, int out_channels,
                                          const ExposureOptions& options,
                                          int num_threads,
                                          std::vector<BlockOverlapStats>* bins) {
  // Coarse copy of the output grid: every F x F block of cells is one cell.
  const double cells = static_cast<double>(grid.width) * grid.height;
  const int F = std::max(1, static_cast<int>(std::ceil(std::sqrt(cells / options.max_cells))));
  const OrthoGrid cg = grid.Coarsened(F);
  const cv::Rect all(0, 0, cg.width, cg.height);
  cv::Mat x, y, z;
  GroundField(cg, surface, &x, &y, &z);
  struct Low {
    cv::Rect roi;
    cv::Mat values;  // CV_32FC(out_channels)
    cv::Mat valid;   // CV_8U
    cv::Mat gx, gy;  // CV_32F lattice coordinates in the frame (block mode)
  };
  const int B = options.blocks_per_side;
  std::vector<Low> low(frames.size());
  ProgressCounter progress("exposure", static_cast<int64_t>(frames.size()));
  std::exception_ptr failure;
#pragma omp parallel for schedule(dynamic, 1) num_threads(num_threads)
  for (int k = 0; k < static_cast<int>(frames.size()); ++k) {
    try {
      const FrameInfo& f = frames[k];
      const cv::Rect roi =
          cv::Rect(cv::Point(FloorDiv(f.px_min.x(), F), FloorDiv(f.px_min.y(), F)),
                   cv::Point(f.px_max.x() / F + 2, f.px_max.y() / F + 2)) & all;
      if (roi.area() <= 0) continue;
      const Image& im = scene.images[f.image_index];
      cv::Mat img = ConvertForMosaic(im.pixels.empty() ? ReadImage(im.path) : im.pixels,
                                     out_channels, im.path);
      // Downscale to about the coarse cell size before sampling (anti-alias).
      const double gsd = GroundSampleDistance(*f.camera, scene.images[f.image_index].cam_from_world,
                                              surface.plane()[0]);
      int s = std::isfinite(gsd) ? static_cast<int>(cg.res / gsd) : 1;
      s = std::clamp(s, 1, std::max(1, std::min(img.cols, img.rows) / 8));
      if (s > 1) cv::resize(img, img, cv::Size(img.cols / s, img.rows / s), 0, 0, cv::INTER_AREA);
      cv::Mat mx, my, score;
      ProjectRegion(f, x(roi), y(roi), z(roi), 0, &mx, &my, &score);
      Low l;
      l.roi = roi;
      l.valid = mx >= 0.f;
      if (bins) {
        // (x + 0.5) * B / size - 0.5, as LatticeCoordinate.
        const double kx = static_cast<double>(B) / f.camera->width;
        const double ky = static_cast<double>(B) / f.camera->height;
        mx.convertTo(l.gx, CV_32F, kx, 0.5 * kx - 0.5);
        my.convertTo(l.gy, CV_32F, ky, 0.5 * ky - 0.5);
      }
      const float sx = static_cast<float>(img.cols) / f.camera->width;
      const float sy = static_cast<float>(img.rows) / f.camera->height;
      mx = (mx + 0.5f) * sx - 0.5f;
      my = (my + 0.5f) * sy - 0.5f;
      cv::Mat w;
      cv::remap(img, w, mx, my, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      w.convertTo(l.values, CV_32F);
      low[k] = std::move(l);
      progress.Step();
    } catch (...) {
#pragma omp critical(ortho_exposure_failure)
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);
  progress.Finish();
  std::vector<OverlapStats> out;
  for (int i = 0; i < static_cast<int>(low.size()); ++i) {
    if (low[i].values.empty()) continue;
    for (int j = i + 1; j < static_cast<int>(low.size()); ++j) {
      if (low[j].values.empty()) continue;
      const cv::Rect r = low[i].roi & low[j].roi;
      if (r.area() <= 0) continue;
      const cv::Rect ri = r - low[i].roi.tl(), rj = r - low[j].roi.tl();
      const cv::Mat both = low[i].valid(ri) & low[j].valid(rj);
      const int n = cv::countNonZero(both);
      if (n < options.min_overlap_cells) continue;
      OverlapStats o;
      o.i = i;
      o.j = j;
      o.n = n;
      o.sum_i = cv::mean(low[i].values(ri), both) * n;
      o.sum_j = cv::mean(low[j].values(rj), both) * n;
      out.push_back(o);
    }
  }
  if (bins) {
    // Block bins of every pair used: cells binned by the bilinear patch of
    // each frame's lattice (patch p covers lattice coordinates [p-1, p)).
    const int P = B + 1;
    const int nc = out_channels;
    struct Acc {
      double n = 0;
      double si[4], sj[4];              // value sums
      double xi[4], yi[4], xj[4], yj[4];  // value-weighted coordinate sums
      double ux_i = 0, uy_i = 0, ux_j = 0, uy_j = 0;  // unweighted
    };
    std::vector<std::vector<BlockOverlapStats>> per_pair(out.size());
    auto patch = [&](float g) { return std::clamp(static_cast<int>(std::floor(g)) + 1, 0, B); };
#pragma omp parallel num_threads(num_threads)
    {
      std::vector<Acc> table(static_cast<size_t>(P) * P * P * P);
      std::vector<int> touched;
#pragma omp for schedule(dynamic, 4)
      for (int p = 0; p < static_cast<int>(out.size()); ++p) {
        const Low& li = low[out[p].i];
        const Low& lj = low[out[p].j];
        const cv::Rect r = li.roi & lj.roi;
        const cv::Rect ri = r - li.roi.tl(), rj = r - lj.roi.tl();
        touched.clear();
        for (int y = 0; y < r.height; ++y) {
          const uchar* vi = li.valid.ptr<uchar>(ri.y + y) + ri.x;
          const uchar* vj = lj.valid.ptr<uchar>(rj.y + y) + rj.x;
          const float* xi = li.gx.ptr<float>(ri.y + y) + ri.x;
          const float* yi = li.gy.ptr<float>(ri.y + y) + ri.x;
          const float* xj = lj.gx.ptr<float>(rj.y + y) + rj.x;
          const float* yj = lj.gy.ptr<float>(rj.y + y) + rj.x;
          const float* ci = li.values.ptr<float>(ri.y + y) + ri.x * nc;
          const float* cj = lj.values.ptr<float>(rj.y + y) + rj.x * nc;
          for (int x = 0; x < r.width; ++x) {
            if (!vi[x] || !vj[x]) continue;
            const int bin = (patch(yi[x]) * P + patch(xi[x])) * P * P + patch(yj[x]) * P +
                            patch(xj[x]);
            Acc& a = table[bin];
            if (a.n == 0) {
              a = Acc();
              for (int c = 0; c < 4; ++c)
                a.si[c] = a.sj[c] = a.xi[c] = a.yi[c] = a.xj[c] = a.yj[c] = 0;
              touched.push_back(bin);
            }
            a.n += 1;
            a.ux_i += xi[x];
            a.uy_i += yi[x];
            a.ux_j += xj[x];
            a.uy_j += yj[x];
            for (int c = 0; c < nc; ++c) {
              const double v = ci[x * nc + c], w = cj[x * nc + c];
              a.si[c] += v;
              a.sj[c] += w;
              a.xi[c] += v * xi[x];
              a.yi[c] += v * yi[x];
              a.xj[c] += w * xj[x];
              a.yj[c] += w * yj[x];
            }
          }
        }
        auto& dst = per_pair[p];
        dst.reserve(touched.size());
        for (int bin : touched) {
          Acc& a = table[bin];
          BlockOverlapStats b;
          b.i = out[p].i;
          b.j = out[p].j;
          b.n = a.n;
          for (int c = 0; c < nc; ++c) {
            b.mean_i[c] = a.si[c] / a.n;
            b.mean_j[c] = a.sj[c] / a.n;
            // A black bin carries no gain information; any position will do.
            b.gx_i[c] = a.si[c] > 0 ? a.xi[c] / a.si[c] : a.ux_i / a.n;
            b.gy_i[c] = a.si[c] > 0 ? a.yi[c] / a.si[c] : a.uy_i / a.n;
            b.gx_j[c] = a.sj[c] > 0 ? a.xj[c] / a.sj[c] : a.ux_j / a.n;
            b.gy_j[c] = a.sj[c] > 0 ? a.yj[c] / a.sj[c] : a.uy_j / a.n;
          }
          dst.push_back(b);
          a.n = 0;
        }
      }
    }
    bins->clear();
    for (auto& v : per_pair) bins->insert(bins->end(), v.begin(), v.end());
  }
  return out;
}

void ProjectRegionSmooth(const FrameInfo& f, const cv::Rect& region,
                         const cv::Mat& x, const cv::Mat& y, const cv::Mat& z,
                         int border_px, cv::Mat* map_x, cv::Mat* map_y,
                         cv::Mat* score) {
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
  const int nc = static_cast<int>(cols.size()), nr = static_cast<int>(rows.size());
  cv::Mat nmx, nmy, nsc;
  if (nc >= 2 && nr >= 2) {
    cv::Mat sx(nr, nc, CV_64F), sy(nr, nc, CV_64F), sz(nr, nc, CV_64F);
    for (int j = 0; j < nr; ++j)
      for (int i = 0; i < nc; ++i) {
        sx.at<double>(j, i) = x.at<double>(rows[j], cols[i]);
        sy.at<double>(j, i) = y.at<double>(rows[j], cols[i]);
        sz.at<double>(j, i) = z.at<double>(rows[j], cols[i]);
      }
    ProjectRegion(f, sx, sy, sz, border_px, &nmx, &nmy, &nsc);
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
      for (int r = rows[j]; r <= rows[j + 1]; ++r) {
        const float fv = static_cast<float>(r - rows[j]) / s;
        float* mx = map_x->ptr<float>(r);
        float* my = map_y->ptr<float>(r);
        float* sc = score->ptr<float>(r);
        uchar* d = done.ptr<uchar>(r);
        for (int c = cols[i]; c <= cols[i + 1]; ++c) {
          const float fu = static_cast<float>(c - cols[i]) / s;
          const float w00 = (1 - fu) * (1 - fv), w01 = fu * (1 - fv);
          const float w10 = (1 - fu) * fv, w11 = fu * fv;
          mx[c] = w00 * u00 + w01 * u01 + w10 * u10 + w11 * u11;
          my[c] = w00 * v00 + w01 * v01 + w10 * v10 + w11 * v11;
          sc[c] = w00 * s00 + w01 * s01 + w10 * s10 + w11 * s11;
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
      ProjectRegion(f, x(run), y(run), z(run), border_px, &rx, &ry, &rs);
      c = e;
    }
  }
}

}  // namespace ortho_internal

using namespace ortho_internal;

namespace {

// UTM bounding box of the posed frames' footprints on z = plane_up_m.
bool FootprintsExtentUtm(const OrthoOptions& options, const Scene& scene,
                         double plane_up_m, Eigen::Vector2d* lo, Eigen::Vector2d* hi) {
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
    LogInfo("ortho", Str() << "ground plane fitted to " << fit.num_inliers << "/"
                           << fit.num_points << " points, rms " << fit.rms_m << " m");
  } else if (fit.weak) {
    LogWarning("ortho", Str() << "ground plane z = " << fit.plane[0] << " m (" << fit.message
                              << "; the points do not lie on one plane)");
  } else {
    LogInfo("ortho", Str() << "ground plane z = " << fit.plane[0] << " m ("
                           << fit.message << ")");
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
            const Eigen::Vector3d enu = scene.site.EnuFromUtm(Eigen::Vector3d(
                out.x0 + (c + 0.5) * out.cell_m, out.y0 - (r + 0.5) * out.cell_m,
                scene.site.origin().alt_m + fit.plane[0]));
            out.heights.at<double>(r, c) =
                scene.site.origin().alt_m + fit.plane[0] +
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

OrthoSummary BuildOrthomosaic(const OrthoOptions& options, const Scene& scene,
                              const Surface& surface,
                              const std::string& output_path) {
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
  std::vector<double> gsds;
  bool any_colour = false;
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
      auto p = FootprintOnPlane(*f.camera, im.cam_from_world, z,
                                options.max_footprint_range_factor);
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
  if (frames.empty())
    throw Error("no frame with a pose sees the ground: nothing to mosaic");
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
  summary.bands = out_ch + 1;
  summary.num_frames_used = static_cast<int>(frames.size());

  // 2. Resolution.
  if (!gsds.empty()) {
    std::nth_element(gsds.begin(), gsds.begin() + gsds.size() / 2, gsds.end());
    summary.median_gsd_m = gsds[gsds.size() / 2];
  }
  double res = options.resolution_m;
  if (res <= 0) {
    if (!(summary.median_gsd_m > 0)) throw Error("resolution auto: no GSD could be computed");
    res = summary.median_gsd_m;
    LogInfo("ortho", Str() << "resolution auto = median GSD " << res << " m/px");
  } else if (summary.median_gsd_m > 0 &&
             summary.median_gsd_m / res > options.oversampling_warn_factor) {
    LogWarning("ortho", Str() << "resolution " << res << " m/px oversamples the input (median GSD "
                              << summary.median_gsd_m << " m/px, "
                              << summary.median_gsd_m / res << "x)");
  }
  summary.resolution_m = res;

  // 3. Output grid over the union of the footprints, snapped to the cell.
  Eigen::Vector2d lo = frames[0].utm_min, hi = frames[0].utm_max;
  for (const auto& f : frames) {
    lo = lo.cwiseMin(f.utm_min);
    hi = hi.cwiseMax(f.utm_max);
  }
  lo.array() -= options.extent_margin_m;
  hi.array() += options.extent_margin_m;
  OrthoGrid grid;
  grid.site = scene.site;
  grid.res = res;
  grid.x0 = std::floor(lo.x() / res) * res;
  grid.y0 = std::ceil(hi.y() / res) * res;
  const double w_d = std::ceil((hi.x() - grid.x0) / res);
  const double h_d = std::ceil((grid.y0 - lo.y()) / res);
  if (w_d * h_d > 4e10 || w_d > 2e6 || h_d > 2e6)
    throw Error(Str() << "output would be " << w_d << "x" << h_d
                      << " px: check the poses or the resolution");
  grid.width = std::max(1, static_cast<int>(w_d));
  grid.height = std::max(1, static_cast<int>(h_d));
  grid.h_ref = scene.site.origin().alt_m + plane_up;
  summary.width = grid.width;
  summary.height = grid.height;
  summary.geotransform = {grid.x0, res, 0, grid.y0, 0, -res};
  for (auto& f : frames) {
    const Eigen::Vector2d a = grid.PixelOfUtm(f.utm_min.x(), f.utm_max.y());
    const Eigen::Vector2d b = grid.PixelOfUtm(f.utm_max.x(), f.utm_min.y());
    f.px_min = a.array().floor().cast<int>() - 1;
    f.px_max = b.array().ceil().cast<int>() + 1;
  }
  // Visibility: on a DSM a frame does not see the cells hidden from it
  // (candidates, exposure overlaps and seams all go through ProjectRegion).
  std::unique_ptr<DsmOcclusion> occlusion;
  if (surface.is_dsm() && options.visibility.enabled) {
    occlusion = std::make_unique<DsmOcclusion>(options.visibility, surface.grid(), scene.site);
    for (auto& f : frames) f.occlusion = occlusion.get();
  }
  summary.surface =
      surface.is_dsm()
          ? std::string(Str() << "dsm " << surface.grid().heights.cols << "x"
                              << surface.grid().heights.rows << " @ "
                              << surface.grid().cell_m << " m")
          : std::string(Str() << "plane z = " << surface.plane()[0] << " + "
                              << surface.plane()[1] << " x + " << surface.plane()[2] << " y");
  LogInfo("ortho", Str() << frames.size() << " frames, output " << grid.width << "x"
                         << grid.height << " px at " << res << " m/px, EPSG:"
                         << summary.epsg << ", surface " << summary.surface);

  const int threads = options.num_threads > 0 ? options.num_threads : omp_get_max_threads();

  // 4. Exposure: gains from the overlaps on a coarse copy of the grid.
  if (options.exposure.enabled && frames.size() > 1) {
    Timer t_exp;
    const bool blocks = options.exposure.mode == ExposureMode::kBlock;
    std::vector<BlockOverlapStats> bins;
    const auto overlaps = CollectOverlaps(grid, surface, frames, scene, out_ch,
                                          options.exposure, threads, blocks ? &bins : nullptr);
    summary.exposure = SolveGains(options.exposure, static_cast<int>(frames.size()),
                                  out_ch, overlaps);
    for (size_t k = 0; k < frames.size(); ++k) frames[k].gain = summary.exposure.gains[k];
    LogInfo("exposure", Str() << summary.exposure.num_overlaps << " overlaps, gains "
                              << summary.exposure.gain_min << ".." << summary.exposure.gain_max
                              << ", overlap step rms "
                              << summary.exposure.rms_step_before << " -> "
                              << summary.exposure.rms_step_after << " levels ("
                              << t_exp.ElapsedSeconds() << " s)");
    if (blocks) {
      // Relative block gains on top of the per-frame gains.
      SolveBlockGains(options.exposure, static_cast<int>(frames.size()), out_ch, bins,
                      &summary.exposure);
      for (size_t k = 0; k < frames.size(); ++k)
        frames[k].block_gains = summary.exposure.block_gains[k];
      const ExposureSummary& e = summary.exposure;
      LogInfo("exposure", Str() << "blocks " << e.blocks_per_side << "x" << e.blocks_per_side
                                << " per frame, " << e.num_block_bins << " overlap bins, relative "
                                << "block gains " << e.block_gain_min << ".." << e.block_gain_max
                                << ", bin step rms " << e.block_rms_before << " -> "
                                << e.block_rms_after << " levels, " << e.block_iterations
                                << " CG iterations ("
                                << t_exp.ElapsedSeconds() << " s)");
    }
    summary.exposure.seconds = t_exp.ElapsedSeconds();
  }

  // 5. Seamlines: one global coarse label map (refined by graph cut), so the
  //    mosaic does not depend on the tiling.
  CoarseSeamLabels coarse_seams;
  const bool use_seams = options.seams.mode == SeamMode::kGraphCut && frames.size() > 1;
  if (use_seams) {
    coarse_seams = ComputeSeamLabels(grid, surface, frames, scene, out_ch, options.seams,
                                    threads, &summary.seams);
    const SeamSummary& ss = summary.seams;
    LogInfo("seams", Str() << "graph cut on " << ss.width << "x" << ss.height
                           << " coarse cells (" << ss.cell_px << " px), " << ss.num_layers
                           << " frames, " << ss.num_moves << " swap moves in "
                           << ss.num_sweeps << " sweeps, " << ss.num_cells_changed
                           << " cells moved, seam cost " << ss.energy_before << " -> "
                           << ss.energy_after << " over " << ss.num_seam_edges_before
                           << " -> " << ss.num_seam_edges_after << " edges ("
                           << ss.seconds << " s)");
  }

  // 6. Tiles, rendered in parallel and streamed to the writer.
  GeoTiffWriterOptions gopt = options.geotiff;
  gopt.tile_size = options.tile_size;
  gopt.alpha = true;
  GeoTiffWriter writer(output_path, grid.width, grid.height, out_ch + 1, CV_8U,
                       summary.geotransform, CrsFromEpsg(summary.epsg), gopt);
  std::unique_ptr<GeoTiffWriter> label_writer;
  if (!options.labels_path.empty()) {
    GeoTiffWriterOptions lopt = gopt;
    lopt.alpha = false;
    lopt.cog = false;
    lopt.overview_factors.clear();
    lopt.nodata = 0;
    label_writer = std::make_unique<GeoTiffWriter>(
        options.labels_path, grid.width, grid.height, 1, CV_16U,
        summary.geotransform, CrsFromEpsg(summary.epsg), lopt);
  }
  // Small decimated copies for the preview and the seamlines.
  const int preview_step = std::max(
      1, (std::max(grid.width, grid.height) + options.preview_max_px - 1) / options.preview_max_px);
  cv::Mat preview((grid.height + preview_step - 1) / preview_step,
                  (grid.width + preview_step - 1) / preview_step,
                  CV_MAKETYPE(CV_8U, out_ch + 1), cv::Scalar::all(0));
  const int seam_step = std::max(1, (std::max(grid.width, grid.height) + 2047) / 2048);
  cv::Mat seam_labels((grid.height + seam_step - 1) / seam_step,
                      (grid.width + seam_step - 1) / seam_step, CV_16U, cv::Scalar(0));
  ImageCache cache(scene, frames, out_ch,
                   static_cast<int64_t>(options.cache_mb) << 20);
  const int ts = options.tile_size;
  const int tiles_x = (grid.width + ts - 1) / ts;
  const int tiles_y = (grid.height + ts - 1) / ts;
  const int num_tiles = tiles_x * tiles_y;
  summary.num_tiles = num_tiles;
  TileRenderer renderer(grid, surface, frames, cache, options, out_ch);
  if (use_seams) renderer.SetSeamLabels(&coarse_seams);
  ProgressCounter progress("ortho", num_tiles);
  int64_t covered = 0;
  int empty = 0;
  std::exception_ptr failure;
  std::mutex failure_mutex;
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) reduction(+ : covered, empty)
  for (int t = 0; t < num_tiles; ++t) {
    const ScopedSink in_worker(progress.sink());  // the call's sink (core/call_context.h)
    {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (failure) continue;
    }
    try {
      ThrowIfCancelled();
      const int tx = t % tiles_x, ty = t / tiles_x;
      const cv::Rect tile(tx * ts, ty * ts, std::min(ts, grid.width - tx * ts),
                          std::min(ts, grid.height - ty * ts));
      int64_t n_cov = 0;
      cv::Mat labels;
      cv::Mat out = renderer.Render(tile, &n_cov, &labels);
      covered += n_cov;
      // Decimated copies (disjoint pixels per tile: no lock needed).
      auto decimate = [&](const cv::Mat& src, cv::Mat* dst, int step) {
        const int es = static_cast<int>(src.elemSize());
        for (int r = (step - tile.y % step) % step; r < tile.height; r += step)
          for (int c = (step - tile.x % step) % step; c < tile.width; c += step)
            std::memcpy(dst->ptr((tile.y + r) / step) + ((tile.x + c) / step) * es,
                        src.ptr(r) + c * es, es);
      };
      decimate(out, &preview, preview_step);
      decimate(labels, &seam_labels, seam_step);
      if (n_cov == 0) {
        ++empty;
      } else {
#pragma omp critical(ortho_geotiff_write)
        {
          writer.Write(tile.x, tile.y, out);
          if (label_writer) label_writer->Write(tile.x, tile.y, labels);
        }
      }
      progress.Step();
    } catch (...) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);
  progress.Finish();
  writer.Close();
  if (label_writer) label_writer->Close();
  if (!options.preview_path.empty()) WritePreview(options.preview_path, preview);
  if (!options.footprints_geojson_path.empty())
    WriteFootprintsGeoJson(options.footprints_geojson_path, scene, frames, summary.epsg);
  if (!options.seamlines_geojson_path.empty())
    WriteSeamlinesGeoJson(options.seamlines_geojson_path, grid, seam_labels, seam_step,
                          summary.epsg);
  summary.covered_pixels = covered;
  summary.num_empty_tiles = empty;
  summary.frame_reads = cache.reads();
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
