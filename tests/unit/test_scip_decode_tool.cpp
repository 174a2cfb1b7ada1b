// nearfar-tool scip-decode, run as a program on captures of what the URG emulator sent through a
// pty: a bring-up and three scans decode to one JSON line per reply with the emulator's values;
// a corrupt block, a capture cut short, garbage and a missing file exit 2 naming the byte.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "drivers/hokuyo/scip_codec.hpp"
#include "drivers/hokuyo/urg_emulator.hpp"
#include "drivers/serial/serial_port.hpp"

namespace {

using namespace nearfar::drivers;
using namespace nearfar::drivers::scip;
namespace fs = std::filesystem;

constexpr std::int64_t kMs = 1'000'000;
const std::string kTool = NEARFAR_BINARY_DIR "/tools/nearfar-tool";

std::uint16_t ramp(std::int64_t t_ns, int i) {
  return static_cast<std::uint16_t>(30 + 5 * i + (t_ns / urg::kScanPeriodNs) % 9);
}

struct Capture {
  std::string bytes;
  int replies = 0;
  std::uint32_t tm1_ms = 0;
  std::vector<std::int64_t> scan_times;
  std::vector<std::uint32_t> scan_stamps;
};

// What the emulator sends the host for: SCIP2.0 to a 1.1 unit, VV (quirk), PP, II, GD before BM
// (10), an unknown command (0E), TM0/1/2, BM, MD x 3 (the 00 and three scans).
Capture make_capture() {
  urg::UrgEmulatorParams p;
  p.boot_scip11 = true;
  p.vv_quirk = true;
  p.range_source = [](std::int64_t t, std::span<std::uint16_t> r) {
    for (std::size_t i = 0; i < r.size(); ++i) r[i] = ramp(t, static_cast<int>(i));
  };
  urg::UrgEmulator emu(p);
  SerialPort port(SerialConfig{emu.slave_path(), 115200});
  EXPECT_TRUE(port.open(0));
  ReplyParser parser;
  Capture c;
  std::int64_t now = 0;
  auto pump = [&](int want) {
    std::array<std::uint8_t, 4096> buf{};
    for (int i = 0, got = 0; i < 300 && got < want; ++i) {
      emu.poll(now);
      const IoResult r = port.read(buf, 10);
      std::string_view b(reinterpret_cast<const char*>(buf.data()), r.bytes);
      c.bytes.append(b);
      while (!b.empty()) {
        const ReplyParser::Result res = parser.feed(b);
        b.remove_prefix(res.consumed);
        got += res.event == ReplyParser::Event::kReply;
      }
    }
    c.replies += want;
  };
  auto ask = [&](std::string_view line) {
    port.write({reinterpret_cast<const std::uint8_t*>(line.data()), line.size()}, 100);
    pump(1);
  };
  for (const Request& r : {encode_scip20(), encode_vv(), encode_pp(), encode_ii(),
                           encode_gd(44, 725, 0), encode_tm(TimeMode::kEnter)})
    ask(r.view());
  ask("XY\n");
  now = 1234 * kMs;
  c.tm1_ms = emu.device_clock_ms(now);
  ask(encode_tm(TimeMode::kRead).view());
  for (const Request& r : {encode_tm(TimeMode::kLeave), encode_bm(), encode_md(44, 725, 0, 0, 3)})
    ask(r.view());
  // Revolution k (from k * 100 ms) goes out when it is complete, stamped with its start.
  for (int k = 13; k <= 15; ++k) {
    now = (k + 1) * 100 * kMs;
    c.scan_times.push_back(k * 100 * kMs);
    c.scan_stamps.push_back(emu.device_clock_ms(k * 100 * kMs));
    pump(1);
  }
  return c;
}

struct ToolRun {
  int code = -1;
  std::vector<std::string> out;
  std::string err;
};

ToolRun run_tool(const std::string& file) {
  const fs::path dir = fs::temp_directory_path();
  const std::string out = (dir / ("scipdec_out_" + std::to_string(getpid()))).string();
  const std::string err = (dir / ("scipdec_err_" + std::to_string(getpid()))).string();
  const std::string cmd =
      "'" + kTool + "' scip-decode '" + file + "' > '" + out + "' 2> '" + err + "'";
  const int status = std::system(cmd.c_str());
  ToolRun r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream o(out);
  for (std::string line; std::getline(o, line);) r.out.push_back(line);
  std::stringstream e;
  e << std::ifstream(err).rdbuf();
  r.err = e.str();
  fs::remove(out);
  fs::remove(err);
  return r;
}

std::string write_file(const std::string& name, const std::string& bytes) {
  const std::string path =
      (fs::temp_directory_path() / (name + "_" + std::to_string(getpid()))).string();
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

// The value of "key" in a flat JSON line: a number, a quoted string (quotes kept) or an array.
std::string field(const std::string& line, const std::string& key) {
  const std::size_t k = line.find("\"" + key + "\": ");
  if (k == std::string::npos) return "<missing " + key + ">";
  const std::size_t v = k + key.size() + 4;
  const char end = line[v] == '[' ? ']' : line[v] == '"' ? '"' : ',';
  std::size_t e = line.find(end, v + 1);
  if (e == std::string::npos) e = line.find('}', v);
  return line.substr(v, e - v + (end == ',' ? 0 : 1));
}

std::vector<long> numbers(const std::string& array) {
  std::vector<long> v;
  std::stringstream s(array.substr(1, array.size() - 2));
  for (std::string n; std::getline(s, n, ',');) v.push_back(std::stol(n));
  return v;
}

#define SKIP_WITHOUT_TOOL() \
  if (!fs::exists(kTool)) GTEST_SKIP() << kTool << " is not built (target nearfar-tool)"

}  // namespace

TEST(ScipDecodeTool, PrintsOneJsonLinePerReplyWithTheUnitsValues) {
  SKIP_WITHOUT_TOOL();
  const Capture c = make_capture();
  ASSERT_EQ(c.replies, 14);
  const std::string file = write_file("scip_capture", c.bytes);
  const ToolRun r = run_tool(file);
  ASSERT_EQ(r.code, 0) << r.err;
  ASSERT_EQ(r.out.size(), 14u) << r.err;
  const std::vector<std::string> cmds = {"SCIP2.0", "VV", "PP", "II", "GD", "TM", "XY",
                                         "TM",      "TM", "BM", "MD", "MD", "MD", "MD"};
  for (std::size_t i = 0; i < cmds.size(); ++i)
    EXPECT_EQ(field(r.out[i], "cmd"), "\"" + cmds[i] + "\"") << r.out[i];
  EXPECT_EQ(field(r.out[0], "status"), "\"0\"") << "the SCIP 1.1 answer";
  EXPECT_EQ(field(r.out[1], "serial"), "\"H0614967\"");
  EXPECT_EQ(field(r.out[1], "quirk"), "true");
  EXPECT_EQ(field(r.out[2], "amax"), "725");
  EXPECT_EQ(field(r.out[2], "scan_rpm"), "600");
  EXPECT_EQ(field(r.out[3], "laser_on"), "false");
  EXPECT_EQ(field(r.out[4], "status"), "\"10\"") << "GD before BM";
  EXPECT_NE(field(r.out[4], "meaning").find("laser"), std::string::npos);
  EXPECT_EQ(field(r.out[6], "status"), "\"0E\"");
  EXPECT_EQ(field(r.out[7], "time_ms"), std::to_string(c.tm1_ms));
  EXPECT_EQ(field(r.out[10], "status"), "\"00\"") << "the MD acknowledgement";
  EXPECT_EQ(r.out[10].find("ranges_mm"), std::string::npos);
  for (int k = 0; k < 3; ++k) {
    const std::string& line = r.out[11 + static_cast<std::size_t>(k)];
    EXPECT_EQ(field(line, "status"), "\"99\"");
    EXPECT_EQ(field(line, "timestamp_ms"),
              std::to_string(c.scan_stamps[static_cast<std::size_t>(k)]));
    EXPECT_EQ(field(line, "remaining_scans"), std::to_string(2 - k));
    const std::vector<long> ranges = numbers(field(line, "ranges_mm"));
    ASSERT_EQ(ranges.size(), static_cast<std::size_t>(urg::kSteps));
    int wrong = 0;
    for (int i = 0; i < urg::kSteps; ++i)
      wrong +=
          ranges[static_cast<std::size_t>(i)] != ramp(c.scan_times[static_cast<std::size_t>(k)], i);
    EXPECT_EQ(wrong, 0) << "scan " << k;
  }
  fs::remove(file);
}

TEST(ScipDecodeTool, ACorruptBlockStopsItAtThatLinesOffset) {
  SKIP_WITHOUT_TOOL();
  Capture c = make_capture();
  // The second scan: its status line, its 4-char stamp line, then the first range block.
  std::size_t status = c.bytes.find("\n99b\n");
  status = c.bytes.find("\n99b\n", status + 1);
  ASSERT_NE(status, std::string::npos);
  const std::size_t block = status + 5 + 6;
  c.bytes[block + 10] = c.bytes[block + 10] == '0' ? '1' : '0';
  const std::string file = write_file("scip_corrupt", c.bytes);
  const ToolRun r = run_tool(file);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("byte " + std::to_string(block) + ":"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("checksum"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.size(), 12u) << "the replies before it were printed";
  fs::remove(file);
}

TEST(ScipDecodeTool, ACaptureCutShortOrGarbageExits2) {
  SKIP_WITHOUT_TOOL();
  const Capture c = make_capture();
  const std::size_t last = c.bytes.rfind("MD0044072500");
  ASSERT_NE(last, std::string::npos);
  std::string file = write_file("scip_cut", c.bytes.substr(0, last + 300));
  ToolRun r = run_tool(file);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("byte " + std::to_string(last) + ":"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("ends inside a reply"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.size(), 13u);
  fs::remove(file);

  file = write_file("scip_garbage", "BM\n00P\n\nhello there\n\n");
  r = run_tool(file);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("byte 8:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not a command echo"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.size(), 1u);
  fs::remove(file);

  file = write_file("scip_no_fields", "\nVV\n00P\n\n");
  r = run_tool(file);
  EXPECT_EQ(r.code, 2) << "a VV without its fields is malformed too";
  EXPECT_NE(r.err.find("byte 1: VV reply: a required field is missing"), std::string::npos)
      << r.err;
  fs::remove(file);

  r = run_tool("/nonexistent/capture");
  EXPECT_EQ(r.code, 2);
  // The input's error alone: the usage is for command lines of the wrong shape.
  EXPECT_EQ(r.err, "nearfar-tool: /nonexistent/capture: cannot open\n");
}
