"""What the dynamics modules share: their errors, the validated setup of a sample, result labels.

Validation happens once, at a public entry: :func:`setup` checks the sample's spring
constants, drag, mass, external force and clamps and returns a frozen :class:`Setup`
that the inner functions take as it is.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from .. import conventions
from ..forces import check_law, scalar_parameters, spring_constants
from ..geometry import Sample, SampleError, check_displacement

__all__ = ["BlowUp", "LinearlyUnstable", "Setup", "setup", "positive", "steps", "coords", "attrs"]

class BlowUp(RuntimeError):
    """A run whose amplitude passed the blow-up threshold (or became non-finite).

    Attributes
    ----------
    time : float
        When the threshold was passed.
    amplitude, threshold : float
        Largest displacement component then, and the threshold.
    growth_rate : float
        Measured exponential growth rate (per unit time) of the 2-norm of the state,
        fitted on its last e^6 of growth; ``nan`` if it could not be measured.
    predicted : xarray.Dataset or None
        :func:`linear_stability` of the sample at the run's parameters.
    partial : xarray.Dataset or None
        The trajectory recorded up to the blow-up.
    """

    def __init__(self, message, *, time, amplitude, threshold, growth_rate, predicted=None, partial=None):
        super().__init__(message)
        self.time = time
        self.amplitude = amplitude
        self.threshold = threshold
        self.growth_rate = growth_rate
        self.predicted = predicted
        self.partial = partial


class LinearlyUnstable(ValueError):
    """A static question (a Poisson ratio) asked of a linearly unstable lattice."""

    def __init__(self, message, stability=None):
        super().__init__(message)
        self.stability = stability


@dataclass(frozen=True, eq=False)
class Setup:
    """A sample with validated constants: everything a right-hand side needs, checked once.

    Attributes
    ----------
    sample : Sample
    law : {"linear", "nonlinear"}
    values : dict
        Scalar spring constants ``{name: float}`` (validated).
    k, ko : numpy.ndarray, shape (B,)
        Per-spring constants.
    gamma : float
        Drag γ > 0.
    mass : float or None
        Particle mass (inertial dynamics) or None (overdamped).
    fext, free : numpy.ndarray, shape (2N,)
        Constant external force; 1 on free, 0 on clamped degrees of freedom.
    clamped : numpy.ndarray of int
        Clamped particles, sorted.
    """

    sample: Sample
    law: str
    values: dict
    k: np.ndarray
    ko: np.ndarray
    gamma: float
    mass: float | None
    fext: np.ndarray
    free: np.ndarray
    clamped: np.ndarray

    @property
    def dynamics(self):
        return "overdamped" if self.mass is None else "inertial"

    @property
    def equation(self):
        return "gamma du/dt = F(u) + f" if self.mass is None else "m d2u/dt2 + gamma du/dt = F(u) + f"


def setup(sample, params, *, law="linear", gamma=1.0, mass=None, force=None, clamped=None) -> Setup:
    """Validate once: the :class:`Setup` of ``sample`` (errors name the bad input)."""
    if not isinstance(sample, Sample):
        raise TypeError(f"sample must be a Sample (oddbands.geometry.finite_sample), got {type(sample).__name__}")
    check_law(law)
    values = scalar_parameters(sample, params)
    k, ko = spring_constants(sample, values)
    gamma = positive(gamma, "gamma")
    mass = None if mass is None else positive(mass, "mass")
    fext = np.zeros(sample.dim) if force is None else check_displacement(sample, force, "force").ravel()
    free, idx = _mask(sample, clamped)
    return Setup(sample, law, values, k, ko, gamma, mass, fext, free, idx)


def positive(x, name):
    """``x`` as a positive finite float, or a ValueError naming ``name``."""
    if isinstance(x, (bool, str, bytes)):
        raise ValueError(f"{name} must be a positive finite number, got {x!r}")
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive finite number, got {x!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number, got {x!r}")
    return v


def steps(dt, t_final, n_steps):
    """``(dt, n_steps)`` of a fixed-step run from ``dt`` and exactly one of ``t_final``, ``n_steps``."""
    dt = positive(dt, "dt")
    if (t_final is None) == (n_steps is None):
        raise ValueError("give exactly one of t_final and n_steps")
    if n_steps is None:
        t_final = positive(t_final, "t_final")
        n = int(round(t_final / dt))
        if n < 1 or abs(n * dt - t_final) > 1e-9 * t_final:
            raise ValueError(f"t_final = {t_final} is not a whole number of steps dt = {dt}")
        return dt, n
    return dt, positive_int(n_steps, "n_steps")


def _mask(sample, clamped):
    """(2N,) float: 1 for free degrees of freedom, 0 for clamped particles."""
    free = np.ones(sample.dim)
    if clamped is None:
        return free, np.zeros(0, dtype=np.int64)
    idx = np.asarray(clamped)
    if idx.dtype == bool:
        if idx.shape != (sample.n_particles,):
            raise SampleError(f"a boolean clamped mask must have shape ({sample.n_particles},)")
        idx = np.flatnonzero(idx)
    if idx.size and (idx.dtype.kind not in "iu" or idx.min() < 0 or idx.max() >= sample.n_particles):
        raise SampleError("clamped must be particle indices in range or a boolean mask")
    idx = np.unique(idx.astype(np.int64))
    free[2 * idx] = 0.0
    free[2 * idx + 1] = 0.0
    return free, idx


def coords(sample):
    """Coordinates ``site``, ``xy`` and the rest positions and site names on ``site``."""
    names = np.array([s.name for s in sample.lattice.sites])
    return {
        "site": np.arange(sample.n_particles),
        "xy": ["x", "y"],
        "x0": ("site", sample.positions[:, 0]),
        "y0": ("site", sample.positions[:, 1]),
        "basis": ("site", names[sample.basis]),
    }


def attrs(sample, values, **extra):
    """Result attrs: the lattice, the sample, the validated constants ``values``, the conventions."""
    out = {
        "lattice": sample.lattice.name,
        "sample": json.dumps(sample.describe()),
        "parameters": json.dumps({p: float(v) for p, v in values.items()}),
        "conventions": conventions.CONVENTIONS_VERSION,
    }
    out.update(extra)
    return out


def positive_int(x, name):
    """``x`` as an int if it is a positive integer (not a bool), else ValueError naming it."""
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < 1:
        raise ValueError(f"{name} must be a positive integer, got {x!r}")
    return int(x)
