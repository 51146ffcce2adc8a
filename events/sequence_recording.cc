// The sensor-sequence folder (docs/formats.md) as a Recording: the files
// evortho simulate writes, already on one clock.
#include "events/recording_kinds.h"

#include <filesystem>
#include <optional>

#include "core/error.h"
#include "core/logging.h"
#include "io/csv.h"
#include "io/event_stats.h"
#include "io/image_io.h"

namespace evortho {
namespace {

namespace fs = std::filesystem;

std::vector<ImuRateSample> ReadImuCsv(const std::string& path) {
  const CsvTable table = CsvTable::Read(path);
  const int ct = table.Column("t"), cx = table.Column("wx"), cy = table.Column("wy"),
            cz = table.Column("wz");
  const int ax = table.HasColumn("ax") ? table.Column("ax") : -1;
  const int ay = table.HasColumn("ay") ? table.Column("ay") : -1;
  const int az = table.HasColumn("az") ? table.Column("az") : -1;
  std::vector<ImuRateSample> imu(table.NumRows());
  for (size_t r = 0; r < table.NumRows(); ++r) {
    imu[r].t_s = table.GetDouble(r, ct);
    imu[r].omega_rad_s =
        Eigen::Vector3d(table.GetDouble(r, cx), table.GetDouble(r, cy), table.GetDouble(r, cz));
    if (ax >= 0 && ay >= 0 && az >= 0) {
      imu[r].accel_m_s2 =
          Eigen::Vector3d(table.GetDouble(r, ax), table.GetDouble(r, ay), table.GetDouble(r, az));
    }
    if (r > 0 && imu[r].t_s < imu[r - 1].t_s) {
      throw Error("IMU times must not decrease (" + table.Where(r, ct) + ")", path, "t");
    }
  }
  return imu;
}

std::vector<RangeSample> ReadRangeCsv(const std::string& path) {
  const CsvTable table = CsvTable::Read(path);
  const int ct = table.Column("t"), cr = table.Column("range_m");
  std::vector<RangeSample> range(table.NumRows());
  for (size_t r = 0; r < table.NumRows(); ++r) {
    range[r].t_s = table.GetDouble(r, ct);
    // Empty / NaN cells are "no return", filtered by the altitude stage.
    range[r].range_m = table.GetDoubleOr(r, cr, NAN);
    if (r > 0 && range[r].t_s < range[r - 1].t_s) {
      throw Error("range times must not decrease (" + table.Where(r, ct) + ")", path, "t");
    }
  }
  return range;
}

class SequenceRecording : public Recording {
 public:
  SequenceRecording(const std::string& dir, const RecordingOptions& options)
      : dir_(dir), options_(options) {
    if (!fs::is_directory(dir)) throw Error("sequence folder not found", dir);
  }

  RecordingDescription Describe() override {
    RecordingDescription d;
    d.kind = RecordingKind::kSequenceFolder;
    d.path = dir_;
    d.calibration_source = CalibrationSource();
    if (auto e = TryResolve()) d.files.push_back(*e);
    for (const auto& [name, path] : SequenceSensorCsvs(dir_)) {
      const SensorCsvStats s = SummarizeSensorCsv(path, name);
      d.files.push_back(path);
      RecordingStream st;
      st.name = name;
      st.type = "csv";
      st.role = name == "rgb/frames" ? "rgb" : name.rfind("sync/", 0) == 0 ? "trigger" : name;
      st.messages = s.rows;
      st.t_first_s = s.t_first_s;
      st.t_last_s = s.t_last_s;
      d.streams.push_back(st);
    }
    return d;
  }

  std::string CalibrationSource() override {
    return options_.calib_path.empty() ? dir_ + "/calib.yaml" : options_.calib_path;
  }

  std::vector<KalibrCamera> Cameras() override {
    const std::string path = CalibrationSource();
    if (!fs::exists(path)) throw Error("missing calibration", path);
    return ReadKalibrCamchain(path);
  }

  std::vector<RecordingFrame> RgbFrames() override {
    const std::string path = dir_ + "/rgb/frames.csv";
    if (!fs::exists(path)) throw Error("missing RGB frame list", path);
    const CsvTable table = CsvTable::Read(path);
    const int cf = table.Column("file"), ct = table.Column("t");
    std::vector<RecordingFrame> frames;
    files_.clear();
    for (size_t r = 0; r < table.NumRows(); ++r) {
      RecordingFrame f{table.GetDouble(r, ct), table.GetString(r, cf)};
      if (!frames.empty() && f.t_s <= frames.back().t_s) {
        throw Error("frame times must increase (" + table.Where(r, ct) + ")", path, "t");
      }
      files_.push_back(dir_ + "/rgb/" + f.name);
      frames.push_back(f);
    }
    if (frames.empty()) throw Error("no RGB frames", path);
    return frames;
  }

  cv::Mat ReadRgb(size_t index) override {
    if (index >= files_.size())
      throw Error("RGB frame index out of range (call RgbFrames first)", dir_);
    return ReadImage(files_[index]);
  }

  std::string GnssSource() override {
    return options_.gnss_path.empty() ? dir_ + "/gnss.csv" : options_.gnss_path;
  }

  std::vector<GnssSample> GnssTrack() override {
    const std::string path = GnssSource();
    if (!fs::exists(path)) throw Error("missing GNSS track", path);
    const GnssFile gnss = ReadGnssFile(path);
    if (gnss.kind != GnssFile::Kind::kTrack || gnss.track.empty()) {
      throw Error("expected a GNSS track with column t", path, "t");
    }
    return gnss.track;
  }

  std::vector<ImuRateSample> Imu() override {
    const std::string path = dir_ + "/imu.csv";
    return fs::exists(path) ? ReadImuCsv(path) : std::vector<ImuRateSample>{};
  }

  std::vector<RangeSample> Range() override {
    const std::string path = dir_ + "/range.csv";
    return fs::exists(path) ? ReadRangeCsv(path) : std::vector<RangeSample>{};
  }

  std::unique_ptr<EventReader> OpenEvents() override { return OpenEventReader(dir_); }

 private:
  std::optional<std::string> TryResolve() {
    try {
      return ResolveEventRecording(dir_);
    } catch (const Error&) {
      return std::nullopt;
    }
  }

  std::string dir_;
  RecordingOptions options_;
  std::vector<std::string> files_;
};

}  // namespace

std::unique_ptr<Recording> OpenSequenceRecording(const std::string& dir,
                                                 const RecordingOptions& options) {
  return std::make_unique<SequenceRecording>(dir, options);
}

}  // namespace evortho
