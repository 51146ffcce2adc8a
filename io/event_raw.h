// Prophesee recordings: RAW EVT 3.0, RAW EVT 2.0 and DAT (TD events).
//
// Format references: Prophesee's public "EVT 3.0 format" / "EVT 2.0 format"
// documentation and "DAT file format" page, and the decoders in openeb
// (hal/include/.../evt3_event_types.h). Summary:
//  * Header: ASCII lines starting with '%' ("% evt 3.0",
//    "% format EVT3;height=720;width=1280", "% geometry 1280x720",
//    "% plugin_name hal_plugin_gen41_evk3", DAT: "% Width 304").
//  * EVT3: little-endian 16-bit words, type = w >> 12. ADDR_Y (0x0), ADDR_X
//    (0x2, one event), VECT_BASE_X (0x3), VECT_12 (0x4), VECT_8 (0x5),
//    TIME_LOW (0x6), TIME_HIGH (0x8), EXT_TRIGGER (0xA). t = high << 12 | low;
//    the 12-bit high part wraps every 2^24 us: a TIME_HIGH that jumps back by
//    more than half its range is a wrap-around. TIME_LOW may step back a
//    little (that is normal and never a wrap).
//  * EVT2: 32-bit words, type = w >> 28. CD_OFF (0x0) / CD_ON (0x1) with
//    t low 6 bits at 22..27, x at 11..21, y at 0..10; TIME_HIGH (0x8, 28 bits,
//    t = high << 6 | low); EXT_TRIGGER (0xA: value bit 0, id bits 8..12).
//  * DAT: header, then 1 byte event type, 1 byte event size (8), then records
//    u32 t_us, u32 d with x = d & 0x3FFF, y = (d >> 14) & 0x3FFF,
//    p = (d >> 28) & 1.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "io/event_reader.h"

namespace evortho {

enum class RawFormat { kEvt3, kEvt2, kDat };
const char* RawFormatName(RawFormat format);  // "evt3", "evt2", "dat"

struct RawHeader {
  RawFormat format = RawFormat::kEvt3;
  // From format/geometry/Width/Height lines, else from the sensor name in
  // plugin_name/sensor lines; {0, 0} when the header does not tell.
  EventGeometry geometry;
  std::vector<std::string> lines;             // header lines without the leading "% "
  std::map<std::string, std::string> fields;  // "key value" lines
  size_t data_offset = 0;                     // first byte of the binary payload
};

// Parses the header of a RAW/DAT file. Throws evortho::Error naming the file
// when it is missing, has no header or an unknown/unsupported format.
RawHeader ReadRawHeader(const std::string& path);

// Geometry of a known Prophesee sensor from a plugin/sensor name ("gen41",
// "imx636", "gen3", ...); {0, 0} when unknown.
EventGeometry GeometryFromSensorName(const std::string& name);

// Stateful EVT 3.0 decoder (state carries across calls, so a stream can be
// fed in blocks of any size).
class Evt3Decoder {
 public:
  // Max events one word can produce (VECT_12).
  static constexpr size_t kMaxEventsPerWord = 12;
  // Decodes n words into out (capacity >= n * kMaxEventsPerWord); returns the
  // number of events written. Triggers are appended when triggers != nullptr.
  // CD events before the first TIME_HIGH are dropped (time unknown).
  size_t Decode(const uint16_t* words, size_t n, Event* out, std::vector<Trigger>* triggers);
  void Reset() { *this = Evt3Decoder(); }

 private:
  int64_t time_high_us_ = 0;  // (high + loops * 4096) << 12
  int64_t t_us_ = 0;
  uint32_t last_high_ = 0;
  uint16_t y_ = 0;
  uint16_t base_x_ = 0;
  int8_t vect_p_ = 0;
  bool have_time_ = false;
};

class Evt2Decoder {
 public:
  static constexpr size_t kMaxEventsPerWord = 1;
  size_t Decode(const uint32_t* words, size_t n, Event* out, std::vector<Trigger>* triggers);
  void Reset() { *this = Evt2Decoder(); }

 private:
  int64_t time_high_us_ = 0;
  uint32_t last_high_ = 0;
  bool have_time_ = false;
};

class DatDecoder {
 public:
  static constexpr size_t kMaxEventsPerWord = 1;  // per 8-byte record
  // `words` are pairs (t, d): n records = 2n uint32.
  size_t Decode(const uint32_t* words, size_t n, Event* out);
  void Reset() { *this = DatDecoder(); }

 private:
  int64_t loops_us_ = 0;
  uint32_t last_t_ = 0;
};

// Streaming reader over a RAW/DAT file. Info() and Triggers() need one full
// decoding pass (done once, lazily); ReadWindow decodes forward, keeps the
// decoded events of the last 20 ms before the latest window start (so
// windows may overlap or step back that far for free) and decodes again
// from the start for a window further back.
std::unique_ptr<EventReader> OpenRawEventFile(const std::string& path);

// True when the file starts like a Prophesee RAW/DAT header ('%').
bool LooksLikeRawEventFile(const std::string& path);

struct RawWriterOptions {
  // Written in the header as "% format ...;height=;width=" and "% geometry".
  EventGeometry geometry{1280, 720};
  // EVT3 only: encode runs of same-time/row/polarity events as VECT_12/8.
  bool vectorize = true;
};

// Writes sorted events (and triggers, merged by time) as EVT 3.0 / EVT 2.0
// raw, to a temporary name renamed into place. Throws evortho::Error for
// unsorted or negative times or coordinates beyond the format (x, y < 2048).
void WriteEvt3(const std::string& path, const std::vector<Event>& events,
               const std::vector<Trigger>& triggers, const RawWriterOptions& options = {});
void WriteEvt2(const std::string& path, const std::vector<Event>& events,
               const std::vector<Trigger>& triggers, const RawWriterOptions& options = {});
// In-memory EVT3 encoding of the payload (no header), for benchmarks.
std::vector<uint16_t> EncodeEvt3(const std::vector<Event>& events,
                                 const std::vector<Trigger>& triggers, bool vectorize = true);
// EVT3 in packets as a sensor driver publishes them (ROS 2 EventPacket):
// time and row state carry across calls, as in the decoder, so a decoder
// fed the packets in order sees one continuous stream (a fresh encoder per
// packet would restart TIME_HIGH at 0, which reads as a wrap-around).
class Evt3PacketEncoder {
 public:
  std::vector<uint16_t> Encode(const std::vector<Event>& events,
                               const std::vector<Trigger>& triggers, bool vectorize = true);

 private:
  int64_t high_ = -1;
  int low_ = -1;
  int y_ = -1;
};
// DAT (TD, version 2) writer, for round-trip tests.
void WriteDat(const std::string& path, const std::vector<Event>& events, EventGeometry geometry);

}  // namespace evortho
