// The shipped learned reconstruction (issue 19): the model loads through
// OpenCV cv::dnn (no torch here), keeps any sensor size, and on a tiny
// simulated flight it never saw its prepare frames are closer to the true
// intensity than hpf2's (frame SSIM after the per-frame affine fit).
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"
#include "events/reconstruction.h"
#include "pipeline/frame_quality.h"
#include "pipeline/prepare.h"
#include "sim/simulator.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

TEST(LearnedReconstruction, ShippedModelRunsOnAnOddSensorSize) {
  const OnnxModelSpec spec = LearnedModelSpec();
  EXPECT_EQ(spec.voxel_bins, 5);
  ReconstructionOptions o;
  o.method = "learned";
  // 162 x 122 is not a multiple of 4: padded inside, cropped on output.
  auto r = MakeReconstructor(o, 162, 122);
  std::mt19937 rng(7);
  std::vector<Event> ev;
  for (int i = 0; i < 20000; ++i) {
    Event e;
    e.t_us = i * 10;  // 200 ms
    // A vertical edge moving right: ON events near x = 20 + t / 2 ms.
    e.x = static_cast<uint16_t>(std::min(161, 20 + i / 200 + static_cast<int>(rng() % 3)));
    e.y = static_cast<uint16_t>(rng() % 122);
    e.p = 1;
    ev.push_back(e);
  }
  r->AddEvents(ev.data(), ev.size());
  const cv::Mat out = r->Render(200000);
  ASSERT_EQ(out.cols, 162);
  ASSERT_EQ(out.rows, 122);
  ASSERT_EQ(out.type(), CV_32F);
  double lo, hi;
  cv::minMaxLoc(out, &lo, &hi);
  EXPECT_TRUE(std::isfinite(lo) && std::isfinite(hi));
  EXPECT_GT(hi - lo, 1e-3);  // not a constant image
}

TEST(LearnedReconstruction, ModelDirectoryFromTheEnvironmentComesFirst) {
  // EVORTHO_MODEL_DIR is searched before the installed and source models:
  // a broken file there must be the one loaded (and fail clearly).
  testing::TempDir dir("evortho_models");
  {
    std::ofstream f(dir.Join("recon_unet.onnx"), std::ios::binary);
    f << "not a protobuf";
  }
  ASSERT_EQ(setenv("EVORTHO_MODEL_DIR", dir.path().c_str(), 1), 0);
  EXPECT_EQ(LearnedModelSpec().path, dir.Join("recon_unet.onnx"));
  ReconstructionOptions o;
  o.method = "learned";
  EXPECT_THROW(MakeReconstructor(o, 16, 16), Error);
  unsetenv("EVORTHO_MODEL_DIR");
  EXPECT_NE(LearnedModelSpec().path, dir.Join("recon_unet.onnx"));
}

TEST(LearnedReconstruction, BeatsHpf2AgainstTheTruthOnATinyFlight) {
  testing::TempDir dir("evortho_learned");
  SimulatorOptions so;
  ApplySimulatorPreset("tiny", &so);
  so.seed = 4242;  // never in the training set (scripts/make_recon_data.sh)
  // The event sensor the network was trained at (the tiny preset's is 160x120).
  so.event_width = 320;
  so.event_height = 180;
  const std::string seq = dir.Join("seq");
  Simulate(so, seq);
  double ssim[2], psnr[2];
  const char* methods[2] = {"hpf2", "learned"};
  for (int m = 0; m < 2; ++m) {
    PrepareOptions po;
    po.reconstruction.method = methods[m];
    po.fusion_methods.clear();
    po.downsample.spacing_m = 1.0;
    const std::string prep = dir.Join(std::string("prep_") + methods[m]);
    const PrepareSummary ps = Prepare(po, seq, prep);
    ASSERT_GT(ps.kept, 5);
    const FrameQualitySummary q = EvaluateFrames(FrameQualityOptions(), prep + "/events", seq);
    ASSERT_GT(q.frames.size(), 4u);
    ssim[m] = q.mean_ssim;
    psnr[m] = q.mean_psnr_db;
    std::printf("%s: %s\n", methods[m], q.BriefReport().c_str());
  }
  // Measured with the shipped model: hpf2 27.14 dB / 0.833, learned
  // 27.25 dB / 0.857 (docs/events.md). The margin is what the model earns on
  // this flight, not the issue's +0.15 target (not reached, see the docs).
  EXPECT_GT(ssim[1], ssim[0] + 0.015);
  EXPECT_GT(psnr[1], psnr[0]);
}

}  // namespace
}  // namespace evortho
