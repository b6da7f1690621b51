#include "drive_simulator.hpp"

#include <cmath>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>

#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/winch.hpp"

namespace cablecue::sim {

using drivers::CanFrame;
using emulation::DriveEvent;
using emulation::EmulatedDrive;

namespace {
constexpr double kNsToS = 1e-9;

const char* to_string(emulation::SafetyStop s) {
  switch (s) {
    case emulation::SafetyStop::kNone:
      return "none";
    case emulation::SafetyStop::kMasterHeartbeat:
      return "master-heartbeat";
    case emulation::SafetyStop::kRpdoTimeout:
      return "rpdo-timeout";
    case emulation::SafetyStop::kNmt:
      return "nmt";
  }
  return "?";
}
}  // namespace

DriveSimulator::DriveSimulator(drivers::CanBus& bus, const drivers::CanSettings& can,
                               const MachineParameters& machine, const plant::PlantSettings& plant,
                               const SimulatorOptions& options)
    : bus_(bus), impaired_(bus, options.seed), can_(can), options_(options) {
  const RobotModel model(machine);
  const WinchCalibration calibration = calibration_at_pose(model, neutral_state());
  plant_ = std::make_unique<plant::DrivesPlant>(machine, plant, calibration, options.drives_plant);
  // Drives as they come from the factory: their PDO layout is not can.yaml's, and a restart
  // (power-on, NMT reset) restores it; the master configures them at every start-up.
  for (std::uint8_t id : can_.node_ids)
    drives_.push_back(std::make_unique<EmulatedDrive>(impaired_, can_, id, machine.winch,
                                                      emulation::DriveOptions{}));
  brake_opens_ns_.assign(drives_.size(), std::numeric_limits<std::int64_t>::max());
}

int DriveSimulator::cable_of_node(int node) const {
  for (std::size_t i = 0; i < drives_.size(); ++i)
    if (drives_[i]->node_id() == node) return static_cast<int>(i);
  return -1;
}

void DriveSimulator::start(std::int64_t now_ns) {
  start_ns_ = plant_ns_ = now_ns;
  next_step_ns_ = now_ns;
  next_record_ns_ = now_ns;
  next_release_ns_ = std::numeric_limits<std::int64_t>::max();
  // The brakes have held the cables since before power-on: they carry their torques already.
  const Input held = plant_->cable_tensions() * plant_->winch().parameters().drum_radius /
                     plant_->winch().parameters().gear_ratio;
  for (int i = 0; i < kCables; ++i) plant_->engage_brake(i, held(i));
  std::fill(brake_opens_ns_.begin(), brake_opens_ns_.end(),
            std::numeric_limits<std::int64_t>::max());
  for (auto& d : drives_) d->power_on(now_ns);
}

plant::PlantStatus DriveSimulator::start(std::int64_t now_ns, const State& x0,
                                         const Input& tensions) {
  const plant::PlantStatus s = plant_->reset(x0, tensions, plant_->time());
  if (s != plant::PlantStatus::kOk) return s;
  start(now_ns);
  return s;
}

void DriveSimulator::advance_plant(std::int64_t now_ns) {
  if (static_cast<double>(now_ns - plant_ns_) * kNsToS < 2e-5) return;
  // The drives' torques are the input, constant until the next event: one plant step, however
  // long (the brakes are in the plant's right-hand side, its integrator controls their error).
  const double dt = static_cast<double>(now_ns - plant_ns_) * kNsToS;
  Input torque;
  for (std::size_t i = 0; i < drives_.size(); ++i) {
    const auto c = static_cast<int>(i);
    const bool commanded = drives_[i]->brake_engaged();
    if (commanded) {
      brake_opens_ns_[i] = std::numeric_limits<std::int64_t>::max();
    } else if (brake_opens_ns_[i] == std::numeric_limits<std::int64_t>::max()) {
      brake_opens_ns_[i] = plant_ns_ + static_cast<std::int64_t>(options_.brake_release_s * 1e9);
    }
    const bool brake = commanded || plant_ns_ < brake_opens_ns_[i];
    // A brake closes as its drive lets go: it takes the cable's torque by winding up.
    if (brake && !plant_->brake(c).engaged) plant_->engage_brake(c);
    if (!brake && plant_->brake(c).engaged) plant_->release_brake(c);
    torque[c] = drives_[i]->motor_torque();
  }
  const std::int64_t t0 = bus_.now_ns();
  plant_status_ = plant_->step(torque, dt);
  const std::int64_t spent = bus_.now_ns() - t0;
  ++plant_steps_;
  plant_step_ns_total_ += spent;
  plant_step_ns_max_ = std::max(plant_step_ns_max_, spent);
  if (plant_status_ != plant::PlantStatus::kOk) ++plant_failures_;
  plant_ns_ = now_ns;
}

void DriveSimulator::handle(const CanFrame& f, std::int64_t now_ns) {
  if (f.id == can_.sync_cob_id || f.id == can_.nmt_cob_id ||
      f.id == static_cast<std::uint32_t>(can_.heartbeat_cob_id_base + can_.master_node_id) ||
      (f.id & 0x780) == (can_.rpdo1.cob_id_base & 0x780))
    last_master_frame_ns_ = now_ns;
  const bool sync = f.id == can_.sync_cob_id;
  // A new command acts from this instant: integrate up to now under the previous torques first.
  if (!sync) advance_plant(now_ns);
  // At most one plant step: a simulator running late has stale data, not extrapolated data.
  const double lag_s =
      std::clamp(static_cast<double>(now_ns - plant_ns_) * kNsToS, 0.0, options_.step_s);
  // Drives latch the encoder at SYNC; the plant's last step is up to step_s older, which at
  // 1 m/s of cable speed would be millimetres: carry the angle forward with the velocity (the
  // drive rounds it to whole counts at its wire).
  WinchMeasurements& m = at_sync_;
  m = plant_->measurements();
  m.motor_angle += m.motor_velocity * lag_s;
  for (std::size_t i = 0; i < drives_.size(); ++i) {
    EmulatedDrive& d = *drives_[i];
    if (d.handle(f, now_ns) != DriveEvent::kSync) continue;
    const auto c = static_cast<Eigen::Index>(i);
    if (d.brake_engaged()) m.motor_torque[c] = 0.0;
    d.send_tpdos(m, static_cast<int>(i));
  }
  next_release_ns_ = impaired_.release(now_ns);
}

void DriveSimulator::tick(std::int64_t now_ns) {
  if (now_ns >= next_step_ns_) {
    advance_plant(now_ns);
    next_step_ns_ = now_ns + static_cast<std::int64_t>(options_.step_s * 1e9);
  }
  for (auto& d : drives_) d->update(now_ns);
  if (record_.is_open() && now_ns >= next_record_ns_) {
    record_row();
    next_record_ns_ += static_cast<std::int64_t>(options_.record_period_s * 1e9);
    if (next_record_ns_ < now_ns) next_record_ns_ = now_ns;
  }
  next_release_ns_ = impaired_.release(now_ns);
}

std::int64_t DriveSimulator::next_wakeup() const {
  return std::min(next_step_ns_, next_release_ns_);
}

bool DriveSimulator::open_record(const std::string& path) {
  record_.open(path);
  if (!record_) return false;
  record_ << "t,x,y,z,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz";
  for (int i = 1; i <= 8; ++i) record_ << ",tension_" << i;
  for (int i = 1; i <= 8; ++i) record_ << ",torque_" << i;
  for (int i = 1; i <= 8; ++i) record_ << ",state_" << i;
  record_ << '\n';
  return true;
}

void DriveSimulator::record_row() {
  const State x = plant_->platform_state();
  const Input t = plant_->cable_tensions();
  const Input tau = plant_->applied_torques();
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4f", static_cast<double>(plant_ns_ - start_ns_) * kNsToS);
  record_ << buf;
  for (int k = 0; k < kNx; ++k) {
    std::snprintf(buf, sizeof buf, ",%.9g", x[k]);
    record_ << buf;
  }
  for (int k = 0; k < 8; ++k) {
    std::snprintf(buf, sizeof buf, ",%.3f", t[k]);
    record_ << buf;
  }
  for (int k = 0; k < 8; ++k) {
    std::snprintf(buf, sizeof buf, ",%.4f", tau[k]);
    record_ << buf;
  }
  for (const auto& d : drives_) record_ << ',' << static_cast<int>(d->state());
  record_ << '\n';
}

std::string DriveSimulator::command(const std::string& line, std::int64_t now_ns) {
  std::istringstream in(line);
  std::string cmd;
  in >> cmd;
  if (cmd.empty()) return "error empty command";
  if (cmd == "status") {
    std::ostringstream out;
    out << "ok t=" << static_cast<double>(now_ns - start_ns_) * kNsToS
        << " loss=" << impaired_.loss_probability() << " loss_max_run=" << impaired_.loss_max_run()
        << " delay_ms=" << static_cast<double>(impaired_.delay_ns()) * 1e-6;
    for (const auto& d : drives_)
      out << " node" << int(d->node_id()) << '=' << drivers::cia402::to_string(d->state());
    return out.str();
  }
  if (cmd == "loss") {
    double p = -1;
    if (!(in >> p) || p < 0.0 || p > 1.0) return "error loss needs a probability in [0, 1]";
    // Optional: `max-run N`, at most N frames of one COB-ID lost in a row.
    std::string word;
    long max_run = 0;
    if (in >> word) {
      if (word != "max-run" || !(in >> max_run) || max_run < 0 || max_run > 1000)
        return "error loss P [max-run N] (N in [0, 1000], 0: unbounded)";
    }
    impaired_.set_loss_probability(p, static_cast<std::uint32_t>(max_run));
    return "ok";
  }
  if (cmd == "delay") {
    double ms = -1;
    if (!(in >> ms) || ms < 0.0 || ms > 10000.0) return "error delay needs milliseconds";
    impaired_.set_delay_ns(static_cast<std::int64_t>(ms * 1e6));
    return "ok";
  }
  if (cmd == "clear") {
    plant_->clear_faults();
    impaired_.set_loss_probability(0.0);
    impaired_.set_delay_ns(0);
    for (auto& d : drives_) {
      d->set_silent(false);
      d->set_tpdos_muted(false);
      d->set_tpdo2_muted(false);
      d->set_rpdos_ignored(false);
      d->set_heartbeat_muted(false);
    }
    return "ok";
  }
  int node = 0;
  if (!(in >> node)) return "error " + cmd + " needs a node id";
  const int cable = cable_of_node(node);
  if (cable < 0) return "error no node " + std::to_string(node);
  EmulatedDrive& d = *drives_[static_cast<std::size_t>(cable)];
  if (cmd == "silent" || cmd == "mute-pdos" || cmd == "mute-tpdo2" || cmd == "mute-heartbeat" ||
      cmd == "ignore-rpdos") {
    std::string onoff = "on";
    in >> onoff;
    if (onoff != "on" && onoff != "off") return "error " + cmd + " NODE takes on or off";
    const bool on = onoff == "on";
    if (cmd == "silent")
      d.set_silent(on);
    else if (cmd == "mute-pdos")
      d.set_tpdos_muted(on);
    else if (cmd == "mute-tpdo2")
      d.set_tpdo2_muted(on);
    else if (cmd == "ignore-rpdos")
      d.set_rpdos_ignored(on);
    else
      d.set_heartbeat_muted(on);
    return "ok";
  }
  if (cmd == "local-stop") {  // STO / a stop input: power off, no EMCY, no fault state
    d.local_stop();
    return "ok";
  }
  if (cmd == "reboot") {  // the drive restarts: boot-up, pre-operational, configuration lost
    d.power_on(now_ns);
    return "ok";
  }
  if (cmd == "identity" || cmd == "not-mappable" || cmd == "od") {
    // Numbers in C notation (0x… hexadecimal), each within its object's range.
    const auto number = [&in](unsigned long max, unsigned long& value) {
      std::string text;
      if (!(in >> text)) return false;
      char* end = nullptr;
      errno = 0;
      value = std::strtoul(text.c_str(), &end, 0);
      return errno == 0 && end != text.c_str() && *end == '\0' && text[0] != '-' && value <= max;
    };
    unsigned long a = 0, b = 0, c = 0;
    if (cmd == "identity") {
      if (!number(0xFFFFFFFFul, a) || !number(0xFFFFFFFFul, b) || !number(0xFFFFFFFFul, c))
        return "error identity NODE VENDOR PRODUCT REVISION (each a u32)";
      d.set_identity(static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b),
                     static_cast<std::uint32_t>(c));
      return "ok";
    }
    if (!number(0xFFFFul, a) || !number(0xFFul, b))
      return "error " + cmd + " NODE INDEX SUB (INDEX a u16, SUB a u8)";
    if (cmd == "od") {  // read an object as a drive tool would
      std::uint32_t value = 0, abort = 0;
      std::uint8_t size = 0;
      char buf[40];
      if (!d.read(static_cast<std::uint16_t>(a), static_cast<std::uint8_t>(b), value, size,
                  abort)) {
        std::snprintf(buf, sizeof buf, "error abort 0x%08X", static_cast<unsigned>(abort));
        return buf;
      }
      std::snprintf(buf, sizeof buf, "ok 0x%08X", static_cast<unsigned>(value));
      return buf;
    }
    d.set_not_mappable(static_cast<std::uint16_t>(a), static_cast<std::uint8_t>(b));
    return "ok";
  }
  if (cmd == "fault") {
    std::string code_text;
    if (!(in >> code_text)) return "error fault needs an EMCY code";
    char* end = nullptr;
    errno = 0;
    const unsigned long code = std::strtoul(code_text.c_str(), &end, 0);
    if (errno != 0 || end == code_text.c_str() || *end != '\0' || code == 0 || code > 0xFFFF)
      return "error EMCY code must be in 0x0001 … 0xFFFF, got " + code_text;
    d.inject_fault(static_cast<std::uint16_t>(code), now_ns);
    return "ok";
  }
  double value = 0.0;
  if (!(in >> value)) return "error " + cmd + " needs a value";
  plant::PlantStatus s = plant::PlantStatus::kInvalidArgument;
  if (cmd == "force-stuck")
    s = plant_->set_stuck(plant::DriveSensor::kCableForce, cable, value);
  else if (cmd == "force-bias")
    s = plant_->add_bias(plant::DriveSensor::kCableForce, cable, value);
  else if (cmd == "encoder-jump")
    s = plant_->jump_encoder(cable, value);
  else
    return "error unknown command " + cmd;
  if (s != plant::PlantStatus::kOk) return std::string("error ") + to_string(s);
  plant_->refresh_measurements();
  return "ok";
}

void DriveSimulator::write_statistics(std::ostream& out) const {
  const double t_end = static_cast<double>(plant_ns_ - start_ns_) * kNsToS;
  out << "duration_s=" << t_end << '\n';
  out << "plant_failures=" << plant_failures_ << '\n';
  out << "plant_steps=" << plant_steps_ << '\n';
  out << "plant_step_us.mean="
      << (plant_steps_
              ? static_cast<double>(plant_step_ns_total_) * 1e-3 / static_cast<double>(plant_steps_)
              : 0.0)
      << '\n';
  out << "plant_step_us.max=" << static_cast<double>(plant_step_ns_max_) * 1e-3 << '\n';
  out << "dropped_total=" << impaired_.dropped_total() << '\n';
  out << "last_master_frame_s=" << static_cast<double>(last_master_frame_ns_ - start_ns_) * kNsToS
      << '\n';
  for (const auto& d : drives_) {
    const std::string p = "node." + std::to_string(d->node_id()) + '.';
    const auto& st = d->statistics();
    out << p << "state=" << static_cast<int>(d->state()) << '\n';
    out << p << "syncs=" << st.syncs << '\n';
    out << p << "rpdos=" << st.rpdos << '\n';
    out << p << "tpdos_sent=" << st.tpdos_sent << '\n';
    out << p << "tpdo1_dropped=" << impaired_.dropped(can_.tpdo1.cob_id(d->node_id())) << '\n';
    out << p << "tpdo2_dropped=" << impaired_.dropped(can_.tpdo2.cob_id(d->node_id())) << '\n';
    out << p << "emcys_sent=" << st.emcys_sent << '\n';
    out << p << "safety_stop=" << to_string(d->safety_stop()) << '\n';
    out << p << "safety_stop_s="
        << (d->safety_stop() == emulation::SafetyStop::kNone
                ? -1.0
                : static_cast<double>(d->safety_stop_time_ns() - start_ns_) * kNsToS)
        << '\n';
  }
  const State x = plant_->platform_state();
  out << "final_position=" << x[0] << ',' << x[1] << ',' << x[2] << '\n';
}

}  // namespace cablecue::sim
