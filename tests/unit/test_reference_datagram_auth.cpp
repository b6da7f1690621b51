// Authenticated reference datagrams (version 2, docs/interfaces.md): the signing encoder against
// an HMAC-SHA-256 computed by OpenSSL, round trips, every single-byte tampering, key id, the time
// window both ways, the sizes of version 2, the check order, and no allocation while parsing.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "../support/allocation_counter.hpp"
#include "../support/little_endian_bytes.hpp"
#include "../support/reference_test_samples.hpp"
#include "cablecue/daemon/reference_datagram.hpp"

namespace cablecue::daemon {
namespace {

using Bytes = testing::LittleEndianBytes;

ReferenceKey counting_key() {  // 00 01 02 … 1f
  ReferenceKey key{};
  for (std::size_t i = 0; i < key.size(); ++i) key[i] = static_cast<unsigned char>(i);
  return key;
}

ReferenceAuthentication auth_on(std::uint32_t key_id = 7, double window_s = 1.0) {
  ReferenceAuthentication a;
  a.enabled = true;
  a.key_id = key_id;
  a.key = counting_key();
  a.time_window_s = window_s;
  return a;
}

std::vector<double> samples(int n) {
  return testing::distinct_samples(n);
}

constexpr std::int64_t kSent = 1'700'000'000'123'456'789;  // 2023-11-14, ns since the epoch

std::vector<std::byte> signed_datagram(int n, std::uint32_t key_id = 7, std::int64_t sent = kSent,
                                       const ReferenceKey& key = counting_key()) {
  return encode_reference_datagram(5, 12.5, 0.01, samples(n), n, key, key_id, sent);
}

ReferenceDatagram& scratch() {
  static ReferenceDatagram d;  // 48 kB: not on the stack
  return d;
}

DatagramStatus parse(const std::vector<std::byte>& bytes, const ReferenceAuthentication* auth,
                     std::int64_t now = kSent) {
  return parse_reference_datagram(bytes, {}, scratch(), auth, now);
}

TEST(AuthenticatedDatagram, EncoderMatchesHandBuiltBytesAndOpensslHmac) {
  Bytes b;
  b.u(kDatagramMagic, 4);
  b.u(2, 2);  // version
  b.u(2, 2);  // n
  b.u(42, 8);
  b.f64(12.5);
  b.f64(0.01);
  const std::vector<double> values{0.5, -0.25, -9.75, 0.125, -0.0625, 0.03125,
                                   1.5, -1.25, -9.5,  0.25,  -0.125,  0.0625};
  for (double v : values) b.f64(v);
  b.u(7, 4);  // key_id
  b.u(0, 4);  // reserved
  b.u(static_cast<std::uint64_t>(kSent), 8);
  ASSERT_EQ(b.b.size(), 32u + 2 * 48 + 16);
  // The bytes above written to a file (Python: struct.pack("<IHHQdd", 0x43434652, 2, 2, 42,
  // 12.5, 0.01) + the samples as "<6d" + struct.pack("<IIq", 7, 0, 1700000000123456789)) and
  //   K=000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f
  //   openssl dgst -sha256 -mac HMAC -macopt hexkey:$K FILE
  b.hex("92767d0462d79bafd3b8f91b58fd22eb5303ebea6737c5eac36321f69559f28e");

  const auto encoded =
      encode_reference_datagram(42, 12.5, 0.01, values, 2, counting_key(), 7, kSent);
  ASSERT_EQ(encoded.size(), authenticated_datagram_size(2));
  EXPECT_EQ(encoded, b.b);

  const ReferenceAuthentication auth = auth_on();
  ASSERT_EQ(parse(b.b, &auth), DatagramStatus::kAccepted);
  const ReferenceDatagram& d = scratch();
  EXPECT_EQ(d.version, 2);
  EXPECT_EQ(d.key_id, 7u);
  EXPECT_EQ(d.sent_unix_ns, kSent);
  EXPECT_TRUE(d.authenticated);
  EXPECT_EQ(d.sequence, 42u);
  EXPECT_EQ(d.count, 2);
  EXPECT_EQ(d.sample(1)[2], -9.5);
}

TEST(AuthenticatedDatagram, SignedDatagramsRoundTrip) {
  const ReferenceAuthentication auth = auth_on();
  for (int n : {1, 2, 41, 1000}) {
    SCOPED_TRACE(n);
    const auto bytes = signed_datagram(n);
    ASSERT_EQ(bytes.size(), 32u + 48u * static_cast<std::size_t>(n) + 48u);
    ASSERT_EQ(parse(bytes, &auth), DatagramStatus::kAccepted);
    const ReferenceDatagram& d = scratch();
    EXPECT_TRUE(d.authenticated);
    EXPECT_EQ(d.version, kDatagramVersionAuthenticated);
    EXPECT_EQ(d.sequence, 5u);
    EXPECT_EQ(d.t0, 12.5);
    EXPECT_EQ(d.count, n);
    const auto s = samples(n);
    EXPECT_TRUE(std::equal(s.begin(), s.end(), d.values.begin()));
  }
  EXPECT_EQ(kDatagramMaxBytes, authenticated_datagram_size(kDatagramMaxSamples));
}

// Which check a flipped bit at `offset` of a signed two-sample datagram must fail.
DatagramStatus expected_after_flip(std::size_t offset) {
  const std::size_t trailer = datagram_size(2);
  if (offset < 4) return DatagramStatus::kBadMagic;
  if (offset < 6) return DatagramStatus::kBadVersion;    // 2 → 3, or 2 + 256
  if (offset < 8) return DatagramStatus::kSizeMismatch;  // n = 3 or 258
  if (offset < trailer) return DatagramStatus::kBadMac;  // sequence, t0, dt, samples
  if (offset < trailer + 4) return DatagramStatus::kUnknownKey;
  if (offset < trailer + 8) return DatagramStatus::kBadReserved;
  return DatagramStatus::kBadMac;  // sent_unix_ns and the MAC itself
}

TEST(AuthenticatedDatagram, EverySingleTamperedByteIsRejected) {
  const ReferenceAuthentication auth = auth_on();
  const auto good = signed_datagram(2);
  ASSERT_EQ(parse(good, &auth), DatagramStatus::kAccepted);
  for (std::size_t i = 0; i < good.size(); ++i) {
    for (std::byte flip : {std::byte{0x01}, std::byte{0x80}}) {
      auto bad = good;
      bad[i] ^= flip;
      DatagramStatus expected = expected_after_flip(i);
      // The top bit of n's high byte makes n > 1000.
      if (i == 7 && flip == std::byte{0x80}) expected = DatagramStatus::kCountOutOfRange;
      EXPECT_EQ(parse(bad, &auth), expected) << "byte " << i << " ^ " << std::to_integer<int>(flip);
    }
  }
}

TEST(AuthenticatedDatagram, WrongKeyIdOrKeyIsRejected) {
  const ReferenceAuthentication auth = auth_on(7);
  EXPECT_EQ(parse(signed_datagram(1, 8), &auth), DatagramStatus::kUnknownKey);
  EXPECT_EQ(parse(signed_datagram(1, 0), &auth), DatagramStatus::kUnknownKey);
  ReferenceKey other = counting_key();
  other[31] ^= 1;
  EXPECT_EQ(parse(signed_datagram(1, 7, kSent, other), &auth), DatagramStatus::kBadMac);
  EXPECT_EQ(parse(signed_datagram(1, 7), &auth), DatagramStatus::kAccepted);
}

TEST(AuthenticatedDatagram, VersionOneIsUnauthenticatedWhileAuthenticationIsOn) {
  const ReferenceAuthentication auth = auth_on();
  const auto v1 = encode_reference_datagram(5, 12.5, 0.01, samples(3), 3);
  EXPECT_EQ(parse(v1, &auth), DatagramStatus::kUnauthenticated);
  // Form still comes first: a short version 1 is a size mismatch.
  auto short_v1 = v1;
  short_v1.pop_back();
  EXPECT_EQ(parse(short_v1, &auth), DatagramStatus::kSizeMismatch);
}

TEST(AuthenticatedDatagram, SentTimeOutsideTheWindowIsRejectedBothWays) {
  const ReferenceAuthentication auth = auth_on(7, 0.25);
  const std::int64_t window = 250'000'000;
  const auto bytes = signed_datagram(1);
  EXPECT_EQ(parse(bytes, &auth, kSent), DatagramStatus::kAccepted);
  EXPECT_EQ(parse(bytes, &auth, kSent + window), DatagramStatus::kAccepted);
  EXPECT_EQ(parse(bytes, &auth, kSent - window), DatagramStatus::kAccepted);
  // Received too late (an old or replayed datagram) and "from the future" (a clock ahead).
  EXPECT_EQ(parse(bytes, &auth, kSent + window + 1), DatagramStatus::kOutsideTimeWindow);
  EXPECT_EQ(parse(bytes, &auth, kSent - window - 1), DatagramStatus::kOutsideTimeWindow);
  EXPECT_EQ(parse(bytes, &auth, kSent + 3'600'000'000'000), DatagramStatus::kOutsideTimeWindow);
  // The extremes do not overflow the difference.
  constexpr auto kMin = std::numeric_limits<std::int64_t>::min();
  constexpr auto kMax = std::numeric_limits<std::int64_t>::max();
  EXPECT_EQ(parse(signed_datagram(1, 7, kMin), &auth, kMax), DatagramStatus::kOutsideTimeWindow);
  EXPECT_EQ(parse(signed_datagram(1, 7, kMax), &auth, kMin), DatagramStatus::kOutsideTimeWindow);
  EXPECT_EQ(parse(signed_datagram(1, 7, kMin), &auth, kMin), DatagramStatus::kAccepted);
  // A window that is not a number accepts nothing.
  ReferenceAuthentication nan_window = auth;
  nan_window.time_window_s = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(parse(bytes, &nan_window, kSent), DatagramStatus::kOutsideTimeWindow);
}

TEST(AuthenticatedDatagram, VersionTwoSizesMustMatchExactly) {
  const ReferenceAuthentication auth = auth_on();
  for (const ReferenceAuthentication* a :
       std::array<const ReferenceAuthentication*, 2>{&auth, nullptr}) {
    SCOPED_TRACE(a != nullptr ? "authentication on" : "authentication off");
    auto b = signed_datagram(2);
    b.pop_back();  // one byte short
    EXPECT_EQ(parse(b, a), DatagramStatus::kSizeMismatch);
    b = signed_datagram(2);
    b.push_back(std::byte{0});  // one byte too many
    EXPECT_EQ(parse(b, a), DatagramStatus::kSizeMismatch);
    b = signed_datagram(2);
    b.resize(datagram_size(2));  // version 2 without its trailer
    EXPECT_EQ(parse(b, a), DatagramStatus::kSizeMismatch);
    // Version 1 with a trailer is too long for version 1.
    b = signed_datagram(2);
    b[4] = std::byte{1};
    EXPECT_EQ(parse(b, a), DatagramStatus::kSizeMismatch);
  }
}

TEST(AuthenticatedDatagram, AuthenticationIsCheckedBeforeTheValues) {
  const ReferenceAuthentication auth = auth_on();
  auto nan_samples = samples(2);
  nan_samples[3] = std::numeric_limits<double>::quiet_NaN();
  auto b = encode_reference_datagram(5, 12.5, 0.01, nan_samples, 2, counting_key(), 7, kSent);
  EXPECT_EQ(parse(b, &auth), DatagramStatus::kNonFinite);  // authentic, but not finite
  b[40] ^= std::byte{1};                                   // and tampered: the MAC first
  EXPECT_EQ(parse(b, &auth), DatagramStatus::kBadMac);
  // A forged datagram outside the window is a bad MAC, not a time-window rejection: the sent time
  // is trusted only once the MAC matches.
  auto late = signed_datagram(1);
  late.back() ^= std::byte{1};
  EXPECT_EQ(parse(late, &auth, kSent + 60'000'000'000), DatagramStatus::kBadMac);
}

TEST(AuthenticatedDatagram, VersionTwoIsAcceptedUnverifiedWhileAuthenticationIsOff) {
  auto b = signed_datagram(2, 9, 123);
  b.back() ^= std::byte{0xFF};  // a MAC nobody checks
  ReferenceAuthentication disabled = auth_on();
  disabled.enabled = false;
  for (const ReferenceAuthentication* a :
       std::array<const ReferenceAuthentication*, 2>{nullptr, &disabled}) {
    ASSERT_EQ(parse(b, a, 0), DatagramStatus::kAccepted);
    const ReferenceDatagram& d = scratch();
    EXPECT_FALSE(d.authenticated);
    EXPECT_EQ(d.version, 2);
    EXPECT_EQ(d.key_id, 9u);
    EXPECT_EQ(d.sent_unix_ns, 123);
    EXPECT_EQ(d.count, 2);
  }
  // The form of the trailer is still checked.
  b[datagram_size(2) + 5] = std::byte{1};
  EXPECT_EQ(parse(b, nullptr), DatagramStatus::kBadReserved);
  // Version 1 with authentication off, as before.
  ASSERT_EQ(parse(encode_reference_datagram(5, 12.5, 0.01, samples(1), 1), nullptr),
            DatagramStatus::kAccepted);
  EXPECT_EQ(scratch().version, 1);
  EXPECT_EQ(scratch().key_id, 0u);
  EXPECT_EQ(scratch().sent_unix_ns, 0);
  EXPECT_FALSE(scratch().authenticated);
}

TEST(AuthenticatedDatagram, EncoderRefusesBadArguments) {
  std::vector<std::byte> small(authenticated_datagram_size(1) - 1);
  EXPECT_EQ(encode_reference_datagram(1, 0, 0, samples(1), 1, counting_key(), 7, kSent, small), 0u);
  std::vector<std::byte> exact(authenticated_datagram_size(1));
  EXPECT_EQ(encode_reference_datagram(1, 0, 0, samples(1), 1, counting_key(), 7, kSent, exact),
            exact.size());
  EXPECT_TRUE(encode_reference_datagram(1, 0, 0, samples(1), 0, counting_key(), 7, kSent).empty());
  EXPECT_TRUE(encode_reference_datagram(1, 0, 0, samples(1), 2, counting_key(), 7, kSent).empty());
}

TEST(AuthenticatedDatagram, ParsingAndSigningDoNotAllocate) {
  const ReferenceAuthentication auth = auth_on();
  const auto good = signed_datagram(41);
  auto bad = good;
  bad[100] ^= std::byte{1};
  static std::array<std::byte, kDatagramMaxBytes> out{};
  const auto s = samples(41);
  ASSERT_EQ(parse(good, &auth), DatagramStatus::kAccepted);  // libsodium initialised
  testing::AllocationCounter allocations;
  EXPECT_EQ(parse(good, &auth), DatagramStatus::kAccepted);
  EXPECT_EQ(parse(bad, &auth), DatagramStatus::kBadMac);
  EXPECT_EQ(encode_reference_datagram(6, 0, 0.01, s, 41, counting_key(), 7, kSent, out),
            good.size());
  EXPECT_EQ(allocations.count(), 0u);
}

TEST(AuthenticatedDatagram, NewStatusesHaveStableNamesBeforeOldSequence) {
  EXPECT_STREQ(to_string(DatagramStatus::kBadReserved), "bad_reserved");
  EXPECT_STREQ(to_string(DatagramStatus::kUnauthenticated), "unauthenticated");
  EXPECT_STREQ(to_string(DatagramStatus::kUnknownKey), "unknown_key");
  EXPECT_STREQ(to_string(DatagramStatus::kBadMac), "bad_mac");
  EXPECT_STREQ(to_string(DatagramStatus::kOutsideTimeWindow), "outside_time_window");
  EXPECT_EQ(static_cast<int>(DatagramStatus::kOldSequence), kDatagramStatusCount - 2);
  EXPECT_EQ(static_cast<int>(DatagramStatus::kForeignSender), kDatagramStatusCount - 1);
  EXPECT_EQ(kDatagramStatusCount, 16);
}

}  // namespace
}  // namespace cablecue::daemon
