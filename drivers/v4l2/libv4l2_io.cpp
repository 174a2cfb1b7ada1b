#include "drivers/v4l2/libv4l2_io.hpp"

#include <libv4l2.h>
#include <poll.h>
#include <time.h>

#include <algorithm>
#include <cerrno>

namespace nearfar::drivers::v4l2 {
namespace {

std::int64_t mono_ms() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000 + ts.tv_nsec / 1'000'000;
}

}  // namespace

int LibV4l2Io::open(const char* path, int flags) {
  int fd;
  do {
    fd = ::v4l2_open(path, flags, 0);
  } while (fd < 0 && errno == EINTR);
  return fd;
}

int LibV4l2Io::close(int fd) {
  return ::v4l2_close(fd);
}

int LibV4l2Io::ioctl(int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = ::v4l2_ioctl(fd, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

void* LibV4l2Io::mmap(std::size_t length, int prot, int flags, int fd, std::int64_t offset) {
  return ::v4l2_mmap(nullptr, length, prot, flags, fd, offset);
}

int LibV4l2Io::munmap(void* addr, std::size_t length) {
  return ::v4l2_munmap(addr, length);
}

PollEvents LibV4l2Io::poll(int fd, int timeout_ms) {
  // libv4l2 has no poll of its own: its descriptor is the device's, and a converted frame is
  // ready exactly when the device has one.
  const std::int64_t deadline = mono_ms() + std::max(0, timeout_ms);
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    const int left = static_cast<int>(std::max<std::int64_t>(0, deadline - mono_ms()));
    const int n = ::poll(&p, 1, left);
    if (n < 0 && errno == EINTR) continue;
    PollEvents ev;
    ev.rc = n < 0 ? -1 : (n == 0 ? 0 : 1);
    ev.ready = (p.revents & POLLIN) != 0;
    ev.error = (p.revents & (POLLERR | POLLHUP | POLLNVAL)) != 0;
    return ev;
  }
}

}  // namespace nearfar::drivers::v4l2
