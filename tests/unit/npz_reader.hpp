#pragma once
// Reads one 2-D float32 array from a NumPy .npz file (a zip of .npy files), for ground-truth
// disparities shipped by Debian's python3-skimage. Such members are usually deflated; the
// product links no zlib (OpenCV's copy is not an interface of ours), so a small inflater
// (RFC 1951, after Mark Adler's puff.c) lives here. Its output is checked against the CRC-32
// the zip directory records, so a decoding bug cannot pass silently.
#include <array>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace nearfar::test_npz {

class Inflater {
 public:
  Inflater(const std::uint8_t* data, std::size_t size) : in_(data), size_(size) {}

  std::vector<std::uint8_t> run(std::size_t expected_size) {
    out_.reserve(expected_size);
    int last = 0;
    while (!last) {
      last = bits(1);
      const int type = bits(2);
      if (type == 0) {
        stored();
      } else if (type == 1) {
        fixed();
      } else if (type == 2) {
        dynamic();
      } else {
        fail("invalid block type");
      }
    }
    return std::move(out_);
  }

 private:
  struct Huffman {
    std::array<short, 16> count{};
    std::vector<short> symbol;
  };

  [[noreturn]] static void fail(const char* what) {
    throw std::runtime_error(std::string("inflate: ") + what);
  }
  int bits(int need) {
    while (bit_count_ < need) {
      if (pos_ >= size_) fail("input ends early");
      bit_buf_ |= static_cast<std::uint32_t>(in_[pos_++]) << bit_count_;
      bit_count_ += 8;
    }
    const int v = static_cast<int>(bit_buf_ & ((1u << need) - 1));
    bit_buf_ >>= need;
    bit_count_ -= need;
    return v;
  }
  static Huffman build(const short* lengths, int n) {
    Huffman h;
    h.symbol.resize(static_cast<std::size_t>(n));
    for (int s = 0; s < n; ++s) ++h.count[static_cast<std::size_t>(lengths[s])];
    h.count[0] = 0;
    std::array<short, 16> offs{};
    for (int len = 1; len < 15; ++len) offs[len + 1] = static_cast<short>(offs[len] + h.count[len]);
    for (int s = 0; s < n; ++s)
      if (lengths[s] != 0)
        h.symbol[static_cast<std::size_t>(offs[lengths[s]]++)] = static_cast<short>(s);
    return h;
  }
  // Huffman codes are packed from their most significant bit: read one bit at a time.
  int decode(const Huffman& h) {
    int code = 0, first = 0, index = 0;
    for (int len = 1; len <= 15; ++len) {
      code |= bits(1);
      const int count = h.count[static_cast<std::size_t>(len)];
      if (code - count < first) return h.symbol[static_cast<std::size_t>(index + (code - first))];
      index += count;
      first = (first + count) << 1;
      code <<= 1;
    }
    fail("bad Huffman code");
  }
  void stored() {
    bit_buf_ = 0;
    bit_count_ = 0;
    if (pos_ + 4 > size_) fail("input ends early");
    const unsigned len = in_[pos_] | (in_[pos_ + 1] << 8);
    const unsigned nlen = in_[pos_ + 2] | (in_[pos_ + 3] << 8);
    pos_ += 4;
    if (len != (~nlen & 0xffffu)) fail("stored block length check");
    if (pos_ + len > size_) fail("input ends early");
    out_.insert(out_.end(), in_ + pos_, in_ + pos_ + len);
    pos_ += len;
  }
  void codes(const Huffman& lencode, const Huffman& distcode) {
    static constexpr short kLenBase[29] = {3,  4,  5,  6,   7,   8,   9,   10,  11, 13,
                                           15, 17, 19, 23,  27,  31,  35,  43,  51, 59,
                                           67, 83, 99, 115, 131, 163, 195, 227, 258};
    static constexpr short kLenExtra[29] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2,
                                            2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
    static constexpr int kDistBase[30] = {
        1,   2,   3,   4,   5,   7,    9,    13,   17,   25,   33,   49,   65,    97,    129,
        193, 257, 385, 513, 769, 1025, 1537, 2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577};
    static constexpr short kDistExtra[30] = {0, 0, 0, 0, 1, 1, 2, 2,  3,  3,  4,  4,  5,  5,  6,
                                             6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13};
    for (;;) {
      int symbol = decode(lencode);
      if (symbol < 256) {
        out_.push_back(static_cast<std::uint8_t>(symbol));
      } else if (symbol == 256) {
        return;
      } else {
        symbol -= 257;
        if (symbol >= 29) fail("bad length symbol");
        const int len = kLenBase[symbol] + bits(kLenExtra[symbol]);
        const int ds = decode(distcode);
        if (ds >= 30) fail("bad distance symbol");
        const std::size_t dist = static_cast<std::size_t>(kDistBase[ds] + bits(kDistExtra[ds]));
        if (dist > out_.size()) fail("distance too far back");
        for (int i = 0; i < len; ++i) out_.push_back(out_[out_.size() - dist]);
      }
    }
  }
  void fixed() {
    short lengths[288 + 30];
    for (int s = 0; s < 288; ++s) lengths[s] = s < 144 ? 8 : s < 256 ? 9 : s < 280 ? 7 : 8;
    for (int s = 0; s < 30; ++s) lengths[288 + s] = 5;
    codes(build(lengths, 288), build(lengths + 288, 30));
  }
  void dynamic() {
    static constexpr int kOrder[19] = {16, 17, 18, 0, 8,  7, 9,  6, 10, 5,
                                       11, 4,  12, 3, 13, 2, 14, 1, 15};
    const int nlen = bits(5) + 257, ndist = bits(5) + 1, ncode = bits(4) + 4;
    if (nlen > 286 || ndist > 30) fail("bad code counts");
    short lengths[320] = {};
    for (int i = 0; i < ncode; ++i) lengths[kOrder[i]] = static_cast<short>(bits(3));
    const Huffman lencode = build(lengths, 19);
    int index = 0;
    while (index < nlen + ndist) {
      int symbol = decode(lencode);
      if (symbol < 16) {
        lengths[index++] = static_cast<short>(symbol);
        continue;
      }
      short value = 0;
      int repeat = 0;
      if (symbol == 16) {
        if (index == 0) fail("repeat with no previous length");
        value = lengths[index - 1];
        repeat = 3 + bits(2);
      } else if (symbol == 17) {
        repeat = 3 + bits(3);
      } else {
        repeat = 11 + bits(7);
      }
      if (index + repeat > nlen + ndist) fail("too many lengths");
      while (repeat--) lengths[index++] = value;
    }
    codes(build(lengths, nlen), build(lengths + nlen, ndist));
  }

  const std::uint8_t* in_;
  std::size_t size_, pos_ = 0;
  std::uint32_t bit_buf_ = 0;
  int bit_count_ = 0;
  std::vector<std::uint8_t> out_;
};

inline std::uint32_t crc32(const std::vector<std::uint8_t>& data) {
  std::array<std::uint32_t, 256> table{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = c & 1 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    table[i] = c;
  }
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::uint8_t b : data) c = table[(c ^ b) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

// The member `name` (e.g. "arr_0.npy") of the .npz at `path`, as a CV_32F rows x cols matrix.
inline cv::Mat read_npz_float32(const std::string& path, const std::string& name) {
  auto fail = [&](const std::string& what) -> void {
    throw std::runtime_error(path + ": " + what);
  };
  std::ifstream f(path, std::ios::binary);
  if (!f) fail("cannot open");
  const std::vector<std::uint8_t> zip((std::istreambuf_iterator<char>(f)), {});
  auto u16 = [&](std::size_t at) -> std::uint32_t {
    if (at + 2 > zip.size()) fail("truncated zip");
    return zip[at] | (zip[at + 1] << 8);
  };
  auto u32 = [&](std::size_t at) -> std::uint32_t { return u16(at) | (u16(at + 2) << 16); };
  // End of central directory: the last record with its signature (no zip comment expected).
  std::size_t eocd = zip.size() >= 22 ? zip.size() - 22 : 0;
  while (eocd > 0 && u32(eocd) != 0x06054b50u) --eocd;
  if (u32(eocd) != 0x06054b50u) fail("not a zip file");
  std::size_t at = u32(eocd + 16);
  for (std::uint32_t i = 0, n = u16(eocd + 10); i < n; ++i) {
    if (u32(at) != 0x02014b50u) fail("bad zip central directory");
    const std::uint32_t method = u16(at + 10), crc = u32(at + 16), csize = u32(at + 20),
                        usize = u32(at + 24), nlen = u16(at + 28), xlen = u16(at + 30),
                        clen = u16(at + 32), local = u32(at + 42);
    const std::string member(zip.begin() + static_cast<long>(at + 46),
                             zip.begin() + static_cast<long>(at + 46 + nlen));
    at += 46 + nlen + xlen + clen;
    if (member != name) continue;
    if (csize == 0xFFFFFFFFu || usize == 0xFFFFFFFFu) fail("zip64 members are not supported");
    const std::size_t data = local + 30 + u16(local + 26) + u16(local + 28);
    if (data + csize > zip.size()) fail("truncated zip member");
    std::vector<std::uint8_t> npy;
    if (method == 0) {
      npy.assign(zip.begin() + static_cast<long>(data),
                 zip.begin() + static_cast<long>(data + csize));
    } else if (method == 8) {
      npy = Inflater(zip.data() + data, csize).run(usize);
    } else {
      fail("zip method " + std::to_string(method) + " is not stored or deflated");
    }
    if (npy.size() != usize || crc32(npy) != crc) fail(name + ": CRC-32 mismatch after inflate");
    if (npy.size() < 10 || std::memcmp(npy.data(), "\x93NUMPY", 6) != 0) fail(name + ": not .npy");
    const bool v1 = npy[6] == 1;
    const std::size_t hstart = v1 ? 10 : 12;
    if (npy.size() < hstart) fail(name + ": truncated .npy header");
    const std::size_t hlen =
        v1 ? (npy[8] | (npy[9] << 8))
           : (npy[8] | (npy[9] << 8) | (npy[10] << 16) | (static_cast<std::size_t>(npy[11]) << 24));
    const std::size_t body = hstart + hlen;
    if (npy.size() < body) fail(name + ": truncated .npy header");
    const std::string header(npy.begin() + static_cast<long>(hstart),
                             npy.begin() + static_cast<long>(body));
    if (header.find("'descr': '<f4'") == std::string::npos ||
        header.find("'fortran_order': False") == std::string::npos)
      fail(name + ": expected little-endian float32 in C order, header " + header);
    int rows = 0, cols = 0;
    const std::size_t s = header.find("'shape': (");
    if (s == std::string::npos || std::sscanf(header.c_str() + s + 10, "%d, %d", &rows, &cols) != 2)
      fail(name + ": expected a 2-D shape, header " + header);
    if (npy.size() != body + static_cast<std::size_t>(rows) * cols * 4)
      fail(name + ": size mismatch");
    cv::Mat out(rows, cols, CV_32F);
    std::memcpy(out.data, npy.data() + body, static_cast<std::size_t>(rows) * cols * 4);
    return out;
  }
  fail("no member " + name);
  return {};
}

}  // namespace nearfar::test_npz
