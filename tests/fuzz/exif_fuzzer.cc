// libFuzzer target: EXIF / DJI XMP metadata (io/exif.h) of an image file
// read through GDAL, plus the EXIF value parsers; seeds in corpus/exif/.
#include "io/exif.h"
#include "tests/fuzz/fuzz_util.h"

using namespace evortho;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Init();
  const std::string text(reinterpret_cast<const char*>(data), std::min<size_t>(size, 256));
  (void)ParseExifDms(text);
  (void)ParseExifNumber(text);
  const std::string path = fuzz::WriteTemp("image.jpg", data, size);
  fuzz::Expect([&] {
    const ExifInfo info = ReadExif(path);
    (void)FocalLengthPixels(info);
  });
  return 0;
}
