#include "sfm/features.h"

#include <omp.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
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
    s += Str() << "|" << st.st_size << "|" << st.st_mtim.tv_sec << "."
               << st.st_mtim.tv_nsec;
  }
  return Fnv1a64(s.data(), s.size(), option_key);
}

uint64_t PixelKey(const cv::Mat& m, uint64_t option_key) {
  uint64_t h = option_key;
  const int dims[4] = {m.rows, m.cols, m.type(), 0};
  h = Fnv1a64(dims, sizeof(dims), h);
  for (int r = 0; r < m.rows; ++r)
    h = Fnv1a64(m.ptr(r), m.cols * m.elemSize(), h);
  return h;
}

std::string CacheFileName(const std::string& dir, const Image& im, size_t idx) {
  std::string name = im.name.empty() ? (Str() << "image_" << idx).str() : im.name;
  for (char& c : name)
    if (c == '/' || c == '\\' || c == ' ') c = '_';
  return dir + "/" + name + ".feat";
}

}  // namespace

std::string FeatureTypeName(FeatureType type) {
  switch (type) {
    case FeatureType::kSift: return "sift";
    case FeatureType::kOrb: return "orb";
    case FeatureType::kAkaze: return "akaze";
  }
  return "sift";
}

FeatureType FeatureTypeFromName(const std::string& name) {
  if (name == "sift") return FeatureType::kSift;
  if (name == "orb") return FeatureType::kOrb;
  if (name == "akaze") return FeatureType::kAkaze;
  throw Error("unknown feature type '" + name + "' (expected sift, orb or akaze)",
              "", "--features");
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
  if (!(stretch_low_percent >= 0 && stretch_low_percent < stretch_high_percent &&
        stretch_high_percent <= 100))
    return fail("need 0 <= stretch_low_percent < stretch_high_percent <= 100");
  if (!(clahe_clip_limit > 0) || clahe_tile_grid < 1)
    return fail("CLAHE clip limit and tile grid must be positive");
  if (!(sift_contrast_threshold > 0) || !(sift_edge_threshold > 0) ||
      sift_octave_layers < 1 || !(sift_sigma > 0))
    return fail("SIFT parameters must be positive");
  if (!(orb_scale_factor > 1) || orb_levels < 1 || orb_fast_threshold < 1)
    return fail("ORB parameters out of range");
  if (!(akaze_threshold > 0)) return fail("akaze_threshold must be > 0");
  if (num_threads < 0) return fail("num_threads must be >= 0");
  return true;
}

std::string FeatureOptions::CacheKey() const {
  // v2: SIFT keypoints corrected for OpenCV's 0.25 px pyramid bias.
  return Str() << "v2|" << FeatureTypeName(type) << "|" << root_sift << "|"
               << features_per_megapixel << "|" << min_features << "|"
               << max_features << "|" << max_image_size_px << "|"
               << static_cast<int>(contrast) << "|" << stretch_low_percent
               << "|" << stretch_high_percent << "|" << clahe_clip_limit << "|"
               << clahe_tile_grid << "|" << sift_contrast_threshold << "|"
               << sift_edge_threshold << "|" << sift_octave_layers << "|"
               << sift_sigma << "|" << orb_scale_factor << "|" << orb_levels
               << "|" << orb_fast_threshold << "|" << akaze_threshold;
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
    auto clahe = cv::createCLAHE(o.clahe_clip_limit,
                                 cv::Size(o.clahe_tile_grid, o.clahe_tile_grid));
    cv::Mat eq;
    clahe->apply(out, eq);
    out = eq;
  }
  return out;
}

ImageFeatures ExtractImageFeatures(const FeatureOptions& o, const cv::Mat& image) {
  ImageFeatures feats;
  feats.width = image.cols;
  feats.height = image.rows;
  if (image.empty()) return feats;
  cv::Mat gray = NormalizeContrast(o, image);
  double scale = 1.0;  // extraction px -> full px
  const int longest = std::max(image.cols, image.rows);
  if (o.max_image_size_px > 0 && longest > o.max_image_size_px) {
    scale = static_cast<double>(longest) / o.max_image_size_px;
    cv::Mat small;
    cv::resize(gray, small, cv::Size(), 1.0 / scale, 1.0 / scale, cv::INTER_AREA);
    gray = small;
  }
  const int target = TargetCount(o, gray.cols, gray.rows);

  std::vector<cv::KeyPoint> kps;
  cv::Mat desc;
  switch (o.type) {
    case FeatureType::kSift: {
      auto sift = cv::SIFT::create(target, o.sift_octave_layers,
                                   o.sift_contrast_threshold,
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
      auto orb = cv::ORB::create(target, static_cast<float>(o.orb_scale_factor),
                                 o.orb_levels, 31, 0, 2, cv::ORB::HARRIS_SCORE,
                                 31, o.orb_fast_threshold);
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
  const cv::Mat bgr = ToBgr8(image);
  feats.keypoints.reserve(kps.size());
  for (const auto& kp : kps) {
    // OpenCV keypoints at the downscaled image: map pixel centres back.
    const float x = static_cast<float>((kp.pt.x + 0.5) * scale - 0.5);
    const float y = static_cast<float>((kp.pt.y + 0.5) * scale - 0.5);
    feats.keypoints.emplace_back(x, y);
    feats.scales.push_back(static_cast<float>(kp.size * scale));
    const int xi = std::clamp(static_cast<int>(std::lround(x)), 0, bgr.cols - 1);
    const int yi = std::clamp(static_cast<int>(std::lround(y)), 0, bgr.rows - 1);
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
  if (!in || std::memcmp(magic, kCacheMagic, 8) != 0 || stored_key != key)
    return false;
  const int n = header[2], cols = header[3], type = header[4];
  if (n < 0 || cols < 0 || cols > 4096 || (type != CV_32F && type != CV_8U))
    return false;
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
    const int32_t header[5] = {f.width, f.height, static_cast<int32_t>(f.size()),
                               desc.cols, desc.type()};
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
                               const std::string& cache_dir,
                               std::vector<ImageFeatures>* features) {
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
  int extracted = 0, cached = 0, failed = 0;
  const int threads = options.num_threads > 0 ? options.num_threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic) num_threads(threads) \
    reduction(+ : extracted, cached, failed)
  for (int i = 0; i < n; ++i) {
    if (Sink().IsCancelled()) continue;  // no throw inside OpenMP: skip, throw after
    const Image& im = scene.images[i];
    const bool in_memory = !im.pixels.empty();
    const uint64_t key = in_memory ? PixelKey(im.pixels, option_key)
                                   : FileKey(im.path, option_key);
    const std::string cache_path =
        cache_dir.empty() ? std::string() : CacheFileName(cache_dir, im, i);
    ImageFeatures& f = (*features)[i];
    if (!cache_path.empty() && ReadFeatureCache(cache_path, key, &f)) {
      ++cached;
    } else {
      cv::Mat pixels;
      try {
        pixels = in_memory ? im.pixels : ReadImage(im.path);
      } catch (const Error& e) {
        LogWarning("features", Str() << "skipping unreadable image: " << e.what());
        ++failed;
      }
      if (!pixels.empty()) {
        f = ExtractImageFeatures(options, pixels);
        ++extracted;
        if (!cache_path.empty()) {
          try {
            WriteFeatureCache(cache_path, key, f);
          } catch (const Error& e) {
            LogWarning("features", e.what());
          }
        }
      }
    }
    progress.Step();
  }
  ThrowIfCancelled();
  progress.Finish();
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
  LogInfo("features", Str() << FeatureTypeName(options.type) << ": " << n
                            << " images (" << extracted << " extracted, " << cached
                            << " cached, " << failed << " failed), median "
                            << summary.median_keypoints << " keypoints, "
                            << summary.seconds << " s");
  return summary;
}

}  // namespace evortho
