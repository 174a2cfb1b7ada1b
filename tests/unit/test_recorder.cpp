// The recorder: it refuses to overwrite a log, drops and counts when its rings are full
// instead of waiting, and never allocates on the real-time side. What a power cut loses is in
// test_recorder_power_cut.cpp (a wall-clock test).
#include <gtest/gtest.h>

#include <atomic>
#include <initializer_list>
#include <string>

#include <opencv2/core.hpp>

#include "firmware/recorder.hpp"
#include "hal/replay/replay_robot.hpp"
#include "replay_test_rig.hpp"

using namespace nearfar;
using namespace nearfar::replay_test;

#if defined(__SANITIZE_ADDRESS__)
// ASan reports every allocation it serves to these hooks: counted on threads that ask.
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*)(const volatile void*,
                                                                  std::size_t),
                                                         void (*)(const volatile void*));
namespace {
thread_local bool t_counting = false;
std::atomic<int> g_allocations{0};
void on_malloc(const volatile void*, std::size_t) {
  if (t_counting) ++g_allocations;
}
void on_free(const volatile void*) {}
}  // namespace
#endif

TEST(Recorder, RefusesAnExistingLogAndAnUnwritableDirectory) {
  TempDir tmp("refuse");
  auto robot = field_robot();
  { firmware::Recorder first(config_for(*robot, tmp.sub("log")), robot->clock()); }
  try {
    firmware::Recorder again(config_for(*robot, tmp.sub("log")), robot->clock());
    ADD_FAILURE() << "recorded over an existing log";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("already holds a log"), std::string::npos) << e.what();
  }
  EXPECT_THROW(firmware::Recorder(config_for(*robot, "/proc/nearfar_no_such_log"), robot->clock()),
               std::runtime_error);
  // A log stopped without any records is still a clean, empty log.
  auto rb = replay::open_replay(tmp.sub("log"));
  EXPECT_FALSE(rb->info().truncated);
  EXPECT_TRUE(rb->finished());
}

TEST(Recorder, FullRingsDropAndCountInsteadOfWaiting) {
  TempDir tmp("drops");
  auto robot = field_robot();
  firmware::RecorderConfig rc = config_for(*robot, tmp.sub("log"));
  rc.frame_slots = 1;
  rc.small_slots = 2;
  firmware::Recorder rec(rc, robot->clock());
  // The writer has not started: as slow as a writer gets. Each ring takes its capacity.
  hal::StereoFrame f;
  robot->camera().prepare(f);
  f.left.setTo(cv::Scalar(10, 20, 30));
  f.right.setTo(cv::Scalar(40, 50, 60));
  int accepted = 0;
  for (int i = 0; i < 3; ++i) accepted += rec.record(f);
  for (int i = 0; i < 5; ++i) accepted += rec.record(hal::WheelOdometry{i, 0, 0, 0, 0, 0});
  for (int i = 0; i < 4; ++i) accepted += rec.record(hal::WheelCommand{0.1 * i, 0, i});
  EXPECT_EQ(accepted, 1 + 2 + 2);
  hal::StereoFrame small;
  small.left.create(60, 80, CV_8UC3);
  small.right.create(60, 80, CV_8UC3);
  EXPECT_FALSE(rec.record(small));  // would need an allocation: rejected, not dropped
  const firmware::RecorderStats s = rec.stats();
  EXPECT_EQ(s.dropped[replay::kFrames], 2u);
  EXPECT_EQ(s.dropped[replay::kOdometry], 3u);
  EXPECT_EQ(s.dropped[replay::kCommands], 2u);
  EXPECT_EQ(s.dropped_total, 7u);
  EXPECT_EQ(s.rejected_frames, 1u);
  rec.start();
  // A burst into the one-slot frame ring while the writer encodes PNGs: what does not fit is
  // dropped at once, and every pair that was accepted is in the log.
  int burst_accepted = 0;
  for (int i = 0; i < 50; ++i) burst_accepted += rec.record(f);
  rec.stop();
  const firmware::RecorderStats end = rec.stats();
  EXPECT_EQ(static_cast<std::uint64_t>(burst_accepted) + end.dropped[replay::kFrames], 52u);
  EXPECT_GT(end.dropped[replay::kFrames], 2u);
  EXPECT_EQ(end.frames_written, 1u + burst_accepted);

  auto rb = replay::open_replay(rc.dir);
  EXPECT_FALSE(rb->info().truncated) << rb->info().detail;
  EXPECT_EQ(rb->info().recorder_drops, end.dropped_total);
  EXPECT_EQ(rb->recorded_commands().size(), 2u);
  EXPECT_EQ(rb->recorded_commands()[1].left_mps, 0.1);
  ASSERT_TRUE(rb->camera().activate());
  hal::StereoFrame out;
  rb->camera().prepare(out);
  ASSERT_TRUE(rb->camera().read_latest(out));  // all stamped at t = 0: there at once
  EXPECT_EQ(cv::norm(out.left, f.left, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(out.right, f.right, cv::NORM_INF), 0.0);
}

// Power loss: copy the log while the writer runs, never calling stop(). Both what the disk
// must hold (records.bin cut to the last fdatasync) and what happened to be written replay,
// and the last record they hold is less than a second older than the last one recorded.
// The real-time side of both backends: record() copies into preallocated slots; a replayed
// device's read_latest() and command() touch only buffers sized at open.
TEST(Recorder, RecordAndReplayedReadsNeverAllocate) {
#if !defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "counts allocations through AddressSanitizer's hooks (the dev preset)";
#else
  static const int installed = __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
  ASSERT_NE(installed, 0);
  TempDir tmp("allocs");
  auto robot = field_robot();
  firmware::Recorder rec(config_for(*robot, tmp.sub("log")), robot->clock());
  rec.start();
  for (hal::Device* dev : std::initializer_list<hal::Device*>{
           &robot->camera(), &robot->laser(), &robot->drive(), &robot->pose(), &robot->bumper()})
    ASSERT_TRUE(dev->activate());
  hal::StereoFrame frame;
  robot->camera().prepare(frame);
  hal::RangeScan scan;
  hal::WheelOdometry odo;
  hal::PoseEstimate pose;
  hal::BumperState bump;
  int frames = 0;
  for (std::int64_t t = 50 * kMs; t <= 1000 * kMs; t += 50 * kMs) {
    robot->clock().sleep_until(t);
    const bool f = robot->camera().read_latest(frame);
    robot->laser().read_latest(scan);
    robot->drive().read_latest(odo);
    robot->pose().read_latest(pose);
    robot->bumper().read_latest(bump);
    t_counting = true;
    if (f) frames += rec.record(frame);
    rec.record(scan);
    rec.record(odo);
    rec.record(pose);
    rec.record(bump);
    rec.record(hal::WheelCommand{0.1, 0.1, t});
    t_counting = false;
  }
  rec.stop();
  EXPECT_GE(frames, 10);
  EXPECT_EQ(g_allocations.load(), 0);

  auto rb = replay::open_replay(tmp.sub("log"));
  for (hal::Device* dev : std::initializer_list<hal::Device*>{
           &rb->camera(), &rb->laser(), &rb->drive(), &rb->pose(), &rb->bumper()})
    ASSERT_TRUE(dev->activate());
  rb->camera().prepare(frame);
  int replayed = 0;
  for (std::int64_t t = 50 * kMs; t <= 1000 * kMs; t += 50 * kMs) {
    rb->clock().sleep_until(t);  // the world advancing: decoding PNGs allocates, as rendering does
    t_counting = true;
    replayed += rb->camera().read_latest(frame);
    rb->laser().read_latest(scan);
    rb->drive().read_latest(odo);
    rb->pose().read_latest(pose);
    rb->bumper().read_latest(bump);
    rb->drive().command(hal::WheelCommand{0.1, 0.1, t});
    t_counting = false;
  }
  EXPECT_EQ(replayed, frames);
  EXPECT_EQ(g_allocations.load(), 0);
#endif
}
