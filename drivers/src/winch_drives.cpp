#include "cablecue/drivers/winch_drives.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace cablecue::drivers {
namespace {

bool power_stage_off(cia402::State s) {
  using cia402::State;
  return s == State::kSwitchOnDisabled || s == State::kReadyToSwitchOn || s == State::kSwitchedOn ||
         s == State::kNotReadyToSwitchOn;
}

}  // namespace

const char* to_string(DrivesFaultCause cause) {
  switch (cause) {
    case DrivesFaultCause::kNone:
      return "none";
    case DrivesFaultCause::kBusOff:
      return "bus_off";
    case DrivesFaultCause::kBusDown:
      return "bus_down";
    case DrivesFaultCause::kHeartbeatLost:
      return "heartbeat_lost";
    case DrivesFaultCause::kEmergency:
      return "emergency";
    case DrivesFaultCause::kDriveFault:
      return "drive_fault";
    case DrivesFaultCause::kPdoMissing:
      return "pdo_missing";
    case DrivesFaultCause::kRebooted:
      return "rebooted";
    case DrivesFaultCause::kUnexpectedState:
      return "unexpected_state";
    case DrivesFaultCause::kSetpointInvalid:
      return "setpoint_invalid";
  }
  return "?";
}

CanSettings with_torque_limit(CanSettings can, const WinchParameters& winch) {
  can.torque_limit_permille = 1000.0 * winch.max_torque / winch.rated_torque;
  return can;
}

WinchDrives::WinchDrives(CanBus& bus, CanopenMaster& master, const WinchParameters& winch)
    : bus_(bus), master_(master), winch_(winch) {
  if (master.drives() != static_cast<std::size_t>(kCables)) {
    throw std::invalid_argument("the controller needs " + std::to_string(kCables) +
                                " drives, the CAN configuration has " +
                                std::to_string(master.drives()));
  }
  reading_.winches.fresh = 0;
  fill_health();
}

StartUpResult WinchDrives::start_up() {
  const StartUpResult result = master_.start_up();
  configured_ = result.status == StartUpStatus::kOk;
  return result;
}

double WinchDrives::rated_torque(int i) const {
  const std::uint32_t rated_mNm = master_.node(static_cast<std::size_t>(i)).rated_torque_mNm;
  return rated_mNm > 0 ? rated_mNm * 1e-3 : winch_.parameters().rated_torque;
}

const DrivesReading& WinchDrives::read(std::int64_t deadline_ns) noexcept {
  DrivesReading& r = reading_;
  WinchMeasurements& m = r.winches;
  m.fresh = 0;
  if (!configured_) {
    // No SYNC to drives not started up; an engineer's SDO transfer still needs its answers.
    if (master_.object_access_active()) master_.receive();
    r.complete = false;
    r.sync_ns = r.data_ready_ns = 0;
    r.imu.valid = false;
    fill_health();
    return r;
  }
  master_.begin_cycle();
  const CollectResult collected = master_.collect(deadline_ns);
  for (int i = 0; i < kCables; ++i) {
    const DriveFeedback& f = master_.feedback(static_cast<std::size_t>(i));
    // θ = counts / (cpr / 2π): the estimator's own conversion, so its lengths stay bit-exact.
    m.motor_angle(i) = winch_.angle_from_counts(f.position_counts);
    m.motor_velocity(i) = winch_.angle_from_counts(f.velocity_counts_s);
    m.motor_torque(i) = f.torque_actual_permille * rated_torque(i) * 1e-3;
    m.cable_force(i) = f.cable_force_N;
    if (f.tpdo1_fresh && f.tpdo2_fresh) m.fresh = static_cast<CableMask>(m.fresh | (1u << i));
  }
  m.time = collected.sync_time_ns > 0 ? static_cast<double>(collected.sync_time_ns) * 1e-9
                                      : std::nan("");
  const ImuFeedback& imu = master_.imu();
  r.imu.valid = imu.accel_fresh && imu.gyro_fresh && imu.in_range;
  for (int k = 0; k < 3; ++k) {
    r.imu.specific_force(k) = imu.specific_force[static_cast<std::size_t>(k)];
    r.imu.angular_velocity(k) = imu.angular_velocity[static_cast<std::size_t>(k)];
  }
  r.complete = collected.complete;
  r.sync_ns = collected.sync_time_ns;
  r.data_ready_ns =
      collected.last_tpdo_time_ns > 0 ? collected.last_tpdo_time_ns : collected.sync_time_ns;
  fill_health();
  return r;
}

void WinchDrives::fill_health() noexcept {
  DrivesHealth& h = reading_.health;
  h = DrivesHealth{};
  h.drives = kCables;
  h.bus = bus_.state();
  if (h.bus == BusState::kBusOff) {
    h.fault.cause = DrivesFaultCause::kBusOff;
  } else if (h.bus == BusState::kDown) {
    h.fault.cause = DrivesFaultCause::kBusDown;
  }
  std::uint32_t faulty = master_.fault_mask();
  if (invalid_setpoint_drive_ >= 0) faulty |= 1u << invalid_setpoint_drive_;
  // A reading is recent while its TPDOs have missed fewer windows in a row than the one before
  // pdo_missing (at least one).
  const std::uint32_t fault_count = master_.settings().missing_pdo_fault_count;
  const std::uint32_t stale_limit = fault_count > 1 ? fault_count - 1 : 1;
  for (int i = 0; i < kCables; ++i) {
    const auto j = static_cast<std::size_t>(i);
    const NodeStatus& n = master_.node(j);
    const cia402::State s = master_.feedback(j).state;
    if (s == cia402::State::kOperationEnabled) ++h.enabled;
    if (power_stage_off(s)) ++h.disabled;
    if (s == cia402::State::kOperationEnabled || s == cia402::State::kQuickStopActive ||
        s == cia402::State::kFaultReactionActive)
      ++h.powered;
    if (n.consecutive_missing_tpdo1 < stale_limit && n.consecutive_missing_tpdo2 < stale_limit)
      h.recent = static_cast<CableMask>(h.recent | (1u << i));
    if (n.pdo_timeout) {
      ++h.silent;
    } else if (s == cia402::State::kOperationEnabled) {
      ++h.answering;
    }
    if (h.fault.cause != DrivesFaultCause::kNone || ((faulty >> i) & 1u) == 0) continue;
    DrivesFault& f = h.fault;
    f.drive = i;
    f.node_id = n.node_id;
    if (n.rebooted) {
      f.cause = DrivesFaultCause::kRebooted;
    } else if (n.heartbeat_lost) {
      f.cause = DrivesFaultCause::kHeartbeatLost;
    } else if (n.emcy_active) {
      f.cause = DrivesFaultCause::kEmergency;
      f.emcy_code = n.last_emcy.error_code;
    } else if (s == cia402::State::kFault || s == cia402::State::kFaultReactionActive) {
      f.cause = DrivesFaultCause::kDriveFault;
    } else if (n.unexpected_state) {
      f.cause = DrivesFaultCause::kUnexpectedState;
    } else if (n.pdo_timeout) {
      f.cause = DrivesFaultCause::kPdoMissing;
    } else if (i == invalid_setpoint_drive_) {
      f.cause = DrivesFaultCause::kSetpointInvalid;
    } else {
      f.drive = -1;  // fault_mask() and the causes above disagree: not a drive fault
      f.node_id = 0;
    }
  }
}

void WinchDrives::write(const Input& torque_Nm, DriveCommand command) noexcept {
  if (command != command_) {
    command_ = command;
    invalid_setpoint_drive_ = -1;
    switch (command) {
      case DriveCommand::kEnable:
        master_.request_enable();
        break;
      case DriveCommand::kDisable:
        master_.request_disable();
        master_.flush_pending();
        break;
      case DriveCommand::kQuickStop:
        master_.request_quick_stop();
        master_.flush_pending();
        break;
    }
  }
  const double limit = winch_.parameters().max_torque;
  for (int i = 0; i < kCables; ++i) {
    const double t = torque_Nm(i);
    if (!std::isfinite(t) || std::abs(t) > limit) {
      if (invalid_setpoint_drive_ < 0) invalid_setpoint_drive_ = i;
      continue;  // the last torque sent to drive i is held
    }
    torque_permille_[static_cast<std::size_t>(i)] = t / rated_torque(i) * 1000.0;
  }
  master_.send_setpoints(std::span<const double>(torque_permille_.data(), torque_permille_.size()));
}

void WinchDrives::disable_now() noexcept {
  if (command_ == DriveCommand::kDisable) return;
  master_.request_disable();
  command_ = DriveCommand::kDisable;
}

DriveDiagnostics WinchDrives::diagnostics(int i) const {
  const auto j = static_cast<std::size_t>(i);
  const NodeStatus& n = master_.node(j);
  DriveDiagnostics d;
  d.node_id = n.node_id;
  d.nmt = static_cast<std::uint8_t>(n.nmt);
  d.power = static_cast<std::uint8_t>(master_.feedback(j).state);
  d.heartbeat_lost = n.heartbeat_lost;
  d.pdo_timeout = n.pdo_timeout;
  d.emcy_active = n.emcy_active;
  d.emcy_code = n.last_emcy.error_code;
  d.missing_tpdo1 = n.missing_tpdo1;
  return d;
}

}  // namespace cablecue::drivers
