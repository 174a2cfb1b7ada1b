#pragma once
// The system calls a V4L2 capture driver makes, behind one small interface, so that the driver
// runs unchanged against a camera (libv4l2_io.hpp) and against a fake device in host tests, the
// way the serial and CAN drivers run against ptys and the in-process bus.
//
// Every call behaves like the real one: -1 (mmap: MAP_FAILED) with errno set on failure. The
// real implementation restarts calls interrupted by a signal (EINTR) itself; callers still
// treat EINTR as "try again" so that a fake may report it.
#include <cstddef>
#include <cstdint>

namespace nearfar::drivers::v4l2 {

struct PollEvents {
  int rc = 0;          // -1 with errno set; 0: the timeout passed; 1: the descriptor has news
  bool ready = false;  // POLLIN: a filled buffer can be dequeued
  bool error = false;  // POLLERR / POLLHUP / POLLNVAL: unplugged, or not streaming any more
};

class Io {
 public:
  virtual ~Io() = default;
  virtual int open(const char* path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(std::size_t length, int prot, int flags, int fd, std::int64_t offset) = 0;
  virtual int munmap(void* addr, std::size_t length) = 0;
  // Waits up to timeout_ms (>= 0) for the descriptor to become readable or fail.
  virtual PollEvents poll(int fd, int timeout_ms) = 0;
};

}  // namespace nearfar::drivers::v4l2
