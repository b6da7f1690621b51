#pragma once
/// @file
/// The cost weights of the OCP (paper eq. 8–9): the diagonals of W_y, W_x, W_xN and W_u, one
/// type for the controller's settings, a live reload, a set-weights command and the control
/// cycle; and a partial update that replaces only the diagonals it was given. Both are fixed
/// size (a request carrying them crosses a lock-free queue by value) and allocation-free.

#include <cstdint>

#include "cablecue/model/types.hpp"

namespace cablecue::control {

/// Diagonal cost weights; the defaults are the paper's Table 2. Forces are in kN in the OCP, so
/// W_u weighs kN².
struct CostWeights {
  Vector6 output = (Vector6() << 1, 1, 1, 100, 100, 100).finished();  ///< W_y
  State state = State::Constant(0.001);                               ///< W_x
  State terminal_state = State::Constant(0.001);                      ///< W_xN
  Input input = Input::Constant(0.01);                                ///< W_u

  /// True when every weight is finite and non-negative and W_u is positive (which keeps the
  /// overactuated problem locally convex, paper §3.2).
  bool is_valid() const {
    auto ok = [](const auto& v) { return v.allFinite() && (v.array() >= 0.0).all(); };
    return ok(output) && ok(state) && ok(terminal_state) && ok(input) &&
           (input.array() > 0.0).all();
  }

  bool operator==(const CostWeights& o) const {
    return output == o.output && state == o.state && terminal_state == o.terminal_state &&
           input == o.input;
  }
};

/// Some of the four diagonals: `apply_to` replaces those given and keeps the others.
struct CostWeightsUpdate {
  /// Bits of `given`, one per diagonal.
  enum Part : std::uint8_t {
    kOutput = 1u << 0,
    kState = 1u << 1,
    kTerminalState = 1u << 2,
    kInput = 1u << 3,
    kAll = kOutput | kState | kTerminalState | kInput,
  };

  CostWeights values;      ///< the given diagonals (the others are not read)
  std::uint8_t given = 0;  ///< which diagonals `values` carries (Part bits)

  /// Every diagonal of `weights`.
  static CostWeightsUpdate all(const CostWeights& weights) { return {weights, kAll}; }

  bool has(Part part) const { return (given & part) != 0; }
  bool empty() const { return given == 0; }

  void set_output(const Vector6& w) {
    values.output = w;
    given |= kOutput;
  }
  void set_state(const State& w) {
    values.state = w;
    given |= kState;
  }
  void set_terminal_state(const State& w) {
    values.terminal_state = w;
    given |= kTerminalState;
  }
  void set_input(const Input& w) {
    values.input = w;
    given |= kInput;
  }

  void apply_to(CostWeights& weights) const {
    if (has(kOutput)) weights.output = values.output;
    if (has(kState)) weights.state = values.state;
    if (has(kTerminalState)) weights.terminal_state = values.terminal_state;
    if (has(kInput)) weights.input = values.input;
  }
};

}  // namespace cablecue::control
