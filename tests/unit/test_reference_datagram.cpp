// Reference datagram (docs/interfaces.md): parser rejection classes on hand-built bytes, encoder
// round trip, the contract checks, and the per-sender sequence check.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "../support/little_endian_bytes.hpp"
#include "../support/reference_test_samples.hpp"
#include "cablecue/daemon/reference_datagram.hpp"

namespace cablecue::daemon {
namespace {

using Bytes = testing::LittleEndianBytes;

std::vector<double> samples(int n) {
  return testing::distinct_samples(n);
}

std::vector<std::byte> hand_built(std::uint32_t magic, std::uint16_t version, std::uint16_t n,
                                  std::uint64_t seq, double t0, double dt,
                                  const std::vector<double>& values) {
  Bytes b;
  b.u(magic, 4);
  b.u(version, 2);
  b.u(n, 2);
  b.u(seq, 8);
  b.f64(t0);
  b.f64(dt);
  for (double v : values) b.f64(v);
  return b.b;
}

std::vector<std::byte> valid(int n, std::uint64_t seq = 7) {
  return hand_built(kDatagramMagic, 1, static_cast<std::uint16_t>(n), seq, 12.5, 0.01, samples(n));
}

DatagramStatus parse(const std::vector<std::byte>& bytes, const ReferenceBounds& bounds = {}) {
  static ReferenceDatagram out;  // 48 kB: not on the stack
  return parse_reference_datagram(bytes, bounds, out);
}

TEST(ReferenceDatagram, ParsesAValidSingleSampleAndHorizon) {
  ReferenceDatagram d;
  ASSERT_EQ(parse_reference_datagram(valid(1, 42), {}, d), DatagramStatus::kAccepted);
  EXPECT_EQ(d.sequence, 42u);
  EXPECT_EQ(d.count, 1);
  EXPECT_EQ(d.t0, 12.5);
  EXPECT_EQ(d.dt, 0.0);  // ignored for one sample
  EXPECT_EQ(d.sample(0)[2], -9.81);

  ASSERT_EQ(parse_reference_datagram(valid(1000), {}, d), DatagramStatus::kAccepted);
  EXPECT_EQ(d.count, 1000);
  EXPECT_EQ(d.dt, 0.01);
  const auto s = samples(1000);
  for (int k : {0, 1, 500, 999})
    for (int i = 0; i < 6; ++i) EXPECT_EQ(d.sample(k)[i], s[static_cast<std::size_t>(6 * k + i)]);
}

TEST(ReferenceDatagram, RejectsTooShort) {
  auto b = valid(1);
  b.resize(31);
  EXPECT_EQ(parse(b), DatagramStatus::kTooShort);
  EXPECT_EQ(parse({}), DatagramStatus::kTooShort);
}

TEST(ReferenceDatagram, RejectsBadMagicAndVersion) {
  EXPECT_EQ(parse(hand_built(0x52464343, 1, 1, 1, 0, 0, samples(1))), DatagramStatus::kBadMagic);
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 3, 1, 1, 0, 0, samples(1))),
            DatagramStatus::kBadVersion);
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 0, 1, 1, 0, 0, samples(1))),
            DatagramStatus::kBadVersion);
}

TEST(ReferenceDatagram, RejectsSampleCountOutOfRange) {
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 0, 1, 0, 0, {})), DatagramStatus::kCountOutOfRange);
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 1001, 1, 0, 0.01, samples(1001))),
            DatagramStatus::kCountOutOfRange);
}

TEST(ReferenceDatagram, RejectsSizeMismatchForN) {
  auto b = hand_built(kDatagramMagic, 1, 2, 1, 0, 0.01, samples(1));  // says 2, carries 1
  EXPECT_EQ(parse(b), DatagramStatus::kSizeMismatch);
  b = valid(3);
  b.push_back(std::byte{0});  // one byte too many
  EXPECT_EQ(parse(b), DatagramStatus::kSizeMismatch);
  b = valid(3);
  b.pop_back();
  EXPECT_EQ(parse(b), DatagramStatus::kSizeMismatch);
}

TEST(ReferenceDatagram, RejectsNonFiniteValues) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (std::size_t i : {0u, 5u, 6u * 3 + 2}) {
    auto s = samples(4);
    s[i] = nan;
    EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 4, 1, 0, 0.01, s)), DatagramStatus::kNonFinite);
    s[i] = -inf;
    EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 4, 1, 0, 0.01, s)), DatagramStatus::kNonFinite);
  }
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 1, 1, inf, 0, samples(1))),
            DatagramStatus::kNonFinite);
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 2, 1, 0, nan, samples(2))),
            DatagramStatus::kNonFinite);
  // dt is ignored for one sample, whatever it holds.
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 1, 1, 0, nan, samples(1))),
            DatagramStatus::kAccepted);
}

TEST(ReferenceDatagram, RejectsValuesOutOfTheConfiguredBounds) {
  ReferenceBounds bounds;  // 50 m/s², 10 rad/s
  auto s = samples(1);
  s[0] = 50.0;
  s[3] = -10.0;
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 1, 1, 0, 0, s), bounds), DatagramStatus::kAccepted);
  s[0] = 50.001;
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 1, 1, 0, 0, s), bounds),
            DatagramStatus::kOutOfRange);
  s[0] = 1.0;
  s[4] = 10.01;
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 1, 1, 0, 0, s), bounds),
            DatagramStatus::kOutOfRange);
  bounds.angular_velocity_max = 20.0;  // the bounds are settings
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 1, 1, 0, 0, s), bounds), DatagramStatus::kAccepted);
}

TEST(ReferenceDatagram, RejectsInvalidSpacingOnlyForHorizons) {
  for (double dt : {0.0, -0.05, 1e-4, 1.5})
    EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 3, 1, 0, dt, samples(3))),
              DatagramStatus::kBadSpacing)
        << dt;
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 1, 1, 0, 0.0, samples(1))),
            DatagramStatus::kAccepted);
  EXPECT_EQ(parse(hand_built(kDatagramMagic, 1, 3, 1, 0, 1.0, samples(3))),
            DatagramStatus::kAccepted);
}

TEST(ReferenceDatagram, EncoderMatchesHandBuiltBytesAndRoundTrips) {
  for (int n : {1, 2, 40, 1000}) {
    const auto s = samples(n);
    const auto encoded = encode_reference_datagram(99, 3.25, 0.05, s, n);
    const auto expected =
        hand_built(kDatagramMagic, 1, static_cast<std::uint16_t>(n), 99, 3.25, 0.05, s);
    ASSERT_EQ(encoded, expected) << n;
    static ReferenceDatagram d;
    ASSERT_EQ(parse_reference_datagram(encoded, {}, d), DatagramStatus::kAccepted);
    EXPECT_EQ(d.sequence, 99u);
    EXPECT_EQ(d.t0, 3.25);
    EXPECT_EQ(d.count, n);
    EXPECT_TRUE(std::equal(s.begin(), s.end(), d.values.begin()));
  }
  std::vector<std::byte> small(40);
  EXPECT_EQ(encode_reference_datagram(1, 0, 0, samples(1), 1, small), 0u);
  EXPECT_TRUE(encode_reference_datagram(1, 0, 0, samples(1), 0).empty());
  EXPECT_TRUE(encode_reference_datagram(1, 0, 0, samples(1), 2).empty());  // too few samples
}

TEST(ReferenceDatagram, StatusNamesAreDistinct) {
  std::vector<std::string> names;
  for (int i = 0; i < kDatagramStatusCount; ++i)
    names.emplace_back(to_string(static_cast<DatagramStatus>(i)));
  std::sort(names.begin(), names.end());
  EXPECT_EQ(std::unique(names.begin(), names.end()), names.end());
  EXPECT_STREQ(to_string(DatagramStatus::kOldSequence), "old_sequence");
}

TEST(ReferenceDatagram, EncodedFilesPassTheContractChecks) {
  const std::string checker = std::string(CABLECUE_SOURCE_DIR) + "/tests/cablecue_test/contract.py";
  ASSERT_TRUE(std::filesystem::exists(checker)) << checker;
  const auto dir =
      std::filesystem::temp_directory_path() / ("cablecue-datagram-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  auto write = [&](const std::string& name, const std::vector<std::byte>& bytes) {
    const auto path = dir / name;
    std::ofstream(path, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()),
               static_cast<std::streamsize>(bytes.size()));
    return path;
  };
  auto check = [&](const std::filesystem::path& file) {
    const std::string cmd =
        "/usr/bin/python3 " + checker + " datagram " + file.string() + " >/dev/null";
    const int rc = std::system(cmd.c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  };
  EXPECT_EQ(check(write("one.bin", encode_reference_datagram(1, 0.0, 0.0, samples(1), 1))), 0);
  EXPECT_EQ(check(write("horizon.bin", encode_reference_datagram(2, 1.0, 0.05, samples(41), 41))),
            0);
  auto bad = encode_reference_datagram(3, 0.0, 0.05, samples(2), 2);
  bad.pop_back();
  EXPECT_EQ(check(write("bad.bin", bad)), 1);  // the checker does check
  std::filesystem::remove_all(dir);
}

TEST(SequenceTracker, RequiresStrictlyIncreasingSequencePerSender) {
  SequenceTracker t(1'000'000'000);
  const std::uint32_t a = 0x7F000001;
  EXPECT_TRUE(t.accept(a, 5000, 10, 0));
  EXPECT_FALSE(t.accept(a, 5000, 10, 1));  // replayed
  EXPECT_FALSE(t.accept(a, 5000, 9, 2));   // old
  EXPECT_TRUE(t.accept(a, 5000, 11, 3));
  EXPECT_TRUE(t.accept(a, 5001, 1, 4));  // another sender (port) has its own sequence
  EXPECT_TRUE(t.accept(a + 1, 5000, 1, 5));
  EXPECT_FALSE(t.would_accept(a, 5000, 11, 6));
  EXPECT_TRUE(t.would_accept(a, 5000, 12, 6));
}

TEST(SequenceTracker, ForgetsASilentSenderSoItMayRestart) {
  SequenceTracker t(1'000'000'000);
  EXPECT_TRUE(t.accept(1, 1, 500, 0));
  EXPECT_FALSE(t.accept(1, 1, 1, 900'000'000));  // 0.9 s: still remembered
  EXPECT_TRUE(t.accept(1, 1, 501, 1'000'000'000));
  EXPECT_TRUE(t.accept(1, 1, 1, 2'000'000'001));  // silent > 1 s: restart accepted
}

TEST(SequenceTracker, ReplacesTheLeastRecentlyHeardSenderWhenFull) {
  SequenceTracker t(1'000'000'000'000);
  for (std::uint16_t p = 0; p < SequenceTracker::kMaxSenders; ++p)
    ASSERT_TRUE(t.accept(1, p, 100, p));
  EXPECT_TRUE(t.accept(1, 1000, 100, 100));  // evicts port 0 (heard at t = 0)
  EXPECT_TRUE(t.accept(1, 0, 1, 101));       // so port 0 starts afresh
  EXPECT_FALSE(t.accept(1, 5, 100, 102));    // port 5 still remembered
}

}  // namespace
}  // namespace cablecue::daemon
