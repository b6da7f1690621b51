#include "maneuver/vehicle_motion.hpp"

#include <cmath>

#include "maneuver/signal_tools.hpp"

namespace cablecue::maneuver {

void VehicleMotion::resize(std::size_t n) {
  for (auto* v :
       {&accel_x, &accel_y, &accel_z, &roll, &pitch, &roll_rate, &pitch_rate, &yaw_rate}) {
    v->assign(n, 0.0);
  }
  body_vibration.resize(0, 6);
}

Vector6 inertial_sample(const Eigen::Vector3d& accel_heading, double roll, double pitch,
                        double roll_rate, double pitch_rate, double yaw_rate) {
  const double sr = std::sin(roll), cr = std::cos(roll);
  const double sp = std::sin(pitch), cp = std::cos(pitch);
  const Eigen::Vector3d d =
      Eigen::Vector3d(0.0, 0.0, -kStandardGravity) - accel_heading;  // g − a in H
  // R_yᵀ then R_xᵀ.
  const double dx = cp * d.x() - sp * d.z();
  const double dz = sp * d.x() + cp * d.z();
  Vector6 y;
  y(0) = dx;
  y(1) = cr * d.y() + sr * dz;
  y(2) = -sr * d.y() + cr * dz;
  y(3) = roll_rate - yaw_rate * sp;
  y(4) = pitch_rate * cr + yaw_rate * cp * sr;
  y(5) = -pitch_rate * sr + yaw_rate * cp * cr;
  return y;
}

formats::ReferenceSignal inertial_signal(const VehicleMotion& m) {
  const auto n = static_cast<Eigen::Index>(m.size());
  formats::ReferenceSignal s;
  s.t.reserve(static_cast<std::size_t>(n));
  s.y.resize(6, n);
  const bool vibration = m.body_vibration.rows() == n;
  for (Eigen::Index k = 0; k < n; ++k) {
    const auto i = static_cast<std::size_t>(k);
    s.t.push_back(static_cast<double>(k) / m.rate_hz);
    Vector6 y =
        inertial_sample(Eigen::Vector3d(m.accel_x[i], m.accel_y[i], m.accel_z[i]), m.roll[i],
                        m.pitch[i], m.roll_rate[i], m.pitch_rate[i], m.yaw_rate[i]);
    if (vibration) y += m.body_vibration.row(k).transpose();
    s.y.col(k) = y;
  }
  return s;
}

formats::ReferenceSignal band_limit(const formats::ReferenceSignal& signal, double rate_hz,
                                    int decimation) {
  const LowPassFilter filter(rate_hz);
  const auto n = static_cast<Eigen::Index>(signal.t.size());
  const Eigen::Index n_out = n == 0 ? 0 : (n - 1) / decimation + 1;
  formats::ReferenceSignal out;
  out.t.reserve(static_cast<std::size_t>(n_out));
  out.y.resize(6, n_out);
  const double out_rate = rate_hz / decimation;
  for (Eigen::Index k = 0; k < n_out; ++k) out.t.push_back(static_cast<double>(k) / out_rate);
  std::vector<double> channel(static_cast<std::size_t>(n));
  for (int j = 0; j < 6; ++j) {
    for (Eigen::Index k = 0; k < n; ++k) channel[static_cast<std::size_t>(k)] = signal.y(j, k);
    const std::vector<double> filtered = filter.apply(channel);
    for (Eigen::Index k = 0; k < n_out; ++k) {
      out.y(j, k) = filtered[static_cast<std::size_t>(k * decimation)];
    }
  }
  return out;
}

}  // namespace cablecue::maneuver
