// A ROS 2 bag (one .mcap or a rosbag2 folder of splits) as a Recording.
// One indexing scan at open decodes the small topics (IMU, GNSS, range,
// triggers) whole, remembers where each image message lives, and decodes the
// event packets once to learn their sensor-time range, the EXT_TRIGGER pulses
// and a decoder checkpoint per chunk, so later windows are decoded from the
// nearest chunk on. Host stamps are then mapped onto the event clock.
#include "events/recording_kinds.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <filesystem>
#include <mutex>
#include <optional>
#include <set>

#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "events/bag_topics.h"
#include "events/sync.h"
#include "io/bayer.h"
#include "io/event_raw.h"
#include "io/mcap.h"
#include "io/ros2_image.h"
#include "io/ros2_messages.h"

namespace evortho {
namespace {

namespace fs = std::filesystem;

// EVT3 or EVT2 words of event packets, decoder state carried across packets.
// Decodes into an internal buffer that only grows (no per-packet zeroing of
// the worst-case 12 events per word).
class PacketDecoder {
 public:
  // Decodes one packet; the events (sensor microseconds) stay valid until
  // the next call. Triggers are appended.
  struct Decoded {
    const Event* data = nullptr;
    size_t size = 0;
    const Event* begin() const { return data; }
    const Event* end() const { return data + size; }
    bool empty() const { return size == 0; }
    const Event& front() const { return data[0]; }
  };
  Decoded Decode(const RosEventPacket& packet, std::vector<Trigger>* triggers,
                 const std::string& where) {
    if (packet.is_bigendian)
      throw Error("big-endian event packets are not supported", where, "is_bigendian");
    size_t n_out = 0;
    if (packet.encoding == "evt3") {
      const size_t n = packet.events.size / 2;
      words16_.resize(n);
      if (n) std::memcpy(words16_.data(), packet.events.data, n * 2);
      Grow(n * Evt3Decoder::kMaxEventsPerWord);
      n_out = evt3_.Decode(words16_.data(), n, buffer_.data(), triggers);
    } else if (packet.encoding == "evt2") {
      const size_t n = packet.events.size / 4;
      words32_.resize(n);
      if (n) std::memcpy(words32_.data(), packet.events.data, n * 4);
      Grow(n);
      n_out = evt2_.Decode(words32_.data(), n, buffer_.data(), triggers);
    } else {
      throw Error("event encoding '" + packet.encoding + "' is not supported (evt3, evt2)", where,
                  "encoding");
    }
    return {buffer_.data(), n_out};
  }
  // Appends one packet's events to *events.
  void DecodeAppend(const RosEventPacket& packet, std::vector<Event>* events,
                    std::vector<Trigger>* triggers, const std::string& where) {
    const Decoded e = Decode(packet, triggers, where);
    events->insert(events->end(), e.begin(), e.end());
  }
  // Copies the decoding state (not the scratch buffers).
  PacketDecoder StateCopy() const {
    PacketDecoder d;
    d.evt3_ = evt3_;
    d.evt2_ = evt2_;
    return d;
  }

 private:
  void Grow(size_t n) {
    if (buffer_.size() < n) buffer_.resize(n);
  }
  Evt3Decoder evt3_;
  Evt2Decoder evt2_;
  std::vector<uint16_t> words16_;
  std::vector<uint32_t> words32_;
  std::vector<Event> buffer_;
};

// Where the event packets of one chunk start, and the decoder state there.
struct EventCheckpoint {
  size_t file = 0;
  uint64_t chunk_offset = 0;
  PacketDecoder state;
  int64_t t_first_us = INT64_MAX;  // first event decoded from here on
  int64_t t_last_us = INT64_MIN;
  int64_t num_events = 0;  // in this chunk's packets
};

// Where one image message lives.
struct ImageRef {
  size_t file = 0;
  uint64_t chunk_offset = 0;
  uint32_t ordinal = 0;  // among this topic's messages of that chunk
  double stamp_s = 0;    // header stamp, host clock
};

struct TopicIndex {
  BagTopic topic;
  std::vector<ImageRef> images;
  std::vector<ImuRateSample> imu;
  std::vector<GnssSample> gnss;
  std::vector<RangeSample> range;
  std::vector<double> trigger_stamps_s;
  // Event topics.
  std::vector<EventCheckpoint> checkpoints;
  std::vector<Trigger> triggers;
  EventGeometry geometry;
  int64_t num_events = 0;
  int64_t t_first_us = INT64_MAX, t_last_us = INT64_MIN;
  std::vector<double> stamp_minus_sensor_s;  // per packet, for --no-sync
  // Decoding state during the scan.
  PacketDecoder decoder;
  uint64_t last_chunk = UINT64_MAX;
  size_t last_file = SIZE_MAX;
  uint32_t in_chunk = 0;
};

// Host stamps relative to the bag's first second: doubles near 1.7e9 s keep
// only 0.2 us, which would shift event windows and bend the clock fit.
// Division (correctly rounded) gives the double a decimal CSV would give.
double Rel(const RosTime& stamp, int64_t base_ns) {
  return static_cast<double>(stamp.ns() - base_ns) / 1e9;
}

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

// Everything the recording needs after the index scan.
struct BagIndex {
  std::string path;
  std::vector<std::string> files;
  std::map<std::string, TopicIndex> topics;
  std::map<SensorRole, std::string> chosen;
  std::vector<std::string> notes;
  ClockModel host_to_events;  // identity until fitted
  int64_t base_ns = 0;        // host stamps are kept relative to this
};

namespace {

void IndexEventPacket(const McapStreamMessage& m, const std::string& file, int64_t base_ns,
                      TopicIndex* t) {
  RosEventPacket packet;
  try {
    packet = DecodeEventPacket(m.message.data, m.message.size);
  } catch (const Error& e) {
    throw Error(e.message(), file, t->topic.name + ": " + e.field());
  }
  if (m.file_index != t->last_file || m.message.chunk_offset != t->last_chunk) {
    EventCheckpoint c;
    c.file = m.file_index;
    c.chunk_offset = m.message.chunk_offset;
    c.state = t->decoder.StateCopy();
    t->checkpoints.push_back(std::move(c));
    t->last_file = m.file_index;
    t->last_chunk = m.message.chunk_offset;
  }
  if (t->geometry.width == 0)
    t->geometry = {static_cast<int>(packet.width), static_cast<int>(packet.height)};
  const PacketDecoder::Decoded events = t->decoder.Decode(packet, &t->triggers, file);
  if (events.empty()) return;
  EventCheckpoint& c = t->checkpoints.back();
  c.num_events += static_cast<int64_t>(events.size);
  for (const Event& e : events) {
    c.t_first_us = std::min(c.t_first_us, e.t_us);
    c.t_last_us = std::max(c.t_last_us, e.t_us);
  }
  t->t_first_us = std::min(t->t_first_us, c.t_first_us);
  t->t_last_us = std::max(t->t_last_us, c.t_last_us);
  t->num_events += static_cast<int64_t>(events.size);
  t->stamp_minus_sensor_s.push_back(Rel(packet.header.stamp, base_ns) - events.front().t_us * 1e-6);
}

void IndexMessage(const McapStreamMessage& m, const std::string& file, int64_t base_ns,
                  TopicIndex* t) {
  const McapMessageView& v = m.message;
  const std::string where = t->topic.name;
  try {
    switch (t->topic.ros_type) {
      case RosType::kEventPacket:
        IndexEventPacket(m, file, base_ns, t);
        return;
      case RosType::kCompressedImage:
      case RosType::kImage: {
        if (m.file_index != t->last_file || v.chunk_offset != t->last_chunk) {
          t->last_file = m.file_index;
          t->last_chunk = v.chunk_offset;
          t->in_chunk = 0;
        }
        const RosHeader h = DecodeHeader(v.data, v.size, RosTypeName(t->topic.ros_type));
        t->images.push_back({m.file_index, v.chunk_offset, t->in_chunk++, Rel(h.stamp, base_ns)});
        return;
      }
      case RosType::kImu: {
        const RosImu imu = DecodeImu(v.data, v.size);
        ImuRateSample s;
        s.t_s = Rel(imu.header.stamp, base_ns);
        s.omega_rad_s = {imu.angular_velocity_rad_s[0], imu.angular_velocity_rad_s[1],
                         imu.angular_velocity_rad_s[2]};
        s.accel_m_s2 = {imu.linear_acceleration_m_s2[0], imu.linear_acceleration_m_s2[1],
                        imu.linear_acceleration_m_s2[2]};
        t->imu.push_back(s);
        return;
      }
      case RosType::kNavSatFix: {
        const RosNavSatFix f = DecodeNavSatFix(v.data, v.size);
        if (!f.has_fix() || !std::isfinite(f.latitude_deg) || !std::isfinite(f.longitude_deg) ||
            !std::isfinite(f.altitude_m)) {
          return;  // no fix: not a position
        }
        GnssSample g;
        g.t_s = Rel(f.header.stamp, base_ns);
        g.geodetic = {f.latitude_deg, f.longitude_deg, f.altitude_m};
        g.h_acc_m = f.h_acc_m();
        g.v_acc_m = f.v_acc_m();
        t->gnss.push_back(g);
        return;
      }
      case RosType::kRange: {
        const RosRange r = DecodeRange(v.data, v.size);
        const bool valid =
            std::isfinite(r.range_m) && r.range_m >= r.min_range_m && r.range_m <= r.max_range_m;
        t->range.push_back(
            {Rel(r.header.stamp, base_ns), valid ? static_cast<double>(r.range_m) : NAN});
        return;
      }
      case RosType::kHeader:
        t->trigger_stamps_s.push_back(Rel(DecodeHeader(v.data, v.size).stamp, base_ns));
        return;
      case RosType::kUnknown:
        return;
    }
  } catch (const Error& e) {
    if (!e.file().empty()) throw;
    throw Error(e.message(), file,
                where + " message " + std::to_string(v.sequence) + ": " + e.field());
  }
}

// Event sensor time placed on the host clock by the median packet stamp
// offset ("trust the stamps"); `why` goes into the note.
void ClockFromStamps(const TopicIndex& ev, const std::string& why, bool warn, BagIndex* index) {
  const double offset = Median(ev.stamp_minus_sensor_s);
  if (!std::isfinite(offset)) throw Error("no event decoded from " + ev.topic.name, index->path);
  index->host_to_events.offset_s = -offset;
  index->host_to_events.source = ev.topic.name + " header stamps";
  index->notes.push_back(Str() << "clocks from stamps (" << why
                               << "): event sensor time placed by the median "
                               << "packet stamp offset " << offset << " s");
  if (warn) LogWarning("prepare", index->notes.back());
}

// Host stamps -> event clock: from the sync pulses, else from the stamps of
// the event packets (median offset), with a note saying which.
void AlignClocks(const RecordingOptions& options, BagIndex* index) {
  const TopicIndex& ev = index->topics.at(index->chosen.at(SensorRole::kEvents));
  ClockModel& model = index->host_to_events;
  model = ClockModel();
  model.sensor = "host";
  const auto trig = index->chosen.find(SensorRole::kTrigger);
  std::vector<double> event_pulses;
  for (const Trigger& t : ev.triggers)
    if (t.value == 1) event_pulses.push_back(t.t_us * 1e-6);
  if (!options.sync) return ClockFromStamps(ev, "--no-sync", false, index);
  if (trig == index->chosen.end()) return ClockFromStamps(ev, "no trigger topic", true, index);
  if (event_pulses.empty())
    return ClockFromStamps(ev, "no EXT_TRIGGER in the event stream", true, index);
  const TopicIndex& tr = index->topics.at(trig->second);
  SyncOptions so;
  so.reference = "events";
  std::vector<ClockModel> clocks;
  try {
    clocks = SynchroniseClocks(
        {{"events", event_pulses}, {"host", tr.trigger_stamps_s}},
        {{"events", ev.topic.name + " (EXT_TRIGGER)"}, {"host", tr.topic.name}}, so);
  } catch (const Error& e) {
    // Pulses without the start pattern cannot be matched one to one.
    return ClockFromStamps(ev, "clock sync failed: " + e.message(), true, index);
  }
  for (const ClockModel& c : clocks)
    if (c.sensor == "host") model = c;
  index->notes.push_back(Str() << "clocks aligned from sync pulses: " << model.matched << " of "
                               << model.pulses << " pulses of " << tr.topic.name
                               << " matched to EXT_TRIGGER, offset " << model.offset_s
                               << " s, drift " << model.drift_ppm << " ppm, residual RMS "
                               << model.residual_rms_s * 1e6 << " us");
}

}  // namespace

class BagRecording;

// Event stream of the bag's event topic, decoded chunk by chunk from the
// checkpoint before each window. Decoded chunks are kept as blocks while
// they reach into the last kKeepBehindUs before the latest window, so
// overlapping windows (hpf2) cost nothing; older blocks are freed whole.
class BagEventReader : public EventReader {
 public:
  BagEventReader(std::shared_ptr<McapMultiReader> reader, std::shared_ptr<std::mutex> mutex,
                 std::shared_ptr<const BagIndex> index)
      : reader_(std::move(reader)),
        mutex_(std::move(mutex)),
        index_(std::move(index)),
        topic_(&index_->topics.at(index_->chosen.at(SensorRole::kEvents))) {}

  EventStreamInfo Info() override {
    EventStreamInfo info;
    info.format = "ros2-event-packets";
    info.geometry = topic_->geometry;
    info.num_events = topic_->num_events;
    info.t_first_us = topic_->num_events ? topic_->t_first_us : 0;
    info.t_last_us = topic_->num_events ? topic_->t_last_us : 0;
    return info;
  }

  std::vector<Trigger> Triggers() override { return topic_->triggers; }

  void ReadWindow(int64_t t0_us, int64_t t1_us, std::vector<Event>* events) override {
    if (t1_us <= t0_us || topic_->checkpoints.empty()) return;
    if (!positioned_ || t0_us < covered_from_us_) Seek(t0_us);
    while (next_ < topic_->checkpoints.size() && (blocks_.empty() || last_t_us_ < t1_us))
      DecodeChunk();
    const size_t before = events->size();
    bool several = false;
    for (const Block& b : blocks_) {
      if (b.events.empty() || b.events.back().t_us < t0_us || b.events.front().t_us >= t1_us)
        continue;
      several |= events->size() > before;
      const auto lo = std::lower_bound(b.events.begin(), b.events.end(), t0_us, EarlierThan);
      const auto hi = std::lower_bound(lo, b.events.end(), t1_us, EarlierThan);
      events->insert(events->end(), lo, hi);
    }
    // Blocks may overlap by the small backward steps of TIME_LOW.
    if (several && !std::is_sorted(events->begin() + before, events->end(), ByTime)) {
      std::stable_sort(events->begin() + before, events->end(), ByTime);
    }
    // Free blocks that end well before this window.
    const int64_t keep_from = t0_us - kKeepBehindUs;
    while (blocks_.size() > 1 && blocks_.front().t_last_us < keep_from) {
      covered_from_us_ = std::max(covered_from_us_, blocks_.front().t_last_us + 1);
      blocks_.pop_front();
    }
  }

 private:
  static constexpr int64_t kKeepBehindUs = 1'000'000;
  struct Block {
    std::vector<Event> events;  // sorted by time
    int64_t t_last_us = INT64_MIN;
  };
  static bool ByTime(const Event& a, const Event& b) { return a.t_us < b.t_us; }
  static bool EarlierThan(const Event& e, int64_t t) { return e.t_us < t; }

  void Seek(int64_t t0_us) {
    const std::vector<EventCheckpoint>& cps = topic_->checkpoints;
    size_t k = 0;
    // Last chunk that starts 1 ms or more before t0 (times step back a
    // little across packets).
    for (size_t i = 0; i < cps.size(); ++i) {
      if (cps[i].t_first_us != INT64_MAX && cps[i].t_first_us <= t0_us - 1000) k = i;
    }
    blocks_.clear();
    next_ = k;
    last_t_us_ = INT64_MIN;
    decoder_ = cps[k].state.StateCopy();
    covered_from_us_ = k == 0 ? INT64_MIN : cps[k].t_first_us + 1000;
    positioned_ = true;
  }

  void DecodeChunk() {
    const EventCheckpoint& c = topic_->checkpoints[next_++];
    const std::string& name = topic_->topic.name;
    Block b;
    b.events.reserve(static_cast<size_t>(std::max<int64_t>(0, c.num_events)));
    {
      std::lock_guard<std::mutex> lock(*mutex_);
      reader_->file(c.file).ReadMessagesAt(c.chunk_offset, [&](const McapMessageView& v) {
        if (!v.channel || v.channel->topic != name) return true;
        const RosEventPacket p = DecodeEventPacket(v.data, v.size);
        decoder_.DecodeAppend(p, &b.events, &scratch_triggers_, index_->files[c.file]);
        return true;
      });
    }
    scratch_triggers_.clear();
    if (!std::is_sorted(b.events.begin(), b.events.end(), ByTime)) {
      std::stable_sort(b.events.begin(), b.events.end(), ByTime);
    }
    if (b.events.empty()) return;
    b.t_last_us = b.events.back().t_us;
    last_t_us_ = std::max(last_t_us_, b.t_last_us);
    blocks_.push_back(std::move(b));
  }

  std::shared_ptr<McapMultiReader> reader_;
  std::shared_ptr<std::mutex> mutex_;
  std::shared_ptr<const BagIndex> index_;
  const TopicIndex* topic_;
  PacketDecoder decoder_;
  std::deque<Block> blocks_;
  std::vector<Trigger> scratch_triggers_;
  size_t next_ = 0;
  int64_t last_t_us_ = INT64_MIN;
  int64_t covered_from_us_ = INT64_MIN;
  bool positioned_ = false;
};

class BagRecording : public Recording {
 public:
  BagRecording(const std::string& path, const RecordingOptions& options, RecordingKind kind)
      : options_(options), kind_(kind), mutex_(std::make_shared<std::mutex>()) {
    reader_ = std::make_shared<McapMultiReader>(McapMultiReader::Open(path));
    auto index = std::make_shared<BagIndex>();
    index->path = path;
    for (size_t i = 0; i < reader_->file_count(); ++i)
      index->files.push_back(reader_->file(i).path());
    Scan(index.get());
    index->chosen = ChooseBagTopics(TopicList(*index), options.topics, path);
    AlignClocks(options, index.get());
    index_ = index;
    LogInfo("prepare", Str() << "bag " << path << ": " << index_->files.size() << " file(s), "
                             << index_->topics.size() << " topics");
  }

  RecordingDescription Describe() override {
    RecordingDescription d;
    d.kind = kind_;
    d.path = index_->path;
    d.files = index_->files;
    d.calibration_source = options_.calib_path;
    d.notes = index_->notes;
    if (!bayer_note_.empty()) d.notes.push_back(bayer_note_);
    for (const auto& [name, t] : index_->topics) {
      RecordingStream s;
      s.name = name;
      s.type = t.topic.type;
      s.messages = t.topic.messages;
      s.t_first_s = t.topic.t_first_s;
      s.t_last_s = t.topic.t_last_s;
      s.supported = t.topic.ros_type != RosType::kUnknown;
      for (const auto& [role, topic] : index_->chosen)
        if (topic == name) s.role = SensorRoleName(role);
      d.streams.push_back(s);
    }
    return d;
  }

  std::string CalibrationSource() override {
    if (options_.calib_path.empty()) {
      throw Error(
          "this bag holds no camera calibration: give --calib camchain.yaml (Kalibr; cam0 = event "
          "camera, "
          "cam1 = RGB camera with T_cn_cnm1)",
          index_->path);
    }
    return options_.calib_path;
  }

  std::vector<KalibrCamera> Cameras() override { return ReadKalibrCamchain(CalibrationSource()); }

  std::vector<RecordingFrame> RgbFrames() override {
    const TopicIndex& t = Role(SensorRole::kRgb);
    std::vector<RecordingFrame> frames;
    for (size_t i = 0; i < t.images.size(); ++i) {
      frames.push_back({Host(t.images[i].stamp_s), t.topic.name + " #" + std::to_string(i)});
      if (i > 0 && !(frames[i].t_s > frames[i - 1].t_s)) {
        throw Error("image stamps must increase (message " + std::to_string(i) + ")", index_->path,
                    t.topic.name);
      }
    }
    return frames;
  }

  cv::Mat ReadRgb(size_t i) override {
    const TopicIndex& t = Role(SensorRole::kRgb);
    if (i >= t.images.size()) throw Error("image index out of range", index_->path, t.topic.name);
    const ImageRef& ref = t.images[i];
    std::vector<uint8_t> bytes;
    cv::Mat raw;
    std::string format, bayer_name;
    {
      std::lock_guard<std::mutex> lock(*mutex_);
      uint32_t seen = 0;
      bool found = false;
      reader_->file(ref.file).ReadMessagesAt(ref.chunk_offset, [&](const McapMessageView& v) {
        if (!v.channel || v.channel->topic != t.topic.name) return true;
        if (seen++ != ref.ordinal) return true;
        found = true;
        if (t.topic.ros_type == RosType::kCompressedImage) {
          const RosCompressedImage c = DecodeCompressedImage(v.data, v.size);
          format = c.format;
          bytes.assign(c.data.data, c.data.data + c.data.size);
        } else {
          raw = RosImageToMat(DecodeImage(v.data, v.size), &bayer_name);
        }
        return false;
      });
      if (!found)
        throw Error("image message not found again", index_->files[ref.file], t.topic.name);
    }
    const std::string where = t.topic.name + " #" + std::to_string(i);
    if (raw.empty()) {
      raw = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
      if (raw.empty())
        throw Error("cannot decode image (format '" + format + "')", index_->path, where);
    }
    return Debayer(raw, where);
  }

  std::string GnssSource() override {
    if (!options_.gnss_path.empty()) return options_.gnss_path;
    if (index_->chosen.count(SensorRole::kGnss))
      return index_->path + ":" + index_->chosen.at(SensorRole::kGnss);
    return "";
  }

  // --gnss first (as for sequence folders), else the NavSatFix topic.
  std::vector<GnssSample> GnssTrack() override {
    std::vector<GnssSample> track;
    if (options_.gnss_path.empty() && index_->chosen.count(SensorRole::kGnss)) {
      track = Role(SensorRole::kGnss).gnss;
    } else if (!options_.gnss_path.empty()) {
      const GnssFile f = ReadGnssFile(options_.gnss_path);
      if (f.kind != GnssFile::Kind::kTrack)
        throw Error("expected a GNSS track with column t", options_.gnss_path, "t");
      track = f.track;
      for (GnssSample& g : track) g.t_s -= index_->base_ns * 1e-9;
    } else {
      throw Error(
          "the bag has no NavSatFix topic: give --gnss track.csv (t on the bag's clock) or --topic "
          "gnss=...",
          index_->path);
    }
    for (GnssSample& g : track) g.t_s = Host(g.t_s);
    SortByTime(&track, "gnss");
    return track;
  }

  std::vector<ImuRateSample> Imu() override {
    if (!index_->chosen.count(SensorRole::kImu)) return {};
    std::vector<ImuRateSample> imu = Role(SensorRole::kImu).imu;
    for (ImuRateSample& s : imu) s.t_s = Host(s.t_s);
    SortByTime(&imu, "imu");
    return imu;
  }

  std::vector<RangeSample> Range() override {
    if (!index_->chosen.count(SensorRole::kRange)) return {};
    std::vector<RangeSample> range = Role(SensorRole::kRange).range;
    for (RangeSample& s : range) s.t_s = Host(s.t_s);
    SortByTime(&range, "range");
    return range;
  }

  std::unique_ptr<EventReader> OpenEvents() override {
    return std::make_unique<BagEventReader>(reader_, mutex_, index_);
  }

 private:
  double Host(double stamp_s) const { return index_->host_to_events.ToReference(stamp_s); }

  const TopicIndex& Role(SensorRole role) const {
    const auto it = index_->chosen.find(role);
    if (it == index_->chosen.end()) {
      throw Error(std::string("the bag has no ") + SensorRoleName(role) + " topic (--topic " +
                      SensorRoleName(role) + "=/name)",
                  index_->path);
    }
    return index_->topics.at(it->second);
  }

  // Stamps of one topic may arrive out of order (several publishers):
  // sort, and say so.
  template <typename T>
  void SortByTime(std::vector<T>* v, const char* what) const {
    const auto by_t = [](const T& a, const T& b) { return a.t_s < b.t_s; };
    if (!std::is_sorted(v->begin(), v->end(), by_t)) {
      std::stable_sort(v->begin(), v->end(), by_t);
      LogWarning("prepare",
                 Str() << index_->path << ": " << what << " stamps out of order, sorted");
    }
  }

  // Single-channel frames of a colour camera are raw mosaics.
  cv::Mat Debayer(const cv::Mat& raw, const std::string& where) {
    if (raw.channels() != 1 || options_.bayer == "none") return raw;
    std::lock_guard<std::mutex> lock(bayer_mutex_);
    if (!bayer_decided_) {
      if (options_.bayer == "auto") {
        const BayerDetection d = DetectBayer(raw);
        bayer_ = d.is_mosaic ? d.pattern : BayerPattern::kNone;
        bayer_note_ = "Bayer auto (first frame, " + where + "): " + d.reason;
      } else {
        bayer_ = ParseBayerOption(options_.bayer);
        bayer_note_ = "Bayer pattern " + options_.bayer + " (--bayer)";
      }
      LogInfo("prepare", bayer_note_);
      bayer_decided_ = true;
    }
    return bayer_ == BayerPattern::kNone ? raw : Demosaic(raw, bayer_);
  }

  std::vector<BagTopic> TopicList(const BagIndex& index) const {
    std::vector<BagTopic> list;
    for (const auto& [name, t] : index.topics) list.push_back(t.topic);
    return list;
  }

  void Scan(BagIndex* index) {
    bool have_base = false;
    const McapMultiScanSummary sum = reader_->ForEachMessage([&](const McapStreamMessage& m) {
      const McapMessageView& v = m.message;
      if (!v.channel) return true;
      TopicIndex& t = index->topics[v.channel->topic];
      if (t.topic.name.empty()) {
        t.topic.name = v.channel->topic;
        const McapSchema* schema = SchemaOf(m.file_index, v.channel->schema_id);
        t.topic.type = schema ? schema->name : "";
        t.topic.ros_type = v.channel->message_encoding == "cdr" ? RosTypeFromName(t.topic.type)
                                                                : RosType::kUnknown;
        t.topic.t_first_s = v.log_time_ns * 1e-9;
      }
      ++t.topic.messages;
      t.topic.t_last_s = v.log_time_ns * 1e-9;
      if (!have_base) {
        index->base_ns = static_cast<int64_t>(v.log_time_ns / 1000000000) * 1000000000;
        have_base = true;
      }
      IndexMessage(m, index->files[m.file_index], index->base_ns, &t);
      return true;
    });
    for (size_t i = 0; i < sum.files.size(); ++i) {
      if (sum.files[i].truncated) {
        index->notes.push_back(Str() << index->files[i] << " ends early (truncated at byte "
                                     << sum.files[i].stopped_at_byte << "): read up to there");
      }
    }
  }

  const McapSchema* SchemaOf(size_t file, uint16_t id) {
    const auto& schemas = reader_->file(file).schemas();
    const auto it = schemas.find(id);
    return it == schemas.end() ? nullptr : &it->second;
  }

  RecordingOptions options_;
  RecordingKind kind_;
  std::shared_ptr<McapMultiReader> reader_;
  std::shared_ptr<std::mutex> mutex_;
  std::shared_ptr<const BagIndex> index_;
  std::mutex bayer_mutex_;
  bool bayer_decided_ = false;
  BayerPattern bayer_ = BayerPattern::kNone;
  std::string bayer_note_;
};

std::unique_ptr<Recording> OpenBagRecording(const std::string& path,
                                            const RecordingOptions& options, RecordingKind kind) {
  return std::make_unique<BagRecording>(path, options, kind);
}

}  // namespace evortho
