// Emulated drive at its wire: the drives plant's SI readings (whole counts, whole ‰) become the
// PDO integers a drive reports for that physical state: counts = round(θ · cpr / 2π), the same
// for counts/s, ‰ = round(τ · 1000 / τ_rated), force in 0.1 N.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

#include "cablecue/drivers/canopen.hpp"
#include "cablecue/emulation/drive_emulator.hpp"
#include "cablecue/emulation/fake_can_bus.hpp"
#include "cablecue/model/winch.hpp"
#include "cablecue/plant/drives_plant.hpp"

namespace cablecue::drivers {
namespace {

using emulation::EmulatedDrive;
using emulation::FakeCanBus;
using emulation::FakeCanNetwork;

/// What each drive put on the wire for `m`: the decoded TPDO1 and TPDO2 per cable.
std::vector<canopen::PdoValues> wire_values(const WinchMeasurements& m,
                                            const WinchParameters& winch) {
  const CanSettings settings;
  FakeCanNetwork net{64};
  FakeCanBus& listener = net.add_endpoint();
  std::vector<CanFrame> frames;
  listener.set_handler([&](const CanFrame& f) { frames.push_back(f); });
  std::vector<std::unique_ptr<EmulatedDrive>> drives;
  for (std::uint8_t id : settings.node_ids) {
    drives.push_back(std::make_unique<EmulatedDrive>(net.add_endpoint(), settings, id, winch));
    drives.back()->power_on(0);
    drives.back()->handle(canopen::make_nmt(settings.nmt_cob_id, canopen::NmtCommand::kStart, 0),
                          0);
  }
  for (std::size_t i = 0; i < drives.size(); ++i) drives[i]->send_tpdos(m, static_cast<int>(i));
  net.advance_to(1'000'000);
  std::vector<canopen::PdoValues> values(drives.size(), canopen::PdoValues{});
  for (const CanFrame& f : frames) {
    for (std::size_t i = 0; i < drives.size(); ++i) {
      const std::uint8_t id = settings.node_ids[i];
      canopen::PdoValues v = values[i];
      if (f.id == settings.tpdo1.cob_id(id) && canopen::decode_pdo(settings.tpdo1, f, v))
        values[i] = v;
      if (f.id == settings.tpdo2.cob_id(id) && canopen::decode_pdo(settings.tpdo2, f, v))
        values[i] = v;
    }
  }
  return values;
}

TEST(EmulatedDrive, PutsTheCountsAndPermilleOfThePhysicalStateOnTheWire) {
  const MachineParameters machine = default_machine();
  const RobotModel model{machine};
  plant::DrivesPlant plant{
      machine, plant::PlantSettings{},
      calibration_at_pose(model, neutral_state(), Input::LinSpaced(-40.0, 60.0))};
  // Off the start: non-trivial angles, rates and torques.
  const Input torques = plant.winch().torque_setpoints(plant.cable_tensions());
  ASSERT_EQ(plant.step(torques + Input::LinSpaced(-7.3, 9.1), 0.05), plant::PlantStatus::kOk);
  const WinchMeasurements& m = plant.measurements();
  const std::vector<canopen::PdoValues> wire = wire_values(m, machine.winch);
  const double counts_per_rad = machine.winch.encoder_counts_per_rev / (2.0 * std::numbers::pi);
  for (int i = 0; i < kCables; ++i) {
    const canopen::PdoValues& v = wire[static_cast<std::size_t>(i)];
    EXPECT_EQ(canopen::value(v, PdoSignal::kPositionActual),
              std::round(plant.motor_angles()(i) * counts_per_rad))
        << "cable " << i;
    EXPECT_EQ(canopen::value(v, PdoSignal::kVelocityActual),
              std::round(plant.motor_rates()(i) * counts_per_rad))
        << "cable " << i;
    EXPECT_EQ(canopen::value(v, PdoSignal::kTorqueActual),
              std::round(plant.applied_torques()(i) * (1e3 / machine.winch.rated_torque)))
        << "cable " << i;
    EXPECT_NEAR(canopen::value(v, PdoSignal::kCableForce), m.cable_force(i), 0.05 + 1e-9);
  }
}

}  // namespace
}  // namespace cablecue::drivers
