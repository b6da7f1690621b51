// The engine for arbitrary stage sizes (runtime-sized kernels).
#include "qp_solver_engine_impl.hpp"

namespace cablecue::qp::detail {

template class RiccatiIpm<Eigen::Dynamic, Eigen::Dynamic>;

std::unique_ptr<OcpQpSolver::Engine> make_dynamic_engine(const OcpQpDims& d, const QpSettings& s) {
  return std::make_unique<RiccatiIpm<Eigen::Dynamic, Eigen::Dynamic>>(d, s);
}

}  // namespace cablecue::qp::detail
