#include "io/event_raw.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "core/error.h"
#include "core/logging.h"
#include "io/image_io.h"

namespace evortho {

const char* RawFormatName(RawFormat format) {
  switch (format) {
    case RawFormat::kEvt3:
      return "evt3";
    case RawFormat::kEvt2:
      return "evt2";
    case RawFormat::kDat:
      return "dat";
  }
  return "?";
}

// ------------------------------------------------------------------ header --

namespace {

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string Trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

bool ParsePositiveInt(const std::string& s, int* v) {
  try {
    size_t pos = 0;
    const long x = std::stol(s, &pos);
    if (x <= 0 || x > 65536) return false;
    *v = static_cast<int>(x);
    return true;
  } catch (...) {
    return false;
  }
}

}  // namespace

EventGeometry GeometryFromSensorName(const std::string& name) {
  const std::string n = Lower(name);
  auto has = [&](const char* s) { return n.find(s) != std::string::npos; };
  if (has("gen41") || has("gen4") || has("imx636") || has("imx646") || has("imx_636"))
    return {1280, 720};
  if (has("imx8") || has("genx320") || has("imx_8")) return {320, 320};
  if (has("gen31") || has("gen3") || has("vga")) return {640, 480};
  if (has("gen1") || has("atis")) return {304, 240};
  return {0, 0};
}

bool LooksLikeRawEventFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  char c = 0;
  return f.get(c) && c == '%';
}

RawHeader ReadRawHeader(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error("cannot open event file", path);
  RawHeader h;
  std::string evt_version, format_name;
  EventGeometry geometry, sensor_geometry;
  int width = 0, height = 0;
  size_t offset = 0;
  while (true) {
    const int c = f.peek();
    if (c != '%') break;
    std::string line;
    if (!std::getline(f, line)) throw Error("truncated header", path);
    // A last header line without '\n' ends the file: no newline to skip.
    offset += line.size() + (f.eof() ? 0 : 1);
    if (line.size() > 4096) throw Error("header line too long (not a Prophesee file?)", path);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::string body = Trim(line.substr(1));
    h.lines.push_back(body);
    if (Lower(body) == "end") break;  // openeb >= 3 ends headers with "% end"
    const size_t sp = body.find(' ');
    const std::string key = Lower(sp == std::string::npos ? body : body.substr(0, sp));
    const std::string value = sp == std::string::npos ? "" : Trim(body.substr(sp + 1));
    h.fields[key] = value;
    if (key == "evt") {
      evt_version = value;
    } else if (key == "format") {
      // "EVT3;height=720;width=1280"
      std::stringstream ss(value);
      std::string item;
      bool first = true;
      while (std::getline(ss, item, ';')) {
        item = Trim(item);
        if (first) format_name = Lower(item);
        first = false;
        const size_t eq = item.find('=');
        if (eq == std::string::npos) continue;
        const std::string k = Lower(Trim(item.substr(0, eq)));
        const std::string v = Trim(item.substr(eq + 1));
        if (k == "width") ParsePositiveInt(v, &width);
        if (k == "height") ParsePositiveInt(v, &height);
      }
    } else if (key == "geometry") {
      const size_t x = Lower(value).find('x');
      int w = 0, hh = 0;
      if (x != std::string::npos && ParsePositiveInt(value.substr(0, x), &w) &&
          ParsePositiveInt(value.substr(x + 1), &hh))
        geometry = {w, hh};
    } else if (key == "width") {
      ParsePositiveInt(value, &width);
    } else if (key == "height") {
      ParsePositiveInt(value, &height);
    } else if (key == "plugin_name" || key == "sensor_name" || key == "sensor_generation" ||
               key == "camera_integrator_name" || key == "system_id" || key == "sensor") {
      if (sensor_geometry.width == 0) {
        EventGeometry g = GeometryFromSensorName(value);
        if (key == "sensor_generation") {
          if (value.rfind("4", 0) == 0) g = {1280, 720};
          if (value.rfind("3", 0) == 0) g = {640, 480};
        }
        if (key == "system_id") g = {0, 0};  // numeric ids are ambiguous
        sensor_geometry = g;
      }
    }
  }
  if (h.lines.empty()) throw Error("no '%' header: not a Prophesee RAW/DAT file", path);
  h.data_offset = offset;

  if (evt_version.rfind("3", 0) == 0 || format_name == "evt3") {
    h.format = RawFormat::kEvt3;
  } else if (evt_version.rfind("2", 0) == 0 || format_name == "evt2") {
    h.format = RawFormat::kEvt2;
  } else if (!evt_version.empty() || !format_name.empty()) {
    throw Error("unsupported event encoding '" +
                    (evt_version.empty() ? format_name : "evt " + evt_version) +
                    "' (supported: EVT 3.0, EVT 2.0, DAT)",
                path, "evt");
  } else {
    // DAT: two bytes after the header give the event type and size.
    unsigned char ts[2] = {0, 0};
    f.clear();
    f.seekg(static_cast<std::streamoff>(offset));
    if (!f.read(reinterpret_cast<char*>(ts), 2))
      throw Error("DAT file has no event type/size bytes after the header", path);
    if (ts[1] != 8)
      throw Error(
          Str() << "unsupported DAT event size " << int(ts[1]) << " (expected 8-byte TD events)",
          path, "event size");
    h.format = RawFormat::kDat;
    h.data_offset = offset + 2;
  }
  if (width > 0 && height > 0) {
    h.geometry = {width, height};
  } else if (geometry.width > 0) {
    h.geometry = geometry;
  } else {
    h.geometry = sensor_geometry;
  }
  return h;
}

// ---------------------------------------------------------------- decoders --

size_t Evt3Decoder::Decode(const uint16_t* words, size_t n, Event* out,
                           std::vector<Trigger>* triggers) {
  Event* o = out;
  // Local copies let the compiler keep the state in registers.
  int64_t t = t_us_;
  int64_t high_us = time_high_us_;
  uint32_t last_high = last_high_;
  uint16_t y = y_;
  uint16_t base_x = base_x_;
  int8_t vp = vect_p_;
  bool have_time = have_time_;
  for (size_t i = 0; i < n; ++i) {
    const uint16_t w = words[i];
    switch (w >> 12) {
      case 0x0:  // ADDR_Y
        y = w & 0x7FF;
        break;
      case 0x2:  // ADDR_X: one event
        if (have_time) {
          o->t_us = t;
          o->x = w & 0x7FF;
          o->y = y;
          o->p = static_cast<int8_t>((w >> 11) & 1);
          ++o;
        }
        break;
      case 0x3:  // VECT_BASE_X
        base_x = w & 0x7FF;
        vp = static_cast<int8_t>((w >> 11) & 1);
        break;
      case 0x4: {  // VECT_12
        uint32_t mask = w & 0xFFF;
        if (have_time) {
          while (mask) {
            const int b = __builtin_ctz(mask);
            o->t_us = t;
            o->x = static_cast<uint16_t>(base_x + b);
            o->y = y;
            o->p = vp;
            ++o;
            mask &= mask - 1;
          }
        }
        base_x = static_cast<uint16_t>(base_x + 12);
        break;
      }
      case 0x5: {  // VECT_8
        uint32_t mask = w & 0xFF;
        if (have_time) {
          while (mask) {
            const int b = __builtin_ctz(mask);
            o->t_us = t;
            o->x = static_cast<uint16_t>(base_x + b);
            o->y = y;
            o->p = vp;
            ++o;
            mask &= mask - 1;
          }
        }
        base_x = static_cast<uint16_t>(base_x + 8);
        break;
      }
      case 0x6:  // TIME_LOW: never a wrap, even when it steps back
        t = high_us | (w & 0xFFF);
        break;
      case 0x8: {  // TIME_HIGH
        const uint32_t h = w & 0xFFF;
        // A backward jump of more than half the 12-bit range is the 2^24 us
        // wrap-around of the time base.
        if (have_time && h < last_high && last_high - h > 2048) high_us += int64_t{1} << 24;
        high_us = (high_us & ~((int64_t{1} << 24) - 1)) | (int64_t{h} << 12);
        t = high_us | (t & 0xFFF);
        last_high = h;
        have_time = true;
        break;
      }
      case 0xA:  // EXT_TRIGGER
        if (triggers && have_time)
          triggers->push_back(
              {t, static_cast<int8_t>(w & 1), static_cast<int16_t>((w >> 8) & 0xF)});
        break;
      default:  // CONTINUED_4/12, OTHERS: not needed for CD events
        break;
    }
  }
  t_us_ = t;
  time_high_us_ = high_us;
  last_high_ = last_high;
  y_ = y;
  base_x_ = base_x;
  vect_p_ = vp;
  have_time_ = have_time;
  return static_cast<size_t>(o - out);
}

size_t Evt2Decoder::Decode(const uint32_t* words, size_t n, Event* out,
                           std::vector<Trigger>* triggers) {
  Event* o = out;
  int64_t high_us = time_high_us_;
  uint32_t last_high = last_high_;
  bool have_time = have_time_;
  for (size_t i = 0; i < n; ++i) {
    const uint32_t w = words[i];
    const uint32_t type = w >> 28;
    if (type <= 1) {  // CD_OFF / CD_ON
      if (have_time) {
        o->t_us = high_us | ((w >> 22) & 0x3F);
        o->x = static_cast<uint16_t>((w >> 11) & 0x7FF);
        o->y = static_cast<uint16_t>(w & 0x7FF);
        o->p = static_cast<int8_t>(type);
        ++o;
      }
    } else if (type == 0x8) {  // TIME_HIGH: 28 bits, wraps every 2^34 us
      const uint32_t h = w & 0x0FFFFFFF;
      if (have_time && h < last_high && last_high - h > (1u << 27)) high_us += int64_t{1} << 34;
      high_us = (high_us & ~((int64_t{1} << 34) - 1)) | (int64_t{h} << 6);
      last_high = h;
      have_time = true;
    } else if (type == 0xA) {  // EXT_TRIGGER
      if (triggers && have_time)
        triggers->push_back({high_us | ((w >> 22) & 0x3F), static_cast<int8_t>(w & 1),
                             static_cast<int16_t>((w >> 8) & 0x1F)});
    }
  }
  time_high_us_ = high_us;
  last_high_ = last_high;
  have_time_ = have_time;
  return static_cast<size_t>(o - out);
}

size_t DatDecoder::Decode(const uint32_t* words, size_t n, Event* out) {
  for (size_t i = 0; i < n; ++i) {
    const uint32_t t = words[2 * i];
    const uint32_t d = words[2 * i + 1];
    // 32-bit timestamps wrap after ~71.6 minutes.
    if (t < last_t_ && last_t_ - t > (1u << 31)) loops_us_ += int64_t{1} << 32;
    last_t_ = t;
    out[i].t_us = loops_us_ + t;
    out[i].x = static_cast<uint16_t>(d & 0x3FFF);
    out[i].y = static_cast<uint16_t>((d >> 14) & 0x3FFF);
    out[i].p = static_cast<int8_t>((d >> 28) & 1);
  }
  return n;
}

// ------------------------------------------------------------------ reader --

namespace {

// Decodes a RAW/DAT payload block by block.
class RawStream {
 public:
  RawStream(const std::string& path, const RawHeader& header) : path_(path), header_(header) {
    switch (header.format) {
      case RawFormat::kEvt3:
        word_bytes_ = 2;
        max_per_word_ = 12;
        break;
      case RawFormat::kEvt2:
        word_bytes_ = 4;
        max_per_word_ = 1;
        break;
      case RawFormat::kDat:
        word_bytes_ = 8;
        max_per_word_ = 1;
        break;
    }
    file_ = std::fopen(path.c_str(), "rb");
    if (!file_) throw Error("cannot open event file", path);
    // Small files get small buffers (one block holds the whole payload).
    if (std::fseek(file_, 0, SEEK_END) == 0) {
      const long end = std::ftell(file_);
      if (end >= 0 && static_cast<size_t>(end) < header.data_offset + kBlockBytes)
        block_bytes_ = std::max<size_t>(
            static_cast<size_t>(end) - std::min<size_t>(end, header.data_offset), 8);
    }
    Rewind();
  }
  ~RawStream() {
    if (file_) std::fclose(file_);
  }
  RawStream(const RawStream&) = delete;
  RawStream& operator=(const RawStream&) = delete;

  void Rewind() {
    if (std::fseek(file_, static_cast<long>(header_.data_offset), SEEK_SET) != 0)
      throw Error("cannot seek to the event data", path_);
    evt3_.Reset();
    evt2_.Reset();
    dat_.Reset();
    carry_ = 0;
    eof_ = false;
  }

  bool eof() const { return eof_; }

  // Appends the events of the next block to *events; returns false at EOF.
  bool Next(std::vector<Event>* events, std::vector<Trigger>* triggers) {
    if (eof_) return false;
    buffer_.resize(block_bytes_ / 8 + 2);
    unsigned char* bytes = reinterpret_cast<unsigned char*>(buffer_.data());
    std::memcpy(bytes, carry_bytes_, carry_);
    const size_t got = std::fread(bytes + carry_, 1, block_bytes_, file_);
    if (got == 0) {
      eof_ = true;
      if (std::ferror(file_)) throw Error("read error", path_);
      if (carry_ > 0)
        LogWarning("events",
                   Str() << path_ << ": ignoring " << carry_ << " trailing bytes (truncated word)");
      return false;
    }
    const size_t total = carry_ + got;
    const size_t n = total / word_bytes_;
    carry_ = total - n * word_bytes_;
    std::memcpy(carry_bytes_, bytes + n * word_bytes_, carry_);
    // Decode in sub-blocks into a small scratch buffer sized for the worst
    // case (12 events per EVT3 word) and append only the decoded events:
    // resizing *events to the worst case would zero-fill 12x the memory.
    constexpr size_t kSubWords = 4096;
    const size_t sub_words = std::min(kSubWords, n);
    if (scratch_.size() < sub_words * max_per_word_) scratch_.resize(sub_words * max_per_word_);
    Event* out = scratch_.data();
    for (size_t i = 0; i < n; i += sub_words) {
      const size_t m = std::min(sub_words, n - i);
      size_t k = 0;
      switch (header_.format) {
        case RawFormat::kEvt3:
          k = evt3_.Decode(reinterpret_cast<const uint16_t*>(bytes) + i, m, out, triggers);
          break;
        case RawFormat::kEvt2:
          k = evt2_.Decode(reinterpret_cast<const uint32_t*>(bytes) + i, m, out, triggers);
          break;
        case RawFormat::kDat:
          k = dat_.Decode(reinterpret_cast<const uint32_t*>(bytes) + 2 * i, m, out);
          break;
      }
      events->insert(events->end(), out, out + k);
    }
    return true;
  }

 private:
  std::string path_;
  RawHeader header_;
  static constexpr size_t kBlockBytes = 1 << 18;
  FILE* file_ = nullptr;
  size_t block_bytes_ = kBlockBytes;  // bytes read per block (after the carry)
  size_t word_bytes_ = 2, max_per_word_ = 12;
  std::vector<uint64_t> buffer_;  // 8-byte aligned
  std::vector<Event> scratch_;
  unsigned char carry_bytes_[8] = {};
  size_t carry_ = 0;
  bool eof_ = false;
  Evt3Decoder evt3_;
  Evt2Decoder evt2_;
  DatDecoder dat_;
};

class RawEventReader : public EventReader {
 public:
  explicit RawEventReader(const std::string& path)
      : path_(path), header_(ReadRawHeader(path)), stream_(path, header_) {}

  EventStreamInfo Info() override {
    Scan();
    EventStreamInfo info;
    info.format = RawFormatName(header_.format);
    info.geometry = geometry_;
    info.num_events = num_events_;
    info.t_first_us = t_first_;
    info.t_last_us = t_last_;
    return info;
  }

  std::vector<Trigger> Triggers() override {
    Scan();
    return triggers_;
  }

  void ReadWindow(int64_t t0_us, int64_t t1_us, std::vector<Event>* events) override {
    if (t1_us <= t0_us) return;
    auto by_time = [](const Event& x, const Event& y) { return x.t_us < y.t_us; };
    // Decoded events are kept, sorted, from kHistoryUs before the latest
    // window start: windows may overlap or step back that far without
    // decoding again. Further back, decode again from the start.
    if (t0_us < history_start_us_) {
      stream_.Rewind();
      pending_.clear();
      begin_ = 0;
      history_start_us_ = std::numeric_limits<int64_t>::min();
      max_decoded_t_ = std::numeric_limits<int64_t>::min();
    }
    // Decode past t1 by a margin so that events whose TIME_LOW stepped back
    // a little still land in the right window.
    constexpr int64_t kSlackUs = 2000;
    while (!stream_.eof() && max_decoded_t_ < t1_us + kSlackUs) {
      const size_t old = pending_.size();
      if (!stream_.Next(&pending_, nullptr)) break;
      if (pending_.size() == old) continue;
      // Drop what is older than the history before sorting it in, so that
      // a jump far ahead does not hold the skipped events.
      const int64_t keep_from = std::max(history_start_us_, t0_us - kHistoryUs);
      pending_.erase(std::remove_if(pending_.begin() + old, pending_.end(),
                                    [keep_from](const Event& e) { return e.t_us < keep_from; }),
                     pending_.end());
      if (pending_.size() == old) continue;
      if (!std::is_sorted(pending_.begin() + old, pending_.end(), by_time))
        std::stable_sort(pending_.begin() + old, pending_.end(), by_time);
      max_decoded_t_ = std::max(max_decoded_t_, pending_.back().t_us);
      // Merge with the kept events when the new block starts earlier than
      // their end (a TIME_LOW back-step across blocks): only the overlap.
      if (old > begin_ && pending_[old].t_us < pending_[old - 1].t_us) {
        const auto from = std::upper_bound(pending_.begin() + begin_, pending_.begin() + old,
                                           pending_[old], by_time);
        std::inplace_merge(from, pending_.begin() + old, pending_.end(), by_time);
      }
    }
    const auto first = pending_.begin() + begin_;
    const auto lo = std::lower_bound(first, pending_.end(), t0_us,
                                     [](const Event& e, int64_t t) { return e.t_us < t; });
    const auto hi = std::lower_bound(lo, pending_.end(), t1_us,
                                     [](const Event& e, int64_t t) { return e.t_us < t; });
    events->insert(events->end(), lo, hi);
    // Forget what is older than the history (amortised compaction).
    history_start_us_ = std::max(history_start_us_, t0_us - kHistoryUs);
    begin_ = std::lower_bound(first, pending_.end(), history_start_us_,
                              [](const Event& e, int64_t t) { return e.t_us < t; }) -
             pending_.begin();
    if (begin_ > pending_.size() / 2) {
      pending_.erase(pending_.begin(), pending_.begin() + begin_);
      begin_ = 0;
    }
  }

 private:
  // One full decoding pass for the count, time range, triggers and (when
  // the header does not give it) the geometry from the largest x, y.
  void Scan() {
    if (scanned_) return;
    RawStream s(path_, header_);
    std::vector<Event> block;
    int max_x = -1, max_y = -1;
    int64_t t_min = std::numeric_limits<int64_t>::max();
    int64_t t_max = std::numeric_limits<int64_t>::min();
    while (true) {
      block.clear();
      if (!s.Next(&block, &triggers_)) break;
      num_events_ += static_cast<int64_t>(block.size());
      for (const Event& e : block) {
        max_x = std::max<int>(max_x, e.x);
        max_y = std::max<int>(max_y, e.y);
        t_min = std::min(t_min, e.t_us);
        t_max = std::max(t_max, e.t_us);
      }
      ThrowIfCancelled();
    }
    if (num_events_ > 0) {
      t_first_ = t_min;
      t_last_ = t_max;
    }
    geometry_ = header_.geometry;
    if (geometry_.width <= 0 || geometry_.height <= 0) {
      geometry_ = {max_x + 1, max_y + 1};
      if (num_events_ == 0) geometry_ = {0, 0};
    } else if (max_x >= geometry_.width || max_y >= geometry_.height) {
      throw Error(Str() << "event at x=" << max_x << " or y=" << max_y << " outside the "
                        << geometry_.width << "x" << geometry_.height
                        << " sensor given by the header",
                  path_, "geometry");
    }
    std::stable_sort(triggers_.begin(), triggers_.end(),
                     [](const Trigger& a, const Trigger& b) { return a.t_us < b.t_us; });
    scanned_ = true;
  }

  std::string path_;
  RawHeader header_;
  RawStream stream_;
  // How far before the latest window start decoded events are kept.
  static constexpr int64_t kHistoryUs = 20'000;
  std::vector<Event> pending_;  // sorted by t from begin_
  size_t begin_ = 0;
  int64_t history_start_us_ = std::numeric_limits<int64_t>::min();
  int64_t max_decoded_t_ = std::numeric_limits<int64_t>::min();
  bool scanned_ = false;
  int64_t num_events_ = 0;
  int64_t t_first_ = 0, t_last_ = 0;
  EventGeometry geometry_;
  std::vector<Trigger> triggers_;
};

}  // namespace

std::unique_ptr<EventReader> OpenRawEventFile(const std::string& path) {
  return std::make_unique<RawEventReader>(path);
}

// ----------------------------------------------------------------- writers --

namespace {

void CheckSortedEvents(const std::vector<Event>& events, const std::vector<Trigger>& triggers,
                       const std::string& path, int max_coord) {
  int64_t prev = 0;
  for (size_t i = 0; i < events.size(); ++i) {
    const Event& e = events[i];
    if (e.t_us < 0) throw Error("negative event time", path, "t");
    if (e.t_us < prev) throw Error(Str() << "events not sorted by time at " << i, path, "t");
    if (e.x >= max_coord || e.y >= max_coord)
      throw Error(Str() << "coordinate beyond the format at event " << i, path, "x/y");
    prev = e.t_us;
  }
  prev = 0;
  for (const Trigger& tr : triggers) {
    if (tr.t_us < 0 || tr.t_us < prev)
      throw Error("triggers must be sorted with t >= 0", path, "trigger");
    prev = tr.t_us;
  }
}

std::string Header(const std::string& evt, const RawWriterOptions& o) {
  std::ostringstream h;
  h << "% evt " << (evt == "EVT3" ? "3.0" : "2.0") << "\n";
  h << "% format " << evt << ";height=" << o.geometry.height << ";width=" << o.geometry.width
    << "\n";
  h << "% geometry " << o.geometry.width << "x" << o.geometry.height << "\n";
  h << "% integrator_name evortho\n";
  h << "% end\n";
  return h.str();
}

template <typename Word>
void WriteFile(const std::string& path, const std::string& header, const std::vector<Word>& words) {
  const std::string tmp = TemporaryPathFor(path);
  {
    std::ofstream f(tmp, std::ios::binary);
    f.write(header.data(), static_cast<std::streamsize>(header.size()));
    f.write(reinterpret_cast<const char*>(words.data()),
            static_cast<std::streamsize>(words.size() * sizeof(Word)));
    if (!f) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw Error("cannot write event file", path);
    }
  }
  CommitTemporary(tmp, path);
}

// EVT3 encoder state.
class Evt3Encoder {
 public:
  explicit Evt3Encoder(std::vector<uint16_t>* out) : out_(out) {}
  Evt3Encoder(std::vector<uint16_t>* out, int64_t high, int low, int y)
      : out_(out), high_(high), low_(low), y_(y) {}
  int64_t high() const { return high_; }
  int low() const { return low_; }
  int y() const { return y_; }

  // Emits TIME_HIGH/TIME_LOW so that the decoder's time becomes t.
  void SetTime(int64_t t) {
    const int64_t high = t >> 12;  // full (unwrapped) high part
    if (high != high_) {
      // Step through the high range at most 1024 units at a time, so the
      // decoder never sees a jump it would take for a wrap-around.
      int64_t h = high_ < 0 ? 0 : high_;
      if (high_ < 0) Push(0x8000 | 0);
      while (high - h > 1024) {
        h += 1024;
        Push(0x8000 | static_cast<uint16_t>(h & 0xFFF));
      }
      Push(0x8000 | static_cast<uint16_t>(high & 0xFFF));
      high_ = high;
      low_ = -1;
    }
    const int low = static_cast<int>(t & 0xFFF);
    if (low != low_) {
      Push(0x6000 | static_cast<uint16_t>(low));
      low_ = low;
    }
  }
  void SetY(int y) {
    if (y != y_) {
      Push(static_cast<uint16_t>(y & 0x7FF));
      y_ = y;
    }
  }
  void AddrX(int x, int p) { Push(0x2000 | (p ? 0x800 : 0) | (x & 0x7FF)); }
  void VectBase(int x, int p) { Push(0x3000 | (p ? 0x800 : 0) | (x & 0x7FF)); }
  void Vect12(uint32_t mask) { Push(0x4000 | (mask & 0xFFF)); }
  void Vect8(uint32_t mask) { Push(0x5000 | (mask & 0xFF)); }
  void Trig(const Trigger& tr) { Push(0xA000 | ((tr.id & 0xF) << 8) | (tr.value & 1)); }

 private:
  void Push(int w) { out_->push_back(static_cast<uint16_t>(w)); }
  std::vector<uint16_t>* out_;
  int64_t high_ = -1;
  int low_ = -1;
  int y_ = -1;
};

// Encodes a run of events with equal t, y, p and strictly increasing x.
void EncodeRun(const Event* e, size_t n, bool vectorize, Evt3Encoder* enc) {
  if (!vectorize || n < 3) {
    for (size_t i = 0; i < n; ++i) enc->AddrX(e[i].x, e[i].p);
    return;
  }
  size_t i = 0;
  while (i < n) {
    int base = e[i].x;
    enc->VectBase(base, e[i].p);
    // Consume vectors while the next event is within the next 12 columns.
    while (i < n && e[i].x < base + 12) {
      uint32_t mask = 0;
      size_t j = i;
      while (j < n && e[j].x < base + 12) mask |= 1u << (e[j++].x - base);
      if (mask < 0x100 && (j == n || e[j].x >= base + 20)) {
        enc->Vect8(mask);
        base += 8;
      } else {
        enc->Vect12(mask);
        base += 12;
      }
      i = j;
      if (i < n && e[i].x >= base + 12) break;  // far gap: new VECT_BASE_X
    }
  }
}

}  // namespace

namespace {

void EncodeEvt3Into(const std::vector<Event>& events, const std::vector<Trigger>& triggers,
                    bool vectorize, Evt3Encoder* enc) {
  size_t i = 0, k = 0;
  while (i < events.size() || k < triggers.size()) {
    if (k < triggers.size() && (i >= events.size() || triggers[k].t_us <= events[i].t_us)) {
      enc->SetTime(triggers[k].t_us);
      enc->Trig(triggers[k]);
      ++k;
      continue;
    }
    // Run of equal t, y, p with strictly increasing x.
    size_t j = i + 1;
    while (j < events.size() && events[j].t_us == events[i].t_us && events[j].y == events[i].y &&
           events[j].p == events[i].p && events[j].x > events[j - 1].x)
      ++j;
    enc->SetTime(events[i].t_us);
    enc->SetY(events[i].y);
    EncodeRun(events.data() + i, j - i, vectorize, enc);
    i = j;
  }
}

}  // namespace

std::vector<uint16_t> EncodeEvt3(const std::vector<Event>& events,
                                 const std::vector<Trigger>& triggers, bool vectorize) {
  std::vector<uint16_t> words;
  words.reserve(events.size() + events.size() / 2 + 16);
  Evt3Encoder enc(&words);
  EncodeEvt3Into(events, triggers, vectorize, &enc);
  return words;
}

std::vector<uint16_t> Evt3PacketEncoder::Encode(const std::vector<Event>& events,
                                                const std::vector<Trigger>& triggers,
                                                bool vectorize) {
  std::vector<uint16_t> words;
  words.reserve(events.size() + events.size() / 2 + 16);
  Evt3Encoder enc(&words, high_, low_, y_);
  EncodeEvt3Into(events, triggers, vectorize, &enc);
  high_ = enc.high();
  low_ = enc.low();
  y_ = enc.y();
  return words;
}

void WriteEvt3(const std::string& path, const std::vector<Event>& events,
               const std::vector<Trigger>& triggers, const RawWriterOptions& options) {
  CheckSortedEvents(events, triggers, path, 2048);
  WriteFile(path, Header("EVT3", options), EncodeEvt3(events, triggers, options.vectorize));
}

void WriteEvt2(const std::string& path, const std::vector<Event>& events,
               const std::vector<Trigger>& triggers, const RawWriterOptions& options) {
  CheckSortedEvents(events, triggers, path, 2048);
  std::vector<uint32_t> words;
  words.reserve(events.size() + 16);
  int64_t high = -1;
  auto set_time = [&](int64_t t) {
    const int64_t h = t >> 6;
    if (h == high) return;
    int64_t cur = high < 0 ? 0 : high;
    if (high < 0) words.push_back(0x80000000u);
    while (h - cur > (int64_t{1} << 26)) {
      cur += int64_t{1} << 26;
      words.push_back(0x80000000u | static_cast<uint32_t>(cur & 0x0FFFFFFF));
    }
    words.push_back(0x80000000u | static_cast<uint32_t>(h & 0x0FFFFFFF));
    high = h;
  };
  size_t i = 0, k = 0;
  while (i < events.size() || k < triggers.size()) {
    if (k < triggers.size() && (i >= events.size() || triggers[k].t_us <= events[i].t_us)) {
      const Trigger& tr = triggers[k++];
      set_time(tr.t_us);
      words.push_back(0xA0000000u | (static_cast<uint32_t>(tr.t_us & 0x3F) << 22) |
                      ((tr.id & 0x1F) << 8) | (tr.value & 1));
      continue;
    }
    const Event& e = events[i++];
    set_time(e.t_us);
    words.push_back((static_cast<uint32_t>(e.p ? 1 : 0) << 28) |
                    (static_cast<uint32_t>(e.t_us & 0x3F) << 22) |
                    (static_cast<uint32_t>(e.x) << 11) | e.y);
  }
  WriteFile(path, Header("EVT2", options), words);
}

void WriteDat(const std::string& path, const std::vector<Event>& events, EventGeometry geometry) {
  CheckSortedEvents(events, {}, path, 0x4000);
  std::string header = "% Data file containing Event2D events.\n% Version 2\n";
  header += Str() << "% Width " << geometry.width << "\n% Height " << geometry.height << "\n";
  header += std::string("\x00\x08", 2);
  std::vector<uint32_t> words;
  words.reserve(2 * events.size());
  for (const Event& e : events) {
    words.push_back(static_cast<uint32_t>(e.t_us & 0xFFFFFFFF));
    words.push_back(static_cast<uint32_t>(e.x) | (static_cast<uint32_t>(e.y) << 14) |
                    (static_cast<uint32_t>(e.p ? 1 : 0) << 28));
  }
  WriteFile(path, header, words);
}

}  // namespace evortho
