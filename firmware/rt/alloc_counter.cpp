#include "firmware/rt/alloc_counter.hpp"

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__)
#define NEARFAR_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define NEARFAR_ASAN 1
#endif
#endif

namespace nearfar::rt {
namespace {
thread_local bool t_watched = false;
std::atomic<std::uint64_t> g_count{0};
std::atomic<bool> g_trap{false};
inline void note() {
  if (!t_watched) return;
  g_count.fetch_add(1, std::memory_order_relaxed);
  if (g_trap.load(std::memory_order_relaxed)) __builtin_trap();
}
}  // namespace

void watch_this_thread(bool on) {
  t_watched = on;
}
std::uint64_t watched_allocations() {
  return g_count.load(std::memory_order_relaxed);
}
bool alloc_counting_available() {
  return true;
}
void trap_on_next_allocation() {
  const char* v = std::getenv("NEARFAR_TRAP_ALLOCATIONS");
  if (v && v[0] == '1') g_trap = true;
}

}  // namespace nearfar::rt

#ifdef NEARFAR_ASAN
// ASan calls this for every malloc-family and operator new allocation it serves.
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*)(const volatile void*,
                                                                  std::size_t),
                                                         void (*)(const volatile void*));
namespace {
void on_malloc(const volatile void*, std::size_t) {
  nearfar::rt::note();
}
void on_free(const volatile void*) {}
const int installed = __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
}  // namespace
#else
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);

void* malloc(std::size_t n) {
  nearfar::rt::note();
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  nearfar::rt::note();
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  nearfar::rt::note();
  return __libc_realloc(p, n);
}
void free(void* p) {
  __libc_free(p);
}
void* memalign(std::size_t a, std::size_t n) {
  nearfar::rt::note();
  return __libc_memalign(a, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) {
  nearfar::rt::note();
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
  nearfar::rt::note();
  void* p = __libc_memalign(a, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
}
#endif
