#include "nav/farod/onnx_graph_io.hpp"

#include <algorithm>
#include <iterator>
#include <string>

namespace nearfar {
namespace {

constexpr std::uint64_t kMaxFieldNumber = (1u << 29) - 1;
constexpr std::size_t kMaxParamInMessages = 32;

enum Wire : std::uint8_t { kVarint = 0, kFixed64 = 1, kLen = 2, kFixed32 = 5 };

const char* wire_name(unsigned wire) {
  static const char* const names[8] = {"varint",    "fixed64", "length-delimited", "start-group",
                                       "end-group", "fixed32", "invalid (6)",      "invalid (7)"};
  return names[wire & 7u];
}

struct Field {
  std::uint32_t number = 0;
  std::uint8_t wire = 0;
  std::size_t offset = 0;          // of the key
  std::uint64_t value = 0;         // kVarint
  std::size_t begin = 0, end = 0;  // kLen: the payload
};

// One message being read: its byte range in the model and its type's name, for messages.
struct Cursor {
  std::size_t pos, end;
  const char* type;
  int depth;
};

class Parser {
 public:
  explicit Parser(std::span<const std::uint8_t> bytes) : data_(bytes) {}

  OnnxParseResult run() {
    model();
    return std::move(r_);
  }

 private:
  bool fail(OnnxErrorKind kind, std::size_t offset, std::uint32_t field, const std::string& what) {
    if (r_.error.kind == OnnxErrorKind::kNone) {
      r_.error.kind = kind;
      r_.error.offset = offset;
      r_.error.field = field;
      r_.error.message = "ONNX model: " + what;
    }
    return false;
  }
  bool ok() const { return r_.ok(); }

  std::string at(const Cursor& c, std::size_t offset) const {
    return " at byte " + std::to_string(offset) + " in " + c.type;
  }

  bool varint(Cursor& c, std::uint64_t& v, std::size_t start, std::uint32_t field) {
    v = 0;
    for (int i = 0; i < 10; ++i) {
      if (c.pos >= c.end) {
        const std::string what = field ? "varint field " + std::to_string(field) : "field key";
        return fail(OnnxErrorKind::kTruncatedVarint, start, field,
                    "truncated " + what + at(c, start) + " (its message ends at byte " +
                        std::to_string(c.end) + ")");
      }
      const std::uint8_t b = data_[c.pos++];
      v |= static_cast<std::uint64_t>(b & 0x7fu) << (7 * i);
      if (!(b & 0x80u)) return true;
    }
    return fail(OnnxErrorKind::kVarintTooLong, start, field,
                "varint longer than 10 bytes" + at(c, start));
  }

  // The next field of c, false at its end or on an error (then !ok()).
  bool next(Cursor& c, Field& f) {
    if (!ok() || c.pos >= c.end) return false;
    f = Field{};
    f.offset = c.pos;
    std::uint64_t key = 0;
    if (!varint(c, key, f.offset, 0)) return false;
    const std::uint64_t number = key >> 3;
    if (number == 0 || number > kMaxFieldNumber)
      return fail(OnnxErrorKind::kBadFieldNumber, f.offset, 0,
                  "field number " + std::to_string(number) + at(c, f.offset));
    f.number = static_cast<std::uint32_t>(number);
    f.wire = static_cast<std::uint8_t>(key & 7u);
    const auto where = [&] {
      return " field " + std::to_string(f.number) + " of " + c.type + " at byte " +
             std::to_string(f.offset);
    };
    const std::size_t left = c.end - c.pos;
    switch (f.wire) {
      case kVarint:
        return varint(c, f.value, f.offset, f.number);
      case kFixed64:
      case kFixed32: {
        const std::size_t n = f.wire == kFixed64 ? 8 : 4;
        if (left < n)
          return fail(OnnxErrorKind::kTruncatedField, f.offset, f.number,
                      std::string("truncated ") + wire_name(f.wire) + where() + " (" +
                          std::to_string(left) + " bytes left)");
        c.pos += n;
        return true;
      }
      case kLen: {
        std::uint64_t len = 0;
        if (!varint(c, len, f.offset, f.number)) return false;
        const std::size_t rest = c.end - c.pos;
        if (len > rest)
          return fail(OnnxErrorKind::kTruncatedField, f.offset, f.number,
                      "truncated length-delimited" + where() + " (length " + std::to_string(len) +
                          ", " + std::to_string(rest) + " bytes left)");
        f.begin = c.pos;
        f.end = c.pos + static_cast<std::size_t>(len);
        c.pos = f.end;
        return true;
      }
      default:
        return fail(OnnxErrorKind::kBadWireType, f.offset, f.number,
                    std::string("wire type ") + wire_name(f.wire) + " of" + where() +
                        (f.wire == 3 || f.wire == 4 ? " (ONNX uses no groups)" : ""));
    }
  }

  // The payload of a length-delimited field as a message of type `type`, one level deeper.
  bool enter(const Cursor& parent, const Field& f, const char* type, Cursor& sub) {
    sub = Cursor{f.begin, f.end, type, parent.depth + 1};
    if (sub.depth > kOnnxMaxDepth)
      return fail(OnnxErrorKind::kTooDeep, f.offset, f.number,
                  "messages nested deeper than " + std::to_string(kOnnxMaxDepth) + " (field " +
                      std::to_string(f.number) + " of " + parent.type + " at byte " +
                      std::to_string(f.offset) + ")");
    return true;
  }

  std::string text(const Field& f) const {
    return std::string(reinterpret_cast<const char*>(data_.data()) + f.begin, f.end - f.begin);
  }

  bool too_many(const Field& f, const Cursor& c, std::size_t cap, const char* what) {
    return fail(OnnxErrorKind::kTooMany, f.offset, f.number,
                "more than " + std::to_string(cap) + " " + what + at(c, f.offset));
  }

  void model() {
    Cursor c{0, data_.size(), "ModelProto", 0};
    Field f;
    bool graph_seen = false;
    while (next(c, f)) {
      if (f.number == 1 && f.wire == kVarint) {
        r_.graph.ir_version = static_cast<std::int64_t>(f.value);
      } else if (f.number == 2 && f.wire == kLen) {
        r_.graph.producer = text(f);
      } else if (f.number == 7 && f.wire == kLen) {
        graph_seen = true;
        if (!graph(c, f)) return;
      } else if (f.number == 8 && f.wire == kLen) {
        if (!opset(c, f)) return;
      }
    }
    if (ok() && !graph_seen)
      fail(OnnxErrorKind::kNoGraph, data_.size(), 7,
           "no graph (ModelProto field 7) in " + std::to_string(data_.size()) + " bytes");
  }

  bool opset(const Cursor& parent, const Field& of) {
    Cursor c;
    if (!enter(parent, of, "OperatorSetIdProto", c)) return false;
    Field f;
    std::string domain;
    std::int64_t version = 0;
    while (next(c, f)) {
      if (f.number == 1 && f.wire == kLen) domain = text(f);
      if (f.number == 2 && f.wire == kVarint) version = static_cast<std::int64_t>(f.value);
    }
    if (ok() && (domain.empty() || domain == "ai.onnx")) r_.graph.opset = version;
    return ok();
  }

  bool graph(const Cursor& parent, const Field& gf) {
    Cursor c;
    if (!enter(parent, gf, "GraphProto", c)) return false;
    Field f;
    while (next(c, f)) {
      if (f.wire != kLen) continue;
      if (f.number == 5 || f.number == 15) {
        if (r_.graph.initializers.size() >= kOnnxMaxInitializers)
          return too_many(f, c, kOnnxMaxInitializers, "initializers");
        std::string name;
        if (!(f.number == 5 ? tensor_name(c, f, name) : sparse_tensor_name(c, f, name)))
          return false;
        r_.graph.initializers.push_back(std::move(name));
      } else if (f.number == 11 || f.number == 12) {
        auto& list = f.number == 11 ? r_.graph.inputs : r_.graph.outputs;
        if (list.size() >= kOnnxMaxValues)
          return too_many(f, c, kOnnxMaxValues, f.number == 11 ? "inputs" : "outputs");
        list.emplace_back();
        if (!value_info(c, f, list.back())) return false;
      }
    }
    return ok();
  }

  bool tensor_name(const Cursor& parent, const Field& tf, std::string& name) {
    Cursor c;
    if (!enter(parent, tf, "TensorProto", c)) return false;
    Field f;
    while (next(c, f))
      if (f.number == 8 && f.wire == kLen) name = text(f);
    return ok();
  }

  bool sparse_tensor_name(const Cursor& parent, const Field& sf, std::string& name) {
    Cursor c;
    if (!enter(parent, sf, "SparseTensorProto", c)) return false;
    Field f;
    while (next(c, f))
      if (f.number == 1 && f.wire == kLen && !tensor_name(c, f, name)) return false;
    return ok();
  }

  bool value_info(const Cursor& parent, const Field& vf, OnnxValueInfo& v) {
    Cursor c;
    if (!enter(parent, vf, "ValueInfoProto", c)) return false;
    Field f;
    while (next(c, f)) {
      if (f.number == 1 && f.wire == kLen) v.name = text(f);
      if (f.number == 2 && f.wire == kLen && !type(c, f, v, 0)) return false;
    }
    return ok();
  }

  // The oneof member `k` of the TypeProto at nesting `level` (0: the value's own type). The same
  // member again merges into what is there; another one replaces it and everything inside.
  static void select(OnnxValueInfo& v, std::size_t level, OnnxTypeKind k) {
    const bool wrapper =
        k == OnnxTypeKind::kSequence || k == OnnxTypeKind::kMap || k == OnnxTypeKind::kOptional;
    const OnnxTypeKind current = level < v.wrappers.size()    ? v.wrappers[level]
                                 : level == v.wrappers.size() ? v.kind
                                                              : OnnxTypeKind::kNone;
    if (current == k) return;
    v.wrappers.resize(std::min(level, v.wrappers.size()));
    if (wrapper) v.wrappers.push_back(k);
    v.kind = wrapper ? OnnxTypeKind::kNone : k;
    v.elem_type = 0;
    v.has_shape = false;
    v.dims.clear();
  }

  bool type(const Cursor& parent, const Field& tf, OnnxValueInfo& v, std::size_t level) {
    Cursor c;
    if (!enter(parent, tf, "TypeProto", c)) return false;
    Field f;
    while (next(c, f)) {
      if (f.wire != kLen) continue;
      if (f.number == 1 || f.number == 8) {
        select(v, level, f.number == 1 ? OnnxTypeKind::kTensor : OnnxTypeKind::kSparseTensor);
        if (!tensor_type(c, f, v)) return false;
      } else if (f.number == 4 || f.number == 5 || f.number == 9) {
        const OnnxTypeKind k = f.number == 4   ? OnnxTypeKind::kSequence
                               : f.number == 5 ? OnnxTypeKind::kMap
                                               : OnnxTypeKind::kOptional;
        select(v, level, k);
        Cursor w;
        if (!enter(c, f, k == OnnxTypeKind::kMap ? "TypeProto.Map" : "TypeProto.Sequence", w))
          return false;
        const std::uint32_t inner = k == OnnxTypeKind::kMap ? 2 : 1;  // value_type / elem_type
        Field g;
        while (next(w, g))
          if (g.number == inner && g.wire == kLen && !type(w, g, v, level + 1)) return false;
        if (!ok()) return false;
      }
    }
    return ok();
  }

  bool tensor_type(const Cursor& parent, const Field& tf, OnnxValueInfo& v) {
    Cursor c;
    if (!enter(parent, tf, "TypeProto.Tensor", c)) return false;
    Field f;
    while (next(c, f)) {
      if (f.number == 1 && f.wire == kVarint) v.elem_type = static_cast<std::int32_t>(f.value);
      if (f.number == 2 && f.wire == kLen) {
        v.has_shape = true;
        if (!shape(c, f, v)) return false;
      }
    }
    return ok();
  }

  bool shape(const Cursor& parent, const Field& sf, OnnxValueInfo& v) {
    Cursor c;
    if (!enter(parent, sf, "TensorShapeProto", c)) return false;
    Field f;
    while (next(c, f)) {
      if (f.number != 1 || f.wire != kLen) continue;
      if (v.dims.size() >= kOnnxMaxDims) return too_many(f, c, kOnnxMaxDims, "dims");
      v.dims.emplace_back();
      Cursor d;
      if (!enter(c, f, "TensorShapeProto.Dimension", d)) return false;
      OnnxDim& dim = v.dims.back();
      Field g;
      while (next(d, g)) {
        if (g.number == 1 && g.wire == kVarint) {
          dim.kind = OnnxDim::Kind::kValue;
          dim.value = static_cast<std::int64_t>(g.value);
          dim.param.clear();
        } else if (g.number == 2 && g.wire == kLen) {
          dim.kind = OnnxDim::Kind::kParam;
          dim.param = text(g);
        }
      }
      if (!ok()) return false;
    }
    return ok();
  }

  std::span<const std::uint8_t> data_;
  OnnxParseResult r_;
};

}  // namespace

OnnxParseResult read_onnx_graph_io(std::span<const std::uint8_t> model) {
  return Parser(model).run();
}

bool OnnxGraphIO::is_initializer(std::string_view name) const {
  return std::find(initializers.begin(), initializers.end(), name) != initializers.end();
}

std::vector<const OnnxValueInfo*> OnnxGraphIO::real_inputs() const {
  // Sorted once: a fuzzed graph may hold thousands of inputs and initializers.
  std::vector<std::string_view> sorted(initializers.begin(), initializers.end());
  std::sort(sorted.begin(), sorted.end());
  std::vector<const OnnxValueInfo*> out;
  for (const OnnxValueInfo& v : inputs)
    if (!std::binary_search(sorted.begin(), sorted.end(), std::string_view(v.name)))
      out.push_back(&v);
  return out;
}

std::string onnx_elem_type_name(std::int32_t t) {
  static const char* const names[] = {"undefined",  "float",   "uint8",  "int8",   "uint16",
                                      "int16",      "int32",   "int64",  "string", "bool",
                                      "float16",    "double",  "uint32", "uint64", "complex64",
                                      "complex128", "bfloat16"};
  constexpr std::int32_t n = static_cast<std::int32_t>(sizeof(names) / sizeof(names[0]));
  if (t >= 0 && t < n) return names[t];
  return "type " + std::to_string(t);
}

std::string to_string(const OnnxDim& d) {
  switch (d.kind) {
    case OnnxDim::Kind::kValue:
      return std::to_string(d.value);
    case OnnxDim::Kind::kParam:
      return d.param.size() <= kMaxParamInMessages ? d.param
                                                   : d.param.substr(0, kMaxParamInMessages) + "...";
    case OnnxDim::Kind::kUnknown:
      break;
  }
  return "?";
}

std::string describe_type(const OnnxValueInfo& v) {
  std::string s;
  if (v.kind == OnnxTypeKind::kTensor || v.kind == OnnxTypeKind::kSparseTensor) {
    if (v.kind == OnnxTypeKind::kSparseTensor) s = "sparse ";
    s += onnx_elem_type_name(v.elem_type);
    if (!v.has_shape) {
      s += " (no shape)";
    } else {
      s += '[';
      for (std::size_t i = 0; i < v.dims.size(); ++i) s += (i ? "," : "") + to_string(v.dims[i]);
      s += ']';
    }
  } else {
    s = "no type";
  }
  for (auto it = v.wrappers.rbegin(); it != v.wrappers.rend(); ++it) {
    const char* w = *it == OnnxTypeKind::kSequence ? "sequence"
                    : *it == OnnxTypeKind::kMap    ? "map"
                                                   : "optional";
    s = std::string(w) + "<" + s + ">";
  }
  return s;
}

std::string_view to_string(OnnxErrorKind kind) {
  static constexpr std::string_view names[] = {"none",
                                               "truncated varint",
                                               "varint too long",
                                               "truncated field",
                                               "bad field number",
                                               "bad wire type",
                                               "nested too deep",
                                               "too many entries",
                                               "no graph"};
  const auto i = static_cast<std::size_t>(kind);
  return i < std::size(names) ? names[i] : "unknown";
}

}  // namespace nearfar
