#pragma once
/// @file
/// Section `machine` → MachineParameters (core/machine.hpp). Every key is required: the section
/// describes one particular machine, and a forgotten key must not silently become the MPI
/// simulator's value. Keys are the struct's field names; `cables` is a list of 8 maps
/// {outlet: [x, y, z], anchor: [x, y, z]} (a_i in the world frame, b_i in the platform frame, m).

#include "cablecue/config/validation.hpp"
#include "cablecue/config/yaml_reader.hpp"
#include "cablecue/model/machine.hpp"

namespace cablecue::config {

/// Reads the `machine` map into `machine` (errors into the reader's context).
void read_machine_section(MapReader& reader, MachineParameters& machine);

/// Checks of the machine on its own: mass, symmetric positive-definite inertia obeying the
/// triangle inequality of principal moments, min < max pairs, a winch that can hold the maximum
/// cable force, torques representable in ‰ of rated torque (CiA 402, i16).
void validate_machine(const MachineParameters& machine, Validator& validator);

}  // namespace cablecue::config
