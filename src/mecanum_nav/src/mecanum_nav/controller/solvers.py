"""The solver back-ends by name: which ones this CasADi build offers, and building the one the
settings name. The one module that imports both back-ends (qp.py, nlp.py); they share backend.py
and import neither this module nor each other."""
import casadi as ca

from mecanum_nav.controller.nlp import NlpBackend
from mecanum_nav.controller.qp import QpBackend
from mecanum_nav.controller.settings import NLP_SOLVERS, QP_SOLVERS


def available_solvers():
    """Back-end names usable in this CasADi build, production QP path first."""
    names = [s for s in QP_SOLVERS if ca.has_conic(s)]
    names += [s for s in NLP_SOLVERS if ca.has_nlpsol(s)]
    return names


def make_backend(settings, num_slots):
    """Build the back-end named settings.solver once for the settings' structural fields."""
    if settings.solver not in available_solvers():
        raise ValueError('solver %r is not in this CasADi build; available: %s'
                         % (settings.solver, available_solvers()))
    if settings.solver in QP_SOLVERS:
        return QpBackend(settings, num_slots)
    return NlpBackend(settings, num_slots)
