// The state estimator: measurement conditioning, health checks and the per-cycle sequence.
#include "cablecue/estimator/state_estimator.hpp"

#include <bit>
#include <cmath>
#include <stdexcept>
#include <string>

namespace cablecue::estimator {

namespace {

/// After this many rejected cycles in a row the next update cold-starts (1 s at 50 ms).
constexpr int kMaxMissedCycles = 20;

bool in_mask(CableMask mask, int i) {
  return ((mask >> i) & 1u) != 0u;
}

CableMask bit(int i) {
  return static_cast<CableMask>(1u << i);
}

int count(CableMask mask) {
  return std::popcount(static_cast<unsigned>(mask));
}

constexpr EstimatorFaults bits(EstimatorFault fault) {
  return static_cast<EstimatorFaults>(fault);
}

const EstimatorSettings& checked(const EstimatorSettings& settings) {
  if (const char* key = find_invalid_setting(settings))
    throw std::invalid_argument(std::string("StateEstimator: invalid setting ") + key);
  return settings;
}

}  // namespace

const char* find_invalid_setting(const EstimatorSettings& s) {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  const auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!positive(s.sample_time)) return "sample_time";
  if (s.max_iterations < 1 || s.max_iterations > 100) return "max_iterations";
  if (s.cold_start_iterations < 1 || s.cold_start_iterations > 1000) return "cold_start_iterations";
  if (!positive(s.step_tolerance)) return "step_tolerance";
  if (!non_negative(s.initial_damping)) return "initial_damping";
  if (!non_negative(s.force_min)) return "force_min";
  if (!positive(s.force_max) || !(s.force_max > s.force_min)) return "force_max";
  if (!positive(s.residual_rms_max)) return "residual_rms_max";
  if (!positive(s.normalized_residual_max)) return "normalized_residual_max";
  if (!positive(s.position_rate_mismatch_max)) return "position_rate_mismatch_max";
  if (!positive(s.position_rate_mismatch_std)) return "position_rate_mismatch_std";
  if (!positive(s.rate_residual_rms_max)) return "rate_residual_rms_max";
  if (s.filter != EstimatorFilter::kKinematic && s.filter != EstimatorFilter::kEkf) return "filter";
  if (!positive(s.length_noise_std)) return "length_noise_std";
  if (!positive(s.length_rate_noise_std)) return "length_rate_noise_std";
  if (!non_negative(s.force_noise_std)) return "force_noise_std";
  if (!positive(s.force_bias_std)) return "force_bias_std";
  if (!non_negative(s.force_bias_random_walk)) return "force_bias_random_walk";
  if (!non_negative(s.missing_force_std)) return "missing_force_std";
  if (!non_negative(s.acceleration_noise_std)) return "acceleration_noise_std";
  if (!non_negative(s.angular_acceleration_noise_std)) return "angular_acceleration_noise_std";
  if (!positive(s.gyro_noise_std)) return "gyro_noise_std";
  if (!positive(s.accelerometer_noise_std)) return "accelerometer_noise_std";
  if (!positive(s.innovation_gate)) return "innovation_gate";
  return nullptr;
}

const char* to_string(EstimatorStatus status) {
  switch (status) {
    case EstimatorStatus::kOk:
      return "ok";
    case EstimatorStatus::kFault:
      return "fault";
    case EstimatorStatus::kInputRejected:
      return "input rejected";
    case EstimatorStatus::kNotCalibrated:
      return "not calibrated";
  }
  return "unknown";
}

const char* to_string(EstimatorFault fault) {
  switch (fault) {
    case EstimatorFault::kNonFiniteInput:
      return "non-finite sensor reading";
    case EstimatorFault::kTooFewCables:
      return "too few cables for a redundant estimate";
    case EstimatorFault::kForceOutOfRange:
      return "cable force reading out of range";
    case EstimatorFault::kLengthResidual:
      return "cable length residual above threshold";
    case EstimatorFault::kPositionRateMismatch:
      return "encoder position and velocity disagree";
    case EstimatorFault::kRateResidual:
      return "cable length rates inconsistent";
    case EstimatorFault::kNotConverged:
      return "forward kinematics did not converge";
  }
  return "unknown";
}

StateEstimator::StateEstimator(const MachineParameters& machine, const EstimatorSettings& settings)
    : model_(machine),
      winch_(machine.winch),
      settings_(checked(settings)),
      axial_stiffness_(machine.cable.axial_stiffness),
      ekf_(model_, settings) {
  if (!(std::isfinite(axial_stiffness_) && axial_stiffness_ > 0.0))
    throw std::invalid_argument("StateEstimator: cable axial stiffness must be positive");
}

bool StateEstimator::set_settings(const EstimatorSettings& settings) {
  if (find_invalid_setting(settings) != nullptr || settings.filter != settings_.filter)
    return false;
  settings_ = settings;
  ekf_.set_settings(settings);
  return true;
}

EstimatorStatus StateEstimator::calibrate(const State& pose, const WinchMeasurements& m,
                                          const Input& winding_signs) {
  if (!pose.allFinite() || std::abs(pose.segment<4>(idx::kQuaternion).norm() - 1.0) > 1e-6)
    return EstimatorStatus::kInputRejected;
  if (m.fresh != kAllCables || !m.motor_angle.allFinite() || !m.cable_force.allFinite())
    return EstimatorStatus::kInputRejected;
  for (int i = 0; i < kCables; ++i) {
    const double f = m.cable_force(i);
    if (f < settings_.force_min || f > settings_.force_max) return EstimatorStatus::kInputRejected;
  }
  if (!set_calibration(calibration_at_pose(model_, pose, m.motor_angle, winding_signs),
                       m.cable_force))
    return EstimatorStatus::kInputRejected;
  reset(pose);
  return EstimatorStatus::kOk;
}

bool StateEstimator::set_calibration(const WinchCalibration& calibration, const Input& tensions) {
  if (!is_valid(calibration) || !tensions.allFinite() || !(tensions.minCoeff() > 0.0)) return false;
  calibration_ = calibration;
  calibration_tension_ = tensions;
  // λ = L / (1 + T / EA) at the calibration pose.
  calibration_unstretched_ =
      calibration.length_offset.cwiseQuotient(Input::Ones() + tensions / axial_stiffness_);
  previous_force_ = tensions;
  previous_force_age_.setZero();
  calibrated_ = true;
  estimate_ = StateEstimate{};
  reset(guess_);
  return true;
}

void StateEstimator::reset(const State& guess) {
  if (guess.allFinite() && guess.segment<4>(idx::kQuaternion).norm() > 0.5) {
    guess_ = guess;
    guess_.segment<4>(idx::kQuaternion).normalize();
  }
  cold_start_ = true;
  have_previous_ = false;
  cycles_since_previous_ = 1;
  isolated_cable_ = -1;
}

void StateEstimator::drum_lengths_and_rates(const WinchMeasurements& m, Input& lengths,
                                            Input& rates) const {
  for (int i = 0; i < kCables; ++i) {
    lengths(i) = winch_.cable_length(m.motor_angle(i), i, calibration_);
    rates(i) = winch_.cable_speed(m.motor_velocity(i), i, calibration_);
  }
}

void StateEstimator::geometric_lengths_and_rates(const Input& drum_lengths, const Input& drum_rates,
                                                 const Input& force, const Input& previous_force,
                                                 double dt, Input& lengths, Input& rates) const {
  if (!settings_.compensate_cable_stretch) {
    lengths = drum_lengths;
    rates = drum_rates;
    return;
  }
  for (int i = 0; i < kCables; ++i) {
    // Unstretched length λ from the drum, then L = λ (1 + T / EA), L̇ = λ̇ (1 + T/EA) + λ Ṫ/EA.
    const double unstretched =
        drum_lengths(i) - calibration_.length_offset(i) + calibration_unstretched_(i);
    const double factor = 1.0 + force(i) / axial_stiffness_;
    lengths(i) = unstretched * factor;
    rates(i) = drum_rates(i) * factor;
    if (settings_.compensate_stretch_rate && dt > 0.0)
      rates(i) += unstretched * (force(i) - previous_force(i)) / (axial_stiffness_ * dt);
  }
}

void StateEstimator::cable_lengths_and_rates(const WinchMeasurements& m,
                                             const Input& previous_force, double dt, Input& lengths,
                                             Input& rates) const {
  Input drum_lengths;
  Input drum_rates;
  drum_lengths_and_rates(m, drum_lengths, drum_rates);
  geometric_lengths_and_rates(drum_lengths, drum_rates, m.cable_force, previous_force, dt, lengths,
                              rates);
}

void StateEstimator::reject(EstimatorFault fault, CableMask cables) {
  estimate_.status = EstimatorStatus::kInputRejected;
  estimate_.faults |= bits(fault);
  estimate_.suspect_cables |= cables;
  ++estimate_.rejected_inputs;
  if (++cycles_since_previous_ > kMaxMissedCycles) {
    guess_ = estimate_.x;
    cold_start_ = true;
    have_previous_ = false;
    cycles_since_previous_ = 1;
  }
}

void StateEstimator::check_forces(const WinchMeasurements& m, double cycles, Input& force) {
  force = previous_force_;  // last plausible reading for cables without a good one
  force_age_ = previous_force_age_.array() + cycles;
  CableMask out = 0;
  for (int i = 0; i < kCables; ++i) {
    if (!in_mask(m.fresh, i)) continue;
    const double f = m.cable_force(i);
    if (f >= settings_.force_min && f <= settings_.force_max) {
      force(i) = f;
      force_age_(i) = 0.0;
    } else {
      out |= bit(i);
    }
  }
  estimate_.out_of_range_forces = out;
  if (out != 0) {
    estimate_.faults |= bits(EstimatorFault::kForceOutOfRange);
    estimate_.suspect_cables |= out;
  }
}

CableMask StateEstimator::check_position_rates(const Input& drum_lengths, const Input& drum_rates,
                                               CableMask valid, double dt) {
  estimate_.position_rate_mismatch.setZero();
  if (!have_previous_) return 0;
  CableMask flagged = 0;
  for (int i = 0; i < kCables; ++i) {
    if (!in_mask(valid & previous_valid_, i)) continue;
    // Trapezoidal rule: Δl ≈ T (l̇_k + l̇_{k−1}) / 2 for a smooth motion.
    const double mismatch = (drum_lengths(i) - previous_drum_length_(i)) -
                            0.5 * dt * (drum_rates(i) + previous_drum_rate_(i));
    estimate_.position_rate_mismatch(i) = mismatch;
    if (std::abs(mismatch) > settings_.position_rate_mismatch_max) flagged |= bit(i);
  }
  if (flagged != 0) {
    estimate_.faults |= bits(EstimatorFault::kPositionRateMismatch);
    estimate_.suspect_cables |= flagged;
  }
  return flagged;
}

CableMask StateEstimator::solve_pose(const Input& lengths, CableMask valid, CableMask compared,
                                     CableMask mismatched, double dt, State& pose) {
  StateEstimate& e = estimate_;
  // Warm start: the last estimate moved on by its twist (cold: the reset guess).
  State start = guess_;
  if (!cold_start_) {
    StateIncrement motion = StateIncrement::Zero();
    motion.segment<3>(0) = dt * e.x.segment<3>(idx::kVelocity);
    motion.segment<3>(3) = dt * e.x.segment<3>(idx::kAngularVelocity);
    start = retract(e.x, motion);
  }
  const int cap = cold_start_ ? settings_.cold_start_iterations : settings_.max_iterations;
  pose = start;
  const ForwardKinematicsResult fk = solve_forward_kinematics(
      model_, lengths, valid, cap, settings_.step_tolerance, settings_.initial_damping, pose);
  e.iterations = fk.iterations;
  e.converged = fk.converged;
  // Also on six cables: some six-cable sets determine the pose so poorly that their solve is still
  // moving after the cap, and the estimate from them is not fit to control with (frame loss).
  if (!fk.converged) e.faults |= bits(EstimatorFault::kNotConverged);

  // Health: metre residuals and their normalised form (hat matrix of the linearised fit).
  const auto residuals = [&](const State& x, CableMask mask, Input& rho, Input& normalized,
                             Input& redundancy) {
    rho = cable_lengths(model_, x) - lengths;
    for (int i = 0; i < kCables; ++i)
      if (!in_mask(mask, i)) rho(i) = 0.0;
    return analyze_residuals(length_rate_matrix(model_, x), rho, mask, normalized, redundancy);
  };
  e.residual_rms =
      residuals(pose, valid, e.length_residual, e.normalized_residual, e.residual_redundancy);
  const bool residual_fault =
      e.residual_rms > settings_.residual_rms_max ||
      e.normalized_residual.cwiseAbs().maxCoeff() > settings_.normalized_residual_max;
  if (residual_fault) e.faults |= bits(EstimatorFault::kLengthResidual);
  if (!residual_fault) isolated_cable_ = -1;

  // Naming. The residual lives in a 2-D space (8 cables, 6 DOF): at some poses two cables leave
  // nearly parallel residual patterns, which the 8 encoder mismatches tell apart. A residual
  // that persists without a new mismatch keeps the cable isolated before.
  int candidate = -1;
  if (residual_fault && mismatched == 0 && isolated_cable_ >= 0 &&
      in_mask(valid, isolated_cable_)) {
    candidate = isolated_cable_;
  } else if (residual_fault || mismatched != 0) {
    candidate = most_likely_faulty_cable(
        e.length_residual, e.residual_redundancy, valid, e.position_rate_mismatch, compared,
        settings_.length_noise_std, settings_.position_rate_mismatch_std);
  }
  if (candidate >= 0) {
    e.suspect_cable = candidate;
    e.suspect_cables |= bit(candidate);
  }
  if (!settings_.isolate_faulty_cable || candidate < 0 || count(valid) < 7) return valid;
  const CableMask used = valid & static_cast<CableMask>(~bit(candidate));
  State isolated = start;
  const ForwardKinematicsResult fk7 = solve_forward_kinematics(
      model_, lengths, used, cap, settings_.step_tolerance, settings_.initial_damping, isolated);
  if (!isolated.allFinite()) return valid;
  Input rho;
  Input normalized;
  Input redundancy;
  e.isolated_residual_rms = residuals(isolated, used, rho, normalized, redundancy);
  e.isolated_cable = candidate;
  isolated_cable_ = candidate;
  if (!fk7.converged) e.faults |= bits(EstimatorFault::kNotConverged);
  pose = isolated;
  return used;
}

void StateEstimator::solve_twist(const Input& rates, CableMask used, bool use_imu,
                                 const Vector3& gyro, State& x) {
  StateEstimate& e = estimate_;
  const double gyro_weight =
      use_imu ? (settings_.length_rate_noise_std * settings_.length_rate_noise_std) /
                    (settings_.gyro_noise_std * settings_.gyro_noise_std)
              : 0.0;
  const Vector6 twist = twist_from_length_rates(length_rate_matrix(model_, x), rates, used, gyro,
                                                gyro_weight, e.rate_residual);
  x.segment<3>(idx::kVelocity) = twist.head<3>();
  x.segment<3>(idx::kAngularVelocity) = twist.tail<3>();
  e.rate_residual_rms = std::sqrt(e.rate_residual.squaredNorm() / count(used));
  if (e.rate_residual_rms > settings_.rate_residual_rms_max)
    e.faults |= bits(EstimatorFault::kRateResidual);
}

void StateEstimator::run_filter(const Input& lengths, const Input& rates, CableMask used,
                                const EstimatorMeasurements& m, bool use_imu, const Input& force,
                                double dt, bool kinematic_redundant) {
  StateEstimate& e = estimate_;
  if (settings_.filter != EstimatorFilter::kEkf) {
    e.x = e.kinematic;
    return;
  }
  if (cold_start_ || !ekf_.initialized()) {
    ekf_.initialize(e.kinematic);
    e.x = e.kinematic;
    return;
  }
  // A held reading (cable without a fresh one) is doubted in proportion to its age.
  const double fresh_var = settings_.force_noise_std * settings_.force_noise_std;
  const double held_var = settings_.missing_force_std * settings_.missing_force_std;
  const Input force_variance =
      0.25 * (2.0 * fresh_var +
              held_var * (previous_force_age_.array().square() + force_age_.array().square()))
                 .matrix();
  ekf_.predict(previous_force_, force, force_variance, dt);
  const double nis = ekf_.update(lengths, rates, used, use_imu, m.imu.specific_force,
                                 m.imu.angular_velocity, force);
  e.innovation_nis = nis;
  const bool broken = nis < 0.0 || !ekf_.state().allFinite() || !ekf_.force_bias().allFinite();
  // An innovation beyond the gate was not applied: restart from the kinematics when they are
  // redundant, else go on from the prediction (a poorly determined pose is no better).
  if (broken || (nis > settings_.innovation_gate && kinematic_redundant)) {
    ekf_.initialize(e.kinematic);
    ++e.filter_resets;
  }
  e.x = ekf_.state();
}

const StateEstimate& StateEstimator::update(const EstimatorMeasurements& m) noexcept {
  StateEstimate& e = estimate_;
  e.faults = 0;
  e.suspect_cables = 0;
  e.suspect_cable = -1;
  e.isolated_cable = -1;
  e.isolated_residual_rms = 0.0;
  e.out_of_range_forces = 0;
  e.innovation_nis = 0.0;
  if (!calibrated_) {
    e.status = EstimatorStatus::kNotCalibrated;
    return e;
  }

  // Unusable input: keep the last good estimate, report which cables.
  const WinchMeasurements& w = m.winches;
  const CableMask valid = w.fresh;
  CableMask non_finite = 0;
  for (int i = 0; i < kCables; ++i) {
    if (in_mask(valid, i) &&
        !(std::isfinite(w.motor_angle(i)) && std::isfinite(w.motor_velocity(i)) &&
          std::isfinite(w.cable_force(i))))
      non_finite |= bit(i);
  }
  const bool use_imu = settings_.enable_imu && m.imu.valid;
  const bool imu_bad =
      use_imu && !(m.imu.specific_force.allFinite() && m.imu.angular_velocity.allFinite());
  if (non_finite != 0 || imu_bad) {
    reject(EstimatorFault::kNonFiniteInput, non_finite);
    return e;
  }
  // Without redundancy (frames lost: fewer than 7 cables) the EKF fuses what there is on its
  // prediction; the kinematic solve, whose six-cable sets can be poorly conditioned, is skipped.
  // Without a running filter, six cables are solved and fewer rejected.
  const bool filter_only = settings_.filter == EstimatorFilter::kEkf && ekf_.initialized() &&
                           !cold_start_ && count(valid) < 7;
  if (count(valid) < 6 && !filter_only) {
    reject(EstimatorFault::kTooFewCables, static_cast<CableMask>(~valid));
    return e;
  }

  // The measured interval when the readings carry times and it is plausible, else nominal.
  const double nominal = cycles_since_previous_ * settings_.sample_time;
  const double measured = w.time - previous_time_;  // NaN without times
  const double dt = measured > 0.0 && measured <= (kMaxMissedCycles + 1) * settings_.sample_time
                        ? measured
                        : nominal;
  Input force;
  check_forces(w, dt / settings_.sample_time, force);
  Input drum_lengths;
  Input drum_rates;
  drum_lengths_and_rates(w, drum_lengths, drum_rates);
  Input lengths;
  Input rates;
  geometric_lengths_and_rates(drum_lengths, drum_rates, force, previous_force_,
                              have_previous_ ? dt : 0.0, lengths, rates);
  for (int i = 0; i < kCables; ++i) {  // readings of missing cables are never used
    if (in_mask(valid, i)) continue;
    lengths(i) = 0.0;
    rates(i) = 0.0;
  }
  const CableMask mismatched = check_position_rates(drum_lengths, drum_rates, valid, dt);
  const CableMask compared = have_previous_ ? (valid & previous_valid_) : CableMask{0};

  State kinematic = e.x;
  CableMask used = valid;
  if (filter_only) {
    e.iterations = 0;
    e.converged = false;
    e.residual_rms = 0.0;
    e.length_residual.setZero();
    e.normalized_residual.setZero();
    e.residual_redundancy.setZero();
    e.rate_residual_rms = 0.0;
    e.rate_residual.setZero();
    if (mismatched != 0) {  // the encoder check needs no redundancy: name the worst
      int worst = -1;
      e.position_rate_mismatch.cwiseAbs().maxCoeff(&worst);
      e.suspect_cable = worst;
    }
  } else {
    used = solve_pose(lengths, valid, compared, mismatched, dt, kinematic);
    solve_twist(rates, used, use_imu, m.imu.angular_velocity, kinematic);
    if (!kinematic.allFinite()) {  // cannot happen with finite input; never pass it on
      reject(EstimatorFault::kNotConverged, 0);
      return e;
    }
  }
  e.used_cables = used;
  e.cable_length = lengths;
  e.cable_speed = rates;
  if (count(valid) < 7) e.faults |= bits(EstimatorFault::kTooFewCables);
  e.kinematic = kinematic;
  run_filter(lengths, rates, used, m, use_imu, force, dt, !filter_only && count(used) >= 7);
  if (filter_only) e.kinematic = e.x;  // no kinematic solution this cycle
  e.status = (e.faults != 0) ? EstimatorStatus::kFault : EstimatorStatus::kOk;

  for (int i = 0; i < kCables; ++i) {
    if (!in_mask(valid, i)) continue;
    previous_drum_length_(i) = drum_lengths(i);
    previous_drum_rate_(i) = drum_rates(i);
  }
  previous_force_ = force;
  previous_force_age_ = force_age_;
  previous_valid_ = valid;
  have_previous_ = true;
  cycles_since_previous_ = 1;
  previous_time_ = w.time;
  cold_start_ = false;
  ++e.updates;
  return e;
}

}  // namespace cablecue::estimator
