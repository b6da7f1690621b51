#pragma once
/// @file
/// Reference samples for the datagram tests: n samples (f, ω) that differ from each other, so that
/// a sample moved or dropped by an encoder or parser shows.

#include <vector>

namespace cablecue::testing {

/// 6·n values, column-major: sample k = (0.01k, −0.02k, −9.81 + 0.001k, 0.001k, −0.002k, 0.003k).
inline std::vector<double> distinct_samples(int n) {
  std::vector<double> s;
  for (int k = 0; k < n; ++k)
    for (double v : {0.01 * k, -0.02 * k, -9.81 + 0.001 * k, 0.001 * k, -0.002 * k, 0.003 * k})
      s.push_back(v);
  return s;
}

}  // namespace cablecue::testing
