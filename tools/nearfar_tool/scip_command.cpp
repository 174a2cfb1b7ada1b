// nearfar-tool scip-decode FILE: a raw capture of what a URG sent to the host (e.g. from
// `cat /dev/ttyACM0 > capture`, or interceptty), decoded with the driver's own codec, one JSON
// line per reply. The first malformed reply stops it: the byte offset of the line at fault and
// the reason go to stderr, and the exit code is 2.
#include <cstdio>
#include <fstream>
#include <iterator>
#include <memory>
#include <stdexcept>
#include <string>

#include "drivers/hokuyo/scip_codec.hpp"
#include "firmware/json_text.hpp"
#include "tools/nearfar_tool/commands.hpp"

namespace nearfar::tool {
namespace {

namespace scip = nearfar::drivers::scip;

class Json {
 public:
  Json& str(const char* key, std::string_view v) {
    return raw(key, firmware::json_quoted(v, true));
  }
  Json& num(const char* key, long long v) { return raw(key, std::to_string(v)); }
  Json& boolean(const char* key, bool v) { return raw(key, v ? "true" : "false"); }
  Json& raw(const char* key, const std::string& v) {
    s_ += s_.empty() ? "{" : ", ";
    s_ += firmware::json_quoted(key) + ": " + v;
    return *this;
  }
  std::string done() const { return s_ + "}"; }

 private:
  std::string s_;
};

std::string status_code(const scip::Status& st) {
  std::string s;
  for (char c : st.code)
    if (c != '\0') s += c;
  return s;
}

// The reply as a JSON line, or the decoder's error.
scip::Error to_json(const scip::Reply& r, std::string& line) {
  Json j;
  j.str("cmd", r.command).str("status", status_code(r.status));
  if (!r.tag.empty()) j.str("tag", r.tag);
  const scip::StatusKind kind = r.status.kind;
  const bool ok = kind == scip::StatusKind::kOk;
  const std::string_view cmd = r.command;
  const bool scan_cmd = cmd == "MD" || cmd == "MS" || cmd == "GD" || cmd == "GS";
  if (scan_cmd && (kind == scip::StatusKind::kScanData || (ok && cmd[0] == 'G'))) {
    auto scan = std::make_unique<scip::Scan>();
    if (const scip::Error e = scip::decode_scan(r, *scan); e != scip::Error::kNone) return e;
    j.num("timestamp_ms", scan->timestamp_ms)
        .num("start_step", scan->start_step)
        .num("end_step", scan->end_step)
        .num("cluster", scan->cluster);
    if (scan->remaining_scans >= 0) j.num("remaining_scans", scan->remaining_scans);
    std::string ranges = "[";
    for (int i = 0; i < scan->count; ++i)
      ranges += (i ? ", " : "") + std::to_string(scan->range_mm[static_cast<std::size_t>(i)]);
    j.raw("ranges_mm", ranges + "]");
  } else if (ok && cmd == "VV") {
    scip::VersionInfo v;
    if (const scip::Error e = scip::decode_vv(r, v); e != scip::Error::kNone) return e;
    j.str("vendor", v.vendor.view())
        .str("product", v.product.view())
        .str("firmware", v.firmware.view())
        .str("protocol", v.protocol.view())
        .str("serial", v.serial.view())
        .boolean("quirk", v.quirk_seen);
  } else if (ok && cmd == "PP") {
    scip::SensorParams p;
    if (const scip::Error e = scip::decode_pp(r, p); e != scip::Error::kNone) return e;
    j.str("model", p.model.view())
        .num("dmin_mm", p.dmin_mm)
        .num("dmax_mm", p.dmax_mm)
        .num("ares", p.ares)
        .num("amin", p.amin)
        .num("amax", p.amax)
        .num("afrt", p.afrt)
        .num("scan_rpm", p.scan_rpm);
  } else if (ok && cmd == "II") {
    scip::SensorState s;
    if (const scip::Error e = scip::decode_ii(r, s); e != scip::Error::kNone) return e;
    j.str("model", s.model.view())
        .str("laser", s.laser.view())
        .str("motor_speed", s.motor_speed.view())
        .str("measurement_mode", s.measurement_mode.view())
        .str("bit_rate", s.bit_rate.view())
        .str("time", s.time.view())
        .str("sensor_status", s.status.view())
        .boolean("laser_on", s.laser_on);
    if (s.time_ms) j.num("time_ms", *s.time_ms);
  } else if (ok && cmd == "TM" && r.params == "1") {
    std::uint32_t t = 0;
    if (const scip::Error e = scip::decode_tm1(r, t); e != scip::Error::kNone) return e;
    j.num("time_ms", t);
  } else if (!ok && kind != scip::StatusKind::kScanData) {
    j.str("meaning", r.status.meaning);
  }
  line = j.done();
  return scip::Error::kNone;
}

// Where the line holding byte `at` starts.
std::size_t line_start(std::string_view data, std::size_t at) {
  if (at > 0 && data[at] == '\n') --at;
  const std::size_t nl = data.rfind('\n', at);
  return nl == std::string_view::npos ? 0 : nl + 1;
}

std::size_t skip_blank(std::string_view data, std::size_t pos) {
  while (pos < data.size() && (data[pos] == '\n' || data[pos] == '\r')) ++pos;
  return pos;
}

int malformed(const std::string& path, std::size_t offset, std::string_view why) {
  std::fprintf(stderr, "nearfar-tool scip-decode: %s: byte %zu: %.*s\n", path.c_str(), offset,
               static_cast<int>(why.size()), why.data());
  return 2;
}

}  // namespace

int scip_decode_command(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string_view data(bytes);

  scip::ReplyParser parser(2 * scip::kDefaultMaxReplyBytes);
  std::size_t pos = 0;
  std::size_t reply_begin = skip_blank(data, 0);  // where the reply in progress began
  while (pos < data.size()) {
    const scip::ReplyParser::Result res = parser.feed(data.substr(pos));
    const std::size_t last = pos + res.consumed - 1;  // the byte the event came at
    pos += res.consumed;
    if (res.event == scip::ReplyParser::Event::kError)
      return malformed(path, line_start(data, last), scip::to_string(res.error));
    if (res.event != scip::ReplyParser::Event::kReply) continue;
    std::string line;
    if (const scip::Error e = to_json(parser.reply(), line); e != scip::Error::kNone) {
      std::string why = std::string(parser.reply().command) + " reply: ";
      why += scip::to_string(e);
      return malformed(path, reply_begin, why);
    }
    std::fputs((line + "\n").c_str(), stdout);
    reply_begin = skip_blank(data, pos);
  }
  if (skip_blank(data, reply_begin) < data.size())
    return malformed(path, reply_begin, "input ends inside a reply (no empty line ends it)");
  return 0;
}

}  // namespace nearfar::tool
