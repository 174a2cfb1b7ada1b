// The CiA 402 master and two drive emulators over a real SocketCAN bus (vcan): the same code as
// on the robot and in the simulator, but the frames go through the kernel's CAN stack. Needs
// AF_CAN and $NEARFAR_VCAN (default vcan0): the tests/kernel QEMU guest has both; this
// machine's kernel has neither, so here every test SKIPs visibly. Time is real (the kernel
// delivers the frames), so the assertions are on outcomes, with timeouts that an emulated
// guest meets easily.
#include <gtest/gtest.h>

#include <net/if.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <string>

#include <linux/can.h>

#include "drivers/can/candump_log.hpp"
#include "drivers/can/cia402_drive_emulator.hpp"
#include "drivers/can/cia402_master.hpp"
#include "drivers/can/socketcan.hpp"
#include "vcan_env.hpp"

namespace {

using namespace nearfar::drivers::can;

using nearfar_test::vcan_name;

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// A master, two drives and a listener, each on its own socket, stepped every millisecond.
struct VcanRig {
  SocketCan master_sock{mono_ns}, left_sock{mono_ns}, right_sock{mono_ns}, tap{mono_ns};
  std::unique_ptr<DriveEmulator> left, right;
  std::unique_ptr<Cia402Master> master;
  std::string log_path = ::testing::TempDir() + "/vcan_cia402.log";
  int log_fd = -1;
  std::unique_ptr<LogWriter> log;

  bool open(std::string& why) {
    for (SocketCan* s : {&master_sock, &left_sock, &right_sock, &tap})
      if (!s->open(vcan_name(), &why)) return false;
    const std::int64_t now = mono_ns();
    DriveEmulatorConfig l, r;
    l.node_id = 2;
    r.node_id = 3;
    left = std::make_unique<DriveEmulator>(left_sock, l, now);
    right = std::make_unique<DriveEmulator>(right_sock, r, now);
    MasterConfig mc;
    mc.left = {2, false};
    mc.right = {3, true};
    mc.counts_per_m = 20000;
    // The guest is an emulated CPU: heartbeats are watched with room for its scheduling.
    mc.drive_heartbeat_timeout_ns = 200'000'000;
    mc.drive_consumer_time_ns = 200'000'000;
    mc.sdo_timeout_ns = 200'000'000;
    master = std::make_unique<Cia402Master>(master_sock, mc);
    std::remove(log_path.c_str());
    log_fd = LogWriter::open_append(log_path, &why);
    if (log_fd < 0) return false;
    log = std::make_unique<LogWriter>(log_fd);
    return true;
  }
  ~VcanRig() {
    log.reset();
    if (log_fd >= 0) ::close(log_fd);
  }
  // Steps everyone until `done` or the timeout; true if done.
  bool run_until(const std::function<bool()>& done, std::int64_t timeout_ns) {
    const std::int64_t end = mono_ns() + timeout_ns;
    while (mono_ns() < end) {
      const std::int64_t now = mono_ns();
      left->step(now);
      right->step(now);
      master->step(now);
      Frame f;
      while (tap.receive(f)) log->append(f, vcan_name(), f.stamp_ns);
      if (done()) return true;
      usleep(1000);
    }
    return false;
  }
};

TEST(Cia402OverVcan, BringsUpDrivesAndTurnsTheWheelsThroughTheKernel) {
  REQUIRE_VCAN();
  VcanRig rig;
  std::string why;
  ASSERT_TRUE(rig.open(why)) << why;
  rig.master->start(mono_ns());
  ASSERT_TRUE(
      rig.run_until([&] { return rig.master->state() == MasterState::operational; }, 5'000'000'000))
      << to_string(rig.master->state()) << ": " << rig.master->fault_detail();
  ASSERT_TRUE(rig.master->command(0.5, 0.5));
  // 0.5 m/s at the default 1 m/s^2 ramp: there within a second.
  ASSERT_TRUE(rig.run_until(
      [&] {
        return std::abs(rig.master->speed_mps(Side::left) - 0.5) < 0.01 &&
               std::abs(rig.master->speed_mps(Side::right) - 0.5) < 0.01;
      },
      3'000'000'000));
  // The mirrored right drive turns the other way in its own counts.
  EXPECT_GT(rig.left->velocity_actual(), 9000);
  EXPECT_LT(rig.right->velocity_actual(), -9000);
  EXPECT_GT(rig.master->travel_m(Side::left), 0.0);

  // A drive that goes silent: both stopped, the fault names the node.
  rig.left->go_silent(true);
  ASSERT_TRUE(
      rig.run_until([&] { return rig.master->state() == MasterState::fault; }, 2'000'000'000));
  EXPECT_EQ(rig.master->fault_kind(), FaultKind::heartbeat_lost);
  EXPECT_NE(rig.master->fault_detail().find("2"), std::string_view::npos)
      << rig.master->fault_detail();
  ASSERT_TRUE(rig.run_until([&] { return rig.right->velocity_actual() == 0; }, 2'000'000'000));

  // The traffic log reads back, line by line, as candump -L.
  rig.log->flush();
  std::ifstream in(rig.log_path);
  std::string line;
  int lines = 0, heartbeats = 0;
  while (std::getline(in, line)) {
    LogParseError err;
    const auto e = parse_line(line, &err);
    ASSERT_TRUE(e) << line << ": " << to_string(err);
    ++lines;
    if (e->frame.id == 0x702 || e->frame.id == 0x703) ++heartbeats;
  }
  EXPECT_GT(lines, 100);
  EXPECT_GT(heartbeats, 10);
}

}  // namespace
