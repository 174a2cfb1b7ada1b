#pragma once
// The diagnostics shell's line editor: received bytes in, completed lines and the bytes to send
// back to the terminal out. It serves a UART, a pty and a Unix socket alike, so it knows nothing
// of file descriptors, and it assumes no terminal library and no terminfo: everything it draws is
// "\r", "\x1b[K" (erase to end of line), "\x1b[<n>D" / "\x1b[<n>C" (cursor left / right), which
// picocom, screen, minicom and every VT100 descendant understand.
//
// Editing keys (this list is the shell's user documentation):
//   printable ASCII      inserted at the cursor
//   Backspace / DEL      delete the character left of the cursor (BS 0x08 and DEL 0x7f both)
//   ^D                   delete the character under the cursor; on an empty line: end of input
//   ^A / Home            cursor to the start of the line
//   ^E / End             cursor to the end of the line
//   ^B / Left            cursor one left
//   ^F / Right           cursor one right
//   Delete               delete the character under the cursor
//   ^U                   delete from the start of the line to the cursor
//   ^K                   delete from the cursor to the end of the line
//   ^W                   delete the word before the cursor (and the spaces after it)
//   ^L                   redraw the prompt and the line
//   ^C                   discard the line ("^C" is shown) and start a new one
//   Up / Down            previous / next line of the history; going down past the newest line
//                        brings back the line that was being typed
//   Tab                  complete the command (the first word): a unique match is completed
//                        and followed by a space; several matches are completed as far as they
//                        agree and listed on the next line
//   Enter                end the line: CR, LF, CR LF and LF CR all count as one line end
// Cursor keys are understood in both the normal (ESC [) and the application (ESC O) cursor mode,
// and Home / End / Delete also as ESC [ 1 ~ / 7 ~, ESC [ 4 ~ / 8 ~ and ESC [ 3 ~. Any other
// escape sequence, and one longer than 8 bytes, is swallowed without effect.
//
// What cannot be trusted is refused, not cleaned: a line during which a byte that is not text
// arrived (a control byte not listed above, or any byte >= 0x80: line noise, a wrong baud rate,
// UTF-8) or that grew past max_line (the extra bytes are dropped, with one BEL) is rejected when
// it ends, with the reason; neither kind is ever executed or added to the history. Only ^C
// clears such a mark before the line ends. Memory is bounded whatever arrives: the line by
// max_line, the history by history x max_line, escape sequences by a fixed 8 bytes.
#include <cstddef>
#include <cstdint>
#include <deque>
#include <string>
#include <string_view>
#include <vector>

namespace nearfar::firmware::shell {

struct LineEditorParams {
  std::size_t max_line = 256;  // bytes; [16, 4096]
  std::size_t history = 32;    // lines kept; [0, 1000]
};

enum class LineEvent { line, rejected, interrupt, end_of_input };

struct LineResult {
  LineEvent event;
  std::string text;  // line: the line as typed (possibly empty); empty for the other events
  std::string why;   // rejected: why, for the user ("line longer than 256 bytes")
};

class LineEditor {
 public:
  // Throws std::invalid_argument for max_line < 16 or > 4096, or history > 1000.
  explicit LineEditor(const LineEditorParams& p = {});

  // Drawn after each completed line (or ^C) and on every redraw; takes effect from then on.
  void set_prompt(std::string prompt);
  // What to send when a session starts: the prompt (and the line, if one is being typed).
  std::string prompt_text() const;

  // The next line is a password: each character is echoed as '*', Tab and the history keys do
  // nothing, and it is not added to the history
  // (nor is a blank line). The line's end (of any kind: line, rejected,
  // ^C, ^D) ends secret mode, so a cancelled password prompt cannot hide the next command.
  void set_secret(bool on);
  bool secret() const { return secret_; }

  // The words Tab completes (command names). Sorted and deduplicated here. Throws
  // std::invalid_argument for an empty word, one longer than max_line, or one with a byte
  // outside 0x21..0x7e.
  void set_completions(std::vector<std::string> words);

  // Feeds received bytes (any number, split anywhere, escape sequences and CR LF included);
  // appends the bytes for the terminal to `to_terminal` and the completed events to `results`.
  // The output per input byte is bounded: at most a redraw (prompt + max_line + 16) or, for an
  // ambiguous Tab, the completion list and a redraw.
  void feed(std::string_view bytes, std::string& to_terminal, std::vector<LineResult>& results);
  // Like feed(), but stops after the first event and returns how many bytes it consumed, so
  // that a caller can run each command and print its output (print_above) before the next line
  // of a paste is echoed.
  std::size_t feed_until_event(std::string_view bytes, std::string& to_terminal,
                               std::vector<LineResult>& results);

  // Prints `text` (command output, a log message) above the line being typed: the prompt line
  // is erased, the text written (a lone "\n" becomes "\r\n"; a final line end is added if
  // missing), and the prompt and the line drawn again. Empty text just redraws.
  void print_above(std::string_view text, std::string& to_terminal) const;
  void redraw(std::string& to_terminal) const;

  // A new session: the line being typed, the escape and CR LF states, the marks and secret mode
  // are dropped; the prompt, the completions and the history are kept.
  void reset();

  const std::deque<std::string>& history() const { return history_; }
  const LineEditorParams& params() const { return p_; }

 private:
  void step(unsigned char c, std::string& out, std::vector<LineResult>& results);
  void control(unsigned char c, std::string& out, std::vector<LineResult>& results);
  void escape_byte(unsigned char c, std::string& out, std::vector<LineResult>& results);
  void escape_final(unsigned char final_byte, std::string& out);
  void mark_non_text(unsigned char c);
  void insert_char(char c, std::string& out);
  bool insert_text(std::string_view s, std::string& out);  // false (nothing done) if too long
  void erase(std::size_t from, std::size_t to, std::string& out);  // [from, to); cursor to from
  void cursor_to(std::size_t pos, std::string& out);
  void draw_tail(std::size_t from, std::string& out) const;  // terminal cursor is at `from`
  void append_shown(std::string_view s, std::string& out) const;
  void recall(std::size_t pos, std::string& out);
  void complete(std::string& out);
  void end_line(std::string& out, std::vector<LineResult>& results);
  void finish(LineResult result, std::vector<LineResult>& results);

  enum class Esc : std::uint8_t { none, esc, seq };

  LineEditorParams p_;
  std::string prompt_;
  std::vector<std::string> completions_;
  std::deque<std::string> history_;

  std::string line_;  // max_line bytes reserved
  std::size_t cursor_ = 0;
  bool secret_ = false;
  std::string why_;  // the first reason to reject the line; empty while it is fine
  bool overflowed_ = false;

  std::size_t hist_pos_ = 0;  // == history_.size(): not browsing
  std::string unfinished_;    // the line being typed when browsing started

  unsigned char last_eol_ = 0;  // '\r' or '\n' if the previous byte ended a line, else 0
  Esc esc_ = Esc::none;
  std::size_t esc_len_ = 0;  // bytes of the sequence so far (stops counting past the limit)
  char esc_params_[8] = {};  // parameter and intermediate bytes of a short sequence
  std::size_t esc_nparams_ = 0;
};

}  // namespace nearfar::firmware::shell
