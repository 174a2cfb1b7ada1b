#pragma once
// The shell's unlock password. The config holds only a crypt(5) hash (what `mkpasswd` prints,
// e.g. "$y$j9T$..." or "$6$salt$..."), checked with libxcrypt, so the robot's disk never holds
// the clear text; nothing here stores or logs it either (working copies are wiped).
//
// Hashing costs tens of milliseconds by design (yescrypt's default cost): call these from the
// shell's thread, never from the real-time loop.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace nearfar::firmware::shell {

// A new hash of `password`: yescrypt ("$y$", libxcrypt's default cost) with a 16-byte salt from
// getrandom(2), or sha512crypt ("$6$") where yescrypt is unavailable. getrandom blocks only
// until the kernel's entropy pool is first initialised, early in boot.
// Throws std::invalid_argument for a password of fewer than 8 characters (UTF-8 code points),
// more than 511 bytes (crypt's limit), or holding control bytes (< 0x20, 0x7f), which a serial
// terminal would mangle or act on; std::runtime_error if no random bytes or no hash method.
std::string hash_password(std::string_view password);

// Whether `password` hashes to `hash`, compared in constant time. False for an empty hash, a
// locked one ("*..." or "!...", as in shadow(5)), a malformed one, one of a method that
// check_password_hash calls unsupported, and a password holding a NUL byte (crypt would
// silently ignore everything after it).
bool verify_password(std::string_view password, std::string_view hash);

// Why a configured hash is unusable, "" when it is fine, for config validation: empty; locked;
// not a crypt(5) hash (stray whitespace, a bare salt without the hash, a truncated hash);
// unsupported method (unknown, or one libxcrypt counts as legacy: DES, MD5, sha256crypt...).
// Costs one hash computation.
std::string check_password_hash(std::string_view hash);

// Brute-force guard for the shell: after max_failures failures within window_ns, every attempt
// is refused for lockout_ns. Attempts during a lockout are not checked but count as failures, so
// an attacker who keeps guessing keeps the shell locked (max_failures of them within a window
// renew the lockout); a success resets the count. No heap allocation after construction.
class UnlockGuard {
 public:
  // Throws std::invalid_argument unless max_failures >= 1, window_ns > 0 and lockout_ns > 0.
  UnlockGuard(int max_failures = 5, std::int64_t window_ns = 60'000'000'000,
              std::int64_t lockout_ns = 60'000'000'000);

  bool allowed(std::int64_t now_ns) const { return now_ns >= locked_until_ns_; }
  // The outcome of an attempt at now_ns (a success during a lockout counts as a failure: it
  // should not have been checked).
  void record(bool success, std::int64_t now_ns);
  // When the current or last lockout ends; INT64_MIN if there has been none.
  std::int64_t locked_until_ns() const { return locked_until_ns_; }
  int recent_failures() const { return static_cast<int>(failures_.size()); }

 private:
  int max_failures_;
  std::int64_t window_ns_, lockout_ns_;
  std::int64_t locked_until_ns_;
  std::vector<std::int64_t> failures_;  // times of the failures since the last lockout/success
};

}  // namespace nearfar::firmware::shell
