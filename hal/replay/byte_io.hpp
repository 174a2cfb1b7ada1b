#pragma once
// Little-endian byte writing and bounds-checked reading for the log codec. Internal to
// hal/replay.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

namespace nearfar::replay::bytes {

// Little-endian writer appending to a byte vector.
class Out {
 public:
  explicit Out(std::vector<std::uint8_t>& v) : v_(v) {}
  void u8(std::uint8_t x) { v_.push_back(x); }
  void u16(std::uint16_t x) { le(x, 2); }
  void u32(std::uint32_t x) { le(x, 4); }
  void u64(std::uint64_t x) { le(x, 8); }
  void i32(std::int32_t x) { u32(static_cast<std::uint32_t>(x)); }
  void i64(std::int64_t x) { u64(static_cast<std::uint64_t>(x)); }
  void f32(float x) {
    std::uint32_t b;
    std::memcpy(&b, &x, 4);
    u32(b);
  }
  void f64(double x) {
    std::uint64_t b;
    std::memcpy(&b, &x, 8);
    u64(b);
  }
  void bytes(const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    v_.insert(v_.end(), b, b + n);
  }

 private:
  void le(std::uint64_t x, int n) {
    for (int i = 0; i < n; ++i) v_.push_back(static_cast<std::uint8_t>(x >> (8 * i)));
  }
  std::vector<std::uint8_t>& v_;
};

// Little-endian reader over one payload; any read past the end sets !ok() and yields zeros.
class In {
 public:
  In(const std::uint8_t* p, std::size_t n) : p_(p), n_(n) {}
  std::uint8_t u8() { return static_cast<std::uint8_t>(le(1)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(le(4)); }
  std::uint64_t u64() { return le(8); }
  std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
  std::int64_t i64() { return static_cast<std::int64_t>(u64()); }
  float f32() {
    const std::uint32_t b = u32();
    float x;
    std::memcpy(&x, &b, 4);
    return x;
  }
  double f64() {
    const std::uint64_t b = u64();
    double x;
    std::memcpy(&x, &b, 8);
    return x;
  }
  const std::uint8_t* take(std::size_t n) {
    if (n > n_ - pos_) {
      ok_ = false;
      return nullptr;
    }
    const std::uint8_t* p = p_ + pos_;
    pos_ += n;
    return p;
  }
  bool ok() const { return ok_; }
  // The whole payload was consumed exactly: a layout mismatch fails either way.
  bool done() const { return ok_ && pos_ == n_; }

 private:
  std::uint64_t le(int n) {
    const std::uint8_t* b = take(static_cast<std::size_t>(n));
    if (!b) return 0;
    std::uint64_t x = 0;
    for (int i = 0; i < n; ++i) x |= static_cast<std::uint64_t>(b[i]) << (8 * i);
    return x;
  }
  const std::uint8_t* p_;
  std::size_t n_, pos_ = 0;
  bool ok_ = true;
};

inline std::uint32_t read_u32(const std::uint8_t* b) {
  return static_cast<std::uint32_t>(b[0]) | static_cast<std::uint32_t>(b[1]) << 8 |
         static_cast<std::uint32_t>(b[2]) << 16 | static_cast<std::uint32_t>(b[3]) << 24;
}
inline std::uint16_t read_u16(const std::uint8_t* b) {
  return static_cast<std::uint16_t>(b[0] | b[1] << 8);
}

}  // namespace nearfar::replay::bytes
