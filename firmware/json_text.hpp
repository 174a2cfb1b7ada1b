#pragma once
// A JSON string literal for text the firmware and its tools write into JSON (summary.json,
// nearfar-tool's JSON lines and shard headers): quotes and backslashes escaped, control bytes
// as \u00XX, everything else as is (UTF-8 stays UTF-8). Bytes from a device are not text: with
// bytes_as_latin1, every byte >= 0x7F is \u00XX too, so that a garbled reply still makes a
// valid (ASCII) JSON line that shows each byte.
#include <cstdio>
#include <string>
#include <string_view>

namespace nearfar::firmware {

inline std::string json_quoted(std::string_view s, bool bytes_as_latin1 = false) {
  std::string o = "\"";
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    } else if (u < 0x20 || (bytes_as_latin1 && u >= 0x7F)) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(u));
      o += buf;
    } else {
      o += c;
    }
  }
  return o + "\"";
}

}  // namespace nearfar::firmware
