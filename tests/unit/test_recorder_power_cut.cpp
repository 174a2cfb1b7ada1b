// What a power cut loses: the recorder, on a simulated robot running against the wall clock,
// is copied mid-run as a power cut would leave it, and the copy replays to within a second of
// the last value recorded. Its own file because it is a wall-clock test (label
// "unit-deadline", tests/unit/CMakeLists.txt): an emulator's speed says nothing about the robot's
// syncs.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "firmware/recorder.hpp"
#include "hal/replay/replay_robot.hpp"
#include "replay_test_rig.hpp"

using namespace nearfar;
using namespace nearfar::replay_test;

TEST(Recorder, APowerCutLosesLessThanASecond) {
  TempDir tmp("powercut");
  auto robot = field_robot(/*realtime=*/true);
  firmware::Recorder rec(config_for(*robot, tmp.sub("log")), robot->clock());
  rec.start();
  robot->start();
  const Trace tr = run_loop(rig_of(*robot), 20 * kMs, 3'000 * kMs, &rec);
  const firmware::RecorderStats s = rec.stats();
  // records.bin first: every image its records name is then already in frames/.
  fs::create_directories(tmp.sub("copy"));
  fs::copy_file(tmp.sub("log/records.bin"), tmp.sub("copy/records.bin"));
  fs::copy(tmp.sub("log/frames"), tmp.sub("copy/frames"));
  fs::copy(tmp.sub("copy"), tmp.sub("durable"), fs::copy_options::recursive);
  fs::resize_file(tmp.sub("durable/records.bin"), s.bytes_synced);
  rec.stop();
  robot->stop();

  std::printf(
      "recorder: %llu syncs, longest gap between syncs %.1f ms, longest sync %.1f ms, "
      "%llu dropped\n",
      static_cast<unsigned long long>(s.syncs), s.max_sync_gap_ns / 1e6, s.max_sync_ns / 1e6,
      static_cast<unsigned long long>(s.dropped_total));
  EXPECT_GE(s.syncs, 4u);
  EXPECT_GE(tr.frames.size(), 20u);
  for (const char* copy : {"copy", "durable"}) {
    auto rb = replay::open_replay(tmp.sub(copy));
    const double lost_s = static_cast<double>(tr.last_recorded_ns - rb->last_stamp_ns()) / 1e9;
    std::printf("%s: %s; last record %.3f s before the last one recorded\n", copy,
                rb->info().detail.c_str(), lost_s);
    EXPECT_TRUE(rb->info().truncated);
    EXPECT_LT(lost_s, 1.0) << copy;
    EXPECT_GT(rb->info().records, 100u) << copy;
    const Trace replayed = run_loop(rig_of(*rb), 20 * kMs, 3'000 * kMs, nullptr);
    EXPECT_TRUE(rb->finished());
    EXPECT_GT(replayed.frames.size(), 0u);
  }
}
