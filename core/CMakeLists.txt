# core/: pure computation, no I/O. One folder per library, each with its own include root
# (cablecue/<library>/…) and namespace, so that a library sees only the headers of the libraries
# it links (docs/architecture.md):
#   model      cablecue_model      robot model, RK4, force distribution, winch model (namespace cablecue)
#   qp         cablecue_qp         interior-point OCP-QP solver (cablecue::qp)
#   plant      cablecue_plant      CVODES verification plants (cablecue::plant)
#   estimator  cablecue_estimator  state estimation (cablecue::estimator)
#   control    cablecue_control    RTI controller, reference prediction, washout, controlled stop (cablecue::control)
add_subdirectory(model)
add_subdirectory(qp)
add_subdirectory(plant)
add_subdirectory(estimator)
add_subdirectory(control)
