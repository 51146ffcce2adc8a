// Body of the RAW/DAT targets (evt3, evt2, dat): the input is a whole file
// (header + payload), written to a temp file and read as the CLI reads it;
// the payload is also fed to the block decoders split at an input-chosen
// point, which must give the same events as one call (state carries).
#pragma once

#include <cstring>
#include <vector>

#include "io/event_raw.h"
#include "tests/fuzz/event_reader_checks.h"

namespace evortho::fuzz {

template <class Decoder, class Word>
void CheckSplitDecoding(const uint8_t* data, size_t size, size_t words_per_unit,
                        size_t max_per_unit) {
  const size_t units = size / (sizeof(Word) * words_per_unit);
  if (units == 0) return;
  std::vector<Word> words(units * words_per_unit);
  std::memcpy(words.data(), data, words.size() * sizeof(Word));
  const size_t split = data[0] % (units + 1);
  auto decode = [&](Decoder* d, const Word* w, size_t n, Event* out, std::vector<Trigger>* tr) {
    if constexpr (std::is_same_v<Decoder, DatDecoder>) {
      (void)tr;
      return d->Decode(w, n, out);
    } else {
      return d->Decode(w, n, out, tr);
    }
  };
  std::vector<Event> whole(units * max_per_unit), parts(units * max_per_unit);
  std::vector<Trigger> tw, tp;
  Decoder a, b;
  const size_t n_whole = decode(&a, words.data(), units, whole.data(), &tw);
  size_t n_parts = decode(&b, words.data(), split, parts.data(), &tp);
  n_parts += decode(&b, words.data() + split * words_per_unit, units - split, parts.data() + n_parts, &tp);
  if (n_whole != n_parts || tw.size() != tp.size()) Fail("split decoding differs in count");
  for (size_t i = 0; i < n_whole; ++i)
    if (whole[i].t_us != parts[i].t_us || whole[i].x != parts[i].x || whole[i].y != parts[i].y ||
        whole[i].p != parts[i].p)
      Fail("split decoding differs");
}

inline void FuzzRawEventFile(const uint8_t* data, size_t size) {
  Init();
  const std::string path = WriteTemp("events.raw", data, size);
  Expect([&] {
    const RawHeader header = ReadRawHeader(path);
    if (header.data_offset > size) Fail("data offset beyond the file");
    const uint8_t* payload = data + header.data_offset;
    const size_t n = size - header.data_offset;
    switch (header.format) {
      case RawFormat::kEvt3:
        CheckSplitDecoding<Evt3Decoder, uint16_t>(payload, n, 1, Evt3Decoder::kMaxEventsPerWord);
        break;
      case RawFormat::kEvt2:
        CheckSplitDecoding<Evt2Decoder, uint32_t>(payload, n, 1, 1);
        break;
      case RawFormat::kDat:
        CheckSplitDecoding<DatDecoder, uint32_t>(payload, n, 2, 1);
        break;
    }
    auto reader = OpenRawEventFile(path);
    ExerciseEventReader(reader.get());
  });
  // Through the by-content dispatcher too (what `evortho prepare` calls).
  Expect([&] {
    auto reader = OpenEventReader(path);
    (void)reader->Info();
  });
}

}  // namespace evortho::fuzz
