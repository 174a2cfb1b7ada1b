#include "firmware/shell/line_editor.hpp"

#include <algorithm>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <utility>

namespace nearfar::firmware::shell {
namespace {

constexpr std::size_t kMaxEscape = 8;  // longer sequences are swallowed whole
constexpr char kBell = '\x07';

void move_left(std::size_t n, std::string& out) {
  if (n > 0) out += "\x1b[" + std::to_string(n) + "D";
}
void move_right(std::size_t n, std::string& out) {
  if (n > 0) out += "\x1b[" + std::to_string(n) + "C";
}

bool printable(unsigned char c) {
  return c >= 0x20 && c <= 0x7e;
}

}  // namespace

LineEditor::LineEditor(const LineEditorParams& p) : p_(p) {
  if (p_.max_line < 16 || p_.max_line > 4096)
    throw std::invalid_argument("LineEditorParams: max_line must be in [16, 4096], got " +
                                std::to_string(p_.max_line));
  if (p_.history > 1000)
    throw std::invalid_argument("LineEditorParams: history must be <= 1000, got " +
                                std::to_string(p_.history));
  line_.reserve(p_.max_line);
  unfinished_.reserve(p_.max_line);
}

void LineEditor::set_prompt(std::string prompt) {
  prompt_ = std::move(prompt);
}

std::string LineEditor::prompt_text() const {
  std::string out = prompt_;
  append_shown(line_, out);
  move_left(line_.size() - cursor_, out);
  return out;
}

void LineEditor::set_secret(bool on) {
  secret_ = on;
}

void LineEditor::set_completions(std::vector<std::string> words) {
  for (const std::string& w : words) {
    if (w.empty() || w.size() > p_.max_line)
      throw std::invalid_argument("LineEditor::set_completions: words must be 1.." +
                                  std::to_string(p_.max_line) + " bytes long, got " +
                                  std::to_string(w.size()) + " (\"" + w + "\")");
    for (const char ch : w)
      if (ch <= 0x20 || ch > 0x7e)
        throw std::invalid_argument(
            "LineEditor::set_completions: words must be printable ASCII without spaces");
  }
  std::sort(words.begin(), words.end());
  words.erase(std::unique(words.begin(), words.end()), words.end());
  completions_ = std::move(words);
}

void LineEditor::feed(std::string_view bytes, std::string& to_terminal,
                      std::vector<LineResult>& results) {
  for (const char ch : bytes) step(static_cast<unsigned char>(ch), to_terminal, results);
}

std::size_t LineEditor::feed_until_event(std::string_view bytes, std::string& to_terminal,
                                         std::vector<LineResult>& results) {
  const std::size_t before = results.size();
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    step(static_cast<unsigned char>(bytes[i]), to_terminal, results);
    if (results.size() != before) return i + 1;
  }
  return bytes.size();
}

void LineEditor::print_above(std::string_view text, std::string& to_terminal) const {
  to_terminal += "\r\x1b[K";
  char prev = 0;
  for (const char ch : text) {
    if (ch == '\n' && prev != '\r') to_terminal += '\r';
    to_terminal += ch;
    prev = ch;
  }
  if (!text.empty() && text.back() != '\n') to_terminal += "\r\n";
  to_terminal += prompt_text();
}

void LineEditor::redraw(std::string& to_terminal) const {
  print_above({}, to_terminal);
}

void LineEditor::reset() {
  line_.clear();
  cursor_ = 0;
  secret_ = false;
  why_.clear();
  overflowed_ = false;
  hist_pos_ = history_.size();
  unfinished_.clear();
  last_eol_ = 0;
  esc_ = Esc::none;
}

void LineEditor::step(unsigned char c, std::string& out, std::vector<LineResult>& results) {
  if (esc_ != Esc::none) {
    escape_byte(c, out, results);
    return;
  }
  if (c == '\r' || c == '\n') {
    // The second half of a CR LF or LF CR pair ends nothing: it belongs to the line end before.
    if (last_eol_ != 0 && last_eol_ != c) {
      last_eol_ = 0;
      return;
    }
    last_eol_ = c;
    end_line(out, results);
    return;
  }
  last_eol_ = 0;
  if (printable(c)) {
    insert_char(static_cast<char>(c), out);
  } else if (c < 0x20 || c == 0x7f) {
    control(c, out, results);
  } else {
    mark_non_text(c);
  }
}

void LineEditor::control(unsigned char c, std::string& out, std::vector<LineResult>& results) {
  switch (c) {
    case 0x01:  // ^A
      cursor_to(0, out);
      break;
    case 0x05:  // ^E
      cursor_to(line_.size(), out);
      break;
    case 0x02:  // ^B
      if (cursor_ > 0) cursor_to(cursor_ - 1, out);
      break;
    case 0x06:  // ^F
      if (cursor_ < line_.size()) cursor_to(cursor_ + 1, out);
      break;
    case 0x08:  // BS
    case 0x7f:  // DEL: what most terminals send for the Backspace key
      if (cursor_ > 0) erase(cursor_ - 1, cursor_, out);
      break;
    case 0x04:  // ^D
      if (line_.empty()) {
        finish(LineResult{LineEvent::end_of_input, {}, {}}, results);
      } else if (cursor_ < line_.size()) {
        erase(cursor_, cursor_ + 1, out);
      }
      break;
    case 0x15:  // ^U
      erase(0, cursor_, out);
      break;
    case 0x0b:  // ^K
      if (cursor_ < line_.size()) {
        line_.erase(cursor_);
        out += "\x1b[K";
      }
      break;
    case 0x17: {  // ^W
      std::size_t start = cursor_;
      while (start > 0 && line_[start - 1] == ' ') --start;
      while (start > 0 && line_[start - 1] != ' ') --start;
      erase(start, cursor_, out);
      break;
    }
    case 0x0c:  // ^L
      redraw(out);
      break;
    case 0x09:  // Tab
      complete(out);
      break;
    case 0x03:  // ^C
      out += "^C\r\n";
      finish(LineResult{LineEvent::interrupt, {}, {}}, results);
      out += prompt_;
      break;
    case 0x1b:
      esc_ = Esc::esc;
      esc_len_ = 1;
      esc_nparams_ = 0;
      break;
    default:
      mark_non_text(c);
      break;
  }
}

void LineEditor::escape_byte(unsigned char c, std::string& out, std::vector<LineResult>& results) {
  // A control byte or a non-ASCII byte cannot be part of a sequence: the sequence was cut off
  // (ESC pressed alone, line noise), so the byte is taken for itself, a CR still ends the line.
  const bool in_sequence = c >= 0x20 && c <= 0x7e;
  if (!in_sequence) {
    esc_ = Esc::none;
    step(c, out, results);
    return;
  }
  if (esc_len_ <= kMaxEscape) ++esc_len_;
  if (esc_ == Esc::esc) {
    // ESC [ (CSI) and ESC O (SS3, the application cursor mode) take parameters and a final
    // byte; any other ESC x (Alt+x) is complete as it is.
    esc_ = (c == '[' || c == 'O') ? Esc::seq : Esc::none;
    return;
  }
  if (c < 0x40) {  // parameter (0x30..0x3f) or intermediate (0x20..0x2f) byte
    if (esc_nparams_ < sizeof esc_params_) esc_params_[esc_nparams_++] = static_cast<char>(c);
    return;
  }
  esc_ = Esc::none;
  if (esc_len_ <= kMaxEscape) escape_final(c, out);
}

void LineEditor::escape_final(unsigned char final_byte, std::string& out) {
  const std::string_view params(esc_params_, esc_nparams_);
  if (final_byte == '~') {
    if (params == "1" || params == "7") {
      cursor_to(0, out);
    } else if (params == "4" || params == "8") {
      cursor_to(line_.size(), out);
    } else if (params == "3") {
      if (cursor_ < line_.size()) erase(cursor_, cursor_ + 1, out);
    }
    return;
  }
  if (!params.empty()) return;  // modified keys (ESC [ 1 ; 5 C) are not bound
  switch (final_byte) {
    case 'A':
      if (!secret_ && hist_pos_ > 0) recall(hist_pos_ - 1, out);
      break;
    case 'B':
      if (!secret_ && hist_pos_ < history_.size()) recall(hist_pos_ + 1, out);
      break;
    case 'C':
      if (cursor_ < line_.size()) cursor_to(cursor_ + 1, out);
      break;
    case 'D':
      if (cursor_ > 0) cursor_to(cursor_ - 1, out);
      break;
    case 'H':
      cursor_to(0, out);
      break;
    case 'F':
      cursor_to(line_.size(), out);
      break;
    default:
      break;
  }
}

void LineEditor::mark_non_text(unsigned char c) {
  if (!why_.empty()) return;
  char hex[8];
  std::snprintf(hex, sizeof hex, "0x%02X", static_cast<unsigned>(c));
  why_ = std::string("line contains a non-text byte ") + hex + " at column " +
         std::to_string(cursor_ + 1);
}

void LineEditor::insert_char(char c, std::string& out) {
  if (line_.size() >= p_.max_line) {
    if (!overflowed_) out += kBell;  // once: a paste of 10 kB must not ring 10 k bells
    overflowed_ = true;
    if (why_.empty()) why_ = "line longer than " + std::to_string(p_.max_line) + " bytes";
    return;
  }
  insert_text(std::string_view(&c, 1), out);
}

bool LineEditor::insert_text(std::string_view s, std::string& out) {
  if (s.size() > p_.max_line - line_.size()) return false;
  line_.insert(cursor_, s);
  const std::size_t from = cursor_;
  cursor_ += s.size();
  if (cursor_ == line_.size()) {
    append_shown(s, out);
  } else {
    draw_tail(from, out);  // the line grew, so nothing is left over to erase
  }
  return true;
}

void LineEditor::erase(std::size_t from, std::size_t to, std::string& out) {
  if (from >= to) return;
  line_.erase(from, to - from);
  move_left(cursor_ - from, out);
  cursor_ = from;
  draw_tail(from, out);
}

void LineEditor::cursor_to(std::size_t pos, std::string& out) {
  if (pos < cursor_) move_left(cursor_ - pos, out);
  if (pos > cursor_) move_right(pos - cursor_, out);
  cursor_ = pos;
}

void LineEditor::draw_tail(std::size_t from, std::string& out) const {
  append_shown(std::string_view(line_).substr(from), out);
  out += "\x1b[K";
  move_left(line_.size() - cursor_, out);
}

void LineEditor::append_shown(std::string_view s, std::string& out) const {
  if (secret_) {
    out.append(s.size(), '*');
  } else {
    out += s;
  }
}

void LineEditor::recall(std::size_t pos, std::string& out) {
  if (hist_pos_ == history_.size()) unfinished_ = line_;
  hist_pos_ = pos;
  line_ = pos == history_.size() ? unfinished_ : history_[pos];
  cursor_ = line_.size();
  redraw(out);
}

void LineEditor::complete(std::string& out) {
  // Only the command word is completed: the cursor must be at the end of the first word.
  const std::string before = line_.substr(0, cursor_);  // a copy: inserting moves line_
  const bool in_first_word =
      before.find(' ') == std::string::npos && (cursor_ == line_.size() || line_[cursor_] == ' ');
  if (secret_ || !in_first_word) {
    out += kBell;
    return;
  }
  const auto first = std::lower_bound(completions_.begin(), completions_.end(), before);
  auto last = first;
  while (last != completions_.end() && last->compare(0, before.size(), before) == 0) ++last;
  if (first == last) {
    out += kBell;
    return;
  }
  if (last - first == 1) {
    std::string add = first->substr(before.size());
    if (cursor_ == line_.size()) add += ' ';
    if (!insert_text(add, out)) out += kBell;
    return;
  }
  // Sorted, so the first and the last candidate bound how far they all agree.
  const std::string& a = *first;
  const std::string& b = *(last - 1);
  std::size_t common = before.size();
  while (common < a.size() && common < b.size() && a[common] == b[common]) ++common;
  if (common > before.size() &&
      !insert_text(std::string_view(a).substr(before.size(), common - before.size()), out)) {
    out += kBell;
  }
  out += "\r\n";
  for (auto it = first; it != last; ++it) {
    if (it != first) out += "  ";
    out += *it;
  }
  out += "\r\n";
  out += prompt_text();
}

void LineEditor::end_line(std::string& out, std::vector<LineResult>& results) {
  out += "\r\n";
  if (!why_.empty()) {
    finish(LineResult{LineEvent::rejected, {}, why_}, results);
  } else {
    const bool blank = line_.find_first_not_of(' ') == std::string::npos;
    if (!secret_ && !blank && p_.history > 0 && (history_.empty() || history_.back() != line_)) {
      history_.push_back(line_);
      if (history_.size() > p_.history) history_.pop_front();
    }
    finish(LineResult{LineEvent::line, line_, {}}, results);
  }
  out += prompt_;
}

// A line's end forgets the line and its marks, but not the CR/LF and escape states: reset()
// less those.
void LineEditor::finish(LineResult result, std::vector<LineResult>& results) {
  results.push_back(std::move(result));
  const auto eol = last_eol_;
  const auto esc = esc_;
  reset();
  last_eol_ = eol;
  esc_ = esc;
}

}  // namespace nearfar::firmware::shell
