#pragma once
/// @file
/// RMS tracking errors of the paper's eq. (10): e_f over the specific force, e_ω over the angular
/// velocity, and e_y over the output weighted with W_y, each sqrt(Σ ‖e_k‖² / K) over K samples of
/// e_k = y_k − ŷ_k. One accumulator for every place that reports them (the daemon's tracking
/// figure, the replay's summary and its still-platform baseline), so that they agree by
/// construction. Fixed size, allocation-free and noexcept: the control cycle calls add().

#include <cmath>
#include <cstdint>

#include "cablecue/model/types.hpp"

namespace cablecue::control {

/// eq. (10) over `samples` samples (all zero when there were none).
struct TrackingErrors {
  std::uint64_t samples = 0;
  double e_f = 0.0;      ///< m/s²
  double e_omega = 0.0;  ///< rad/s
  double e_y = 0.0;      ///< W_y-weighted
};

class TrackingErrorAccumulator {
 public:
  /// Adds the sample e = y − y_ref, weighted with the diagonal `output_weight` (W_y) for e_y.
  /// A non-finite e is not counted (returns false), so one bad sample cannot poison the figure.
  bool add(const Output& y, const Output& y_ref, const Vector6& output_weight) noexcept {
    const Output e = y - y_ref;
    if (!e.allFinite()) return false;
    sum_f_ += e.head<3>().squaredNorm();
    sum_omega_ += e.tail<3>().squaredNorm();
    sum_y_ += e.cwiseAbs2().dot(output_weight);
    ++samples_;
    return true;
  }

  TrackingErrors result() const noexcept {
    TrackingErrors t;
    t.samples = samples_;
    if (samples_ > 0) {
      const double n = static_cast<double>(samples_);
      t.e_f = std::sqrt(sum_f_ / n);
      t.e_omega = std::sqrt(sum_omega_ / n);
      t.e_y = std::sqrt(sum_y_ / n);
    }
    return t;
  }

 private:
  double sum_f_ = 0.0, sum_omega_ = 0.0, sum_y_ = 0.0;
  std::uint64_t samples_ = 0;
};

}  // namespace cablecue::control
