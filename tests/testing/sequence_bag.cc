#include "tests/testing/sequence_bag.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "io/csv.h"
#include "io/event_raw.h"
#include "io/event_reader.h"
#include "io/image_io.h"
#include "io/ros2_messages.h"
#include "tests/io/cdr_writer.h"

namespace evortho::testing {
namespace {

namespace fs = std::filesystem;

struct Clock {
  double offset_s, drift;
  RosTime Stamp(double t_s) const {
    const double h = (1 + drift) * t_s + offset_s;
    // Integer nanoseconds first: doubles near 1.7e9 s keep only 0.2 us.
    const int64_t ns = static_cast<int64_t>(std::llround((1 + drift) * t_s * 1e9)) +
                       static_cast<int64_t>(std::llround(offset_s * 1e9));
    (void)h;
    RosTime r;
    r.sec = static_cast<int32_t>(ns / 1000000000);
    r.nanosec = static_cast<uint32_t>(ns % 1000000000);
    return r;
  }
};

std::string AsString(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }

cv::Mat Mosaic(const cv::Mat& bgr, const std::string& pattern) {
  // Channel index (B=0, G=1, R=2) of each cell of the 2x2 block, row-major.
  auto ch = [](char c) { return c == 'R' ? 2 : c == 'G' ? 1 : 0; };
  const std::string p = pattern == "RG"   ? "RGGB"
                        : pattern == "BG" ? "BGGR"
                        : pattern == "GR" ? "GRBG"
                                          : "GBRG";
  cv::Mat out(bgr.size(), CV_MAKETYPE(bgr.depth(), 1));
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      const int c = ch(p[(y % 2) * 2 + (x % 2)]);
      if (bgr.depth() == CV_8U)
        out.at<uint8_t>(y, x) = bgr.at<cv::Vec3b>(y, x)[c];
      else
        out.at<uint16_t>(y, x) = bgr.at<cv::Vec<uint16_t, 3>>(y, x)[c];
    }
  }
  return out;
}

}  // namespace

int64_t WriteSequenceAsBag(const std::string& seq_dir, const std::string& out_path,
                           const SequenceBagOptions& options) {
  const Clock clock{options.host_offset_s, options.host_drift_ppm * 1e-6};
  std::vector<McapTestMessage> msgs;
  std::map<std::string, std::string> types = {
      {"/event_camera/events", "event_camera_msgs/msg/EventPacket"},
      {"/event_camera/trigger", "std_msgs/msg/Header"},
      {"/flir/image_raw/compressed", "sensor_msgs/msg/CompressedImage"},
      {"/flir/meta", "flir_camera_msgs/msg/ImageMetaData"},
      {"/VN100T/imu", "sensor_msgs/msg/Imu"},
      {"/ublox/fix", "sensor_msgs/msg/NavSatFix"},
      {"/sf000/range", "sensor_msgs/msg/Range"}};
  auto add = [&](const std::string& topic, const RosTime& stamp, const std::vector<uint8_t>& data) {
    McapTestMessage m;
    m.topic = topic;
    m.type = types.at(topic);
    m.log_time_ns = static_cast<uint64_t>(stamp.ns());
    m.publish_time_ns = m.log_time_ns;
    m.data = AsString(data);
    msgs.push_back(std::move(m));
  };

  // Events, in packets of packet_s with their triggers.
  std::unique_ptr<EventReader> reader = OpenEventReader(seq_dir);
  const EventStreamInfo info = reader->Info();
  const std::vector<Trigger> triggers = reader->Triggers();
  const int64_t packet_us = static_cast<int64_t>(std::llround(options.packet_s * 1e6));
  int64_t written = 0;
  Evt3PacketEncoder encoder;
  size_t next_trigger = 0;
  uint64_t seq = 0;
  for (int64_t t0 = info.t_first_us; t0 <= info.t_last_us; t0 += packet_us) {
    std::vector<Event> ev;
    reader->ReadWindow(t0, t0 + packet_us, &ev);
    std::vector<Trigger> tr;
    while (next_trigger < triggers.size() && triggers[next_trigger].t_us < t0 + packet_us) {
      tr.push_back(triggers[next_trigger++]);
    }
    if (ev.empty() && tr.empty()) continue;
    const std::vector<uint16_t> words = encoder.Encode(ev, tr);
    RosEventPacket p;
    const int64_t t_first =
        ev.empty() ? tr.front().t_us
                   : std::min(ev.front().t_us, tr.empty() ? INT64_MAX : tr.front().t_us);
    p.header.stamp = clock.Stamp(t_first * 1e-6);
    p.header.frame_id = "event_camera";
    p.width = info.geometry.width;
    p.height = info.geometry.height;
    p.seq = seq++;
    p.encoding = "evt3";
    p.events = {reinterpret_cast<const uint8_t*>(words.data()), words.size() * 2};
    add("/event_camera/events", p.header.stamp, EncodeEventPacket(p));
    written += static_cast<int64_t>(ev.size());
  }
  // Trigger topic: host stamps of the rising pulses.
  if (options.trigger_topic) {
    for (const Trigger& t : triggers) {
      if (t.value != 1) continue;
      RosHeader h;
      h.stamp = clock.Stamp(t.t_us * 1e-6);
      h.frame_id = "sync";
      add("/event_camera/trigger", h.stamp, EncodeHeader(h));
    }
  }
  // RGB frames.
  const CsvTable frames = CsvTable::Read(seq_dir + "/rgb/frames.csv");
  for (size_t r = 0; r < frames.NumRows(); ++r) {
    cv::Mat img = ReadImage(seq_dir + "/rgb/" + frames.GetString(r, frames.Column("file")));
    if (!options.bayer.empty()) img = Mosaic(img, options.bayer);
    std::vector<uint8_t> png;
    cv::imencode(".png", img, png);
    RosCompressedImage c;
    c.header.stamp = clock.Stamp(frames.GetDouble(r, frames.Column("t")));
    c.header.frame_id = "flir";
    c.format = "png";
    c.data = {png.data(), png.size()};
    add("/flir/image_raw/compressed", c.header.stamp, EncodeCompressedImage(c));
    if (options.unknown_topic) {
      RosHeader h;
      h.stamp = c.header.stamp;
      h.frame_id = "exposure 5 ms";
      McapTestMessage m;
      m.topic = "/flir/meta";
      m.type = types.at(m.topic);
      m.log_time_ns = static_cast<uint64_t>(h.stamp.ns());
      m.publish_time_ns = m.log_time_ns;
      m.data = AsString(EncodeHeader(h));  // any bytes: its type is unknown
      msgs.push_back(m);
    }
  }
  // IMU, GNSS, range.
  const CsvTable imu = CsvTable::Read(seq_dir + "/imu.csv");
  for (size_t r = 0; r < imu.NumRows(); ++r) {
    RosImu m;
    m.header.stamp = clock.Stamp(imu.GetDouble(r, imu.Column("t")));
    m.header.frame_id = "imu";
    m.angular_velocity_rad_s = {imu.GetDouble(r, imu.Column("wx")),
                                imu.GetDouble(r, imu.Column("wy")),
                                imu.GetDouble(r, imu.Column("wz"))};
    m.linear_acceleration_m_s2 = {imu.GetDouble(r, imu.Column("ax")),
                                  imu.GetDouble(r, imu.Column("ay")),
                                  imu.GetDouble(r, imu.Column("az"))};
    add("/VN100T/imu", m.header.stamp, EncodeImu(m));
  }
  const CsvTable gnss = CsvTable::Read(seq_dir + "/gnss.csv");
  for (size_t r = 0; r < gnss.NumRows(); ++r) {
    RosNavSatFix f;
    f.header.stamp = clock.Stamp(gnss.GetDouble(r, gnss.Column("t")));
    f.header.frame_id = "gnss";
    f.status.status = RosNavSatStatus::kStatusGbasFix;
    f.latitude_deg = gnss.GetDouble(r, gnss.Column("lat"));
    f.longitude_deg = gnss.GetDouble(r, gnss.Column("lon"));
    f.altitude_m = gnss.GetDouble(r, gnss.Column("alt"));
    const double h = gnss.GetDoubleOr(r, gnss.Column("h_acc"), NAN),
                 v = gnss.GetDoubleOr(r, gnss.Column("v_acc"), NAN);
    if (std::isfinite(h) && std::isfinite(v)) {
      f.position_covariance_m2 = {h * h, 0, 0, 0, h * h, 0, 0, 0, v * v};
      f.position_covariance_type = RosNavSatFix::kCovarianceDiagonalKnown;
    }
    add("/ublox/fix", f.header.stamp, EncodeNavSatFix(f));
  }
  if (fs::exists(seq_dir + "/range.csv")) {
    const CsvTable range = CsvTable::Read(seq_dir + "/range.csv");
    for (size_t r = 0; r < range.NumRows(); ++r) {
      RosRange m;
      m.header.stamp = clock.Stamp(range.GetDouble(r, range.Column("t")));
      m.header.frame_id = "range";
      m.radiation_type = RosRange::kInfrared;
      m.min_range_m = 0.2f;
      m.max_range_m = 130.f;
      const double d = range.GetDoubleOr(r, range.Column("range_m"), NAN);
      m.range_m = std::isfinite(d) ? static_cast<float>(d) : 200.f;  // beyond max = no return
      add("/sf000/range", m.header.stamp, EncodeRange(m));
    }
  }
  std::stable_sort(msgs.begin(), msgs.end(),
                   [](const McapTestMessage& a, const McapTestMessage& b) {
                     return a.log_time_ns < b.log_time_ns;
                   });
  std::map<std::string, uint32_t> sequence;
  for (McapTestMessage& m : msgs) m.sequence = sequence[m.topic]++;
  if (options.splits > 1) {
    WriteRosBagFolder(out_path, fs::path(out_path).filename().string(), msgs, options.splits,
                      options.mcap);
    return written;
  }
  McapWriter w(out_path, options.mcap);
  std::map<std::string, uint16_t> channel;
  for (const McapTestMessage& m : msgs) {
    if (!channel.count(m.topic))
      channel[m.topic] = w.AddChannel(w.AddSchema(m.type, "ros2msg", ""), m.topic);
    w.AddMessage(channel[m.topic], m.sequence, m.log_time_ns, m.publish_time_ns, m.data);
  }
  w.Close();
  return written;
}

}  // namespace evortho::testing
