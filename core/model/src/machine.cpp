#include "cablecue/model/machine.hpp"

namespace cablecue {

MachineParameters::MachineParameters() {
  // Geometry of the MPI robot (docs/machine.md, tmpc commit 8c052b2).
  outlets << -5.247, -5.246, 5.263, 5.267, 5.140, 5.148, -5.638, -5.636,  //
      7.865, 7.853, 7.581, 7.568, -6.415, -6.430, -6.503, -6.517,         //
      6.262, -1.035, 6.309, -0.486, 6.338, -0.458, 6.326, -0.969;
  anchors << -1.383, -0.799, 1.4535, 0.9539, 0.8187, 1.4027, -0.9346, -1.4342,  //
      0.528, 1.2448, 0.3697, 1.1471, -1.2676, -0.5507, -1.1698, -0.3925,        //
      -0.747, 0.7457, -0.7482, 0.745, -0.7465, 0.7464, -0.7458, 0.7475;
}

MachineParameters default_machine() {
  return MachineParameters{};
}

}  // namespace cablecue
