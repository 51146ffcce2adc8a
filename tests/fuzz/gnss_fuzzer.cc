// libFuzzer target: GNSS files (io/gnss.h): track CSV, per-image CSV and
// OpenDroneMap geo.txt, told apart by content; seeds in corpus/gnss/.
#include <cmath>

#include "io/gnss.h"
#include "tests/fuzz/fuzz_util.h"

using namespace evortho;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Init();
  const std::string path = fuzz::WriteTemp("gnss.txt", data, size);
  fuzz::Expect([&] {
    const GnssFile g = ReadGnssFile(path);
    for (size_t i = 1; i < g.track.size(); ++i)
      if (!(g.track[i].t_s > g.track[i - 1].t_s)) fuzz::Fail("track times not increasing");
    for (const auto& s : g.track) {
      if (!std::isfinite(s.geodetic.lat_deg) || std::abs(s.geodetic.lat_deg) > 90) fuzz::Fail("bad latitude");
      if (!std::isfinite(s.geodetic.lon_deg)) fuzz::Fail("bad longitude");
    }
    if (!g.track.empty()) {
      const double t0 = g.track.front().t_s, t1 = g.track.back().t_s;
      (void)InterpolateTrack(g.track, t0);
      (void)InterpolateTrack(g.track, 0.5 * (t0 + t1));
      (void)InterpolateTrack(g.track, t1 + 1);
    }
    for (const auto& [name, img] : g.images)
      if (!std::isfinite(img.geodetic.lat_deg) || !std::isfinite(img.geodetic.lon_deg))
        fuzz::Fail("non-finite image position for " + name);
  });
  return 0;
}
