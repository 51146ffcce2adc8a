#include "tests/e2e/repro_build.h"

#include <malloc.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <gdal_priv.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "core/seed.h"
#include "tests/sfm/synthetic.h"

// Under AddressSanitizer, malloc is ASan's: glibc's mallinfo2 sees nothing.
#if defined(__SANITIZE_ADDRESS__)
#define EVORTHO_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define EVORTHO_ASAN 1
#endif
#endif
#ifndef EVORTHO_ASAN
#define EVORTHO_ASAN 0
#endif
#if EVORTHO_ASAN
// The sanitizer runtime's count (gcc ships no allocator_interface.h).
extern "C" size_t __sanitizer_get_current_allocated_bytes();
#endif

namespace evortho::testing {

ReproScene MakeReproScene(int per_strip, int width, int height) {
  SyntheticSurvey s;
  s.strips = 2;
  s.per_strip = per_strip;
  s.width = width;
  s.height = height;
  std::vector<Rigid3d> truth;
  const Scene scene = RenderSurvey(s, &truth);
  ReproScene out;
  out.camera = scene.cameras.at(1);
  for (const Image& im : scene.images) {
    Frame f;
    cv::cvtColor(im.pixels, f.image, cv::COLOR_GRAY2BGR);
    f.name = im.name;
    f.t_s = im.t_s;
    f.gnss = im.prior.geodetic;
    f.h_acc_m = 0.05;
    f.v_acc_m = 0.1;
    out.frames.push_back(f);
  }
  return out;
}

BuildChecksums BuildAndHash(const ReproScene& scene, const std::string& dir, int threads) {
  CallContext context;
  context.num_threads = threads;
  return BuildAndHash(context, scene, dir);
}

BuildChecksums BuildAndHash(const CallContext& context, const ReproScene& scene,
                            const std::string& dir) {
  std::filesystem::create_directories(dir);
  BuildOptions o;
  o.ortho.resolution_m = 0.1;
  o.work_dir = dir + "/work";
  const BuildSummary s =
      BuildMosaicFromFrames(context, o, scene.camera, scene.frames, dir + "/m.tif");
  BuildChecksums c;
  c.mosaic = HashMosaic(dir + "/m.tif");
  c.report = ReportWithoutTimings(s.report_json_path);
  c.mode_used = s.mode_used;
  return c;
}

uint64_t HashMosaic(const std::string& path) {
  GDALAllRegister();
  GDALDatasetUniquePtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY));
  if (!ds) throw std::runtime_error("cannot open " + path);
  const int w = ds->GetRasterXSize(), h = ds->GetRasterYSize(), bands = ds->GetRasterCount();
  uint64_t hash = SeedFromBytes(&w, sizeof w);
  hash = SeedFromBytes(&h, sizeof h, hash);
  double gt[6] = {0, 0, 0, 0, 0, 0};
  ds->GetGeoTransform(gt);
  hash = SeedFromBytes(gt, sizeof gt, hash);
  hash = SeedFromString(ds->GetProjectionRef(), hash);
  std::vector<uint8_t> row(w);
  for (int b = 1; b <= bands; ++b) {
    GDALRasterBand* band = ds->GetRasterBand(b);
    for (int y = 0; y < h; ++y) {
      if (band->RasterIO(GF_Read, 0, y, w, 1, row.data(), w, 1, GDT_Byte, 0, 0) != CE_None)
        throw std::runtime_error("cannot read " + path);
      hash = SeedFromBytes(row.data(), row.size(), hash);
    }
  }
  return hash;
}

namespace {

bool IsVolatileKey(const std::string& k) {
  auto ends_with = [&](const std::string& s) {
    return k.size() >= s.size() && k.compare(k.size() - s.size(), s.size(), s) == 0;
  };
  return k == "seconds" || ends_with("_seconds") || k == "timings" || k.rfind("peak_rss", 0) == 0 ||
         k == "mosaic" || k == "path";
}

void Strip(nlohmann::json* j) {
  if (j->is_object()) {
    for (auto it = j->begin(); it != j->end();) {
      if (IsVolatileKey(it.key())) {
        it = j->erase(it);
      } else {
        Strip(&it.value());
        ++it;
      }
    }
  } else if (j->is_array()) {
    for (auto& v : *j) Strip(&v);
  }
}

}  // namespace

std::string ReportWithoutTimings(const std::string& json_path) {
  std::ifstream in(json_path);
  if (!in) throw std::runtime_error("cannot read " + json_path);
  nlohmann::json j = nlohmann::json::parse(in);
  Strip(&j);
  return j.dump(1);
}

int64_t CurrentRssBytes() {
  std::ifstream in("/proc/self/statm");
  int64_t size = 0, resident = 0;
  in >> size >> resident;
  return resident * sysconf(_SC_PAGESIZE);
}

int64_t HeapInUseBytes() {
#if EVORTHO_ASAN
  return static_cast<int64_t>(__sanitizer_get_current_allocated_bytes());
#else
  const struct mallinfo2 m = mallinfo2();
  return static_cast<int64_t>(m.uordblks + m.hblkhd);
#endif
}

}  // namespace evortho::testing
