#include "firmware/shell/shell_reports.hpp"

#include <cmath>
#include <cstdarg>
#include <cstdio>

namespace nearfar::firmware::shell {
namespace {

void add(std::string& out, const char* fmt, ...) __attribute__((format(printf, 2, 3)));
void add(std::string& out, const char* fmt, ...) {
  char line[512];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  out += line;
}

unsigned long long ull(std::uint64_t v) {
  return static_cast<unsigned long long>(v);
}

std::string_view drive_state_name(hal::DriveState s) {
  switch (s) {
    case hal::DriveState::disabled:
      return "disabled";
    case hal::DriveState::enabled:
      return "enabled";
    case hal::DriveState::quick_stop:
      return "quick-stopped";
    case hal::DriveState::fault:
      return "FAULT";
  }
  return "?";
}

std::string_view mode_name(NearMode m) {
  switch (m) {
    case NearMode::vision:
      return "fast";
    case NearMode::fused:
      return "fused";
    case NearMode::laser:
      return "laser";
  }
  return "?";
}

const char* text(const std::array<char, 16>& a) {
  return a.data();
}

}  // namespace

std::string status_text(const OperatorView& v, const StatusContext& c) {
  std::string out;
  add(out, "nearfard %s, hal %s, mode %s, loop time %.1f s\n", c.version.c_str(), c.hal.c_str(),
      std::string(mode_name(v.mode)).c_str(), static_cast<double>(v.now_ns) * 1e-9);
  add(out, "autonomy: %s (%s); drives %s; command L %+.2f R %+.2f m/s; measured %+.2f m/s\n",
      std::string(to_string(v.autonomy)).c_str(), v.autonomy_why.data(),
      std::string(drive_state_name(v.drive_state)).c_str(), v.command.left_mps, v.command.right_mps,
      v.measured_speed_mps);
  const CoarseLatency& total = v.latency.back();
  add(out,
      "loop: %llu frames at %.1f Hz; capture-to-command p50 %.1f p99 %.1f max %.1f ms; "
      "%llu deadline misses\n",
      ull(v.frames), v.loop_hz, total.p50_ms, total.p99_ms, total.max_ms, ull(v.deadline_misses));
  add(out,
      "stops: %llu commanded (stale camera %llu, pose %llu, laser %llu; supervisor %llu); "
      "%llu blocked frames\n",
      ull(v.stops_commanded), ull(v.stale_camera), ull(v.stale_pose), ull(v.stale_laser),
      ull(v.supervisor_stops), ull(v.blocked));
  if (v.estops > 0)
    add(out,
        "estop: %llu; the last stopped the loop %.1f ms after the request (%.2f cycles of %.1f "
        "ms)\n",
        ull(v.estops), v.estop_reaction_ms,
        v.cycle_wall_ms > 0 ? v.estop_reaction_ms / v.cycle_wall_ms : 0.0, v.cycle_wall_ms);
  add(out, "pose: x %.2f y %.2f yaw %.1f deg (%s); goal %.1f, %.1f: %.1f m away\n", v.pose.x,
      v.pose.y, v.pose.yaw * 180.0 / M_PI, v.pose_ok ? "fresh" : "STALE", v.goal.x, v.goal.y,
      std::hypot(v.goal.x - v.pose.x, v.goal.y - v.pose.y));
  if (v.alloc_counting)
    add(out, "heap allocations on the loop thread since warm-up: %llu\n",
        ull(v.heap_allocations_after_warmup));
  add(out, "recording: %s\n", c.recording.c_str());
  out += "devices:\n";
  int faults = 0;
  for (const DeviceView& d : v.devices) {
    if (d.name[0] == '\0') continue;
    const hal::DeviceStatus& s = d.status;
    add(out, "  %-8s %-12s errors %-6llu %s", text(d.name),
        std::string(to_string(s.health)).c_str(), ull(s.errors), s.detail.data());
    if (s.fault_code != 0) add(out, " (code 0x%04x)", s.fault_code);
    out += "\n";
    if (s.health == hal::Health::fault) ++faults;
  }
  add(out, "faults: %s\n", faults == 0 ? "none" : (std::to_string(faults) + " device(s)").c_str());
  return out;
}

std::string latency_text(const OperatorView& v) {
  std::string out = "loop stages (wall ms per frame; counts per bin):\n";
  add(out, "  %-9s %6s %6s %6s |", "stage", "p50", "p99", "max");
  double lo = 0;
  for (const double edge : kCoarseEdgesMs) {
    char bin[64];
    std::snprintf(bin, sizeof bin, "%g-%g", lo, edge);
    add(out, " %7s", bin);
    lo = edge;
  }
  add(out, " %7s\n", (">" + std::to_string(static_cast<int>(lo))).c_str());
  for (std::size_t s = 0; s < v.latency.size(); ++s) {
    const CoarseLatency& l = v.latency[s];
    const std::string name =
        s < kStageNames.size() ? std::string(kStageNames[s]) : std::string("TOTAL");
    add(out, "  %-9s %6.1f %6.1f %6.1f |", name.c_str(), l.p50_ms, l.p99_ms, l.max_ms);
    for (const std::uint64_t n : l.counts) add(out, " %7llu", ull(n));
    out += "\n";
  }
  add(out, "  (TOTAL = capture to command on the loop's clock) deadline misses: %llu\n",
      ull(v.deadline_misses));
  return out;
}

std::string sensors_text(const OperatorView& v, const std::string& driver_counters) {
  std::string out;
  const hal::DeviceStatus& cam = v.devices[0].status;
  add(out, "camera: %s, %.1f fps, pair skew %.2f ms (max %.2f), %llu dropped frames, %llu errors\n",
      std::string(to_string(cam.health)).c_str(), v.camera_fps, v.pair_skew_ms, v.pair_skew_max_ms,
      ull(v.camera_seq_gaps), ull(cam.errors));
  const hal::DeviceStatus& las = v.devices[1].status;
  add(out, "laser:  %s, %.1f scans/s, %llu scans, %llu errors%s%s%s\n",
      std::string(to_string(las.health)).c_str(), v.laser_hz, ull(v.laser_scans), ull(las.errors),
      v.laser_in_use ? "" : " (not used in this mode)", las.detail[0] ? "; " : "",
      las.detail.data());
  const hal::DeviceStatus& drv = v.devices[2].status;
  add(out, "drive:  %s, %s, %llu errors%s%s", std::string(to_string(drv.health)).c_str(),
      std::string(drive_state_name(v.drive_state)).c_str(), ull(drv.errors),
      drv.detail[0] ? "; " : "", drv.detail.data());
  if (drv.fault_code != 0) add(out, " (code 0x%04x)", drv.fault_code);
  out += "\n";
  if (!driver_counters.empty()) out += driver_counters;
  return out;
}

std::string farod_text(const OperatorView& v) {
  const FarodView& f = v.farod;
  if (!f.running)
    return "FAR-OD: not running (mode " + std::string(mode_name(v.mode)) +
           ": FAST-OD only; --mode far or far-trained runs it)\n";
  const FarodStatus& s = f.status;
  std::string out;
  add(out, "FAR-OD (%s)%s: %llu frames at %.2f Hz, last compute %.0f ms\n",
      std::string(to_string(f.mode)).c_str(), s.failed ? " FAILED" : "", ull(s.frames), s.hz,
      s.last_ms);
  const FarOdConfusion& c = s.confusion;
  add(out, "error rate (held-out windows): last %.1f%%, pooled %.1f%% of %ld\n",
      100.0 * s.error_rate, 100.0 * s.error_rate_mean, confusion_total(c));
  add(out, "held out as ground/obstacle/blocked: %s\n", confusion_text(c).c_str());
  add(out, "training ring: ground %d, obstacle %d, blocked %d of %d per class\n", s.ring[0],
      s.ring[1], s.ring[2], s.ring_capacity);
  if (f.far_age_ms < 0)
    add(out, "far map: none yet\n");
  else
    add(out, "far map: %.0f ms old, %s\n", f.far_age_ms,
        f.far_used ? "merged into the plan" : "too old: dropped");
  add(out,
      "frames: %llu offered, %llu overwritten before the worker took them; %llu with a "
      "stale far map\n",
      ull(f.offered), ull(f.overwritten), ull(f.stale_frames));
  return out;
}

}  // namespace nearfar::firmware::shell
