#include "cablecue/control/reference_prediction.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"

namespace cablecue::control {

namespace {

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

DecayPredictor::DecayPredictor(double sample_time, const Output& rest,
                               const DecayPredictorParameters& p)
    : parameters_(p), rest_(rest), sample_time_(sample_time), last_tau_(p.time_constant) {
  require(rest.allFinite(), "the rest output must be finite");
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
  require(std::isfinite(p.ar_order) && p.ar_order >= 0.0 && p.ar_order <= kMaxArOrder &&
              p.ar_order == std::floor(p.ar_order),
          "ar_order must be an integer in [0, 4]");
  require(std::isfinite(p.ar_window) && p.ar_window > 0.0 && p.ar_window <= 600.0,
          "ar_window must be in (0, 600] s");
  require(std::isfinite(p.ar_ridge) && p.ar_ridge >= 0.0, "ar_ridge must be >= 0");
  require(std::isfinite(p.ar_clip) && p.ar_clip >= 1.0, "ar_clip must be >= 1");
  require(p.ar_gain.allFinite() && p.ar_time_constant.allFinite() &&
              (p.ar_time_constant.array() > 0.0).all(),
          "ar_gain must be finite and ar_time_constant > 0");
  lag_samples_ = std::max(1, static_cast<int>(std::lround(p.lag / sample_time)));
  window_samples_ =
      std::max(lag_samples_ + 2, static_cast<int>(std::lround(p.window / sample_time)));
  ar_order_ = static_cast<int>(p.ar_order);
  ar_window_samples_ =
      std::max(2 * ar_order_ + 1, static_cast<int>(std::lround(p.ar_window / sample_time)));
  history_samples_ =
      ar_order_ > 0 ? std::max(window_samples_, ar_window_samples_) : window_samples_;
  last_ar_.setZero();
}

void DecayPredictor::predict(const ReferenceKnowledge& known,
                             Eigen::Ref<ReferenceHorizon> horizon) {
  const DecayPredictorParameters& p = parameters_;
  const double T = sample_time_;
  const Eigen::Index m = std::min<Eigen::Index>(known.history.cols(), window_samples_);
  const Eigen::Index first = known.history.cols() - m;  // oldest column used
  const Eigen::Index last = known.history.cols() - 1;   // the current sample
  const int lag = lag_samples_;
  const Output& rest = rest_;
  if (known.history.cols() < 1) {  // violated precondition: predict rest rather than read past
    horizon.colwise() = rest;      // the caller's storage
    return;
  }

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

    // Oscillator term: AR(p) on the deviation over the AR window, ridge towards the hold.
    const int order = ar_order_;
    const double w_ar = order > 0 ? p.ar_gain(c) : 0.0;
    Eigen::Matrix<double, kMaxArOrder, 1> a = Eigen::Matrix<double, kMaxArOrder, 1>::Zero();
    Eigen::Matrix<double, kMaxArOrder, 1> state;  // d̂_{k}, d̂_{k−1}, … (newest first)
    double clip = 0.0;
    bool ar_active = false;
    if (w_ar != 0.0) {
      const Eigen::Index ma = std::min<Eigen::Index>(known.history.cols(), ar_window_samples_);
      auto d_ar = [&](Eigen::Index j) { return known.history(c, last - ma + 1 + j) - rest(c); };
      a(0) = 1.0;  // the hold, also the fallback for a window too short to fit
      if (ma >= 2 * order + 1) {
        Eigen::Matrix<double, kMaxArOrder, kMaxArOrder> A =
            Eigen::Matrix<double, kMaxArOrder, kMaxArOrder>::Zero();
        Eigen::Matrix<double, kMaxArOrder, 1> b = Eigen::Matrix<double, kMaxArOrder, 1>::Zero();
        for (Eigen::Index j = order; j < ma; ++j) {
          for (int r = 0; r < order; ++r) {
            b(r) += d_ar(j - 1 - r) * d_ar(j);
            for (int q = 0; q < order; ++q) A(r, q) += d_ar(j - 1 - r) * d_ar(j - 1 - q);
          }
        }
        const double ridge = p.ar_ridge * (A.trace() / order) + 1e-12;
        for (int r = 0; r < kMaxArOrder; ++r) A(r, r) += r < order ? ridge : 1.0;
        b(0) += ridge;  // prior a = (1, 0, …)
        a = A.ldlt().solve(b);
        if (!a.allFinite()) a = Eigen::Matrix<double, kMaxArOrder, 1>::Unit(0);
      }
      for (Eigen::Index j = 0; j < ma; ++j) clip = std::max(clip, std::abs(d_ar(j)));
      clip *= p.ar_clip;
      state.setZero();
      for (int r = 0; r < order && r < ma; ++r) state(r) = d_ar(ma - 1 - r);
      ar_active = true;
    }
    last_ar_.col(c) = ar_active ? a : Eigen::Matrix<double, kMaxArOrder, 1>::Zero();

    const double shape = p.shape(c);
    const double step_decay = std::exp(-T / tau);
    const double trend_decay = std::exp(-T / p.trend_horizon(c));
    const double ar_decay = std::exp(-T / p.ar_time_constant(c));
    double envelope = 1.0, trend_fraction = 0.0;  // e^{−t/τ}, 1 − e^{−t/τ_b}
    double ar_envelope = 1.0;                     // e^{−t/τ_ar}
    for (Eigen::Index k = 0; k < horizon.cols(); ++k) {
      const double t = static_cast<double>(k) * T;
      const double g = shape == 1.0 ? envelope : std::exp(-std::pow(t / tau, shape));
      double value = g * (d0 + trend * trend_fraction);
      if (ar_active) {
        if (k > 0) {  // next AR iterate from the previous ones
          double next = 0.0;
          for (int r = 0; r < order; ++r) next += a(r) * state(r);
          next = std::clamp(next, -clip, clip);
          for (int r = order - 1; r > 0; --r) state(r) = state(r - 1);
          state(0) = next;
        }
        value = (1.0 - w_ar) * value + w_ar * ar_envelope * state(0);
        ar_envelope *= ar_decay;
      }
      horizon(c, k) = rest(c) + value;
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
    {"ar_order", nullptr, &DecayPredictorParameters::ar_order},
    {"ar_window", nullptr, &DecayPredictorParameters::ar_window},
    {"ar_ridge", nullptr, &DecayPredictorParameters::ar_ridge},
    {"ar_clip", nullptr, &DecayPredictorParameters::ar_clip},
    {"ar_gain", &DecayPredictorParameters::ar_gain, nullptr},
    {"ar_time_constant", &DecayPredictorParameters::ar_time_constant, nullptr},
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

std::unique_ptr<ReferencePredictor> make_predictor(std::string_view name, double sample_time,
                                                   const Output& rest) {
  if (name == "constant") return std::make_unique<ConstantPredictor>();
  if (name == "oracle") return std::make_unique<OraclePredictor>();
  if (!(std::isfinite(sample_time) && sample_time > 0.0)) return nullptr;
  if (!rest.allFinite()) return nullptr;
  if (name == "decay" || name == "predict")
    return std::make_unique<DecayPredictor>(sample_time, rest);
  return nullptr;
}

std::unique_ptr<ReferencePredictor> make_predictor(std::string_view name) {
  return make_predictor(name, kDefaultPredictorSampleTime,
                        rest_output(MachineParameters{}.gravity));
}

}  // namespace cablecue::control
