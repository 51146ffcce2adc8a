#include "io/frames_folder.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "core/error.h"
#include "core/logging.h"
#include "io/csv.h"
#include "io/exif.h"
#include "io/gnss.h"
#include "io/image_io.h"
#include "io/input_checks.h"
#include "io/kalibr.h"

namespace evortho {
namespace fs = std::filesystem;
namespace {

constexpr const char* kStage = "load";

struct Frame {
  std::string name;
  std::string path;
  double t_s = std::numeric_limits<double>::quiet_NaN();
  double range_m = std::numeric_limits<double>::quiet_NaN();
  double range_sigma_m = std::numeric_limits<double>::quiet_NaN();
  ExifInfo exif;
  bool ok = true;
  std::string why;
};

void Skip(Frame* f, const std::string& why, bool strict, FramesFolderSummary* s) {
  if (strict) throw Error(why, f->path);
  f->ok = false;
  f->why = why;
  LogWarning(kStage, f->name + ": " + why + " (skipped)");
  s->skipped.push_back(f->name + ": " + why);
}

// Decoder warnings of an image that did decode (e.g. "Corrupt JPEG data"):
// named, and an error under --strict.
void ReportDecoderWarnings(const Frame& f, const std::vector<std::string>& warnings, bool strict) {
  if (warnings.empty() || !f.ok) return;
  std::string all;
  for (const std::string& w : warnings) all += (all.empty() ? "" : "; ") + w;
  if (strict) throw Error("decoder warnings (refused under --strict): " + all, f.path);
  LogWarning(kStage, f.name + ": " + all + " (used; --strict refuses it)");
}

// When every image was skipped, the first reason is the error (e.g. a
// camera.yaml of another resolution), not a later "no position" one.
void RefuseIfNoneUsable(const std::vector<Frame>& frames, const std::string& dir) {
  for (const Frame& f : frames)
    if (f.ok) return;
  throw Error(Str() << "none of the " << frames.size() << " images is usable; first: "
                    << frames.front().name << ": " << frames.front().why,
              dir);
}

// Camera positions as a whole (io/input_checks.h).
void CheckPositions(const std::vector<Frame>& frames,
                    const std::vector<std::optional<ImageGnss>>& positions, bool strict,
                    const std::string& source) {
  std::vector<Geodetic> g;
  for (size_t i = 0; i < frames.size(); ++i)
    if (frames[i].ok && positions[i]) g.push_back(positions[i]->geodetic);
  for (const std::string& problem : CheckCameraPositions(g)) {
    if (strict) throw Error(problem + " (refused under --strict)", source);
    LogWarning(kStage, source + ": " + problem);
  }
}

// The frames in order: frames.csv (file,t[,range,range_sigma]) when
// present, else every image of the folder by name.
std::vector<Frame> ListFrames(const std::string& dir, const std::vector<std::string>& names,
                              const std::string& frames_csv) {
  std::vector<Frame> frames;
  if (fs::exists(frames_csv)) {
    const CsvTable t = CsvTable::Read(frames_csv);
    const int cf = t.Column("file");
    const int ct = t.Column("t");
    RefuseDuplicateImageRows(t, cf);
    // Optional range finder columns (prepare writes them): distance along
    // the optical axis and its sigma, both in metres.
    const int cr = t.HasColumn("range") ? t.Column("range") : -1;
    const int crs = t.HasColumn("range_sigma") ? t.Column("range_sigma") : -1;
    if (cr >= 0 && crs < 0)
      throw Error("a range column needs a range_sigma column", frames_csv, "range_sigma");
    const std::set<std::string> present(names.begin(), names.end());
    double last_t = -std::numeric_limits<double>::infinity();
    for (size_t r = 0; r < t.NumRows(); ++r) {
      Frame f;
      f.name = fs::path(t.GetString(r, cf)).filename().string();
      f.t_s = t.GetDouble(r, ct);
      if (!(f.t_s > last_t))
        throw Error("time is not strictly increasing", frames_csv, t.Where(r, ct));
      last_t = f.t_s;
      if (cr >= 0) {
        f.range_m = t.GetDoubleOr(r, cr, std::numeric_limits<double>::quiet_NaN());
        f.range_sigma_m = t.GetDoubleOr(r, crs, std::numeric_limits<double>::quiet_NaN());
        if (!std::isnan(f.range_m) && !(std::isfinite(f.range_m) && f.range_m > 0))
          throw Error("range must be a positive distance in metres (or empty)", frames_csv,
                      t.Where(r, cr));
        if (!std::isnan(f.range_m) && !(std::isfinite(f.range_sigma_m) && f.range_sigma_m > 0))
          throw Error("range_sigma must be a positive distance in metres where range is given",
                      frames_csv, t.Where(r, crs));
      }
      if (!present.count(f.name))
        throw Error("listed image not found in the folder: " + f.name, frames_csv, t.Where(r, cf));
      f.path = (fs::path(dir) / f.name).string();
      frames.push_back(f);
    }
    if (frames.empty()) throw Error("frames.csv lists no images", frames_csv);
    if (frames.size() < names.size())
      LogWarning(kStage, Str() << (names.size() - frames.size())
                               << " images not listed in frames.csv are ignored");
  } else {
    for (const auto& n : names) {
      Frame f;
      f.name = n;
      f.path = (fs::path(dir) / n).string();
      frames.push_back(f);
    }
  }
  return frames;
}

// EXIF of every frame (and a full decode with verify_pixels), in parallel;
// unreadable frames skipped.
void ReadFrameMetadata(const FramesFolderOptions& options, std::vector<Frame>* frames_io,
                       FramesFolderSummary* out) {
  std::vector<Frame>& frames = *frames_io;
  FramesFolderSummary& summary = *out;
  std::vector<std::string> errors(frames.size());
  std::vector<std::vector<std::string>> warnings(frames.size());
  {
    ProgressCounter progress("load", static_cast<int64_t>(frames.size()));
#pragma omp parallel for schedule(dynamic)
    for (size_t i = 0; i < frames.size(); ++i) {
      try {
        frames[i].exif = ReadExif(frames[i].path);
        if (options.verify_pixels) {
          const cv::Mat img = ReadImage(frames[i].path, &warnings[i]);
          frames[i].exif.width = img.cols;
          frames[i].exif.height = img.rows;
          frames[i].exif.bits_per_sample = img.depth() == CV_16U ? 16 : 8;
        }
      } catch (const Error& e) {
        errors[i] = e.message();
      }
      progress.Step();
    }
  }
  for (size_t i = 0; i < frames.size(); ++i) {
    if (!errors[i].empty()) Skip(&frames[i], errors[i], options.strict, &summary);
    ReportDecoderWarnings(frames[i], warnings[i], options.strict);
  }
}

// One bit depth per folder: the mosaic keeps the input's depth (8-bit
// Byte or 16-bit UInt16 GeoTIFF), so a folder mixing them is refused,
// naming the first image of the other depth (docs/formats.md).
void RefuseMixedBitDepths(const std::vector<Frame>& frames) {
  const Frame* first = nullptr;
  for (const Frame& f : frames) {
    if (!f.ok || f.exif.bits_per_sample == 0) continue;
    if (!first) {
      first = &f;
    } else if (f.exif.bits_per_sample != first->exif.bits_per_sample) {
      throw Error(Str() << "mixed bit depths in one frames folder: this image is "
                        << f.exif.bits_per_sample << "-bit but " << first->name << " is "
                        << first->exif.bits_per_sample
                        << "-bit (convert the images to one depth or build them separately)",
                  f.path, "bit depth");
    }
  }
}

// Cameras: the Kalibr file (`camera_path`, all frames of its resolution) or
// one camera per image size from the EXIF focal length; returns the EXIF
// cameras by size.
std::map<std::pair<int, int>, int> SetUpCameras(const FramesFolderOptions& options,
                                                const std::string& camera_path,
                                                std::vector<Frame>* frames_io, Scene* scene_io,
                                                FramesFolderSummary* out) {
  std::vector<Frame>& frames = *frames_io;
  Scene& scene = *scene_io;
  FramesFolderSummary& summary = *out;
  std::map<std::pair<int, int>, int> size_to_camera;
  if (!camera_path.empty()) {
    const auto cams = ReadKalibrCamchain(camera_path);
    Camera cam = cams.front().camera;
    cam.camera_id = 1;
    scene.cameras[1] = cam;
    scene.calibrated_camera_ids.insert(1);
    summary.camera_source = "kalibr " + camera_path;
    for (auto& f : frames) {
      if (!f.ok) continue;
      if (f.exif.width != cam.width || f.exif.height != cam.height)
        Skip(&f,
             Str() << "image size " << f.exif.width << "x" << f.exif.height
                   << " differs from the calibration's resolution " << cam.width << "x"
                   << cam.height << " (" << camera_path << ")",
             options.strict, &summary);
    }
  } else {
    summary.camera_source = "exif";
    for (auto& f : frames) {
      if (!f.ok) continue;
      const auto focal = FocalLengthPixels(f.exif);
      if (!focal) {
        Skip(&f, "no camera calibration (--camera / camera.yaml) and no EXIF focal length",
             options.strict, &summary);
        continue;
      }
      const auto key = std::make_pair(f.exif.width, f.exif.height);
      if (!size_to_camera.count(key)) {
        Camera cam;
        cam.camera_id = static_cast<int>(scene.cameras.size()) + 1;
        cam.width = f.exif.width;
        cam.height = f.exif.height;
        cam.fx = cam.fy = *focal;
        cam.cx = 0.5 * (cam.width - 1);
        cam.cy = 0.5 * (cam.height - 1);
        scene.cameras[cam.camera_id] = cam;
        size_to_camera[key] = cam.camera_id;
      }
    }
  }
  return size_to_camera;
}

// Positions from the first source that applies: `gnss_path` (a track at the
// frame times, per image or geo.txt), else EXIF GPS.
std::vector<std::optional<ImageGnss>> FramePositions(
    const std::string& dir, const FramesFolderOptions& options, const std::string& gnss_path,
    const std::string& frames_csv, std::vector<Frame>* frames_io, FramesFolderSummary* out) {
  std::vector<Frame>& frames = *frames_io;
  FramesFolderSummary& summary = *out;
  std::vector<std::optional<ImageGnss>> positions(frames.size());
  if (!gnss_path.empty()) {
    const GnssFile g = ReadGnssFile(gnss_path);
    if (g.kind == GnssFile::Kind::kTrack) {
      summary.position_source = "gnss track " + gnss_path;
      if (!fs::exists(frames_csv))
        throw Error(
            "a GNSS track (t column) needs frame times: add frames.csv (file,t) to the folder",
            gnss_path, "t");
      for (size_t i = 0; i < frames.size(); ++i) {
        if (!frames[i].ok) continue;
        const auto s = InterpolateTrack(g.track, frames[i].t_s);
        if (!s)
          throw Error(Str() << "frame " << frames[i].name
                            << " at t=" << FormatDouble(frames[i].t_s, 12)
                            << " s is outside the GNSS time range ["
                            << FormatDouble(g.track.front().t_s, 12) << ", "
                            << FormatDouble(g.track.back().t_s, 12) << "]",
                      gnss_path, "t");
        positions[i] = ImageGnss{s->geodetic, std::nullopt, s->h_acc_m, s->v_acc_m};
      }
    } else {
      summary.position_source =
          (g.kind == GnssFile::Kind::kGeoTxt ? "geo.txt " : "per-image csv ") + gnss_path;
      for (size_t i = 0; i < frames.size(); ++i) {
        if (!frames[i].ok) continue;
        auto it = g.images.find(frames[i].name);
        if (it == g.images.end()) {
          Skip(&frames[i], "no position in " + gnss_path, options.strict, &summary);
          continue;
        }
        positions[i] = it->second;
      }
    }
  } else {
    summary.position_source = "exif";
    int with_gps = 0;
    for (const auto& f : frames) with_gps += (f.ok && f.exif.gps) ? 1 : 0;
    if (with_gps == 0)
      throw Error("images have no EXIF GPS position and no --gnss file was given", dir);
    for (size_t i = 0; i < frames.size(); ++i) {
      if (!frames[i].ok) continue;
      if (!frames[i].exif.gps) {
        Skip(&frames[i], "no EXIF GPS position", options.strict, &summary);
        continue;
      }
      try {
        CheckGeodetic(*frames[i].exif.gps, frames[i].path);
      } catch (const Error& e) {
        Skip(&frames[i], e.message() + " (" + e.field() + ")", options.strict, &summary);
        continue;
      }
      positions[i] = ImageGnss{*frames[i].exif.gps, frames[i].exif.gimbal};
      // A claimed accuracy must be a positive finite distance to be used.
      const auto acc = [](const std::optional<double>& a) {
        return a && std::isfinite(*a) && *a > 0 ? *a : std::numeric_limits<double>::quiet_NaN();
      };
      positions[i]->h_acc_m = acc(frames[i].exif.gps_h_acc_m);
      positions[i]->v_acc_m = acc(frames[i].exif.gps_v_acc_m);
    }
  }
  return positions;
}

// The site frame at the mean position (lowest altitude as origin height) and
// one image per usable frame with its prior, camera and time.
void AddImages(const std::string& dir, const std::vector<Frame>& frames,
               const std::vector<std::optional<ImageGnss>>& positions,
               const std::string& camera_path,
               const std::map<std::pair<int, int>, int>& size_to_camera, Scene* scene_io) {
  Scene& scene = *scene_io;
  double lat = 0, lon = 0, alt_min = std::numeric_limits<double>::infinity();
  int n = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    if (!frames[i].ok || !positions[i]) continue;
    lat += positions[i]->geodetic.lat_deg;
    lon += positions[i]->geodetic.lon_deg;
    alt_min = std::min(alt_min, positions[i]->geodetic.alt_m);
    ++n;
  }
  if (n == 0) throw Error("no usable image with a position", dir);
  scene.site = SiteFrame(Geodetic{lat / n, lon / n, alt_min});

  int next_id = 1;
  for (size_t i = 0; i < frames.size(); ++i) {
    if (!frames[i].ok || !positions[i]) continue;
    Image im;
    im.image_id = next_id++;
    im.name = frames[i].name;
    im.path = frames[i].path;
    im.camera_id =
        camera_path.empty() ? size_to_camera.at({frames[i].exif.width, frames[i].exif.height}) : 1;
    im.t_s = std::isfinite(frames[i].t_s) ? frames[i].t_s
                                          : frames[i].exif.t_s.value_or(static_cast<double>(i));
    im.prior.valid = true;
    im.prior.geodetic = positions[i]->geodetic;
    im.prior.position_in_world = scene.site.EnuFromGeodetic(positions[i]->geodetic);
    const double h = positions[i]->h_acc_m, v = positions[i]->v_acc_m;
    im.prior.sigma_m = Eigen::Vector3d(h, h, v);
    im.prior.relative_altitude_m = frames[i].exif.relative_altitude_m;
    im.range_m = frames[i].range_m;
    im.range_sigma_m = frames[i].range_sigma_m;
    im.attitude = positions[i]->attitude;
    if (!im.attitude && frames[i].exif.gimbal) im.attitude = frames[i].exif.gimbal;
    scene.images.push_back(std::move(im));
  }
}

}  // namespace

std::vector<std::string> ListImageFiles(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string name = e.path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    if (IsImageFileName(name)) names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  return names;
}

Scene LoadFramesFolder(const std::string& dir, const FramesFolderOptions& options,
                       FramesFolderSummary* summary_out) {
  Timer timer;
  FramesFolderSummary summary;
  if (!fs::exists(dir)) throw Error("frames folder not found", dir);
  if (!fs::is_directory(dir)) throw Error("not a folder (expected a frames folder)", dir);
  const std::vector<std::string> names = ListImageFiles(dir);
  if (names.empty())
    throw Error("no images (*.png *.jpg *.jpeg *.tif *.tiff) in frames folder", dir);
  summary.images_found = static_cast<int>(names.size());

  // Frame list and times: frames.csv defines order and time when present.
  const std::string frames_csv = (fs::path(dir) / "frames.csv").string();
  std::vector<Frame> frames = ListFrames(dir, names, frames_csv);

  // Metadata and (optionally) full decode, in parallel.
  ReadFrameMetadata(options, &frames, &summary);
  RefuseMixedBitDepths(frames);

  // Camera.
  Scene scene;
  std::string camera_path = options.camera_path;
  if (camera_path.empty() && fs::exists(fs::path(dir) / "camera.yaml"))
    camera_path = (fs::path(dir) / "camera.yaml").string();
  const std::map<std::pair<int, int>, int> size_to_camera =
      SetUpCameras(options, camera_path, &frames, &scene, &summary);

  RefuseIfNoneUsable(frames, dir);

  // Positions, the first that applies.
  std::string gnss_path = options.gnss_path;
  if (gnss_path.empty()) {
    for (const char* n : {"geo.csv", "geo.txt"})
      if (fs::exists(fs::path(dir) / n)) {
        gnss_path = (fs::path(dir) / n).string();
        break;
      }
  }
  const std::vector<std::optional<ImageGnss>> positions =
      FramePositions(dir, options, gnss_path, frames_csv, &frames, &summary);

  CheckPositions(frames, positions, options.strict, gnss_path.empty() ? dir : gnss_path);

  AddImages(dir, frames, positions, camera_path, size_to_camera, &scene);
  summary.images_loaded = static_cast<int>(scene.images.size());
  summary.seconds = timer.ElapsedSeconds();
  LogInfo(kStage,
          Str() << summary.images_loaded << " of " << summary.images_found << " images loaded from "
                << dir << " (positions: " << summary.position_source
                << ", camera: " << summary.camera_source << ", site " << scene.site.utm().Name()
                << ") in " << FormatDouble(summary.seconds, 3) << " s");
  if (summary_out) *summary_out = summary;
  return scene;
}

}  // namespace evortho
