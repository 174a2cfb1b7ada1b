#pragma once
// A strict reader for the subset of YAML that nearfar's own files use (config, world files,
// ROS camera_info). Written here rather than taken from yaml-cpp so that the product's
// dependency list stays Eigen + OpenCV + SocketCAN + libv4l2, and so that every node knows the
// file, line and key path it came from: an error in a 300-line world file must say where.
//
// Supported: block mappings and sequences (indentation by spaces), flow sequences and flow
// mappings (may span lines), plain / 'single' / "double" quoted scalars, comments, a leading
// `%YAML` directive and `---`, tags (`!!opencv-matrix`; kept, not interpreted).
// Refused with an error naming the line: tabs in indentation, anchors/aliases, block scalars
// (| and >), duplicate keys, anything else this reader does not understand.
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace nearfar::yaml {

// Thrown for malformed text and for well-formed text with the wrong content. what() reads
// "FILE:LINE: PATH: MESSAGE" (PATH omitted for syntax errors outside any key).
class Error : public std::runtime_error {
 public:
  Error(std::string file, int line, std::string path, const std::string& message);
  const std::string& file() const { return file_; }
  int line() const { return line_; }
  const std::string& path() const { return path_; }

 private:
  std::string file_;
  int line_;
  std::string path_;
};

class Node {
 public:
  enum class Kind { null, scalar, sequence, mapping };

  Node() = default;  // a null node with no origin

  Kind kind() const { return kind_; }
  bool is_null() const { return kind_ == Kind::null; }
  bool is_scalar() const { return kind_ == Kind::scalar; }
  bool is_sequence() const { return kind_ == Kind::sequence; }
  bool is_mapping() const { return kind_ == Kind::mapping; }
  int line() const { return line_; }                 // 1-based; 0 for a node with no origin
  const std::string& path() const { return path_; }  // "obstacles[3].size"; "" for the root
  const std::string& file() const;
  const std::string& tag() const { return tag_; }  // "" or e.g. "!!opencv-matrix"

  // Scalars. Each throws Error naming file, line and path when the text does not fit.
  const std::string& scalar() const;  // raw text of a scalar (quotes removed)
  double as_double() const;
  std::int64_t as_int() const;
  bool as_bool() const;  // true/false (YAML 1.2 core schema)
  std::string as_string() const;

  // Sequences and mappings. size() is 0 for null and scalars.
  std::size_t size() const;
  const Node& operator[](std::size_t index) const;  // sequence item; throws if out of range
  const std::vector<Node>& items() const;           // sequence items (throws if not a sequence)
  const std::vector<std::pair<std::string, Node>>& entries() const;  // mapping, file order
  bool has(std::string_view key) const;
  const Node* find(std::string_view key) const;  // nullptr if absent (or not a mapping)
  const Node& at(std::string_view key) const;    // throws "missing key 'k'" naming this node

  // Typed getters with a default for an absent key; a present key of the wrong type throws.
  double get(std::string_view key, double fallback) const;
  std::int64_t get(std::string_view key, std::int64_t fallback) const;
  int get(std::string_view key, int fallback) const;
  bool get(std::string_view key, bool fallback) const;
  std::string get(std::string_view key, const char* fallback) const;

  // A sequence of exactly n numbers (n = 0: any length >= 1). Throws naming the node.
  std::vector<double> as_doubles(std::size_t n = 0) const;

  // Refuses keys outside `allowed`, naming the offending key, its line, and the allowed set.
  void expect_keys(std::initializer_list<std::string_view> allowed) const;
  // Throws Error "FILE:LINE: PATH: message" for this node.
  [[noreturn]] void fail(const std::string& message) const;

 private:
  friend class Parser;
  Kind kind_ = Kind::null;
  int line_ = 0;
  std::string path_;
  std::string tag_;
  std::string scalar_;
  std::vector<Node> items_;
  std::vector<std::pair<std::string, Node>> entries_;
  std::shared_ptr<const std::string> file_;
};

// Parses a whole document. `file` is the name used in error messages.
Node parse(std::string_view text, const std::string& file);
// Reads and parses a file; a missing or unreadable file throws Error naming it (line 0).
Node load_file(const std::string& path);

// `s` as a double-quoted scalar that parse() reads back as `s`, whatever it holds (": ", "#",
// "true", a number, quotes, newlines, NUL): for writers of files this reader reads.
std::string quoted(std::string_view s);

}  // namespace nearfar::yaml
