// libFuzzer target: the CSV reader (io/csv.h) on raw text; seeds in corpus/csv/.
#include "io/csv.h"
#include "tests/fuzz/fuzz_util.h"

using namespace evortho;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Init();
  const std::string text(reinterpret_cast<const char*>(data), size);
  fuzz::Expect([&] {
    const CsvTable t = CsvTable::Parse(text, "fuzz.csv");
    for (size_t r = 0; r < t.NumRows() && r < 64; ++r) {
      for (int c = 0; c < static_cast<int>(t.header().size()); ++c) {
        (void)t.GetString(r, c);
        (void)t.Where(r, c);
        fuzz::Expect([&] { (void)t.GetDouble(r, c); });
        fuzz::Expect([&] { (void)t.GetDoubleOr(r, c, 0.0); });
      }
    }
    if (!t.header().empty()) (void)t.Column(t.header().front());
    fuzz::Expect([&] { (void)t.Column("t"); });
  });
  return 0;
}
