#include "sfm/features.h"

#include <malloc.h>
#include <omp.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <numeric>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "io/image_io.h"

namespace evortho {
namespace {

constexpr char kCacheMagic[8] = {'E', 'V', 'F', 'E', 'A', 'T', '0', '1'};
// Localisation bias of OpenCV 4.6 SIFT keypoints in x and y (px), measured
// by detecting on an image and on its 180-degree rotation
// (tests/sfm/features_test.cc, DetectorsHaveNoLocalisationBias).
constexpr float kSiftPyramidBiasPx = 0.25f;
// Peak working memory of OpenCV 4.6 SIFT per pixel of its input (Gaussian
// and DoG pyramids in float, first octave at twice the size), measured:
// 0.67 GB at 2000x1500, 1.71 GB at 3200x2400.
constexpr double kSiftBytesPerPixel = 230;
// Scales this close (relative) to a power of two are rounded to it: the
// JPEG decoder then does the downscaling.
constexpr double kPowerOfTwoSnap = 0.1;
// Working images at least this large (pixels) return the memory of their
// extraction to the system at once; smaller ones once after the last image.
constexpr double kTrimAboveWorkingPixels = 1e6;

// Counting semaphore over megabytes for the parallel extraction.
class MemoryBudget {
 public:
  explicit MemoryBudget(double budget_mb) : budget_mb_(budget_mb) {}
  // Waits until `mb` (capped at the budget) fits beside what is in use.
  double Acquire(double mb) {
    if (!(budget_mb_ > 0)) return 0;
    mb = std::min(mb, budget_mb_);
    std::unique_lock<std::mutex> lock(mutex_);
    freed_.wait(lock, [&] { return used_mb_ + mb <= budget_mb_ || used_mb_ == 0; });
    used_mb_ += mb;
    return mb;
  }
  void Release(double mb) {
    if (!(budget_mb_ > 0)) return;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      used_mb_ -= mb;
    }
    freed_.notify_all();
  }

 private:
  double budget_mb_;
  double used_mb_ = 0;
  std::mutex mutex_;
  std::condition_variable freed_;
};

// 8-bit BGR copy of any image, for keypoint colours.
cv::Mat ToBgr8(const cv::Mat& image) {
  cv::Mat img8;
  if (image.depth() == CV_16U) {
    image.convertTo(img8, CV_8U, 1.0 / 257.0);
  } else if (image.depth() == CV_8U) {
    img8 = image;
  } else {
    cv::normalize(image, img8, 0, 255, cv::NORM_MINMAX, CV_8U);
  }
  cv::Mat bgr;
  if (img8.channels() == 1) {
    cv::cvtColor(img8, bgr, cv::COLOR_GRAY2BGR);
  } else if (img8.channels() == 4) {
    cv::cvtColor(img8, bgr, cv::COLOR_BGRA2BGR);
  } else {
    bgr = img8;
  }
  return bgr;
}

// Gray float image from any depth/channel count.
cv::Mat ToGrayFloat(const cv::Mat& image) {
  cv::Mat gray;
  if (image.channels() == 3) {
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  } else {
    gray = image;
  }
  cv::Mat f;
  gray.convertTo(f, CV_32F);
  return f;
}

int TargetCount(const FeatureOptions& o, int width, int height) {
  const double mp = width * static_cast<double>(height) / 1e6;
  const int n = static_cast<int>(std::lround(o.features_per_megapixel * mp));
  return std::clamp(n, o.min_features, o.max_features);
}

uint64_t FileKey(const std::string& path, uint64_t option_key) {
  struct stat st {};
  std::string s = path;
  if (::stat(path.c_str(), &st) == 0) {
    s += Str() << "|" << st.st_size << "|" << st.st_mtim.tv_sec << "." << st.st_mtim.tv_nsec;
  }
  return Fnv1a64(s.data(), s.size(), option_key);
}

uint64_t PixelKey(const cv::Mat& m, uint64_t option_key) {
  uint64_t h = option_key;
  const int dims[4] = {m.rows, m.cols, m.type(), 0};
  h = Fnv1a64(dims, sizeof(dims), h);
  for (int r = 0; r < m.rows; ++r) h = Fnv1a64(m.ptr(r), m.cols * m.elemSize(), h);
  return h;
}

std::string CacheFileName(const std::string& dir, const Image& im, size_t idx) {
  std::string name = im.name.empty() ? (Str() << "image_" << idx).str() : im.name;
  for (char& c : name)
    if (c == '/' || c == '\\' || c == ' ') c = '_';
  return dir + "/" + name + ".feat";
}

}  // namespace

uint64_t ImageFeatureCacheKey(const FeatureOptions& options, const Image& image) {
  const std::string key_str = options.CacheKey();
  const uint64_t option_key = Fnv1a64(key_str.data(), key_str.size());
  return image.pixels.empty() ? FileKey(image.path, option_key)
                              : PixelKey(image.pixels, option_key);
}

std::string FeatureTypeName(FeatureType type) {
  switch (type) {
    case FeatureType::kSift:
      return "sift";
    case FeatureType::kOrb:
      return "orb";
    case FeatureType::kAkaze:
      return "akaze";
  }
  return "sift";
}

FeatureType FeatureTypeFromName(const std::string& name) {
  if (name == "sift") return FeatureType::kSift;
  if (name == "orb") return FeatureType::kOrb;
  if (name == "akaze") return FeatureType::kAkaze;
  throw Error("unknown feature type '" + name + "' (expected sift, orb or akaze)", "",
              "--features");
}

bool FeatureOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "features: " + m;
    return false;
  };
  if (!(features_per_megapixel > 0)) return fail("features_per_megapixel must be > 0");
  if (min_features < 1 || max_features < min_features)
    return fail("need 1 <= min_features <= max_features");
  if (max_image_size_px < 0) return fail("max_image_size_px must be >= 0");
  if (!(working_megapixels >= 0)) return fail("working_megapixels must be >= 0");
  if (!(max_parallel_memory_mb >= 0)) return fail("max_parallel_memory_mb must be >= 0");
  if (!(stretch_low_percent >= 0 && stretch_low_percent < stretch_high_percent &&
        stretch_high_percent <= 100))
    return fail("need 0 <= stretch_low_percent < stretch_high_percent <= 100");
  if (!(clahe_clip_limit > 0) || clahe_tile_grid < 1)
    return fail("CLAHE clip limit and tile grid must be positive");
  if (!(sift_contrast_threshold > 0) || !(sift_edge_threshold > 0) || sift_octave_layers < 1 ||
      !(sift_sigma > 0))
    return fail("SIFT parameters must be positive");
  if (!(orb_scale_factor > 1) || orb_levels < 1 || orb_fast_threshold < 1)
    return fail("ORB parameters out of range");
  if (!(akaze_threshold > 0)) return fail("akaze_threshold must be > 0");
  if (num_threads < 0) return fail("num_threads must be >= 0");
  return true;
}

std::string FeatureOptions::CacheKey() const {
  // v2: SIFT keypoints corrected for OpenCV's 0.25 px pyramid bias. v3:
  // working resolution, contrast normalised after the downscaling.
  return Str() << "v3|" << FeatureTypeName(type) << "|" << root_sift << "|"
               << features_per_megapixel << "|" << min_features << "|" << max_features << "|"
               << working_megapixels << "|" << max_image_size_px << "|"
               << static_cast<int>(contrast) << "|" << stretch_low_percent << "|"
               << stretch_high_percent << "|" << clahe_clip_limit << "|" << clahe_tile_grid << "|"
               << sift_contrast_threshold << "|" << sift_edge_threshold << "|" << sift_octave_layers
               << "|" << sift_sigma << "|" << orb_scale_factor << "|" << orb_levels << "|"
               << orb_fast_threshold << "|" << akaze_threshold;
}

uint64_t Fnv1a64(const void* data, size_t size, uint64_t seed) {
  uint64_t h = seed;
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < size; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

cv::Mat NormalizeContrast(const FeatureOptions& o, const cv::Mat& image) {
  cv::Mat f = ToGrayFloat(image);
  cv::Mat out;
  if (o.contrast == ContrastNormalization::kNone) {
    const double scale = image.depth() == CV_16U ? 1.0 / 257.0 : 1.0;
    f.convertTo(out, CV_8U, scale);
    return out;
  }
  // Percentile stretch from a 4096-bin histogram of the value range.
  double vmin = 0, vmax = 0;
  cv::minMaxLoc(f, &vmin, &vmax);
  double lo = vmin, hi = vmax;
  if (vmax > vmin) {
    constexpr int kBins = 4096;
    std::vector<int64_t> hist(kBins, 0);
    const double s = (kBins - 1) / (vmax - vmin);
    for (int r = 0; r < f.rows; ++r) {
      const float* p = f.ptr<float>(r);
      for (int c = 0; c < f.cols; ++c) ++hist[static_cast<int>((p[c] - vmin) * s)];
    }
    const double n = static_cast<double>(f.total());
    const double want_lo = n * o.stretch_low_percent / 100.0;
    const double want_hi = n * o.stretch_high_percent / 100.0;
    int64_t acc = 0;
    int b_lo = 0, b_hi = kBins - 1;
    bool found_lo = false;
    for (int b = 0; b < kBins; ++b) {
      acc += hist[b];
      if (!found_lo && acc > want_lo) {
        b_lo = b;
        found_lo = true;
      }
      if (acc >= want_hi) {
        b_hi = b;
        break;
      }
    }
    lo = vmin + b_lo / s;
    hi = vmin + (b_hi + 1) / s;
  }
  if (!(hi > lo)) hi = lo + 1;
  f.convertTo(out, CV_8U, 255.0 / (hi - lo), -lo * 255.0 / (hi - lo));
  if (o.contrast == ContrastNormalization::kStretchClahe) {
    auto clahe =
        cv::createCLAHE(o.clahe_clip_limit, cv::Size(o.clahe_tile_grid, o.clahe_tile_grid));
    cv::Mat eq;
    clahe->apply(out, eq);
    out = eq;
  }
  return out;
}

double WorkingScale(const FeatureOptions& o, int width, int height) {
  double s = 1.0;
  if (o.working_megapixels > 0)
    s = std::max(s, std::sqrt(width * static_cast<double>(height) / 1e6 / o.working_megapixels));
  if (o.max_image_size_px > 0)
    s = std::max(s, std::max(width, height) / static_cast<double>(o.max_image_size_px));
  if (s > 1) {
    const double p = std::exp2(std::round(std::log2(s)));
    if (std::abs(s - p) <= kPowerOfTwoSnap * s) s = p;
  }
  return s;
}

int DecodeReduction(double working_scale) {
  int r = 1;
  while (r < 8 && 2 * r <= working_scale * (1 + 1e-9)) r *= 2;
  return r;
}

ImageFeatures ExtractImageFeatures(const FeatureOptions& o, const cv::Mat& image) {
  return ExtractImageFeatures(o, image, image.cols, image.rows, 1);
}

ImageFeatures ExtractImageFeatures(const FeatureOptions& o, const cv::Mat& image, int full_width,
                                   int full_height, int reduction) {
  ImageFeatures feats;
  feats.width = full_width;
  feats.height = full_height;
  if (image.empty()) return feats;
  // Working image: the (reduced) input area-averaged down to the working
  // size, never up. Pixel i of it covers full pixels [s i, s i + s).
  const double scale = WorkingScale(o, full_width, full_height);
  const int work_w = std::max(1, static_cast<int>(std::lround(full_width / scale)));
  const int work_h = std::max(1, static_cast<int>(std::lround(full_height / scale)));
  cv::Mat work = image;
  if (image.cols > work_w || image.rows > work_h)
    cv::resize(image, work, cv::Size(std::min(work_w, image.cols), std::min(work_h, image.rows)), 0,
               0, cv::INTER_AREA);
  const double scale_x = reduction * static_cast<double>(image.cols) / work.cols;
  const double scale_y = reduction * static_cast<double>(image.rows) / work.rows;
  const cv::Mat gray = NormalizeContrast(o, work);
  const int target = TargetCount(o, gray.cols, gray.rows);

  std::vector<cv::KeyPoint> kps;
  cv::Mat desc;
  switch (o.type) {
    case FeatureType::kSift: {
      auto sift = cv::SIFT::create(target, o.sift_octave_layers, o.sift_contrast_threshold,
                                   o.sift_edge_threshold, o.sift_sigma);
      sift->detectAndCompute(gray, cv::noArray(), kps, desc);
      // OpenCV's SIFT doubles the image with a pixel-centre resize but
      // reports x_doubled / 2: every keypoint sits +0.25 px right and down
      // (opencv/opencv#23123; enable_precise_upscale, 4.8+ and off by
      // default, is not in 4.6). Uncorrected, a calibrated principal point
      // is 0.25 px off and the attitude 0.06 deg (docs/sfm.md).
      for (auto& kp : kps) kp.pt -= cv::Point2f(kSiftPyramidBiasPx, kSiftPyramidBiasPx);
      if (o.root_sift && !desc.empty()) {
        for (int r = 0; r < desc.rows; ++r) {
          float* d = desc.ptr<float>(r);
          double l1 = 0;
          for (int c = 0; c < desc.cols; ++c) l1 += std::abs(d[c]);
          const double inv = l1 > 0 ? 1.0 / l1 : 0.0;
          for (int c = 0; c < desc.cols; ++c)
            d[c] = static_cast<float>(std::sqrt(std::abs(d[c]) * inv));
        }
      }
      break;
    }
    case FeatureType::kOrb: {
      auto orb = cv::ORB::create(target, static_cast<float>(o.orb_scale_factor), o.orb_levels, 31,
                                 0, 2, cv::ORB::HARRIS_SCORE, 31, o.orb_fast_threshold);
      orb->detectAndCompute(gray, cv::noArray(), kps, desc);
      break;
    }
    case FeatureType::kAkaze: {
      auto akaze = cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, 0, 3,
                                     static_cast<float>(o.akaze_threshold));
      akaze->detectAndCompute(gray, cv::noArray(), kps, desc);
      // AKAZE has no count limit: keep the strongest `target`.
      if (static_cast<int>(kps.size()) > target) {
        std::vector<int> order(kps.size());
        std::iota(order.begin(), order.end(), 0);
        std::nth_element(order.begin(), order.begin() + target, order.end(),
                         [&](int a, int b) { return kps[a].response > kps[b].response; });
        order.resize(target);
        std::sort(order.begin(), order.end());
        std::vector<cv::KeyPoint> kept;
        cv::Mat kept_desc(target, desc.cols, desc.type());
        for (int i = 0; i < target; ++i) {
          kept.push_back(kps[order[i]]);
          desc.row(order[i]).copyTo(kept_desc.row(i));
        }
        kps.swap(kept);
        desc = kept_desc;
      }
      break;
    }
  }
  const cv::Mat bgr = ToBgr8(work);
  feats.keypoints.reserve(kps.size());
  for (const auto& kp : kps) {
    // OpenCV keypoints at the working image: map pixel centres back.
    const float x = static_cast<float>((kp.pt.x + 0.5) * scale_x - 0.5);
    const float y = static_cast<float>((kp.pt.y + 0.5) * scale_y - 0.5);
    feats.keypoints.emplace_back(x, y);
    feats.scales.push_back(static_cast<float>(kp.size * 0.5 * (scale_x + scale_y)));
    const int xi = std::clamp(static_cast<int>(std::lround(kp.pt.x)), 0, bgr.cols - 1);
    const int yi = std::clamp(static_cast<int>(std::lround(kp.pt.y)), 0, bgr.rows - 1);
    const cv::Vec3b c = bgr.at<cv::Vec3b>(yi, xi);
    feats.colors.emplace_back(c[2], c[1], c[0]);
  }
  feats.descriptors = desc.empty() ? cv::Mat(0, o.type == FeatureType::kSift ? 128 : 32,
                                             o.type == FeatureType::kSift ? CV_32F : CV_8U)
                                   : desc;
  return feats;
}

bool ReadFeatureCache(const std::string& path, uint64_t key, ImageFeatures* f) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  char magic[8];
  uint64_t stored_key = 0;
  int32_t header[5];
  in.read(magic, 8);
  in.read(reinterpret_cast<char*>(&stored_key), 8);
  in.read(reinterpret_cast<char*>(header), sizeof(header));
  if (!in || std::memcmp(magic, kCacheMagic, 8) != 0 || stored_key != key) return false;
  const int n = header[2], cols = header[3], type = header[4];
  if (n < 0 || cols < 0 || cols > 4096 || (type != CV_32F && type != CV_8U)) return false;
  f->width = header[0];
  f->height = header[1];
  f->keypoints.resize(n);
  f->scales.resize(n);
  f->colors.resize(n);
  f->descriptors.create(n, cols, type);
  in.read(reinterpret_cast<char*>(f->keypoints.data()), n * sizeof(Eigen::Vector2f));
  in.read(reinterpret_cast<char*>(f->scales.data()), n * sizeof(float));
  in.read(reinterpret_cast<char*>(f->colors.data()), n * 3);
  if (n > 0)
    in.read(reinterpret_cast<char*>(f->descriptors.data),
            static_cast<std::streamsize>(f->descriptors.total() * f->descriptors.elemSize()));
  return static_cast<bool>(in);
}

void WriteFeatureCache(const std::string& path, uint64_t key, const ImageFeatures& f) {
  const std::string tmp = TemporaryPathFor(path);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error("cannot write feature cache", tmp);
    const cv::Mat desc = f.descriptors.isContinuous() ? f.descriptors : f.descriptors.clone();
    const int32_t header[5] = {f.width, f.height, static_cast<int32_t>(f.size()), desc.cols,
                               desc.type()};
    out.write(kCacheMagic, 8);
    out.write(reinterpret_cast<const char*>(&key), 8);
    out.write(reinterpret_cast<const char*>(header), sizeof(header));
    out.write(reinterpret_cast<const char*>(f.keypoints.data()),
              f.size() * sizeof(Eigen::Vector2f));
    out.write(reinterpret_cast<const char*>(f.scales.data()), f.size() * sizeof(float));
    out.write(reinterpret_cast<const char*>(f.colors.data()), f.size() * 3);
    if (!f.keypoints.empty())
      out.write(reinterpret_cast<const char*>(desc.data),
                static_cast<std::streamsize>(desc.total() * desc.elemSize()));
    if (!out) throw Error("cannot write feature cache", tmp);
  }
  CommitTemporary(tmp, path);
}

FeatureSummary ExtractFeatures(const FeatureOptions& options, const Scene& scene,
                               const std::string& cache_dir, std::vector<ImageFeatures>* features,
                               bool read_cache) {
  std::string err;
  if (!options.Check(&err)) throw Error(err);
  Timer timer;
  FeatureSummary summary;
  const int n = static_cast<int>(scene.images.size());
  summary.num_images = n;
  features->assign(n, ImageFeatures());
  if (!cache_dir.empty()) std::filesystem::create_directories(cache_dir);
  const std::string key_str = options.CacheKey();
  const uint64_t option_key = Fnv1a64(key_str.data(), key_str.size());

  ProgressCounter progress("features", n);
  MemoryBudget budget(options.max_parallel_memory_mb);
  std::vector<double> work_mp(n, 0);  // working megapixels of extracted images
  int extracted = 0, cached = 0, failed = 0;
  const int threads = options.num_threads > 0 ? options.num_threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic) num_threads(threads) \
    reduction(+ : extracted, cached, failed)
  for (int i = 0; i < n; ++i) {
    const ScopedSink in_worker(progress.sink());  // the call's sink (core/call_context.h)
    if (Sink()->IsCancelled()) continue;          // no throw inside OpenMP: skip, throw after
    const Image& im = scene.images[i];
    const bool in_memory = !im.pixels.empty();
    const uint64_t key = in_memory ? PixelKey(im.pixels, option_key) : FileKey(im.path, option_key);
    const std::string cache_path =
        cache_dir.empty() ? std::string() : CacheFileName(cache_dir, im, i);
    ImageFeatures& f = (*features)[i];
    if (read_cache && !cache_path.empty() && ReadFeatureCache(cache_path, key, &f)) {
      ++cached;
    } else {
      // Size from the image's camera (files are read reduced by the JPEG
      // decoder when the working resolution allows), else from the pixels.
      const auto cam = scene.cameras.find(im.camera_id);
      const bool sized = in_memory || (cam != scene.cameras.end() && cam->second.width > 0 &&
                                       cam->second.height > 0);
      const int full_w = in_memory ? im.pixels.cols : sized ? cam->second.width : 0;
      const int full_h = in_memory ? im.pixels.rows : sized ? cam->second.height : 0;
      const double scale = sized ? WorkingScale(options, full_w, full_h) : 1.0;
      const double work_px = sized ? full_w * static_cast<double>(full_h) / (scale * scale) : 0;
      const int reduction = sized && !in_memory ? DecodeReduction(scale) : 1;
      const double decoded_px =
          sized ? full_w * static_cast<double>(full_h) / (reduction * reduction) : 0;
      const double held_mb = budget.Acquire((work_px * kSiftBytesPerPixel + decoded_px * 4) / 1e6);
      cv::Mat pixels;
      int applied = 1;
      try {
        pixels = in_memory ? im.pixels : ReadImageReduced(im.path, reduction, &applied);
      } catch (const Error& e) {
        LogWarning("features", Str() << "skipping unreadable image: " << e.what());
        ++failed;
      }
      // A file whose size is not its camera's is read in full (the
      // reduction's pixel mapping assumes the camera's size).
      if (applied > 1 && (pixels.cols != (full_w + applied - 1) / applied ||
                          pixels.rows != (full_h + applied - 1) / applied)) {
        try {
          pixels = ReadImage(im.path);
        } catch (const Error& e) {
          pixels.release();
        }
        applied = 1;
      }
      if (!pixels.empty()) {
        const int w = applied > 1 ? full_w : pixels.cols;
        const int h = applied > 1 ? full_h : pixels.rows;
        f = ExtractImageFeatures(options, pixels, w, h, applied);
        work_mp[i] = w * static_cast<double>(h) / 1e6 / std::pow(WorkingScale(options, w, h), 2);
        ++extracted;
        if (!cache_path.empty()) {
          try {
            WriteFeatureCache(cache_path, key, f);
          } catch (const Error& e) {
            LogWarning("features", e.what());
          }
        }
      }
      budget.Release(held_mb);
      // glibc keeps the freed pyramid levels below its mmap threshold in
      // each thread's arena (~0.2 GB per thread at 3 MP): give them back
      // before the next image's pyramid is built.
      if (work_px >= kTrimAboveWorkingPixels) malloc_trim(0);
    }
    progress.Step();
  }
  ThrowIfCancelled();
  progress.Finish();
  // The freed pyramids of smaller images stay in glibc's arenas otherwise:
  // a 1024x768 survey kept ~0.3 GB resident through all of SfM
  // (docs/performance.md).
  malloc_trim(0);
  summary.num_extracted = extracted;
  summary.num_cached = cached;
  summary.num_failed = failed;
  std::vector<int> counts;
  for (const auto& f : *features) {
    summary.total_keypoints += f.size();
    counts.push_back(static_cast<int>(f.size()));
  }
  if (!counts.empty()) {
    std::nth_element(counts.begin(), counts.begin() + counts.size() / 2, counts.end());
    summary.median_keypoints = counts[counts.size() / 2];
  }
  summary.seconds = timer.ElapsedSeconds();
  std::vector<double> extracted_mp;
  for (double mp : work_mp)
    if (mp > 0) extracted_mp.push_back(mp);
  std::sort(extracted_mp.begin(), extracted_mp.end());
  summary.median_working_megapixels =
      extracted_mp.empty() ? 0 : extracted_mp[extracted_mp.size() / 2];
  LogInfo("features",
          Str() << FeatureTypeName(options.type) << ": " << n << " images (" << extracted
                << " extracted, " << cached << " cached, " << failed << " failed), median "
                << summary.median_keypoints << " keypoints"
                << (extracted > 0 ? std::string(Str() << " at " << summary.median_working_megapixels
                                                      << " MP working resolution")
                                  : std::string())
                << ", " << summary.seconds << " s");
  return summary;
}

}  // namespace evortho
