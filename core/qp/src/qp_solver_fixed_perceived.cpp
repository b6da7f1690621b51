// The engine with compile-time kernels for the cable robot with the vestibular models in its
// state (nx = 13 + 15, nu = 8: the perceived objective, docs/controller.md).
#include "cablecue/model/types.hpp"
#include "qp_solver_engine_impl.hpp"

namespace cablecue::qp::detail {

template class RiccatiIpm<kPerceptionNx, kNu>;

std::unique_ptr<OcpQpSolver::Engine> make_perception_engine(const OcpQpDims& d,
                                                            const QpSettings& s) {
  return std::make_unique<RiccatiIpm<kPerceptionNx, kNu>>(d, s);
}

}  // namespace cablecue::qp::detail
