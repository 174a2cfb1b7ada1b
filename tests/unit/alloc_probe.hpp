#pragma once
// Counts heap allocations in a test binary: every operator new in the process (OpenCV's and
// TBB's included), and under AddressSanitizer every malloc too (cv::Mat buffers come from
// cv::fastMalloc / posix_memalign, not operator new). It replaces the global operator new, so
// include it in exactly one file of a test binary (each tests/unit/test_*.cpp is its own).
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>
#include <vector>

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_news{0}, g_mallocs{0};
void* counted(std::size_t n, std::size_t align) {
  if (g_counting.load(std::memory_order_relaxed)) g_news.fetch_add(1, std::memory_order_relaxed);
  void* p = nullptr;
  if (align <= alignof(std::max_align_t)) {
    p = std::malloc(n ? n : 1);
  } else if (posix_memalign(&p, align, n ? n : 1) != 0) {
    p = nullptr;
  }
  if (!p) throw std::bad_alloc();
  return p;
}
// Out of line: inlined into a delete-expression, GCC would warn that free() gets a pointer
// from operator new, which here is exactly what it should get.
[[gnu::noinline]] void release(void* p) noexcept {
  std::free(p);
}
}  // namespace
void* operator new(std::size_t n) {
  return counted(n, 0);
}
void* operator new[](std::size_t n) {
  return counted(n, 0);
}
void* operator new(std::size_t n, std::align_val_t a) {
  return counted(n, static_cast<std::size_t>(a));
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return counted(n, static_cast<std::size_t>(a));
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted(n, 0);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept {
  return operator new(n, t);
}
void operator delete(void* p) noexcept {
  release(p);
}
void operator delete[](void* p) noexcept {
  release(p);
}
void operator delete(void* p, std::size_t) noexcept {
  release(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  release(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
  release(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
  release(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  release(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  release(p);
}
void operator delete(void* p, const std::nothrow_t&) noexcept {
  release(p);
}
void operator delete[](void* p, const std::nothrow_t&) noexcept {
  release(p);
}

#if defined(__SANITIZE_ADDRESS__)
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*)(const volatile void*,
                                                                  std::size_t),
                                                         void (*)(const volatile void*));
namespace {
void on_malloc(const volatile void*, std::size_t) {
  if (g_counting.load(std::memory_order_relaxed)) g_mallocs.fetch_add(1, std::memory_order_relaxed);
}
void on_free(const volatile void*) {}
const int g_hooks = __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
constexpr bool kCountsMalloc = true;
}  // namespace
#else
namespace {
constexpr bool kCountsMalloc = false;
}
#endif

namespace {

struct Allocations {
  long news = 0;
  long mallocs = 0;  // every heap allocation (operator new included); -1 = not counted
};

template <class F>
Allocations count_allocations(F&& f) {
  g_news = 0;
  g_mallocs = 0;
  g_counting = true;
  f();
  g_counting = false;
  return {g_news.load(), kCountsMalloc ? g_mallocs.load() : -1};
}

// Operator-new calls of a probe that makes exactly two (a vector object and its buffer): a
// test asserts it to show the counter counts. Through a volatile so it cannot be elided.
inline long probe_news() {
  return count_allocations([] {
           static std::vector<int>* volatile probe = nullptr;
           probe = new std::vector<int>(8);
           delete probe;
         })
      .news;
}

}  // namespace
