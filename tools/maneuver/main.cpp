// cablecue-maneuver: writes typical car and helicopter maneuvers as reference CSV
// (docs/interfaces.md).
#include <iostream>

#include "maneuver/maneuver_cli.hpp"

int main(int argc, char** argv) {
  return cablecue::maneuver::run_maneuver_cli(argc, argv, std::cout, std::cerr);
}
