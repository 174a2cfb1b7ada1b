// fuzz_scip_decode: the SCIP 2.0 reply parser and decoders (drivers/hokuyo/scip_codec.hpp) on
// arbitrary device bytes, read the way the laser driver reads them: in chunks of any size.
//
// Input: 4 header bytes, then the byte stream from the "laser".
//   h[0] bit 7: max_reply_bytes = 64 + 8 * (h[0] & 0x7E) (64..1072) rather than the default, so
//               that overflow is reachable with short inputs; bit 0: reset() after every error,
//               as the driver does after a timeout.
//   h[1..3]:    chunk sizes, used in turn (0 = the rest at once).
// Beyond crashes, every promise of scip_codec.hpp that can be read off the bytes is checked, by
// reference code written from the header rather than from the .cpp: a reply is exactly the
// consecutive input lines echo, status, data..., "" (CR stripped); its sums follow the stated
// rule; decoders succeed only on the commands and statuses they read, and what decode_scan
// returns is what its blocks spell.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string_view>

#include "drivers/hokuyo/scip_codec.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace {

using namespace nearfar::drivers::scip;

constexpr std::size_t kHeader = 4;
constexpr std::size_t kMaxEcho = 40;  // scip_codec.hpp: "printable, <= 40 chars"
constexpr std::uint32_t k24 = 1u << 24;

char ref_sum(std::string_view s) {
  unsigned t = 0;
  for (char c : s) t += static_cast<unsigned char>(c);
  return static_cast<char>((t & 0x3Fu) + 0x30u);
}

std::optional<std::uint32_t> ref_chars(std::string_view s) {
  if (s.empty() || s.size() > 4) return std::nullopt;
  std::uint32_t v = 0;
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x30 || u > 0x6F) return std::nullopt;
    v = (v << 6) | (u - 0x30u);
  }
  return v;
}

bool is_decode_error(Error e) {
  // kBadLineChecksum too: decode_vv and decode_scan refuse unverified lines with it.
  return e == Error::kBadLineChecksum || (e >= Error::kWrongCommand && e <= Error::kTooManyValues);
}

bool is_framing_error(Error e) {
  return e >= Error::kBadEcho && e <= Error::kOverflow;
}

bool is_info(std::string_view cmd) {
  return cmd == "VV" || cmd == "PP" || cmd == "II";
}

bool digits(std::string_view s, std::size_t pos, std::size_t n, int& out) {
  out = 0;
  for (std::size_t i = pos; i < pos + n; ++i) {
    if (i >= s.size() || s[i] < '0' || s[i] > '9') return false;
    out = out * 10 + (s[i] - '0');
  }
  return true;
}

// The input line that ends at all[end] (a '\n'), without one trailing CR; it cannot start
// before `floor` (the stream position of the last reset()).
struct InputLine {
  std::string_view text;
  std::size_t start = 0;
};
InputLine line_ending_at(std::string_view all, std::size_t end, std::size_t floor) {
  std::size_t start = end;
  while (start > floor && all[start - 1] != '\n') --start;
  std::string_view t = all.substr(start, end - start);
  if (!t.empty() && t.back() == '\r') t.remove_suffix(1);
  return {t, start};
}

// A reply is made of consecutive input lines: walk back from the empty line that ended it.
void check_reply_is_input(const Reply& r, std::string_view all, std::size_t end,
                          std::size_t floor) {
  FUZZ_CHECK(end < all.size() && all[end] == '\n');
  InputLine l = line_ending_at(all, end, floor);
  FUZZ_CHECK(l.text.empty());
  auto previous = [&](std::string_view want) {
    FUZZ_CHECK(l.start > floor);
    l = line_ending_at(all, l.start - 1, floor);
    FUZZ_CHECK(l.text == want);
  };
  for (std::size_t i = r.lines.size(); i-- > 0;) previous(r.lines[i].raw);
  previous(r.status_line);
  previous(r.echo);
}

void check_framing(const Reply& r, std::size_t max_reply) {
  const std::string_view e = r.echo;
  FUZZ_CHECK(e.size() >= 2 && e.size() <= kMaxEcho);
  FUZZ_CHECK(e[0] >= 'A' && e[0] <= 'Z' && e[1] >= 'A' && e[1] <= 'Z');
  for (char c : e) FUZZ_CHECK(c >= 0x20 && c <= 0x7E);
  const std::string_view cmd = e.starts_with("SCIP2.0") ? e.substr(0, 7) : e.substr(0, 2);
  FUZZ_CHECK(r.command == cmd);
  const std::string_view rest = e.substr(cmd.size());
  const std::size_t semi = rest.find(';');
  FUZZ_CHECK(r.params == rest.substr(0, semi));
  FUZZ_CHECK(r.tag ==
             (semi == std::string_view::npos ? std::string_view{} : rest.substr(semi + 1)));

  const std::string_view s = r.status_line;
  if (cmd == "SCIP2.0" && s == "0") {
    FUZZ_CHECK(r.status.code[0] == '0' && r.status.code[1] == '\0');
  } else {
    FUZZ_CHECK(s.size() == 3 && ref_sum(s.substr(0, 2)) == s[2]);
    FUZZ_CHECK(r.status.code[0] == s[0] && r.status.code[1] == s[1]);
  }
  const Status again = classify_status(cmd, r.status.code);
  FUZZ_CHECK(again.kind == r.status.kind && again.meaning == r.status.meaning);
  FUZZ_CHECK(!to_string(r.status.kind).empty());
  const StatusText text = describe(cmd, r.status);
  FUZZ_CHECK(text.size <= text.text.size() && text.view().size() == text.size);

  std::size_t bytes = e.size() + s.size();
  int unverified = 0;
  for (const Line& line : r.lines) {
    const std::string_view raw = line.raw;
    const std::size_t n = raw.size();
    FUZZ_CHECK(n > 0 && raw.find('\n') == std::string_view::npos);
    bytes += n;
    // SUM covers the bytes before it; in VV/PP/II the ';' before SUM is not summed.
    const bool sum_ok =
        is_info(cmd) ? n >= 2 && raw[n - 2] == ';' && ref_sum(raw.substr(0, n - 2)) == raw[n - 1]
                     : n >= 2 && ref_sum(raw.substr(0, n - 1)) == raw[n - 1];
    FUZZ_CHECK(line.verified == sum_ok);
    if (n >= 1) FUZZ_CHECK(checksum(raw.substr(0, n - 1)) == ref_sum(raw.substr(0, n - 1)));
    if (line.verified) {
      FUZZ_CHECK(line.data == raw.substr(0, n - (is_info(cmd) ? 2 : 1)));
    } else {
      FUZZ_CHECK(cmd == "VV" && line.data.empty());
      ++unverified;
    }
  }
  FUZZ_CHECK(r.unverified_lines == unverified);
  // Every byte but the line feeds counts; the views leave out the CRs, so <=.
  FUZZ_CHECK(bytes <= max_reply);
}

// One decoder call: success leaves the counter alone, an error counts once, under its kind, and
// is a decoding error; the same call without a counter gives the same answer.
template <typename Decode>
Error run(const Decode& decode) {
  ErrorCounter counter;
  const Error e = decode(&counter);
  if (e == Error::kNone) {
    FUZZ_CHECK(counter.total() == 0);
  } else {
    FUZZ_CHECK(is_decode_error(e) && counter.total() == 1 && counter[e] == 1);
    FUZZ_CHECK(!to_string(e).empty());
  }
  FUZZ_CHECK(decode(nullptr) == e);
  return e;
}

void check_text(const Text& t) {
  FUZZ_CHECK(t.size <= t.chars.size());
}

void check_scan(const Reply& r, const Scan& s) {
  const std::string_view cmd = r.command;
  FUZZ_CHECK(cmd == "MD" || cmd == "MS" || cmd == "GD" || cmd == "GS");
  const bool continuous = cmd[0] == 'M';
  const std::size_t width = cmd[1] == 'D' ? 3 : 2;
  FUZZ_CHECK(r.status.kind == (continuous ? StatusKind::kScanData : StatusKind::kOk));
  int start = 0, end = 0, cluster = 0, remaining = -1;
  FUZZ_CHECK(r.params.size() == (continuous ? 13u : 10u));
  FUZZ_CHECK(digits(r.params, 0, 4, start) && digits(r.params, 4, 4, end) &&
             digits(r.params, 8, 2, cluster));
  if (continuous) FUZZ_CHECK(digits(r.params, 11, 2, remaining));
  FUZZ_CHECK(s.start_step == start && s.end_step == end && s.cluster == cluster &&
             s.remaining_scans == remaining && start <= end);

  FUZZ_CHECK(s.count >= 0 && s.count <= kMaxScanValues);
  const int c = cluster < 1 ? 1 : cluster, steps = end - start + 1;
  FUZZ_CHECK(s.count == steps / c || s.count == (steps + c - 1) / c);

  FUZZ_CHECK(!r.lines.empty());
  for (const Line& line : r.lines) FUZZ_CHECK(line.verified);
  FUZZ_CHECK(s.timestamp_ms < k24 && ref_chars(r.lines[0].data) == s.timestamp_ms &&
             r.lines[0].data.size() == 4);

  // The values, read again from the blocks as one char stream.
  std::size_t chars = 0, k = 0;
  char value[3];
  std::size_t filled = 0;
  for (std::size_t b = 1; b < r.lines.size(); ++b) {
    const std::string_view block = r.lines[b].data;
    FUZZ_CHECK(!block.empty() && block.size() <= 64);
    if (b + 1 < r.lines.size()) FUZZ_CHECK(block.size() == 64);
    chars += block.size();
    for (char ch : block) {
      value[filled++] = ch;
      if (filled < width) continue;
      filled = 0;
      const std::optional<std::uint32_t> v = ref_chars({value, width});
      FUZZ_CHECK(v && k < static_cast<std::size_t>(s.count) && s.range_mm[k] == *v);
      ++k;
    }
  }
  FUZZ_CHECK(filled == 0 && chars == static_cast<std::size_t>(s.count) * width &&
             k == static_cast<std::size_t>(s.count));
  const std::uint32_t limit = 1u << (6 * width);  // 2^18 for 3-char values, 2^12 for 2-char
  for (std::size_t i = 0; i < k; ++i) {
    FUZZ_CHECK(s.range_mm[i] < limit);
    FUZZ_CHECK(s.is_error[i] == (s.range_mm[i] < kMinRangeMm));
  }
}

void check_decoders(const Reply& r) {
  const bool ok = r.status.kind == StatusKind::kOk;

  VersionInfo vv;
  if (run([&](ErrorCounter* c) { return decode_vv(r, vv, c); }) == Error::kNone) {
    FUZZ_CHECK(r.command == "VV" && ok);
    for (const Text* t : {&vv.vendor, &vv.product, &vv.firmware, &vv.protocol, &vv.serial})
      check_text(*t);
    FUZZ_CHECK(vv.quirk_seen == (vv.serial_checksum_bad || vv.extra_lines > 0));
    FUZZ_CHECK(vv.extra_lines >= 0 &&
               static_cast<std::size_t>(vv.extra_lines) + 5 <= r.lines.size());
    FUZZ_CHECK(!vv.serial_checksum_bad || r.unverified_lines > 0);
  }

  SensorParams pp;
  if (run([&](ErrorCounter* c) { return decode_pp(r, pp, c); }) == Error::kNone) {
    FUZZ_CHECK(r.command == "PP" && ok && r.lines.size() >= 7);
    check_text(pp.model);
  }

  SensorState ii;
  if (run([&](ErrorCounter* c) { return decode_ii(r, ii, c); }) == Error::kNone) {
    FUZZ_CHECK(r.command == "II" && ok);
    for (const Text* t : {&ii.model, &ii.laser, &ii.motor_speed, &ii.measurement_mode, &ii.bit_rate,
                          &ii.time, &ii.status})
      check_text(*t);
    FUZZ_CHECK(ii.laser_on == ii.laser.view().starts_with("ON"));
    if (ii.time_ms) FUZZ_CHECK(*ii.time_ms < k24);
  }

  std::uint32_t t = 0;
  if (run([&](ErrorCounter* c) { return decode_tm1(r, t, c); }) == Error::kNone) {
    FUZZ_CHECK(r.command == "TM" && r.params == "1" && ok && !r.lines.empty());
    FUZZ_CHECK(t < k24 && r.lines[0].data.size() == 4 && ref_chars(r.lines[0].data) == t);
  }

  static Scan scan;  // 9 KB: kept off the stack and out of the allocator
  if (run([&](ErrorCounter* c) { return decode_scan(r, scan, c); }) == Error::kNone)
    check_scan(r, scan);

  for (const Line& line : r.lines)
    FUZZ_CHECK(decode_chars(line.data.substr(0, 5)) == ref_chars(line.data.substr(0, 5)));
}

// encode_chars / decode_chars round trip on a value taken from the header.
void check_chars(std::uint32_t v) {
  for (std::size_t n = 1; n <= 4; ++n) {
    char out[4] = {};
    const bool fits = v < (1u << (6 * n));
    try {
      encode_chars(v, {out, n});
      FUZZ_CHECK(fits && decode_chars({out, n}) == v);
    } catch (const std::invalid_argument&) {
      FUZZ_CHECK(!fits);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < kHeader) return 0;
  const std::size_t max_reply =
      (data[0] & 0x80) ? 64 + 8 * static_cast<std::size_t>(data[0] & 0x7E) : kDefaultMaxReplyBytes;
  const bool reset_on_error = (data[0] & 1) != 0;
  check_chars(data[1] | (data[2] << 8) | (data[3] << 16));
  const std::string_view all(reinterpret_cast<const char*>(data + kHeader), size - kHeader);

  ReplyParser parser(max_reply);
  std::size_t pos = 0, floor = 0, turn = 0;
  std::uint64_t replies = 0;
  std::uint32_t errors = 0;
  while (pos < all.size()) {
    const std::size_t want = data[1 + turn++ % 3];
    std::string_view chunk = all.substr(pos, want == 0 ? std::string_view::npos : want);
    while (!chunk.empty()) {
      ErrorCounter before = parser.errors();
      const ReplyParser::Result r = parser.feed(chunk);
      FUZZ_CHECK(r.consumed <= chunk.size());
      const std::string_view eaten = chunk.substr(0, r.consumed);
      chunk.remove_prefix(r.consumed);
      pos += r.consumed;
      switch (r.event) {
        case ReplyParser::Event::kNeedMore:
          FUZZ_CHECK(chunk.empty() && r.error == Error::kNone);
          break;
        case ReplyParser::Event::kReply:
          FUZZ_CHECK(!eaten.empty() && eaten.back() == '\n' && r.error == Error::kNone);
          ++replies;
          check_framing(parser.reply(), max_reply);
          check_reply_is_input(parser.reply(), all, pos - 1, floor);
          check_decoders(parser.reply());
          break;
        case ReplyParser::Event::kError:
          FUZZ_CHECK(!eaten.empty() && is_framing_error(r.error));
          FUZZ_CHECK(parser.errors()[r.error] == before[r.error] + 1);
          ++errors;
          if (reset_on_error) {
            parser.reset();
            floor = pos;
          }
          break;
      }
      FUZZ_CHECK(parser.replies() == replies && parser.errors().total() == errors);
    }
  }
  return 0;
}
