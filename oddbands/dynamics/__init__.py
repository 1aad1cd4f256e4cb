r"""Time stepping of finite samples of odd springs, and what it measures.

One job per module:

* :mod:`~oddbands.dynamics.schemes`: RK2 (Methods "Numerics"), RK4, the Dormand–Prince
  tableau, and their amplification factors :math:`G(z)` on a linear mode;
* :mod:`~oddbands.dynamics.system`: the first-order system :math:`\dot y = g(y)` of a
  sample (compiled kernels in :mod:`oddbands.evaluator.realspace`);
* :mod:`~oddbands.dynamics.stepper`: :func:`run` at a fixed step;
  :mod:`~oddbands.dynamics.adaptive`: ``run(..., rtol=...)`` (the compiled embedded pairs,
  any law); :mod:`~oddbands.dynamics.krylov`: its default route for the linear law, the
  exact exponential of the affine system in a Krylov space;
  :mod:`~oddbands.dynamics.exponential`: its default for the nonlinear law on periodic
  samples, ETDRK4 with the linear part exact over Bloch blocks, and
  :mod:`~oddbands.dynamics.etdab` (one site per cell, only when asked for): the ETD-AB5/AM5
  predictor–corrector over the same blocks; :mod:`~oddbands.dynamics._prepared` caches what both build per setup;
* :mod:`~oddbands.dynamics.exact`: :func:`propagate_exact`, the exact reference;
* experiments: :mod:`~oddbands.dynamics.waves` (plane waves, Movie 2),
  :mod:`~oddbands.dynamics.stability` (:func:`linear_stability`),
  :mod:`~oddbands.dynamics.statics` (static response, strain fits, loads) and
  :mod:`~oddbands.dynamics.compression` (Fig. 2c).

Results are xarray Datasets with dims ``time``, ``site`` (the particle) and ``xy``; attrs
record the sample, the law, the integrator, the parameters and
``conventions.CONVENTIONS_VERSION``. Save them with :func:`oddbands.storage.save`.
"""
from ._common import BlowUp, LinearlyUnstable
from .compression import uniaxial_compression
from .exact import EIG_RTOL, propagate_exact
from .schemes import ADAPTIVE, METHODS, amplification_factor, discrete_frequency
from .stability import DENSE_LIMIT, SHIFT_FRACTIONS, linear_stability
from .statics import fit_strain, static_response, uniaxial_load
from .stepper import PROGRESS_AFTER_SECONDS, run
from .waves import plane_wave, plane_wave_frequency

__all__ = [
    "BlowUp", "LinearlyUnstable", "METHODS", "amplification_factor", "discrete_frequency",
    "run", "propagate_exact", "plane_wave", "plane_wave_frequency", "linear_stability",
    "static_response", "fit_strain", "uniaxial_load", "uniaxial_compression",
]
