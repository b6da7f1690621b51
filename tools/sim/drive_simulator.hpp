#pragma once
/// @file
/// Eight emulated CiA 402 winch drives with load cells around the high-fidelity CVODES plant,
/// in real time on a CAN bus (`cablecue-sim`). Drives hold their winch with a brake whenever they
/// are not in operation enabled (after quick stop too); the brake opens `brake_release_s` after
/// operation enabled (as real drives delay it). The brakes are part of the plant's model
/// (DrivesPlant::engage_brake); the plant gets each drive's torque (zero unless operation enabled).
/// TPDOs answer a SYNC at once with the measurements of the latest plant step (at most `step_s`
/// old), so the answer time does not include a plant step. Fault injection by text commands (see
/// `command`).

#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "cablecue/drivers/can_settings.hpp"
#include "cablecue/emulation/drive_emulator.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/model/winch_measurements.hpp"
#include "cablecue/plant/drives_plant.hpp"
#include "cablecue/plant/plant_settings.hpp"
#include "impaired_bus.hpp"

namespace cablecue::sim {

struct SimulatorOptions {
  double step_s = 0.002;                   ///< plant step between events, s
  double record_period_s = 0.01;           ///< CSV row period, s
  double brake_release_s = 0.12;           ///< the brake opens this long after operation enabled
  std::uint64_t seed = 1;                  ///< loss generator
  plant::DrivesPlantOptions drives_plant;  ///< model details, the brakes' among them
};

class DriveSimulator {
 public:
  DriveSimulator(drivers::CanBus& bus, const drivers::CanSettings& can,
                 const MachineParameters& machine, const plant::PlantSettings& plant,
                 const SimulatorOptions& options);

  /// Powers the drives on (boot-up) at `now_ns`, the platform resting at the neutral pose on the
  /// brakes, which carry the cables' torques from the start (a static equilibrium).
  void start(std::int64_t now_ns);
  /// The same with the platform at x0 (moving or not) carrying `tensions` (N, > 0) on its cables
  /// (DrivesPlant::reset); the brakes hold the drums with the torques of those tensions.
  /// kInvalidArgument (nothing started) when the plant rejects the start.
  plant::PlantStatus start(std::int64_t now_ns, const State& x0, const Input& tensions);
  /// Handles a frame received from the bus.
  void handle(const drivers::CanFrame& frame, std::int64_t now_ns);
  /// Advances the plant when a step is due, runs the drives' timers, records, releases delayed
  /// frames.
  void tick(std::int64_t now_ns);
  /// When `tick` next has something to do.
  std::int64_t next_wakeup() const;

  /// Executes one control command; returns the reply ("ok …" or "error …"). Commands:
  /// `loss P [max-run N]`, `delay MS`, `silent NODE [on|off]`, `mute-pdos NODE [on|off]`,
  /// `mute-heartbeat NODE [on|off]`, `mute-tpdo2 NODE [on|off]`, `ignore-rpdos NODE [on|off]`,
  /// `local-stop NODE` (power off without EMCY), `reboot NODE`, `fault NODE CODE`, `force-stuck NODE N`,
  /// `force-bias NODE N`, `encoder-jump NODE COUNTS`, `clear`, `status`; for commissioning,
  /// `identity NODE VENDOR PRODUCT REVISION` (0x1018:1 … 3 of another product) and
  /// `not-mappable NODE INDEX SUB` (the object cannot be mapped into a PDO; INDEX 0: every
  /// object can again). Both last until changed: over NMT resets and reboots, like hardware.
  /// `od NODE INDEX SUB` reads an object as an SDO upload would ("ok 0x…" or "error abort 0x…").
  std::string command(const std::string& line, std::int64_t now_ns);

  /// Opens the CSV of the plant's true state (t, r, q, v, ω, tensions, torques, drive states).
  bool open_record(const std::string& path);
  /// key=value statistics (loss per COB-ID, safety stops, …).
  void write_statistics(std::ostream& out) const;

  ImpairedBus& impaired() { return impaired_; }
  const plant::DrivesPlant& plant() const { return *plant_; }
  plant::PlantStatus last_plant_status() const { return plant_status_; }

 private:
  void advance_plant(std::int64_t now_ns);  ///< one plant step from plant_ns_ to now_ns
  void record_row();
  int cable_of_node(int node) const;

  drivers::CanBus& bus_;
  ImpairedBus impaired_;
  drivers::CanSettings can_;
  SimulatorOptions options_;
  std::unique_ptr<plant::DrivesPlant> plant_;
  std::vector<std::unique_ptr<emulation::EmulatedDrive>> drives_;
  std::vector<std::int64_t> brake_opens_ns_;  ///< when an enabled drive's brake opens
  std::int64_t start_ns_ = 0;
  std::int64_t plant_ns_ = 0;
  std::int64_t next_step_ns_ = 0;
  std::int64_t next_record_ns_ = 0;
  std::int64_t last_master_frame_ns_ = 0;
  std::int64_t next_release_ns_ = 0;
  plant::PlantStatus plant_status_ = plant::PlantStatus::kOk;
  std::uint64_t plant_failures_ = 0;
  std::uint64_t plant_steps_ = 0;
  std::int64_t plant_step_ns_total_ = 0;
  std::int64_t plant_step_ns_max_ = 0;
  std::ofstream record_;
  WinchMeasurements at_sync_;  ///< the plant's measurements carried forward to a SYNC
};

}  // namespace cablecue::sim
