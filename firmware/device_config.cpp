#include "firmware/device_config.hpp"

#include "firmware/config_fields.hpp"

namespace nearfar::firmware {

void parse_device_config(const yaml::Node& devices, DeviceConfig& out) {
  devices.expect_keys({"laser", "drive", "camera"});
  if (const yaml::Node* n = devices.find("laser")) {
    LaserDeviceConfig& c = out.laser;
    n->expect_keys({"path", "baud", "first_step", "last_step", "cluster", "range_max_m",
                    "reply_timeout_ms", "scan_timeout_ms"});
    text(*n, "path", c.path);
    integer(*n, "baud", c.baud, 1200, 4'000'000);
    integer(*n, "first_step", c.first_step, 0, 1080);
    integer(*n, "last_step", c.last_step, 0, 1080);
    integer(*n, "cluster", c.cluster, 1, 99);
    num(*n, "range_max_m", c.range_max_m, 0.1, 60.0);
    milliseconds(*n, "reply_timeout_ms", c.reply_timeout_ns, 10, 10'000);
    milliseconds(*n, "scan_timeout_ms", c.scan_timeout_ns, 150, 10'000);
    if (c.first_step > c.last_step)
      n->fail("first_step " + std::to_string(c.first_step) + " is after last_step " +
              std::to_string(c.last_step));
  }
  if (const yaml::Node* n = devices.find("drive")) {
    DriveDeviceConfig& c = out.drive;
    n->expect_keys({"interface", "master_node_id", "left_node_id", "right_node_id",
                    "right_inverted", "counts_per_m", "cycle_ms", "bitrate", "restart_ms",
                    "heartbeat_ms", "heartbeat_timeout_ms", "sdo_timeout_ms"});
    text(*n, "interface", c.interface);
    integer(*n, "master_node_id", c.master_node_id, 1, 127);
    integer(*n, "left_node_id", c.left_node_id, 1, 127);
    integer(*n, "right_node_id", c.right_node_id, 1, 127);
    flag(*n, "right_inverted", c.right_inverted);
    num(*n, "counts_per_m", c.counts_per_m, 1.0, 1e9);
    milliseconds(*n, "cycle_ms", c.cycle_ns, 1, 100);
    double bitrate = static_cast<double>(c.bitrate);
    num(*n, "bitrate", bitrate, 10'000, 1'000'000);
    c.bitrate = static_cast<std::int64_t>(bitrate);
    milliseconds(*n, "restart_ms", c.restart_ns, 0, 10'000);
    milliseconds(*n, "heartbeat_ms", c.heartbeat_ns, 1, 1000);
    milliseconds(*n, "heartbeat_timeout_ms", c.heartbeat_timeout_ns, 2, 10'000);
    milliseconds(*n, "sdo_timeout_ms", c.sdo_timeout_ns, 1, 10'000);
    if (c.heartbeat_timeout_ns < 2 * c.heartbeat_ns)
      n->fail("heartbeat_timeout_ms must be at least twice heartbeat_ms");
    if (c.left_node_id == c.right_node_id || c.left_node_id == c.master_node_id ||
        c.right_node_id == c.master_node_id)
      n->fail("master_node_id, left_node_id and right_node_id must differ");
  }
  if (const yaml::Node* n = devices.find("camera")) {
    CameraDeviceConfig& c = out.camera;
    n->expect_keys({"left", "right", "width", "height", "fps", "max_skew_ms", "calibration"});
    text(*n, "left", c.left);
    if (const yaml::Node* r = n->find("right"); r && !r->is_null()) c.right = r->as_string();
    integer(*n, "width", c.width, 64, 4096);
    integer(*n, "height", c.height, 48, 4096);
    integer(*n, "fps", c.fps, 1, 120);
    milliseconds(*n, "max_skew_ms", c.max_skew_ns, 0, 1000);
    if (const yaml::Node* k = n->find("calibration"); k && !k->is_null())
      c.calibration = k->as_string();  // "" is allowed here; --hal linux requires it
  }
}

}  // namespace nearfar::firmware
