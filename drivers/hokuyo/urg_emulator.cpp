// The URG-04LX emulator: request lines in, SCIP 2.0 replies out, on a non-blocking pty master.
#include "drivers/hokuyo/urg_emulator.hpp"

#include <fcntl.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include "drivers/hokuyo/scip_codec.hpp"

namespace nearfar::drivers::urg {
namespace {

namespace fs = std::filesystem;
constexpr std::uint32_t kClockMask = (1u << 24) - 1;
constexpr std::size_t kBlockChars = 64;

bool parse_digits(std::string_view s, std::size_t pos, std::size_t n, int& out) {
  if (pos + n > s.size()) return false;
  int v = 0;
  for (std::size_t i = pos; i < pos + n; ++i) {
    if (s[i] < '0' || s[i] > '9') return false;
    v = v * 10 + (s[i] - '0');
  }
  out = v;
  return true;
}

char wrong_sum(char good) {
  return good == 0x6F ? char{0x30} : static_cast<char>(good + 1);
}

}  // namespace

UrgEmulator::UrgEmulator(const UrgEmulatorParams& params) : params_(params) {
  if (params_.clock_offset_ms > kClockMask)
    throw std::invalid_argument("UrgEmulatorParams.clock_offset_ms must be < 2^24");
  if (params_.serial.empty() || params_.serial.size() > 40)
    throw std::invalid_argument("UrgEmulatorParams.serial must be 1..40 chars");
  if (!params_.range_source)
    params_.range_source = [](std::int64_t, std::span<std::uint16_t> r) {
      std::fill(r.begin(), r.end(), std::uint16_t{1500});
    };
  open_pty();
  power_on();
}

UrgEmulator::~UrgEmulator() {
  if (master_ >= 0) ::close(master_);
  if (!params_.link_path.empty()) {
    std::error_code ec;
    fs::remove(params_.link_path, ec);
  }
}

void UrgEmulator::open_pty() {
  const int fd = posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) throw std::runtime_error(std::string("posix_openpt: ") + std::strerror(errno));
  const char* name = nullptr;
  if (grantpt(fd) != 0 || unlockpt(fd) != 0 || (name = ptsname(fd)) == nullptr) {
    const int err = errno;
    ::close(fd);
    throw std::runtime_error(std::string("pty setup: ") + std::strerror(err));
  }
  // Raw from the start: a canonical slave with ECHO would send our replies back to us as
  // requests until the driver opens it and sets raw mode itself.
  termios t{};
  if (tcgetattr(fd, &t) == 0) {
    cfmakeraw(&t);
    tcsetattr(fd, TCSANOW, &t);
  }
  master_ = fd;
  slave_ = name;
  if (!params_.link_path.empty()) {
    // Symlink beside it, then rename over: the name never points at nothing half-made.
    const std::string tmp = params_.link_path + ".new";
    std::error_code ec;
    fs::remove(tmp, ec);
    fs::create_symlink(slave_, tmp, ec);
    if (!ec) fs::rename(tmp, params_.link_path, ec);
    if (ec) {
      ::close(master_);
      master_ = -1;
      throw std::runtime_error("link_path " + params_.link_path + ": " + ec.message());
    }
  }
}

void UrgEmulator::power_on() {
  scip2_ = !params_.boot_scip11;
  laser_on_ = time_adjust_ = corrupt_next_ = false;
  job_ = ScanJob{};
  line_size_ = 0;
  line_too_long_ = false;
  out_size_ = out_sent_ = reply_start_ = 0;
}

void UrgEmulator::unplug() {
  if (master_ < 0) return;
  ::close(master_);
  master_ = -1;
  if (!params_.link_path.empty()) {
    std::error_code ec;
    fs::remove(params_.link_path, ec);
  }
}

void UrgEmulator::replug() {
  unplug();
  open_pty();
  power_on();
}

std::uint32_t UrgEmulator::device_clock_ms(std::int64_t now_ns) const {
  const auto ms = static_cast<std::uint64_t>(now_ns / 1'000'000);
  return static_cast<std::uint32_t>((params_.clock_offset_ms + ms) & kClockMask);
}

void UrgEmulator::poll(std::int64_t now_ns) {
  if (master_ < 0) return;
  if (now_ns < stall_until_ns_) {
    if (job_.active) next_scan_ns_ = (now_ns / kScanPeriodNs + 1) * kScanPeriodNs;
    return;
  }
  read_input(now_ns);
  emit_due_scans(now_ns);
  flush();
}

void UrgEmulator::read_input(std::int64_t now_ns) {
  std::array<char, 256> buf;
  for (;;) {
    const ssize_t n = ::read(master_, buf.data(), buf.size());
    if (n <= 0) return;  // EAGAIN: nothing more; EIO: the slave is not open
    for (ssize_t i = 0; i < n; ++i) {
      const char c = buf[static_cast<std::size_t>(i)];
      if (c == '\n' || c == '\r') {  // CR, LF and CRLF all end a line; empty lines are skipped
        if (line_too_long_)
          ++stats_.ignored_lines;
        else if (line_size_ > 0)
          handle_line({line_.data(), line_size_}, now_ns);
        line_size_ = 0;
        line_too_long_ = false;
      } else if (line_size_ < line_.size() - 1) {
        line_[line_size_++] = c;
      } else {
        line_too_long_ = true;
      }
    }
  }
}

void UrgEmulator::handle_line(std::string_view line, std::int64_t now_ns) {
  ++stats_.requests;
  if (!scip2_) {
    if (line != "SCIP2.0") {
      ++stats_.ignored_lines;
      return;
    }
    scip2_ = true;
    begin_reply();
    put("SCIP2.0\n0\n\n");
    commit_reply();
    return;
  }
  const std::size_t semi = line.find(';');
  const std::string_view body = line.substr(0, semi);
  const std::string_view tag = semi == std::string_view::npos ? "" : line.substr(semi + 1);
  const std::string_view cmd = body.substr(0, std::min<std::size_t>(2, body.size()));
  const std::string_view params = body.substr(cmd.size());

  if (cmd == "MD" || cmd == "MS" || cmd == "GD" || cmd == "GS") {
    handle_scan_request(line, cmd, params, tag, now_ns);
    return;
  }
  begin_reply();
  if (body == "VV" || body == "PP" || body == "II") {
    put_status(line, "00");
    if (body == "VV") {
      put_sum_line("VEND:Hokuyo Automatic Co.,Ltd.", true);
      put_sum_line("PROD:SOKUIKI Sensor URG-04LX", true);
      put_sum_line(params_.vv_quirk ? "FIRM:3.4.03(17/Dec./2012)" : "FIRM:3.1.00(18/Jan./2007)",
                   true);
      put_sum_line("PROT:SCIP 2.0", true);
      std::array<char, 48> seri{};
      const int n = std::snprintf(seri.data(), seri.size(), "SERI:%s", params_.serial.c_str());
      // The quirk as some URG-04LX send it: a wrong sum on SERI and a stray one-char line.
      put_sum_line({seri.data(), static_cast<std::size_t>(n)}, true, params_.vv_quirk);
      if (params_.vv_quirk) put("I\n");
    } else if (body == "PP") {
      put_sum_line("MODL:URG-04LX(Hokuyo Automatic Co.,Ltd.)", true);
      for (std::string_view kv :
           {"DMIN:20", "DMAX:5600", "ARES:1024", "AMIN:44", "AMAX:725", "AFRT:384", "SCAN:600"})
        put_sum_line(kv, true);
    } else {
      put_sum_line("MODL:URG-04LX(Hokuyo Automatic Co.,Ltd.)", true);
      put_sum_line(laser_on_ ? "LASR:ON" : "LASR:OFF", true);
      put_sum_line("SCSP:Initial(600[rpm])<-Default setting by user", true);
      put_sum_line(job_.active ? "MESM:Measuring by Normal Mode" : "MESM:IDLE", true);
      put_sum_line("SBPS:19200[bps]<-Default setting by user", true);
      std::array<char, 16> time{};
      const int n = std::snprintf(time.data(), time.size(), "TIME:%06X",
                                  static_cast<unsigned>(device_clock_ms(now_ns)));
      put_sum_line({time.data(), static_cast<std::size_t>(n)}, true);
      put_sum_line("STAT:Sensor works well.", true);
    }
  } else if (body == "BM") {
    put_status(line, laser_on_ ? "02" : "00");
    laser_on_ = true;
  } else if (body == "QT" || body == "RS") {
    job_.active = false;
    laser_on_ = time_adjust_ = false;
    put_status(line, "00");
  } else if (cmd == "TM") {
    if (params == "0") {
      put_status(line, time_adjust_ ? "02" : "00");
      time_adjust_ = true;
    } else if (params == "1") {
      if (!time_adjust_) {
        put_status(line, "04");
      } else {
        put_status(line, "00");
        std::array<char, 4> t{};
        scip::encode_chars(device_clock_ms(now_ns), t);
        put_sum_line({t.data(), t.size()}, false);
      }
    } else if (params == "2") {
      put_status(line, time_adjust_ ? "00" : "03");
      time_adjust_ = false;
    } else {
      put_status(line, "01");
    }
  } else {
    put_status(line, "0E");  // unknown, or "SCIP2.0" to a unit already in 2.0 (as real ones do)
  }
  put("\n");
  commit_reply();
}

void UrgEmulator::handle_scan_request(std::string_view echo, std::string_view cmd,
                                      std::string_view params, std::string_view tag,
                                      std::int64_t now_ns) {
  const bool continuous = cmd[0] == 'M', two_char = cmd[1] == 'S';
  int start = 0, end = 0, cluster = 0, interval = 0, count = 0;
  const char* status = nullptr;
  if (params.size() != (continuous ? 13u : 10u))
    status = "0C";
  else if (!parse_digits(params, 0, 4, start))
    status = "01";
  else if (!parse_digits(params, 4, 4, end))
    status = "02";
  else if (!parse_digits(params, 8, 2, cluster))
    status = "03";
  else if (continuous && !parse_digits(params, 10, 1, interval))
    status = "06";
  else if (continuous && !parse_digits(params, 11, 2, count))
    status = "07";
  else if (start < kAmin || end > kAmax)
    status = "04";
  else if (end < start)
    status = "05";
  else if (!continuous && !laser_on_)
    status = "10";

  if (status != nullptr || !continuous) {
    if (status == nullptr) {
      emit_scan(echo, two_char, start, end, cluster, now_ns);
      return;
    }
    begin_reply();
    put_status(echo, status);
    put("\n");
    commit_reply();
    return;
  }
  laser_on_ = true;
  job_ = ScanJob{};
  job_.active = true;
  job_.two_char = two_char;
  job_.start = start;
  job_.end = end;
  job_.cluster = std::max(cluster, 1);
  job_.interval = interval;
  job_.count = count;
  const std::string_view head = echo.substr(0, 2 + 11);  // command + params but the count
  std::copy(head.begin(), head.end(), job_.echo.begin());
  job_.echo_size = head.size();
  job_.tag_size = std::min(tag.size(), job_.tag.size());
  std::copy_n(tag.begin(), job_.tag_size, job_.tag.begin());
  next_scan_ns_ = (now_ns / kScanPeriodNs + 1) * kScanPeriodNs;
  begin_reply();
  put_status(echo, "00");
  put("\n");
  commit_reply();
}

void UrgEmulator::emit_due_scans(std::int64_t now_ns) {
  // A revolution's scan goes out once the revolution is complete, stamped with its start (step
  // 0), as a unit can only send what it has measured. A poll that came late gets the latest
  // complete revolution only: the unit does not queue scans.
  if (!job_.active || now_ns < next_scan_ns_ + kScanPeriodNs) return;
  const std::int64_t t = (now_ns / kScanPeriodNs - 1) * kScanPeriodNs;
  next_scan_ns_ = t + kScanPeriodNs;
  if (job_.skip > 0) {
    --job_.skip;
    return;
  }
  job_.skip = job_.interval;
  ++job_.sent;
  const int remaining = job_.count == 0 ? 0 : job_.count - job_.sent;
  std::array<char, 64> echo{};
  std::size_t n = job_.echo_size;
  std::copy_n(job_.echo.begin(), n, echo.begin());
  echo[n++] = static_cast<char>('0' + remaining / 10);
  echo[n++] = static_cast<char>('0' + remaining % 10);
  if (job_.tag_size > 0) {
    echo[n++] = ';';
    std::copy_n(job_.tag.begin(), job_.tag_size, echo.begin() + static_cast<std::ptrdiff_t>(n));
    n += job_.tag_size;
  }
  if (job_.count != 0 && job_.sent >= job_.count) job_.active = false;
  emit_scan({echo.data(), n}, job_.two_char, job_.start, job_.end, job_.cluster, t);
}

void UrgEmulator::emit_scan(std::string_view echo, bool two_char, int start, int end, int cluster,
                            std::int64_t t_ns) {
  params_.range_source(t_ns, ranges_);
  const std::size_t width = two_char ? 2 : 3;
  const std::uint32_t cap = two_char ? 4095u : (1u << 18) - 1;
  const int c = std::max(cluster, 1);
  std::size_t chars = 0;
  for (int s = start; s <= end; s += c) {
    const auto first = ranges_.begin() + (s - kAmin);
    const auto last = ranges_.begin() + (std::min(s + c - 1, end) - kAmin) + 1;
    const std::uint32_t v = std::min<std::uint32_t>(*std::min_element(first, last), cap);
    scip::encode_chars(v, std::span<char>(chars_.data() + chars, width));
    chars += width;
  }
  begin_reply();
  put_status(echo, echo[0] == 'M' ? "99" : "00");
  std::array<char, 4> ts{};
  scip::encode_chars(device_clock_ms(t_ns), ts);
  put_sum_line({ts.data(), ts.size()}, false);
  for (std::size_t i = 0; i < chars; i += kBlockChars) {
    put_sum_line({chars_.data() + i, std::min(kBlockChars, chars - i)}, false, corrupt_next_);
    corrupt_next_ = false;
  }
  put("\n");
  commit_reply();
  ++stats_.scans;
}

void UrgEmulator::inject_garbage(std::string_view bytes) {
  begin_reply();
  put(bytes.substr(0, 256));
  commit_reply();
  --stats_.replies;  // not a reply
}

void UrgEmulator::put(std::string_view s) {
  if (overflow_ || out_size_ + s.size() > out_.size()) {
    overflow_ = true;
    return;
  }
  std::copy(s.begin(), s.end(), out_.begin() + static_cast<std::ptrdiff_t>(out_size_));
  out_size_ += s.size();
}

void UrgEmulator::put_status(std::string_view echo, std::string_view code) {
  put(echo);
  put("\n");
  put(code);
  const char sum = scip::checksum(code);
  put({&sum, 1});
  put("\n");
}

void UrgEmulator::put_sum_line(std::string_view data, bool info, bool corrupt) {
  put(data);
  if (info) put(";");  // VV/PP/II: the ';' is sent but not summed
  const char good = scip::checksum(data);
  const char sum = corrupt ? wrong_sum(good) : good;
  put({&sum, 1});
  put("\n");
}

void UrgEmulator::commit_reply() {
  if (overflow_) {
    stats_.bytes_dropped += out_size_ - reply_start_;
    out_size_ = reply_start_;
    overflow_ = false;
    return;
  }
  ++stats_.replies;
}

void UrgEmulator::flush() {
  while (out_sent_ < out_size_) {
    const ssize_t n = ::write(master_, out_.data() + out_sent_, out_size_ - out_sent_);
    if (n > 0) {
      out_sent_ += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {  // EIO: no slave; drop it all
      stats_.bytes_dropped += out_size_ - out_sent_;
      out_sent_ = out_size_;
    }
    break;
  }
  if (out_sent_ == out_size_) {
    out_sent_ = out_size_ = 0;
  } else if (out_sent_ > 0) {  // keep the unsent tail at the front so replies can follow it
    std::memmove(out_.data(), out_.data() + out_sent_, out_size_ - out_sent_);
    out_size_ -= out_sent_;
    out_sent_ = 0;
  }
}

}  // namespace nearfar::drivers::urg
