// Telemetry: the SPSC ring under two threads, overflow counting, the writer's CSV and binary
// logs (rotation, retention, file mode 0640), the UDP JSON stream, and the plot script.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "../support/allocation_counter.hpp"
#include "cablecue/daemon/telemetry.hpp"

namespace cablecue::daemon {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

struct Item {
  std::uint64_t value;
  std::uint64_t check;  // = ~value: detects torn slots
};

TEST(SpscRing, DeliversEverythingInOrderWhenTheReaderKeepsUp) {
  SpscRing<Item> ring(8192);
  constexpr std::uint64_t kItems = 20000;
  std::uint64_t failures = 0;
  std::thread producer([&] {
    const auto start = std::chrono::steady_clock::now();
    for (std::uint64_t i = 0; i < kItems; ++i) {
      if (!ring.push({i, ~i})) ++failures;
      if (i % 64 == 63) std::this_thread::sleep_until(start + (i + 1) * 20us);  // ≈ 50 000/s
    }
  });
  std::uint64_t expected = 0;
  bool in_order = true;
  while (expected < kItems) {
    Item item;
    if (ring.pop(item)) {
      in_order = in_order && item.value == expected && item.check == ~expected;
      ++expected;
    } else if (failures > 0) {
      break;
    }
  }
  producer.join();
  EXPECT_EQ(failures, 0u);
  EXPECT_EQ(ring.dropped(), 0u);
  EXPECT_TRUE(in_order);
  EXPECT_EQ(expected, kItems);
}

TEST(SpscRing, CountsOverflowWhenTheReaderDoesNotKeepUp) {
  SpscRing<Item> ring(100);  // rounded up to 128
  ASSERT_EQ(ring.capacity(), 128u);
  for (std::uint64_t i = 0; i < 200; ++i) ring.push({i, ~i});
  EXPECT_EQ(ring.dropped(), 72u);
  EXPECT_EQ(ring.size(), 128u);
  Item item;
  for (std::uint64_t i = 0; i < 128; ++i) {
    ASSERT_TRUE(ring.pop(item));
    EXPECT_EQ(item.value, i);  // the oldest are kept, the newest dropped
  }
  EXPECT_FALSE(ring.pop(item));
}

TEST(SpscRing, SlowReaderUnderTwoThreadsLosesOnlyWhatIsCounted) {
  SpscRing<Item> ring(64);
  constexpr std::uint64_t kItems = 50000;
  std::atomic<bool> done{false};
  std::uint64_t accepted = 0;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kItems; ++i) accepted += ring.push({i, ~i}) ? 1 : 0;
    done.store(true);
  });
  std::uint64_t received = 0, last = 0;
  bool ok = true;
  Item item;
  auto take = [&] {
    ok = ok && item.check == ~item.value && (received == 0 || item.value > last);
    last = item.value;
    ++received;
  };
  for (;;) {
    if (ring.pop(item)) {
      take();
      if (received % 16 == 0) std::this_thread::sleep_for(50us);  // slower than the producer
    } else if (done.load()) {
      if (!ring.pop(item)) break;  // the producer's last push may land after the failed pop
      take();
    }
  }
  producer.join();
  EXPECT_TRUE(ok);
  EXPECT_GT(ring.dropped(), 0u);
  EXPECT_EQ(received, accepted);
  EXPECT_EQ(received + ring.dropped(), kItems);
}

TelemetryRecord record(std::uint64_t cycle) {
  TelemetryRecord r;
  r.cycle = cycle;
  r.time_s = 0.05 * static_cast<double>(cycle);
  r.daemon_state = 4;
  r.period_us = 50000.0 + 1.25 * static_cast<double>(cycle % 7);
  r.feedback_us = 812.5;
  r.reference = {0.1, -0.2, -9.81, 0.01, 0.02, 0.03};
  r.output = {0.11, -0.19, -9.8, 0.011, 0.019, 0.031};
  for (int i = 0; i < kNx; ++i)
    r.estimated_state[static_cast<std::size_t>(i)] = 0.001 * i + 1e-7 * static_cast<double>(cycle);
  for (int i = 0; i < kNu; ++i) {
    r.force_commanded_N[static_cast<std::size_t>(i)] =
        5000.0 + i + 0.125 * static_cast<double>(cycle);
    r.force_measured_N[static_cast<std::size_t>(i)] = 4999.5 + i;
    r.torque_setpoint_Nm[static_cast<std::size_t>(i)] = 20.0 + 0.01 * i;
  }
  r.qp_status = 0;
  r.qp_iterations = 7;
  return r;
}

class TelemetryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("cablecue-telemetry-" + std::to_string(getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  TelemetrySettings settings() const {
    TelemetrySettings s;
    s.directory = dir_ / "logs";
    s.poll_interval_s = 0.002;
    return s;
  }
  static std::vector<std::string> lines(const fs::path& p) {
    std::ifstream f(p);
    std::vector<std::string> out;
    for (std::string l; std::getline(f, l);) out.push_back(l);
    return out;
  }
  static unsigned mode(const fs::path& p) {
    struct stat st {};
    stat(p.c_str(), &st);
    return st.st_mode & 07777;
  }
  fs::path dir_;
};

TEST_F(TelemetryTest, WritesACsvLogWithMode0640WhateverTheUmask) {
  const mode_t old_umask = umask(0);  // the most permissive umask: the file must still be 0640
  TelemetryWriter writer(settings());
  std::string error;
  for (std::uint64_t c = 0; c < 10; ++c) ASSERT_TRUE(writer.push(record(c)));  // before start
  ASSERT_TRUE(writer.start(error)) << error;
  for (std::uint64_t c = 10; c < 100; ++c) ASSERT_TRUE(writer.push(record(c)));
  writer.stop();
  umask(old_umask);
  const auto files = writer.files();
  ASSERT_EQ(files.size(), 1u);
  EXPECT_EQ(mode(files[0]), 0640u);
  EXPECT_EQ(mode(dir_ / "logs"), 0750u);
  EXPECT_EQ(files[0].extension(), ".csv");
  const auto l = lines(files[0]);
  ASSERT_EQ(l.size(), 101u);
  EXPECT_EQ(l[0], telemetry_csv_header());
  EXPECT_EQ(l[0].substr(0, 31), "cycle,time_s,daemon_state,fault");
  // Row 42: every value round-trips.
  std::stringstream row(l[43]);
  std::vector<double> v;
  for (std::string f; std::getline(row, f, ',');) v.push_back(std::stod(f));
  ASSERT_EQ(v.size(), telemetry_field_names().size());
  const auto r = record(42);
  EXPECT_EQ(v[0], 42.0);
  EXPECT_EQ(v[1], r.time_s);
  const auto names = telemetry_field_names();
  auto at = [&](const std::string& n) {
    return v[static_cast<std::size_t>(std::find(names.begin(), names.end(), n) - names.begin())];
  };
  EXPECT_EQ(at("u_cmd_3"), r.force_commanded_N[2]);
  EXPECT_EQ(at("x_q_w"), r.estimated_state[3]);
  EXPECT_EQ(at("ref_f_z"), -9.81);
  EXPECT_EQ(at("qp_iterations"), 7.0);
  const auto c = writer.counters();
  EXPECT_EQ(c.pushed, 100u);
  EXPECT_EQ(c.written, 100u);
  EXPECT_EQ(c.dropped, 0u);
  EXPECT_EQ(c.write_errors, 0u);
  const nlohmann::json j = c;
  EXPECT_EQ(j["written"], 100);
  EXPECT_EQ(j["dropped"], 0);
}

TEST_F(TelemetryTest, RotatesBySizeAndKeepsOnlyTheNewestFiles) {
  auto s = settings();
  s.max_file_bytes = 8192;
  s.max_files = 3;
  TelemetryWriter writer(s);
  std::string error;
  ASSERT_TRUE(writer.start(error)) << error;
  for (std::uint64_t c = 0; c < 200; ++c) {
    while (!writer.push(record(c))) std::this_thread::sleep_for(1ms);
  }
  writer.stop();
  const auto files = writer.files();
  const auto counters = writer.counters();
  ASSERT_EQ(files.size(), 3u);
  EXPECT_GT(counters.files_opened, 3u);
  EXPECT_EQ(counters.files_deleted, counters.files_opened - 3);
  std::size_t on_disk = 0;
  for (const auto& e : fs::directory_iterator(dir_ / "logs")) {
    ++on_disk;
    EXPECT_LE(fs::file_size(e.path()), 8192u);
    EXPECT_EQ(mode(e.path()), 0640u);
    EXPECT_EQ(lines(e.path())[0], telemetry_csv_header());
  }
  EXPECT_EQ(on_disk, 3u);
  // The newest file ends with the last record.
  const auto last = lines(files.back()).back();
  EXPECT_EQ(last.substr(0, last.find(',')), "199");
}

TEST_F(TelemetryTest, BinaryLogRoundTrips) {
  auto s = settings();
  s.format = TelemetryFormat::kBinary;
  TelemetryWriter writer(s);
  std::string error;
  ASSERT_TRUE(writer.start(error)) << error;
  for (std::uint64_t c = 0; c < 50; ++c) ASSERT_TRUE(writer.push(record(c)));
  writer.stop();
  ASSERT_EQ(writer.files().size(), 1u);
  std::vector<TelemetryRecord> back;
  ASSERT_TRUE(read_telemetry_binary(writer.files()[0], back, error)) << error;
  ASSERT_EQ(back.size(), 50u);
  for (std::uint64_t c = 0; c < 50; ++c) {
    const auto r = record(c);
    EXPECT_EQ(std::memcmp(&back[c], &r, sizeof(r)), 0) << c;
  }
  EXPECT_EQ(mode(writer.files()[0]), 0640u);
  // A truncated file is reported.
  fs::resize_file(writer.files()[0], fs::file_size(writer.files()[0]) - 3);
  EXPECT_FALSE(read_telemetry_binary(writer.files()[0], back, error));
  EXPECT_NE(error.find("truncated"), std::string::npos);
}

TEST_F(TelemetryTest, StreamsJsonOverUdp) {
  const int rx = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(rx, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
  socklen_t len = sizeof(a);
  getsockname(rx, reinterpret_cast<sockaddr*>(&a), &len);
  timeval tv{2, 0};
  setsockopt(rx, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));

  auto s = settings();
  s.log_enabled = false;
  s.stream_enabled = true;
  s.stream_port = ntohs(a.sin_port);
  s.stream_every = 2;
  TelemetryWriter writer(s);
  std::string error;
  ASSERT_TRUE(writer.start(error)) << error;
  for (std::uint64_t c = 1; c <= 6; ++c) ASSERT_TRUE(writer.push(record(c)));
  std::vector<std::uint64_t> cycles;
  char buffer[65536];
  for (int i = 0; i < 3; ++i) {
    const ssize_t n = recv(rx, buffer, sizeof(buffer), 0);
    ASSERT_GT(n, 0);
    const auto j = nlohmann::json::parse(std::string(buffer, static_cast<std::size_t>(n)));
    ASSERT_TRUE(j.is_object());
    EXPECT_EQ(j.size(), telemetry_field_names().size());
    EXPECT_DOUBLE_EQ(j["ref_f_z"].get<double>(), -9.81);
    cycles.push_back(j["cycle"].get<std::uint64_t>());
  }
  writer.stop();
  close(rx);
  EXPECT_EQ(cycles, (std::vector<std::uint64_t>{2, 4, 6}));  // every second record
  EXPECT_EQ(writer.counters().streamed, 3u);
  EXPECT_FALSE(fs::exists(dir_ / "logs"));  // logging off: no files
}

TEST_F(TelemetryTest, NonFiniteValuesBecomeJsonNull) {
  auto r = record(1);
  r.feedback_us = std::numeric_limits<double>::quiet_NaN();
  const auto j = telemetry_json(r);
  EXPECT_TRUE(j["feedback_us"].is_null());
  EXPECT_NO_THROW((void)j.dump());
}

TEST_F(TelemetryTest, PushAndClaimAreAllocationFreeAndCountOverflow) {
  auto s = settings();
  s.ring_capacity = 16;
  TelemetryWriter writer(s);  // not started: nobody drains
  const auto r = record(3);
  std::size_t refused = 0;
  {
    testing::AllocationCounter allocations;
    for (int i = 0; i < 20; ++i) refused += writer.push(r) ? 0 : 1;
    EXPECT_EQ(writer.claim(), nullptr);
    EXPECT_EQ(allocations.count(), 0u);
  }
  EXPECT_EQ(refused, 4u);
  EXPECT_EQ(writer.counters().dropped, 5u);
  EXPECT_EQ(writer.counters().pushed, 16u);
}

TEST_F(TelemetryTest, RejectsInvalidSettings) {
  auto s = settings();
  s.max_file_bytes = 100;
  std::string error;
  EXPECT_FALSE(TelemetryWriter(s).start(error));
  EXPECT_EQ(error, "max_file_bytes: expected >= 4096, got 100");
  s = settings();
  s.file_prefix = "../x";
  EXPECT_EQ(validate(s), "file_prefix: expected a file name without '/', got '../x'");
  s = settings();
  s.stream_enabled = true;
  s.stream_address = "example.org";
  EXPECT_EQ(validate(s), "stream_address: expected an IPv4 address, got 'example.org'");
}

TEST_F(TelemetryTest, PlotScriptDrawsACsvLog) {
  TelemetryWriter writer(settings());
  std::string error;
  ASSERT_TRUE(writer.start(error)) << error;
  for (std::uint64_t c = 0; c < 60; ++c) ASSERT_TRUE(writer.push(record(c)));
  writer.stop();
  const fs::path png = dir_ / "plot.png";
  const std::string cmd = "/usr/bin/python3 " + std::string(CABLECUE_SOURCE_DIR) +
                          "/tools/plot_telemetry.py " + writer.files()[0].string() + " --output " +
                          png.string() + " >/dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 0) << cmd;
  ASSERT_TRUE(fs::exists(png));
  std::ifstream f(png, std::ios::binary);
  char magic[8] = {};
  f.read(magic, 8);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
}

}  // namespace
}  // namespace cablecue::daemon
