// The shell's unlock password: crypt(5) hashes from libxcrypt, and the brute-force guard.
#include "firmware/shell/password.hpp"

#include <crypt.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using namespace nearfar::firmware::shell;

constexpr std::int64_t kSecond = 1'000'000'000;

// What `mkpasswd -m sha-512 -S saltsalt PASSWORD` prints, computed here with libcrypt itself.
std::string sha512_with_fixed_salt(const char* password) {
  auto data = std::make_unique<crypt_data>();
  const char* h = crypt_rn(password, "$6$saltsalt$", data.get(), sizeof(crypt_data));
  return h ? h : "";
}

TEST(ShellPassword, HashThenVerify) {
  const std::string h = hash_password("correct horse");
  EXPECT_TRUE(h.rfind("$y$", 0) == 0 || h.rfind("$6$", 0) == 0) << h;
  if (crypt_preferred_method() && std::string(crypt_preferred_method()) == "$y$") {
    EXPECT_EQ(h.rfind("$y$", 0), 0u) << "yescrypt is available, so it should be used: " << h;
  }
  EXPECT_EQ(h.find("correct horse"), std::string::npos);
  EXPECT_TRUE(verify_password("correct horse", h));
  EXPECT_FALSE(verify_password("correct horsf", h));
  EXPECT_FALSE(verify_password("correct horse ", h));
  EXPECT_FALSE(verify_password("", h));
  EXPECT_EQ(check_password_hash(h), "");
}

TEST(ShellPassword, SamePasswordTwiceGivesDifferentHashes) {
  const std::string a = hash_password("battery staple"), b = hash_password("battery staple");
  EXPECT_NE(a, b) << "the salt must be random";
  EXPECT_TRUE(verify_password("battery staple", a));
  EXPECT_TRUE(verify_password("battery staple", b));
}

TEST(ShellPassword, VerifiesAMkpasswdSha512Hash) {
  const std::string h = sha512_with_fixed_salt("robot-unlock-1");
  ASSERT_EQ(h.rfind("$6$saltsalt$", 0), 0u) << h;
  EXPECT_EQ(h.size(), std::string("$6$saltsalt$").size() + 86) << "sha512crypt's 86 characters";
  EXPECT_TRUE(verify_password("robot-unlock-1", h));
  EXPECT_FALSE(verify_password("robot-unlock-2", h));
  EXPECT_EQ(check_password_hash(h), "");
  // A NUL would end the phrase for crypt: the password must not match through it.
  EXPECT_FALSE(verify_password(std::string("robot-unlock-1\0tail", 19), h));
}

TEST(ShellPassword, MalformedAndLockedHashesAreRefusedWithAReason) {
  const std::string good = sha512_with_fixed_salt("robot-unlock-1");
  ASSERT_FALSE(good.empty());
  struct Case {
    std::string hash;
    std::string reason;  // a word the explanation must contain
  };
  std::vector<Case> cases = {
      {"", "empty"},
      {"*", "locked"},
      {"!", "locked"},
      {"!" + good, "locked"},
      {"not a hash", "crypt(5)"},
      {good + "\n", "crypt(5)"},
      {" " + good, "crypt(5)"},
      {"$6$saltsalt$", "crypt(5)"},                   // the setting alone
      {good.substr(0, good.size() - 5), "crypt(5)"},  // truncated
      {good + "xyz", "crypt(5)"},                     // too long
      {"$9$whatever$abc", "crypt(5)"},                // no such method
      {"abcdefghijklm", "unsupported"},               // traditional DES shape
  };
  // MD5 ("$1$") where this libcrypt still computes it: a legacy method.
  auto data = std::make_unique<crypt_data>();
  if (const char* md5 = crypt_rn("robot-unlock-1", "$1$saltsalt$", data.get(), sizeof(crypt_data)))
    cases.push_back({md5, "unsupported"});
  for (const Case& c : cases) {
    const std::string why = check_password_hash(c.hash);
    EXPECT_NE(why, "") << "'" << c.hash << "' accepted";
    EXPECT_NE(why.find(c.reason), std::string::npos) << "'" << c.hash << "': " << why;
    EXPECT_FALSE(verify_password("robot-unlock-1", c.hash)) << "'" << c.hash << "'";
  }
}

TEST(ShellPassword, WeakOrUnprintablePasswordsAreRefused) {
  for (const std::string p : {"", "short", "7chars!", "\xc3\xa4\xc3\xa4\xc3\xa4\xc3\xa4"})
    EXPECT_THROW(hash_password(p), std::invalid_argument) << "'" << p << "'";
  for (const std::string& p :
       {std::string("tab\there-ok?"), std::string("newline\n12"), std::string("nul\0byte12", 10),
        std::string("del\x7f"
                    "byte12")})
    EXPECT_THROW(hash_password(p), std::invalid_argument);
  EXPECT_THROW(hash_password(std::string(CRYPT_MAX_PASSPHRASE_SIZE, 'a')), std::invalid_argument);
  // Exactly 8 characters is enough, UTF-8 counted by character.
  EXPECT_NO_THROW(hash_password("8charsOK"));
  const std::string umlauts = "\xc3\xa4\xc3\xb6\xc3\xbc\xc3\x9f\xc3\xa4\xc3\xb6\xc3\xbc\xc3\x9f";
  EXPECT_TRUE(verify_password(umlauts, hash_password(umlauts)));
}

TEST(ShellPassword, GuardLocksAfterFiveFailuresAndUnlocksAfterTheLockout) {
  UnlockGuard g;  // 5 failures within 60 s lock for 60 s
  std::int64_t t = 1000 * kSecond;
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(g.allowed(t));
    g.record(false, t);
    t += kSecond;
  }
  EXPECT_TRUE(g.allowed(t));
  g.record(false, t);
  EXPECT_FALSE(g.allowed(t));
  EXPECT_EQ(g.locked_until_ns(), t + 60 * kSecond);
  EXPECT_FALSE(g.allowed(t + 60 * kSecond - 1));
  EXPECT_TRUE(g.allowed(t + 60 * kSecond));
  // After the lockout, a fresh set of tries.
  t += 60 * kSecond;
  for (int i = 0; i < 4; ++i) g.record(false, t + i);
  EXPECT_TRUE(g.allowed(t + 4));
}

TEST(ShellPassword, GuardSuccessResetsTheCount) {
  UnlockGuard g;
  std::int64_t t = 0;
  for (int i = 0; i < 4; ++i) g.record(false, t++);
  g.record(true, t++);
  EXPECT_EQ(g.recent_failures(), 0);
  for (int i = 0; i < 4; ++i) g.record(false, t++);
  EXPECT_TRUE(g.allowed(t)) << "4 + 4 failures with a success between must not lock";
  g.record(false, t);
  EXPECT_FALSE(g.allowed(t));
}

TEST(ShellPassword, GuardForgetsFailuresOutsideTheWindow) {
  UnlockGuard g(5, 60 * kSecond, 60 * kSecond);
  for (int i = 0; i < 20; ++i) {
    g.record(false, i * 20 * kSecond);  // 3 per minute
    EXPECT_TRUE(g.allowed(i * 20 * kSecond)) << i;
  }
}

TEST(ShellPassword, GuardAttemptsDuringLockoutCountAndRenewIt) {
  UnlockGuard g(3, 10 * kSecond, 30 * kSecond);
  for (int i = 0; i < 3; ++i) g.record(false, i);
  const std::int64_t first = g.locked_until_ns();
  ASSERT_FALSE(g.allowed(5 * kSecond));
  // Even a right password during the lockout is a failure: it was not to be checked.
  g.record(true, 5 * kSecond);
  g.record(false, 6 * kSecond);
  EXPECT_EQ(g.locked_until_ns(), first);
  g.record(false, 7 * kSecond);
  EXPECT_EQ(g.locked_until_ns(), 7 * kSecond + 30 * kSecond);
  EXPECT_FALSE(g.allowed(first));
}

TEST(ShellPassword, GuardRefusesBadParameters) {
  EXPECT_THROW(UnlockGuard(0), std::invalid_argument);
  EXPECT_THROW(UnlockGuard(5, 0), std::invalid_argument);
  EXPECT_THROW(UnlockGuard(5, kSecond, -1), std::invalid_argument);
}

}  // namespace
