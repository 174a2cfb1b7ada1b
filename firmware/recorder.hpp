#pragma once
// The recorder: everything the control loop read from its devices, and every command it
// computed, written to a log directory that hal/replay plays back through the same HAL (format:
// hal/replay/log_format.hpp; overview: firmware/RECORDING.md).
//
// Two sides. The loop calls record() on the real-time thread: each call copies the value into a
// slot of a ring that was allocated (frames: images sized from the calibration) at
// construction, and returns at once; no allocation, no I/O, no lock, no wait. A full ring
// drops the value and counts it. A writer thread (the "recorder" row of the thread table:
// SCHED_OTHER, niced) drains the rings into the log, encodes frames as PNG pairs, and makes the
// log durable every sync period, so that a crash or power cut loses only the last moments.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "hal/bumper.hpp"
#include "hal/clock.hpp"
#include "hal/drive_base.hpp"
#include "hal/pose_source.hpp"
#include "hal/range_scanner.hpp"
#include "hal/replay/log_format.hpp"
#include "hal/spsc_ring.hpp"
#include "hal/stereo_camera.hpp"

namespace nearfar::firmware {

struct RecorderConfig {
  std::string dir;                  // created if missing; must not already hold a log
  StereoCalibration calibration;    // of the frames to be recorded; sizes the frame ring
  hal::ScannerMount scanner_mount;  // what the replayed devices will report
  hal::DriveLimits drive_limits;
  std::string description;  // free text for the header: world, robot, seed, version
  // Ring capacities. Each must cover the writer's worst stall (a PNG pair plus a sync) at the
  // stream's rate; frames cost 2 * width * height * 3 bytes per slot.
  std::size_t frame_slots = 8;
  std::size_t scan_slots = 64;
  std::size_t small_slots = 1024;  // odometry, pose, bumper and command rings each
  double sync_period_s = 0.2;      // how often the log is made durable (see RECORDING.md)
  int png_compression = 1;         // zlib level: 1 keeps the encoder ahead of 15 fps VGA
};

struct RecorderStats {
  replay::DropCounts dropped{};  // per replay::Stream: the ring was full
  std::uint64_t dropped_total = 0;
  std::uint64_t rejected_frames = 0;  // not the calibrated size or not 8-bit BGR
  std::uint64_t records_written = 0;  // appended to records.bin (header, drops, end included)
  std::uint64_t frames_written = 0;   // PNG pairs in place
  std::uint64_t bytes_written = 0;    // records.bin size, as written
  std::uint64_t bytes_synced = 0;     // records.bin prefix known to be on disk
  std::uint64_t syncs = 0;
  std::int64_t max_sync_gap_ns = 0;  // longest time between two completed syncs
  std::int64_t max_sync_ns = 0;      // longest sync (PNG fsyncs + records.bin fdatasync)
  bool failed = false;               // an I/O error stopped the writing; see error()
};

class Recorder {
 public:
  // Creates DIR and DIR/frames, writes DIR/calib.yaml and the header record, durably.
  // Throws std::runtime_error naming the path on any failure, or if DIR already holds a log.
  // `clock` is the loop's: each record() reads it (on the loop's thread) to stamp when the
  // firmware had the value, which is when a replay hands it over; the header's start_ns is
  // its now_ns() here.
  Recorder(RecorderConfig config, const hal::Clock& clock);
  ~Recorder();  // stop()s
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // Starts the writer thread. record() may be called before: values wait in the rings.
  void start();
  // Writes everything recorded so far, an end record, and makes it durable; joins the
  // writer. Call it from the thread that calls record(), after its last record(). Idempotent.
  void stop();

  // Real-time side: false when the value was dropped (ring full) or rejected (bad frame).
  bool record(const hal::StereoFrame& frame);
  bool record(const hal::RangeScan& scan);
  bool record(const hal::WheelOdometry& odometry);
  bool record(const hal::PoseEstimate& pose);
  bool record(const hal::BumperState& bumper);
  bool record(const hal::WheelCommand& command);

  RecorderStats stats() const;  // any thread
  std::string error() const;    // the I/O error that stopped the writing, or ""
  const std::string& dir() const { return config_.dir; }
  // Frames waiting for the writer, and the ring's capacity (any thread).
  std::size_t frames_pending() const { return frames_.size(); }
  std::size_t frame_capacity() const { return frames_.capacity(); }

 private:
  struct FrameSlot {
    cv::Mat left, right;
    std::int64_t left_stamp_ns = 0, right_stamp_ns = 0;
    std::uint64_t seq = 0;
    std::int64_t recorded_ns = 0;
  };
  template <class T>
  struct Stamped {
    std::int64_t recorded_ns = 0;
    T value{};
  };
  struct PendingFrame {
    std::int64_t recorded_ns = 0;
    replay::FrameRecord record;
  };

  void run();
  bool drain_once();
  void write_frame(FrameSlot& slot);
  void sync();
  void flush_buffer();
  void finish();
  void fail(const std::string& what);
  replay::DropCounts drop_counts() const;
  template <class... V>
  void append(const V&... v) {
    replay::append_record(buffer_, v...);
    ++buffered_records_;
  }

  RecorderConfig config_;
  const hal::Clock& clock_;
  hal::SpscRing<FrameSlot> frames_;
  hal::SpscRing<Stamped<hal::RangeScan>> scans_;
  hal::SpscRing<Stamped<hal::WheelOdometry>> odometry_;
  hal::SpscRing<Stamped<hal::PoseEstimate>> poses_;
  hal::SpscRing<Stamped<hal::BumperState>> bumper_;
  hal::SpscRing<Stamped<hal::WheelCommand>> commands_;
  std::atomic<std::uint64_t> rejected_frames_{0};

  // Writer-thread state (the constructor and stop() touch it only while no writer runs).
  int records_fd_ = -1, frames_dir_fd_ = -1;
  std::vector<std::uint8_t> buffer_;  // encoded records not yet write()n
  std::size_t buffered_records_ = 0;
  std::vector<PendingFrame> unsynced_;  // PNG pairs in place, not yet fsync()ed
  std::uint64_t next_frame_index_ = 0;
  std::vector<int> png_params_;
  replay::DropCounts drops_logged_{};
  std::int64_t last_sync_done_ns_ = 0;
  bool finished_ = false;

  std::atomic<bool> stop_requested_{false};
  std::thread writer_;

  // Published by the writer for stats().
  std::atomic<std::uint64_t> records_written_{0}, frames_written_{0}, bytes_written_{0},
      bytes_synced_{0}, syncs_{0};
  std::atomic<std::int64_t> max_sync_gap_ns_{0}, max_sync_ns_{0};
  std::atomic<bool> failed_{false};
  mutable std::mutex error_mutex_;  // never taken on the real-time side
  std::string error_;
};

}  // namespace nearfar::firmware
