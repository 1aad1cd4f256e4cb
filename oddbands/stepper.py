"""Deprecated: the compiled kernels moved to :mod:`oddbands.evaluator.realspace` and the
adaptive integrator to :mod:`oddbands.dynamics.adaptive`. Kept for one release."""
import warnings

from .dynamics.adaptive import BLOWUP, IMAGE, MAXSTEPS, OK, integrate_dopri5
from .dynamics.schemes import DOPRI5_TABLEAU
from .evaluator.realspace import HAVE_NUMBA, linear_rhs, nonlinear_rhs

warnings.warn("oddbands.stepper is deprecated: use oddbands.evaluator.realspace (kernels) and "
              "oddbands.dynamics.adaptive (the adaptive run)", DeprecationWarning, stacklevel=2)

__all__ = ["HAVE_NUMBA", "linear_rhs", "nonlinear_rhs", "integrate_dopri5", "DOPRI5_TABLEAU",
           "OK", "BLOWUP", "IMAGE", "MAXSTEPS"]
