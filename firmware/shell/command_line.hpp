#pragma once
// Splitting a shell line into words, and the strict number parsers the commands use for their
// arguments.
//
// Syntax (a small, predictable subset of sh):
//   words are separated by spaces and tabs;
//   "double quotes" make spaces part of a word, and inside them \" is a quote and \\ a
//   backslash (any other backslash is kept as it is); quoted and unquoted parts next to each
//   other make one word (a"b c"d is `ab cd`), and "" is an empty word;
//   outside quotes, '#' starts a comment that runs to the end of the line, even inside a word;
//   outside quotes a backslash is an ordinary character.
// A line with a control byte (0x00..0x1f other than tab, 0x7f) or a byte >= 0x80 is refused
// whole: commands are ASCII, and their words are echoed back to a terminal in messages.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace nearfar::firmware::shell {

inline constexpr std::size_t kMaxWords = 16;
inline constexpr std::size_t kMaxWordBytes = 128;

struct CommandLine {
  std::vector<std::string> words;
  std::string error;  // for the user, naming what is wrong and the 1-based column; words empty
  bool ok() const { return error.empty(); }
};

// Never throws for any input. An empty, blank or comment-only line gives no words and no error.
CommandLine split_command_line(std::string_view line);

// Strict and locale-independent (std::from_chars): the whole word must be the number, with no
// leading '+' or space and no trailing junk. parse_double takes decimal or exponent notation
// ("-0.5", "1e3") and refuses "inf", "nan" and out-of-range values; parse_int takes base 10 and
// refuses overflow. On failure `out` is left unchanged.
bool parse_double(std::string_view word, double& out);
bool parse_int(std::string_view word, long long& out);

}  // namespace nearfar::firmware::shell
