// The engine with compile-time kernels for the cable robot (nx = 13, nu = 8).
#include "cablecue/model/types.hpp"
#include "qp_solver_engine_impl.hpp"

namespace cablecue::qp::detail {

template class RiccatiIpm<kNx, kNu>;

std::unique_ptr<OcpQpSolver::Engine> make_fixed_engine(const OcpQpDims& d, const QpSettings& s) {
  return std::make_unique<RiccatiIpm<kNx, kNu>>(d, s);
}

}  // namespace cablecue::qp::detail
