// libFuzzer target: HDF5 event files in the M3ED layout (io/events_h5.h) and
// whole M3ED recordings (io/m3ed.h). The input is written to a temp file and
// opened with HDF5, as the CLI opens it. Crashes inside libhdf5 itself on a
// corrupt superblock or B-tree are libhdf5's (see docs/reliability.md);
// evortho's own code is what this target is for: the layout checks, the
// direct-chunk gzip/LZF decoding, ms_map_idx windows. Seeds in corpus/events_h5/.
#include "io/events_h5.h"
#include "io/m3ed.h"
#include "tests/fuzz/event_reader_checks.h"

using namespace evortho;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Init();
  const std::string path = fuzz::WriteTemp("events.h5", data, size);
  if (!IsHdf5File(path)) return 0;
  fuzz::Expect([&] {
    auto reader = OpenEventsH5(path);
    fuzz::ExerciseEventReader(reader.get());
  });
  if (!HasM3edFrames(path)) return 0;
  fuzz::Expect([&] {
    M3edRecording rec(path);
    (void)rec.Describe();
    if (rec.num_frames() != rec.frame_times_us().size()) fuzz::Fail("frame count differs from the times");
    if (rec.num_frames() > 0) {
      const cv::Mat f = rec.ReadFrame(0);
      if (f.cols != rec.frame_width() || f.rows != rec.frame_height()) fuzz::Fail("frame size");
      fuzz::Expect([&] { (void)rec.ReadFrame(rec.num_frames() - 1); });
    }
    fuzz::Expect([&] { (void)rec.ReadImu(); });
    fuzz::Expect([&] { (void)rec.ReadGnss(); });
    fuzz::Expect([&] { (void)rec.ReadRange(); });
    if (rec.has_calibration()) fuzz::Expect([&] { (void)rec.CameraChain(); });
    fuzz::Expect([&] {
      auto events = rec.OpenEvents();
      (void)events->Info();
    });
  });
  return 0;
}
