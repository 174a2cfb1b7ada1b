#pragma once
// A broken promise in a fuzz target: print which one, then trap, so that libFuzzer keeps the
// input as a crash (an assert() would vanish under NDEBUG, an exception could be caught).
#include <cstdio>

#define FUZZ_CHECK(cond)                                                               \
  do {                                                                                 \
    if (!(cond)) {                                                                     \
      std::fprintf(stderr, "broken promise: %s (%s:%d)\n", #cond, __FILE__, __LINE__); \
      __builtin_trap();                                                                \
    }                                                                                  \
  } while (0)
