#include "cablecue/core/reference_prediction.hpp"

namespace cablecue {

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

const std::vector<std::string>& predictor_names() {
  static const std::vector<std::string> names(kPredictorNames.begin(), kPredictorNames.end());
  return names;
}

std::unique_ptr<ReferencePredictor> make_predictor(std::string_view name) {
  if (name == "constant") return std::make_unique<ConstantPredictor>();
  if (name == "oracle") return std::make_unique<OraclePredictor>();
  return nullptr;
}

}  // namespace cablecue
