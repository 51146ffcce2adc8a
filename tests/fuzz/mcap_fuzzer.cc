// libFuzzer target: MCAP files (io/mcap.h), read as the bag reader reads
// them: scan, describe, random access to a chunk, and each message decoded
// by its schema's ROS 2 type. Seeds in corpus/mcap/.
#include <string>

#include "io/mcap.h"
#include "io/ros2_messages.h"
#include "tests/fuzz/fuzz_util.h"

using namespace evortho;

namespace {

void DecodeByType(const McapMessageView& m, const std::map<uint16_t, McapSchema>& schemas) {
  if (m.size > 0 && m.data == nullptr) fuzz::Fail("message without data");
  if (!m.channel) return;
  const auto s = schemas.find(m.channel->schema_id);
  if (s == schemas.end()) return;
  fuzz::Expect([&] {
    switch (RosTypeFromName(s->second.name)) {
      case RosType::kHeader: (void)DecodeHeader(m.data, m.size); break;
      case RosType::kImu: (void)DecodeImu(m.data, m.size); break;
      case RosType::kNavSatFix: (void)DecodeNavSatFix(m.data, m.size); break;
      case RosType::kRange: (void)DecodeRange(m.data, m.size); break;
      case RosType::kCompressedImage: (void)DecodeCompressedImage(m.data, m.size); break;
      case RosType::kImage: (void)DecodeImage(m.data, m.size); break;
      case RosType::kEventPacket: (void)DecodeEventPacket(m.data, m.size); break;
      case RosType::kUnknown: break;
    }
  });
}

void ReadMcap(const std::string& path, const McapReaderOptions& options) {
  fuzz::Expect([&] {
    McapReader reader(path, options);
    uint64_t first_offset = 0;
    bool have_offset = false;
    int budget = 10000;  // messages: bounds the time per input
    const McapScanSummary scan = reader.ForEachMessage([&](const McapMessageView& m) {
      if (!have_offset) first_offset = m.chunk_offset, have_offset = true;
      DecodeByType(m, reader.schemas());
      return --budget > 0;
    });
    if (scan.messages_delivered > 10000) fuzz::Fail("callback asked to stop but scan went on");
    if (have_offset) reader.ReadMessagesAt(first_offset, [](const McapMessageView&) { return true; });
    for (const McapChunkInfo& c : reader.chunk_indexes()) {
      fuzz::Expect([&] { reader.ReadMessagesAt(c.offset, [](const McapMessageView&) { return true; }); });
      break;
    }
    McapFilter filter;
    filter.topics = {"/event_camera/events"};
    reader.ForEachMessage([](const McapMessageView&) { return true; }, filter);
    (void)reader.Describe();
  });
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Init();
  const std::string path = fuzz::WriteTemp("bag.mcap", data, size);
  McapReaderOptions options;
  options.max_record_bytes = uint64_t{64} << 20;  // the guard, set low
  ReadMcap(path, options);
  options.use_summary = false;
  options.check_crc = false;
  options.skip_unwanted_chunks = false;
  ReadMcap(path, options);
  return 0;
}
