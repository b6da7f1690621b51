// Error-state EKF of the state estimator: eq. (2) driven by the measured cable forces.
#include <Eigen/Cholesky>
#include <cmath>
#include <stdexcept>

#include "cablecue/estimator/state_estimator.hpp"
#include "cablecue/model/quaternion.hpp"
#include "cablecue/model/rk4.hpp"

namespace cablecue::estimator {

namespace {

// Error-state and measurement offsets.
constexpr int kDr = 0;
constexpr int kDtheta = 3;
constexpr int kDv = 6;
constexpr int kDomega = 9;
constexpr int kDbias = 12;
constexpr int kZLength = 0;
constexpr int kZRate = 8;
constexpr int kZGyro = 16;
constexpr int kZAccel = 19;

using Matrix43 = Eigen::Matrix<double, 4, 3>;

/// Ξ(q) = ∂(q ⊗ exp(δθ/2))/∂δθ at δθ = 0 (½ q ⊗ (0, ·)); Ξᵀ Ξ = I/4 for unit q.
Matrix43 xi(const Vector4& q) {
  Matrix43 m;
  m << -q(1), -q(2), -q(3),  //
      q(0), -q(3), q(2),     //
      q(3), q(0), -q(1),     //
      -q(2), q(1), q(0);
  return 0.5 * m;
}

/// ∂x/∂δ (13 × 12) at x.
Eigen::Matrix<double, kNx, 12> state_from_error(const State& x) {
  Eigen::Matrix<double, kNx, 12> e = Eigen::Matrix<double, kNx, 12>::Zero();
  e.block<3, 3>(idx::kPosition, kDr).setIdentity();
  e.block<4, 3>(idx::kQuaternion, kDtheta) = xi(x.segment<4>(idx::kQuaternion));
  e.block<3, 3>(idx::kVelocity, kDv).setIdentity();
  e.block<3, 3>(idx::kAngularVelocity, kDomega).setIdentity();
  return e;
}

/// ∂δ/∂x (12 × 13) at a state whose quaternion p may be slightly off unit length (the map
/// includes the renormalisation: δθ = 4 Ξ(p̂)ᵀ dp / ‖p‖).
Eigen::Matrix<double, 12, kNx> error_from_state(const State& x) {
  const Vector4 p = x.segment<4>(idx::kQuaternion);
  const double norm = p.norm();
  Eigen::Matrix<double, 12, kNx> m = Eigen::Matrix<double, 12, kNx>::Zero();
  m.block<3, 3>(kDr, idx::kPosition).setIdentity();
  m.block<3, 4>(kDtheta, idx::kQuaternion) = (4.0 / norm) * xi(p / norm).transpose();
  m.block<3, 3>(kDv, idx::kVelocity).setIdentity();
  m.block<3, 3>(kDomega, idx::kAngularVelocity).setIdentity();
  return m;
}

bool in_mask(CableMask mask, int i) {
  return ((mask >> i) & 1u) != 0u;
}

}  // namespace

EstimatorEkf::EstimatorEkf(const RobotModel& model, const EstimatorSettings& settings)
    : model_(model), settings_(settings) {
  if (find_invalid_setting(settings) != nullptr)
    throw std::invalid_argument("EstimatorEkf: invalid settings");
  f_.setZero();
  z_.setZero();
  h_.setZero();
  s_.setZero();
  k_.setZero();
}

void EstimatorEkf::set_settings(const EstimatorSettings& settings) {
  settings_ = settings;
}

void EstimatorEkf::initialize(const State& x) noexcept {
  x_ = x;
  x_.segment<4>(idx::kQuaternion).normalize();
  bias_.setZero();
  Eigen::Matrix<double, kNe, 1> sigma;
  sigma.segment<3>(kDr).setConstant(1e-3);
  sigma.segment<3>(kDtheta).setConstant(1e-3);
  sigma.segment<3>(kDv).setConstant(0.05);
  sigma.segment<3>(kDomega).setConstant(0.02);
  sigma.segment<kCables>(kDbias).setConstant(settings_.force_bias_std);
  p_ = sigma.cwiseAbs2().asDiagonal();
  initialized_ = true;
}

void EstimatorEkf::transition(const RobotModel& model, const State& x, const Input& bias,
                              const Input& force, double h, State& x_next, ErrorTransition& f) {
  StateMatrix a;
  InputMatrix b;
  rk4_step(model, x, force - bias, h, x_next, a, b);
  const Eigen::Matrix<double, 12, kNx> to_error = error_from_state(x_next);
  f.setZero();
  f.topLeftCorner<12, 12>().noalias() = to_error * a * state_from_error(x);
  f.topRightCorner<12, kCables>().noalias() = -to_error * b;
  f.bottomRightCorner<kCables, kCables>().setIdentity();
  x_next.segment<4>(idx::kQuaternion).normalize();
}

void EstimatorEkf::predict(const Input& force_start, const Input& force_end,
                           const Input& force_variance, double h) noexcept {
  const Input force = 0.5 * (force_start + force_end);
  State x_next;
  transition(model_, x_, bias_, force, h, x_next, f_);
  Covariance p = f_ * p_ * f_.transpose();
  // Load-cell noise on the averaged forces.
  const Eigen::Matrix<double, 12, kCables> g = f_.topRightCorner<12, kCables>();
  p.topLeftCorner<12, 12>().noalias() += g * force_variance.asDiagonal() * g.transpose();
  // Unmodelled accelerations, piecewise constant over the step: [h²/2; h] σ² [h²/2, h].
  const double qa = settings_.acceleration_noise_std * settings_.acceleration_noise_std;
  const double qw =
      settings_.angular_acceleration_noise_std * settings_.angular_acceleration_noise_std;
  const double h2 = 0.5 * h * h;
  for (int i = 0; i < 3; ++i) {
    p(kDr + i, kDr + i) += qa * h2 * h2;
    p(kDr + i, kDv + i) += qa * h2 * h;
    p(kDv + i, kDr + i) += qa * h2 * h;
    p(kDv + i, kDv + i) += qa * h * h;
    p(kDtheta + i, kDtheta + i) += qw * h2 * h2;
    p(kDtheta + i, kDomega + i) += qw * h2 * h;
    p(kDomega + i, kDtheta + i) += qw * h2 * h;
    p(kDomega + i, kDomega + i) += qw * h * h;
  }
  const double walk = settings_.force_bias_random_walk;
  p.diagonal().tail<kCables>().array() += walk * walk * h;
  p_ = 0.5 * (p + p.transpose());
  x_ = x_next;
}

void EstimatorEkf::measurement(const RobotModel& model, const State& x, const Input& bias,
                               const Input& force, Measurement& z, MeasurementJacobian& jac) {
  const Vector4 q = x.segment<4>(idx::kQuaternion);
  const Matrix3 rot = rotation_matrix(q);
  const Vector3 r = x.segment<3>(idx::kPosition);
  const Vector3 v = x.segment<3>(idx::kVelocity);
  const Vector3 omega = x.segment<3>(idx::kAngularVelocity);
  jac.setZero();
  for (int i = 0; i < kCables; ++i) {
    const Vector3 b = model.anchors.col(i);
    const Vector3 l = model.outlets.col(i) - r - rot * b;
    const double length = l.norm();
    const Vector3 n = l / length;
    const Vector3 c = omega.cross(b);
    const Vector3 m = -v - rot * c;  // l̇
    const double rate = n.dot(m);
    const Vector3 pm = (m - n * rate) / length;  // (I − n nᵀ) m / L = ∂L̇/∂l
    const Matrix3 dl_dtheta = rot * skew(b);     // ∂l/∂δθ
    z(kZLength + i) = length;
    jac.block<1, 3>(kZLength + i, kDr) = -n.transpose();
    jac.block<1, 3>(kZLength + i, kDtheta) = n.transpose() * dl_dtheta;
    z(kZRate + i) = rate;
    jac.block<1, 3>(kZRate + i, kDr) = -pm.transpose();
    jac.block<1, 3>(kZRate + i, kDtheta) =
        pm.transpose() * dl_dtheta + n.transpose() * rot * skew(c);
    jac.block<1, 3>(kZRate + i, kDv) = -n.transpose();
    jac.block<1, 3>(kZRate + i, kDomega) = n.transpose() * dl_dtheta;
  }
  z.segment<3>(kZGyro) = omega;
  jac.block<3, 3>(kZGyro, kDomega).setIdentity();
  Output y;
  OutputStateMatrix dydx;
  OutputInputMatrix dydu;
  output_jacobian(model, x, force - bias, y, dydx, dydu);
  z.segment<3>(kZAccel) = y.head<3>();
  jac.block<3, 12>(kZAccel, 0).noalias() = dydx.topRows<3>() * state_from_error(x);
  jac.block<3, kCables>(kZAccel, kDbias) = -dydu.topRows<3>();
}

double EstimatorEkf::update(const Input& lengths, const Input& rates, CableMask mask, bool imu,
                            const Vector3& specific_force, const Vector3& angular_velocity,
                            const Input& force) noexcept {
  measurement(model_, x_, bias_, force, z_, h_);
  Measurement innovation = Measurement::Zero();
  Measurement noise = Measurement::Ones();  // variance of unused rows is irrelevant (H row 0)
  for (int i = 0; i < kCables; ++i) {
    if (in_mask(mask, i)) {
      innovation(kZLength + i) = lengths(i) - z_(kZLength + i);
      innovation(kZRate + i) = rates(i) - z_(kZRate + i);
      noise(kZLength + i) = settings_.length_noise_std * settings_.length_noise_std;
      noise(kZRate + i) = settings_.length_rate_noise_std * settings_.length_rate_noise_std;
    } else {
      h_.row(kZLength + i).setZero();
      h_.row(kZRate + i).setZero();
    }
  }
  if (imu) {
    innovation.segment<3>(kZGyro) = angular_velocity - z_.segment<3>(kZGyro);
    innovation.segment<3>(kZAccel) = specific_force - z_.segment<3>(kZAccel);
    noise.segment<3>(kZGyro).setConstant(settings_.gyro_noise_std * settings_.gyro_noise_std);
    noise.segment<3>(kZAccel).setConstant(settings_.accelerometer_noise_std *
                                          settings_.accelerometer_noise_std);
  } else {
    h_.middleRows<6>(kZGyro).setZero();
  }
  // S = H P Hᵀ + R;  Kᵀ = S⁻¹ H P.
  const Eigen::Matrix<double, kNz, kNe> hp = h_ * p_;
  s_.noalias() = hp * h_.transpose();
  s_.diagonal() += noise;
  const Eigen::LDLT<Eigen::Matrix<double, kNz, kNz>> ldlt(s_);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return -1.0;
  const Measurement weighted = ldlt.solve(innovation);
  const double nis = innovation.dot(weighted);
  if (!std::isfinite(nis) || nis < 0.0) return -1.0;
  if (nis > settings_.innovation_gate) return nis;  // not applied: the caller restarts
  k_ = ldlt.solve(hp).transpose();
  const Eigen::Matrix<double, kNe, 1> delta = k_ * innovation;
  // Joseph form: (I − K H) P (I − K H)ᵀ + K R Kᵀ.
  Covariance ikh = -k_ * h_;
  ikh.diagonal().array() += 1.0;
  Covariance p = ikh * p_ * ikh.transpose();
  p.noalias() += k_ * noise.asDiagonal() * k_.transpose();
  p_ = 0.5 * (p + p.transpose());
  x_ = retract(x_, delta.head<12>());
  bias_ += delta.tail<kCables>();
  return nis;
}

}  // namespace cablecue::estimator
