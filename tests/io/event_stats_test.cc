#include "io/event_stats.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "io/event_raw.h"
#include "io/events_h5.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

// 2 s of events at a known rate (one event every 100 us, every third ON)
// plus 50 Hz trigger pulses (rising + falling edges).
void MakeSequence(const std::string& dir, bool raw) {
  std::vector<Event> events;
  for (int64_t t = 1'000'000; t < 3'000'000; t += 100)
    events.push_back({t, static_cast<uint16_t>(t % 640), static_cast<uint16_t>(t % 480),
                      static_cast<int8_t>((t / 100) % 3 == 0)});
  std::vector<Trigger> triggers;
  for (int64_t t = 1'000'000; t <= 3'000'000; t += 20'000) {
    triggers.push_back({t, 1, 0});
    triggers.push_back({t + 1000, 0, 0});
  }
  if (raw) {
    RawWriterOptions o;
    o.geometry = {640, 480};
    WriteEvt3(dir + "/events.raw", events, triggers, o);
  } else {
    WriteEventsH5(dir + "/events.h5", events, {640, 480}, {}, triggers);
  }
  std::string imu = "t,wx,wy,wz,ax,ay,az\n";
  for (int i = 0; i < 800; ++i) imu += std::to_string(1.0 + i / 400.0) + ",0,0,0,0,0,9.81\n";
  testing::WriteTextFile(dir + "/imu.csv", imu);
  std::filesystem::create_directories(dir + "/rgb");
  std::string frames = "file,t\n";
  for (int i = 0; i < 21; ++i)
    frames += std::to_string(i) + ".png," + std::to_string(1.0 + i * 0.1) + "\n";
  testing::WriteTextFile(dir + "/rgb/frames.csv", frames);
  std::filesystem::create_directories(dir + "/sync");
  testing::WriteTextFile(dir + "/sync/rgb.csv", "t\n0.5\n0.52\n0.54\n");
}

class EventStatsTest : public ::testing::TestWithParam<bool> {};

TEST_P(EventStatsTest, CountsRatesAndTriggers) {
  testing::TempDir dir;
  MakeSequence(dir.path(), GetParam());
  EventStatsOptions options;
  options.max_events_per_window = 1000;  // forces window adaptation
  const EventStats s = ComputeEventStats(dir.path(), options);
  EXPECT_EQ(s.info.format, GetParam() ? "evt3" : "hdf5-m3ed");
  EXPECT_EQ(s.info.geometry.width, 640);
  EXPECT_EQ(s.num_events, 20'000);
  EXPECT_EQ(s.num_on, 6666);  // multiples of 3 in [10000, 29999]
  EXPECT_EQ(s.t_first_us, 1'000'000);
  EXPECT_EQ(s.t_last_us, 2'999'900);
  EXPECT_NEAR(s.EventRate(), 10'000, 1);
  EXPECT_EQ(s.num_triggers, 202);
  EXPECT_EQ(s.num_rising_triggers, 101);
  EXPECT_NEAR(s.TriggerRate(), 50.0, 1e-9);
}

INSTANTIATE_TEST_SUITE_P(Formats, EventStatsTest, ::testing::Values(false, true));

TEST(EventStats, RealEvt2File) {
  const EventStats s =
      ComputeEventStats(testing::TestDataDir() + "/events/evt2_test_sparklers.raw");
  EXPECT_EQ(s.num_events, 521252);
  EXPECT_EQ(s.num_on, 185861);
  EXPECT_EQ(s.num_triggers, 0);
}

TEST(EventStats, SensorCsvs) {
  testing::TempDir dir;
  MakeSequence(dir.path(), false);
  const auto csvs = SequenceSensorCsvs(dir.path());
  ASSERT_EQ(csvs.size(), 3u);
  EXPECT_EQ(csvs[0].first, "imu");
  EXPECT_EQ(csvs[1].first, "rgb/frames");
  EXPECT_EQ(csvs[2].first, "sync/rgb");
  const SensorCsvStats imu = SummarizeSensorCsv(csvs[0].second, "imu");
  EXPECT_EQ(imu.rows, 800);
  EXPECT_NEAR(imu.RateHz(), 400.0, 1e-6);
  EXPECT_NEAR(imu.t_first_s, 1.0, 1e-9);
  EXPECT_EQ(imu.non_increasing, 0);
  const SensorCsvStats frames = SummarizeSensorCsv(csvs[1].second, "rgb/frames");
  EXPECT_EQ(frames.rows, 21);
  EXPECT_NEAR(frames.RateHz(), 10.0, 1e-6);

  testing::WriteTextFile(dir.Join("no_t.csv"), "time,x\n1,2\n");
  EXPECT_THROW(SummarizeSensorCsv(dir.Join("no_t.csv"), "x"), Error);
  testing::WriteTextFile(dir.Join("bad.csv"), "t,x\n1,2\nabc,3\n");
  EXPECT_THROW(SummarizeSensorCsv(dir.Join("bad.csv"), "x"), Error);
  EXPECT_THROW(SummarizeSensorCsv(dir.Join("missing.csv"), "x"), Error);
}

TEST(EventStats, InspectCliJsonOnSequence) {
  const std::string cli = testing::CliPath();
  if (!std::filesystem::exists(cli)) GTEST_SKIP() << "evortho CLI not built: " << cli;
  testing::TempDir dir;
  MakeSequence(dir.path(), false);
  std::string out;
  ASSERT_EQ(testing::RunCommand(cli + " -q inspect --json " + dir.path(), &out), 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["events"]["events"], 20000);
  EXPECT_EQ(j["events"]["format"], "hdf5-m3ed");
  EXPECT_EQ(j["events"]["width"], 640);
  EXPECT_NEAR(j["events"]["trigger_rate_hz"].get<double>(), 50.0, 1e-6);
  EXPECT_EQ(j["sensors"]["imu"]["rows"], 800);
  EXPECT_NEAR(j["sensors"]["imu"]["rate_hz"].get<double>(), 400.0, 1e-6);
  // Text output of a single file, and a clear error for a missing one.
  ASSERT_EQ(
      testing::RunCommand(
          cli + " inspect " + testing::TestDataDir() + "/events/evt3_test_pedestrians.raw", &out),
      0)
      << out;
  EXPECT_NE(out.find("5000"), std::string::npos) << out;
  EXPECT_NE(out.find("1280 x 720"), std::string::npos) << out;
  EXPECT_EQ(testing::RunCommand(cli + " inspect " + dir.Join("nope.h5"), &out), 1);
  EXPECT_NE(out.find("nope.h5"), std::string::npos) << out;
}

}  // namespace
}  // namespace evortho
