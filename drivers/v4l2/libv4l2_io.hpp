#pragma once
// The real Io: libv4l2's wrappers around the V4L2 system calls. Through them libv4lconvert
// hands back BGR24 (or a YUV layout with a luma plane) when the camera only offers YUYV or
// MJPEG, with converted buffers that v4l2_mmap maps in place of the driver's.
//
// EINTR-safe: open, ioctl and poll restart when a signal interrupts them (poll with the time
// that was left); close does not, because Linux releases the descriptor even then.
// Stateless: one instance can serve every camera of a board.
#include "drivers/v4l2/v4l2_io.hpp"

namespace nearfar::drivers::v4l2 {

class LibV4l2Io final : public Io {
 public:
  int open(const char* path, int flags) override;
  int close(int fd) override;
  int ioctl(int fd, unsigned long request, void* arg) override;
  void* mmap(std::size_t length, int prot, int flags, int fd, std::int64_t offset) override;
  int munmap(void* addr, std::size_t length) override;
  PollEvents poll(int fd, int timeout_ms) override;
};

}  // namespace nearfar::drivers::v4l2
