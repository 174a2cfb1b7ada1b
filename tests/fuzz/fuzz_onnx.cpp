// fuzz_onnx: the ONNX graph I/O reader (nav/farod/onnx_graph_io.hpp read_onnx_graph_io) on
// arbitrary bytes, as FeatureNet runs it on a model file before OpenCV sees it. It must never
// throw (std::bad_alloc aside, which libFuzzer's -rss_limit_mb reports), and any sanitizer
// report is a finding. Beyond crashes:
// - a refusal has a kind, a message "ONNX model: ... byte N ..." and an offset inside the input;
// - an accepted graph keeps the caps (inputs, outputs, dims, initializers, nesting), and the
//   descriptions FeatureNet builds its messages from can be made;
// - the reader is a pure function: the same bytes give the same answer;
// - the real inputs are the declared inputs that are not initializers.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "nav/farod/onnx_graph_io.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace {

using namespace nearfar;

void check_value(const OnnxValueInfo& v) {
  FUZZ_CHECK(v.dims.size() <= kOnnxMaxDims);
  FUZZ_CHECK(v.wrappers.size() <= static_cast<std::size_t>(kOnnxMaxDepth));
  FUZZ_CHECK(v.has_shape || v.dims.empty());
  const std::string d = describe_type(v);
  FUZZ_CHECK(!d.empty());
  for (const OnnxDim& dim : v.dims) FUZZ_CHECK(!to_string(dim).empty());
  FUZZ_CHECK(!onnx_elem_type_name(v.elem_type).empty());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> bytes(data, size);
  const OnnxParseResult r = read_onnx_graph_io(bytes);
  const OnnxParseResult again = read_onnx_graph_io(bytes);
  FUZZ_CHECK(r.ok() == again.ok());
  FUZZ_CHECK(r.error.kind == again.error.kind && r.error.offset == again.error.offset &&
             r.error.message == again.error.message);
  if (!r.ok()) {
    FUZZ_CHECK(r.error.message.rfind("ONNX model: ", 0) == 0);
    FUZZ_CHECK(r.error.message.find("byte") != std::string::npos ||
               r.error.kind == OnnxErrorKind::kNoGraph);
    FUZZ_CHECK(r.error.offset <= size);
    FUZZ_CHECK(!to_string(r.error.kind).empty());
    return 0;
  }
  const OnnxGraphIO& g = r.graph;
  FUZZ_CHECK(g.inputs.size() <= kOnnxMaxValues && g.outputs.size() <= kOnnxMaxValues);
  FUZZ_CHECK(g.initializers.size() <= kOnnxMaxInitializers);
  FUZZ_CHECK(again.graph.inputs.size() == g.inputs.size() &&
             again.graph.outputs.size() == g.outputs.size());
  for (const OnnxValueInfo& v : g.inputs) check_value(v);
  for (const OnnxValueInfo& v : g.outputs) check_value(v);
  std::size_t real = 0;
  for (const OnnxValueInfo& v : g.inputs) real += g.is_initializer(v.name) ? 0 : 1;
  const auto inputs = g.real_inputs();
  FUZZ_CHECK(inputs.size() == real);
  for (const OnnxValueInfo* v : inputs) FUZZ_CHECK(!g.is_initializer(v->name));
  return 0;
}
