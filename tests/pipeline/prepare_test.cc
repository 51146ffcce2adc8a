// `prepare` end to end on the simulator's tiny preset, scored against the
// simulator's true intensity at the event camera.
#include "pipeline/prepare.h"

#include <filesystem>

#include <gtest/gtest.h>
#include <hdf5.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "events/remap.h"
#include "io/csv.h"
#include "io/event_reader.h"
#include "io/events_h5.h"
#include "io/frames_folder.h"
#include "io/image_io.h"
#include "io/kalibr.h"
#include "sim/simulator.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

namespace fs = std::filesystem;

// Pearson correlation over pixels where mask != 0.
double Correlation(const cv::Mat& a8, const cv::Mat& b8, const cv::Mat& mask) {
  cv::Mat a, b;
  a8.convertTo(a, CV_64F);
  b8.convertTo(b, CV_64F);
  cv::Scalar ma, sa, mb, sb;
  cv::meanStdDev(a, ma, sa, mask);
  cv::meanStdDev(b, mb, sb, mask);
  const double cov = cv::mean((a - ma[0]).mul(b - mb[0]), mask)[0];
  return cov / (sa[0] * sb[0] + 1e-12);
}

class PrepareTiny : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir("evortho_prepare");
    SimulatorOptions so;
    ApplySimulatorPreset("tiny", &so);
    Simulate(so, dir_->Join("seq"));
  }
  static void TearDownTestSuite() { delete dir_; }
  static testing::TempDir* dir_;
};
testing::TempDir* PrepareTiny::dir_ = nullptr;

TEST_F(PrepareTiny, WritesFramesFoldersAlignedWithTruth) {
  const std::string seq = dir_->Join("seq");
  const std::string out = dir_->Join("prep");
  PrepareOptions o;
  o.downsample.spacing_m = 1.0;
  const PrepareSummary s = Prepare(o, seq, out);
  ASSERT_GT(s.kept, 3);
  EXPECT_GT(s.events_read, 1000);
  int dropped = 0;
  for (const auto& [r, n] : s.dropped) dropped += n;
  EXPECT_EQ(s.kept + dropped, s.rgb_frames);

  const std::vector<KalibrCamera> calib = ReadKalibrCamchain(seq + "/calib.yaml");
  const Camera pinhole = PinholeOf(calib[0].camera);
  std::vector<std::string> folders = {"rgb", "events"};
  for (const std::string& m : o.fusion_methods) folders.push_back("fused_" + m);
  for (const std::string& f : folders) {
    const std::string dir = out + "/" + f;
    const CsvTable frames = CsvTable::Read(dir + "/frames.csv");
    ASSERT_EQ(static_cast<int>(frames.NumRows()), s.kept) << f;
    const CsvTable geo = CsvTable::Read(dir + "/geo.csv");
    ASSERT_EQ(static_cast<int>(geo.NumRows()), s.kept) << f;
    EXPECT_NEAR(geo.GetDouble(0, geo.Column("lat")), 39.95, 0.05);
    const std::vector<KalibrCamera> cam = ReadKalibrCamchain(dir + "/camera.yaml");
    ASSERT_EQ(cam.size(), 1u);
    EXPECT_EQ(cam[0].camera.distortion, DistortionModel::kNone);
    EXPECT_EQ(cam[0].camera.width, pinhole.width);
    EXPECT_NEAR(cam[0].camera.fx, pinhole.fx, 1e-6);
    const cv::Mat img = ReadImage(dir + "/" + frames.GetString(0, 0));
    EXPECT_EQ(img.cols, pinhole.width);
    EXPECT_EQ(img.rows, pinhole.height);
  }
  // The frames-folder contract of `evortho build`: every folder loads with
  // its camera.yaml and geo.csv, one GNSS prior per image.
  for (const std::string& f :
       {std::string("rgb"), std::string("events"), std::string("fused_quality")}) {
    FramesFolderSummary fs_summary;
    const Scene scene = LoadFramesFolder(out + "/" + f, FramesFolderOptions(), &fs_summary);
    ASSERT_EQ(static_cast<int>(scene.images.size()), s.kept) << f;
    for (const Image& im : scene.images) EXPECT_TRUE(im.prior.valid) << f << " " << im.name;
    ASSERT_EQ(scene.cameras.size(), 1u);
    EXPECT_NEAR(scene.cameras.begin()->second.fx, pinhole.fx, 1e-6);
  }
  const nlohmann::json j = nlohmann::json::parse(testing::ReadTextFile(out + "/prepare.json"));
  EXPECT_EQ(j["kept"].get<int>(), s.kept);
  EXPECT_TRUE(j["seconds"].contains("reconstruction"));

  // The RGB remapped into the undistorted event camera matches the true
  // intensity there (geometry check of calibration + ground homography), and
  // the event frames carry the same structure.
  const CsvTable frames = CsvTable::Read(out + "/rgb/frames.csv");
  // Frame 0 has almost no event history (the stream starts with the flight).
  for (size_t r = 1; r < frames.NumRows(); r += 2) {
    const double t = frames.GetDouble(r, 1);
    const cv::Mat truth = RenderTruthIntensity(seq, t, &pinhole);
    const cv::Mat rgb = ToGray8(ReadImage(out + "/rgb/" + frames.GetString(r, 0)));
    const cv::Mat ev = ToGray8(ReadImage(out + "/events/" + frames.GetString(r, 0)));
    const cv::Mat mask = rgb > 0;
    const double c_rgb = Correlation(rgb, truth, mask);
    const double c_ev = Correlation(ev, truth, mask);
    RecordProperty("corr_rgb_" + std::to_string(r), std::to_string(c_rgb));
    std::printf("t=%.3f corr rgb %.3f events %.3f\n", t, c_rgb, c_ev);
    EXPECT_GT(c_rgb, 0.8) << t;
    EXPECT_GT(c_ev, 0.2) << t;
  }
}

TEST_F(PrepareTiny, FiltersDropLowAndTurningFrames) {
  const std::string out = dir_->Join("prep_filters");
  PrepareOptions o;
  o.fusion_methods = {"mean"};
  o.skip_downsampling = true;
  o.altitude.min_agl_m = 1000;  // everything is "too low"
  EXPECT_THROW(Prepare(o, dir_->Join("seq"), out), Error);
  o.altitude.min_agl_m = 20;
  o.rotation.max_rate_rad_s = 1e-6;  // vibration alone exceeds it
  try {
    Prepare(o, dir_->Join("seq"), out);
    FAIL() << "nothing survives: an error";
  } catch (const Error& e) {
    // The message says which filter dropped how many, the rates seen and
    // the flag that changes it.
    const std::string m = e.what();
    EXPECT_NE(m.find("rotation"), std::string::npos) << m;
    EXPECT_NE(m.find("--max-rate"), std::string::npos) << m;
    EXPECT_NE(m.find("rad/s"), std::string::npos) << m;
  }
}

TEST_F(PrepareTiny, FramesInAnEventGapAreDropped) {
  // A copy of the sequence whose events stop between 1.0 s and 2.0 s.
  const std::string seq = dir_->Join("seq");
  const std::string gap = dir_->Join("seq_gap");
  fs::create_directories(gap);
  for (const auto& e : fs::directory_iterator(seq)) {
    if (e.path().filename() != "events.h5")
      fs::create_symlink(e.path(), gap + "/" + e.path().filename().string());
  }
  auto reader = OpenEventReader(seq + "/events.h5");
  const EventStreamInfo info = reader->Info();
  std::vector<Event> all, kept;
  reader->ReadWindow(info.t_first_us, info.t_last_us + 1, &all);
  for (const Event& e : all)
    if (e.t_us < 1000000 || e.t_us >= 2000000) kept.push_back(e);
  WriteEventsH5(gap + "/events.h5", kept, info.geometry);
  PrepareOptions o;
  o.fusion_methods = {"mean"};
  o.skip_downsampling = true;
  const PrepareSummary s = Prepare(o, gap, dir_->Join("prep_gap"));
  // RGB at 10 Hz: frames at 1.05 ... 1.95 s (window ends 2.5 ms after) fall in the gap.
  EXPECT_GE(s.dropped.at("no_events"), 9);
  const CsvTable frames = CsvTable::Read(dir_->Join("prep_gap") + "/events/frames.csv");
  EXPECT_EQ(static_cast<int>(frames.NumRows()), s.kept);
  for (size_t r = 0; r < frames.NumRows(); ++r) {
    const double t = frames.GetDouble(r, 1);
    EXPECT_FALSE(t > 1.0 && t < 1.9975) << t;
  }
}

TEST_F(PrepareTiny, InvalidEventsWarnOrStrictErrorAndAFailedRunLeavesNoFolders) {
  // A copy of the sequence where every 50th event has polarity 5.
  const std::string seq = dir_->Join("seq");
  const std::string bad = dir_->Join("seq_bad_p");
  fs::create_directories(bad);
  for (const auto& e : fs::directory_iterator(seq))
    if (e.path().filename() != "events.h5")
      fs::create_symlink(e.path(), bad + "/" + e.path().filename().string());
  {
    auto reader = OpenEventReader(seq + "/events.h5");
    const EventStreamInfo info = reader->Info();
    std::vector<Event> all;
    reader->ReadWindow(info.t_first_us, info.t_last_us + 1, &all);
    EventsH5WriterOptions wo;
    wo.compression = EventsH5WriterOptions::Compression::kNone;
    WriteEventsH5(bad + "/events.h5", all, info.geometry, wo);
    hid_t f = H5Fopen((bad + "/events.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    hid_t d = H5Dopen2(f, "/prophesee/left/p", H5P_DEFAULT);
    std::vector<int8_t> p(all.size());
    H5Dread(d, H5T_NATIVE_INT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data());
    for (size_t i = 0; i < p.size(); i += 50) p[i] = 5;
    H5Dwrite(d, H5T_NATIVE_INT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data());
    H5Dclose(d);
    H5Fclose(f);
  }
  PrepareOptions o;
  o.fusion_methods = {"mean"};
  o.max_frames = 3;
  const PrepareSummary s = Prepare(o, bad, dir_->Join("prep_bad_p"));
  EXPECT_GT(s.events_bad_polarity, 0);
  const nlohmann::json j =
      nlohmann::json::parse(testing::ReadTextFile(dir_->Join("prep_bad_p") + "/prepare.json"));
  EXPECT_EQ(j["events_bad_polarity"].get<int64_t>(), s.events_bad_polarity);
  // --strict refuses it, and the folders the failed run created are gone.
  o.strict = true;
  const std::string out = dir_->Join("prep_strict");
  try {
    Prepare(o, bad, out);
    ADD_FAILURE() << "invalid events accepted under strict";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("polarity other than 0/1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("seq_bad_p"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(out));
  // An existing output folder stays, without the subfolders the run made.
  fs::create_directories(out);
  EXPECT_THROW(Prepare(o, bad, out), Error);
  EXPECT_TRUE(fs::exists(out));
  EXPECT_TRUE(fs::is_empty(out));
}

TEST_F(PrepareTiny, CommandLine) {
  const std::string cli = testing::CliPath();
  if (cli.empty() || !fs::exists(cli)) GTEST_SKIP() << "evortho CLI not built (EVORTHO_CLI)";
  const std::string out = dir_->Join("prep_cli");
  std::string log;
  const int rc =
      testing::RunCommand(cli + " -q prepare " + dir_->Join("seq") + " -o " + out +
                              " --method count --fusion mean,quality --spacing 1 --max-frames 3",
                          &log);
  ASSERT_EQ(rc, 0) << log;
  EXPECT_EQ(CsvTable::Read(out + "/fused_quality/frames.csv").NumRows(), 3u);
  EXPECT_FALSE(fs::exists(out + "/fused_brovey"));
  const nlohmann::json j = nlohmann::json::parse(testing::ReadTextFile(out + "/prepare.json"));
  EXPECT_EQ(j["reconstruction"]["method"].get<std::string>(), "count");
  // Bad input: one line naming the problem, exit code 1.
  const int bad =
      testing::RunCommand(cli + " prepare " + dir_->Join("missing") + " -o " + out, &log);
  EXPECT_EQ(bad, 1) << log;
  EXPECT_NE(log.find("no such file or folder"), std::string::npos) << log;
  EXPECT_NE(testing::RunCommand(
                cli + " prepare " + dir_->Join("seq") + " -o " + out + " --fusion magic", &log),
            0);
  // PREP = the sequence folder would replace its rgb/ frames: refused before any work.
  EXPECT_EQ(
      testing::RunCommand(cli + " prepare " + dir_->Join("seq") + " -o " + dir_->Join("seq"), &log),
      1);
  EXPECT_NE(log.find("names an input folder"), std::string::npos) << log;
  EXPECT_EQ(testing::RunCommand(
                cli + " prepare " + dir_->Join("seq") + " -o " + dir_->Join("seq/prep"), &log),
            1);
  EXPECT_NE(log.find("--force"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(dir_->Join("seq/prep")));
  EXPECT_EQ(testing::RunCommand(
                cli + " prepare " + dir_->Join("seq") + " -o " + out + " --window nan", &log),
            105);
  EXPECT_NE(log.find("must be a finite number in (0, 1000] ms"), std::string::npos) << log;
}

TEST(Prepare, MissingInputsAreErrors) {
  testing::TempDir dir;
  EXPECT_THROW(Prepare(PrepareOptions(), dir.Join("nope"), dir.Join("out")), Error);
  fs::create_directories(dir.Join("seq"));
  EXPECT_THROW(Prepare(PrepareOptions(), dir.Join("seq"), dir.Join("out")), Error);
  PrepareOptions bad;
  bad.fusion_methods = {"magic"};
  std::string err;
  EXPECT_FALSE(bad.Check(&err));
}

}  // namespace
}  // namespace evortho
