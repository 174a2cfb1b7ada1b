// UrgDriver: the bring-up and streaming state machine over SerialPort + the SCIP codec.
#include "drivers/hokuyo/urg_driver.hpp"

#include <poll.h>
#include <string.h>
#include <time.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <stdexcept>
#include <string>

namespace nearfar::drivers::urg {
namespace {

constexpr int kWriteTimeoutMs = 10;
constexpr int kMaxReadsPerStep = 4;  // a full scan may come in a few pieces

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("UrgDriverConfig." + what);
}

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// Per state, in enum order: its name, and the command whose reply it waits for.
struct StateInfo {
  std::string_view name, command;
  scip::Request (*encode)(std::string_view tag);  // its request; MD is built from the config
};
constexpr StateInfo kStates[] = {
    {"disconnected", "", nullptr},
    {"switching to SCIP 2.0", "SCIP2.0", [](std::string_view) { return scip::encode_scip20(); }},
    {"stopping (QT)", "QT", scip::encode_qt},
    {"reading version (VV)", "VV", scip::encode_vv},
    {"reading parameters (PP)", "PP", scip::encode_pp},
    {"reading status (II)", "II", scip::encode_ii},
    {"entering time adjust (TM0)", "TM",
     [](std::string_view t) { return scip::encode_tm(scip::TimeMode::kEnter, t); }},
    {"reading time (TM1)", "TM",
     [](std::string_view t) { return scip::encode_tm(scip::TimeMode::kRead, t); }},
    {"leaving time adjust (TM2)", "TM",
     [](std::string_view t) { return scip::encode_tm(scip::TimeMode::kLeave, t); }},
    {"switching the laser on (BM)", "BM", scip::encode_bm},
    {"starting scans (MD)", "MD", nullptr},
    {"streaming", "MD", nullptr},
    {"config error", "", nullptr},
};
static_assert(std::size(kStates) == static_cast<std::size_t>(UrgState::config_error) + 1);

const StateInfo& info(UrgState s) {
  return kStates[static_cast<std::size_t>(s)];
}

bool is_code(const scip::Status& s, char a, char b) {
  return s.code[0] == a && s.code[1] == b;
}

bool ok_or_already(const scip::Status& s) {
  return s.kind == scip::StatusKind::kOk || s.kind == scip::StatusKind::kAlreadyInState;
}

}  // namespace

std::string_view to_string(UrgState state) noexcept {
  return info(state).name;
}

void validate(const UrgDriverConfig& c) {
  const auto n = [](std::int64_t v) { return std::to_string(v); };
  if (c.first_step < 0 || c.first_step > 9999)
    bad("first_step must be in [0, 9999], got " + n(c.first_step));
  if (c.last_step < c.first_step || c.last_step > 9999)
    bad("last_step must be in [first_step, 9999], got " + n(c.last_step));
  if (c.cluster < 0 || c.cluster > 99) bad("cluster must be in [0, 99], got " + n(c.cluster));
  const int values = (c.last_step - c.first_step + std::max(c.cluster, 1)) / std::max(c.cluster, 1);
  if (values > scip::kMaxScanValues)
    bad("first_step..last_step with cluster " + n(c.cluster) + " gives " + n(values) +
        " values, more than " + n(scip::kMaxScanValues));
  if (c.reply_timeout_ns <= 0) bad("reply_timeout_ns must be > 0, got " + n(c.reply_timeout_ns));
  if (c.retry_delay_ns < 0) bad("retry_delay_ns must be >= 0, got " + n(c.retry_delay_ns));
  if (c.scan_timeout_ns <= 0) bad("scan_timeout_ns must be > 0, got " + n(c.scan_timeout_ns));
  if (c.max_retries < 0) bad("max_retries must be >= 0, got " + n(c.max_retries));
  if (c.tm_samples < 1 || c.tm_samples > c.clock.max_sync_samples)
    bad("tm_samples must be in [1, clock.max_sync_samples], got " + n(c.tm_samples));
  validate(c.clock);
}

UrgDriver::UrgDriver(const UrgDriverConfig& config, std::function<std::int64_t()> now)
    : cfg_((validate(config), config)),
      now_(now ? std::move(now) : std::function<std::int64_t()>(monotonic_ns)),
      port_(cfg_.serial),
      clock_(cfg_.clock),
      backoff_ns_(cfg_.serial.min_backoff_ns) {}

bool UrgDriver::connected() const noexcept {
  return port_.state() == PortState::open && state_ != UrgState::disconnected &&
         state_ != UrgState::switching && state_ != UrgState::config_error;
}

bool UrgDriver::take_scan(UrgScan& out) noexcept {
  if (!fresh_) return false;
  out = latest_;
  fresh_ = false;
  return true;
}

void UrgDriver::error_put(std::string_view s) noexcept {
  const std::size_t n = std::min(s.size(), error_.size() - error_size_);
  std::copy_n(s.begin(), n, error_.begin() + static_cast<std::ptrdiff_t>(error_size_));
  error_size_ += n;
}

void UrgDriver::error_put(std::int64_t v) noexcept {
  std::array<char, 24> b{};
  const auto r = std::to_chars(b.data(), b.data() + b.size(), v);
  error_put({b.data(), static_cast<std::size_t>(r.ptr - b.data())});
}

bool UrgDriver::try_open(std::int64_t now) {
  if (port_.state() == PortState::open) return true;
  if (open_pending_) {
    if (now < reopen_ns_) return false;
    open_pending_ = false;  // a failed open() leaves the retrying to maintain()
    return port_.open(now);
  }
  return port_.maintain(now);
}

void UrgDriver::step(int wait_ms) {
  if (state_ == UrgState::disconnected) {
    const std::int64_t now = now_();
    if (!try_open(now)) {
      if (wait_ms > 0) ::poll(nullptr, 0, wait_ms);  // nothing to wait on: do not spin
      return;
    }
    parser_.reset();
    resyncing_ = false;
    advance(UrgState::switching, now);
  }
  if (state_ == UrgState::config_error || state_ == UrgState::disconnected) {
    if (wait_ms > 0) ::poll(nullptr, 0, wait_ms);
    return;
  }
  for (int i = 0; i < kMaxReadsPerStep; ++i) {
    const IoResult r = port_.read(rx_, i == 0 ? wait_ms : 0);
    const std::int64_t now = now_();
    if (r.bytes > 0) on_bytes({reinterpret_cast<const char*>(rx_.data()), r.bytes}, now);
    if (r.lost) {
      if (state_ != UrgState::disconnected) disconnect(now, true, "port lost");
      return;
    }
    if (state_ == UrgState::disconnected || state_ == UrgState::config_error) return;
    if (r.bytes == 0) break;
  }
  check_timers(now_());
}

void UrgDriver::advance(UrgState next, std::int64_t now) {
  state_ = next;
  tries_ = 0;
  resend_due_ = false;
  send(next, now);
}

void UrgDriver::send(UrgState s, std::int64_t now) {
  tag_size_ = 0;
  if (s != UrgState::switching) {  // SCIP2.0 goes untagged: a 1.1 unit must understand it
    tag_seq_ = (tag_seq_ + 1) % 1000;
    tag_ = {static_cast<char>('0' + tag_seq_ / 100), static_cast<char>('0' + tag_seq_ / 10 % 10),
            static_cast<char>('0' + tag_seq_ % 10), '\0'};
    tag_size_ = 3;
  }
  const std::string_view tag(tag_.data(), tag_size_);
  scip::Request req;
  if (s == UrgState::starting)
    req = scip::encode_md(cfg_.first_step, cfg_.last_step, cfg_.cluster, 0, 0, tag);
  else if (info(s).encode)
    req = info(s).encode(tag);
  else
    return;
  sent_ns_ = now;
  deadline_ns_ = now + cfg_.reply_timeout_ns;
  resend_due_ = false;
  const IoResult r = port_.write(
      {reinterpret_cast<const std::uint8_t*>(req.bytes.data()), req.size}, kWriteTimeoutMs);
  if (r.lost) disconnect(now, true, "port lost while writing");
  // A short write without loss: the reply timeout resends it.
}

void UrgDriver::resend_or_give_up(std::int64_t now, bool timed_out) {
  if (timed_out) ++stats_.reply_timeouts;
  if (state_ == UrgState::switching) {  // a booting or SCIP 1.1 unit: ask until it answers
    send(state_, now);
    return;
  }
  if (state_ == UrgState::reading_version) {  // never repeat VV (see the header)
    advance(UrgState::reading_params, now);
    return;
  }
  if (++tries_ > cfg_.max_retries) {
    if (state_ == UrgState::reading_status) {  // II only informs
      advance(UrgState::entering_time, now);
      return;
    }
    ++stats_.bring_up_failures;
    if (timed_out) {  // else last_error keeps the refusal that caused it
      set_error("no reply to ", info(state_).command, " after ", tries_, " tries; reconnecting");
    }
    disconnect(now, false, {});
    return;
  }
  if (timed_out) {
    send(state_, now);
  } else {
    resend_due_ = true;
    deadline_ns_ = now + cfg_.retry_delay_ns;
  }
}

void UrgDriver::disconnect(std::int64_t now, bool port_lost, std::string_view why) {
  ++stats_.losses;
  if (port_lost) {
    ++stats_.port_losses;
    const int err = port_.stats().last_errno;
    const char* desc = strerrordesc_np(err);
    set_error(why, ": ", cfg_.serial.path, " (errno ", err, ": ", desc ? desc : "?", ")");
  } else {
    if (!why.empty()) set_error(why);
    // The port itself is fine; reopen it after our own backoff (the port's maintain() only
    // reopens what it lost itself).
    port_.close();
    open_pending_ = true;
    reopen_ns_ = now + backoff_ns_;
    backoff_ns_ = std::min(backoff_ns_ * 2, cfg_.serial.max_backoff_ns);
  }
  parser_.reset();
  state_ = UrgState::disconnected;
}

void UrgDriver::on_bytes(std::string_view bytes, std::int64_t now) {
  while (!bytes.empty()) {
    const scip::ReplyParser::Result res = parser_.feed(bytes);
    bytes.remove_prefix(res.consumed);
    if (res.event == scip::ReplyParser::Event::kReply) {
      on_reply(parser_.reply(), now);
    } else if (res.event == scip::ReplyParser::Event::kError) {
      ++stats_.framing_errors;
      if (res.error == scip::Error::kBadLineChecksum ||
          res.error == scip::Error::kBadStatusChecksum)
        ++stats_.checksum_errors;
      set_error("SCIP framing: ", scip::to_string(res.error));
    }
    if (state_ == UrgState::disconnected || state_ == UrgState::config_error) return;
  }
}

bool UrgDriver::expected(const scip::Reply& reply) const noexcept {
  if (reply.command != info(state_).command) return false;
  return state_ == UrgState::switching || reply.tag == std::string_view(tag_.data(), tag_size_);
}

void UrgDriver::on_status_error(const scip::Reply& reply) {
  ++stats_.status_errors;
  if (reply.status.kind == scip::StatusKind::kHardwareTrouble) ++stats_.hardware_errors;
  const scip::StatusText t = scip::describe(reply.command, reply.status);
  set_error(t.view());
}

void UrgDriver::refused(const scip::Reply& reply, std::int64_t now) {
  on_status_error(reply);
  resend_or_give_up(now, false);
}

void UrgDriver::on_reply(const scip::Reply& reply, std::int64_t now) {
  if (!expected(reply)) {
    ++stats_.ignored_replies;
    return;
  }
  const scip::Status& st = reply.status;
  const bool ok = st.kind == scip::StatusKind::kOk;
  switch (state_) {
    case UrgState::switching:
      // 1.1's "0", or "0E" from a unit already in 2.0 (it does not know SCIP2.0 as a command).
      if (ok || is_code(st, '0', 'E')) return advance(UrgState::stopping, now);
      return refused(reply, now);
    case UrgState::stopping:
      if (ok) return advance(resyncing_ ? UrgState::entering_time : UrgState::reading_version, now);
      return refused(reply, now);
    case UrgState::reading_version:
      if (!ok) {
        on_status_error(reply);
      } else if (scip::decode_vv(reply, version_) != scip::Error::kNone) {
        ++stats_.decode_errors;
      }
      return advance(UrgState::reading_params, now);
    case UrgState::reading_params:
      return on_params(reply, now);
    case UrgState::reading_status:
      if (!ok) {
        on_status_error(reply);
      } else if (scip::decode_ii(reply, sensor_) != scip::Error::kNone) {
        ++stats_.decode_errors;
      }
      return advance(UrgState::entering_time, now);
    case UrgState::entering_time:
      if (ok_or_already(st)) {
        clock_.begin_sync();
        tm_count_ = 0;
        return advance(UrgState::reading_time, now);
      }
      return refused(reply, now);  // e.g. TM0 while the unit boots
    case UrgState::reading_time: {
      std::uint32_t device_ms = 0;
      if (ok && scip::decode_tm1(reply, device_ms) == scip::Error::kNone) {
        clock_.add_sync_sample(sent_ns_, now, device_ms);
        if (++tm_count_ >= cfg_.tm_samples) return advance(UrgState::leaving_time, now);
        const int tries = tries_;
        advance(UrgState::reading_time, now);
        tries_ = tries;
        return;
      }
      if (ok) {
        ++stats_.decode_errors;
      } else {
        on_status_error(reply);  // 04: time-adjust mode is off (a QT or reset came between)
      }
      state_ = UrgState::entering_time;
      return resend_or_give_up(now, false);
    }
    case UrgState::leaving_time:
      if (ok_or_already(st)) {
        if (clock_.finish_sync()) return advance(UrgState::laser_on, now);
        state_ = UrgState::entering_time;
        return resend_or_give_up(now, false);
      }
      return refused(reply, now);
    case UrgState::laser_on:
      if (ok_or_already(st)) return advance(UrgState::starting, now);
      return refused(reply, now);  // 01: laser malfunction; retried, then reconnected, forever
    case UrgState::starting:
      if (ok || st.kind == scip::StatusKind::kScanData) {
        state_ = UrgState::streaming;
        last_scan_ns_ = now;
        backoff_ns_ = cfg_.serial.min_backoff_ns;
        resyncing_ = false;
        ++stats_.bring_ups;
        if (!ok) on_scan(reply, now);
        return;
      }
      return refused(reply, now);
    case UrgState::streaming:
      return on_scan(reply, now);
    default:
      return;
  }
}

void UrgDriver::on_params(const scip::Reply& reply, std::int64_t now) {
  if (reply.status.kind != scip::StatusKind::kOk) return refused(reply, now);
  scip::SensorParams p;
  const scip::Error e = scip::decode_pp(reply, p);
  if (e != scip::Error::kNone || p.ares <= 0 || p.scan_rpm <= 0) {
    ++stats_.decode_errors;
    set_error("PP: ",
              e != scip::Error::kNone ? scip::to_string(e) : "ARES or SCAN is not positive");
    return resend_or_give_up(now, false);
  }
  params_ = p;
  const auto out_of_range = [&](const char* name, int v) {
    if (v >= p.amin && v <= p.amax) return false;
    set_error("UrgDriverConfig.", name, " ", v,
              " is outside the unit's measurable steps AMIN..AMAX = ", p.amin, "..", p.amax,
              " (PP)");
    return true;
  };
  if (out_of_range("first_step", cfg_.first_step) || out_of_range("last_step", cfg_.last_step)) {
    port_.close();
    parser_.reset();
    state_ = UrgState::config_error;
    return;
  }
  const double step = 60e9 / (static_cast<double>(p.scan_rpm) * p.ares);
  first_step_offset_ns_ = std::llround(cfg_.first_step * step);
  step_ns_ = std::llround(std::max(cfg_.cluster, 1) * step);
  advance(UrgState::reading_status, now);
}

void UrgDriver::on_scan(const scip::Reply& reply, std::int64_t now) {
  switch (reply.status.kind) {
    case scip::StatusKind::kScanData:
      break;
    case scip::StatusKind::kOk:  // a repeated acknowledgement
      ++stats_.ignored_replies;
      return;
    case scip::StatusKind::kResumed:
      ++stats_.resumed;
      set_error(scip::describe(reply.command, reply.status).view());
      return;
    default:
      return on_status_error(reply);
  }
  const scip::Error e = scip::decode_scan(reply, scan_);
  if (e != scip::Error::kNone) {
    ++stats_.decode_errors;
    set_error("MD scan: ", scip::to_string(e));
    return;
  }
  std::int64_t stamp = 0;
  if (!clock_.observe(scan_.timestamp_ms, now, first_step_offset_ns_, stamp)) {
    if (clock_.resync_requested()) {
      ++stats_.clock_resyncs;
      set_error("device clock jumped (a reset?); re-syncing");
      resyncing_ = true;
      advance(UrgState::stopping, now);
    }
    return;
  }
  latest_.stamp_ns = stamp;
  latest_.receive_ns = now;
  latest_.step_ns = step_ns_;
  latest_.device_ms = scan_.timestamp_ms;
  latest_.first_step = scan_.start_step;
  latest_.cluster = std::max(scan_.cluster, 1);
  latest_.count = scan_.count;
  latest_.seq = ++seq_;
  std::copy_n(scan_.range_mm.begin(), scan_.count, latest_.ranges_mm.begin());
  fresh_ = true;
  ++stats_.scans;
  last_scan_ns_ = now;
}

void UrgDriver::check_timers(std::int64_t now) {
  switch (state_) {
    case UrgState::disconnected:
    case UrgState::config_error:
      return;
    case UrgState::streaming:
      if (now - last_scan_ns_ > cfg_.scan_timeout_ns) {
        ++stats_.scan_timeouts;
        set_error("no scan for ", (now - last_scan_ns_) / 1'000'000,
                  " ms while streaming; reconnecting");
        disconnect(now, false, {});
      }
      return;
    default:
      if (now < deadline_ns_) return;
      if (resend_due_) return send(state_, now);
      return resend_or_give_up(now, true);
  }
}

}  // namespace nearfar::drivers::urg
