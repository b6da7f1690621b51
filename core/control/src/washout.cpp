#include "cablecue/control/washout.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/quaternion.hpp"

namespace cablecue::control {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegree = kPi / 180.0;

void require(bool condition, const std::string& what) {
  if (!condition) throw std::invalid_argument("WashoutModel: " + what);
}

bool positive(double v) {
  return std::isfinite(v) && v > 0.0;
}
bool positive(const Vector3& v) {
  return v.allFinite() && (v.array() > 0.0).all();
}

/// Bilinear transform of (b0 s² + b1 s + b2) / (a0 s² + a1 s + a2), prewarped at `w`.
BiquadCoefficients bilinear(double b0, double b1, double b2, double a0, double a1, double a2,
                            double w, double T) {
  const double k = w / std::tan(0.5 * w * T);
  const double k2 = k * k;
  const double d0 = a0 * k2 + a1 * k + a2;
  BiquadCoefficients c;
  c.b0 = (b0 * k2 + b1 * k + b2) / d0;
  c.b1 = 2.0 * (b2 - b0 * k2) / d0;
  c.b2 = (b0 * k2 - b1 * k + b2) / d0;
  c.a1 = 2.0 * (a2 - a0 * k2) / d0;
  c.a2 = (a0 * k2 - a1 * k + a2) / d0;
  return c;
}

BiquadCoefficients high_pass2(double w, double zeta, double T) {
  return bilinear(1.0, 0.0, 0.0, 1.0, 2.0 * zeta * w, w * w, w, T);
}

BiquadCoefficients high_pass1(double w, double T) {
  return bilinear(0.0, 1.0, 0.0, 0.0, 1.0, w, w, T);
}

BiquadCoefficients low_pass2(double w, double zeta, double T) {
  return bilinear(0.0, 0.0, w * w, 1.0, 2.0 * zeta * w, w * w, w, T);
}

double filter(const BiquadCoefficients& c, double (&s)[2], double x) {
  const double y = c.b0 * x + s[0];
  s[0] = c.b1 * x - c.a1 * y + s[1];
  s[1] = c.b2 * x - c.a2 * y;
  return y;
}

/// Body angular velocity of z-y'-x'' Euler angles (roll φ, pitch θ, yaw ψ) and their rates.
Vector3 body_rate(const Vector3& e, const Vector3& rate) {
  const double sf = std::sin(e(0)), cf = std::cos(e(0));
  const double st = std::sin(e(1)), ct = std::cos(e(1));
  return Vector3{rate(0) - rate(2) * st, rate(1) * cf + rate(2) * ct * sf,
                 -rate(1) * sf + rate(2) * ct * cf};
}

/// Inverse of body_rate (|pitch| < 90°).
Vector3 euler_rate(const Vector3& e, const Vector3& w) {
  const double sf = std::sin(e(0)), cf = std::cos(e(0));
  const double ct = std::cos(e(1)), tt = std::tan(e(1));
  const double m = w(1) * sf + w(2) * cf;
  return Vector3{w(0) + m * tt, w(1) * cf - w(2) * sf, m / ct};
}

/// The position limiter's saturation s(p) on one axis and its first two derivatives: the
/// identity between the knees, knee ± w·tanh(|p − knee|/w) beyond them (C² at the knees).
struct SoftLimit {
  double value, slope, curvature;
};

SoftLimit soft_limit(double p, double knee_min, double knee_max, double w) noexcept {
  double knee;
  if (p > knee_max) {
    knee = knee_max;
  } else if (p < knee_min) {
    knee = knee_min;
  } else {
    return {p, 1.0, 0.0};
  }
  const double t = std::tanh((p - knee) / w);
  const double sech2 = 1.0 - t * t;
  return {knee + w * t, sech2, -2.0 / w * t * sech2};
}

struct ParameterField {
  const char* name;
  double WashoutParameters::*scalar;
  Vector3 WashoutParameters::*vector;
};

constexpr ParameterField kFields[] = {
    {"translation_gain", nullptr, &WashoutParameters::translation_gain},
    {"translation_frequency", nullptr, &WashoutParameters::translation_frequency},
    {"translation_damping", &WashoutParameters::translation_damping, nullptr},
    {"translation_break", nullptr, &WashoutParameters::translation_break},
    {"position_limit_margin", nullptr, &WashoutParameters::position_limit_margin},
    {"position_limit_width", nullptr, &WashoutParameters::position_limit_width},
    {"tilt_gain", &WashoutParameters::tilt_gain, nullptr},
    {"tilt_frequency", &WashoutParameters::tilt_frequency, nullptr},
    {"tilt_damping", &WashoutParameters::tilt_damping, nullptr},
    {"tilt_rate_max_deg_s", &WashoutParameters::tilt_rate_max_deg_s, nullptr},
    {"tilt_max_deg", &WashoutParameters::tilt_max_deg, nullptr},
    {"rotation_gain", nullptr, &WashoutParameters::rotation_gain},
    {"rotation_frequency", nullptr, &WashoutParameters::rotation_frequency},
    {"rotation_damping", &WashoutParameters::rotation_damping, nullptr},
    {"position_bandwidth", &WashoutParameters::position_bandwidth, nullptr},
    {"attitude_bandwidth", &WashoutParameters::attitude_bandwidth, nullptr},
    {"rate_time_constant_samples", &WashoutParameters::rate_time_constant_samples, nullptr},
};

}  // namespace

const std::vector<std::string>& washout_parameter_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const auto& f : kFields) {
      n.emplace_back(f.name);
      if (f.vector) {
        for (const char* axis : {"_x", "_y", "_z"}) n.push_back(std::string(f.name) + axis);
      }
    }
    return n;
  }();
  return names;
}

bool set_washout_parameter(WashoutParameters& p, std::string_view name, double value) {
  for (const auto& f : kFields) {
    const std::string_view base(f.name);
    if (f.scalar && name == base) {
      p.*(f.scalar) = value;
      return true;
    }
    if (f.vector && name.substr(0, base.size()) == base) {
      const std::string_view rest = name.substr(base.size());
      if (rest.empty()) {
        (p.*(f.vector)).setConstant(value);
        return true;
      }
      for (int i = 0; i < 3; ++i) {
        const char* axes[] = {"_x", "_y", "_z"};
        if (rest == axes[i]) {
          (p.*(f.vector))(i) = value;
          return true;
        }
      }
    }
  }
  return false;
}

const char* to_string(WashoutStatus status) {
  switch (status) {
    case WashoutStatus::kTracked:
      return "tracked";
    case WashoutStatus::kWrenchScaled:
      return "wrench_scaled";
    case WashoutStatus::kSaturated:
      return "saturated";
  }
  return "unknown";
}

WashoutModel::WashoutModel(const MachineParameters& machine, const ControllerSettings& settings,
                           const WashoutParameters& p)
    : parameters_(p),
      robot_(machine),
      sample_time_(settings.sample_time),
      neutral_(neutral_state(settings.neutral_position)),
      force_min_(1000.0 * settings.cable_force_min_kN),
      force_max_(1000.0 * settings.cable_force_max_kN) {
  const double T = sample_time_;
  require(positive(T), "sample_time must be > 0");
  require(force_min_ < force_max_, "cable force bounds must satisfy min < max");
  require(p.translation_gain.allFinite() && (p.translation_gain.array() >= 0.0).all(),
          "translation_gain must be finite and >= 0");
  require(p.rotation_gain.allFinite() && (p.rotation_gain.array() >= 0.0).all(),
          "rotation_gain must be finite and >= 0");
  require(std::isfinite(p.tilt_gain) && p.tilt_gain >= 0.0, "tilt_gain must be >= 0");
  require(positive(p.translation_frequency) && positive(p.translation_break) &&
              positive(p.tilt_frequency) && positive(p.rotation_frequency),
          "filter frequencies must be > 0");
  require(
      positive(p.translation_damping) && positive(p.tilt_damping) && positive(p.rotation_damping),
      "filter dampings must be > 0");
  const double nyquist = kPi / T;
  require(p.translation_frequency.maxCoeff() < nyquist &&
              p.translation_break.maxCoeff() < nyquist && p.tilt_frequency < nyquist &&
              p.rotation_frequency.maxCoeff() < nyquist,
          "filter frequencies must be below the Nyquist frequency pi/T");
  require(positive(p.tilt_rate_max_deg_s), "tilt_rate_max_deg_s must be > 0");
  require(std::isfinite(p.tilt_max_deg) && p.tilt_max_deg >= 0.0 && p.tilt_max_deg < 90.0,
          "tilt_max_deg must be in [0, 90)");
  require(positive(p.position_bandwidth) && positive(p.attitude_bandwidth),
          "tracking bandwidths must be > 0");
  require(std::isfinite(p.rate_time_constant_samples) && p.rate_time_constant_samples >= 1.0,
          "rate_time_constant_samples must be >= 1");

  require(p.position_limit_margin.allFinite() && (p.position_limit_margin.array() >= 0.0).all(),
          "position_limit_margin must be finite and >= 0");
  require(positive(p.position_limit_width), "position_limit_width must be > 0");
  position_knee_min = settings.position_min + p.position_limit_margin + p.position_limit_width;
  position_knee_max = settings.position_max - p.position_limit_margin - p.position_limit_width;
  position_soft_width = p.position_limit_width;
  require(position_knee_min.allFinite() && position_knee_max.allFinite() &&
              (position_knee_min.array() < position_knee_max.array()).all(),
          "position_limit_margin and position_limit_width must fit into the position box: "
          "position_max - position_min > 2 (margin + width) on every axis");

  for (int i = 0; i < 3; ++i) {
    translation_hp2[i] = high_pass2(p.translation_frequency(i), p.translation_damping, T);
    translation_hp1[i] = high_pass1(p.translation_break(i), T);
    rotation_hp2[i] = high_pass2(p.rotation_frequency(i), p.rotation_damping, T);
  }
  tilt_lp2 = low_pass2(p.tilt_frequency, p.tilt_damping, T);
}

namespace {

/// r_d and v_d from the filters' trajectory through the position limiter.
void limit_position(const WashoutModel& model, WashoutData& d) noexcept {
  for (int i = 0; i < 3; ++i) {
    const SoftLimit s = soft_limit(d.filter_position(i), model.position_knee_min(i),
                                   model.position_knee_max(i), model.position_soft_width(i));
    d.position(i) = s.value;
    d.velocity(i) = s.slope * d.filter_velocity(i);
  }
}

}  // namespace

void washout_reset(const WashoutModel& model, WashoutData& d, const State& x0) noexcept {
  d = WashoutData{};
  d.filter_position = x0.segment<3>(idx::kPosition);
  limit_position(model, d);
  d.quaternion = x0.segment<4>(idx::kQuaternion).normalized();
  d.rotation_angles = euler_from_quaternion(d.quaternion);
  d.euler = d.rotation_angles;
  d.predicted_next = x0;
}

WashoutCommand washout_step(const WashoutModel& model, WashoutData& d, const Output& reference,
                            const State& x) noexcept {
  const WashoutParameters& p = model.parameters();
  const RobotModel& robot = model.robot();
  const double T = model.sample_time();
  const Vector3 g = robot.gravity;
  const double g0 = g.norm();

  Output y = reference;
  if (!y.allFinite()) {
    y.setZero();
    y(2) = -g0;
  }
  const Vector3 f = y.head<3>();
  const Vector3 w_ref = y.tail<3>();

  // Translational channel: the acceleration f asks for at the commanded attitude.
  const Matrix3 r_d = rotation_matrix(d.quaternion);
  const Vector3 a_spec = g - r_d * f;
  // The filters' acceleration a_f and, through the position limiter, the commanded a_d =
  // s′(p_f) a_f + s″(p_f) v_f² (d.position and d.velocity are limited already).
  Vector3 a_f, a_d;
  for (int i = 0; i < 3; ++i) {
    const double u = p.translation_gain(i) * a_spec(i);
    const double h2 = filter(model.translation_hp2[i], d.translation_hp2_state[i], u);
    a_f(i) = filter(model.translation_hp1[i], d.translation_hp1_state[i], h2);
    const SoftLimit s = soft_limit(d.filter_position(i), model.position_knee_min(i),
                                   model.position_knee_max(i), model.position_soft_width(i));
    a_d(i) = s.slope * a_f(i) + s.curvature * d.filter_velocity(i) * d.filter_velocity(i);
  }
  d.acceleration = a_d;

  // Tilt coordination: pitch gives +f_x, roll gives −f_y.
  const double s_max = std::sin(p.tilt_max_deg * kDegree);
  const double lp_x = filter(model.tilt_lp2, d.tilt_lp2_state[0], p.tilt_gain * f(0));
  const double lp_y = filter(model.tilt_lp2, d.tilt_lp2_state[1], p.tilt_gain * f(1));
  const Eigen::Vector2d tilt_target{-std::asin(std::clamp(lp_y / g0, -s_max, s_max)),
                                    std::asin(std::clamp(lp_x / g0, -s_max, s_max))};
  const double max_step = p.tilt_rate_max_deg_s * kDegree * T;
  const Eigen::Vector2d tilt_step = (tilt_target - d.tilt).cwiseMax(-max_step).cwiseMin(max_step);

  // Rotational channel.
  Vector3 w_hp;
  for (int i = 0; i < 3; ++i) {
    w_hp(i) = p.rotation_gain(i) * filter(model.rotation_hp2[i], d.rotation_hp2_state[i], w_ref(i));
  }
  const Vector3 rotation_rate = euler_rate(d.euler, w_hp);
  d.euler_rate = rotation_rate;
  d.euler_rate(0) += tilt_step(0) / T;
  d.euler_rate(1) += tilt_step(1) / T;
  d.angular_velocity = body_rate(d.euler, d.euler_rate);

  // Tracking law: feed-forward and PD in the world frame for the translation ...
  const Vector3 r = x.segment<3>(idx::kPosition);
  const Vector3 v = x.segment<3>(idx::kVelocity);
  const Vector4 q = x.segment<4>(idx::kQuaternion).normalized();
  const Vector3 w = x.segment<3>(idx::kAngularVelocity);
  const double wc = p.position_bandwidth;
  const Vector3 a_cmd = a_d + wc * wc * (d.position - r) + 2.0 * wc * (d.velocity - v);
  // ... attitude error and rate feedback in the platform frame for the rotation.
  const Vector4 q_conj{q(0), -q(1), -q(2), -q(3)};
  Vector4 q_err = quaternion_product(q_conj, d.quaternion);
  if (q_err(0) < 0.0) q_err = -q_err;
  const Vector3 attitude_error = 2.0 * q_err.tail<3>();
  const double wa = p.attitude_bandwidth;
  const Vector3 alpha_cmd =
      wa * wa * attitude_error + (d.angular_velocity - w) / (p.rate_time_constant_samples * T);

  Vector6 wrench;
  wrench.head<3>() = robot.mass * (a_cmd - g);
  wrench.tail<3>() = robot.inertia * alpha_cmd + w.cross(robot.inertia * w);
  Vector6 wrench_static;
  wrench_static.head<3>() = -robot.mass * g;
  wrench_static.tail<3>() = w.cross(robot.inertia * w);

  const StructureMatrix wm = structure_matrix(robot, x);
  const Input u_pref = Input::Constant(0.5 * (model.force_min() + model.force_max()));
  WashoutCommand cmd;
  const WrenchDistribution wd =
      distribute_wrench(wm, wrench, wrench_static, u_pref, model.force_min(), model.force_max());
  cmd.forces = wd.forces;
  cmd.wrench_scale = wd.wrench_scale;
  if (wd.status == WrenchDistributionStatus::kScaled) cmd.status = WashoutStatus::kWrenchScaled;
  if (wd.status == WrenchDistributionStatus::kSaturated) cmd.status = WashoutStatus::kSaturated;
  cmd.forces = cmd.forces.cwiseMax(model.force_min()).cwiseMin(model.force_max());

  // Expected state at the next sample (feed-forward for the drives), then advance the
  // trajectory by one sample with the accelerations and rates held.
  const State xdot = state_derivative(robot, x, cmd.forces);
  d.predicted_next = x + T * xdot;
  d.predicted_next.segment<4>(idx::kQuaternion).normalize();

  d.filter_position += T * d.filter_velocity + 0.5 * T * T * a_f;
  d.filter_velocity += T * a_f;
  limit_position(model, d);
  d.rotation_angles += T * rotation_rate;
  d.tilt += tilt_step;
  d.euler = d.rotation_angles;
  d.euler(0) += d.tilt(0);
  d.euler(1) += d.tilt(1);
  d.quaternion = quaternion_from_euler(d.euler(0), d.euler(1), d.euler(2));
  ++d.steps;
  return cmd;
}

}  // namespace cablecue::control
