// libFuzzer target: Kalibr camchain YAML (io/kalibr.h), parsed and written
// back (the round trip must parse again); seeds in corpus/kalibr/.
#include "io/kalibr.h"
#include "tests/fuzz/fuzz_util.h"

using namespace evortho;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Init();
  const std::string text(reinterpret_cast<const char*>(data), size);
  fuzz::Expect([&] {
    const auto cams = ParseKalibrCamchain(text, "camchain.yaml");
    if (cams.empty()) return;
    const std::string again = FormatKalibrCamchain(cams);
    const auto back = ParseKalibrCamchain(again, "roundtrip.yaml");
    if (back.size() != cams.size()) fuzz::Fail("round trip changed the camera count");
  });
  return 0;
}
