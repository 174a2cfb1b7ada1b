#pragma once
// The host side of a Hokuyo URG-04LX: a SerialPort, the SCIP 2.0 codec and a DeviceClock, driven
// by a non-blocking state machine that the I/O thread steps. Bring-up, after every open:
//   SCIP2.0   (a unit may boot in 1.1 and stay silent at first: resent until answered; the 1.1
//              reply "0" and 2.0's "0E" = already 2.0 are both success)
//   QT        (it may have been left streaming)
//   VV        (sent once per connection, never repeated: on some units a repeated VV stops the
//              unit answering; the serial-number quirk is tolerated, a failure skipped)
//   PP        (steps, ranges, speed; the configured steps are checked against AMIN..AMAX)
//   II        (informational; a failure is skipped)
//   TM0, TM1 x tm_samples, TM2   (the DeviceClock's anchor; TM0 fails while a unit boots and is
//              retried, a TM1 answered 04 - time-adjust mode lost - goes back to TM0)
//   BM        (02 = already on is fine)
//   MD        (continuous, count 00) -> streaming.
// Requests but SCIP2.0 carry a rolling tag and only the reply with the tag the machine waits for
// counts, so stale replies (from before a reconnect, or late ones after a resend) are ignored.
// Retries: every request but SCIP2.0 is resent after reply_timeout_ns up to max_retries times;
// then the connection is dropped and made again (VV/II are skipped instead).
//
// Streaming: each MD scan becomes the newest UrgScan (take_scan). A 98 status ("resumed")
// continues; other statuses (50-97 hardware trouble, ...) are counted and described in
// last_error(), and if scans stop, the scan timeout reconnects. Garbage and bad checksums are
// counted; the parser resyncs on its own. A device clock reset (DeviceClock) re-runs QT, TM, BM,
// MD without reopening.
//
// Losing the unit: the port reports an unplug (EIO, hang-up) or no scan comes for
// scan_timeout_ns -> disconnected (connected() false, stats().losses counted); the port reopens
// with its backoff (SerialConfig min/max_backoff_ns) and the whole bring-up runs again, SCIP2.0
// first since a replugged unit boots in its boot protocol. No error count ever stops the
// reconnecting; only configured steps the unit cannot scan (found at PP) stop the driver, in
// state config_error, until it is rebuilt.
//
// Time comes from the `now` function given at construction (host monotonic ns), so that tests
// and the simulator run it on simulated time; poll()'s wait inside step() is real time.
// Single-threaded: step(), take_scan() and the accessors belong to one thread.
#include <array>
#include <cstdint>
#include <functional>
#include <string_view>

#include "drivers/hokuyo/scip_codec.hpp"
#include "drivers/hokuyo/time_sync.hpp"
#include "drivers/serial/serial_port.hpp"

namespace nearfar::drivers::urg {

struct UrgDriverConfig {
  SerialConfig serial;  // path (e.g. /dev/serial/by-id/...), baud, reopen backoff
  int first_step = 44, last_step = 725;
  int cluster = 1;  // adjacent steps merged per value (0 or 1 = none)
  std::int64_t reply_timeout_ns = 500'000'000;
  std::int64_t retry_delay_ns = 100'000'000;     // before resending after an error status
  std::int64_t scan_timeout_ns = 1'000'000'000;  // no scan this long while streaming: lost
  int max_retries = 3;  // resends of a bring-up request before reconnecting
  int tm_samples = 8;   // TM1 round trips per sync
  DeviceClockConfig clock;
};

// Throws std::invalid_argument naming the first bad parameter.
void validate(const UrgDriverConfig& config);

// One MD scan. Fixed capacity, so that copies never allocate.
struct UrgScan {
  std::int64_t stamp_ns = 0;    // host time of the first step (DeviceClock); <= receive_ns
  std::int64_t receive_ns = 0;  // host time the scan was read
  std::int64_t step_ns = 0;     // between consecutive values (cluster steps at the scan speed)
  std::uint32_t device_ms = 0;  // the unit's 24-bit stamp (of step 0, see scip::Scan)
  int first_step = 0, cluster = 1, count = 0;
  std::uint64_t seq = 0;  // 1, 2, ... per scan received, across reconnects
  std::array<std::uint32_t, scip::kMaxScanValues> ranges_mm{};  // < 20: SCIP error codes
};

enum class UrgState : std::uint8_t {
  disconnected,     // port closed or lost, reopening with backoff
  switching,        // SCIP2.0
  stopping,         // QT
  reading_version,  // VV
  reading_params,   // PP
  reading_status,   // II
  entering_time,    // TM0
  reading_time,     // TM1 x tm_samples
  leaving_time,     // TM2
  laser_on,         // BM
  starting,         // MD sent, waiting for its 00
  streaming,
  config_error,  // the configured steps do not fit this unit; see last_error()
};
std::string_view to_string(UrgState state) noexcept;

struct UrgStats {
  std::uint64_t scans = 0;              // decoded and stamped
  std::uint64_t bring_ups = 0;          // times streaming started
  std::uint64_t losses = 0;             // connections dropped (the three below)
  std::uint64_t port_losses = 0;        // unplug, I/O error
  std::uint64_t scan_timeouts = 0;      // no scan for scan_timeout_ns while streaming
  std::uint64_t bring_up_failures = 0;  // a request unanswered after max_retries, or refused
  std::uint64_t reply_timeouts = 0;     // requests unanswered within reply_timeout_ns
  std::uint64_t status_errors = 0;      // replies with an error status
  std::uint64_t hardware_errors = 0;    // of those: hardware trouble (50-97, BM 01)
  std::uint64_t resumed = 0;            // status 98
  std::uint64_t framing_errors = 0;     // parser errors: garbage, bad sums, overflow
  std::uint64_t checksum_errors = 0;    // of those: bad status or line sums
  std::uint64_t decode_errors = 0;      // replies framed right that did not decode
  std::uint64_t ignored_replies = 0;    // not the reply being waited for (stale, late, other)
  std::uint64_t clock_resyncs = 0;      // device clock resets, TM sync redone
};

class UrgDriver {
 public:
  // `now`: host monotonic ns (every stamp is on it); empty = CLOCK_MONOTONIC. Opens nothing
  // yet. Throws std::invalid_argument for a bad config.
  UrgDriver(const UrgDriverConfig& config, std::function<std::int64_t()> now);
  UrgDriver(const UrgDriver&) = delete;
  UrgDriver& operator=(const UrgDriver&) = delete;

  // One iteration of the I/O thread: (re)opens the port when due, reads what arrives within
  // wait_ms (sleeps wait_ms when there is no port to wait on), handles the replies, sends what
  // comes next, and checks the timeouts. No heap allocation after the first connect.
  void step(int wait_ms);

  // The newest scan not yet taken: true and copied into `out`, or false. No heap allocation.
  bool take_scan(UrgScan& out) noexcept;

  UrgState state() const noexcept { return state_; }
  // The port is open and the unit answers (past the SCIP2.0 switch).
  bool connected() const noexcept;
  bool streaming() const noexcept { return state_ == UrgState::streaming; }
  // From the last VV / PP / II read (zeros and empty text until read).
  const scip::VersionInfo& version() const noexcept { return version_; }
  const scip::SensorParams& params() const noexcept { return params_; }
  const scip::SensorState& sensor_state() const noexcept { return sensor_; }
  const UrgStats& stats() const noexcept { return stats_; }
  const scip::ErrorCounter& parse_errors() const noexcept { return parser_.errors(); }
  // The last problem, e.g. "MD status 52 (hardware trouble): ...", or "" if none yet.
  std::string_view last_error() const noexcept { return {error_.data(), error_size_}; }
  // The tag of the request in flight (while streaming, the MD's), as it shows in a capture.
  std::string_view request_tag() const noexcept { return {tag_.data(), tag_size_}; }
  const DeviceClock& device_clock() const noexcept { return clock_; }
  const SerialPort& port() const noexcept { return port_; }
  const UrgDriverConfig& config() const noexcept { return cfg_; }

 private:
  bool try_open(std::int64_t now);
  void send(UrgState state, std::int64_t now);
  void resend_or_give_up(std::int64_t now, bool timed_out);
  void advance(UrgState next, std::int64_t now);
  void disconnect(std::int64_t now, bool port_lost, std::string_view why);
  void on_bytes(std::string_view bytes, std::int64_t now);
  void on_reply(const scip::Reply& reply, std::int64_t now);
  void on_status_error(const scip::Reply& reply);
  void refused(const scip::Reply& reply, std::int64_t now);  // an error status: retry or give up
  void on_scan(const scip::Reply& reply, std::int64_t now);
  void on_params(const scip::Reply& reply, std::int64_t now);
  bool expected(const scip::Reply& reply) const noexcept;
  void check_timers(std::int64_t now);

  // last_error() = the parts (text and integers) one after the other, truncated to fit.
  template <class... Parts>
  void set_error(const Parts&... parts) noexcept {
    error_size_ = 0;
    (error_put(parts), ...);
  }
  void error_put(std::string_view s) noexcept;
  void error_put(std::int64_t v) noexcept;

  UrgDriverConfig cfg_;
  std::function<std::int64_t()> now_;
  SerialPort port_;
  scip::ReplyParser parser_;
  DeviceClock clock_;
  UrgState state_ = UrgState::disconnected;

  // The request in flight.
  std::array<char, 4> tag_{};
  std::size_t tag_size_ = 0;
  unsigned tag_seq_ = 0;
  std::int64_t sent_ns_ = 0, deadline_ns_ = 0;
  int tries_ = 0;
  bool resend_due_ = false;  // deadline_ns_ is a retry after an error status, not a timeout
  int tm_count_ = 0;
  bool resyncing_ = false;  // QT..MD after a clock reset: skip VV/PP/II

  bool open_pending_ = true;  // open() ourselves at reopen_ns_ (else the port's maintain())
  std::int64_t reopen_ns_ = 0, backoff_ns_ = 0;
  std::int64_t last_scan_ns_ = 0;
  std::int64_t first_step_offset_ns_ = 0, step_ns_ = 0;

  scip::VersionInfo version_;
  scip::SensorParams params_;
  scip::SensorState sensor_;
  scip::Scan scan_;  // decode buffer
  UrgScan latest_;
  bool fresh_ = false;
  std::uint64_t seq_ = 0;
  std::array<std::uint8_t, 4096> rx_{};
  std::array<char, 160> error_{};
  std::size_t error_size_ = 0;
  UrgStats stats_;
};

}  // namespace nearfar::drivers::urg
