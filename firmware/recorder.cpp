#include "firmware/recorder.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>

#include "firmware/rt/threads.hpp"
#include "hal/clock.hpp"

namespace nearfar::firmware {
namespace {

constexpr std::size_t kFlushBytes = 64 * 1024;  // write() in chunks this size between syncs

const RecorderConfig& checked(const RecorderConfig& c) {
  auto bad = [&](const std::string& what) {
    throw std::invalid_argument("recorder (" + c.dir + "): " + what);
  };
  if (c.dir.empty()) bad("no log directory given");
  if (c.calibration.width <= 0 || c.calibration.height <= 0) bad("calibration has no image size");
  if (c.frame_slots == 0 || c.scan_slots == 0 || c.small_slots == 0) bad("ring sizes must be > 0");
  if (!(c.sync_period_s > 0) || !(c.sync_period_s <= 10)) bad("sync_period_s must be in (0, 10]");
  if (c.png_compression < 0 || c.png_compression > 9) bad("png_compression must be in 0..9");
  return c;
}

std::string errno_text(const std::string& what) {
  return what + ": " + std::strerror(errno);
}

bool write_all(int fd, const std::uint8_t* p, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}

void fsync_path(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error(errno_text(path + ": open"));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  errno = err;
  if (rc != 0) throw std::runtime_error(errno_text(path + ": fsync"));
}

}  // namespace

Recorder::Recorder(RecorderConfig config, const hal::Clock& clock)
    : config_(checked(config)),
      clock_(clock),
      frames_(config_.frame_slots),
      scans_(config_.scan_slots),
      odometry_(config_.small_slots),
      poses_(config_.small_slots),
      bumper_(config_.small_slots),
      commands_(config_.small_slots) {
  const int w = config_.calibration.width, h = config_.calibration.height;
  // Touched now, so that the loop's first copies do not take the page faults.
  frames_.prepare([&](FrameSlot& s) {
    s.left.create(h, w, CV_8UC3);
    s.right.create(h, w, CV_8UC3);
    s.left.setTo(cv::Scalar::all(0));
    s.right.setTo(cv::Scalar::all(0));
  });
  buffer_.reserve(2 * kFlushBytes);
  unsynced_.reserve(256);
  png_params_ = {cv::IMWRITE_PNG_COMPRESSION, config_.png_compression};

  namespace fs = std::filesystem;
  const std::string& dir = config_.dir;
  std::error_code ec;
  fs::create_directories(dir + "/frames", ec);
  if (ec) throw std::runtime_error(dir + ": cannot create the log directory: " + ec.message());
  const std::string records = dir + "/records.bin";
  records_fd_ = ::open(records.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (records_fd_ < 0) {
    if (errno == EEXIST)
      throw std::runtime_error(dir +
                               ": already holds a log (records.bin); record into a new "
                               "directory");
    throw std::runtime_error(errno_text(records + ": cannot create"));
  }
  try {
    frames_dir_fd_ = ::open((dir + "/frames").c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (frames_dir_fd_ < 0) throw std::runtime_error(errno_text(dir + "/frames: open"));
    write_calibration(config_.calibration, dir + "/calib.yaml");
    replay::LogHeader header;
    header.start_ns = clock_.now_ns();
    header.calibration = config_.calibration;
    header.scanner_mount = config_.scanner_mount;
    header.drive_limits = config_.drive_limits;
    header.description = config_.description;
    append(header);
    flush_buffer();
    if (failed_ || ::fdatasync(records_fd_) != 0)
      throw std::runtime_error(records + ": cannot write the header record");
    bytes_synced_ = bytes_written_.load();
    fsync_path(dir + "/calib.yaml", O_RDONLY);
    fsync_path(dir, O_RDONLY | O_DIRECTORY);  // records.bin, calib.yaml and frames/ exist
  } catch (...) {
    if (frames_dir_fd_ >= 0) ::close(frames_dir_fd_);
    ::close(records_fd_);
    throw;
  }
}

Recorder::~Recorder() {
  stop();
}

void Recorder::start() {
  if (writer_.joinable() || finished_) return;
  writer_ = std::thread([this] { run(); });
}

void Recorder::stop() {
  if (writer_.joinable()) {
    stop_requested_.store(true, std::memory_order_release);
    writer_.join();
  } else {
    finish();  // never started (or already stopped: finish() is idempotent)
  }
}

bool Recorder::record(const hal::StereoFrame& f) {
  const int w = config_.calibration.width, h = config_.calibration.height;
  // A copy into a slot of another size would allocate: refuse it instead.
  if (f.left.cols != w || f.left.rows != h || f.left.type() != CV_8UC3 || f.right.cols != w ||
      f.right.rows != h || f.right.type() != CV_8UC3) {
    rejected_frames_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  return frames_.try_push([&](FrameSlot& s) {
    f.left.copyTo(s.left);
    f.right.copyTo(s.right);
    s.left_stamp_ns = f.left_stamp_ns;
    s.right_stamp_ns = f.right_stamp_ns;
    s.seq = f.seq;
    s.recorded_ns = clock_.now_ns();
  });
}

bool Recorder::record(const hal::RangeScan& s) {
  return scans_.try_push([&](Stamped<hal::RangeScan>& slot) {
    slot.recorded_ns = clock_.now_ns();
    slot.value = s;
  });
}
bool Recorder::record(const hal::WheelOdometry& o) {
  return odometry_.try_push([&](Stamped<hal::WheelOdometry>& slot) {
    slot.recorded_ns = clock_.now_ns();
    slot.value = o;
  });
}
bool Recorder::record(const hal::PoseEstimate& p) {
  return poses_.try_push([&](Stamped<hal::PoseEstimate>& slot) {
    slot.recorded_ns = clock_.now_ns();
    slot.value = p;
  });
}
bool Recorder::record(const hal::BumperState& b) {
  return bumper_.try_push([&](Stamped<hal::BumperState>& slot) {
    slot.recorded_ns = clock_.now_ns();
    slot.value = b;
  });
}
bool Recorder::record(const hal::WheelCommand& c) {
  return commands_.try_push([&](Stamped<hal::WheelCommand>& slot) {
    slot.recorded_ns = clock_.now_ns();
    slot.value = c;
  });
}

replay::DropCounts Recorder::drop_counts() const {
  return {frames_.dropped(), scans_.dropped(),  odometry_.dropped(),
          poses_.dropped(),  bumper_.dropped(), commands_.dropped()};
}

RecorderStats Recorder::stats() const {
  RecorderStats s;
  s.dropped = drop_counts();
  for (std::uint64_t d : s.dropped) s.dropped_total += d;
  s.rejected_frames = rejected_frames_.load();
  s.records_written = records_written_.load();
  s.frames_written = frames_written_.load();
  s.bytes_written = bytes_written_.load();
  s.bytes_synced = bytes_synced_.load();
  s.syncs = syncs_.load();
  s.max_sync_gap_ns = max_sync_gap_ns_.load();
  s.max_sync_ns = max_sync_ns_.load();
  s.failed = failed_.load();
  return s;
}

std::string Recorder::error() const {
  std::lock_guard<std::mutex> lock(error_mutex_);
  return error_;
}

void Recorder::fail(const std::string& what) {
  std::lock_guard<std::mutex> lock(error_mutex_);
  if (error_.empty()) error_ = what;
  failed_ = true;
}

void Recorder::run() {
  rt::apply_thread_spec("recorder");
  const auto period = static_cast<std::int64_t>(std::llround(config_.sync_period_s * 1e9));
  last_sync_done_ns_ = hal::wall_ns();
  while (!stop_requested_.load(std::memory_order_acquire)) {
    bool any = false;
    // Drain, but never past the sync deadline: durability beats catching up.
    while (hal::wall_ns() - last_sync_done_ns_ < period && drain_once()) any = true;
    if (hal::wall_ns() - last_sync_done_ns_ >= period) sync();
    if (!any) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  finish();
}

// One value from each ring, so that a burst on one stream does not starve the others.
bool Recorder::drain_once() {
  bool any = false;
  auto add = [&](const auto& slot) {
    if (!failed_) append(slot.recorded_ns, slot.value);
  };
  any |= frames_.try_pop([&](FrameSlot& s) { write_frame(s); });
  any |= scans_.try_pop(add);
  any |= odometry_.try_pop(add);
  any |= poses_.try_pop(add);
  any |= bumper_.try_pop(add);
  any |= commands_.try_pop(add);
  if (buffer_.size() >= kFlushBytes) flush_buffer();
  return any;
}

// The pair is written under temporary names and renamed into place, and its record is
// appended only once both files are on disk (sync()), so a record never names a partial image.
void Recorder::write_frame(FrameSlot& s) {
  if (failed_) return;
  const std::uint64_t index = next_frame_index_++;
  for (bool left : {true, false}) {
    const std::string final_path = config_.dir + "/" + replay::frame_file(index, left);
    const std::string tmp = final_path.substr(0, final_path.size() - 4) + ".tmp.png";
    bool ok = false;
    try {
      ok = cv::imwrite(tmp, left ? s.left : s.right, png_params_);
    } catch (const cv::Exception& e) {
      fail(tmp + ": " + e.what());
      return;
    }
    if (!ok) return fail(tmp + ": cannot write PNG");
    if (std::rename(tmp.c_str(), final_path.c_str()) != 0)
      return fail(errno_text(final_path + ": rename"));
  }
  unsynced_.push_back({s.recorded_ns, {s.seq, s.left_stamp_ns, s.right_stamp_ns, index}});
  frames_written_.fetch_add(1);
}

void Recorder::flush_buffer() {
  if (buffer_.empty()) return;
  if (!failed_) {
    if (write_all(records_fd_, buffer_.data(), buffer_.size())) {
      bytes_written_.fetch_add(buffer_.size());
      records_written_.fetch_add(buffered_records_);
    } else {
      fail(errno_text(config_.dir + "/records.bin: write"));
    }
  }
  buffer_.clear();
  buffered_records_ = 0;
}

void Recorder::sync() {
  const std::int64_t t0 = hal::wall_ns();
  if (!failed_) {
    // Images first: their records follow only once the images (and their names) are durable.
    if (!unsynced_.empty()) {
      try {
        for (const PendingFrame& f : unsynced_)
          for (bool left : {true, false})
            fsync_path(config_.dir + "/" + replay::frame_file(f.record.index, left), O_RDONLY);
        if (::fsync(frames_dir_fd_) != 0)
          throw std::runtime_error(errno_text(config_.dir + "/frames: fsync"));
        for (const PendingFrame& f : unsynced_) append(f.recorded_ns, f.record);
      } catch (const std::exception& e) {
        fail(e.what());
      }
      unsynced_.clear();
    }
    const replay::DropCounts drops = drop_counts();
    if (drops != drops_logged_) {
      append(drops);
      drops_logged_ = drops;
    }
  }
  flush_buffer();
  if (!failed_ && bytes_written_.load() != bytes_synced_.load()) {
    if (::fdatasync(records_fd_) == 0) {
      bytes_synced_ = bytes_written_.load();
    } else {
      fail(errno_text(config_.dir + "/records.bin: fdatasync"));
    }
  }
  const std::int64_t t1 = hal::wall_ns();
  max_sync_ns_ = std::max(max_sync_ns_.load(), t1 - t0);
  if (last_sync_done_ns_ > 0)  // 0: stop() without start(), no cadence to measure
    max_sync_gap_ns_ = std::max(max_sync_gap_ns_.load(), t1 - last_sync_done_ns_);
  last_sync_done_ns_ = t1;
  syncs_.fetch_add(1);
}

void Recorder::finish() {
  if (finished_) return;
  finished_ = true;
  while (drain_once()) {
  }
  sync();
  if (!failed_) {
    replay::append_end_record(buffer_);
    ++buffered_records_;
  }
  sync();
  ::close(frames_dir_fd_);
  ::close(records_fd_);
  frames_dir_fd_ = records_fd_ = -1;
}

}  // namespace nearfar::firmware
