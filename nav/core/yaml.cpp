#include "nav/core/yaml.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <limits>
#include <unordered_map>

namespace nearfar::yaml {
namespace {

// Deep enough for any real config, shallow enough that recursion cannot exhaust the stack even
// under ASan, whatever a fuzzer feeds in.
constexpr int kMaxDepth = 64;

std::string format_error(const std::string& file, int line, const std::string& path,
                         const std::string& message) {
  std::string s = file + ":" + std::to_string(line) + ": ";
  if (!path.empty()) s += path + ": ";
  return s + message;
}

bool in(char c, std::string_view set) {
  return set.find(c) != std::string_view::npos;
}
constexpr auto is_ws = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
// '\0' is the end-of-input sentinel; real NULs are refused before parsing starts.
constexpr auto is_sep = [](char c) { return is_ws(c) || c == '\n' || c == '\0'; };
constexpr auto is_flow_indicator = [](char c) { return in(c, ",[]{}"); };
constexpr auto is_digit = [](char c) { return c >= '0' && c <= '9'; };

std::string child_path(const std::string& parent, std::string_view key) {
  return parent.empty() ? std::string(key) : parent + "." + std::string(key);
}
std::string item_path(const std::string& parent, std::size_t index) {
  return parent + "[" + std::to_string(index) + "]";
}

std::string quote(std::string_view s) {
  if (s.size() > 40) return "'" + std::string(s.substr(0, 37)) + "...'";
  return "'" + std::string(s) + "'";
}

std::string describe(const Node& n) {
  if (n.is_scalar()) return quote(n.scalar());
  return n.is_sequence() ? "a sequence" : n.is_mapping() ? "a mapping" : "null";
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

enum class Num { ok, bad, range };

// from_chars rather than strtod: locale-independent, and it cannot be talked into hex or
// "infinity" once the first character is known to be a digit or '.'.
Num parse_double(std::string_view s, double& out) {
  bool neg = false, sign = false;
  if (!s.empty() && (s[0] == '+' || s[0] == '-')) {
    neg = s[0] == '-';
    sign = true;
    s.remove_prefix(1);
  }
  if (s == ".inf" || s == ".Inf" || s == ".INF") {
    out = neg ? -std::numeric_limits<double>::infinity() : std::numeric_limits<double>::infinity();
    return Num::ok;
  }
  if (!sign && (s == ".nan" || s == ".NaN" || s == ".NAN")) {
    out = std::numeric_limits<double>::quiet_NaN();
    return Num::ok;
  }
  if (s.empty() || !(is_digit(s[0]) || (s[0] == '.' && s.size() > 1 && is_digit(s[1])))) {
    return Num::bad;
  }
  auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  if (ec == std::errc::result_out_of_range) return Num::range;
  if (ec != std::errc() || end != s.data() + s.size()) return Num::bad;
  if (neg) out = -out;
  return Num::ok;
}

// A mapping's value for `key`, or nullptr when absent or null; a non-mapping parent throws so
// that `camera: 5` is not silently read as "camera has no settings".
const Node* lookup(const Node& n, std::string_view key) {
  if (n.is_scalar() || n.is_sequence()) {
    n.fail("expected a mapping with key '" + std::string(key) + "', got " + describe(n));
  }
  const Node* c = n.find(key);
  return c && !c->is_null() ? c : nullptr;
}

}  // namespace

Error::Error(std::string file, int line, std::string path, const std::string& message)
    : std::runtime_error(format_error(file, line, path, message)),
      file_(std::move(file)),
      line_(line),
      path_(std::move(path)) {}

class Parser {
 public:
  Parser(std::string_view text, const std::string& file)
      : text_(text), file_(std::make_shared<const std::string>(file)) {}
  Node document();

 private:
  // kCompact: a block collection may start here (line start or after "- ").
  // kSeqAtParent: a mapping value, so "key:\n- a" may put the sequence at the key's column.
  // kTagged: the node already has a tag; a second one is refused.
  enum Flags { kCompact = 1, kSeqAtParent = 2, kTagged = 4 };

  char peek(std::size_t ahead = 0) const {
    return pos_ + ahead < text_.size() ? text_[pos_ + ahead] : '\0';
  }
  int column() const { return static_cast<int>(pos_ - line_begin_); }
  bool at_comment() const {
    return peek() == '#' && (pos_ == line_begin_ || is_ws(text_[pos_ - 1]));
  }
  bool at_line_end() const { return peek() == '\n' || peek() == '\0' || at_comment(); }
  bool at_dash() const { return peek() == '-' && is_sep(peek(1)); }
  bool at_marker() const {
    return column() == 0 && (text_.substr(pos_, 3) == "---" || text_.substr(pos_, 3) == "...") &&
           is_sep(peek(3));
  }
  std::string_view rest_of_line() const {
    std::size_t end = text_.find('\n', pos_);
    return text_.substr(pos_, end == std::string_view::npos ? end : end - pos_);
  }
  void newline() {
    ++pos_;
    ++line_;
    line_begin_ = pos_;
  }
  void skip_inline_ws() {
    while (is_ws(peek())) ++pos_;
  }
  [[noreturn]] void fail(const std::string& path, const std::string& message) const {
    throw Error(*file_, line_, path, message);
  }
  void check_depth(int depth, const std::string& path) const {
    if (depth > kMaxDepth) {
      fail(path, "nesting deeper than " + std::to_string(kMaxDepth) + " levels");
    }
  }
  Node make(Node::Kind kind, const std::string& path, int line) const {
    Node n;
    n.kind_ = kind;
    n.path_ = path;
    n.line_ = line;
    n.file_ = file_;
    return n;
  }
  // A hash map rather than a scan of the entries so far: a scan is quadratic in the key count.
  using Seen = std::unordered_map<std::string, int>;
  void check_new_key(Seen& seen, const std::string& key, int line, const std::string& path) {
    const auto [it, fresh] = seen.emplace(key, line);
    if (!fresh) {
      throw Error(*file_, line, path,
                  "duplicate key '" + key + "' (first on line " + std::to_string(it->second) + ")");
    }
  }
  void finish_line(const std::string& path);
  void skip_to_content();
  bool key_ahead() const;
  std::string parse_key(const std::string& path);
  std::string read_tag(bool flow);
  void check_plain_start(const std::string& path, bool flow) const;
  std::string quoted(const std::string& path);
  Node plain(const std::string& path, bool flow);
  Node block_node(int parent, int flags, const std::string& path, int depth);
  Node following_lines(int parent, int flags, const std::string& path, int depth, int line);
  Node block_mapping(int n, const std::string& path, int depth);
  Node block_sequence(int n, const std::string& path, int depth);
  Node value_after_key(int n, const std::string& path, int depth);
  void skip_flow_ws();
  Node flow_node(const std::string& path, int depth);
  Node flow_collection(const std::string& path, int depth);

  std::string_view text_;
  std::shared_ptr<const std::string> file_;
  std::size_t pos_ = 0;
  std::size_t line_begin_ = 0;
  int line_ = 1;
  // Column of the content at pos_ after skip_to_content(); -1 at end of input or a marker line.
  int indent_ = -1;
};

void Parser::finish_line(const std::string& path) {
  skip_inline_ws();
  if (at_comment()) {
    while (peek() != '\n' && peek() != '\0') ++pos_;
  }
  if (peek() == '\n') {
    newline();
  } else if (peek() != '\0') {
    fail(path, "unexpected text " + quote(rest_of_line()) + " after the value");
  }
}

void Parser::skip_to_content() {
  for (;;) {
    std::size_t i = pos_;
    while (i < text_.size() && text_[i] == ' ') ++i;
    std::size_t j = i;
    while (j < text_.size() && is_ws(text_[j])) ++j;
    if (j >= text_.size()) {
      pos_ = text_.size();
      indent_ = -1;
      return;
    }
    if (text_[j] == '\n' || text_[j] == '#') {
      pos_ = text_.find('\n', j);
      if (pos_ == std::string_view::npos) pos_ = text_.size();
      if (pos_ < text_.size()) newline();
      continue;
    }
    pos_ = i;
    if (j != i) {
      fail("", text_.substr(i, j - i).find('\t') != std::string_view::npos
                   ? "tab character in indentation"
                   : "carriage return in indentation");
    }
    indent_ = at_marker() ? -1 : column();
    return;
  }
}

// Block mappings have no opening bracket, so whether a line starts one is decided by looking
// for ": " before the end of the line (outside quotes and comments), as YAML itself does.
bool Parser::key_ahead() const {
  std::size_t i = pos_;
  const char q = peek();
  if (q == '"' || q == '\'') {
    for (++i; i < text_.size() && text_[i] != '\n'; ++i) {
      if (q == '"' && text_[i] == '\\') {
        ++i;
      } else if (text_[i] == q) {
        if (q == '\'' && i + 1 < text_.size() && text_[i + 1] == '\'') {
          ++i;
        } else {
          break;
        }
      }
    }
    if (i >= text_.size() || text_[i] != q) return false;
    for (++i; i < text_.size() && is_ws(text_[i]); ++i) {
    }
    return i < text_.size() && text_[i] == ':' && (i + 1 >= text_.size() || is_sep(text_[i + 1]));
  }
  if (std::string_view("&*|>%@`,[]{}#!").find(q) != std::string_view::npos) return false;
  if ((q == '?' || q == '-' || q == ':') && is_sep(peek(1))) return false;
  for (; i < text_.size() && text_[i] != '\n'; ++i) {
    if (text_[i] == '#' && i > pos_ && is_ws(text_[i - 1])) return false;
    if (text_[i] == ':' && (i + 1 >= text_.size() || is_sep(text_[i + 1]))) return true;
  }
  return false;
}

std::string Parser::parse_key(const std::string& path) {
  std::string key;
  if (peek() == '"' || peek() == '\'') {
    key = quoted(path);
    skip_inline_ws();
  } else {
    std::size_t start = pos_, end = pos_;
    while (peek() != '\0' && !(peek() == ':' && is_sep(peek(1)))) {
      if (!is_ws(peek())) end = pos_ + 1;
      ++pos_;
    }
    key = std::string(text_.substr(start, end - start));
  }
  ++pos_;  // ':'
  return key;
}

std::string Parser::read_tag(bool flow) {
  std::size_t start = pos_;
  while (!is_sep(peek()) && !(flow && is_flow_indicator(peek()))) ++pos_;
  return std::string(text_.substr(start, pos_ - start));
}

void Parser::check_plain_start(const std::string& path, bool flow) const {
  const char c = peek();
  const bool sep_next = is_sep(peek(1)) || (flow && is_flow_indicator(peek(1)));
  if (c == '&') fail(path, "anchors (&) are not supported");
  if (c == '*') fail(path, "aliases (*) are not supported");
  if (c == '|' || c == '>') fail(path, "block scalars (| and >) are not supported");
  if (in(c, "%@`,]}#")) fail(path, std::string("unexpected '") + c + "'");
  if (c == '?' && sep_next) fail(path, "complex keys (?) are not supported");
  if (c == ':' && sep_next) fail(path, "unexpected ':' (missing key?)");
  if (c == '-' && sep_next) {
    fail(path, flow ? "unexpected '-' in a flow collection"
                    : "a block sequence cannot start on the same line as its key");
  }
}

// Quoted scalars must close on their own line: multi-line folding is not in the subset, and
// stopping at the newline keeps a missing quote from swallowing the rest of the file.
std::string Parser::quoted(const std::string& path) {
  const char q = peek();
  const int open_line = line_;
  ++pos_;
  std::string out;
  for (;;) {
    const char c = peek();
    if (c == '\n' || c == '\0') {
      throw Error(
          *file_, open_line, path,
          q == '"' ? "unterminated double-quoted string" : "unterminated single-quoted string");
    }
    ++pos_;
    if (c == q) {
      if (q == '"' || peek() != '\'') return out;
      ++pos_;
      out += '\'';
    } else if (c == '\\' && q == '"') {
      const char e = peek();
      if (e == '\n' || e == '\0') continue;  // reported as unterminated on the next pass
      ++pos_;
      static constexpr std::string_view from = "ntr0\"\\/", to("\n\t\r\0\"\\/", 7);
      if (!in(e, from)) fail(path, std::string("unknown escape '\\") + e + "' in a string");
      out += to[from.find(e)];
    } else {
      out += c;
    }
  }
}

// A plain scalar ends at a comment or the end of the line; in flow context also at flow
// indicators and ": ". A ": " inside a block value means "a: b: c", which YAML refuses too.
Node Parser::plain(const std::string& path, bool flow) {
  const int line = line_;
  check_plain_start(path, flow);
  std::size_t start = pos_, end = pos_;
  for (;;) {
    const char c = peek();
    if (c == '\n' || c == '\0' || at_comment() || (flow && is_flow_indicator(c))) break;
    if (c == ':' && (is_sep(peek(1)) || (flow && is_flow_indicator(peek(1))))) {
      if (flow) break;
      fail(path, "unexpected ': ' in a value (a nested mapping must start on its own line)");
    }
    ++pos_;
    if (!is_ws(c)) end = pos_;
  }
  std::string_view text = text_.substr(start, end - start);
  const bool null =
      text.empty() || text == "~" || text == "null" || text == "Null" || text == "NULL";
  Node n = make(null ? Node::Kind::null : Node::Kind::scalar, path, line);
  n.scalar_ = std::string(text);
  return n;
}

// Called at the first character of a node in block context whose parent sits at column
// `parent`; see Flags.
Node Parser::block_node(int parent, int flags, const std::string& path, int depth) {
  check_depth(depth, path);
  const int line = line_;
  std::string tag;
  if (peek() == '!') {
    if (flags & kTagged) fail(path, "a node can have only one tag");
    tag = read_tag(false);
    skip_inline_ws();
    if (at_line_end()) {
      Node n = following_lines(parent, (flags & kSeqAtParent) | kTagged, path, depth, line);
      n.tag_ = tag;
      return n;
    }
    if (peek() == '!') fail(path, "a node can have only one tag");
    flags &= ~kCompact;
  }
  Node n;
  if ((flags & kCompact) && at_dash()) {
    n = block_sequence(column(), path, depth);
  } else if ((flags & kCompact) && key_ahead()) {
    n = block_mapping(column(), path, depth);
  } else {
    if (peek() == '[' || peek() == '{') {
      n = flow_collection(path, depth);
    } else if (peek() == '"' || peek() == '\'') {
      n = make(Node::Kind::scalar, path, line);
      n.scalar_ = quoted(path);
    } else {
      n = plain(path, false);
    }
    finish_line(path);
    skip_to_content();
  }
  n.tag_ = tag;
  return n;
}

// The node after a "key:", "- " or tag that ends its line: whatever follows indented deeper
// than the parent, a sequence at the parent's column (kSeqAtParent), or else null.
Node Parser::following_lines(int parent, int flags, const std::string& path, int depth, int line) {
  finish_line(path);
  skip_to_content();
  if (indent_ > parent) return block_node(parent, kCompact | (flags & kTagged), path, depth);
  if ((flags & kSeqAtParent) && indent_ == parent && at_dash()) {
    return block_sequence(parent, path, depth);
  }
  return make(Node::Kind::null, path, line);
}

Node Parser::block_mapping(int n, const std::string& path, int depth) {
  check_depth(depth, path);
  Node map = make(Node::Kind::mapping, path, line_);
  Seen seen;
  for (;;) {
    if (!key_ahead()) {
      fail(path, at_dash() ? "expected a key, got a sequence item"
                           : "expected 'key: value', got " + quote(rest_of_line()));
    }
    const int key_line = line_;
    std::string key = parse_key(path);
    std::string cpath = child_path(path, key);
    check_new_key(seen, key, key_line, cpath);
    Node value = value_after_key(n, cpath, depth + 1);
    value.line_ = key_line;
    map.entries_.emplace_back(std::move(key), std::move(value));
    if (indent_ < n) return map;
    if (indent_ > n) fail(path, "bad indentation");
  }
}

Node Parser::value_after_key(int n, const std::string& path, int depth) {
  skip_inline_ws();
  if (at_line_end()) return following_lines(n, kSeqAtParent, path, depth, line_);
  return block_node(n, kSeqAtParent, path, depth);
}

Node Parser::block_sequence(int n, const std::string& path, int depth) {
  check_depth(depth, path);
  Node seq = make(Node::Kind::sequence, path, line_);
  for (;;) {
    const int item_line = line_;
    const std::string ipath = item_path(path, seq.items_.size());
    ++pos_;  // '-'
    const std::size_t after_dash = pos_;
    skip_inline_ws();
    // The item's column decides where its compact mapping sits; a tab makes that ambiguous.
    if (!at_line_end() &&
        text_.substr(after_dash, pos_ - after_dash).find('\t') != std::string_view::npos) {
      fail(ipath, "tab character in indentation");
    }
    Node item = at_line_end() ? following_lines(n, 0, ipath, depth + 1, item_line)
                              : block_node(n, kCompact, ipath, depth + 1);
    item.line_ = item_line;
    seq.items_.push_back(std::move(item));
    if (indent_ > n) fail(path, "bad indentation");
    // Same column but no dash: the parent (a mapping holding "key:\n- a") decides.
    if (indent_ < n || !at_dash()) return seq;
  }
}

void Parser::skip_flow_ws() {
  for (;;) {
    if (is_ws(peek())) {
      ++pos_;
    } else if (peek() == '\n') {
      newline();
    } else if (at_comment()) {
      while (peek() != '\n' && peek() != '\0') ++pos_;
    } else {
      return;
    }
  }
}

Node Parser::flow_node(const std::string& path, int depth) {
  check_depth(depth, path);
  const int line = line_;
  std::string tag;
  if (peek() == '!') {
    tag = read_tag(true);
    skip_flow_ws();
    if (peek() == '!') fail(path, "a node can have only one tag");
  }
  Node n;
  if (peek() == '[' || peek() == '{') {
    n = flow_collection(path, depth);
  } else if (peek() == '"' || peek() == '\'') {
    n = make(Node::Kind::scalar, path, line);
    n.scalar_ = quoted(path);
  } else if (!tag.empty() && (peek() == ',' || peek() == ']' || peek() == '}')) {
    n = make(Node::Kind::null, path, line);
  } else {
    n = plain(path, true);
  }
  n.tag_ = tag;
  return n;
}

// One loop for both kinds: they differ only in the brackets and the "key:" before each value.
Node Parser::flow_collection(const std::string& path, int depth) {
  const bool is_map = peek() == '{';
  const char close = is_map ? '}' : ']';
  const int open_line = line_;
  const std::string kind = is_map ? "flow mapping" : "flow sequence";
  const std::string unterminated = "unterminated " + kind + (is_map ? " '{'" : " '['");
  Node c = make(is_map ? Node::Kind::mapping : Node::Kind::sequence, path, line_);
  Seen seen;
  ++pos_;
  for (;;) {
    skip_flow_ws();
    if (peek() == '\0') throw Error(*file_, open_line, path, unterminated);
    if (peek() == close) break;
    if (!is_map) {
      c.items_.push_back(flow_node(item_path(path, c.items_.size()), depth + 1));
    } else {
      const int key_line = line_;
      if (in(peek(), "[{!")) fail(path, "keys must be plain or quoted scalars");
      std::string key = in(peek(), "\"'") ? quoted(path) : plain(path, true).scalar_;
      std::string cpath = child_path(path, key);
      check_new_key(seen, key, key_line, cpath);
      skip_flow_ws();
      if (peek() == '\0') throw Error(*file_, open_line, path, unterminated);
      if (peek() != ':') fail(cpath, "expected ':' after key " + quote(key));
      ++pos_;
      skip_flow_ws();
      Node value =
          in(peek(), ",}") ? make(Node::Kind::null, cpath, key_line) : flow_node(cpath, depth + 1);
      value.line_ = key_line;
      c.entries_.emplace_back(std::move(key), std::move(value));
    }
    skip_flow_ws();
    const char next = peek();
    if (next == '\0') throw Error(*file_, open_line, path, unterminated);
    if (next == close) break;
    if (!is_map && next == ':') {
      fail(path, "unexpected ':' in a flow sequence (write a mapping as {key: value})");
    }
    if (next != ',') {
      fail(path, "expected ',' or '" + std::string(1, close) + "' in a " + kind + ", got " +
                     quote(rest_of_line()));
    }
    ++pos_;
  }
  ++pos_;
  return c;
}

Node Parser::document() {
  // Refusing control characters up front means no later stage meets a stray NUL (the
  // end-of-input sentinel) or other bytes YAML does not allow in a document.
  for (std::size_t i = 0, line = 1; i < text_.size(); ++i) {
    const auto c = static_cast<unsigned char>(text_[i]);
    if (c == '\n') ++line;
    if ((c < 0x20 && c != '\t' && c != '\n' && c != '\r') || c == 0x7F) {
      throw Error(*file_, static_cast<int>(line), "", "control character in input");
    }
  }
  if (text_.substr(0, 3) == "\xEF\xBB\xBF") pos_ = line_begin_ = 3;
  skip_to_content();
  bool directive = false;
  while (indent_ == 0 && peek() == '%') {
    if (text_.substr(pos_, 5) != "%YAML") {
      fail("", "unsupported directive " + quote(rest_of_line()));
    }
    if (directive) fail("", "more than one %YAML directive");
    directive = true;
    pos_ += rest_of_line().size();
    if (peek() == '\n') newline();
    skip_to_content();
  }
  const bool start_marker = indent_ < 0 && text_.substr(pos_, 3) == "---";
  if (directive && !start_marker) fail("", "expected '---' after the %YAML directive");
  Node root;
  if (start_marker) {
    pos_ += 3;
    skip_inline_ws();
    root = at_line_end() ? following_lines(-1, 0, "", 0, line_) : block_node(-1, 0, "", 0);
  } else {
    root = indent_ >= 0 ? block_node(-1, kCompact, "", 0) : make(Node::Kind::null, "", line_);
  }
  if (indent_ >= 0) fail("", "unexpected content after the document's top-level node");
  if (pos_ < text_.size()) {
    if (text_.substr(pos_, 3) == "---") fail("", "a second document is not supported");
    pos_ += 3;  // "..."
    finish_line("");
    skip_to_content();
    if (pos_ < text_.size()) fail("", "a second document is not supported");
  }
  return root;
}

const std::string& Node::file() const {
  static const std::string none;
  return file_ ? *file_ : none;
}

void Node::fail(const std::string& message) const {
  throw Error(file(), line_, path_, message);
}

const std::string& Node::scalar() const {
  if (kind_ != Kind::scalar) fail("expected a scalar, got " + describe(*this));
  return scalar_;
}

double Node::as_double() const {
  double v = 0;
  const Num r = kind_ == Kind::scalar ? parse_double(scalar_, v) : Num::bad;
  if (r == Num::range) fail("number out of range: " + quote(scalar_));
  if (r == Num::bad) fail("expected a number, got " + describe(*this));
  return v;
}

std::int64_t Node::as_int() const {
  const std::string& s = scalar_;
  const std::size_t digits = !s.empty() && (s[0] == '+' || s[0] == '-') ? 1 : 0;
  if (kind_ != Kind::scalar || digits >= s.size() || !is_digit(s[digits])) {
    fail("expected an integer, got " + describe(*this));
  }
  const char* begin = s.data() + (s[0] == '+' ? 1 : 0);
  std::int64_t v = 0;
  auto [end, ec] = std::from_chars(begin, s.data() + s.size(), v);
  if (ec == std::errc::result_out_of_range) fail("integer out of range: " + quote(s));
  if (ec != std::errc() || end != s.data() + s.size()) fail("expected an integer, got " + quote(s));
  return v;
}

bool Node::as_bool() const {
  if (kind_ == Kind::scalar) {
    if (scalar_ == "true" || scalar_ == "True" || scalar_ == "TRUE") return true;
    if (scalar_ == "false" || scalar_ == "False" || scalar_ == "FALSE") return false;
  }
  fail("expected true or false, got " + describe(*this));
}

std::string Node::as_string() const {
  return scalar();
}

std::size_t Node::size() const {
  if (kind_ == Kind::sequence) return items_.size();
  if (kind_ == Kind::mapping) return entries_.size();
  return 0;
}

const Node& Node::operator[](std::size_t index) const {
  const auto& all = items();
  if (index >= all.size()) {
    fail("index " + std::to_string(index) + " out of range (sequence has " +
         std::to_string(all.size()) + " items)");
  }
  return all[index];
}

const std::vector<Node>& Node::items() const {
  if (kind_ != Kind::sequence) fail("expected a sequence, got " + describe(*this));
  return items_;
}

const std::vector<std::pair<std::string, Node>>& Node::entries() const {
  if (kind_ != Kind::mapping) fail("expected a mapping, got " + describe(*this));
  return entries_;
}

bool Node::has(std::string_view key) const {
  return find(key) != nullptr;
}

const Node* Node::find(std::string_view key) const {
  for (const auto& [k, v] : entries_) {
    if (k == key) return &v;
  }
  return nullptr;
}

const Node& Node::at(std::string_view key) const {
  if (is_scalar() || is_sequence()) {
    fail("expected a mapping with key '" + std::string(key) + "', got " + describe(*this));
  }
  const Node* c = find(key);
  if (!c) fail("missing key '" + std::string(key) + "'");
  return *c;
}

double Node::get(std::string_view key, double fallback) const {
  const Node* c = lookup(*this, key);
  return c ? c->as_double() : fallback;
}

std::int64_t Node::get(std::string_view key, std::int64_t fallback) const {
  const Node* c = lookup(*this, key);
  return c ? c->as_int() : fallback;
}

int Node::get(std::string_view key, int fallback) const {
  const Node* c = lookup(*this, key);
  if (!c) return fallback;
  const std::int64_t v = c->as_int();
  if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) {
    c->fail("integer out of range: " + quote(c->scalar_));
  }
  return static_cast<int>(v);
}

bool Node::get(std::string_view key, bool fallback) const {
  const Node* c = lookup(*this, key);
  return c ? c->as_bool() : fallback;
}

std::string Node::get(std::string_view key, const char* fallback) const {
  const Node* c = lookup(*this, key);
  return c ? c->as_string() : std::string(fallback);
}

std::vector<double> Node::as_doubles(std::size_t n) const {
  const std::string want = n == 0   ? "a sequence of numbers"
                           : n == 1 ? "a sequence of 1 number"
                                    : "a sequence of " + std::to_string(n) + " numbers";
  if (kind_ != Kind::sequence) fail("expected " + want + ", got " + describe(*this));
  if (n == 0 ? items_.empty() : items_.size() != n) {
    fail("expected " + want + ", got " + std::to_string(items_.size()) + " items");
  }
  std::vector<double> out;
  out.reserve(items_.size());
  for (const Node& item : items_) out.push_back(item.as_double());
  return out;
}

void Node::expect_keys(std::initializer_list<std::string_view> allowed) const {
  if (kind_ == Kind::null) return;
  if (kind_ != Kind::mapping) fail("expected a mapping, got " + describe(*this));
  for (const auto& [k, v] : entries_) {
    if (std::find(allowed.begin(), allowed.end(), k) != allowed.end()) continue;
    std::string message = "unknown key '" + k + "'";
    std::string_view best;
    std::size_t best_distance = 3;
    std::string list;
    for (std::string_view a : allowed) {
      const std::size_t d = edit_distance(k, a);
      // A distance equal to the length would "suggest" any short key for any other.
      if (d < best_distance && d < a.size()) {
        best = a;
        best_distance = d;
      }
      list += (list.empty() ? "" : ", ") + std::string(a);
    }
    if (!best.empty()) message += ", did you mean '" + std::string(best) + "'?";
    message += " (allowed: " + (list.empty() ? std::string("none") : list) + ")";
    throw Error(file(), v.line_, v.path_, message);
  }
}

Node parse(std::string_view text, const std::string& file) {
  return Parser(text, file).document();
}

Node load_file(const std::string& path) {
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!f) throw Error(path, 0, "", std::string("cannot read file: ") + std::strerror(errno));
  std::string text;
  char buf[1 << 16];
  std::size_t got = 0;
  while ((got = std::fread(buf, 1, sizeof buf, f.get())) > 0) text.append(buf, got);
  if (std::ferror(f.get())) {
    throw Error(path, 0, "", std::string("cannot read file: ") + std::strerror(errno));
  }
  return parse(text, path);
}

std::string quoted(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\0':
        out += "\\0";
        break;
      default:
        out += c;
    }
  }
  return out + "\"";
}

}  // namespace nearfar::yaml
