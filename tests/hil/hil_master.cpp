// Test master for the HIL tests (the daemon comes later): brings the emulated drives up over
// CANopen on a real (v)can, runs cycles of SYNC/TPDO/RPDO with static holding torques and one
// scenario of fault handling, logs every cycle, and checks what the master itself can see.
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/drivers/canopen_master.hpp"
#include "cablecue/drivers/socketcan_bus.hpp"
#include "cablecue/drivers/unix_link_bus.hpp"

namespace {

using namespace cablecue;
using namespace cablecue::drivers;
constexpr std::int64_t kMs = 1'000'000;

struct Options {
  std::string iface;
  std::string unix_path;
  std::string scenario = "run";
  std::string log_path;
  std::string summary_path;
  std::string enabled_file;
  std::string sim_control;
  std::string sim_binary;
  int cycles = 200;
  double window_ms = 30.0;
  double period_ms = 50.0;
};

int failures = 0;
void check(bool ok, const std::string& what) {
  std::cerr << (ok ? "  ok   " : "  FAIL ") << what << '\n';
  if (!ok) ++failures;
}

void sleep_until(std::int64_t t_ns) {
  timespec ts{static_cast<time_t>(t_ns / 1'000'000'000), static_cast<long>(t_ns % 1'000'000'000)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) != 0) {
  }
}

class Runner {
 public:
  Runner(CanBus& bus, const CanSettings& settings, const Options& o)
      : bus_(bus), master_(bus, settings), o_(o), torques_(settings.node_ids.size(), 0.0) {
    const MachineParameters machine = default_machine();
    const RobotModel model(machine);
    const State x0 = neutral_state();
    const ForceDistribution d = distribute_forces(structure_matrix(model, x0),
                                                  static_wrench(model, x0), Input::Constant(5000.0),
                                                  machine.cable_force_min, machine.cable_force_max);
    const double scale =
        machine.winch.drum_radius / machine.winch.gear_ratio / machine.winch.rated_torque * 1000.0;
    for (std::size_t i = 0; i < torques_.size(); ++i)
      holding_[i] = d.forces[static_cast<Eigen::Index>(i)] * scale;  // ‰ of rated torque
    if (!o.log_path.empty()) {
      log_.open(o.log_path);
      log_ << "cycle,phase,sync_sent,received,missing_tpdo1,missing_tpdo2,latency_us";
      for (std::size_t i = 1; i <= torques_.size(); ++i) log_ << ",cw" << i << ",torque" << i;
      log_ << '\n';
    }
  }

  CanopenMaster& master() { return master_; }
  /// How late the last cycle woke up, ms.
  double last_lateness_ms() const { return static_cast<double>(lateness_ns_) * 1e-6; }

  /// One 50 ms cycle; `hold` sends the holding torques.
  CollectResult cycle(const char* phase, bool hold) {
    sleep_until(next_);
    lateness_ns_ = bus_.now_ns() - next_;
    next_ += static_cast<std::int64_t>(o_.period_ms * 1e6);
    const auto sync_failures = master_.statistics().sync_send_failures;
    master_.begin_cycle();
    const bool sync_sent = master_.statistics().sync_send_failures == sync_failures;
    const CollectResult r =
        master_.collect(bus_.now_ns() + static_cast<std::int64_t>(o_.window_ms * 1e6));
    for (std::size_t i = 0; i < torques_.size(); ++i) torques_[i] = hold ? holding_[i] : 0.0;
    master_.send_setpoints(torques_);
    if (r.last_tpdo_time_ns > 0 && r.complete)
      latencies_us_.push_back(static_cast<double>(r.last_tpdo_time_ns - r.sync_time_ns) * 1e-3);
    if (log_.is_open()) {
      log_ << cycle_ << ',' << phase << ',' << (sync_sent ? 1 : 0) << ',' << r.received << ','
           << r.missing_tpdo1 << ',' << r.missing_tpdo2 << ','
           << (r.last_tpdo_time_ns > 0 ? (r.last_tpdo_time_ns - r.sync_time_ns) / 1000 : -1);
      for (std::size_t i = 0; i < torques_.size(); ++i)
        log_ << ',' << master_.node(i).last_controlword << ','
             << master_.node(i).last_target_torque;
      log_ << std::endl;  // complete rows even when the test kills this process
    }
    ++cycle_;
    return r;
  }

  bool enable(int max_cycles) {
    master_.request_enable();
    for (int k = 0; k < max_cycles; ++k) {
      cycle("enable", true);
      if (master_.all_in(cia402::State::kOperationEnabled)) return true;
    }
    return false;
  }

  bool disable(int max_cycles) {
    master_.request_disable();
    for (int k = 0; k < max_cycles; ++k) {
      cycle("disable", false);
      if (master_.all_in(cia402::State::kSwitchOnDisabled)) return true;
    }
    return false;
  }

  void start_clock() { next_ = bus_.now_ns() + 10 * kMs; }
  const std::vector<double>& latencies_us() const { return latencies_us_; }

 private:
  CanBus& bus_;
  CanopenMaster master_;
  Options o_;
  std::vector<double> torques_;
  std::array<double, 16> holding_{};
  std::ofstream log_;
  std::vector<double> latencies_us_;
  std::int64_t next_ = 0;
  std::int64_t lateness_ns_ = 0;
  int cycle_ = 0;
};

bool sim_command(const Options& o, const std::string& command) {
  const std::string cmd =
      o.sim_binary + " --control '" + o.sim_control + "' --command '" + command + "'";
  return std::system(cmd.c_str()) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"HIL test master"};
  Options o;
  app.add_option("--iface", o.iface);
  app.add_option("--unix", o.unix_path);
  app.add_option("--scenario", o.scenario)
      ->check(CLI::IsMember({"run", "heartbeat-loss", "emcy", "bus-off", "loss", "endless"}));
  app.add_option("--cycles", o.cycles);
  app.add_option("--window-ms", o.window_ms);
  app.add_option("--log", o.log_path);
  app.add_option("--summary", o.summary_path);
  app.add_option("--enabled-file", o.enabled_file, "created once all drives are enabled");
  app.add_option("--sim-control", o.sim_control);
  app.add_option("--sim", o.sim_binary, "cablecue-sim binary (unused; kept for the scripts)");
  int heartbeat_timeout_ms = 300;
  app.add_option("--heartbeat-timeout-ms", heartbeat_timeout_ms,
                 "heartbeat consumer time, both ways (UML needs more than the default)");
  CLI11_PARSE(app, argc, argv);

  CanSettings settings;
  settings.tpdo_window_us = static_cast<std::uint32_t>(o.window_ms * 1000);
  settings.sdo_timeout_ms = 500;  // UML: scheduling delays of tens of ms
  // The loss scenario drops 5 % of the drives' frames from power-on, SDO answers included: with
  // 3 tries an answer is lost every time with p = 1.25e-4, and a start-up has ~40 SDOs (seen:
  // node 1's three answers to 0x6076 dropped in a run under UML, hil_loss failed at start-up).
  // Six tries make that 1.6e-8. CAN itself retransmits: on a real bus the shipped 2 retries stand.
  settings.sdo_retries = 5;
  settings.heartbeat_consumer_ms = static_cast<std::uint16_t>(heartbeat_timeout_ms);
  if (const auto errors = validate(settings); !errors.empty()) {
    for (const auto& e : errors) std::cerr << "config: " << e << '\n';
    return 2;
  }
  SocketCanBus socketcan;
  UnixLinkBus link;
  CanBus* bus = nullptr;
  if (!o.iface.empty()) {
    const auto ids = master_receive_ids(settings);
    const OpenStatus s = socketcan.open(o.iface, ids);
    if (s != OpenStatus::kOk) {
      std::cerr << "hil_master: " << o.iface << ": " << to_string(s) << '\n';
      return 2;
    }
    bus = &socketcan;
  } else {
    OpenStatus s = OpenStatus::kNoSuchInterface;
    for (int k = 0; k < 50 && s != OpenStatus::kOk; ++k) {  // the hub may still be starting
      s = link.open(o.unix_path);
      if (s != OpenStatus::kOk) sleep_until(monotonic_ns() + 100 * kMs);
    }
    if (s != OpenStatus::kOk) {
      std::cerr << "hil_master: cannot connect to " << o.unix_path << '\n';
      return 2;
    }
    bus = &link;
  }

  Runner runner(*bus, settings, o);
  CanopenMaster& m = runner.master();
  const StartUpResult up = m.start_up();
  std::cerr << "start-up: " << to_string(up.status) << " node " << int(up.node_id) << " index 0x"
            << std::hex << up.index << std::dec << " sdo " << to_string(up.sdo) << '\n';
  if (up.status != StartUpStatus::kOk) return 1;
  runner.start_clock();
  check(runner.enable(20), "all drives reach operation enabled");
  if (!o.enabled_file.empty()) std::ofstream(o.enabled_file) << "enabled\n";

  const int n = o.cycles;
  const std::size_t drives = m.drives();
  std::ofstream summary;
  if (!o.summary_path.empty()) summary.open(o.summary_path);

  if (o.scenario == "run" || o.scenario == "loss" || o.scenario == "endless") {
    int incomplete = 0;
    for (int k = 0; o.scenario == "endless" || k < n; ++k)
      if (!runner.cycle("run", true).complete) ++incomplete;
    if (o.scenario == "run") {
      // vcan loses nothing: a TPDO missing from its window must have come late (UML under load).
      std::uint64_t missing = 0, late = 0;
      for (std::size_t i = 0; i < drives; ++i) {
        missing += m.node(i).missing_tpdo1 + m.node(i).missing_tpdo2;
        late += m.node(i).late_tpdos;
      }
      summary << "incomplete_cycles=" << incomplete << '\n';
      check(late + 16 >= missing,  // the last cycle's may still be queued
            "every TPDO arrived, " + std::to_string(incomplete) + " cycles had late ones");
    }
    check(m.fault_mask() == 0 || o.scenario == "loss", "no drive faulted");
    check(m.all_in(cia402::State::kOperationEnabled), "all drives still enabled");
  } else if (o.scenario == "heartbeat-loss") {
    for (int k = 0; k < 20; ++k) runner.cycle("run", true);
    const std::int64_t t0 = bus->now_ns();
    check(sim_command(o, "silent 3"), "sim: node 3 silent");
    std::int64_t detected = 0;
    for (int k = 0; k < 80 && detected == 0; ++k) {
      runner.cycle("run", true);
      if (m.node(2).heartbeat_lost) detected = bus->now_ns();
    }
    // The consumer timeout runs from the last heartbeat received, which may arrive after the
    // silence command (the emulator acts on its control socket asynchronously).
    const std::int64_t last_heartbeat = m.node(2).last_heartbeat_ns;
    const double ms = static_cast<double>(detected - last_heartbeat) * 1e-6;
    summary << "heartbeat_detect_ms=" << ms << '\n';
    summary << "silence_to_detect_ms=" << static_cast<double>(detected - t0) * 1e-6 << '\n';
    check(detected != 0, "heartbeat loss of node 3 detected");
    // Checked once per cycle, at the end of its TPDO window: within the timeout plus one period
    // and one window, plus how late that cycle woke up (UML's timer jitter).
    const double limit =
        settings.heartbeat_consumer_ms + o.period_ms + o.window_ms + runner.last_lateness_ms();
    check(detected != 0 && ms > settings.heartbeat_consumer_ms && ms <= limit,
          "detected " + std::to_string(ms) + " ms after the last heartbeat (timeout " +
              std::to_string(settings.heartbeat_consumer_ms) + ", limit " + std::to_string(limit) +
              ")");
    check(m.fault_mask() == (1u << 2), "only node 3 faulted");
    for (int k = 0; k < 10; ++k) runner.cycle("run", true);
    for (std::size_t i = 0; i < drives; ++i)
      if (i != 2)
        check(m.feedback(i).state == cia402::State::kOperationEnabled, "node stays enabled");
    check(sim_command(o, "silent 3 off"), "sim: node 3 back");
  } else if (o.scenario == "emcy") {
    for (int k = 0; k < 20; ++k) runner.cycle("run", true);
    check(sim_command(o, "fault 5 0x2310"), "sim: node 5 faults (0x2310)");
    bool seen = false;
    for (int k = 0; k < 20 && !seen; ++k) {
      runner.cycle("run", true);
      seen = m.node(4).emcy_active && m.feedback(4).state == cia402::State::kFault;
    }
    check(seen, "EMCY of node 5 reported and drive in fault");
    char code[16];
    std::snprintf(code, sizeof code, "0x%04X", m.node(4).last_emcy.error_code);
    summary << "emcy_node=5\nemcy_code=" << code << '\n';
    check(m.node(4).last_emcy.error_code == 0x2310, std::string("EMCY code ") + code);
    // Reset, then a new enable: the master steps a drive up only under a new enable request.
    m.request_fault_reset();
    for (int k = 0; k < 4; ++k) runner.cycle("run", true);
    m.request_enable();
    bool back = false;
    for (int k = 0; k < 20 && !back; ++k) {
      runner.cycle("run", true);
      back = m.all_in(cia402::State::kOperationEnabled);
    }
    check(back, "fault reset and re-enable of node 5");
  } else if (o.scenario == "bus-off") {
    for (int k = 0; k < 20; ++k) runner.cycle("run", true);
    check(std::system(("ip link set " + o.iface + " down").c_str()) == 0, "ip link set down");
    bool down = false;
    for (int k = 0; k < 10; ++k) {
      runner.cycle("down", true);
      down = down || bus->state() == BusState::kDown;
    }
    summary << "bus_down_events=" << bus->statistics().bus_down << '\n';
    check(down, "bus down detected");
    check(std::system(("ip link set " + o.iface + " up").c_str()) == 0, "ip link set up");
    bool recovered = false;
    for (int k = 0; k < 40 && !recovered; ++k) {
      runner.cycle("recover", true);
      recovered = bus->state() == BusState::kActive && m.all_in(cia402::State::kOperationEnabled) &&
                  m.fault_mask() == 0;
    }
    summary << "bus_restarts=" << bus->statistics().restarted << '\n';
    check(recovered, "bus recovered and drives re-enabled");
    int incomplete = 0;
    for (int k = 0; k < 20; ++k) incomplete += runner.cycle("run", true).complete ? 0 : 1;
    check(incomplete <= 3,
          std::to_string(20 - incomplete) + " of 20 cycles after recovery complete");
  }

  check(runner.disable(30), "all drives disabled cleanly");
  for (std::size_t i = 0; i < drives; ++i) {
    const NodeStatus& s = m.node(i);
    const std::string p = "node." + std::to_string(s.node_id) + '.';
    summary << p << "missing_tpdo1=" << s.missing_tpdo1 << '\n'
            << p << "missing_tpdo2=" << s.missing_tpdo2 << '\n'
            << p << "late_tpdos=" << s.late_tpdos << '\n';
  }
  const auto& st = m.statistics();
  summary << "cycles=" << st.cycles << "\nmalformed=" << st.malformed_frames
          << "\nunknown=" << st.unknown_frames << "\nlate_frames=" << st.late_frames
          << "\nduplicates=" << st.duplicate_tpdos << '\n';
  auto lat = runner.latencies_us();
  std::sort(lat.begin(), lat.end());
  if (!lat.empty()) {
    double sum = 0;
    for (double v : lat) sum += v;
    summary << "sync_to_last_tpdo_us.mean=" << sum / static_cast<double>(lat.size())
            << "\nsync_to_last_tpdo_us.p99=" << lat[lat.size() * 99 / 100]
            << "\nsync_to_last_tpdo_us.max=" << lat.back() << '\n';
  }
  std::cerr << (failures == 0 ? "PASS" : "FAIL") << " scenario " << o.scenario << '\n';
  return failures == 0 ? 0 : 1;
}
