#pragma once
// The declared inputs and outputs of an ONNX model, read straight from its protobuf wire format.
// OpenCV 4.6's cv::dnn::Net cannot tell what input shape a model declares (getLayerShapes
// accepts a wrong input size), so FeatureNet reads the graph itself before handing the bytes to
// OpenCV. A pure codec: no libprotobuf, no I/O; it walks only the path to the graph's inputs,
// outputs and initializer names and skips everything else (weights, nodes) without copying.
//
// Fields read (numbers as in onnx/onnx.proto, checked against onnx 1.13's copy):
//   ModelProto     ir_version 1, producer_name 2, graph 7, opset_import 8
//   OperatorSetIdProto domain 1, version 2
//   GraphProto     initializer 5, input 11, output 12, sparse_initializer 15
//   TensorProto    name 8;   SparseTensorProto values 1 (a TensorProto)
//   ValueInfoProto name 1, type 2
//   TypeProto      tensor_type 1, sequence_type 4, map_type 5, sparse_tensor_type 8,
//                  optional_type 9 (a oneof)
//   TypeProto.Tensor / .SparseTensor  elem_type 1, shape 2
//   TypeProto.Sequence / .Optional elem_type 1;  TypeProto.Map value_type 2 (TypeProto)
//   TensorShapeProto dim 1;  Dimension dim_value 1, dim_param 2 (a oneof)
//
// Robust to arbitrary bytes (fuzzed by tests/fuzz/fuzz_onnx.cpp): every length is checked
// against its enclosing message, varints are at most 10 bytes, messages nest at most
// kOnnxMaxDepth deep (only nested TypeProtos can nest without bound), and the lists have caps,
// so memory stays proportional to the input. Like libprotobuf (which OpenCV parses the same bytes
// with), a known field with an unexpected wire type is skipped as an unknown one, a repeated
// embedded message merges (scalars: last wins; repeated fields: appended), and in a oneof the
// last member wins. Unlike it, groups (wire types 3 and 4, which ONNX never uses) are refused.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace nearfar {

inline constexpr std::int32_t kOnnxFloat = 1;  // TensorProto.DataType FLOAT
inline constexpr int kOnnxMaxDepth = 32;       // the walk itself needs 7 (ModelProto to Dimension)
inline constexpr std::size_t kOnnxMaxValues = 4096;  // inputs, and outputs, per graph
inline constexpr std::size_t kOnnxMaxDims = 64;      // per tensor shape
inline constexpr std::size_t kOnnxMaxInitializers = 1u << 18;

struct OnnxDim {
  enum class Kind : std::uint8_t { kUnknown, kValue, kParam };  // neither set: unknown
  Kind kind = Kind::kUnknown;
  std::int64_t value = 0;  // kValue
  std::string param;       // kParam: a symbolic name, e.g. "N"
};

enum class OnnxTypeKind : std::uint8_t {
  kNone,
  kTensor,
  kSparseTensor,
  kSequence,
  kMap,
  kOptional
};

struct OnnxValueInfo {
  std::string name;
  // The innermost type. Sequences, maps and optionals around it are listed outermost first in
  // `wrappers` (a map's key type is not kept); kind is then the element's kind.
  OnnxTypeKind kind = OnnxTypeKind::kNone;
  std::vector<OnnxTypeKind> wrappers;
  std::int32_t elem_type = 0;  // tensors: TensorProto.DataType, 0 = undefined
  bool has_shape = false;      // no shape: rank unknown
  std::vector<OnnxDim> dims;
};

struct OnnxGraphIO {
  std::int64_t ir_version = 0;
  std::int64_t opset = 0;  // of the default domain ("" or "ai.onnx"); 0 if not imported
  std::string producer;    // producer_name
  // As declared: older exporters also list every initializer as an input.
  std::vector<OnnxValueInfo> inputs, outputs;
  std::vector<std::string> initializers;  // names, dense and sparse, in file order

  bool is_initializer(std::string_view name) const;
  // The inputs the caller must feed: those that are not initializers.
  std::vector<const OnnxValueInfo*> real_inputs() const;
};

enum class OnnxErrorKind : std::uint8_t {
  kNone,
  kTruncatedVarint,  // the input ends inside a varint
  kVarintTooLong,    // more than 10 bytes
  kTruncatedField,   // a length or fixed-size field runs past its enclosing message
  kBadFieldNumber,   // field number 0 or above 2^29 - 1
  kBadWireType,      // 3, 4 (groups), 6 or 7
  kTooDeep,          // more than kOnnxMaxDepth nested messages
  kTooMany,          // a list over its cap (kOnnxMaxValues, kOnnxMaxDims, kOnnxMaxInitializers)
  kNoGraph,          // a well-formed message without ModelProto.graph
};

struct OnnxError {
  OnnxErrorKind kind = OnnxErrorKind::kNone;
  std::size_t offset = 0;   // byte offset in the model of the offending field's key (or byte)
  std::uint32_t field = 0;  // its field number, 0 if not known
  // e.g. "ONNX model: truncated length-delimited field 7 of ModelProto at byte 1234 (length
  // 5000, 310 bytes left)"
  std::string message;
};

struct OnnxParseResult {
  OnnxGraphIO graph;  // meaningful when ok()
  OnnxError error;
  bool ok() const { return error.kind == OnnxErrorKind::kNone; }
};

// Reads the graph's declared inputs, outputs and initializer names. Never throws on bad bytes
// (only std::bad_alloc); a failure comes back in the result's error.
OnnxParseResult read_onnx_graph_io(std::span<const std::uint8_t> model);

// "float", "double", "uint8", ... or "type 42"; 0 is "undefined".
std::string onnx_elem_type_name(std::int32_t elem_type);
// "N", "240", "?" (unknown).
std::string to_string(const OnnxDim& d);
// For messages: "float[N,3,11,20]", "float (no shape)", "sequence<float[3]>", "no type".
std::string describe_type(const OnnxValueInfo& v);
std::string_view to_string(OnnxErrorKind kind);

}  // namespace nearfar
