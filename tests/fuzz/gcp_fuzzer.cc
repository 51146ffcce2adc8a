// libFuzzer target: OpenDroneMap gcp_list.txt (io/gcp.h); seeds in corpus/gcp/.
#include <cmath>

#include "io/gcp.h"
#include "tests/fuzz/fuzz_util.h"

using namespace evortho;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Init();
  const std::string path = fuzz::WriteTemp("gcp_list.txt", data, size);
  fuzz::Expect([&] {
    const GcpFile g = ReadGcpFile(path);
    for (const auto& o : g.observations)
      if (!std::isfinite(o.geodetic.lat_deg) || !std::isfinite(o.geodetic.lon_deg) ||
          !std::isfinite(o.pixel_from_corner.x()) || !std::isfinite(o.pixel_from_corner.y()))
        fuzz::Fail("non-finite GCP observation");
    (void)g.PointNames();
  });
  return 0;
}
