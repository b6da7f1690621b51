#include "cablecue/core/reference_prediction.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace cablecue {

namespace {

constexpr double kGravity = 9.81;  ///< |g| of the rest reference f = (0, 0, −g), DESIGN §3

void require(bool condition, const char* what) {
  if (!condition) throw std::invalid_argument(std::string("DecayPredictor: ") + what);
}

}  // namespace

void ConstantPredictor::predict(const ReferenceKnowledge& known,
                                Eigen::Ref<ReferenceHorizon> horizon) {
  horizon.colwise() = known.history.col(known.history.cols() - 1);
}

void OraclePredictor::predict(const ReferenceKnowledge& known,
                              Eigen::Ref<ReferenceHorizon> horizon) {
  const Eigen::Index n = horizon.cols();
  const Eigen::Index m = known.future.cols();
  if (m == 0) {  // nothing known ahead: degrade to the constant strategy
    horizon.colwise() = known.history.col(known.history.cols() - 1);
    return;
  }
  const Eigen::Index copied = std::min(n, m);
  horizon.leftCols(copied) = known.future.leftCols(copied);
  for (Eigen::Index k = copied; k < n; ++k) horizon.col(k) = known.future.col(m - 1);
}

DecayPredictor::DecayPredictor(double sample_time, const DecayPredictorParameters& p)
    : parameters_(p), sample_time_(sample_time), last_tau_(p.time_constant) {
  require(std::isfinite(sample_time) && sample_time > 0.0, "sample_time must be > 0");
  require(p.time_constant.allFinite() && (p.time_constant.array() > 0.0).all(),
          "time constants must be > 0");
  require(p.time_constant_min.allFinite() && (p.time_constant_min.array() > 0.0).all() &&
              p.time_constant_max.allFinite() &&
              (p.time_constant_max.array() >= p.time_constant_min.array()).all(),
          "time-constant bounds must satisfy 0 < min <= max");
  require(p.shape.allFinite() && (p.shape.array() >= 1.0).all() && (p.shape.array() <= 4.0).all(),
          "shape must be in [1, 4]");
  require(p.trend_gain.allFinite() && p.trend_smoothing.allFinite() &&
              (p.trend_smoothing.array() > 0.0).all() && p.trend_horizon.allFinite() &&
              (p.trend_horizon.array() > 0.0).all(),
          "trend parameters must be finite, smoothing and horizon > 0");
  require(std::isfinite(p.lag) && p.lag > 0.0 && std::isfinite(p.window) && p.window >= p.lag &&
              p.window <= 600.0,
          "lag must be > 0 and lag <= window <= 600 s");
  require(std::isfinite(p.prior_weight) && p.prior_weight >= 0.0, "prior_weight must be >= 0");
  lag_samples_ = std::max(1, static_cast<int>(std::lround(p.lag / sample_time)));
  window_samples_ =
      std::max(lag_samples_ + 2, static_cast<int>(std::lround(p.window / sample_time)));
}

void DecayPredictor::predict(const ReferenceKnowledge& known,
                             Eigen::Ref<ReferenceHorizon> horizon) {
  const DecayPredictorParameters& p = parameters_;
  const double T = sample_time_;
  const Eigen::Index m = std::min<Eigen::Index>(known.history.cols(), window_samples_);
  const Eigen::Index first = known.history.cols() - m;  // oldest column used
  const int lag = lag_samples_;
  Output rest = Output::Zero();
  rest(2) = -kGravity;

  for (int c = 0; c < kNy; ++c) {
    auto dev = [&](Eigen::Index j) { return known.history(c, first + j) - rest(c); };
    const double d0 = dev(m - 1);

    // Persistence: lag-L autocorrelation over the window, shrunk to the prior, clamped.
    double tau = p.time_constant(c);
    if (m > lag + 1) {
      double sxy = 0.0, sxx = 0.0;
      for (Eigen::Index j = 0; j + lag < m; ++j) {
        sxy += dev(j) * dev(j + lag);
        sxx += dev(j) * dev(j);
      }
      const double lag_time = lag * T;
      const double rho0 = std::exp(-lag_time / p.time_constant(c));
      const double w = p.prior_weight * (sxx + 1e-12);
      double rho = (sxy + w * rho0) / (sxx + w + 1e-12);
      rho = std::clamp(rho, std::exp(-lag_time / p.time_constant_min(c)),
                       std::exp(-lag_time / p.time_constant_max(c)));
      tau = -lag_time / std::log(rho);
    }
    last_tau_(c) = tau;

    // Slope of the low-passed signal at the current sample.
    double slope = 0.0;
    if (p.trend_gain(c) != 0.0 && m >= 3) {
      const double a = 1.0 - std::exp(-T / p.trend_smoothing(c));
      double s = dev(0), s_prev = s;
      for (Eigen::Index j = 1; j < m; ++j) {
        s_prev = s;
        s += a * (dev(j) - s);
      }
      slope = (s - s_prev) / T;
    }
    const double trend = p.trend_gain(c) * slope * p.trend_horizon(c);

    const double shape = p.shape(c);
    const double step_decay = std::exp(-T / tau);
    const double trend_decay = std::exp(-T / p.trend_horizon(c));
    double envelope = 1.0, trend_fraction = 0.0;  // e^{−t/τ}, 1 − e^{−t/τ_b}
    for (Eigen::Index k = 0; k < horizon.cols(); ++k) {
      const double t = static_cast<double>(k) * T;
      const double g = shape == 1.0 ? envelope : std::exp(-std::pow(t / tau, shape));
      horizon(c, k) = rest(c) + g * (d0 + trend * trend_fraction);
      envelope *= step_decay;
      trend_fraction = 1.0 - (1.0 - trend_fraction) * trend_decay;
    }
  }
}

namespace {

constexpr const char* kChannelSuffixes[kNy] = {"_f_x",     "_f_y",     "_f_z",
                                               "_omega_x", "_omega_y", "_omega_z"};

struct DecayField {
  const char* name;
  Vector6 DecayPredictorParameters::*vector;
  double DecayPredictorParameters::*scalar;
};

constexpr DecayField kDecayFields[] = {
    {"time_constant", &DecayPredictorParameters::time_constant, nullptr},
    {"time_constant_min", &DecayPredictorParameters::time_constant_min, nullptr},
    {"time_constant_max", &DecayPredictorParameters::time_constant_max, nullptr},
    {"shape", &DecayPredictorParameters::shape, nullptr},
    {"trend_gain", &DecayPredictorParameters::trend_gain, nullptr},
    {"trend_smoothing", &DecayPredictorParameters::trend_smoothing, nullptr},
    {"trend_horizon", &DecayPredictorParameters::trend_horizon, nullptr},
    {"lag", nullptr, &DecayPredictorParameters::lag},
    {"window", nullptr, &DecayPredictorParameters::window},
    {"prior_weight", nullptr, &DecayPredictorParameters::prior_weight},
};

}  // namespace

const std::vector<std::string>& decay_predictor_parameter_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const auto& f : kDecayFields) {
      n.emplace_back(f.name);
      if (f.vector) {
        for (const char* suffix : kChannelSuffixes) n.push_back(std::string(f.name) + suffix);
      }
    }
    return n;
  }();
  return names;
}

bool set_decay_predictor_parameter(DecayPredictorParameters& p, std::string_view name,
                                   double value) {
  for (const auto& f : kDecayFields) {
    if (f.scalar) {
      if (name != f.name) continue;
      p.*(f.scalar) = value;
      return true;
    }
    if (name == f.name) {
      (p.*(f.vector)).setConstant(value);
      return true;
    }
    for (int c = 0; c < kNy; ++c) {
      if (name == std::string(f.name) + kChannelSuffixes[c]) {
        (p.*(f.vector))(c) = value;
        return true;
      }
    }
  }
  return false;
}

const std::vector<std::string>& predictor_names() {
  static const std::vector<std::string> names(kPredictorNames.begin(), kPredictorNames.end());
  return names;
}

std::unique_ptr<ReferencePredictor> make_predictor(std::string_view name, double sample_time) {
  if (name == "constant") return std::make_unique<ConstantPredictor>();
  if (name == "oracle") return std::make_unique<OraclePredictor>();
  if (!(std::isfinite(sample_time) && sample_time > 0.0)) return nullptr;
  if (name == "decay" || name == "predict") return std::make_unique<DecayPredictor>(sample_time);
  return nullptr;
}

std::unique_ptr<ReferencePredictor> make_predictor(std::string_view name) {
  return make_predictor(name, kDefaultPredictorSampleTime);
}

}  // namespace cablecue
