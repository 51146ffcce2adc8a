#include "io/event_raw.h"
#include "tests/io/event_testing.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>

#include "core/error.h"
#include "io/event_reader.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

std::string Fixture(const std::string& name) { return testing::TestDataDir() + "/events/" + name; }

struct Stats {
  int64_t count = 0, on = 0;
  int64_t t_min = INT64_MAX, t_max = INT64_MIN;
  int max_x = -1, max_y = -1;
  bool sorted = true;
};

// Streams the whole recording in windows of `window_us`.
Stats StreamAll(EventReader* reader, int64_t window_us) {
  const EventStreamInfo info = reader->Info();
  Stats s;
  int64_t prev = INT64_MIN;
  std::vector<Event> w;
  for (int64_t t0 = info.t_first_us; t0 <= info.t_last_us; t0 += window_us) {
    w.clear();
    reader->ReadWindow(t0, t0 + window_us, &w);
    for (const Event& e : w) {
      ++s.count;
      s.on += e.p;
      s.t_min = std::min(s.t_min, e.t_us);
      s.t_max = std::max(s.t_max, e.t_us);
      s.max_x = std::max<int>(s.max_x, e.x);
      s.max_y = std::max<int>(s.max_y, e.y);
      if (e.t_us < prev) s.sorted = false;
      prev = e.t_us;
      EXPECT_GE(e.t_us, t0);
      EXPECT_LT(e.t_us, t0 + window_us);
    }
  }
  return s;
}

TEST(EventRaw, RealEvt3CountsMatchTruth) {
  auto reader = OpenEventReader(Fixture("evt3_test_pedestrians.raw"));
  const EventStreamInfo info = reader->Info();
  EXPECT_EQ(info.format, "evt3");
  EXPECT_EQ(info.num_events, 5000);
  EXPECT_EQ(info.geometry.width, 1280);  // from plugin_name gen41
  EXPECT_EQ(info.geometry.height, 720);
  const double duration_ms = (info.t_last_us - info.t_first_us) / 1000.0;
  EXPECT_GT(duration_ms, 40.0);
  EXPECT_LT(duration_ms, 50.0);
  const Stats s = StreamAll(reader.get(), 1000);
  EXPECT_EQ(s.count, 5000);
  EXPECT_TRUE(s.sorted);
  EXPECT_EQ(s.t_min, info.t_first_us);
  EXPECT_EQ(s.t_max, info.t_last_us);
  EXPECT_LT(s.max_x, 1280);
  EXPECT_LT(s.max_y, 720);
  EXPECT_GT(s.on, 0);
  EXPECT_LT(s.on, s.count);
}

TEST(EventRaw, RealEvt2CountsMatchTruth) {
  auto reader = OpenEventReader(Fixture("evt2_test_sparklers.raw"));
  const EventStreamInfo info = reader->Info();
  EXPECT_EQ(info.format, "evt2");
  EXPECT_EQ(info.num_events, 521252);
  EXPECT_EQ(info.geometry.width, 640);  // from plugin_name gen3
  EXPECT_EQ(info.geometry.height, 480);
  const double duration_ms = (info.t_last_us - info.t_first_us) / 1000.0;
  EXPECT_GT(duration_ms, 90.0);
  EXPECT_LT(duration_ms, 100.0);
  const Stats s = StreamAll(reader.get(), 5000);
  EXPECT_EQ(s.count, 521252);
  EXPECT_TRUE(s.sorted);
  EXPECT_EQ(s.on, 185861);  // CD_ON words in the file
}

TEST(EventRaw, RealDatCountsMatchTruth) {
  auto reader = OpenEventReader(Fixture("NCARS_obj_004397_td.dat"));
  const EventStreamInfo info = reader->Info();
  EXPECT_EQ(info.format, "dat");
  EXPECT_EQ(info.num_events, 4407);
  const double duration_ms = (info.t_last_us - info.t_first_us) / 1000.0;
  EXPECT_GT(duration_ms, 90.0);
  EXPECT_LE(duration_ms, 100.0);
  const Stats s = StreamAll(reader.get(), 10'000);
  EXPECT_EQ(s.count, 4407);
  // No geometry in the header: the largest coordinates give it.
  EXPECT_EQ(info.geometry.width, s.max_x + 1);
  EXPECT_EQ(info.geometry.height, s.max_y + 1);
}

// Random events with runs on one row at one time (vectorisable), long gaps
// spanning several EVT3 time-high wrap-arounds (2^24 us) and triggers.
std::vector<Event> MakeEvents(int n, uint32_t seed, int64_t t_start) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> ux(0, 1279), uy(0, 719), up(0, 1), urun(0, 9), udt(0, 30);
  std::vector<Event> events;
  int64_t t = t_start;
  for (int iter = 1; static_cast<int>(events.size()) < n; ++iter) {
    if (iter % 500 == 0) t += 40'000'000;  // > 2 wraps of 2^24
    t += udt(rng);
    const int y = uy(rng), p = up(rng);
    if (urun(rng) < 3) {
      // A row segment: increasing x, some holes, some wide jumps.
      int x = ux(rng) % 1100;
      const int len = 3 + urun(rng) * 4;
      for (int i = 0; i < len && x < 1280; ++i) {
        events.push_back(
            {t, static_cast<uint16_t>(x), static_cast<uint16_t>(y), static_cast<int8_t>(p)});
        x += 1 + (urun(rng) == 0 ? 13 : urun(rng) % 3);
      }
    } else {
      events.push_back(
          {t, static_cast<uint16_t>(ux(rng)), static_cast<uint16_t>(y), static_cast<int8_t>(p)});
    }
  }
  return events;
}

std::vector<Trigger> MakeTriggers(const std::vector<Event>& events) {
  std::vector<Trigger> triggers;
  for (int64_t t = events.front().t_us; t < events.back().t_us; t += 7'777'777)
    triggers.push_back(
        {t, static_cast<int8_t>(triggers.size() % 2), static_cast<int16_t>(triggers.size() % 3)});
  return triggers;
}

std::vector<Event> ReadAll(EventReader* reader) {
  const auto info = reader->Info();
  std::vector<Event> all;
  reader->ReadWindow(info.t_first_us, info.t_last_us + 1, &all);
  return all;
}

class RawRoundTrip : public ::testing::TestWithParam<std::string> {};

TEST_P(RawRoundTrip, EventsAndTriggersSurvive) {
  testing::TempDir dir;
  const std::string format = GetParam();
  const auto events = MakeEvents(20'000, 11, 123'456);
  const auto triggers = MakeTriggers(events);
  ASSERT_GT(events.back().t_us, int64_t{8} << 24);  // several wraps
  const std::string path = dir.Join("rec.bin");     // detection by content
  RawWriterOptions options;
  options.geometry = {1280, 720};
  if (format == "evt3") WriteEvt3(path, events, triggers, options);
  if (format == "evt3-novect") {
    options.vectorize = false;
    WriteEvt3(path, events, triggers, options);
  }
  if (format == "evt2") WriteEvt2(path, events, triggers, options);
  if (format == "dat") WriteDat(path, events, {1280, 720});
  auto reader = OpenEventReader(path);
  const auto info = reader->Info();
  EXPECT_EQ(info.format, format == "evt3-novect" ? "evt3" : format);
  EXPECT_EQ(info.geometry.width, 1280);
  EXPECT_EQ(info.geometry.height, 720);
  EXPECT_EQ(info.num_events, static_cast<int64_t>(events.size()));
  EXPECT_EQ(info.t_first_us, events.front().t_us);
  EXPECT_EQ(info.t_last_us, events.back().t_us);
  testing::ExpectSameEvents(ReadAll(reader.get()), events);
  if (format != "dat") {
    const auto read = reader->Triggers();
    ASSERT_EQ(read.size(), triggers.size());
    for (size_t i = 0; i < read.size(); ++i) {
      EXPECT_EQ(read[i].t_us, triggers[i].t_us);
      EXPECT_EQ(read[i].value, triggers[i].value);
      EXPECT_EQ(read[i].id, triggers[i].id);
    }
  }
  // Windows in increasing order, then one going back (rewind).
  std::vector<Event> w;
  const int64_t a = events[3000].t_us, b = events[9000].t_us;
  reader->ReadWindow(a, b, &w);
  std::vector<Event> expect;
  for (const Event& e : events)
    if (e.t_us >= a && e.t_us < b) expect.push_back(e);
  testing::ExpectSameEvents(w, expect);
  w.clear();
  reader->ReadWindow(0, events[10].t_us, &w);
  EXPECT_EQ(w.size(),
            static_cast<size_t>(std::count_if(events.begin(), events.end(), [&](const Event& e) {
              return e.t_us < events[10].t_us;
            })));
}

INSTANTIATE_TEST_SUITE_P(Formats, RawRoundTrip,
                         ::testing::Values("evt3", "evt3-novect", "evt2", "dat"));

TEST(EventRaw, Evt3VectorisationShrinksTheStream) {
  std::vector<Event> row;
  for (int x = 100; x < 400; ++x) row.push_back({5000, static_cast<uint16_t>(x), 7, 1});
  const auto vect = EncodeEvt3(row, {}, true);
  const auto plain = EncodeEvt3(row, {}, false);
  EXPECT_LT(vect.size() * 5, plain.size());
  Evt3Decoder d;
  std::vector<Event> out(vect.size() * Evt3Decoder::kMaxEventsPerWord);
  out.resize(d.Decode(vect.data(), vect.size(), out.data(), nullptr));
  testing::ExpectSameEvents(out, row);
}

// Hand-written EVT3 words: TIME_LOW stepping back is not a wrap, TIME_HIGH
// going from 4095 to 0 is.
TEST(EventRaw, Evt3TimeLowBackStepAndTimeHighWrap) {
  const std::vector<uint16_t> words = {
      0x2005,  // ADDR_X before any TIME_HIGH: dropped (time unknown)
      0x8005,  // TIME_HIGH 5
      0x6064,  // TIME_LOW 100
      0x0010,  // ADDR_Y 16
      0x2801,  // ADDR_X 1, ON
      0x605A,  // TIME_LOW 90 (back-step)
      0x2002,  // ADDR_X 2, OFF
      0x8FFF,  // TIME_HIGH 4095
      0x6001,  // TIME_LOW 1
      0x2003,  // ADDR_X 3
      0x8000,  // TIME_HIGH 0: wrapped
      0x6002,  // TIME_LOW 2
      0xA101,  // EXT_TRIGGER id 1, value 1
      0x3804,  // VECT_BASE_X 4, ON
      0x5005,  // VECT_8 0b101 -> x 4, 6
      0x4001,  // VECT_12 bit 0 -> x 12
  };
  Evt3Decoder d;
  std::vector<Event> out(words.size() * 12);
  std::vector<Trigger> triggers;
  out.resize(d.Decode(words.data(), words.size(), out.data(), &triggers));
  ASSERT_EQ(out.size(), 6u);
  EXPECT_EQ(out[0].t_us, (5 << 12) + 100);
  EXPECT_EQ(out[0].p, 1);
  EXPECT_EQ(out[0].y, 16);
  EXPECT_EQ(out[1].t_us, (5 << 12) + 90);
  EXPECT_EQ(out[2].t_us, (4095 << 12) + 1);
  const int64_t wrapped = (int64_t{1} << 24) + 2;
  EXPECT_EQ(out[3].t_us, wrapped);
  EXPECT_EQ(out[3].x, 4);
  EXPECT_EQ(out[4].x, 6);
  EXPECT_EQ(out[5].x, 12);
  EXPECT_EQ(out[5].p, 1);
  ASSERT_EQ(triggers.size(), 1u);
  EXPECT_EQ(triggers[0].t_us, wrapped);
  EXPECT_EQ(triggers[0].id, 1);
  EXPECT_EQ(triggers[0].value, 1);
}

// Overlapping and backward windows (within and beyond the kept history) and
// a TIME_LOW back-step across a window boundary.
TEST(EventRaw, OverlappingWindowsAndBackStepAcrossWindows) {
  testing::TempDir dir;
  const auto events = MakeEvents(30'000, 21, 0);
  WriteEvt3(dir.Join("a.raw"), events, {});
  auto reader = OpenEventReader(dir.Join("a.raw"));
  auto brute = [&](int64_t t0, int64_t t1) {
    std::vector<Event> out;
    for (const Event& e : events)
      if (e.t_us >= t0 && e.t_us < t1) out.push_back(e);
    return out;
  };
  const int64_t t_end = events.back().t_us;
  std::mt19937 rng(3);
  std::uniform_int_distribution<int64_t> back(0, 300'000), len(1, 20'000);
  int64_t t = 0;
  for (int k = 0; k < 300 && t < t_end; ++k) {
    const int64_t t0 = std::max<int64_t>(0, t - (k % 7 == 0 ? back(rng) : 0));
    const int64_t t1 = t0 + len(rng);
    std::vector<Event> w;
    reader->ReadWindow(t0, t1, &w);
    testing::ExpectSameEvents(w, brute(t0, t1));
    t = t1 + (k % 3 == 0 ? 1'000'000 : 0);
  }
  // Hand-made stream: TIME_LOW steps back from 1000 to 995 us.
  std::string raw = "% evt 3.0\n% format EVT3;height=10;width=10\n% end\n";
  const std::vector<uint16_t> words = {0x8000, 0x63E8, 0x0001, 0x2001,  // t=1000
                                       0x63E3, 0x2002,                  // t=995
                                       0x6400, 0x2003};                 // t=1024
  raw.append(reinterpret_cast<const char*>(words.data()), words.size() * 2);
  testing::WriteTextFile(dir.Join("b.raw"), raw);
  auto r2 = OpenEventReader(dir.Join("b.raw"));
  EXPECT_EQ(r2->Info().num_events, 3);
  std::vector<Event> w;
  r2->ReadWindow(0, 998, &w);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].t_us, 995);
  EXPECT_EQ(w[0].x, 2);
  w.clear();
  r2->ReadWindow(998, 2000, &w);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_EQ(w[0].t_us, 1000);
  EXPECT_EQ(w[1].t_us, 1024);
}

TEST(EventRaw, HeaderGeometryAndErrors) {
  testing::TempDir dir;
  testing::WriteTextFile(dir.Join("a.raw"), "% evt 3.0\n% format EVT3;height=480;width=640\n");
  RawHeader h = ReadRawHeader(dir.Join("a.raw"));
  EXPECT_EQ(h.format, RawFormat::kEvt3);
  EXPECT_EQ(h.geometry.width, 640);
  EXPECT_EQ(h.geometry.height, 480);
  testing::WriteTextFile(dir.Join("b.raw"), "% geometry 320x240\n% evt 2.0\n");
  h = ReadRawHeader(dir.Join("b.raw"));
  EXPECT_EQ(h.format, RawFormat::kEvt2);
  EXPECT_EQ(h.geometry.width, 320);
  EXPECT_EQ(GeometryFromSensorName("hal_plugin_imx636_evk4").width, 1280);
  EXPECT_EQ(GeometryFromSensorName("hal_plugin_gen3_fx3").height, 480);

  // Found by fuzzing: a last header line without '\n' put the payload one
  // byte beyond the end of the file.
  testing::WriteTextFile(dir.Join("h.raw"), "% evt 3.0\n% end");
  EXPECT_EQ(ReadRawHeader(dir.Join("h.raw")).data_offset, 15u);
  testing::WriteTextFile(dir.Join("c.raw"), "% evt 4.0\n");
  EXPECT_THROW(ReadRawHeader(dir.Join("c.raw")), Error);
  testing::WriteTextFile(dir.Join("d.raw"), "no header here");
  EXPECT_THROW(OpenEventReader(dir.Join("d.raw")), Error);
  EXPECT_THROW(OpenEventReader(dir.Join("missing.raw")), Error);
  testing::WriteTextFile(dir.Join("e.dat"), std::string("% Version 2\n\x00\x10", 14));
  EXPECT_THROW(ReadRawHeader(dir.Join("e.dat")), Error);  // event size 16
  // Events outside the geometry the header claims.
  std::vector<Event> ev = {{10, 700, 10, 1}};
  RawWriterOptions o;
  o.geometry = {640, 480};
  WriteEvt3(dir.Join("f.raw"), ev, {}, o);
  EXPECT_THROW(OpenEventReader(dir.Join("f.raw"))->Info(), Error);
  // Unsorted input to a writer.
  std::vector<Event> bad = {{10, 1, 1, 1}, {5, 1, 1, 1}};
  EXPECT_THROW(WriteEvt2(dir.Join("g.raw"), bad, {}), Error);
}

TEST(EventRaw, SequenceFolderResolution) {
  testing::TempDir dir;
  EXPECT_THROW(OpenEventReader(dir.path()), Error);
  std::vector<Event> ev = {{10, 1, 1, 1}, {20, 2, 2, 0}};
  WriteEvt3(dir.Join("events.raw"), ev, {});
  EXPECT_EQ(ResolveEventRecording(dir.path()), dir.Join("events.raw"));
  EXPECT_EQ(OpenEventReader(dir.path())->Info().num_events, 2);
}

}  // namespace
}  // namespace evortho

namespace evortho {
namespace {

// Packets of a long stream (past the 2^24 us TIME_HIGH wrap and past half of
// it, where a restarted encoder would read as a wrap) decode to the original
// times with one decoder fed packet by packet.
TEST(Evt3PacketEncoder, PacketsOfALongStreamDecodeContinuously) {
  std::vector<Event> all;
  for (int64_t t = 0; t < 40'000'000; t += 997)
    all.push_back({t, static_cast<uint16_t>(t % 640), 5, 1});
  Evt3PacketEncoder enc;
  Evt3Decoder dec;
  std::vector<Event> out;
  for (size_t i = 0; i < all.size(); i += 1000) {
    const std::vector<Event> packet(all.begin() + i, all.begin() + std::min(all.size(), i + 1000));
    const std::vector<uint16_t> words = enc.Encode(packet, {});
    std::vector<Event> buf(words.size() * Evt3Decoder::kMaxEventsPerWord);
    buf.resize(dec.Decode(words.data(), words.size(), buf.data(), nullptr));
    out.insert(out.end(), buf.begin(), buf.end());
  }
  ASSERT_EQ(out.size(), all.size());
  for (size_t i = 0; i < all.size(); i += 101) EXPECT_EQ(out[i].t_us, all[i].t_us) << i;
  EXPECT_EQ(out.back().t_us, all.back().t_us);
}

}  // namespace
}  // namespace evortho
