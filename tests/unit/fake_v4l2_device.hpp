#pragma once
// A V4L2 capture device in memory, behind the driver's Io, that keeps the rules real drivers
// (videobuf2) keep and fails the way they fail: S_FMT adjusts to what it supports; buffers
// belong to the descriptor that requested them and die with it; QBUF of a buffer that was not
// requested on this descriptor, or is queued already, is EINVAL; REQBUFS while buffers are
// mapped or streaming is EBUSY; DQBUF without a filled buffer is EAGAIN; once unplugged every
// call on an old descriptor is ENODEV and the node is gone (ENOENT) until replug(). So a driver
// that skips a step of the recovery (munmap, close, REQBUFS, ...) fails here as on a robot.
//
// The test plays the camera: deliver() fills the oldest queued buffer with a known pattern,
// the sequence number and the stamp it is given. Nothing here waits: poll() reports at once.
// deliver(), poll() and the streaming ioctls do not allocate.
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "drivers/v4l2/v4l2_io.hpp"

namespace nearfar::test {

class FakeDevice : public drivers::v4l2::Io {
 public:
  struct Options {
    std::string path = "/dev/video0";
    std::uint32_t caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
    std::vector<std::uint32_t> fourccs = {V4L2_PIX_FMT_BGR24, V4L2_PIX_FMT_GREY};  // [0]: default
    std::vector<std::pair<std::uint32_t, std::uint32_t>> sizes = {{640, 360}};
    std::uint32_t row_padding = 0;  // bytes after each line (bytesperline > the line)
    std::uint32_t max_buffers = 8;
    int fd_base = 100;      // descriptors are fd_base, fd_base + 1, ...
    std::uint8_t salt = 0;  // shifts the pattern, to tell two devices apart
  };
  static constexpr std::uint32_t kStampFlags =
      V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
  static constexpr int kFdRange = 1000;

  explicit FakeDevice(Options o) : o_(std::move(o)) {
    bufs_.reserve(o_.max_buffers);
    maps_.reserve(64);
    set_format(o_.fourccs.at(0), o_.sizes.at(0).first, o_.sizes.at(0).second);
  }

  // Sample c (0 for grey/luma, 0..2 for B, G, R) of pixel (x, y) of frame `seq`.
  static std::uint8_t pattern(std::uint32_t seq, int x, int y, int c, std::uint8_t salt = 0) {
    return static_cast<std::uint8_t>(x * 3 + y * 5 + static_cast<int>(seq) * 7 + c * 50 +
                                     salt * 91);
  }
  std::uint8_t sample(std::uint32_t seq, int x, int y, int c) const {
    return pattern(seq, x, y, c, o_.salt);
  }

  // --- the camera, played by the test ---------------------------------------------------
  // Fills the oldest queued buffer with frame `seq`; false when none is queued (a real driver
  // then loses the frame, and its sequence number, likewise). bytesused 0: a whole frame.
  bool deliver(std::uint32_t seq, std::int64_t stamp_ns, std::uint32_t flags = kStampFlags,
               std::uint32_t bytesused = 0) {
    if (gone_ || !streaming_) return false;
    Buf* b = nullptr;
    for (Buf& c : bufs_)
      if (c.state == Buf::queued && (!b || c.order < b->order)) b = &c;
    if (!b) return false;
    fill(blocks_[b->block].data(), seq);
    b->state = Buf::done;
    b->order = ++order_;
    b->sequence = seq;
    b->flags = flags;
    b->stamp_ns = stamp_ns;
    b->bytesused = bytesused != 0 ? bytesused : fmt_.sizeimage;
    return true;
  }
  void unplug(bool poll_reports_error) {
    gone_ = true;
    poll_error_ = poll_reports_error;
    streaming_ = false;
  }
  // The device enumerates afresh: none of the old descriptors' state survives.
  void replug() {
    gone_ = false;
    ++epoch_;
    streaming_ = false;
    bufs_.clear();
    owner_ = -1;
    set_format(o_.fourccs.at(0), o_.sizes.at(0).first, o_.sizes.at(0).second);
  }
  int streamon_errno = 0;  // the next STREAMON fails with it (once)
  int eintr_polls = 0;     // the next polls fail with EINTR
  int spurious_ready = 0;  // the next polls report POLLIN with nothing filled

  // --- what the test observes -------------------------------------------------------------
  int opens = 0, closes = 0, reqbufs_calls = 0, streamon_calls = 0, streamoff_calls = 0;
  int qbuf_failures = 0, last_open_flags = 0, last_poll_timeout_ms = -1;
  std::uint32_t parm_numerator = 0, parm_denominator = 0;
  const v4l2_pix_format& format() const { return fmt_; }
  bool streaming() const { return streaming_; }
  int buffers() const { return static_cast<int>(bufs_.size()); }
  int queued() const {
    int n = 0;
    for (const Buf& b : bufs_) n += b.state == Buf::queued;
    return n;
  }
  int live_mappings() const { return static_cast<int>(maps_.size()); }
  int open_fds() const {
    int n = 0;
    for (const Fd& f : fds_) n += f.open;
    return n;
  }
  const std::string& path() const { return o_.path; }
  bool owns_fd(int fd) const { return fd >= o_.fd_base && fd < o_.fd_base + kFdRange; }
  bool owns_mapping(const void* addr) const {
    for (const Map& m : maps_)
      if (m.addr == addr) return true;
    return false;
  }

  // --- Io ---------------------------------------------------------------------------------
  int open(const char* path, int flags) override {
    if (gone_ || o_.path != path) return fail(ENOENT);
    fds_.push_back({o_.fd_base + static_cast<int>(fds_.size()), epoch_, true});
    ++opens;
    last_open_flags = flags;
    return fds_.back().fd;
  }
  int close(int fd) override {
    Fd* f = find(fd);
    if (!f || !f->open) return fail(EBADF);
    f->open = false;
    ++closes;
    if (fd == owner_) {  // the buffers die with their descriptor; mappings keep their memory
      streaming_ = false;
      bufs_.clear();
      owner_ = -1;
    }
    return 0;
  }
  int ioctl(int fd, unsigned long request, void* arg) override {
    const Fd* f = find(fd);
    if (!f || !f->open) return fail(EBADF);
    if (request == VIDIOC_STREAMOFF) ++streamoff_calls;
    if (gone_ || f->epoch != epoch_) return fail(ENODEV);
    switch (request) {
      case VIDIOC_QUERYCAP: {
        auto* c = static_cast<v4l2_capability*>(arg);
        *c = {};
        std::strncpy(reinterpret_cast<char*>(c->driver), "fake", sizeof c->driver - 1);
        std::strncpy(reinterpret_cast<char*>(c->card), "Fake Camera", sizeof c->card - 1);
        c->capabilities = o_.caps | V4L2_CAP_DEVICE_CAPS;
        c->device_caps = o_.caps;
        return 0;
      }
      case VIDIOC_G_FMT:
      case VIDIOC_S_FMT: {
        auto* v = static_cast<v4l2_format*>(arg);
        if (v->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
        if (request == VIDIOC_S_FMT) {
          if (!bufs_.empty()) return fail(EBUSY);
          set_format(supported(v->fmt.pix.pixelformat), v->fmt.pix.width, v->fmt.pix.height);
        }
        v->fmt.pix = fmt_;
        return 0;
      }
      case VIDIOC_S_PARM: {
        auto* p = static_cast<v4l2_streamparm*>(arg);
        if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
        p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
        parm_numerator = p->parm.capture.timeperframe.numerator;
        parm_denominator = p->parm.capture.timeperframe.denominator;
        return 0;
      }
      case VIDIOC_REQBUFS:
        return reqbufs(fd, *static_cast<v4l2_requestbuffers*>(arg));
      case VIDIOC_QUERYBUF:
      case VIDIOC_QBUF:
      case VIDIOC_DQBUF:
        return buffer_ioctl(fd, request, *static_cast<v4l2_buffer*>(arg));
      case VIDIOC_STREAMON:
      case VIDIOC_STREAMOFF: {
        if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
        if (owner_ != fd) return fail(owner_ < 0 ? EINVAL : EBUSY);
        if (request == VIDIOC_STREAMOFF) {
          streaming_ = false;
          for (Buf& b : bufs_) b.state = Buf::dequeued;
          return 0;
        }
        ++streamon_calls;
        if (const int e = streamon_errno) {
          streamon_errno = 0;
          return fail(e);
        }
        streaming_ = true;
        return 0;
      }
      default:
        return fail(ENOTTY);
    }
  }
  void* mmap(std::size_t length, int, int flags, int fd, std::int64_t offset) override {
    const Fd* f = find(fd);
    if (!f || !f->open) return fail_map(EBADF);
    if (gone_ || f->epoch != epoch_) return fail_map(ENODEV);
    if (!(flags & MAP_SHARED) || owner_ != fd) return fail_map(EINVAL);
    for (const Buf& b : bufs_) {
      if (b.offset == offset && length <= b.length && length > 0) {
        maps_.push_back({blocks_[b.block].data(), length, b.block});
        return maps_.back().addr;
      }
    }
    return fail_map(EINVAL);
  }
  int munmap(void* addr, std::size_t length) override {
    for (std::size_t i = 0; i < maps_.size(); ++i) {
      if (maps_[i].addr == addr && maps_[i].len == length) {
        maps_.erase(maps_.begin() + static_cast<std::ptrdiff_t>(i));
        return 0;
      }
    }
    return fail(EINVAL);
  }
  drivers::v4l2::PollEvents poll(int fd, int timeout_ms) override {
    last_poll_timeout_ms = timeout_ms;
    const Fd* f = find(fd);
    if (!f || !f->open) return {1, false, true};  // POLLNVAL
    if (eintr_polls > 0) {
      --eintr_polls;
      errno = EINTR;
      return {-1, false, false};
    }
    if (gone_ || f->epoch != epoch_)
      return poll_error_ ? drivers::v4l2::PollEvents{1, false, true}
                         : drivers::v4l2::PollEvents{1, true, false};
    if (!streaming_ || owner_ != fd) return {1, false, true};  // vb2: nothing to wait for
    if (spurious_ready > 0) {
      --spurious_ready;
      return {1, true, false};
    }
    for (const Buf& b : bufs_)
      if (b.state == Buf::done) return {1, true, false};
    return {0, false, false};  // the timeout "passes" at once
  }

 private:
  struct Fd {
    int fd, epoch;
    bool open;
  };
  struct Buf {
    enum State { dequeued, queued, done } state = dequeued;
    std::size_t block = 0;
    std::uint32_t length = 0, offset = 0, sequence = 0, flags = 0, bytesused = 0;
    std::uint64_t order = 0;
    std::int64_t stamp_ns = 0;
  };
  struct Map {
    std::uint8_t* addr;
    std::size_t len, block;
  };

  static int fail(int e) {
    errno = e;
    return -1;
  }
  static void* fail_map(int e) {
    errno = e;
    return MAP_FAILED;
  }
  Fd* find(int fd) {
    for (Fd& f : fds_)
      if (f.fd == fd) return &f;
    return nullptr;
  }
  const Fd* find(int fd) const { return const_cast<FakeDevice*>(this)->find(fd); }

  std::uint32_t supported(std::uint32_t fourcc) const {
    for (std::uint32_t f : o_.fourccs)
      if (f == fourcc) return f;
    return o_.fourccs.at(0);
  }
  void set_format(std::uint32_t fourcc, std::uint32_t w, std::uint32_t h) {
    auto dist = [&](const std::pair<std::uint32_t, std::uint32_t>& s) {
      const auto d = [](std::uint32_t a, std::uint32_t b) { return a > b ? a - b : b - a; };
      return d(s.first, w) + d(s.second, h);
    };
    std::pair<std::uint32_t, std::uint32_t> best = o_.sizes.at(0);
    for (const auto& s : o_.sizes)
      if (dist(s) < dist(best)) best = s;
    fmt_ = {};
    fmt_.width = best.first;
    fmt_.height = best.second;
    fmt_.pixelformat = fourcc;
    fmt_.field = V4L2_FIELD_NONE;
    fmt_.colorspace = V4L2_COLORSPACE_SRGB;
    const std::uint32_t bpp = bytes_per_sample(fourcc);
    if (fourcc == V4L2_PIX_FMT_MJPEG) {
      fmt_.bytesperline = 0;
      fmt_.sizeimage = fmt_.width * fmt_.height;
    } else {
      fmt_.bytesperline = fmt_.width * bpp + o_.row_padding;
      fmt_.sizeimage = fmt_.bytesperline * fmt_.height;
      if (fourcc == V4L2_PIX_FMT_YUV420) fmt_.sizeimage += fmt_.sizeimage / 2;
    }
  }
  static std::uint32_t bytes_per_sample(std::uint32_t fourcc) {
    switch (fourcc) {
      case V4L2_PIX_FMT_BGR24:
      case V4L2_PIX_FMT_RGB24:
        return 3;
      case V4L2_PIX_FMT_YUYV:
      case V4L2_PIX_FMT_UYVY:
        return 2;
      default:
        return 1;
    }
  }
  void fill(std::uint8_t* p, std::uint32_t seq) const {
    std::memset(p, 0xEE, fmt_.sizeimage);  // padding and chroma planes: not image
    const int w = static_cast<int>(fmt_.width), h = static_cast<int>(fmt_.height);
    const std::uint32_t f = fmt_.pixelformat;
    if (f == V4L2_PIX_FMT_MJPEG) return;
    for (int y = 0; y < h; ++y) {
      std::uint8_t* row = p + static_cast<std::size_t>(y) * fmt_.bytesperline;
      for (int x = 0; x < w; ++x) {
        if (f == V4L2_PIX_FMT_BGR24) {
          for (int c = 0; c < 3; ++c) row[3 * x + c] = sample(seq, x, y, c);
        } else if (f == V4L2_PIX_FMT_YUYV) {
          row[2 * x] = sample(seq, x, y, 0);
          row[2 * x + 1] = 128;
        } else if (f == V4L2_PIX_FMT_UYVY) {
          row[2 * x] = 128;
          row[2 * x + 1] = sample(seq, x, y, 0);
        } else {  // GREY, the Y plane of YUV420
          row[x] = sample(seq, x, y, 0);
        }
      }
    }
  }
  int reqbufs(int fd, v4l2_requestbuffers& r) {
    ++reqbufs_calls;
    if (r.type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r.memory != V4L2_MEMORY_MMAP) return fail(EINVAL);
    if (owner_ >= 0 && owner_ != fd) return fail(EBUSY);
    if (streaming_) return fail(EBUSY);
    for (const Map& m : maps_)
      for (const Buf& b : bufs_)
        if (m.block == b.block) return fail(EBUSY);  // vb2: buffers in use
    bufs_.clear();
    owner_ = -1;
    if (r.count == 0) return 0;
    const std::uint32_t n = r.count < 2 ? 2 : (r.count > o_.max_buffers ? o_.max_buffers : r.count);
    const std::uint32_t len = (fmt_.sizeimage + 4095) / 4096 * 4096;
    for (std::uint32_t i = 0; i < n; ++i) {
      blocks_.emplace_back(len);  // never freed: a stale mapping still points at its memory
      Buf b;
      b.block = blocks_.size() - 1;
      b.length = len;
      b.offset = i * len;
      bufs_.push_back(b);
    }
    owner_ = fd;
    r.count = n;
    return 0;
  }
  int buffer_ioctl(int fd, unsigned long request, v4l2_buffer& v) {
    const bool q = request == VIDIOC_QBUF;
    auto bad = [&](int e) {
      if (q) ++qbuf_failures;
      return fail(e);
    };
    if (v.type != V4L2_BUF_TYPE_VIDEO_CAPTURE || v.memory != V4L2_MEMORY_MMAP) return bad(EINVAL);
    if (request != VIDIOC_QUERYBUF && owner_ >= 0 && owner_ != fd) return bad(EBUSY);
    if (request == VIDIOC_DQBUF) {
      if (!streaming_) return fail(EINVAL);
      Buf* d = nullptr;
      for (Buf& b : bufs_)
        if (b.state == Buf::done && (!d || b.order < d->order)) d = &b;
      if (!d) return fail(EAGAIN);
      d->state = Buf::dequeued;
      describe(*d, v);
      return 0;
    }
    if (v.index >= bufs_.size()) return bad(EINVAL);  // e.g. REQBUFS not redone on this fd
    Buf& b = bufs_[v.index];
    if (request == VIDIOC_QUERYBUF) {
      describe(b, v);
      return 0;
    }
    if (b.state != Buf::dequeued) return bad(EINVAL);
    b.state = Buf::queued;
    b.order = ++order_;
    return 0;
  }
  void describe(const Buf& b, v4l2_buffer& v) const {
    v.index = static_cast<std::uint32_t>(&b - bufs_.data());
    v.length = b.length;
    v.m.offset = b.offset;
    v.bytesused = b.state == Buf::queued ? 0 : b.bytesused;
    v.flags = b.flags | (b.state == Buf::queued ? V4L2_BUF_FLAG_QUEUED : 0);
    for (const Map& m : maps_)
      if (m.block == b.block) v.flags |= V4L2_BUF_FLAG_MAPPED;
    v.field = V4L2_FIELD_NONE;
    v.sequence = b.sequence;
    v.timestamp.tv_sec = b.stamp_ns / 1'000'000'000;
    v.timestamp.tv_usec = (b.stamp_ns % 1'000'000'000) / 1000;
  }

  Options o_;
  v4l2_pix_format fmt_{};
  std::vector<Fd> fds_;
  std::vector<Buf> bufs_;
  std::vector<std::vector<std::uint8_t>> blocks_;
  std::vector<Map> maps_;
  int owner_ = -1, epoch_ = 0;
  std::uint64_t order_ = 0;
  bool streaming_ = false, gone_ = false, poll_error_ = true;
};

// Several fake devices behind one Io, as one LibV4l2Io serves every camera of a board.
class FakeDevices : public drivers::v4l2::Io {
 public:
  explicit FakeDevices(std::vector<FakeDevice*> devices) : devs_(std::move(devices)) {}
  int open(const char* path, int flags) override {
    for (FakeDevice* d : devs_)
      if (d->path() == path) return d->open(path, flags);
    errno = ENOENT;
    return -1;
  }
  int close(int fd) override { return by_fd(fd).close(fd); }
  int ioctl(int fd, unsigned long request, void* arg) override {
    return by_fd(fd).ioctl(fd, request, arg);
  }
  void* mmap(std::size_t length, int prot, int flags, int fd, std::int64_t offset) override {
    return by_fd(fd).mmap(length, prot, flags, fd, offset);
  }
  int munmap(void* addr, std::size_t length) override {
    for (FakeDevice* d : devs_)
      if (d->owns_mapping(addr)) return d->munmap(addr, length);
    errno = EINVAL;
    return -1;
  }
  drivers::v4l2::PollEvents poll(int fd, int timeout_ms) override {
    return by_fd(fd).poll(fd, timeout_ms);
  }

 private:
  FakeDevice& by_fd(int fd) {
    for (FakeDevice* d : devs_)
      if (d->owns_fd(fd)) return *d;
    return *devs_.at(0);  // answers EBADF for a descriptor it does not know
  }
  std::vector<FakeDevice*> devs_;
};

}  // namespace nearfar::test
