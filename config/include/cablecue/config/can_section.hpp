#pragma once
/// @file
/// Section `can` → drivers::CanSettings (drivers/can_settings.hpp): the CAN link and the CANopen
/// network, docs/can-protocol.md. Every key is optional and defaults to the struct's value. Keys
/// are the field names; a PDO is a map {cob_id_base, per_node, fields: [...]} and each mapped
/// object a map {signal, index, subindex, type, scale} whose `type` (u8, i8, u16, i16, u32, i32)
/// stands for the field's size_bytes and is_signed.
///
/// Checked at load: value ranges, every PDO payload fits one classical CAN frame (8 bytes, the
/// error names the PDO and its byte count), then drivers::validate() (ids unique, COB-IDs within
/// 11 bits and distinct, required signals mapped, timing) with each of its findings located at
/// the key it names, and the settings against the machine and the controller. With
/// `eds_file`, every object the section maps or writes is checked against the drives' EDS/DCF,
/// each finding reported at that key.

#include <array>
#include <string_view>

#include "cablecue/config/validation.hpp"
#include "cablecue/config/yaml_reader.hpp"
#include "cablecue/control/controller_settings.hpp"
#include "cablecue/drivers/can_settings.hpp"
#include "cablecue/model/machine.hpp"

namespace cablecue::config {

/// Names of `can.backend`.
inline constexpr std::array<EnumName<drivers::CanBackend>, 2> kCanBackendNames{{
    {drivers::CanBackend::kSocketCan, "socketcan"},
    {drivers::CanBackend::kUnixLink, "unix_link"},
}};

/// Names of a mapped object's `signal`.
inline constexpr std::array<EnumName<drivers::PdoSignal>, drivers::kPdoSignalCount> kPdoSignalNames{
    {
        {drivers::PdoSignal::kPadding, "padding"},
        {drivers::PdoSignal::kStatusword, "statusword"},
        {drivers::PdoSignal::kPositionActual, "position_actual"},
        {drivers::PdoSignal::kTorqueActual, "torque_actual"},
        {drivers::PdoSignal::kVelocityActual, "velocity_actual"},
        {drivers::PdoSignal::kCableForce, "cable_force"},
        {drivers::PdoSignal::kControlword, "controlword"},
        {drivers::PdoSignal::kTargetTorque, "target_torque"},
        {drivers::PdoSignal::kImuAccelX, "imu_accel_x"},
        {drivers::PdoSignal::kImuAccelY, "imu_accel_y"},
        {drivers::PdoSignal::kImuAccelZ, "imu_accel_z"},
        {drivers::PdoSignal::kImuGyroX, "imu_gyro_x"},
        {drivers::PdoSignal::kImuGyroY, "imu_gyro_y"},
        {drivers::PdoSignal::kImuGyroZ, "imu_gyro_z"},
    }};

/// Largest payload of a classical CAN frame, bytes.
inline constexpr std::size_t kCanFramePayloadMax = 8;

/// Reads the `can` map into `settings`.
void read_can_section(MapReader& reader, drivers::CanSettings& settings);

/// Checks of the CAN settings on their own (drivers::validate()) and, when given (sections that
/// read cleanly), against the controller (TPDO window within a cycle). The torque limit and the
/// load-cell range are not CAN settings (machine.winch.max_torque, estimator.force_min/max); the
/// machine is accepted for the callers' uniformity.
void validate_can(const drivers::CanSettings& settings, const MachineParameters* machine,
                  const control::ControllerSettings* controller, Validator& validator);

}  // namespace cablecue::config
