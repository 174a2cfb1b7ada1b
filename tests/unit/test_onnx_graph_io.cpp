// The ONNX graph I/O reader (nav/farod/onnx_graph_io.hpp): the declared shapes of the models in
// tests/data/farod (made by make_test_models.py there), and hand-built wire bytes for what torch
// never writes: truncations, garbage, deep nesting, caps.
#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <iterator>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "nav/farod/onnx_graph_io.hpp"

using namespace nearfar;

namespace {

const std::string kData = std::string(NEARFAR_SOURCE_DIR) + "/tests/data/farod/";

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) ADD_FAILURE() << "cannot read " << path;
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

OnnxParseResult parse(const std::string& bytes) {
  return read_onnx_graph_io(
      std::span(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()));
}

// A few protobuf wire-format writers, to build messages torch would not write.
std::string varint(std::uint64_t v) {
  std::string s;
  do {
    s += static_cast<char>((v & 0x7f) | (v >= 0x80 ? 0x80 : 0));
    v >>= 7;
  } while (v);
  return s;
}
std::string key(std::uint32_t field, int wire) {
  return varint(std::uint64_t{field} << 3 | wire);
}
std::string len_field(std::uint32_t field, const std::string& payload) {
  return key(field, 2) + varint(payload.size()) + payload;
}
std::string int_field(std::uint32_t field, std::uint64_t v) {
  return key(field, 0) + varint(v);
}

std::string dim_value(std::int64_t v) {
  return len_field(1, int_field(1, static_cast<std::uint64_t>(v)));
}
std::string dim_param(const std::string& p) {
  return len_field(1, len_field(2, p));
}
std::string no_dim() {
  return len_field(1, "");
}
// A TypeProto holding a tensor_type.
std::string tensor_type(std::int32_t elem, const std::string& dims) {
  return len_field(1, int_field(1, static_cast<std::uint64_t>(elem)) + len_field(2, dims));
}
std::string value_info(const std::string& name, const std::string& type) {
  return len_field(1, name) + len_field(2, type);
}
std::string model(const std::string& graph) {
  return int_field(1, 8) + len_field(7, graph);
}

// The byte range of the top-level field `number` of a well-formed message (for the good model).
std::pair<std::size_t, std::size_t> top_level_field(const std::string& b, std::uint32_t number) {
  std::size_t p = 0;
  auto read = [&] {
    std::uint64_t v = 0;
    for (int s = 0; p < b.size(); s += 7) {
      const auto c = static_cast<std::uint8_t>(b[p++]);
      v |= std::uint64_t{c & 0x7fu} << s;
      if (!(c & 0x80)) break;
    }
    return v;
  };
  while (p < b.size()) {
    const std::size_t start = p;
    const std::uint64_t k = read();
    const int wire = static_cast<int>(k & 7);
    std::size_t end = p;
    if (wire == 0) read(), end = p;
    if (wire == 1) end = p + 8;
    if (wire == 5) end = p + 4;
    if (wire == 2) end = static_cast<std::size_t>(read()) + p;
    if ((k >> 3) == number) return {start, end};
    p = end;
  }
  return {0, 0};
}

void expect_dims(const OnnxValueInfo& v, const std::vector<std::string>& dims) {
  ASSERT_EQ(v.dims.size(), dims.size()) << describe_type(v);
  for (std::size_t i = 0; i < dims.size(); ++i) EXPECT_EQ(to_string(v.dims[i]), dims[i]) << i;
}

TEST(OnnxGraphIo, GoodModelDeclaresItsShapes) {
  const OnnxParseResult r = parse(read_file(kData + "good.onnx"));
  ASSERT_TRUE(r.ok()) << r.error.message;
  const OnnxGraphIO& g = r.graph;
  EXPECT_EQ(g.opset, 11);  // make_test_models.py's OPSET
  EXPECT_GT(g.ir_version, 0);
  EXPECT_EQ(g.producer, "pytorch");
  ASSERT_EQ(g.inputs.size(), 1u);
  ASSERT_EQ(g.outputs.size(), 1u);
  const OnnxValueInfo& in = g.inputs[0];
  EXPECT_EQ(in.name, "bgr");
  EXPECT_EQ(in.kind, OnnxTypeKind::kTensor);
  EXPECT_EQ(in.elem_type, kOnnxFloat);
  EXPECT_TRUE(in.has_shape);
  expect_dims(in, {"N", "3", "11", "20"});
  EXPECT_EQ(in.dims[0].kind, OnnxDim::Kind::kParam);
  EXPECT_EQ(in.dims[1].kind, OnnxDim::Kind::kValue);
  EXPECT_EQ(in.dims[1].value, 3);
  EXPECT_EQ(describe_type(in), "float[N,3,11,20]");
  EXPECT_EQ(g.outputs[0].name, "features");
  expect_dims(g.outputs[0], {"N", "240"});
  // Weights and biases of 3 layers, the two Affines' scale and shift.
  EXPECT_GE(g.initializers.size(), 10u);
  EXPECT_FALSE(g.is_initializer("bgr"));
  ASSERT_EQ(g.real_inputs().size(), 1u);
  EXPECT_EQ(g.real_inputs()[0], &in);
}

TEST(OnnxGraphIo, InitializersListedAsInputsAreNotRealInputs) {
  const OnnxParseResult plain = parse(read_file(kData + "good.onnx"));
  const OnnxParseResult old = parse(read_file(kData + "good_initializers_as_inputs.onnx"));
  ASSERT_TRUE(plain.ok() && old.ok()) << old.error.message;
  EXPECT_EQ(old.graph.inputs.size(), 1 + old.graph.initializers.size());
  EXPECT_EQ(old.graph.initializers, plain.graph.initializers);
  for (const OnnxValueInfo& v : old.graph.inputs)
    EXPECT_EQ(old.graph.is_initializer(v.name), v.name != "bgr") << v.name;
  const auto real = old.graph.real_inputs();
  ASSERT_EQ(real.size(), 1u);
  EXPECT_EQ(real[0]->name, "bgr");
  expect_dims(*real[0], {"N", "3", "11", "20"});
}

TEST(OnnxGraphIo, SparseInitializersAreNotRealInputs) {
  const std::string sparse = len_field(15, len_field(1, len_field(8, "w")));
  const std::string g = sparse + len_field(11, value_info("w", tensor_type(1, dim_value(4)))) +
                        len_field(11, value_info("x", tensor_type(1, dim_value(4))));
  const OnnxParseResult r = parse(model(g));
  ASSERT_TRUE(r.ok()) << r.error.message;
  ASSERT_EQ(r.graph.initializers, std::vector<std::string>{"w"});
  ASSERT_EQ(r.graph.real_inputs().size(), 1u);
  EXPECT_EQ(r.graph.real_inputs()[0]->name, "x");
}

TEST(OnnxGraphIo, TwoOutputModelListsBoth) {
  const OnnxParseResult r = parse(read_file(kData + "two_outputs.onnx"));
  ASSERT_TRUE(r.ok()) << r.error.message;
  ASSERT_EQ(r.graph.outputs.size(), 2u);
  EXPECT_EQ(r.graph.outputs[0].name, "features");
  EXPECT_EQ(r.graph.outputs[1].name, "flat");
  expect_dims(r.graph.outputs[0], {"N", "240"});
  EXPECT_EQ(r.graph.outputs[1].dims.size(), 2u);
}

TEST(OnnxGraphIo, WrongModelsDeclareWhatIsWrong) {
  const auto io = [](const char* file) {
    OnnxParseResult r = parse(read_file(kData + file));
    EXPECT_TRUE(r.ok()) << file << ": " << r.error.message;
    return r.graph;
  };
  expect_dims(io("wrong_input_22x40.onnx").inputs[0], {"N", "3", "22", "40"});
  expect_dims(io("wrong_channels_1.onnx").inputs[0], {"N", "1", "11", "20"});
  expect_dims(io("wrong_output_128.onnx").outputs[0], {"N", "128"});
  expect_dims(io("fully_conv_240x1x1.onnx").outputs[0], {"N", "240", "1", "1"});
  expect_dims(io("baked_batch_reshape_1.onnx").inputs[0], {"1", "3", "11", "20"});
  const OnnxGraphIO d = io("wrong_dtype_double.onnx");
  EXPECT_EQ(onnx_elem_type_name(d.inputs[0].elem_type), "double");
  EXPECT_EQ(describe_type(d.inputs[0]), "double[N,3,11,20]");
}

TEST(OnnxGraphIo, DimensionsValueParamOrUnknown) {
  const std::string dims = dim_param("batch") + no_dim() + dim_value(5) + dim_value(-1);
  const OnnxParseResult r = parse(model(len_field(11, value_info("x", tensor_type(1, dims)))));
  ASSERT_TRUE(r.ok()) << r.error.message;
  const OnnxValueInfo& v = r.graph.inputs[0];
  ASSERT_EQ(v.dims.size(), 4u);
  EXPECT_EQ(v.dims[0].kind, OnnxDim::Kind::kParam);
  EXPECT_EQ(v.dims[0].param, "batch");
  EXPECT_EQ(v.dims[1].kind, OnnxDim::Kind::kUnknown);
  EXPECT_EQ(v.dims[2].value, 5);
  EXPECT_EQ(v.dims[3].value, -1);  // a 10-byte varint
  EXPECT_EQ(describe_type(v), "float[batch,?,5,-1]");
  // A tensor type without a shape has no rank; an input without a type has no kind.
  const OnnxParseResult n = parse(
      model(len_field(11, value_info("y", len_field(1, ""))) + len_field(12, len_field(1, "z"))));
  ASSERT_TRUE(n.ok()) << n.error.message;
  EXPECT_EQ(describe_type(n.graph.inputs[0]), "undefined (no shape)");
  EXPECT_EQ(describe_type(n.graph.outputs[0]), "no type");
}

TEST(OnnxGraphIo, TruncatedAtEvery97thByteIsAnError) {
  const std::string good = read_file(kData + "good.onnx");
  const auto [graph_begin, graph_end] = top_level_field(good, 7);
  ASSERT_GT(graph_end, graph_begin);
  ASSERT_LE(graph_end, good.size());
  int errors = 0;
  for (std::size_t cut = 0; cut < good.size(); cut += 97) {
    const OnnxParseResult r = parse(good.substr(0, cut));
    if (!r.ok()) {
      ++errors;
      EXPECT_EQ(r.error.message.rfind("ONNX model: ", 0), 0u) << r.error.message;
      EXPECT_NE(r.error.message.find("byte"), std::string::npos) << r.error.message;
      EXPECT_LE(r.error.offset, cut) << r.error.message;
    }
    // The graph is cut: whatever came before it, this must fail.
    if (cut > graph_begin && cut < graph_end) {
      ASSERT_FALSE(r.ok()) << "cut at " << cut;
      EXPECT_TRUE(r.error.kind == OnnxErrorKind::kTruncatedField ||
                  r.error.kind == OnnxErrorKind::kTruncatedVarint)
          << r.error.message;
    }
    if (cut <= graph_begin) {
      ASSERT_FALSE(r.ok()) << "cut at " << cut;
      EXPECT_TRUE(r.error.kind == OnnxErrorKind::kNoGraph ||
                  r.error.kind == OnnxErrorKind::kTruncatedField ||
                  r.error.kind == OnnxErrorKind::kTruncatedVarint)
          << r.error.message;
    }
  }
  EXPECT_GT(errors, 200);  // good.onnx is ~24 KB
}

TEST(OnnxGraphIo, TruncationMessageNamesFieldAndOffset) {
  const std::string b = model(len_field(11, value_info("x", tensor_type(1, dim_value(3)))));
  const std::size_t graph_key = varint(8).size() + 1;  // after ir_version's key and value
  // Cut inside the graph: ModelProto field 7 claims more bytes than there are.
  const OnnxParseResult r = parse(b.substr(0, b.size() - 2));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error.kind, OnnxErrorKind::kTruncatedField);
  EXPECT_EQ(r.error.field, 7u);
  EXPECT_EQ(r.error.offset, graph_key);
  EXPECT_NE(r.error.message.find("truncated length-delimited field 7 of ModelProto at byte " +
                                 std::to_string(graph_key)),
            std::string::npos)
      << r.error.message;
  // An inner length that runs past its enclosing message (not the file) names that message.
  const std::string inner = len_field(11, key(1, 2) + varint(50) + "x");
  const OnnxParseResult q = parse(model(inner) + std::string(60, '\0'));
  ASSERT_FALSE(q.ok());
  EXPECT_EQ(q.error.kind, OnnxErrorKind::kTruncatedField);
  EXPECT_NE(q.error.message.find("of ValueInfoProto"), std::string::npos) << q.error.message;
}

TEST(OnnxGraphIo, GarbageIsRefusedWithoutCrashing) {
  EXPECT_EQ(parse("").error.kind, OnnxErrorKind::kNoGraph);
  EXPECT_EQ(parse(std::string(11, '\xff')).error.kind, OnnxErrorKind::kVarintTooLong);
  EXPECT_EQ(parse(std::string(3, '\xff')).error.kind, OnnxErrorKind::kTruncatedVarint);
  EXPECT_EQ(parse(std::string("\x02\x00", 2)).error.kind, OnnxErrorKind::kBadFieldNumber);
  const OnnxParseResult group = parse(key(5, 3));
  EXPECT_EQ(group.error.kind, OnnxErrorKind::kBadWireType);
  EXPECT_NE(group.error.message.find("group"), std::string::npos) << group.error.message;
  EXPECT_EQ(parse(key(5, 7)).error.kind, OnnxErrorKind::kBadWireType);
  EXPECT_EQ(parse(key(5, 1) + "1234567").error.kind, OnnxErrorKind::kTruncatedField);
  EXPECT_FALSE(parse("this is not an ONNX model\n").ok());
  // The graph as a varint is an unknown field to protobuf, so there is no graph.
  EXPECT_EQ(parse(int_field(7, 3)).error.kind, OnnxErrorKind::kNoGraph);

  std::mt19937 rng(20240601);
  int refused = 0;
  for (int trial = 0; trial < 500; ++trial) {
    std::string b(1 + rng() % 2048, '\0');
    for (char& c : b) c = static_cast<char>(rng());
    const OnnxParseResult r = parse(b);
    if (!r.ok()) {
      ++refused;
      EXPECT_FALSE(r.error.message.empty());
      EXPECT_LE(r.error.offset, b.size());
    }
  }
  EXPECT_GT(refused, 450);
}

TEST(OnnxGraphIo, NestingDepthIsBounded) {
  // Input types sequence<sequence<...<float>...>>, k deep: each level is 2 messages.
  const auto nested = [](int k) {
    std::string t = len_field(1, int_field(1, 1));
    for (int i = 0; i < k; ++i) t = len_field(4, len_field(1, t));
    return model(len_field(11, value_info("s", t)));
  };
  const OnnxParseResult two = parse(nested(2));
  ASSERT_TRUE(two.ok()) << two.error.message;
  EXPECT_EQ(two.graph.inputs[0].kind, OnnxTypeKind::kTensor);
  EXPECT_EQ(describe_type(two.graph.inputs[0]), "sequence<sequence<float (no shape)>>");
  bool refused = false;
  for (int k = 0; k <= 200; ++k) {
    const std::string b = nested(k);
    const OnnxParseResult r = parse(b);
    if (!refused && !r.ok()) {
      refused = true;
      EXPECT_GE(2 * k, kOnnxMaxDepth - 8) << "refused already at " << k;
    }
    if (refused) {
      ASSERT_EQ(r.error.kind, OnnxErrorKind::kTooDeep) << k << ": " << r.error.message;
      EXPECT_LT(r.error.offset, b.size());
    } else {
      EXPECT_EQ(r.graph.inputs[0].wrappers.size(), static_cast<std::size_t>(k));
    }
  }
  EXPECT_TRUE(refused);
}

TEST(OnnxGraphIo, ListsAreCapped) {
  std::string dims;
  for (std::size_t i = 0; i <= kOnnxMaxDims; ++i) dims += dim_value(1);
  const OnnxParseResult r = parse(model(len_field(11, value_info("x", tensor_type(1, dims)))));
  EXPECT_EQ(r.error.kind, OnnxErrorKind::kTooMany);
  EXPECT_NE(r.error.message.find("dims"), std::string::npos) << r.error.message;
  std::string outs;
  for (std::size_t i = 0; i <= kOnnxMaxValues; ++i) outs += len_field(12, "");
  EXPECT_EQ(parse(model(outs)).error.kind, OnnxErrorKind::kTooMany);
}

TEST(OnnxGraphIo, RepeatedMessagesMergeAndOneofLastWins) {
  // Two graph fields merge (their inputs are appended), as libprotobuf, which OpenCV uses, does.
  const std::string a = len_field(11, value_info("a", tensor_type(1, dim_value(1))));
  const std::string b = len_field(11, value_info("b", tensor_type(1, dim_value(2))));
  const OnnxParseResult r = parse(model(a) + len_field(7, b));
  ASSERT_TRUE(r.ok()) << r.error.message;
  ASSERT_EQ(r.graph.inputs.size(), 2u);
  EXPECT_EQ(r.graph.inputs[1].name, "b");
  // tensor_type, then sequence_type: the sequence replaces the tensor.
  const std::string t =
      tensor_type(1, dim_value(3)) + len_field(4, len_field(1, tensor_type(7, "")));
  const OnnxParseResult o = parse(model(len_field(11, value_info("x", t))));
  ASSERT_TRUE(o.ok()) << o.error.message;
  EXPECT_EQ(describe_type(o.graph.inputs[0]), "sequence<int64[]>");
}

}  // namespace
