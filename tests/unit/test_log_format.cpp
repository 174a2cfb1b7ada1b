// The recorder's log codec: CRC-32, the byte layout, bit-exact round trips, and a reader that
// classifies every cut and every flipped byte instead of misreading it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "hal/replay/log_format.hpp"

using namespace nearfar;
using namespace nearfar::replay;

namespace {

RecordView only_record(const std::vector<std::uint8_t>& bytes) {
  RecordView r;
  std::string problem;
  EXPECT_EQ(next_record(bytes.data(), bytes.size(), 0, r, problem), Scan::ok) << problem;
  EXPECT_EQ(r.bytes, bytes.size());
  return r;
}

hal::RangeScan odd_scan() {
  hal::RangeScan s;
  s.stamp_ns = -5;  // stamps may precede the recording's start
  s.time_increment_ns = 69'444;
  s.angle_min = -2.35f;
  s.angle_increment = 0.0043633f;
  s.range_min = 0.02f;
  s.range_max = 30.f;
  s.count = 5;
  s.seq = 1ull << 40;
  const float inf = std::numeric_limits<float>::infinity();
  s.ranges = {1.5f, inf, -inf, std::numeric_limits<float>::quiet_NaN(), 29.999f};
  return s;
}

}  // namespace

TEST(LogFormat, Crc32IsZlibs) {
  const char* check = "123456789";
  EXPECT_EQ(crc32(reinterpret_cast<const std::uint8_t*>(check), 9), 0xCBF43926u);
  // Chained over pieces equals one pass.
  const auto* b = reinterpret_cast<const std::uint8_t*>(check);
  EXPECT_EQ(crc32(b + 4, 5, crc32(b, 4)), 0xCBF43926u);
  EXPECT_EQ(crc32(nullptr, 0), 0u);
}

TEST(LogFormat, CommandRecordByteLayoutIsLittleEndian) {
  std::vector<std::uint8_t> v;
  append_record(v, 0x0102030405060708, hal::WheelCommand{1.0, -0.5, 42});
  ASSERT_EQ(v.size(), 12u + 32u + 4u);
  const std::vector<std::uint8_t> head = {'N', 'F', 'R', 'C', 7, 0, 1, 0, 32, 0, 0, 0,
                                          8,   7,   6,   5,   4, 3, 2, 1, 42, 0, 0, 0};
  EXPECT_EQ(std::vector<std::uint8_t>(v.begin(), v.begin() + 24), head);
  double left;
  std::memcpy(&left, v.data() + 28, 8);  // this test runs on little-endian hosts only
  EXPECT_EQ(left, 1.0);
  const std::uint32_t crc = crc32(v.data(), v.size() - 4);
  EXPECT_EQ(v[v.size() - 4], crc & 0xFF);
  EXPECT_EQ(v[v.size() - 1], crc >> 24);
}

TEST(LogFormat, EveryTypeRoundTripsBitExact) {
  std::vector<std::uint8_t> v;
  LogHeader h;
  h.start_ns = 123;
  h.calibration.width = 160;
  h.calibration.height = 120;
  h.calibration.fx = h.calibration.fy = 133.3;
  h.calibration.cx = 79.5;
  h.calibration.camera_pitch_deg = 12.0;
  h.scanner_mount = {0.4, 0.0, 0.3, 0.01};
  h.drive_limits = {0.55, 1.3, 1.0};
  h.description = "world field, seed 7";
  append_record(v, h);
  LogHeader h2;
  ASSERT_TRUE(decode(only_record(v), h2));
  EXPECT_EQ(h2.start_ns, 123);
  EXPECT_EQ(h2.calibration.cx, 79.5);
  EXPECT_EQ(h2.calibration.camera_pitch_deg, 12.0);
  EXPECT_EQ(h2.scanner_mount.x, 0.4);
  EXPECT_EQ(h2.drive_limits.track_m, 0.55);
  EXPECT_EQ(h2.description, h.description);
  EXPECT_EQ(record_stamp(only_record(v)), 0);

  v.clear();
  const hal::RangeScan s = odd_scan();
  append_record(v, 777, s);
  hal::RangeScan s2;
  const RecordView r = only_record(v);
  ASSERT_TRUE(decode(r, s2));
  EXPECT_EQ(record_stamp(r), 777);
  EXPECT_EQ(r.size, 8u + 44u + 5u * 4u);  // only `count` ranges are stored
  EXPECT_EQ(s2.count, 5);
  EXPECT_EQ(s2.stamp_ns, -5);
  EXPECT_EQ(s2.seq, s.seq);
  EXPECT_EQ(std::memcmp(s2.ranges.data(), s.ranges.data(), 5 * sizeof(float)), 0);  // NaN too

  v.clear();
  append_record(v, 9, FrameRecord{3, 100, 101, 2});
  FrameRecord f;
  ASSERT_TRUE(decode(only_record(v), f));
  EXPECT_EQ(f.seq, 3u);
  EXPECT_EQ(f.right_stamp_ns, 101);
  EXPECT_EQ(f.index, 2u);
  EXPECT_EQ(record_stamp(only_record(v)), 9);

  v.clear();
  hal::PoseEstimate p;
  p.stamp_ns = 55;
  p.pose = {1.25, -3.5, 0.1};
  p.sigma_yaw_rad = 0.02;
  p.seq = 8;
  append_record(v, 56, p);
  hal::PoseEstimate p2;
  ASSERT_TRUE(decode(only_record(v), p2));
  EXPECT_EQ(p2.pose.y, -3.5);
  EXPECT_EQ(p2.sigma_yaw_rad, 0.02);
  EXPECT_EQ(p2.seq, 8u);

  v.clear();
  append_record(v, 1, hal::BumperState{50, true, 3, 4});
  hal::BumperState b;
  ASSERT_TRUE(decode(only_record(v), b));
  EXPECT_TRUE(b.pressed);
  EXPECT_EQ(b.presses, 3u);

  v.clear();
  hal::WheelOdometry o;
  o.stamp_ns = 10;
  o.left_m = 0.1 + 0.2;  // not exactly representable in decimal: must survive exactly
  o.right_mps = -1e-300;
  o.seq = 2;
  append_record(v, 11, o);
  hal::WheelOdometry o2;
  ASSERT_TRUE(decode(only_record(v), o2));
  EXPECT_EQ(o2.left_m, 0.1 + 0.2);
  EXPECT_EQ(o2.right_mps, -1e-300);

  v.clear();
  append_record(v, DropCounts{1, 2, 3, 4, 5, 6});
  DropCounts d{};
  ASSERT_TRUE(decode(only_record(v), d));
  EXPECT_EQ(d[5], 6u);
}

TEST(LogFormat, DecodeRefusesTheWrongTypeOrLayout) {
  std::vector<std::uint8_t> v;
  append_record(v, 0, hal::WheelCommand{});
  hal::PoseEstimate p;
  EXPECT_FALSE(decode(only_record(v), p));
  RecordView r = only_record(v);
  r.size -= 1;  // a payload one byte short of the layout
  hal::WheelCommand c;
  EXPECT_FALSE(decode(r, c));
  r = only_record(v);
  r.version = 2;  // a layout this build does not know
  EXPECT_FALSE(decode(r, c));
  // A scan whose count claims more beams than there are.
  v.clear();
  hal::RangeScan s = odd_scan();
  append_record(v, 0, s);
  r = only_record(v);
  r.size -= 4;
  EXPECT_FALSE(decode(r, s));
}

TEST(LogFormat, EveryCutIsTruncatedAndEveryFlipIsCaught) {
  std::vector<std::uint8_t> v;
  append_record(v, 5, odd_scan());
  const std::size_t whole = v.size();
  append_record(v, 6, hal::WheelCommand{0.5, 0.5, 6});
  RecordView r;
  std::string problem;
  for (std::size_t cut = 1; cut < whole; ++cut) {
    ASSERT_EQ(next_record(v.data(), cut, 0, r, problem), Scan::truncated) << "cut " << cut;
    EXPECT_NE(problem.find(cut < 12 ? "partial record header" : "partial scan record"),
              std::string::npos)
        << problem;
  }
  EXPECT_EQ(next_record(v.data(), whole, 0, r, problem), Scan::ok);
  EXPECT_EQ(next_record(v.data(), whole, whole, r, problem), Scan::end);
  for (std::size_t i = 0; i < whole; ++i) {
    std::vector<std::uint8_t> bad = v;
    bad[i] ^= 0x10;
    const Scan s = next_record(bad.data(), bad.size(), 0, r, problem);
    // A flipped length byte may make the record claim more than the buffer holds.
    EXPECT_TRUE(s == Scan::corrupt || s == Scan::truncated) << "byte " << i;
  }
}
