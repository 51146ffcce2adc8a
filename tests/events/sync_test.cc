#include "events/sync.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "core/error.h"
#include "io/csv.h"
#include "io/events_h5.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

// A sensor clock: local = offset + (1 + drift) * t + N(0, jitter).
struct TrueClock {
  double offset_s = 0;
  double drift_ppm = 0;
  double jitter_s = 0;
  double lost = 0;  // probability that a regular pulse is lost
  double Local(double t) const { return offset_s + (1 + drift_ppm * 1e-6) * t; }
};

constexpr double kAnchorS = 0.7;

std::vector<double> Pulses(const TrueClock& c, int64_t num_regular, uint32_t seed,
                           std::vector<int64_t> drop_slots = {},
                           std::vector<int64_t>* slots_out = nullptr) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0, 1);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> t;
  for (int64_t slot : SyncPulseSlots(kDefaultSyncGapPattern, num_regular)) {
    if (std::find(drop_slots.begin(), drop_slots.end(), slot) != drop_slots.end()) continue;
    if (slot > 13 && u(rng) < c.lost) continue;
    t.push_back(c.Local(kAnchorS + slot * kDefaultSyncPeriodS) + c.jitter_s * n01(rng));
    if (slots_out) slots_out->push_back(slot);
  }
  return t;
}

// Expected model of `s` against reference `r`: t_ref = (1+D) t_local + O.
void ExpectModel(const ClockModel& m, const TrueClock& s, const TrueClock& r, double drift_tol_ppm,
                 double time_tol_s) {
  const double k = (1 + r.drift_ppm * 1e-6) / (1 + s.drift_ppm * 1e-6);
  EXPECT_NEAR(m.drift_ppm, (k - 1) * 1e6, drift_tol_ppm) << m.sensor;
  // Compare mapped times over the recording rather than the raw offset.
  for (double t : {0.0, 30.0, 60.0}) {
    EXPECT_NEAR(m.ToReference(s.Local(t)), r.Local(t), time_tol_s) << m.sensor << " t=" << t;
  }
}

TEST(Sync, SlotsOfACleanTrain) {
  std::vector<int64_t> truth;
  const auto t = Pulses({1.5, 30, 0, 0}, 100, 1, {}, &truth);
  const PulseSlots s = AssignPulseSlots(t, {}, "test");
  EXPECT_EQ(s.anchor_index, 0);
  ASSERT_EQ(s.slot.size(), truth.size());
  for (size_t i = 0; i < truth.size(); ++i) EXPECT_EQ(s.slot[i], truth[i]) << i;
  EXPECT_EQ(s.num_unassigned, 0);
}

TEST(Sync, LostAnchorLostPatternPulseAndSpuriousPulse) {
  for (const std::vector<int64_t>& drop :
       {std::vector<int64_t>{0}, std::vector<int64_t>{10}, std::vector<int64_t>{4, 20, 21}}) {
    std::vector<int64_t> truth;
    auto t = Pulses({-2.0, -15, 2e-5, 0.01}, 500, 2, drop, &truth);
    // A glitch half-way between two pulses, and noise before the train.
    t.insert(t.begin() + 40, (t[39] + t[40]) / 2);
    truth.insert(truth.begin() + 40, -1);
    t.insert(t.begin(), t[0] - 5.0);
    truth.insert(truth.begin(), -1);
    const PulseSlots s = AssignPulseSlots(t, {}, "test");
    EXPECT_EQ(s.anchor_index, drop[0] == 0 ? -1 : 1);
    ASSERT_EQ(s.slot.size(), truth.size());
    for (size_t i = 0; i < truth.size(); ++i) ASSERT_EQ(s.slot[i], truth[i]) << i;
  }
}

TEST(Sync, NoPatternOrBadInputIsAnError) {
  std::vector<double> regular;
  for (int i = 0; i < 200; ++i) regular.push_back(10 + i * 0.02);
  EXPECT_THROW(AssignPulseSlots(regular, {}, "regular.csv"), Error);
  auto t = Pulses({}, 50, 3);
  std::swap(t[20], t[21]);
  EXPECT_THROW(AssignPulseSlots(t, {}, "unsorted.csv"), Error);
  t = Pulses({}, 50, 3);
  t[5] = std::nan("");
  EXPECT_THROW(AssignPulseSlots(t, {}, "nan.csv"), Error);
  SyncOptions bad;
  bad.gap_pattern = {3, 0};
  std::string error;
  EXPECT_FALSE(bad.Check(&error));
}

TEST(Sync, RecoversOffsetAndDriftWithJitterLostPulsesAndOutliers) {
  const TrueClock events{0.25, 12.0, 1e-5, 0.005};
  const TrueClock rgb{-3.2, -35.0, 2e-5, 0.01};
  const TrueClock imu{1234.5, 80.0, 5e-5, 0.02};
  const int64_t n = 3000;  // 60 s
  std::map<std::string, std::vector<double>> pulses = {
      {"events", Pulses(events, n, 10)}, {"rgb", Pulses(rgb, n, 11)}, {"imu", Pulses(imu, n, 12)}};
  // Outliers: a few rgb pulses late by 3 ms (still within the slot).
  for (int i = 100; i < 2900; i += 300) pulses["rgb"][i] += 0.003;
  SyncOptions options;
  const auto clocks = SynchroniseClocks(pulses, {}, options);
  ASSERT_EQ(clocks.size(), 3u);
  for (const ClockModel& m : clocks) {
    if (m.sensor == "events") {
      EXPECT_EQ(m.offset_s, 0);
      EXPECT_EQ(m.drift_ppm, 0);
      continue;
    }
    const TrueClock& truth = m.sensor == "rgb" ? rgb : imu;
    ExpectModel(m, truth, events, 0.3, 1.5e-5);
    EXPECT_GT(m.matched, 2800);
    EXPECT_LT(m.residual_rms_s, 1.5 * std::hypot(truth.jitter_s, events.jitter_s));
    if (m.sensor == "rgb") {
      EXPECT_GE(m.rejected, 9);  // the 3 ms outliers (and little else)
      EXPECT_LT(m.rejected, 40);
    }
  }
}

TEST(Sync, LongDropoutWithStrongDrift) {
  const TrueClock ref{0, 0, 0, 0};
  const TrueClock s{5.0, 200.0, 1e-5, 0};
  std::vector<int64_t> drop;
  for (int64_t k = 200; k < 200 + 5000; ++k) drop.push_back(k);  // 100 s silence
  std::map<std::string, std::vector<double>> pulses = {{"events", Pulses(ref, 20000, 1)},
                                                       {"s", Pulses(s, 20000, 2, drop)}};
  const auto clocks = SynchroniseClocks(pulses, {}, {});
  const ClockModel& m = clocks[1].sensor == "s" ? clocks[1] : clocks[0];
  ExpectModel(m, s, ref, 0.05, 1e-5);
  EXPECT_EQ(m.rejected, 0);
}

TEST(Sync, MissingReferenceOrTooFewPulses) {
  std::map<std::string, std::vector<double>> pulses = {{"rgb", Pulses({}, 100, 1)}};
  EXPECT_THROW(SynchroniseClocks(pulses, {}, {}), Error);
  pulses["events"] = Pulses({}, 100, 2);
  SyncOptions o;
  o.min_matched_pulses = 1000;
  EXPECT_THROW(SynchroniseClocks(pulses, {}, o), Error);
}

void WriteT(const std::string& path, const std::vector<double>& t) {
  std::vector<std::vector<std::string>> rows;
  for (double v : t) rows.push_back({FormatDouble(v)});
  WriteCsvAtomic(path, {"t"}, rows);
}

TEST(Sync, SequenceWithTriggersAndApply) {
  testing::TempDir dir;
  const std::string seq = dir.Join("seq");
  std::filesystem::create_directories(seq + "/sync");
  std::filesystem::create_directories(seq + "/rgb");
  // Event camera clock = reference; its triggers are in events.h5.
  const TrueClock ev{0.0, 0.0, 0.0, 0.0};
  const TrueClock rgb{2.5, -20.0, 1e-5, 0.0};
  const TrueClock imu{-1.25, 45.0, 1e-5, 0.0};
  std::vector<Trigger> triggers;
  for (double t : Pulses(ev, 1500, 1)) {
    const int64_t us = std::llround(t * 1e6);
    triggers.push_back({us, 1, 0});
    triggers.push_back({us + 500, 0, 0});  // falling edges are ignored
  }
  WriteEventsH5(seq + "/events.h5", {{100, 1, 1, 1}}, {64, 48}, {}, triggers);
  WriteT(seq + "/sync/rgb.csv", Pulses(rgb, 1500, 2));
  WriteT(seq + "/sync/imu.csv", Pulses(imu, 1500, 3));
  // Data CSVs on the sensors' own clocks: true times 1.0 s + i * step.
  {
    std::vector<std::vector<std::string>> rows;
    for (int i = 0; i < 100; ++i)
      rows.push_back({FormatDouble(imu.Local(1.0 + i * 0.0025)), "0.1", "0", "0", "0", "0", "9.8"});
    WriteCsvAtomic(seq + "/imu.csv", {"t", "wx", "wy", "wz", "ax", "ay", "az"}, rows);
    rows.clear();
    for (int i = 0; i < 10; ++i)
      rows.push_back({std::to_string(i) + ".png", FormatDouble(rgb.Local(2.0 + i * 0.1))});
    WriteCsvAtomic(seq + "/rgb/frames.csv", {"file", "t"}, rows);
    testing::WriteTextFile(seq + "/rgb/0.png", "not really a png");
    testing::WriteTextFile(seq + "/gnss.csv", "t,lat,lon,alt,h_acc,v_acc\n1,0,0,0,1,1\n");
  }
  const std::string out = dir.Join("synced");
  const SyncSummary s = SyncSequence({}, seq, out);
  EXPECT_TRUE(std::filesystem::exists(seq + "/sync/clocks.yaml"));
  const std::string yaml = testing::ReadTextFile(seq + "/sync/clocks.yaml");
  EXPECT_NE(yaml.find("reference: events"), std::string::npos);
  EXPECT_NE(yaml.find("  rgb:\n"), std::string::npos);
  EXPECT_NE(yaml.find("gap_pattern: [3, 5, 2]"), std::string::npos);
  ASSERT_EQ(s.clocks.size(), 3u);
  for (const ClockModel& m : s.clocks) {
    if (m.sensor == "rgb") {
      ExpectModel(m, rgb, ev, 0.5, 2e-5);
    } else if (m.sensor == "imu") {
      ExpectModel(m, imu, ev, 0.5, 2e-5);
    } else {
      EXPECT_EQ(m.source, seq + "/events.h5");
    }
  }
  // Synchronised copy: t back on the event clock (= true time here).
  const CsvTable imu_out = CsvTable::Read(out + "/imu.csv");
  ASSERT_EQ(imu_out.NumRows(), 100u);
  for (size_t r = 0; r < imu_out.NumRows(); ++r)
    EXPECT_NEAR(imu_out.GetDouble(r, 0), 1.0 + r * 0.0025, 2e-5);
  EXPECT_EQ(imu_out.GetString(5, 1), "0.1");
  const CsvTable frames_out = CsvTable::Read(out + "/rgb/frames.csv");
  for (size_t r = 0; r < frames_out.NumRows(); ++r)
    EXPECT_NEAR(frames_out.GetDouble(r, frames_out.Column("t")), 2.0 + r * 0.1, 2e-5);
  EXPECT_TRUE(std::filesystem::is_symlink(out + "/events.h5"));
  EXPECT_TRUE(std::filesystem::is_symlink(out + "/gnss.csv"));  // no gnss pulses
  EXPECT_TRUE(std::filesystem::is_symlink(out + "/rgb/0.png"));
  EXPECT_FALSE(std::filesystem::exists(out + "/sync"));

  // A copy inside the sequence folder does not link itself.
  SyncSequence({}, seq, seq + "/synced");
  EXPECT_TRUE(std::filesystem::exists(seq + "/synced/imu.csv"));
  EXPECT_FALSE(std::filesystem::exists(seq + "/synced/synced"));

  // Bad inputs: no sync folder; apply onto the sequence itself; corrupt CSV.
  EXPECT_THROW(SyncSequence({}, dir.path()), Error);
  EXPECT_THROW(SyncSequence({}, seq, seq), Error);
  testing::WriteTextFile(seq + "/sync/imu.csv", "t\n1.0\nabc\n");
  try {
    SyncSequence({}, seq);
    ADD_FAILURE() << "corrupt pulse file accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("imu.csv"), std::string::npos) << e.what();
  }
}

TEST(Sync, CliWritesClocksAndFailsCleanly) {
  const std::string cli = testing::CliPath();
  if (!std::filesystem::exists(cli)) GTEST_SKIP() << "evortho CLI not built: " << cli;
  testing::TempDir dir;
  const std::string seq = dir.Join("seq");
  std::filesystem::create_directories(seq + "/sync");
  const TrueClock ev{0.0, 0.0, 1e-6, 0.0};
  const TrueClock rgb{-0.75, 30.0, 1e-5, 0.01};
  WriteT(seq + "/sync/events.csv", Pulses(ev, 1000, 4));
  WriteT(seq + "/sync/rgb.csv", Pulses(rgb, 1000, 5));
  std::string out;
  ASSERT_EQ(testing::RunCommand(cli + " -q sync --json " + seq, &out), 0) << out;
  EXPECT_NE(out.find("\"drift_ppm\""), std::string::npos) << out;
  EXPECT_TRUE(std::filesystem::exists(seq + "/sync/clocks.yaml"));
  // No sync folder: one-line error naming it, exit code 1.
  EXPECT_EQ(testing::RunCommand(cli + " sync " + dir.path(), &out), 1);
  EXPECT_NE(out.find("sync"), std::string::npos) << out;
  // A bad pattern option.
  EXPECT_EQ(testing::RunCommand(cli + " sync --gap-pattern 3,x " + seq, &out), 1) << out;
  EXPECT_NE(out.find("--gap-pattern"), std::string::npos) << out;
}

}  // namespace
}  // namespace evortho
