// The onnx:MODEL reconstruction path with a tiny recurrent model written by
// the test itself as binary ONNX protobuf (no pretrained weights exist here):
//   image     = Conv(events, ones[1,B,1,1]) + Conv(state, 0.5)
//   state_out = Conv(image, 1)
// so that image_k = sum_b voxel_k[b] + 0.5 * image_{k-1}, checked against an
// independent evaluation with VoxelGrid().
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "events/reconstruction.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

// Minimal protobuf writer (wire types 0 = varint, 2 = length-delimited).
class Pb {
 public:
  Pb& Varint(int field, uint64_t v) {
    Key(field, 0);
    Raw(v);
    return *this;
  }
  Pb& Bytes(int field, const std::string& s) {
    Key(field, 2);
    Raw(s.size());
    out_ += s;
    return *this;
  }
  Pb& Msg(int field, const Pb& m) { return Bytes(field, m.out_); }
  const std::string& str() const { return out_; }

 private:
  void Key(int field, int wire) { Raw((static_cast<uint64_t>(field) << 3) | wire); }
  void Raw(uint64_t v) {
    while (v >= 0x80) {
      out_.push_back(static_cast<char>((v & 0x7F) | 0x80));
      v >>= 7;
    }
    out_.push_back(static_cast<char>(v));
  }
  std::string out_;
};

Pb ValueInfo(const std::string& name, const std::vector<int64_t>& dims) {
  Pb shape;
  for (int64_t d : dims) shape.Msg(1, Pb().Varint(1, d));  // dim { dim_value }
  Pb tensor_type;
  tensor_type.Varint(1, 1).Msg(2, shape);                       // elem_type FLOAT, shape
  return Pb().Bytes(1, name).Msg(2, Pb().Msg(1, tensor_type));  // name, type.tensor_type
}

Pb Tensor(const std::string& name, const std::vector<int64_t>& dims,
          const std::vector<float>& values) {
  Pb t;
  for (int64_t d : dims) t.Varint(1, d);
  t.Varint(2, 1);  // FLOAT
  t.Bytes(8, name);
  t.Bytes(9,
          std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float)));
  return t;
}

Pb Node(const std::string& op, const std::vector<std::string>& in, const std::string& out) {
  Pb n;
  for (const auto& i : in) n.Bytes(1, i);
  n.Bytes(2, out).Bytes(3, out + "_node").Bytes(4, op);
  if (op == "Conv") {
    Pb ks;
    ks.Bytes(1, "kernel_shape");
    ks.Varint(8, 1).Varint(8, 1);
    ks.Varint(20, 7);  // INTS
    n.Msg(5, ks);
  }
  return n;
}

std::string TinyRecurrentModel(int bins, int h, int w) {
  Pb graph;
  graph.Msg(1, Node("Conv", {"events", "w_events"}, "ev_sum"));
  graph.Msg(1, Node("Conv", {"state", "w_state"}, "decayed"));
  graph.Msg(1, Node("Add", {"ev_sum", "decayed"}, "image"));
  graph.Msg(1, Node("Conv", {"image", "w_copy"}, "state_out"));
  graph.Bytes(2, "tiny_recurrent");
  graph.Msg(5, Tensor("w_events", {1, bins, 1, 1}, std::vector<float>(bins, 1.f)));
  graph.Msg(5, Tensor("w_state", {1, 1, 1, 1}, {0.5f}));
  graph.Msg(5, Tensor("w_copy", {1, 1, 1, 1}, {1.f}));
  graph.Msg(11, ValueInfo("events", {1, bins, h, w}));
  graph.Msg(11, ValueInfo("state", {1, 1, h, w}));
  graph.Msg(12, ValueInfo("image", {1, 1, h, w}));
  graph.Msg(12, ValueInfo("state_out", {1, 1, h, w}));
  Pb model;
  model.Varint(1, 7);                             // ir_version
  model.Bytes(2, "evortho-test");                 // producer_name
  model.Msg(8, Pb().Bytes(1, "").Varint(2, 11));  // opset 11
  model.Msg(7, graph);
  return model.str();
}

Event Ev(int64_t t, int x, int y, int p) {
  Event e;
  e.t_us = t;
  e.x = x;
  e.y = y;
  e.p = p;
  return e;
}

TEST(OnnxReconstruction, TinyRecurrentModelMatchesIndependentEvaluation) {
  const int w = 6, h = 4, bins = 3;
  testing::TempDir dir;
  const std::string path = dir.Join("tiny.onnx");
  {
    std::ofstream f(path, std::ios::binary);
    f << TinyRecurrentModel(bins, h, w);
  }
  ReconstructionOptions o;
  o.method = "onnx:" + path;
  o.window_s = 0.001;
  o.voxel_bins = bins;
  o.onnx_state_channels = 1;
  auto r = MakeReconstructor(o, w, h);
  std::vector<Event> ev = {Ev(0, 1, 1, 1),    Ev(300, 2, 1, 0),  Ev(700, 1, 1, 1),
                           Ev(1100, 4, 3, 1), Ev(1500, 1, 1, 0), Ev(1900, 5, 0, 1)};
  r->AddEvents(ev.data(), ev.size());
  const cv::Mat out = r->Render(2000);
  // Independent: two steps over [0,1000) and [1000,2000).
  std::vector<float> image(w * h, 0.f);
  for (int k = 0; k < 2; ++k) {
    std::vector<Event> part;
    for (const Event& e : ev)
      if (e.t_us >= 1000 * k && e.t_us < 1000 * (k + 1)) part.push_back(e);
    const cv::Mat v = VoxelGrid(part.data(), part.size(), 1000 * k, 1000 * (k + 1), bins, w, h);
    const float* pv = v.ptr<float>();
    for (int i = 0; i < w * h; ++i) {
      float s = 0;
      for (int b = 0; b < bins; ++b) s += pv[b * w * h + i];
      image[i] = s + 0.5f * image[i];
    }
  }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      EXPECT_NEAR(out.at<float>(y, x), image[y * w + x], 1e-4) << x << "," << y;
  EXPECT_NE(out.at<float>(1, 1), 0.f);
}

TEST(OnnxReconstruction, CorruptModelIsAnError) {
  testing::TempDir dir;
  const std::string path = dir.Join("bad.onnx");
  {
    std::ofstream f(path, std::ios::binary);
    f << "not a protobuf";
  }
  ReconstructionOptions o;
  o.method = "onnx:" + path;
  EXPECT_THROW(MakeReconstructor(o, 8, 8), Error);
}

}  // namespace
}  // namespace evortho
