#include "firmware/shell/command_line.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <system_error>
#include <utility>

namespace nearfar::firmware::shell {
namespace {

std::string column(std::size_t index) {
  return "column " + std::to_string(index + 1);
}

CommandLine failure(std::string why) {
  CommandLine r;
  r.error = std::move(why);
  return r;
}

}  // namespace

CommandLine split_command_line(std::string_view line) {
  // Bad bytes first, over the whole line: a comment cannot hide them from the terminal.
  for (std::size_t i = 0; i < line.size(); ++i) {
    const auto c = static_cast<unsigned char>(line[i]);
    if ((c < 0x20 && c != '\t') || c >= 0x7f) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02X", static_cast<unsigned>(c));
      return failure(std::string(c >= 0x80 ? "non-ASCII byte " : "control byte ") + hex + " at " +
                     column(i));
    }
  }

  CommandLine r;
  std::string word;
  bool in_word = false, in_quotes = false;
  std::size_t word_start = 0, quote_start = 0;
  const auto add = [&](char ch) {
    if (word.size() == kMaxWordBytes)
      return false;  // reported by the caller, which knows the word's start
    word += ch;
    return true;
  };
  const auto word_too_long = [&] {
    return failure("word " + std::to_string(r.words.size() + 1) + " (at " + column(word_start) +
                   ") is longer than " + std::to_string(kMaxWordBytes) + " bytes");
  };
  const auto begin_word = [&](std::size_t i) {
    if (in_word) return true;
    if (r.words.size() == kMaxWords) return false;
    in_word = true;
    word_start = i;
    return true;
  };
  const auto too_many = [&](std::size_t i) {
    return failure("more than " + std::to_string(kMaxWords) + " words (word " +
                   std::to_string(kMaxWords + 1) + " starts at " + column(i) + ")");
  };

  for (std::size_t i = 0; i < line.size(); ++i) {
    const char ch = line[i];
    if (in_quotes) {
      if (ch == '"') {
        in_quotes = false;
        continue;
      }
      char lit = ch;
      if (ch == '\\' && i + 1 < line.size() && (line[i + 1] == '"' || line[i + 1] == '\\'))
        lit = line[++i];
      if (!add(lit)) return word_too_long();
      continue;
    }
    if (ch == ' ' || ch == '\t') {
      if (in_word) r.words.push_back(std::move(word));
      word.clear();
      in_word = false;
      continue;
    }
    if (ch == '#') break;
    if (!begin_word(i)) return too_many(i);
    if (ch == '"') {
      in_quotes = true;
      quote_start = i;
      continue;
    }
    if (!add(ch)) return word_too_long();
  }
  if (in_quotes) return failure("unterminated quote (opened at " + column(quote_start) + ")");
  if (in_word) r.words.push_back(std::move(word));
  return r;
}

bool parse_double(std::string_view word, double& out) {
  if (word.empty()) return false;
  double v = 0.0;
  const char* end = word.data() + word.size();
  const auto [ptr, ec] = std::from_chars(word.data(), end, v, std::chars_format::general);
  if (ec != std::errc{} || ptr != end || !std::isfinite(v)) return false;
  out = v;
  return true;
}

bool parse_int(std::string_view word, long long& out) {
  if (word.empty()) return false;
  long long v = 0;
  const char* end = word.data() + word.size();
  const auto [ptr, ec] = std::from_chars(word.data(), end, v, 10);
  if (ec != std::errc{} || ptr != end) return false;
  out = v;
  return true;
}

}  // namespace nearfar::firmware::shell
