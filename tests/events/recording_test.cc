// Recordings as they come off the rig (issue 14): a simulated flight written
// as a ROS 2 bag by the test writer must prepare exactly as the sequence
// folder it came from; topic choice, sync, Bayer, splits, truncation and
// missing calibration behave as documented.
#include "events/recording.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "events/bag_topics.h"
#include "io/csv.h"
#include "io/event_reader.h"
#include "io/gnss.h"
#include "io/image_io.h"
#include "io/kalibr.h"
#include "pipeline/prepare.h"
#include "sim/simulator.h"
#include "tests/io/m3ed_writer.h"
#include "tests/testing/sequence_bag.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

namespace fs = std::filesystem;

class BagRecording : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir("evortho_bag");
    SimulatorOptions so;
    ApplySimulatorPreset("tiny", &so);
    Simulate(so, dir_->Join("seq"));
    PrepareOptions o = Options();
    seq_summary_ = new PrepareSummary(Prepare(o, dir_->Join("seq"), dir_->Join("prep_seq")));
  }
  static void TearDownTestSuite() {
    delete seq_summary_;
    delete dir_;
  }
  static PrepareOptions Options() {
    PrepareOptions o;
    o.fusion_methods = {"mean"};
    o.downsample.spacing_m = 1.0;
    o.max_frames = 8;
    return o;
  }
  static PrepareOptions BagOptions(bool sync) {
    PrepareOptions o = Options();
    o.recording.calib_path = dir_->Join("seq") + "/calib.yaml";
    o.recording.sync = sync;
    return o;
  }
  // Same frames, times and bytes as the sequence folder's prepare output.
  static void ExpectSameOutput(const std::string& prep, double max_mean_abs_diff) {
    for (const std::string f : {"rgb", "events", "fused_mean"}) {
      const CsvTable a = CsvTable::Read(dir_->Join("prep_seq") + "/" + f + "/frames.csv");
      const CsvTable b = CsvTable::Read(prep + "/" + f + "/frames.csv");
      ASSERT_EQ(a.NumRows(), b.NumRows()) << f;
      for (size_t r = 0; r < a.NumRows(); ++r) {
        EXPECT_EQ(a.GetString(r, 0), b.GetString(r, 0));
        EXPECT_NEAR(a.GetDouble(r, 1), b.GetDouble(r, 1), 2e-6) << f << " row " << r;
        const cv::Mat ia = ReadImage(dir_->Join("prep_seq") + "/" + f + "/" + a.GetString(r, 0));
        const cv::Mat ib = ReadImage(prep + "/" + f + "/" + b.GetString(r, 0));
        ASSERT_EQ(ia.size(), ib.size());
        cv::Mat d;
        cv::absdiff(ia, ib, d);
        const cv::Scalar m = cv::mean(d);
        EXPECT_LE((m[0] + m[1] + m[2]) / ia.channels(), max_mean_abs_diff)
            << f << " " << a.GetString(r, 0);
      }
      const CsvTable ga = CsvTable::Read(dir_->Join("prep_seq") + "/" + f + "/geo.csv");
      const CsvTable gb = CsvTable::Read(prep + "/" + f + "/geo.csv");
      ASSERT_EQ(ga.NumRows(), gb.NumRows());
      for (size_t r = 0; r < ga.NumRows(); ++r) {
        EXPECT_NEAR(ga.GetDouble(r, ga.Column("lat")), gb.GetDouble(r, gb.Column("lat")), 1e-9);
        EXPECT_NEAR(ga.GetDouble(r, ga.Column("alt")), gb.GetDouble(r, gb.Column("alt")), 1e-3);
        EXPECT_NEAR(ga.GetDouble(r, ga.Column("h_acc")), gb.GetDouble(r, gb.Column("h_acc")), 1e-9);
      }
    }
  }
  static testing::TempDir* dir_;
  static PrepareSummary* seq_summary_;
};
testing::TempDir* BagRecording::dir_ = nullptr;
PrepareSummary* BagRecording::seq_summary_ = nullptr;

TEST_F(BagRecording, McapOnTheEventClockPreparesByteIdentically) {
  testing::SequenceBagOptions bo;
  bo.host_offset_s = 0;  // stamps = event clock: nothing to align
  const std::string bag = dir_->Join("same_clock.mcap");
  const int64_t written = testing::WriteSequenceAsBag(dir_->Join("seq"), bag, bo);
  EXPECT_GT(written, 1000);
  const PrepareSummary s = Prepare(BagOptions(false), bag, dir_->Join("prep_same"));
  EXPECT_EQ(s.kept, seq_summary_->kept);
  EXPECT_EQ(s.rgb_frames, seq_summary_->rgb_frames);
  EXPECT_EQ(s.events_read, seq_summary_->events_read);
  EXPECT_EQ(s.dropped, seq_summary_->dropped);
  ExpectSameOutput(dir_->Join("prep_same"), 0.0);
}

TEST_F(BagRecording, HostClockIsAlignedFromTheTriggerPulses) {
  testing::SequenceBagOptions bo;
  bo.host_offset_s = 1.7e9 + 0.123456;
  bo.host_drift_ppm = 35;
  bo.mcap.compression = "lz4";
  const std::string bag = dir_->Join("host_clock.mcap");
  testing::WriteSequenceAsBag(dir_->Join("seq"), bag, bo);
  std::unique_ptr<Recording> rec = OpenRecording(bag, BagOptions(true).recording);
  const RecordingDescription d = rec->Describe();
  bool synced = false;
  for (const std::string& n : d.notes)
    synced |= n.find("aligned from sync pulses") != std::string::npos;
  EXPECT_TRUE(synced);
  const std::vector<RecordingFrame> frames = rec->RgbFrames();
  const CsvTable truth = CsvTable::Read(dir_->Join("seq") + "/rgb/frames.csv");
  ASSERT_EQ(frames.size(), truth.NumRows());
  for (size_t i = 0; i < frames.size(); ++i)
    EXPECT_NEAR(frames[i].t_s, truth.GetDouble(i, 1), 1e-8);
  const PrepareSummary s = Prepare(BagOptions(true), *rec, dir_->Join("prep_host"));
  EXPECT_EQ(s.kept, seq_summary_->kept);
  EXPECT_EQ(s.events_read, seq_summary_->events_read);
  // Stamps map back within 1 ns; the first frame may differ a little: its
  // event span starts at the first IMU sample, where that decides whether
  // the gyro covers it (rotation compensation on or off).
  ExpectSameOutput(dir_->Join("prep_host"), 0.1);
  // Without sync the stamps are trusted: the packet stamps place the events.
  std::unique_ptr<Recording> trusting = OpenRecording(bag, BagOptions(false).recording);
  const std::vector<RecordingFrame> f2 = trusting->RgbFrames();
  EXPECT_NEAR(f2[3].t_s, truth.GetDouble(3, 1), 1e-3);
}

TEST_F(BagRecording, SplitBagFolderReadsAsOneStream) {
  testing::SequenceBagOptions bo;
  bo.host_offset_s = 0;
  bo.splits = 3;
  bo.mcap.compression = "";
  const std::string bag = dir_->Join("split_bag");
  testing::WriteSequenceAsBag(dir_->Join("seq"), bag, bo);
  EXPECT_EQ(DetectRecordingKind(bag), RecordingKind::kRosBagFolder);
  const PrepareSummary s = Prepare(BagOptions(false), bag, dir_->Join("prep_split"));
  EXPECT_EQ(s.events_read, seq_summary_->events_read);
  ExpectSameOutput(dir_->Join("prep_split"), 0.0);
}

TEST_F(BagRecording, BayerFramesAreDetectedAndDemosaiced) {
  for (const std::string pattern : {"RG", "GB"}) {
    testing::SequenceBagOptions bo;
    bo.host_offset_s = 0;
    bo.bayer = pattern;
    const std::string bag = dir_->Join("bayer_" + pattern + ".mcap");
    testing::WriteSequenceAsBag(dir_->Join("seq"), bag, bo);
    std::unique_ptr<Recording> rec = OpenRecording(bag, BagOptions(false).recording);
    rec->RgbFrames();
    const cv::Mat rgb = rec->ReadRgb(5);
    ASSERT_EQ(rgb.channels(), 3);
    const cv::Mat truth =
        ReadImage(dir_->Join("seq") + "/rgb/" +
                  CsvTable::Read(dir_->Join("seq") + "/rgb/frames.csv").GetString(5, 0));
    EXPECT_GT(cv::PSNR(rgb, truth), 25.0) << pattern;
    bool noted = false;
    for (const std::string& n : rec->Describe().notes)
      noted |= n.find("Bayer") != std::string::npos;
    EXPECT_TRUE(noted) << pattern;
  }
}

TEST_F(BagRecording, InspectListsUnknownTopicsAndMissingCalibrationIsAnError) {
  testing::SequenceBagOptions bo;
  const std::string bag = dir_->Join("inspect.mcap");
  testing::WriteSequenceAsBag(dir_->Join("seq"), bag, bo);
  std::unique_ptr<Recording> rec = OpenRecording(bag);
  const RecordingDescription d = rec->Describe();
  bool meta = false;
  int roles = 0;
  for (const RecordingStream& s : d.streams) {
    if (s.name == "/flir/meta") meta = !s.supported && s.role.empty();
    roles += !s.role.empty();
  }
  EXPECT_TRUE(meta);
  EXPECT_EQ(roles, 6);
  try {
    rec->Cameras();
    FAIL() << "no calibration must be an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--calib"), std::string::npos) << e.what();
  }
}

TEST_F(BagRecording, TruncatedBagIsReadUpToTheCut) {
  testing::SequenceBagOptions bo;
  bo.host_offset_s = 0;
  const std::string bag = dir_->Join("full.mcap");
  testing::WriteSequenceAsBag(dir_->Join("seq"), bag, bo);
  const auto size = fs::file_size(bag);
  for (double frac : {0.6, 0.9}) {
    const std::string cut = dir_->Join("cut.mcap");
    fs::copy_file(bag, cut, fs::copy_options::overwrite_existing);
    fs::resize_file(cut, static_cast<uintmax_t>(size * frac));
    std::unique_ptr<Recording> rec = OpenRecording(cut, BagOptions(false).recording);
    bool noted = false;
    for (const std::string& n : rec->Describe().notes)
      noted |= n.find("truncated at byte") != std::string::npos;
    EXPECT_TRUE(noted) << frac;
    EXPECT_LT(rec->RgbFrames().size(),
              CsvTable::Read(dir_->Join("seq") + "/rgb/frames.csv").NumRows());
  }
}

Eigen::Matrix4d Matrix(const Rigid3d& b_from_a) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = b_from_a.rotation.toRotationMatrix();
  m.topRightCorner<3, 1>() = b_from_a.translation;
  return m;
}

// The sequence folder as an M3ED-layout file (LZF), GNSS in /ublox.
void WriteSequenceAsM3ed(const std::string& seq, const std::string& path) {
  testing::M3edFileData d;
  std::unique_ptr<EventReader> reader = OpenEventReader(seq);
  const EventStreamInfo info = reader->Info();
  reader->ReadWindow(info.t_first_us, info.t_last_us + 1, &d.events);
  const CsvTable frames = CsvTable::Read(seq + "/rgb/frames.csv");
  for (size_t r = 0; r < frames.NumRows(); ++r) {
    d.frames.push_back(ReadImage(seq + "/rgb/" + frames.GetString(r, 0)));
    d.frame_ts_us.push_back(std::llround(frames.GetDouble(r, 1) * 1e6));
  }
  const CsvTable imu = CsvTable::Read(seq + "/imu.csv");
  for (size_t r = 0; r < imu.NumRows(); ++r) {
    d.imu_ts_us.push_back(std::llround(imu.GetDouble(r, 0) * 1e6));
    d.imu_omega.emplace_back(imu.GetDouble(r, imu.Column("wx")), imu.GetDouble(r, imu.Column("wy")),
                             imu.GetDouble(r, imu.Column("wz")));
    d.imu_accel.emplace_back(imu.GetDouble(r, imu.Column("ax")), imu.GetDouble(r, imu.Column("ay")),
                             imu.GetDouble(r, imu.Column("az")));
  }
  const std::vector<KalibrCamera> cams = ReadKalibrCamchain(seq + "/calib.yaml");
  d.event_calib = testing::M3edCalibData{
      cams[0].camera, DistortionModelName(cams[0].camera.distortion), Eigen::Matrix4d::Identity()};
  // T_to_prophesee_left = prophesee_left_from_cam.
  d.frame_calib =
      testing::M3edCalibData{cams[1].camera, DistortionModelName(cams[1].camera.distortion),
                             Matrix(cams[1].cn_from_cnm1->Inverse())};
  if (cams[0].cam_from_imu) d.imu_T_to_prophesee_left = Matrix(*cams[0].cam_from_imu);
  const GnssFile gnss = ReadGnssFile(seq + "/gnss.csv");
  for (const GnssSample& g : gnss.track) {
    d.gnss_ts_us.push_back(std::llround(g.t_s * 1e6));
    d.gnss_fix.emplace_back(g.geodetic.lat_deg, g.geodetic.lon_deg, g.geodetic.alt_m);
    d.gnss_h_acc.push_back(g.h_acc_m);
    d.gnss_v_acc.push_back(g.v_acc_m);
  }
  const CsvTable range = CsvTable::Read(seq + "/range.csv");
  for (size_t r = 0; r < range.NumRows(); ++r) {
    d.range_ts_us.push_back(std::llround(range.GetDouble(r, 0) * 1e6));
    d.range_m.push_back(range.GetDoubleOr(r, range.Column("range_m"), NAN));
  }
  testing::WriteM3edFile(path, d);
}

TEST_F(BagRecording, M3edFileWithCalibrationPreparesTheSame) {
  const std::string h5 = dir_->Join("flight_m3ed.h5");
  WriteSequenceAsM3ed(dir_->Join("seq"), h5);
  EXPECT_EQ(DetectRecordingKind(h5), RecordingKind::kM3edHdf5);
  std::unique_ptr<Recording> rec = OpenRecording(h5);
  // The camera chain from the calib groups equals calib.yaml.
  const std::vector<KalibrCamera> a = ReadKalibrCamchain(dir_->Join("seq") + "/calib.yaml");
  const std::vector<KalibrCamera> b = rec->Cameras();
  ASSERT_EQ(b.size(), 2u);
  EXPECT_NEAR(b[1].camera.fx, a[1].camera.fx, 1e-9);
  EXPECT_NEAR((b[1].cn_from_cnm1->translation - a[1].cn_from_cnm1->translation).norm(), 0, 1e-9);
  EXPECT_NEAR(b[1].cn_from_cnm1->rotation.angularDistance(a[1].cn_from_cnm1->rotation), 0, 1e-9);
  const PrepareSummary s = Prepare(Options(), *rec, dir_->Join("prep_m3ed"));
  EXPECT_EQ(s.kept, seq_summary_->kept);
  EXPECT_EQ(s.events_read, seq_summary_->events_read);
  // Times are whole microseconds in the file; the CSVs' decimals differ by
  // under 0.5 us, which can move a range reading across the median window.
  ExpectSameOutput(dir_->Join("prep_m3ed"), 0.5);
}

TEST_F(BagRecording, CommandLineInspectAndPrepareABag) {
  const std::string cli = testing::CliPath();
  if (cli.empty() || !fs::exists(cli)) GTEST_SKIP() << "evortho CLI not built (EVORTHO_CLI)";
  testing::SequenceBagOptions bo;
  const std::string bag = dir_->Join("cli.mcap");
  testing::WriteSequenceAsBag(dir_->Join("seq"), bag, bo);
  std::string out;
  ASSERT_EQ(testing::RunCommand(cli + " inspect " + bag, &out), 0) << out;
  EXPECT_NE(out.find("/event_camera/events"), std::string::npos) << out;
  EXPECT_NE(out.find("unknown type: skipped"), std::string::npos) << out;
  EXPECT_NE(out.find("aligned from sync pulses"), std::string::npos) << out;
  // No calibration in a bag and no --calib: one line saying so, exit 1.
  EXPECT_EQ(testing::RunCommand(cli + " -q prepare " + bag + " -o " + dir_->Join("prep_cli"), &out),
            1)
      << out;
  EXPECT_NE(out.find("--calib"), std::string::npos) << out;
  ASSERT_EQ(testing::RunCommand(cli + " -q prepare " + bag + " --calib " + dir_->Join("seq") +
                                    "/calib.yaml -o " + dir_->Join("prep_cli") +
                                    " --fusion mean --max-frames 3",
                                &out),
            0)
      << out;
  EXPECT_EQ(CsvTable::Read(dir_->Join("prep_cli") + "/events/frames.csv").NumRows(), 3u);
  EXPECT_NE(testing::RunCommand(
                cli + " prepare " + bag + " --topic imu=/nope -o " + dir_->Join("x"), &out),
            0);
  EXPECT_NE(out.find("/nope"), std::string::npos) << out;
}

BagTopic Topic(const std::string& name, RosType type) {
  BagTopic t;
  t.name = name;
  t.ros_type = type;
  t.type = RosTypeName(type);
  return t;
}

TEST(BagTopics, DefaultsOverridesSingleOfTypeAndAmbiguity) {
  std::vector<BagTopic> topics = {Topic("/event_camera/events", RosType::kEventPacket),
                                  Topic("/cam/a", RosType::kCompressedImage),
                                  Topic("/imu0", RosType::kImu), Topic("/imu1", RosType::kImu)};
  // Two IMUs and no default: ambiguous, the error lists both.
  try {
    ChooseBagTopics(topics, {}, "bag");
    FAIL();
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("/imu0"), std::string::npos) << m;
    EXPECT_NE(m.find("/imu1"), std::string::npos) << m;
    EXPECT_NE(m.find("--topic imu="), std::string::npos) << m;
  }
  const auto chosen = ChooseBagTopics(topics, {{"imu", "/imu1"}}, "bag");
  EXPECT_EQ(chosen.at(SensorRole::kImu), "/imu1");
  EXPECT_EQ(chosen.at(SensorRole::kRgb), "/cam/a");  // the only image topic
  EXPECT_EQ(chosen.at(SensorRole::kEvents), "/event_camera/events");
  EXPECT_FALSE(chosen.count(SensorRole::kGnss));
  EXPECT_THROW(ChooseBagTopics(topics, {{"imu", "/nope"}}, "bag"), Error);
  EXPECT_THROW(ChooseBagTopics(topics, {{"imu", "/cam/a"}}, "bag"), Error);  // wrong type
  topics.erase(topics.begin());
  EXPECT_THROW(ChooseBagTopics(topics, {{"imu", "/imu0"}}, "bag"), Error);  // no events
}

}  // namespace
}  // namespace evortho
