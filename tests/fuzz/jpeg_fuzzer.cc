// libFuzzer target: the libjpeg-based JPEG decoder (io/jpeg_reader.h);
// seeds in corpus/jpeg/.
#include "io/jpeg_reader.h"
#include "tests/fuzz/fuzz_util.h"

using namespace evortho;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Init();
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  if (!LooksLikeJpeg(bytes)) return 0;
  fuzz::Expect([&] {
    const JpegDecodeResult r = DecodeJpeg(bytes);
    if (!r.image.empty() && r.image.depth() != CV_8U) fuzz::Fail("not an 8-bit image");
  });
  return 0;
}
