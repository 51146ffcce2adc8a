// libFuzzer target: CDR-serialized ROS 2 messages (io/ros2_messages.h) and
// sensor_msgs/Image to cv::Mat (io/ros2_image.h). The first byte picks the
// message type, the rest is the serialized message (encapsulation header
// included); seeds in corpus/ros2_messages/.
#include <vector>

#include "io/event_raw.h"
#include "io/ros2_image.h"
#include "io/ros2_messages.h"
#include "tests/fuzz/fuzz_util.h"

using namespace evortho;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Init();
  if (size < 1) return 0;
  const uint8_t* msg = data + 1;
  const size_t n = size - 1;
  auto inside = [&](const RosBytesView& v) {
    if (v.size > 0 && (v.data < msg || v.data + v.size > msg + n)) fuzz::Fail("view outside the buffer");
  };
  fuzz::Expect([&] {
    switch (data[0] % 7) {
      case 0:
        (void)DecodeHeader(msg, n);
        break;
      case 1:
        (void)DecodeImu(msg, n);
        break;
      case 2: {
        const RosNavSatFix f = DecodeNavSatFix(msg, n);
        (void)f.h_acc_m();
        (void)f.v_acc_m();
        break;
      }
      case 3:
        (void)DecodeRange(msg, n);
        break;
      case 4:
        inside(DecodeCompressedImage(msg, n).data);
        break;
      case 5: {
        const RosImage image = DecodeImage(msg, n);
        inside(image.data);
        std::string bayer;
        const cv::Mat mat = RosImageToMat(image, &bayer);
        if (!mat.empty() && (mat.cols != static_cast<int>(image.width) || mat.rows != static_cast<int>(image.height)))
          fuzz::Fail("image size differs from the message");
        break;
      }
      case 6: {
        const RosEventPacket p = DecodeEventPacket(msg, n);
        inside(p.events);
        // What the bag reader does with an evt3 packet.
        if (p.encoding == "evt3" && p.events.size >= 2) {
          std::vector<uint16_t> words(p.events.size / 2);
          std::memcpy(words.data(), p.events.data, words.size() * 2);
          std::vector<Event> out(words.size() * Evt3Decoder::kMaxEventsPerWord);
          Evt3Decoder decoder;
          std::vector<Trigger> triggers;
          (void)decoder.Decode(words.data(), words.size(), out.data(), &triggers);
        }
        break;
      }
    }
  });
  return 0;
}
