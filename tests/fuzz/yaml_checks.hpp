#pragma once
// What every yaml::Error must say, shared by the YAML, config and world targets: the file name
// it was given and a line inside the text, at the front of what().
#include <algorithm>
#include <string>
#include <string_view>

#include "nav/core/yaml.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace nearfar::fuzz {

inline int line_count(std::string_view text) {
  return 1 + static_cast<int>(std::count(text.begin(), text.end(), '\n'));
}

// Line 0 is for a node with no origin (yaml.hpp) and for files that cannot be read; text in
// memory always has an origin.
inline void check_error(const yaml::Error& e, std::string_view text, const std::string& file) {
  FUZZ_CHECK(e.file() == file);
  FUZZ_CHECK(e.line() >= 1 && e.line() <= line_count(text));
  const std::string head = file + ":" + std::to_string(e.line()) + ": ";
  FUZZ_CHECK(std::string_view(e.what()).starts_with(head));
  // A key may hold a NUL ("\0" in a quoted key); what() is a C string and ends there.
  if (!e.path().empty() && e.path().find('\0') == std::string::npos)
    FUZZ_CHECK(std::string_view(e.what()).substr(head.size()).starts_with(e.path() + ": "));
}

}  // namespace nearfar::fuzz
