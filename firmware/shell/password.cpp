#include "firmware/shell/password.hpp"

#include <crypt.h>
#include <sys/random.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>
#include <memory>
#include <stdexcept>

namespace nearfar::firmware::shell {
namespace {

constexpr std::size_t kMinChars = 8;
constexpr std::size_t kSaltBytes = 16;  // yescrypt and sha512crypt both take up to 16

// A NUL-terminated working copy of a secret that is wiped when it goes, so that the clear text
// does not linger in freed heap memory.
class Secret {
 public:
  explicit Secret(std::string_view s) : buf_(s.size() + 1) {
    std::memcpy(buf_.data(), s.data(), s.size());
    buf_[s.size()] = '\0';
  }
  ~Secret() { explicit_bzero(buf_.data(), buf_.size()); }
  Secret(const Secret&) = delete;
  Secret& operator=(const Secret&) = delete;
  const char* c_str() const { return buf_.data(); }

 private:
  std::vector<char> buf_;
};

// crypt's scratch space (about 32 KiB: on the heap, not the shell thread's stack), zeroed as
// crypt_rn requires and wiped afterwards.
struct CryptScratch {
  std::unique_ptr<crypt_data> data = std::make_unique<crypt_data>();
  ~CryptScratch() { explicit_bzero(data.get(), sizeof(crypt_data)); }
  char* hash(const char* phrase, const char* setting) {
    return crypt_rn(phrase, setting, data.get(), static_cast<int>(sizeof(crypt_data)));
  }
};

void fill_random(char* buf, std::size_t n) {
  std::size_t got = 0;
  while (got < n) {
    const ssize_t r = getrandom(buf + got, n - got, 0);
    if (r > 0) {
      got += static_cast<std::size_t>(r);
    } else if (r < 0 && errno != EINTR) {
      throw std::runtime_error(std::string("hash_password: getrandom: ") + std::strerror(errno));
    }
  }
}

bool has_control_byte(std::string_view s) {
  return std::any_of(s.begin(), s.end(), [](char c) {
    const auto u = static_cast<unsigned char>(c);
    return u < 0x20 || u == 0x7f;
  });
}

std::size_t utf8_chars(std::string_view s) {
  // Continuation bytes are 10xxxxxx; every other byte starts a character.
  return static_cast<std::size_t>(std::count_if(
      s.begin(), s.end(), [](char c) { return (static_cast<unsigned char>(c) & 0xc0) != 0x80; }));
}

bool locked(std::string_view hash) {
  return !hash.empty() && (hash.front() == '*' || hash.front() == '!');
}

// Constant time in the contents: the loop does not stop at the first difference, so response
// timing does not tell an attacker how much of a guess's hash was right.
bool same_bytes(const char* a, std::string_view b) {
  if (std::strlen(a) != b.size()) return false;  // the hash's length is no secret
  unsigned diff = 0;
  for (std::size_t i = 0; i < b.size(); ++i)
    diff |= static_cast<unsigned char>(a[i]) ^ static_cast<unsigned char>(b[i]);
  return diff == 0;
}

}  // namespace

std::string hash_password(std::string_view password) {
  if (utf8_chars(password) < kMinChars)
    throw std::invalid_argument("hash_password: password must have at least 8 characters");
  if (password.size() >= CRYPT_MAX_PASSPHRASE_SIZE)
    throw std::invalid_argument("hash_password: password must be under 512 bytes");
  if (has_control_byte(password))
    throw std::invalid_argument("hash_password: password must not contain control characters");

  char salt_bytes[kSaltBytes];
  fill_random(salt_bytes, sizeof salt_bytes);
  char setting[CRYPT_GENSALT_OUTPUT_SIZE];
  const char* s = crypt_gensalt_rn("$y$", 0, salt_bytes, sizeof salt_bytes, setting,
                                   static_cast<int>(sizeof setting));
  if (!s)
    s = crypt_gensalt_rn("$6$", 0, salt_bytes, sizeof salt_bytes, setting,
                         static_cast<int>(sizeof setting));
  explicit_bzero(salt_bytes, sizeof salt_bytes);
  if (!s) throw std::runtime_error("hash_password: libcrypt supports neither yescrypt nor sha512");

  const Secret phrase(password);
  CryptScratch scratch;
  const char* h = scratch.hash(phrase.c_str(), setting);
  if (!h || h[0] == '*')
    throw std::runtime_error(std::string("hash_password: crypt failed: ") + std::strerror(errno));
  return h;
}

bool verify_password(std::string_view password, std::string_view hash) {
  if (hash.empty() || locked(hash)) return false;
  if (password.find('\0') != std::string_view::npos || hash.find('\0') != std::string_view::npos)
    return false;
  const std::string setting(hash);
  // Legacy methods (DES keeps 8 characters of a password, MD5 is cheap to brute-force) are
  // refused here too, not only by config validation.
  if (crypt_checksalt(setting.c_str()) != CRYPT_SALT_OK) return false;
  const Secret phrase(password);
  CryptScratch scratch;
  const char* h = scratch.hash(phrase.c_str(), setting.c_str());
  return h && same_bytes(h, hash);
}

std::string check_password_hash(std::string_view hash) {
  if (hash.empty()) return "empty: no password hash is set";
  if (locked(hash)) return "locked ('*' or '!'): the shell cannot be unlocked";
  if (std::any_of(hash.begin(), hash.end(), [](char c) {
        const auto u = static_cast<unsigned char>(c);
        return u <= 0x20 || u >= 0x7f;
      }))
    return "not a crypt(5) hash: it holds whitespace, control or non-ASCII bytes";
  if (hash.front() != '$')
    return "unsupported method: traditional DES crypt or not a crypt(5) hash (make one with "
           "`mkpasswd -m yescrypt`)";
  const std::string h(hash);
  switch (crypt_checksalt(h.c_str())) {
    case CRYPT_SALT_OK:
      break;
    case CRYPT_SALT_METHOD_LEGACY:
      return "unsupported method: '" + h.substr(0, h.find('$', 1) + 1) +
             "' is a legacy hash too weak to use (make one with `mkpasswd -m yescrypt`)";
    case CRYPT_SALT_INVALID:
      return "not a crypt(5) hash: unknown method or malformed settings";
    default:
      return "unsupported method: libcrypt has disabled '" + h.substr(0, h.find('$', 1) + 1) + "'";
  }
  // crypt keeps the method, cost and salt of its setting and appends the hash of the phrase: a
  // full hash gives a result of the same shape; a bare or truncated one does not.
  CryptScratch scratch;
  const char* out = scratch.hash("", h.c_str());
  if (!out || out[0] == '*') return "not a crypt(5) hash: libcrypt cannot parse it";
  const std::string_view o(out);
  const std::size_t cut = h.rfind('$');
  if (o.size() != h.size() || o.substr(0, cut + 1) != std::string_view(h).substr(0, cut + 1))
    return "not a crypt(5) hash: the hash part after the salt is missing or has the wrong length";
  return "";
}

UnlockGuard::UnlockGuard(int max_failures, std::int64_t window_ns, std::int64_t lockout_ns)
    : max_failures_(max_failures),
      window_ns_(window_ns),
      lockout_ns_(lockout_ns),
      locked_until_ns_(std::numeric_limits<std::int64_t>::min()) {
  if (max_failures < 1) throw std::invalid_argument("UnlockGuard: max_failures must be >= 1");
  if (window_ns <= 0) throw std::invalid_argument("UnlockGuard: window_ns must be > 0");
  if (lockout_ns <= 0) throw std::invalid_argument("UnlockGuard: lockout_ns must be > 0");
  failures_.reserve(static_cast<std::size_t>(max_failures));
}

void UnlockGuard::record(bool success, std::int64_t now_ns) {
  if (success && allowed(now_ns)) {
    failures_.clear();
    return;
  }
  // Failures that have left the window no longer count.
  const auto fresh = std::find_if(failures_.begin(), failures_.end(),
                                  [&](std::int64_t t) { return now_ns - t < window_ns_; });
  failures_.erase(failures_.begin(), fresh);
  failures_.push_back(now_ns);
  if (static_cast<int>(failures_.size()) >= max_failures_) {
    // Counted afresh from here: after the lockout, max_failures more tries.
    locked_until_ns_ = now_ns > std::numeric_limits<std::int64_t>::max() - lockout_ns_
                           ? std::numeric_limits<std::int64_t>::max()
                           : now_ns + lockout_ns_;
    failures_.clear();
  }
}

}  // namespace nearfar::firmware::shell
