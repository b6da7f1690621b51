// Reloads from two threads at once (cablecued: SIGHUP on the main thread, `cablecuectl reload` on
// the command server's) run one after the other through reload_live_settings, so the running
// configuration ends with the settings the cycle took last. Run under TSan too (tools/run-tests):
// without the serialisation the two writes of the running configuration are a reported race.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cablecue/config/config_path.hpp"
#include "cablecue/daemon/live_reload.hpp"

namespace cablecue::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

class LiveReload : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("cablecue_test_live_reload_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    for (const auto& entry :
         fs::directory_iterator(config::source_tree_config_path().parent_path()))
      if (entry.path().extension() == ".yaml")
        fs::copy_file(entry.path(), dir_ / entry.path().filename());
    std::ifstream in(dir_ / "controller.yaml");
    std::stringstream text;
    text << in.rdbuf();
    controller_yaml_ = text.str();
    auto loaded = config::load_configuration(dir_ / "cablecue.yaml");
    ASSERT_TRUE(loaded.ok()) << loaded.error_text();
    running_ = std::move(loaded).value();
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// controller.yaml with the first output weight `w`.
  void write_first_output_weight(int w) {
    static const std::regex line(R"(output_weight: \[1,)");
    std::ofstream(dir_ / "controller.yaml")
        << std::regex_replace(controller_yaml_, line, "output_weight: [" + std::to_string(w) + ",");
  }

  fs::path dir_;
  std::string controller_yaml_;
  config::Configuration running_;
};

TEST_F(LiveReload, TwoReloadsAtOnceRunOneAfterTheOtherAndTheLastHandedOverIsKept) {
  std::mutex serialise;
  // The stand-in for the cycle: records what it was handed, in order; the first hand-over
  // waits (up to 300 ms) for a second one, which only an unserialised reload could make.
  std::mutex m;
  std::condition_variable cv;
  std::vector<double> handed_over;
  int inside = 0, most_inside = 0;
  bool first_posted = false;
  const LiveHandOver cycle = [&](const config::LiveSettings& live) {
    std::unique_lock lock(m);
    most_inside = std::max(most_inside, ++inside);
    handed_over.push_back(live.weights.output(0));
    if (handed_over.size() == 1) {
      first_posted = true;
      cv.notify_all();
      cv.wait_for(lock, 300ms, [&] { return handed_over.size() > 1; });
    }
    --inside;
    return std::string();
  };
  write_first_output_weight(7);
  std::string error_a, error_b;
  bool ok_a = false, ok_b = false;
  std::thread a([&] {
    ok_a = reload_live_settings(dir_ / "cablecue.yaml", running_, serialise, cycle, error_a);
  });
  {  // the first has read the file (weight 7) and waits in its hand-over: change the file
    std::unique_lock lock(m);
    ASSERT_TRUE(cv.wait_for(lock, 10s, [&] { return first_posted; }));
  }
  write_first_output_weight(9);
  std::thread b([&] {
    ok_b = reload_live_settings(dir_ / "cablecue.yaml", running_, serialise, cycle, error_b);
  });
  a.join();
  b.join();
  EXPECT_TRUE(ok_a) << error_a;
  EXPECT_TRUE(ok_b) << error_b;
  EXPECT_EQ(handed_over, (std::vector<double>{7.0, 9.0}));
  EXPECT_EQ(most_inside, 1) << "two hand-overs at once";
  // What the cycle runs last is what the running configuration holds.
  EXPECT_EQ(running_.controller.weights.output(0), 9.0);
}

TEST_F(LiveReload, ARefusedHandOverOrAnInvalidFileLeavesTheRunningSettings) {
  std::mutex serialise;
  const double before = running_.controller.weights.output(0);
  write_first_output_weight(5);
  std::string error;
  EXPECT_FALSE(reload_live_settings(
      dir_ / "cablecue.yaml", running_, serialise,
      [](const config::LiveSettings&) { return std::string("not_holding_or_running"); }, error));
  EXPECT_EQ(error, "not_holding_or_running");
  EXPECT_EQ(running_.controller.weights.output(0), before);
  std::ofstream(dir_ / "controller.yaml") << "controller: {horizon: 1000000}\n";
  bool handed = false;
  EXPECT_FALSE(reload_live_settings(
      dir_ / "cablecue.yaml", running_, serialise,
      [&](const config::LiveSettings&) {
        handed = true;
        return std::string();
      },
      error));
  EXPECT_FALSE(handed);
  EXPECT_NE(error.find("controller.horizon"), std::string::npos) << error;
  EXPECT_EQ(running_.controller.weights.output(0), before);
  EXPECT_TRUE(serialise.try_lock());  // released on every path
  serialise.unlock();
}

}  // namespace
}  // namespace cablecue::daemon
