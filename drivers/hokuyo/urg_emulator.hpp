#pragma once
// A Hokuyo URG-04LX emulator speaking SCIP 2.0 on a pty, so that the real driver (SerialPort +
// the scip codec) runs unchanged against it in tests and in simulation, as ArduPilot SITL does
// with its serial rangefinders. Replies are built with the codec's checksum/encode_chars.
//
// Time is injected: the owner calls poll(now_ns) regularly; revolutions start at each 100 ms
// boundary of now_ns (t = k * 100 ms), a revolution's scan goes out when it is complete (at
// t + 100 ms) stamped with and measured at its start t (the range source is asked for t), and
// the 24-bit device clock is
// (clock_offset_ms + now_ns / 1 ms) mod 2^24, so it wraps the way a unit running ~4.66 h does.
//
// Where the real unit is unspecified or this emulator simplifies (see also the .cpp):
// - Booted in SCIP 1.1, every line but "SCIP2.0" gets no reply at all: a 1.1 reply would be of
//   no use to a 2.0 driver, and silence exercises its timeout-and-switch path.
// - "SCIP2.0" to a unit already in 2.0 answers status 0E, as real units do (urg_c relies on it);
//   unknown commands answer 0E too; a request of the wrong length answers 0C.
// - GD/GS/MD/MS steps must lie within AMIN..AMAX (44..725), else 04; a cluster reports the
//   minimum of its steps; a last partial cluster is sent; MS/GS values are capped at 4095.
// - MD/MS switch the laser on (the unit does); QT and RS stop scans, switch the laser off and
//   leave time-adjust mode; TM1 outside time-adjust mode answers 04.
// - Tags are echoed as given, not validated. Lines over 63 chars are dropped unanswered.
//
// Faults: garbage bytes, a bad checksum on the next scan block, a stall, unplug and replug.
// After construction poll() does not allocate (fixed buffers); the range source must not
// either if the caller cares.
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>

namespace nearfar::drivers::urg {

constexpr int kAmin = 44, kAmax = 725, kSteps = kAmax - kAmin + 1;  // 682 measurable steps
constexpr std::int64_t kScanPeriodNs = 100'000'000;                 // 600 rpm

// Fills ranges_mm[i] for step kAmin + i of the scan taken at t_ns (values < 20 are SCIP error
// codes and are sent as such).
using RangeSource = std::function<void(std::int64_t t_ns, std::span<std::uint16_t> ranges_mm)>;

struct UrgEmulatorParams {
  bool boot_scip11 = false;
  bool vv_quirk = false;  // SERI line with a wrong sum, then an extra line (some URG-04LX)
  std::string link_path;  // if set: a symlink to the slave, re-pointed on replug
  std::uint32_t clock_offset_ms = 0x3A5C17;  // device clock at now_ns = 0 (< 2^24)
  RangeSource range_source;                  // empty: a constant 1500 mm
  std::string serial = "H0614967";
};

struct UrgEmulatorStats {
  std::uint64_t requests = 0, replies = 0, scans = 0;
  std::uint64_t bytes_dropped = 0;  // replies that did not fit while nobody read the slave
  std::uint64_t ignored_lines = 0;  // SCIP 1.1 silence, overlong lines
};

class UrgEmulator {
 public:
  // Opens the pty (and the link). Throws std::runtime_error if the pty or the link cannot be
  // made, std::invalid_argument if clock_offset_ms >= 2^24.
  explicit UrgEmulator(const UrgEmulatorParams& params);
  ~UrgEmulator();
  UrgEmulator(const UrgEmulator&) = delete;
  UrgEmulator& operator=(const UrgEmulator&) = delete;

  // The current pty slave (changes on replug), and the stable name to open when link_path set.
  const std::string& slave_path() const { return slave_; }
  const std::string& link_path() const { return params_.link_path; }

  // Reads and answers the requests that arrived, emits the scans that are due, and writes what
  // the pty accepts. No heap allocation.
  void poll(std::int64_t now_ns);

  // ---- Faults ----
  // Bytes written as they are, between two replies (up to 256 bytes; more are cut).
  void inject_garbage(std::string_view bytes);
  // The next scan (MD/MS/GD/GS) gets a wrong sum on its first range block.
  void corrupt_next_scan_block() { corrupt_next_ = true; }
  // Reads, answers and scans nothing until now_ns >= until_ns; scans due meanwhile are lost,
  // requests wait in the pty and are answered afterwards.
  void stall_until(std::int64_t until_ns) { stall_until_ns_ = until_ns; }
  // Closes the master (the slave sees a hang-up) and removes the link, as udev does.
  void unplug();
  // A new pty (power-on state: boot protocol, laser off); the link points at it again.
  // Throws std::runtime_error as the constructor does.
  void replug();
  bool plugged() const { return master_ >= 0; }

  std::uint32_t device_clock_ms(std::int64_t now_ns) const;
  bool laser_on() const { return laser_on_; }
  bool scip2() const { return scip2_; }
  const UrgEmulatorStats& stats() const { return stats_; }

 private:
  struct ScanJob {
    bool active = false, two_char = false;
    int start = 0, end = 0, cluster = 1, interval = 0, count = 0, sent = 0, skip = 0;
    std::array<char, 40> echo{};  // command + params without the count, e.g. "MD0044072501 0"
    std::size_t echo_size = 0;
    std::array<char, 17> tag{};
    std::size_t tag_size = 0;
  };

  void open_pty();
  void power_on();
  void read_input(std::int64_t now_ns);
  void handle_line(std::string_view line, std::int64_t now_ns);
  void handle_scan_request(std::string_view echo, std::string_view cmd, std::string_view params,
                           std::string_view tag, std::int64_t now_ns);
  void emit_scan(std::string_view echo, bool two_char, int start, int end, int cluster,
                 std::int64_t t_ns);
  void emit_due_scans(std::int64_t now_ns);
  void flush();

  // Output assembly: a reply is built after out_size_ and committed only if it fit whole.
  void begin_reply() {
    reply_start_ = out_size_;
    overflow_ = false;
  }
  void commit_reply();
  void put(std::string_view s);
  void put_status(std::string_view echo, std::string_view code);
  void put_sum_line(std::string_view data, bool info, bool corrupt = false);

  UrgEmulatorParams params_;
  int master_ = -1;
  std::string slave_;
  bool scip2_ = false, laser_on_ = false, time_adjust_ = false, corrupt_next_ = false;
  std::int64_t stall_until_ns_ = 0, next_scan_ns_ = 0;
  ScanJob job_;
  std::array<char, 64> line_{};
  std::size_t line_size_ = 0;
  bool line_too_long_ = false;
  std::array<char, 16384> out_{};
  std::size_t out_size_ = 0, out_sent_ = 0, reply_start_ = 0;
  bool overflow_ = false;
  std::array<std::uint16_t, kSteps> ranges_{};
  std::array<char, kSteps * 3> chars_{};
  UrgEmulatorStats stats_;
};

}  // namespace nearfar::drivers::urg
