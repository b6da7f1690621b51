// Reference input over a real loopback socket (allow-list, rate limit, rejection counters,
// flood, staleness), resampling, CSV playback, and the ReferenceShaper's fades.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <random>
#include <thread>
#include <vector>

#include "../support/allocation_counter.hpp"
#include "cablecue/daemon/reference_input.hpp"
#include "cablecue/platform/clock.hpp"

namespace cablecue::daemon {
namespace {

using namespace std::chrono_literals;

class Sender {
 public:
  explicit Sender(std::uint16_t port) {
    fd_ = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    to_.sin_family = AF_INET;
    to_.sin_port = htons(port);
    to_.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  }
  ~Sender() { close(fd_); }
  void send(const std::vector<std::byte>& bytes) const {
    sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to_),
           sizeof(to_));
  }

 private:
  int fd_;
  sockaddr_in to_{};
};

std::vector<double> constant_samples(int n, double fx) {
  std::vector<double> s;
  for (int k = 0; k < n; ++k)
    for (double v : {fx, 0.5, -9.81, 0.01, 0.02, 0.03}) s.push_back(v);
  return s;
}

std::vector<std::byte> datagram(std::uint64_t seq, double fx = 1.0, int n = 1, double dt = 0.05) {
  return encode_reference_datagram(seq, 0.1 * static_cast<double>(seq), dt, constant_samples(n, fx),
                                   n);
}

template <class Pred>
bool wait_for(Pred pred, std::chrono::milliseconds timeout = 3000ms) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(1ms);
  }
  return pred();
}

/// Datagrams whose outcome is counted. `received` is counted first, the outcome after the
/// checks: waiting on it alone raced with the receiver thread (seen under ASan).
std::uint64_t handled(const ReferenceInput& input) {
  const auto c = input.counters();
  return c.accepted + c.rejected_total() + c.rate_limited + c.refused_sender;
}

ReferenceInputSettings loopback() {
  ReferenceInputSettings s;
  s.port = 0;
  return s;
}

std::unique_ptr<ReferenceInput> started(const ReferenceInputSettings& s) {
  auto input = std::make_unique<ReferenceInput>(s);
  std::string error;
  EXPECT_TRUE(input->start(error)) << error;
  EXPECT_NE(input->port(), 0);
  return input;
}

TEST(ReferenceInput, AcceptsAValidStreamAndPublishesTheNewest) {
  auto input = started(loopback());
  Sender tx(input->port());
  EXPECT_EQ(input->latest(platform::monotonic_ns()).columns, 0);  // nothing yet
  EXPECT_TRUE(input->latest(platform::monotonic_ns()).stale);
  for (std::uint64_t seq = 1; seq <= 10; ++seq)
    tx.send(datagram(seq, 0.1 * static_cast<double>(seq)));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 10; }));
  const auto view = input->latest(platform::monotonic_ns());
  ASSERT_EQ(view.columns, 1);
  EXPECT_EQ(view.sequence, 10u);
  EXPECT_DOUBLE_EQ(view.samples[0], 1.0);
  EXPECT_DOUBLE_EQ(view.samples[2], -9.81);
  EXPECT_DOUBLE_EQ(view.sender_t0, 1.0);
  EXPECT_FALSE(view.stale);
  EXPECT_GE(view.age_s, 0.0);
  EXPECT_LT(view.age_s, 1.0);
  EXPECT_EQ(view.source, ReferenceSource::kUdp);
  const auto c = input->counters();
  EXPECT_EQ(c.received, 10u);
  EXPECT_EQ(c.rejected_total(), 0u);
}

TEST(ReferenceInput, CountsEachRejectionClassAndKeepsTheLastValidReference) {
  auto input = started(loopback());
  Sender tx(input->port());
  tx.send(datagram(100, 2.0));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 1; }));

  auto good = datagram(200);
  auto too_short = good;
  too_short.resize(20);
  auto magic = good;
  magic[0] = std::byte{0};
  auto version = good;
  version[4] = std::byte{9};
  auto count = encode_reference_datagram(201, 0, 0.05, constant_samples(1, 0), 1);
  count[6] = count[7] = std::byte{0};
  auto size = good;
  size.push_back(std::byte{0});
  auto nan = encode_reference_datagram(202, 0, 0, constant_samples(1, std::nan("")), 1);
  auto range = encode_reference_datagram(203, 0, 0, constant_samples(1, 60.0), 1);
  auto spacing = encode_reference_datagram(204, 0, 0.0, constant_samples(3, 1.0), 3);
  auto old = datagram(99);
  auto huge = encode_reference_datagram(205, 0, 0.01, constant_samples(1000, 1.0), 1000);
  huge.resize(60000);  // a valid header, longer than any datagram
  for (const auto* d :
       {&too_short, &magic, &version, &count, &size, &nan, &range, &spacing, &old, &huge})
    tx.send(*d);
  ASSERT_TRUE(wait_for([&] { return handled(*input) == 11; }));
  const auto c = input->counters();
  EXPECT_EQ(c.rejected_by(DatagramStatus::kTooShort), 1u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kBadMagic), 1u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kBadVersion), 1u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kCountOutOfRange), 1u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kSizeMismatch), 2u);  // size and huge
  EXPECT_EQ(c.rejected_by(DatagramStatus::kNonFinite), 1u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kOutOfRange), 1u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kBadSpacing), 1u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kOldSequence), 1u);
  EXPECT_EQ(c.rejected_total(), 10u);
  EXPECT_EQ(c.accepted, 1u);
  const nlohmann::json j = c;  // as the status reply shows it
  EXPECT_EQ(j["rejected"]["bad_magic"], 1);
  EXPECT_EQ(j["rejected"]["size_mismatch"], 2);
  EXPECT_EQ(j["rejected"].size(), static_cast<std::size_t>(kDatagramStatusCount - 1));
  EXPECT_EQ(j["accepted"], 1);
  const auto view = input->latest(platform::monotonic_ns());
  EXPECT_EQ(view.sequence, 100u);
  EXPECT_DOUBLE_EQ(view.samples[0], 2.0);
}

TEST(ReferenceInput, RefusesSendersOffTheAllowList) {
  auto s = loopback();
  s.allowed_senders = {"10.1.2.3", "192.168.0.0/16"};
  auto input = started(s);
  Sender tx(input->port());
  for (std::uint64_t seq = 1; seq <= 5; ++seq) tx.send(datagram(seq));
  ASSERT_TRUE(wait_for([&] { return handled(*input) == 5; }));
  EXPECT_EQ(input->counters().refused_sender, 5u);
  EXPECT_EQ(input->counters().accepted, 0u);
  EXPECT_EQ(input->latest(platform::monotonic_ns()).columns, 0);
  input->stop();

  s.allowed_senders = {"127.0.0.0/8"};
  input = started(s);
  Sender tx2(input->port());
  tx2.send(datagram(1));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 1; }));
  EXPECT_EQ(input->counters().refused_sender, 0u);
}

TEST(ReferenceInput, DropsAndCountsDatagramsAboveTheRateLimit) {
  auto s = loopback();
  s.rate_limit_hz = 10.0;
  s.rate_burst = 5.0;
  auto input = started(s);
  Sender tx(input->port());
  for (std::uint64_t seq = 1; seq <= 50; ++seq) tx.send(datagram(seq));
  ASSERT_TRUE(wait_for([&] { return handled(*input) == 50; }));
  const auto c = input->counters();
  EXPECT_EQ(c.accepted + c.rate_limited, 50u);
  EXPECT_GE(c.accepted, 5u);   // the burst
  EXPECT_LE(c.accepted, 15u);  // the burst plus what 10/s refills while sending
  EXPECT_GE(c.rate_limited, 35u);
}

TEST(ReferenceInput, AFloodNeverBlocksTheReaderOfTheLatestReference) {
  auto s = loopback();
  s.rate_limit_hz = 1e6;
  s.rate_burst = 1e6;
  auto input = started(s);
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> sent{0};
  std::thread flood([&] {
    Sender tx(input->port());
    const auto start = std::chrono::steady_clock::now();
    for (std::uint64_t seq = 1; seq <= 10000; ++seq) {  // 10 000 datagrams in ~1 s
      tx.send(datagram(seq, 0.001 * static_cast<double>(seq % 1000), 5, 0.05));
      sent.store(seq);
      if (seq % 100 == 0) std::this_thread::sleep_until(start + seq * 100us);
    }
    done.store(true);
  });
  std::vector<double> call_us;
  std::uint64_t last_sequence = 0;
  bool monotonic = true;
  while (!done.load()) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto view = input->latest(platform::monotonic_ns());
    const auto t1 = std::chrono::steady_clock::now();
    call_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    if (view.columns > 0) {
      monotonic = monotonic && view.sequence >= last_sequence;
      last_sequence = view.sequence;
      EXPECT_TRUE(std::isfinite(view.samples[0]));
    }
    std::this_thread::sleep_for(200us);
  }
  flood.join();
  // Let the receiver finish what is queued.
  wait_for(
      [&] {
        const auto c = input->counters();
        return c.received == c.accepted + c.rejected_total() && c.received >= 10000;
      },
      1000ms);
  EXPECT_TRUE(monotonic);
  ASSERT_GT(call_us.size(), 100u);
  std::sort(call_us.begin(), call_us.end());
  EXPECT_LT(call_us[call_us.size() * 99 / 100], 200.0);  // µs; the call itself is a few loads
  const auto c = input->counters();
  EXPECT_GT(c.accepted, 5000u);  // the kernel may drop a few under load; the reader keeps up
  EXPECT_EQ(c.rejected_total(), 0u);
  EXPECT_GT(last_sequence, 5000u);
}

TEST(ReferenceInput, LatestIsAllocationFreeAndAdvancesThroughAnAgingHorizon) {
  auto s = loopback();
  s.stale_timeout = 0.5;
  auto input = started(s);
  Sender tx(input->port());
  // 9 samples 0.025 s apart, f_x = 0, 1, ..., 8 → grid T = 0.05: f_x = 0, 2, 4, 6, 8.
  std::vector<double> v;
  for (int k = 0; k < 9; ++k)
    for (double x : {double(k), 0.0, -9.81, 0.0, 0.0, 0.0}) v.push_back(x);
  tx.send(encode_reference_datagram(1, 0.0, 0.025, v, 9));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 1; }));
  const std::int64_t now = platform::monotonic_ns();
  ReferenceView fresh, older, oldest, stale;
  {
    testing::AllocationCounter allocations;
    fresh = input->latest(now);
    older = input->latest(now + 120'000'000);   // 0.12 s later: column 2 is now
    oldest = input->latest(now + 450'000'000);  // beyond the horizon: last column held
    stale = input->latest(now + 600'000'000);
    input->run_session(true);  // the cycle's edges: one atomic store each
    input->run_session(false);
    EXPECT_EQ(allocations.count(), 0u);
  }
  ASSERT_EQ(fresh.columns, 5);
  for (int j = 0; j < 5; ++j) EXPECT_NEAR(fresh.samples[6 * j], 2.0 * j, 1e-12);
  EXPECT_EQ(older.columns, 3);
  EXPECT_NEAR(older.samples[0], 4.0, 1e-12);
  EXPECT_EQ(oldest.columns, 1);
  EXPECT_NEAR(oldest.samples[0], 8.0, 1e-12);
  EXPECT_FALSE(oldest.stale);
  EXPECT_TRUE(stale.stale);
  EXPECT_EQ(input->counters().stale_events, 1u);
  input->latest(now + 700'000'000);
  EXPECT_EQ(input->counters().stale_events, 1u);  // counted once per transition
}

// Issue 19: every local process is an allowed sender; a second one, from another port and with
// higher sequence numbers, must not interleave its reference with the run's sender's.
TEST(ReferenceInput, ASecondSenderCannotInterleaveWithTheRunsSender) {
  auto s = loopback();
  s.rate_burst = 100.0;  // each sender sends its 20 at once
  auto input = started(s);
  Sender run_sender(input->port());
  Sender intruder(input->port());
  input->run_session(true);
  run_sender.send(datagram(1, 1.0));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 1; }));
  for (std::uint64_t seq = 1; seq <= 20; ++seq) {
    intruder.send(datagram(1000 + seq, 7.0));
    run_sender.send(datagram(1 + seq, 1.0 + 0.01 * static_cast<double>(seq)));
  }
  ASSERT_TRUE(wait_for([&] { return handled(*input) == 41; }));
  auto c = input->counters();
  EXPECT_EQ(c.accepted, 21u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kForeignSender), 20u);
  EXPECT_TRUE(c.session_open);
  EXPECT_NE(c.session_sender, 0u);
  EXPECT_EQ(c.sessions, 1u);
  const auto view = input->latest(platform::monotonic_ns());
  ASSERT_EQ(view.columns, 1);
  EXPECT_EQ(view.sequence, 21u);  // the run's sender's newest, never the intruder's
  EXPECT_DOUBLE_EQ(view.samples[0], 1.2);

  // The run ends: the session is closed, any allowed sender is heard again.
  input->run_session(false);
  intruder.send(datagram(2000, 7.0));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 22; }));
  c = input->counters();
  EXPECT_FALSE(c.session_open);
  EXPECT_EQ(c.session_sender, 0u);
  EXPECT_EQ(input->latest(platform::monotonic_ns()).sequence, 2000u);

  // The next run is taken by whoever sends the first valid datagram after it started.
  input->run_session(true);
  input->latest(platform::monotonic_ns());
  intruder.send(datagram(2001, 7.0));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 23; }));
  run_sender.send(datagram(100, 1.0));
  ASSERT_TRUE(wait_for([&] { return handled(*input) == 44; }));
  c = input->counters();
  EXPECT_EQ(c.sessions, 2u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kForeignSender), 21u);
  EXPECT_EQ(input->latest(platform::monotonic_ns()).sequence, 2001u);
}

TEST(ReferenceInput, NothingReceivedBeforeTheRunStartedIsTracked) {
  auto input = started(loopback());
  Sender before(input->port());
  before.send(datagram(5, 3.0));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 1; }));
  EXPECT_EQ(input->latest(platform::monotonic_ns()).columns, 1);  // no run: the newest is shown
  input->run_session(true);
  const auto view = input->latest(platform::monotonic_ns());
  EXPECT_EQ(view.columns, 0);
  EXPECT_TRUE(view.stale);
  EXPECT_EQ(input->counters().stale_events, 0u);  // not the run's reference going stale
  Sender run_sender(input->port());
  run_sender.send(datagram(1, 1.0));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 2; }));
  EXPECT_EQ(input->latest(platform::monotonic_ns()).sequence, 1u);
}

TEST(ReferenceInput, ARunsSessionEndsWhenItsSenderFallsSilent) {
  auto s = loopback();
  s.stale_timeout = 0.05;
  s.session_timeout = 0.1;
  auto input = started(s);
  Sender first(input->port());
  Sender second(input->port());
  input->run_session(true);
  first.send(datagram(1));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 1; }));
  second.send(datagram(50));
  ASSERT_TRUE(
      wait_for([&] { return input->counters().rejected_by(DatagramStatus::kForeignSender) == 1; }));
  std::this_thread::sleep_for(150ms);  // first silent beyond session_timeout
  second.send(datagram(51));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 2; }));
  const auto c = input->counters();
  EXPECT_EQ(c.session_timeouts, 1u);
  EXPECT_EQ(c.sessions, 2u);
  first.send(datagram(2));  // now the first one is the foreign sender
  ASSERT_TRUE(
      wait_for([&] { return input->counters().rejected_by(DatagramStatus::kForeignSender) == 2; }));
  EXPECT_EQ(input->latest(platform::monotonic_ns()).sequence, 51u);
}

TEST(ReferenceInput, AFixedSessionSenderIsTheOnlyOneHeardDuringARun) {
  // The fixed sender's port: bind a socket to a free port first.
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  sockaddr_in self{};
  self.sin_family = AF_INET;
  self.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(fd, reinterpret_cast<const sockaddr*>(&self), sizeof(self)), 0);
  socklen_t len = sizeof(self);
  ASSERT_EQ(getsockname(fd, reinterpret_cast<sockaddr*>(&self), &len), 0);
  auto s = loopback();
  s.session_sender = "127.0.0.1:" + std::to_string(ntohs(self.sin_port));
  auto input = started(s);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(input->port());
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  auto send_fixed = [&](std::uint64_t seq) {
    const auto bytes = datagram(seq);
    sendto(fd, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof(to));
  };
  Sender other(input->port());
  input->run_session(true);
  other.send(datagram(1));  // first valid sender, but not the configured one
  ASSERT_TRUE(
      wait_for([&] { return input->counters().rejected_by(DatagramStatus::kForeignSender) == 1; }));
  send_fixed(1);
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 1; }));
  std::this_thread::sleep_for(1100ms);  // silent beyond session_timeout (1 s): still its session
  other.send(datagram(2));
  ASSERT_TRUE(
      wait_for([&] { return input->counters().rejected_by(DatagramStatus::kForeignSender) == 2; }));
  EXPECT_EQ(input->counters().session_timeouts, 0u);
  close(fd);
}

// Issue 19: one token bucket for all, spent before parsing, let a local garbage flood starve
// the real sender. Each sender has its own.
TEST(ReferenceInput, AFloodFromOneSenderLeavesAnotherItsOwnRateBudget) {
  auto s = loopback();
  s.rate_limit_hz = 10.0;
  s.rate_burst = 5.0;
  auto input = started(s);
  Sender flood(input->port());
  Sender real(input->port());
  const std::vector<std::byte> garbage(40, std::byte{0x5a});
  for (int k = 0; k < 200; ++k) flood.send(garbage);
  ASSERT_TRUE(wait_for([&] { return handled(*input) == 200; }));
  for (std::uint64_t seq = 1; seq <= 5; ++seq) real.send(datagram(seq));
  ASSERT_TRUE(wait_for([&] { return handled(*input) == 205; }));
  const auto c = input->counters();
  EXPECT_EQ(c.accepted, 5u);  // the real sender's burst, all of it
  EXPECT_GE(c.rate_limited, 190u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kBadMagic), c.received - c.accepted - c.rate_limited);
  ASSERT_EQ(c.sender_count, 2);
  const auto& a = c.senders[0].received == 200 ? c.senders[0] : c.senders[1];
  const auto& b = c.senders[0].received == 200 ? c.senders[1] : c.senders[0];
  EXPECT_EQ(a.received, 200u);
  EXPECT_EQ(a.rate_limited, c.rate_limited);
  EXPECT_EQ(a.accepted, 0u);
  EXPECT_EQ(b.received, 5u);
  EXPECT_EQ(b.accepted, 5u);
  EXPECT_EQ(b.rate_limited, 0u);
  const nlohmann::json j = c;
  ASSERT_EQ(j["senders"].size(), 2u);
  EXPECT_TRUE(j["senders"][0]["sender"].get<std::string>().starts_with("127.0.0.1:"));
  EXPECT_EQ(j["session"]["open"], false);
  EXPECT_TRUE(j["session"]["sender"].is_null());
}

TEST(ReferenceInput, TheRunsSenderKeepsItsEntryWhenManyPortsFlood) {
  auto input = started(loopback());
  Sender run_sender(input->port());
  input->run_session(true);
  run_sender.send(datagram(1));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 1; }));
  for (int k = 0; k < 3 * ReferenceSenders::kMaxSenders; ++k) {
    Sender other(input->port());  // a new port each time
    other.send(datagram(10));
  }
  ASSERT_TRUE(wait_for(
      [&] { return handled(*input) == 1 + 3 * ReferenceSenders::kMaxSenders; }));
  run_sender.send(datagram(1));  // a replay: its sequence is still known
  run_sender.send(datagram(2));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 2; }));
  const auto c = input->counters();
  EXPECT_EQ(c.rejected_by(DatagramStatus::kOldSequence), 1u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kForeignSender),
            static_cast<std::uint64_t>(3 * ReferenceSenders::kMaxSenders));
  EXPECT_EQ(c.sender_count, ReferenceSenders::kMaxSenders);
}

ReferenceKey test_key() {
  ReferenceKey key{};
  for (std::size_t i = 0; i < key.size(); ++i) key[i] = static_cast<unsigned char>(0xa0 + i);
  return key;
}

std::vector<std::byte> signed_datagram(std::uint64_t seq, std::int64_t sent_unix_ns,
                                       const ReferenceKey& key = test_key()) {
  return encode_reference_datagram(seq, 0.1 * static_cast<double>(seq), 0.05,
                                   constant_samples(1, 1.0), 1, key, 7, sent_unix_ns);
}

// Issue 19, item 3: with authentication on, unauthenticated, tampered and replayed datagrams —
// also from another port, by the key's sequence and by the time window — are rejected, counted.
TEST(ReferenceInput, WithAuthenticationOnlySignedFreshNewDatagramsAreAccepted) {
  auto s = loopback();
  s.authentication.enabled = true;
  s.authentication.key_id = 7;
  s.authentication.key = test_key();
  s.authentication.time_window_s = 1.0;
  auto input = started(s);
  Sender tx(input->port());
  Sender attacker(input->port());
  const std::int64_t now = platform::realtime_ns();
  const auto first = signed_datagram(1, now);
  tx.send(first);
  tx.send(signed_datagram(2, now));
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 2; }));

  attacker.send(datagram(100));  // version 1
  auto tampered = signed_datagram(3, now);
  tampered[40] ^= std::byte{0x01};  // a sample's byte
  attacker.send(tampered);
  attacker.send(first);                                     // a replay from another port
  tx.send(first);                                           // and from the sender's own
  attacker.send(signed_datagram(50, now - 3'000'000'000));  // signed 3 s ago
  ReferenceKey other = test_key();
  other[0] ^= 0xff;
  attacker.send(signed_datagram(51, now, other));  // signed with another key
  ASSERT_TRUE(wait_for([&] { return handled(*input) == 8; }));
  const auto c = input->counters();
  EXPECT_EQ(c.accepted, 2u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kUnauthenticated), 1u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kBadMac), 2u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kOldSequence), 2u);
  EXPECT_EQ(c.rejected_by(DatagramStatus::kOutsideTimeWindow), 1u);
  EXPECT_EQ(input->latest(platform::monotonic_ns()).sequence, 2u);
  // The sender goes on from another socket (a restarted simulation): its key's sequence holds.
  Sender restarted(input->port());
  restarted.send(signed_datagram(2, platform::realtime_ns()));
  restarted.send(signed_datagram(3, platform::realtime_ns()));
  ASSERT_TRUE(wait_for([&] { return handled(*input) == 10; }));
  EXPECT_EQ(input->counters().accepted, 3u);
  EXPECT_EQ(input->counters().rejected_by(DatagramStatus::kOldSequence), 3u);
}

TEST(ReferenceInput, RejectsInvalidSettingsAtStart) {
  auto s = loopback();
  s.address = "localhost";
  std::string error;
  EXPECT_FALSE(ReferenceInput(s).start(error));
  EXPECT_EQ(error, "address: expected an IPv4 address, got 'localhost'");
  s = loopback();
  s.allowed_senders = {"127.0.0.1/33"};
  EXPECT_FALSE(ReferenceInput(s).start(error));
  EXPECT_EQ(error,
            "allowed_senders: expected IPv4 addresses (optionally /prefix), got '127.0.0.1/33'");
  s = loopback();
  s.rate_limit_hz = 0.0;
  EXPECT_EQ(validate(s), "rate_limit_hz: expected a finite number > 0, got 0.000000");
  s = loopback();
  s.bounds.sample_spacing_min = 2.0;
  EXPECT_FALSE(validate(s).empty());
  s = loopback();
  s.session_sender = "127.0.0.1";
  EXPECT_EQ(validate(s), "session_sender: expected \"\" or a.b.c.d:port, got '127.0.0.1'");
  s.session_sender = "127.0.0.1:0";
  EXPECT_FALSE(validate(s).empty());
  s.session_sender = "10.0.0.2:47900";
  EXPECT_TRUE(validate(s).empty());
  s.session_timeout = 0.1;  // below stale_timeout 0.2
  EXPECT_EQ(validate(s).rfind("session_timeout: expected a finite number >= stale_timeout", 0), 0u);
  EXPECT_TRUE(validate(loopback()).empty());
}

TEST(ResampleOntoGrid, InterpolatesLinearlyAndCapsTheColumns) {
  auto d = std::make_unique<ReferenceDatagram>();
  d->count = 3;
  d->dt = 0.1;
  for (int k = 0; k < 3; ++k)
    for (int i = 0; i < 6; ++i) d->values[static_cast<std::size_t>(6 * k + i)] = 10.0 * k + i;
  std::vector<double> out(6 * 10);
  ASSERT_EQ(resample_onto_grid(*d, 0.05, out.data(), 10), 5);  // 0 … 0.2 s
  for (int j = 0; j < 5; ++j)
    for (int i = 0; i < 6; ++i)
      EXPECT_NEAR(out[static_cast<std::size_t>(6 * j + i)], 5.0 * j + i, 1e-12);
  EXPECT_EQ(resample_onto_grid(*d, 0.05, out.data(), 2), 2);
  d->count = 1;
  EXPECT_EQ(resample_onto_grid(*d, 0.05, out.data(), 10), 1);
  EXPECT_EQ(out[3], 3.0);
}

class PlaybackTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = std::filesystem::temp_directory_path() /
            ("cablecue-playback-" + std::to_string(getpid()) + ".csv");
    std::ofstream f(path_);
    f << "# test\nt,f_x,f_y,f_z,omega_x,omega_y,omega_z\n";
    for (int k = 0; k <= 10; ++k) f << 0.1 * k << "," << k << ",0,-9.81,0,0," << 0.01 * k << "\n";
  }
  void TearDown() override { std::filesystem::remove(path_); }
  std::filesystem::path path_;
};

TEST_F(PlaybackTest, ProvidesTheTrueFutureOnTheControllerGrid) {
  ReferencePlayback p;
  std::string error;
  ASSERT_TRUE(p.load(path_, 0.05, {}, false, 41, error)) << error;
  ASSERT_EQ(p.length(), 21);  // 0 … 1 s at 0.05 s
  auto v = p.at(0);
  EXPECT_EQ(v.columns, 21);
  EXPECT_FALSE(v.stale);
  EXPECT_EQ(v.source, ReferenceSource::kPlayback);
  EXPECT_NEAR(v.samples[6 * 3], 1.5, 1e-9);  // t = 0.15 s between f_x = 1 and 2
  v = p.at(4);
  EXPECT_EQ(v.columns, 17);
  EXPECT_NEAR(v.samples[0], 2.0, 1e-9);
  EXPECT_NEAR(v.samples[5], 0.02, 1e-9);
  {
    testing::AllocationCounter allocations;
    for (std::int64_t step = 0; step < 50; ++step) v = p.at(step);
    EXPECT_EQ(allocations.count(), 0u);
  }
  v = p.at(100);  // past the end: the last sample held
  EXPECT_EQ(v.columns, 1);
  EXPECT_NEAR(v.samples[0], 10.0, 1e-9);
  EXPECT_TRUE(p.finished(21));
  EXPECT_FALSE(p.finished(20));
}

TEST_F(PlaybackTest, LoopsWithAContinuousFuture) {
  ReferencePlayback p;
  std::string error;
  ASSERT_TRUE(p.load(path_, 0.05, {}, true, 30, error)) << error;
  const auto a = p.at(3), b = p.at(3 + 21 * 5);
  EXPECT_EQ(a.samples[0], b.samples[0]);
  const auto wrap = p.at(20);
  ASSERT_GE(wrap.columns, 30);
  EXPECT_NEAR(wrap.samples[0], 10.0, 1e-9);
  EXPECT_NEAR(wrap.samples[6], 0.0, 1e-9);  // the next column is the start again
  EXPECT_FALSE(p.finished(1000));
}

TEST_F(PlaybackTest, RejectsAFileOutsideTheBounds) {
  ReferencePlayback p;
  std::string error;
  ReferenceBounds bounds;
  bounds.specific_force_max = 5.0;
  EXPECT_FALSE(p.load(path_, 0.05, bounds, false, 41, error));
  EXPECT_NE(error.find("expected |value| <= 5"), std::string::npos) << error;
  EXPECT_FALSE(p.loaded());
  EXPECT_FALSE(p.load("/nonexistent.csv", 0.05, {}, false, 41, error));
}

TEST_F(PlaybackTest, CablecueSendStreamsAFileInRealTime) {
  auto input = started(loopback());
  const std::string cmd = std::string(CABLECUE_SEND_EXE) + " " + path_.string() + " --port " +
                          std::to_string(input->port()) +
                          " --rate-hz 40 --horizon 3 --dt 0.05 --quiet";
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GT(elapsed, 0.9);  // 1 s of reference at 40 datagrams/s, in real time
  ASSERT_TRUE(wait_for([&] { return input->counters().accepted == 41; }))
      << input->counters().accepted;
  EXPECT_EQ(input->counters().rejected_total(), 0u);
  const auto view = input->latest(platform::monotonic_ns());
  EXPECT_EQ(view.sequence, 41u);
  EXPECT_NEAR(view.sender_t0, 1.0, 1e-9);
  // 3 samples 0.05 s apart on the 0.05 s grid, less the columns already past by its age.
  EXPECT_EQ(std::min(3, view.columns + static_cast<int>(std::floor(view.age_s / 0.05))), 3)
      << view.columns << " columns at age " << view.age_s;
  EXPECT_NEAR(view.samples[0], 10.0, 1e-9);  // the file's last f_x, held past its end
}

// --- ReferenceShaper -------------------------------------------------------------------------

struct Fixed {
  std::vector<double> values;
  ReferenceView view(bool stale = false) const {
    ReferenceView v;
    v.samples = values.data();
    v.columns = static_cast<int>(values.size() / 6);
    v.age_s = 0.0;
    v.stale = stale;
    v.source = ReferenceSource::kUdp;
    return v;
  }
};

Fixed reference(double fx = 3.0, double wz = 0.4, int columns = 1) {
  Fixed f;
  for (int k = 0; k < columns; ++k)
    for (double v : {fx, -1.0, -8.0, 0.1, -0.2, wz}) f.values.push_back(v);
  return f;
}

ReferenceShaperSettings shaper_settings(double fade = 1.0, int columns = 11) {
  ReferenceShaperSettings s;
  s.sample_time = 0.05;
  s.fade_time = fade;
  s.horizon_columns = columns;
  s.history_columns = 4;
  return s;
}

double raised_cosine(double p) {
  return 0.5 - 0.5 * std::cos(std::numbers::pi * p);
}

TEST(ReferenceShaper, FadesInWithARaisedCosineWhenRunningStarts) {
  ReferenceShaper shaper(shaper_settings(1.0));  // 20 cycles
  const auto ref = reference();
  const Vector6 neutral = shaper.settings().neutral;
  const Vector6 target = Eigen::Map<const Vector6>(ref.values.data());
  shaper.update(ref.view(), false);  // holding: neutral whatever the input
  EXPECT_TRUE(shaper.at_neutral());
  EXPECT_EQ(shaper.current(), neutral);
  double previous = 0.0;
  for (int k = 1; k <= 20; ++k) {
    shaper.update(ref.view(), true);
    EXPECT_NEAR(shaper.gain(), raised_cosine(k / 20.0), 1e-12);
    EXPECT_GT(shaper.gain(), previous);
    previous = shaper.gain();
    EXPECT_EQ(shaper.phase(), k < 20 ? ShaperPhase::kFadingIn : ShaperPhase::kTracking);
    EXPECT_TRUE((shaper.current() - (neutral + shaper.gain() * (target - neutral))).norm() < 1e-12);
    // The horizon previews the rest of the fade.
    for (int j = 0; j < 11; ++j) {
      const double g = raised_cosine(std::min(k + j, 20) / 20.0);
      EXPECT_NEAR(shaper.horizon()(0, j), neutral(0) + g * (target(0) - neutral(0)), 1e-12);
    }
  }
  EXPECT_EQ(shaper.current(), target);
}

TEST(ReferenceShaper, StaleInputFadesToNeutralWithinTheFadeTime) {
  ReferenceShaper shaper(shaper_settings(0.5));  // 10 cycles
  const auto ref = reference();
  for (int k = 0; k < 12; ++k) shaper.update(ref.view(), true);
  ASSERT_EQ(shaper.phase(), ShaperPhase::kTracking);
  ReferenceView stale = ref.view(true);
  for (int k = 1; k <= 10; ++k) {
    shaper.update(stale, true);
    EXPECT_TRUE(shaper.horizon().allFinite());
    EXPECT_EQ(shaper.at_neutral(), k == 10);
  }
  EXPECT_EQ(shaper.current(), shaper.settings().neutral);
  EXPECT_EQ(shaper.horizon().col(10), shaper.settings().neutral);
  // Fresh again: fades back in.
  shaper.update(ref.view(), true);
  EXPECT_EQ(shaper.phase(), ShaperPhase::kFadingIn);
}

TEST(ReferenceShaper, StopFadesOutAndAReversalStaysContinuous) {
  ReferenceShaper shaper(shaper_settings(1.0));
  const auto ref = reference();
  for (int k = 0; k < 8; ++k) shaper.update(ref.view(), true);
  const double mid = shaper.gain();
  shaper.update(ref.view(), false);  // stop mid-fade
  EXPECT_EQ(shaper.phase(), ShaperPhase::kFadingOut);
  EXPECT_LT(shaper.gain(), mid);
  EXPECT_NEAR(shaper.gain(), raised_cosine(7 / 20.0), 1e-12);
  for (int k = 0; k < 7; ++k) shaper.update(ref.view(), false);
  EXPECT_TRUE(shaper.at_neutral());
  EXPECT_EQ(shaper.phase(), ShaperPhase::kNeutral);
}

TEST(ReferenceShaper, ZeroFadeTimeSwitchesAtOnceAndNoInputMeansNeutral) {
  ReferenceShaper shaper(shaper_settings(0.0));
  shaper.update(ReferenceView{}, true);  // nothing received
  EXPECT_TRUE(shaper.at_neutral());
  const auto ref = reference();
  shaper.update(ref.view(), true);
  EXPECT_EQ(shaper.phase(), ShaperPhase::kTracking);
  EXPECT_EQ(shaper.current(), Eigen::Map<const Vector6>(ref.values.data()));
}

TEST(ReferenceShaper, HoldsTheLastColumnOfAShortHorizonAndKeepsHistory) {
  ReferenceShaper shaper(shaper_settings(0.0, 6));
  Fixed ref;
  for (int k = 0; k < 3; ++k)
    for (double v : {double(k), 0.0, -9.81, 0.0, 0.0, 0.0}) ref.values.push_back(v);
  for (int cycle = 0; cycle < 5; ++cycle) shaper.update(ref.view(), true);
  for (int j = 0; j < 6; ++j) EXPECT_EQ(shaper.horizon()(0, j), std::min(j, 2));
  const auto known = shaper.knowledge();
  EXPECT_EQ(known.history.cols(), 4);
  EXPECT_EQ(known.future.cols(), 6);
  EXPECT_EQ(Output(known.history.col(3)), shaper.current());
}

TEST(ReferenceShaper, NeverPassesNonFiniteValuesAndNeverAllocates) {
  ReferenceShaper shaper(shaper_settings(0.3, 21));
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> value(-20.0, 20.0);
  std::uniform_int_distribution<int> kind(0, 9);
  Fixed ref = reference(0.0, 0.0, 21);
  testing::AllocationCounter allocations;
  for (int cycle = 0; cycle < 2000; ++cycle) {
    for (auto& v : ref.values) {
      const int k = kind(rng);
      v = k == 0   ? std::numeric_limits<double>::quiet_NaN()
          : k == 1 ? std::numeric_limits<double>::infinity()
                   : value(rng);
    }
    auto view = ref.view(kind(rng) == 0);
    view.columns = 1 + cycle % 21;
    shaper.update(view, kind(rng) < 8);
    ASSERT_TRUE(shaper.horizon().allFinite());
    ASSERT_TRUE(shaper.knowledge().history.allFinite());
    ASSERT_GE(shaper.gain(), 0.0);
    ASSERT_LE(shaper.gain(), 1.0);
  }
  EXPECT_EQ(allocations.count(), 0u);
  EXPECT_GT(shaper.non_finite_replaced(), 0u);
}

TEST(ReferenceShaper, ValidatesSettings) {
  auto s = shaper_settings();
  EXPECT_TRUE(validate(s).empty());
  s.fade_time = -1.0;
  EXPECT_EQ(validate(s), "fade_time: expected a finite number >= 0, got -1.000000");
  s = shaper_settings();
  s.horizon_columns = 0;
  EXPECT_EQ(validate(s), "horizon_columns: expected 1 ... 1001, got 0");
}

}  // namespace
}  // namespace cablecue::daemon
