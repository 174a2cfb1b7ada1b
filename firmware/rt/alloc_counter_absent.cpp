// What the firmware library reports when the executable does not link rt/alloc_counter.cpp
// (which interposes malloc): counting unavailable. Weak, so the real counter replaces them.
#include "firmware/rt/alloc_counter.hpp"

namespace nearfar::rt {

__attribute__((weak)) void watch_this_thread(bool) {}
__attribute__((weak)) std::uint64_t watched_allocations() {
  return 0;
}
__attribute__((weak)) bool alloc_counting_available() {
  return false;
}
__attribute__((weak)) void trap_on_next_allocation() {}

}  // namespace nearfar::rt
