// libFuzzer target: Prophesee DAT files (io/event_raw.h); seeds in corpus/dat/.
#include "tests/fuzz/raw_events_fuzz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  evortho::fuzz::FuzzRawEventFile(data, size);
  return 0;
}
