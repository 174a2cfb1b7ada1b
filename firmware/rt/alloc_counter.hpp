#pragma once
// Counts heap allocations made on threads that ask to be watched (the control loop), so that
// "no allocation after warm-up" is measured, not assumed. Every allocation in the process is
// seen: operator new, and malloc/calloc/realloc/posix_memalign called from C code such as
// OpenCV's cv::fastMalloc. Under AddressSanitizer the sanitizer's malloc hooks are used
// (ASan owns malloc there); otherwise malloc is interposed in the executable and forwarded to
// glibc's __libc_* functions.
//
// Link firmware/rt/alloc_counter.cpp into an executable to enable it (nearfard and the tests
// that measure do); without it, alloc_counting_available() is false and counts stay 0.
#include <cstdint>

namespace nearfar::rt {

// Starts/stops counting for the calling thread (a thread_local flag: no cost for others).
void watch_this_thread(bool on);
// Allocations seen on watched threads since start.
std::uint64_t watched_allocations();
bool alloc_counting_available();
// Debugging aid: with NEARFAR_TRAP_ALLOCATIONS=1 in the environment, the next allocation on a
// watched thread after this call raises SIGTRAP, so a debugger shows who allocated.
void trap_on_next_allocation();

}  // namespace nearfar::rt
