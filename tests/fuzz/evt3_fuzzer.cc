// libFuzzer target: Prophesee EVT3 files (io/event_raw.h); seeds in corpus/evt3/.
#include "tests/fuzz/raw_events_fuzz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  evortho::fuzz::FuzzRawEventFile(data, size);
  return 0;
}
