// fuzz_yaml: the YAML reader (nav/core/yaml.hpp) on arbitrary text. yaml::Error is the expected
// way to refuse text; any other exception escaping is a finding. Beyond crashes:
// - every Error names the file and a line inside the text (yaml_checks.hpp);
// - every node of an accepted document keeps the accessors' promises: lines inside the text,
//   paths built from the keys and indices, typed getters that either answer or throw Error, and
//   answers that agree with each other (as_int and as_double, find and entries);
// - the document written back out as one line of flow YAML, every scalar double-quoted, parses
//   to the same tree (kinds, tags, scalar text, keys, paths): block and flow syntax, plain and
//   quoted scalars and the escapes all mean what the reader says they mean.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "nav/core/yaml.hpp"
#include "tests/fuzz/fuzz_check.hpp"
#include "tests/fuzz/yaml_checks.hpp"

namespace {

using nearfar::yaml::Error;
using nearfar::yaml::Node;
using Kind = Node::Kind;

const std::string kFile = "fuzz.yaml";
const std::string kFlowFile = "flow.yaml";

// The getters either answer or throw Error; anything else escapes to libFuzzer.
template <typename F>
bool answers(const F& f) {
  try {
    f();
    return true;
  } catch (const Error&) {
    return false;
  }
}

bool is_decimal_integer(std::string_view s) {
  if (!s.empty() && (s[0] == '+' || s[0] == '-')) s.remove_prefix(1);
  if (s.empty()) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  return true;
}

void check_scalar(const Node& n) {
  const std::string& s = n.scalar();
  std::int64_t i = 0;
  double d = 0;
  const bool is_int = answers([&] { i = n.as_int(); });
  const bool is_double = answers([&] { d = n.as_double(); });
  if (is_int) {
    FUZZ_CHECK(is_decimal_integer(s));
    // Both are correctly rounded readings of the same decimal number.
    FUZZ_CHECK(is_double && d == static_cast<double>(i));
  }
  bool b = false;
  if (answers([&] { b = n.as_bool(); })) {
    FUZZ_CHECK(s == (b ? "true" : "false") || s == (b ? "True" : "False") ||
               s == (b ? "TRUE" : "FALSE"));
  }
  FUZZ_CHECK(n.as_string() == s);
}

// Nodes whose throwing getters are probed: an exception costs microseconds, and a big document
// has thousands of nodes; the first ones (depth first) are as good a sample as any.
constexpr int kProbedNodes = 64;

void check_node(const Node& n, int lines, int depth, int& probes) {
  FUZZ_CHECK(depth <= 130);
  FUZZ_CHECK(n.line() >= 1 && n.line() <= lines);
  FUZZ_CHECK(n.file() == kFile);
  const bool probe = probes > 0;
  if (probe) {
    --probes;
    FUZZ_CHECK(answers([&] { (void)n.scalar(); }) == n.is_scalar());
    FUZZ_CHECK(answers([&] { (void)n.items(); }) == n.is_sequence());
    FUZZ_CHECK(answers([&] { (void)n.entries(); }) == n.is_mapping());
    FUZZ_CHECK(!answers([&] { (void)n[n.size()]; }));
  }
  switch (n.kind()) {
    case Kind::null:
      FUZZ_CHECK(n.size() == 0);
      n.expect_keys({});  // a null section has no keys to refuse
      break;
    case Kind::scalar:
      FUZZ_CHECK(n.size() == 0);
      if (probe) check_scalar(n);
      break;
    case Kind::sequence: {
      FUZZ_CHECK(n.size() == n.items().size());
      std::size_t i = 0;
      for (const Node& item : n.items()) {
        FUZZ_CHECK(&n[i] == &item);
        FUZZ_CHECK(item.path() == n.path() + "[" + std::to_string(i) + "]");
        check_node(item, lines, depth + 1, probes);
        ++i;
      }
      if (probe) (void)answers([&] { (void)n.as_doubles(); });
      break;
    }
    case Kind::mapping:
      FUZZ_CHECK(n.size() == n.entries().size());
      for (const auto& entry : n.entries()) {
        // Clang 14 cannot capture structured bindings in lambdas.
        const std::string& key = entry.first;
        const Node& value = entry.second;
        // No duplicate keys, so find() sees this entry.
        FUZZ_CHECK(n.find(key) == &value && n.has(key) && &n.at(key) == &value);
        FUZZ_CHECK(value.path() == (n.path().empty() ? key : n.path() + "." + key));
        if (probe) {
          (void)answers([&] { (void)n.get(key, 0.0); });
          (void)answers([&] { (void)n.get(key, 0); });
          (void)answers([&] { (void)n.get(key, false); });
          (void)answers([&] { (void)n.get(key, ""); });
        }
        check_node(value, lines, depth + 1, probes);
      }
      if (probe && n.size() > 0) {
        try {
          n.expect_keys({});
          FUZZ_CHECK(false);
        } catch (const Error& e) {
          FUZZ_CHECK(e.line() == n.entries().front().second.line());
        }
      }
      break;
  }
}

// A tag read in block context may hold flow indicators, which end a tag in flow context: such a
// document cannot be written as flow YAML, so it is not round-tripped.
bool flow_writable(const Node& n) {
  if (n.tag().find_first_of(",[]{}") != std::string::npos) return false;
  if (n.is_sequence())
    for (const Node& item : n.items())
      if (!flow_writable(item)) return false;
  if (n.is_mapping())
    for (const auto& [key, value] : n.entries())
      if (!flow_writable(value)) return false;
  return true;
}

void write_flow(const Node& n, std::string& out) {
  if (!n.tag().empty()) out += n.tag() + " ";
  switch (n.kind()) {
    case Kind::null:
      out += "~";
      break;
    case Kind::scalar:
      out += nearfar::yaml::quoted(n.scalar());
      break;
    case Kind::sequence:
      out += '[';
      for (const Node& item : n.items()) {
        write_flow(item, out);
        out += ", ";
      }
      out += ']';
      break;
    case Kind::mapping:
      out += '{';
      for (const auto& [key, value] : n.entries()) {
        out += nearfar::yaml::quoted(key);
        out += ": ";
        write_flow(value, out);
        out += ", ";
      }
      out += '}';
      break;
  }
}

void check_same(const Node& a, const Node& b) {
  FUZZ_CHECK(a.kind() == b.kind() && a.tag() == b.tag() && a.path() == b.path());
  FUZZ_CHECK(a.size() == b.size());
  if (a.is_scalar()) FUZZ_CHECK(a.scalar() == b.scalar());
  for (std::size_t i = 0; a.is_sequence() && i < a.size(); ++i) check_same(a[i], b[i]);
  for (std::size_t i = 0; a.is_mapping() && i < a.size(); ++i) {
    FUZZ_CHECK(a.entries()[i].first == b.entries()[i].first);
    check_same(a.entries()[i].second, b.entries()[i].second);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  Node root;
  try {
    root = nearfar::yaml::parse(text, kFile);
  } catch (const Error& e) {
    nearfar::fuzz::check_error(e, text, kFile);
    return 0;
  }
  int probes = kProbedNodes;
  check_node(root, nearfar::fuzz::line_count(text), 0, probes);
  if (!flow_writable(root)) return 0;
  std::string flow;
  write_flow(root, flow);
  Node again;
  try {
    again = nearfar::yaml::parse(flow, kFlowFile);
  } catch (const Error& e) {
    std::fprintf(stderr, "the flow form does not parse: %s\n%s\n", e.what(), flow.c_str());
    __builtin_trap();
  }
  check_same(root, again);
  return 0;
}
