r"""Time stepping of finite samples of odd springs, and what it measures.

Equations of motion (``conventions`` items 2 and 4), for displacements :math:`\mathbf u_p`
of the particles of a :class:`~oddbands.sample.Sample`:

* overdamped (the paper's, Methods "Numerics"): :math:`\gamma\,\dot{\mathbf u} =
  \mathbf F(\mathbf u) + \mathbf f`;
* inertial: :math:`m\,\ddot{\mathbf u} + \gamma\,\dot{\mathbf u} = \mathbf F(\mathbf u) +
  \mathbf f`,

with :math:`\mathbf F` the nonlinear pair law (SI Eq. ``Force``) or its linearisation
:math:`-D\mathbf u` (:mod:`oddbands.sample`), :math:`\mathbf f` a constant external force
and clamped particles held at their initial displacement.

Integrators, for :math:`\dot y = g(y)` with step :math:`h`:

* ``"rk2"``, the explicit midpoint rule exactly as printed in Methods "Numerics":
  :math:`y_{1/2} = y + \tfrac h2 g(y)`, :math:`y' = y + h\,g(y_{1/2})`. On a linear mode
  :math:`\dot y = -(\lambda/\gamma) y` one step multiplies by :math:`G_2(z) = 1 - z +
  z^2/2`, :math:`z = \lambda h/\gamma`. For a purely oscillating mode (:math:`z = i\theta`)
  :math:`|G_2|^2 = 1 + \theta^4/4 > 1`: RK2 slowly *amplifies* an undamped wave.
* ``"rk4"``, the classical fourth-order scheme, :math:`G_4(z) = \sum_{j\le4}(-z)^j/j!`.
* ``"dopri5"`` (``run(..., rtol=...)``), the Dormand–Prince 5(4) embedded pair, the whole
  loop compiled (:mod:`oddbands.stepper`): the step follows the local error estimate, so
  the run costs what the tolerance needs, not what a fixed dt imposes. At the final error
  of the Methods RK2 with dt = 0.005 (Movie 2) it is ~40x faster than that RK2 and ~20x
  faster than ``scipy.integrate.solve_ivp`` on a plain numpy right-hand side
  (``benchmarks/stepper_report.md``).

The right-hand sides are compiled when numba is present: the nonlinear law as one loop
over springs, the linear law one CSR product (drag and clamps folded into the matrix).
* :func:`propagate_exact`, for the linear law on a periodic sample: every Bloch block
  :math:`\mathbf u(\mathbf q)` evolves as :math:`V e^{-\Lambda t/\gamma}W^\dagger` with the
  right and biorthonormal left eigenvectors of :func:`oddbands.spectrum` (or, with
  ``method``, as :math:`V G(\Lambda h/\gamma)^n W^\dagger`: the exact propagator of the
  discrete scheme). It is the reference the steppers are tested against.

A mode :math:`\propto e^{-\lambda t/\gamma}` has :math:`\omega = -i\lambda/\gamma`
(``conventions.omega_from_eigenvalue``); after :math:`n` RK steps it has been multiplied
by :math:`G^n = e^{-i\omega_h nh}`, so the scheme's own frequency is
:math:`\omega_h = i\ln G(z)/h` (:func:`discrete_frequency`).

Results are xarray Datasets with dims ``time``, ``site`` (the particle) and ``xy``; attrs
record the sample, the law, the integrator, the parameters and
``conventions.CONVENTIONS_VERSION``. Save them with :func:`oddbands.storage.save`.
"""
from __future__ import annotations

import json
import math
import time as _time

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla
import xarray as xr

from . import conventions
from .bz import high_symmetry_points
from .numeric import check_parameters, numeric_dynamical_matrix
from .sample import (Sample, SampleError, _check_displacement, allowed_wavevectors, bond_constants,
                     edge_sites, finite_sample, force_law, force_matrix, wavevector)
from .spectra import eig_sorted, spectrum, stability

__all__ = [
    "BlowUp", "LinearlyUnstable", "METHODS", "amplification_factor", "discrete_frequency",
    "run", "propagate_exact", "plane_wave", "plane_wave_frequency", "linear_stability",
    "static_response", "fit_strain", "uniaxial_load", "uniaxial_compression",
]

#: Fixed-step integrators of :func:`run`.
METHODS = ("rk2", "rk4")
#: Adaptive integrators of :func:`run` (with ``rtol``).
ADAPTIVE = ("dopri5",)
#: ``progress="auto"`` shows a bar when a run is projected to take longer than this (s).
PROGRESS_AFTER_SECONDS = 3.0
#: Open samples up to this many degrees of freedom get a dense eigen-solve in
#: :func:`linear_stability`; larger ones a sparse shift-invert search and the infinite
#: lattice.
DENSE_LIMIT = 2500
#: Shifts of the sparse searches for unstable modes of large open samples, as fractions
#: of the mean diagonal of D (:func:`linear_stability`): σ = -fraction * mean|D_ii|.
SHIFT_FRACTIONS = (5e-3, 3e-2)
#: Relative reconstruction error of :math:`V\Lambda W^\dagger` above which
#: :func:`propagate_exact` uses a matrix exponential for that Bloch block instead.
EIG_RTOL = 1e-9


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


# ----------------------------------------------------------------------------------------
# discrete schemes
# ----------------------------------------------------------------------------------------
def _check_method(method):
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of {METHODS}")


def amplification_factor(z, method="rk2"):
    r"""One-step factor :math:`G(z)` of a scheme on :math:`\dot y = -(\lambda/\gamma)y`, :math:`z = \lambda h/\gamma`.

    ``"rk2"``: :math:`1 - z + z^2/2`; ``"rk4"``: :math:`1 - z + z^2/2 - z^3/6 + z^4/24`.
    """
    _check_method(method)
    z = np.asarray(z, dtype=complex)
    order = 2 if method == "rk2" else 4
    out = np.zeros_like(z)
    term = np.ones_like(z)
    for j in range(order + 1):
        out = out + term
        term = term * (-z) / (j + 1)
    return out


def discrete_frequency(lam, dt, method="rk2", gamma=1.0):
    r"""Frequency :math:`\omega_h = i\ln G(\lambda h/\gamma)/h` that a scheme gives a mode of eigenvalue λ.

    Principal logarithm: valid while :math:`|\mathrm{Re}\,\omega_h h| < \pi`.
    """
    G = amplification_factor(np.asarray(lam) * dt / gamma, method)
    return 1j * np.log(G) / dt


def _rk2(rhs, y, dt):
    # Methods "Numerics": x(t + dt/2) = x + dt/2 F(x); x(t + dt) = x + dt F(x(t + dt/2))
    return y + dt * rhs(y + (0.5 * dt) * rhs(y))


def _rk4(rhs, y, dt):
    k1 = rhs(y)
    k2 = rhs(y + (0.5 * dt) * k1)
    k3 = rhs(y + (0.5 * dt) * k2)
    k4 = rhs(y + dt * k3)
    return y + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


_STEPS = {"rk2": _rk2, "rk4": _rk4}


def _make_progress(progress, total):
    """A tqdm bar, or None. ``progress`` True demands tqdm; "auto" uses it if installed."""
    try:
        from tqdm.auto import tqdm
    except ImportError:
        if progress is True:
            raise ImportError("progress=True needs tqdm: pip install tqdm") from None
        return None
    return tqdm(total=total, unit="step", mininterval=0.5)


def _integrate(rhs, y0, dt, n_steps, method, *, record_steps, observe=None, n_u=None,
               check_every=10, threshold=np.inf, progress="auto", on_blowup=None):
    """Fixed-step integration with snapshots, per-step observables and blow-up checks.

    Returns ``(records, observations, history)``: ``records`` (len(record_steps), ny)
    at the step numbers ``record_steps`` (sorted, starting at 0); ``observations``
    (n_steps + 1, k) complex, ``observe @ y`` after every step; ``history`` the
    (time, amplitude) pairs of the checks.
    """
    step = _STEPS[method]
    n_u = len(y0) if n_u is None else n_u
    y = np.array(y0, dtype=float)
    records = np.empty((len(record_steps), len(y)))
    ri = 0
    if record_steps[0] == 0:
        records[0] = y
        ri = 1
    obs = None
    if observe is not None:
        obs = np.empty((n_steps + 1, observe.shape[0]), dtype=complex)
        obs[0] = observe @ y
    amp0 = float(np.max(np.abs(y[:n_u]))) if n_u else 0.0
    # (time, largest component, 2-norm): the threshold acts on the first, the growth
    # rate is fitted on the smoother second
    history = [(0.0, amp0, float(np.linalg.norm(y[:n_u])))]
    images_ok = getattr(rhs, "images_ok", None)
    bar = None
    if progress is True:
        bar = _make_progress(True, n_steps)
    started = _time.perf_counter()
    probe = min(20, n_steps)
    shown = 0
    for n in range(1, n_steps + 1):
        y = step(rhs, y, dt)
        if obs is not None:
            obs[n] = observe @ y
        if n % check_every == 0 or n == n_steps:
            amp = float(np.max(np.abs(y[:n_u])))
            history.append((n * dt, amp, float(np.linalg.norm(y[:n_u]))))
            if not amp <= threshold:  # also catches NaN
                on_blowup(n, y, records[:ri], record_steps[:ri], history, obs[:n + 1] if obs is not None else None)
            if images_ok is not None and not images_ok(y[:n_u]):
                raise SampleError(
                    f"at t = {n * dt:.6g} a spring spans half the periodic box: its minimum image is another "
                    "copy. The sample is too small for these displacements; use more cells")
        if ri < len(record_steps) and n == record_steps[ri]:
            records[ri] = y
            ri += 1
        if n == probe and progress == "auto":
            elapsed = _time.perf_counter() - started
            if elapsed / probe * n_steps > PROGRESS_AFTER_SECONDS:
                bar = _make_progress("auto", n_steps)
        if bar is not None and (n - shown >= max(1, n_steps // 200) or n == n_steps):
            bar.update(n - shown)
            shown = n
    if bar is not None:
        bar.close()
    return records, obs, history


def _growth_rate(history):
    """Exponential growth rate fitted on the last e^6 of growth of the state's 2-norm."""
    t = np.array([h[0] for h in history])
    a = np.array([h[2] for h in history])
    ok = np.isfinite(a) & (a > 0)
    t, a = t[ok], a[ok]
    if len(t) < 2:
        return float("nan")
    la = np.log(a)
    window = la >= la[-1] - 6.0
    first = np.flatnonzero(~window)
    start = first[-1] + 1 if len(first) else 0
    t, la = t[start:], la[start:]
    if len(t) < 2:
        t = np.array([h[0] for h in history])[ok][-2:]
        la = np.log(np.array([h[2] for h in history])[ok][-2:])
    return float(np.polyfit(t, la, 1)[0])


# ----------------------------------------------------------------------------------------
# runs
# ----------------------------------------------------------------------------------------
def _positive(x, name):
    if isinstance(x, (bool, str, bytes)):
        raise ValueError(f"{name} must be a positive finite number, got {x!r}")
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive finite number, got {x!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number, got {x!r}")
    return v


def _steps(dt, t_final, n_steps):
    dt = _positive(dt, "dt")
    if (t_final is None) == (n_steps is None):
        raise ValueError("give exactly one of t_final and n_steps")
    if n_steps is None:
        t_final = _positive(t_final, "t_final")
        n = int(round(t_final / dt))
        if n < 1 or abs(n * dt - t_final) > 1e-9 * t_final:
            raise ValueError(f"t_final = {t_final} is not a whole number of steps dt = {dt}")
        return dt, n
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise ValueError(f"n_steps must be a positive integer, got {n_steps!r}")
    return dt, int(n_steps)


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


def _external(sample, force):
    if force is None:
        return np.zeros(sample.dim)
    return _check_displacement(sample, force, "force").ravel()


def _rhs(sample, law, params, gamma, mass, fext, free):
    """Right-hand side g(y) of the first-order system (y = u, or y = (u, v) with inertia)."""
    F = force_law(sample, law, **params)
    n = sample.dim
    g = _rhs_of(F, law, n, gamma, mass, fext, free)
    g.images_ok = getattr(F, "images_ok", None)
    return g


def _system_args(F, law, n, gamma, mass, fext, free):
    """Arguments of ``stepper._system``: (law, lin, non, inertial, n_u, gamma, scale_v).

    Linear: ``lin = (indptr, indices, data, b)`` of A with g = A u + b (drag and clamps
    folded in when overdamped; A = -D, b = f when inertial). Nonlinear: ``non`` holds the
    spring arrays (ends, constants, rest vectors and lengths), ``conventions.EPSILON``, the
    scale and f.
    """
    empty_i, empty_f = np.zeros(1, np.int64), np.zeros(1)
    inertial = mass is not None
    scale = free / gamma if not inertial else free.astype(float)
    scale_v = free / mass if inertial else empty_f
    if law == "linear":
        A = -F.matrix.tocsr() if inertial else -(sps.diags(scale) @ F.matrix).tocsr()
        A.sort_indices()
        b = fext.astype(float) if inertial else scale * fext
        lin = (A.indptr.astype(np.int64), A.indices.astype(np.int64), A.data.astype(float), b)
        non = (empty_i, empty_i, empty_f, empty_f, np.zeros((1, 3)), np.zeros((2, 2)), scale, fext.astype(float))
        code = 0
    else:
        f = F.springs
        lin = (np.zeros(2, np.int64), empty_i, empty_f, empty_f)
        rest = np.column_stack([np.asarray(F.rest, float), f.length])  # d_x, d_y, |d| per spring
        non = (f.tail.astype(np.int64), f.head.astype(np.int64), np.asarray(f.k, float), np.asarray(f.ko, float),
               rest, conventions.EPSILON.astype(float), scale, fext.astype(float))
        code = 1
    return code, lin, non, inertial, n, float(gamma), scale_v


def _rhs_of(F, law, n, gamma, mass, fext, free):
    from . import stepper

    args = _system_args(F, law, n, gamma, mass, fext, free) if law == "linear" or hasattr(F, "springs") else None
    if stepper.HAVE_NUMBA and args is not None and law == "nonlinear":
        # the compiled loop over springs (the linear law below is one scipy CSR product,
        # as fast as a compiled one from Python); the adaptive integrator uses system_args
        system = stepper._system

        def g(y):
            out = np.empty_like(y)
            system(*args, y, out)
            return out

        g.system_args = args
        return g
    g = _rhs_numpy(F, law, n, gamma, mass, fext, free)
    g.system_args = args
    return g


def _rhs_numpy(F, law, n, gamma, mass, fext, free):
    if mass is None:
        scale = free / gamma
        if law == "linear":
            # fold drag and clamps into one sparse matrix: g(u) = A u + b
            A = -(sps.diags(scale) @ F.matrix).tocsr()
            b = scale * fext

            def g(u):
                return A @ u + b
        else:
            def g(u):
                return (F(u) + fext) * scale
        return g

    inv_m = free / mass

    def g(y):
        u, v = y[:n], y[n:]
        return np.concatenate([v * free, (F(u) + fext - gamma * v) * inv_m])

    return g


def _coords(sample):
    names = np.array([s.name for s in sample.lattice.sites])
    return {
        "site": np.arange(sample.n_particles),
        "xy": ["x", "y"],
        "x0": ("site", sample.positions[:, 0]),
        "y0": ("site", sample.positions[:, 1]),
        "basis": ("site", names[sample.basis]),
    }


def _attrs(sample, params, **extra):
    values = check_parameters(sample.lattice, params)
    attrs = {
        "lattice": sample.lattice.name,
        "sample": json.dumps(sample.describe()),
        "parameters": json.dumps({p: float(v) for p, v in values.items()}),
        "conventions": conventions.CONVENTIONS_VERSION,
    }
    for k, v in extra.items():
        attrs[k] = v
    return attrs


def _record_steps(n_steps, record_every):
    if record_every is None:
        record_every = max(1, n_steps // 100)
    if isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer)) or record_every < 1:
        raise ValueError(f"record_every must be a positive integer, got {record_every!r}")
    steps = list(range(0, n_steps + 1, int(record_every)))
    if steps[-1] != n_steps:
        steps.append(n_steps)
    return np.array(steps)


def run(sample: Sample, u0, *, dt=None, t_final=None, n_steps=None, law="linear", method=None,
        gamma=1.0, mass=None, v0=None, force=None, clamped=None, record_every=None,
        observe=None, blowup_threshold=None, check_every=10, progress="auto", rtol=None, atol=None,
        **params) -> xr.Dataset:
    r"""Integrate the motion of a finite sample: fixed time step, or to a tolerance.

    Overdamped :math:`\gamma\dot{\mathbf u} = \mathbf F(\mathbf u) + \mathbf f`, or with
    ``mass``, :math:`m\ddot{\mathbf u} + \gamma\dot{\mathbf u} = \mathbf F(\mathbf u) + \mathbf f`.

    Parameters
    ----------
    sample : Sample
    u0 : array_like, shape (N, 2)
        Initial displacements.
    dt : float
        Time step (fixed-step methods). With ``rtol``: the interval between snapshots
        (optional; default ``t_final / 100``).
    t_final, n_steps : float or int
        Length of the run (exactly one; ``t_final`` must be a whole number of steps).
        With ``rtol`` only ``t_final``.
    law : {"linear", "nonlinear"}
        Linearised force :math:`-D\mathbf u` or the full pair law with minimum images.
    method : {"rk2", "rk4", "dopri5"}
        ``"rk2"`` (default with ``dt``) is the Methods midpoint scheme. ``"dopri5"``
        (default with ``rtol``, and only with it) is the Dormand–Prince 5(4) embedded pair,
        compiled (:mod:`oddbands.stepper`): it chooses each step so that the local error
        estimate of every component stays below ``atol + rtol |y|`` (RMS over components),
        and lands exactly on the snapshot times.
    rtol, atol : float, optional
        Tolerances of the adaptive run. ``atol`` defaults to ``rtol`` times the largest
        initial displacement (or, from rest, times 1e-3 of the mean bond length).
    gamma : float
        Drag γ > 0.
    mass, v0 : float and array_like (N, 2), optional
        Particle mass for inertial dynamics, and initial velocities (default 0).
    force : array_like (N, 2), optional
        Constant external force :math:`\mathbf f` on each particle.
    clamped : array of int or bool mask, optional
        Particles held at their initial displacement (their force is discarded).
    record_every : int, optional
        Snapshot interval in steps (default: about 100 snapshots; the last step always).
    observe : dict of str -> array_like (N, 2), optional
        Linear observables :math:`\sum_{p,i} W_{pi}u_{pi}` (complex weights allowed),
        evaluated after *every* step on the dim ``obs_time``.
    blowup_threshold : float, optional
        Largest allowed displacement component; default ``max(100 max|u0|, |L1| + |L2|)``
        (the sample's size: no physical displacement exceeds it).
    check_every : int
        Steps between blow-up checks.
    progress : {"auto", True, False}
        A tqdm bar; ``"auto"`` shows one when the run is projected to exceed
        ``PROGRESS_AFTER_SECONDS`` (and tqdm is installed).
    **params : float
        Spring constants of the lattice.

    Returns
    -------
    xarray.Dataset
        ``u`` (time, site, xy) and, with mass, ``v``; coords ``x0``, ``y0`` (rest
        positions) and ``basis`` (site name) on ``site``.

    Raises
    ------
    BlowUp
        The amplitude passed the threshold or became non-finite; the message names the
        measured growth rate and the least-stable mode of the linear spectrum.
    ParameterError, SampleError, ValueError
        Bad parameters, shapes or step sizes.
    """
    if rtol is not None or method in ADAPTIVE:
        return _run_adaptive(sample, u0, dt=dt, t_final=t_final, n_steps=n_steps, law=law,
                             method="dopri5" if method is None else method, gamma=gamma, mass=mass, v0=v0,
                             force=force, clamped=clamped, record_every=record_every, observe=observe,
                             blowup_threshold=blowup_threshold, rtol=rtol, atol=atol, params=params)
    if atol is not None:
        raise ValueError("atol needs rtol (the adaptive run)")
    method = "rk2" if method is None else method
    _check_method(method)
    if dt is None:
        raise ValueError("give dt (a fixed-step run) or rtol (an adaptive run)")
    dt, n_steps = _steps(dt, t_final, n_steps)
    gamma = _positive(gamma, "gamma")
    if mass is not None:
        mass = _positive(mass, "mass")
    u0 = _check_displacement(sample, u0, "u0").ravel()
    check_parameters(sample.lattice, params)
    bond_constants(sample, params)  # scalars only
    fext = _external(sample, force)
    free, clamped_idx = _mask(sample, clamped)
    g = _rhs(sample, law, params, gamma, mass, fext, free)
    if mass is None:
        y0 = u0
        if v0 is not None:
            raise ValueError("v0 needs inertial dynamics (give mass)")
    else:
        v0 = np.zeros(sample.dim) if v0 is None else _check_displacement(sample, v0, "v0").ravel()
        y0 = np.concatenate([u0, v0 * free])
    if blowup_threshold is None:
        size = float(np.linalg.norm(sample.box[0]) + np.linalg.norm(sample.box[1]))
        blowup_threshold = max(100 * float(np.max(np.abs(u0))), size)
    threshold = _positive(blowup_threshold, "blowup_threshold")
    if isinstance(check_every, bool) or not isinstance(check_every, (int, np.integer)) or check_every < 1:
        raise ValueError(f"check_every must be a positive integer, got {check_every!r}")
    if progress not in ("auto", True, False):
        raise ValueError(f"progress must be 'auto', True or False, got {progress!r}")
    steps = _record_steps(n_steps, record_every)
    names, P = [], None
    if observe:
        names = list(observe)
        rows = []
        for name in names:
            w = np.asarray(observe[name])
            if w.shape != (sample.n_particles, 2) or not np.all(np.isfinite(w)):
                raise SampleError(f"observable {name!r} must be finite weights of shape ({sample.n_particles}, 2)")
            row = np.zeros(len(y0), dtype=complex)
            row[:sample.dim] = w.ravel()
            rows.append(row)
        P = np.array(rows)
    attrs = _attrs(sample, params, law=law, method=method, dt=dt, n_steps=n_steps, gamma=gamma,
                   dynamics="overdamped" if mass is None else "inertial",
                   equation=("gamma du/dt = F(u) + f" if mass is None else "m d2u/dt2 + gamma du/dt = F(u) + f"),
                   clamped=json.dumps(clamped_idx.tolist()), forced=int(np.any(fext != 0)))
    if mass is not None:
        attrs["mass"] = mass

    def dataset(records, rsteps, obs=None):
        N = sample.n_particles
        data = {"u": (("time", "site", "xy"), records[:, :sample.dim].reshape(len(rsteps), N, 2),
                      {"long_name": "displacement u = x - r"})}
        if mass is not None:
            data["v"] = (("time", "site", "xy"), records[:, sample.dim:].reshape(len(rsteps), N, 2),
                         {"long_name": "velocity"})
        coords = _coords(sample)
        coords["time"] = np.asarray(rsteps) * dt
        if obs is not None:
            coords["obs_time"] = np.arange(len(obs)) * dt
            for j, name in enumerate(names):
                data[name] = ("obs_time", obs[:, j], {"long_name": f"observable {name}: sum W u"})
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def on_blowup(n, y, records, rsteps, history, obs):
        amp = history[-1][1]
        rate = _growth_rate(history)
        msg, pred = _blowup_message(sample, amp, threshold, n * dt, law, f"{method}, dt = {dt}", rate, gamma, mass,
                                    clamped_idx, params, dt=dt, method=method, step=n)
        raise BlowUp(msg, time=n * dt, amplitude=amp, threshold=threshold, growth_rate=rate,
                     predicted=pred, partial=dataset(records, rsteps) if len(rsteps) else None)

    records, obs, _ = _integrate(g, y0, dt, n_steps, method, record_steps=steps, observe=P,
                                 n_u=sample.dim, check_every=int(check_every), threshold=threshold,
                                 progress=progress, on_blowup=on_blowup)
    return dataset(records, steps, obs)


def _blowup_message(sample, amp, threshold, t, law, what_method, rate, gamma, mass, clamped_idx, params, dt=None,
                    method=None, step=None):
    try:
        pred = linear_stability(sample, gamma=gamma, mass=mass, dt=dt, method=method,
                                clamped=clamped_idx if clamped_idx.size else None, **params)
    except (ValueError, RuntimeError, np.linalg.LinAlgError, MemoryError):
        pred = None  # the diagnosis must not hide the blow-up itself
    what = "became non-finite" if not math.isfinite(amp) else f"reached {amp:.3g} > threshold {threshold:.3g}"
    at = f"t = {t:.6g}" if step is None else f"t = {t:.6g} (step {step})"
    msg = (f"blow-up: the largest displacement {what} at {at}; measured growth rate {rate:.4g} per unit "
           f"time (law {law!r}, {what_method}).")
    if pred is not None:
        msg += " " + pred.attrs["summary"]
    return msg, pred


def _run_adaptive(sample, u0, *, dt, t_final, n_steps, law, method, gamma, mass, v0, force, clamped,
                  record_every, observe, blowup_threshold, rtol, atol, params):
    """:func:`run` with the compiled Dormand–Prince 5(4) pair (see there)."""
    from . import stepper

    if method not in ADAPTIVE:
        raise ValueError(f"rtol runs use an adaptive method {ADAPTIVE}; {method!r} takes a fixed dt")
    if rtol is None:
        raise ValueError(f"method {method!r} needs rtol")
    rtol = _positive(rtol, "rtol")
    if n_steps is not None:
        raise ValueError("an adaptive run takes t_final, not n_steps")
    if t_final is None:
        raise ValueError("an adaptive run needs t_final")
    t_final = _positive(t_final, "t_final")
    if observe:
        raise ValueError("observe records after every fixed step: give dt (a fixed-step run), not rtol")
    if record_every is not None:
        raise ValueError("record_every counts fixed steps; with rtol give dt, the snapshot interval")
    interval = t_final / 100 if dt is None else _positive(dt, "dt")
    n_out = int(math.floor(t_final / interval * (1 + 1e-12)))
    t_out = np.arange(n_out + 1) * interval
    if t_final - t_out[-1] > 1e-12 * t_final:
        t_out = np.append(t_out, t_final)
    t_out[-1] = t_final
    gamma = _positive(gamma, "gamma")
    if mass is not None:
        mass = _positive(mass, "mass")
    u0 = _check_displacement(sample, u0, "u0").ravel()
    check_parameters(sample.lattice, params)
    bond_constants(sample, params)
    fext = _external(sample, force)
    free, clamped_idx = _mask(sample, clamped)
    if mass is None:
        if v0 is not None:
            raise ValueError("v0 needs inertial dynamics (give mass)")
        y0 = u0
    else:
        v0 = np.zeros(sample.dim) if v0 is None else _check_displacement(sample, v0, "v0").ravel()
        y0 = np.concatenate([u0, v0 * free])
    if atol is None:
        amp = float(np.max(np.abs(y0)))
        atol = rtol * (amp if amp > 0 else 1e-3 * float(np.mean(np.hypot(*np.asarray(sample.rest).T))))
    atol = _positive(atol, "atol")
    if blowup_threshold is None:
        size = float(np.linalg.norm(sample.box[0]) + np.linalg.norm(sample.box[1]))
        blowup_threshold = max(100 * float(np.max(np.abs(u0))), size)
    threshold = _positive(blowup_threshold, "blowup_threshold")
    F = force_law(sample, law, **params)
    args = _system_args(F, law, sample.dim, gamma, mass, fext, free)
    # first step (Hairer, Nørsett & Wanner I, II.4): h0 = 0.01 |y0| / |g(y0)| in the error norm
    g0 = np.empty_like(y0)
    stepper._system(*args, y0, g0)
    sc = atol + rtol * np.abs(y0)
    d0, d1 = np.sqrt(np.mean((y0 / sc) ** 2)), np.sqrt(np.mean((g0 / sc) ** 2))
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, t_final)
    springs = getattr(F, "springs", None)
    check_images = law == "nonlinear" and bool(springs.wrap)
    if check_images:
        img = (springs.r0, springs.tail.astype(np.int64), springs.head.astype(np.int64),
               np.asarray(sample.rest, float), np.ascontiguousarray(springs.W), np.ascontiguousarray(springs.L),
               np.array([1e-9 * np.abs(springs.L).max()]))
    else:
        img = (np.zeros((1, 2)), np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros((1, 2)), np.zeros((2, 2)),
               np.zeros((2, 2)), np.zeros(1))
    records = np.empty((len(t_out), len(y0)))
    started = _time.perf_counter()
    status, nrec, acc, rej, nfev, t_end = stepper.integrate_dopri5(
        *args[:4], args[5], args[6], y0, args[4], t_out, rtol, atol, h0, threshold, check_images, img,
        10_000_000, records)
    elapsed = _time.perf_counter() - started
    attrs = _attrs(sample, params, law=law, method=method, rtol=rtol, atol=atol, t_final=t_final,
                   snapshot_interval=interval, gamma=gamma, steps_accepted=int(acc), steps_rejected=int(rej),
                   rhs_evaluations=int(nfev), seconds=elapsed,
                   dynamics="overdamped" if mass is None else "inertial",
                   equation=("gamma du/dt = F(u) + f" if mass is None else "m d2u/dt2 + gamma du/dt = F(u) + f"),
                   clamped=json.dumps(clamped_idx.tolist()), forced=int(np.any(fext != 0)))
    if mass is not None:
        attrs["mass"] = mass

    def dataset(n):
        N = sample.n_particles
        data = {"u": (("time", "site", "xy"), records[:n, :sample.dim].reshape(n, N, 2),
                      {"long_name": "displacement u = x - r"})}
        if mass is not None:
            data["v"] = (("time", "site", "xy"), records[:n, sample.dim:].reshape(n, N, 2), {"long_name": "velocity"})
        coords = _coords(sample)
        coords["time"] = t_out[:n].copy()
        if n < len(t_out):
            coords["time"][-1] = t_end
        return xr.Dataset(data, coords=coords, attrs=attrs)

    if status == stepper.BLOWUP:
        hist = [(float(tt), float(np.max(np.abs(r[:sample.dim]))), float(np.linalg.norm(r[:sample.dim])))
                for tt, r in zip(np.append(t_out[:nrec - 1], t_end), records[:nrec])]
        rate = _growth_rate(hist)
        amp = hist[-1][1]
        msg, pred = _blowup_message(sample, amp, threshold, t_end, law, f"{method}, rtol = {rtol}", rate, gamma,
                                    mass, clamped_idx, params)
        raise BlowUp(msg, time=t_end, amplitude=amp, threshold=threshold, growth_rate=rate, predicted=pred,
                     partial=dataset(nrec))
    if status == stepper.IMAGE:
        raise SampleError(
            f"at t = {t_end:.6g} a spring spans half the periodic box: its minimum image is another "
            "copy. The sample is too small for these displacements; use more cells")
    if status == stepper.MAXSTEPS:
        raise RuntimeError(f"the adaptive run took more than 1e7 steps and stopped at t = {t_end:.6g}")
    return dataset(nrec)


# ----------------------------------------------------------------------------------------
# the exact reference
# ----------------------------------------------------------------------------------------
def _phases(sample, q):
    r"""(Nq, n_cells) complex :math:`e^{-i\mathbf q\cdot\mathbf R_c}` (cell gauge), cell-major order."""
    ns = sample.lattice.n_sites
    R = sample.cell_index[::ns] @ sample.lattice.float_vectors()
    return np.conj(conventions.bloch_phase(q[:, None, :], R[None, :, :]))


def _block_propagator(A, t, dt, method):
    """exp(A t) or the n-th power of the scheme's one-step matrix polynomial in h A."""
    if method is None:
        return sla.expm(A * t)
    n = int(round(t / dt))
    hA = A * dt
    G = np.eye(len(A), dtype=complex)
    term = np.eye(len(A), dtype=complex)
    for j in range(2 if method == "rk2" else 4):
        term = term @ hA / (j + 1)
        G = G + term
    return np.linalg.matrix_power(G, n)


def propagate_exact(sample: Sample, u0, times, *, gamma=1.0, mass=None, v0=None, method=None,
                    dt=None, **params) -> xr.Dataset:
    r"""Exact linear-law evolution of a periodic sample, Bloch block by Bloch block.

    Overdamped: :math:`\mathbf u(\mathbf q, t) = V e^{-\Lambda t/\gamma} W^\dagger
    \mathbf u(\mathbf q, 0)` with the eigenvalues Λ, right V and biorthonormal left W
    eigenvectors of :func:`oddbands.spectrum` (cell gauge) at each wavevector the box
    allows, :math:`\mathbf u(\mathbf q) = \sum_{\mathbf R}\mathbf u(\mathbf R)e^{-i\mathbf q
    \cdot\mathbf R}`. Where :math:`V\Lambda W^\dagger` reproduces D(q) worse than
    ``EIG_RTOL``, or :math:`W^\dagger V \neq 1` (near an exceptional point, or a degenerate
    eigenbasis), that block uses ``scipy.linalg.expm`` instead.
    With ``method`` (``"rk2"``/``"rk4"``) and ``dt``, :math:`e^{-\lambda t/\gamma}` is
    replaced by :math:`G(\lambda h/\gamma)^{t/h}`: the exact result of the discrete scheme.
    With ``mass``, each block is :math:`\exp` of :math:`\begin{pmatrix}0&1\\-D/m&-\gamma/m
    \end{pmatrix}` (or its scheme polynomial).

    Parameters
    ----------
    sample : Sample
        Fully periodic.
    u0 : array_like, shape (N, 2)
    times : array_like, shape (T,)
        Non-negative; multiples of ``dt`` when ``method`` is given.

    Returns
    -------
    xarray.Dataset
        Like :func:`run`: ``u`` (time, site, xy) (and ``v`` with mass); attr
        ``expm_blocks`` counts the blocks that needed the matrix exponential.
    """
    if not sample.fully_periodic:
        raise SampleError("the exact propagator needs a fully periodic sample")
    gamma = _positive(gamma, "gamma")
    if mass is not None:
        mass = _positive(mass, "mass")
    u0 = _check_displacement(sample, u0, "u0")
    bond_constants(sample, params)
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if times.ndim != 1 or not np.all(np.isfinite(times)) or np.any(times < 0):
        raise ValueError("times must be a 1-D array of finite non-negative numbers")
    if method is not None:
        _check_method(method)
        dt = _positive(dt, "dt")
        n = np.round(times / dt)
        if np.any(np.abs(n * dt - times) > 1e-9 * np.maximum(times, dt)):
            raise ValueError("with a method, times must be whole numbers of steps dt")
    lat = sample.lattice
    m = lat.dim
    _, q = allowed_wavevectors(sample)
    Phi = _phases(sample, q)  # (Nq, Nc)
    Nc = Phi.shape[1]
    uhat = Phi @ u0.reshape(Nc, m)  # (Nq, m)
    Dq = numeric_dynamical_matrix(lat)(q, **params)
    out_u = np.empty((len(times), Nc, m), dtype=complex)
    out_v = np.empty_like(out_u) if mass is not None else None
    expm_blocks = 0
    if mass is None:
        ds = spectrum(lat, q, vectors=True, gauge="cell", **params)
        lam, V, W = ds.eigenvalue.values, ds.right.values, ds.left.values
        recon = np.einsum("kij,kj,klj->kil", V, lam, W.conj())
        scale = np.maximum(np.abs(Dq).max(axis=(1, 2)), 1e-300)
        bad = np.abs(recon - Dq).max(axis=(1, 2)) > EIG_RTOL * scale
        # and where W^H V = 1 fails (a defective or degenerate eigenbasis; e.g. the two
        # translations at Γ when the eigensolver returns them parallel)
        bior = np.einsum("kji,kjl->kil", W.conj(), V) - np.eye(m)
        bad |= np.abs(bior).max(axis=(1, 2)) > EIG_RTOL
        expm_blocks = int(bad.sum())
        c = np.einsum("kji,kj->ki", W.conj(), uhat)  # mode amplitudes W^H u
        for it, t in enumerate(times):
            if method is None:
                f = np.exp(-lam * t / gamma)
            else:
                f = amplification_factor(lam * dt / gamma, method) ** int(round(t / dt))
            out_u[it] = np.einsum("kij,kj->ki", V, f * c)
            for kq in np.flatnonzero(bad):
                out_u[it, kq] = _block_propagator(-Dq[kq] / gamma, t, dt, method) @ uhat[kq]
        out_u = np.einsum("kc,tki->tci", Phi.conj(), out_u) / Nc
    else:
        v0 = np.zeros_like(u0) if v0 is None else _check_displacement(sample, v0, "v0")
        vhat = Phi @ v0.reshape(Nc, m)
        I, Z = np.eye(m), np.zeros((m, m))
        for kq in range(len(q)):
            A = np.block([[Z, I], [-Dq[kq] / mass, -gamma / mass * I]])
            y = np.concatenate([uhat[kq], vhat[kq]])
            for it, t in enumerate(times):
                yt = _block_propagator(A, t, dt, method) @ y
                out_u[it, kq], out_v[it, kq] = yt[:m], yt[m:]
        expm_blocks = len(q)
        out_u = np.einsum("kc,tki->tci", Phi.conj(), out_u) / Nc
        out_v = np.einsum("kc,tki->tci", Phi.conj(), out_v) / Nc
    N = sample.n_particles
    imag = max(float(np.abs(out_u.imag).max()), float(np.abs(out_v.imag).max()) if out_v is not None else 0.0)
    size = max(float(np.abs(out_u.real).max()), 1e-300)
    if imag > 1e-8 * size:  # a real field has Hermitian Bloch components
        raise RuntimeError(f"exact propagation lost reality: imaginary part {imag:.3g} of {size:.3g}")
    data = {"u": (("time", "site", "xy"), out_u.real.reshape(len(times), N, 2), {"long_name": "displacement"})}
    if out_v is not None:
        data["v"] = (("time", "site", "xy"), out_v.real.reshape(len(times), N, 2), {"long_name": "velocity"})
    coords = _coords(sample)
    coords["time"] = times
    attrs = _attrs(sample, params, law="linear", method="exact" if method is None else f"exact-{method}",
                   gamma=gamma, dynamics="overdamped" if mass is None else "inertial", expm_blocks=expm_blocks)
    if method is not None:
        attrs["dt"] = dt
    if mass is not None:
        attrs["mass"] = mass
    return xr.Dataset(data, coords=coords, attrs=attrs)


# ----------------------------------------------------------------------------------------
# plane waves
# ----------------------------------------------------------------------------------------
def _semi_major(v):
    r"""Largest semi-axis of the ellipses :math:`\mathrm{Re}(\mathbf v_s e^{i\phi})`, per site: (..., n_sites)."""
    v = np.asarray(v).reshape(-1, 2)
    return np.sqrt(0.5 * (np.sum(np.abs(v) ** 2, axis=-1) + np.abs(np.sum(v * v, axis=-1))))


def plane_wave(sample: Sample, q_index, band, amplitude, *, gamma=1.0, **params) -> xr.Dataset:
    r"""A real plane-wave initial condition carrying one mode of D(q), and its projector.

    The displacement is :math:`\mathbf u_p = \mathrm{Re}[c\,\mathbf v_{s(p)}e^{i\mathbf q
    \cdot\mathbf R_p}]`, with :math:`\mathbf v` the unit-norm right eigenvector of band
    ``band`` of :math:`D(\mathbf q)` (cell gauge, ``conventions`` item 5) and :math:`c>0`
    fixed by ``amplitude``: **the largest semi-axis of the polarisation ellipses**
    :math:`\mathrm{Re}[c\,\mathbf v_s e^{i\phi}]` over the basis sites, i.e. the largest
    displacement any particle reaches during one period of the linear wave, in the
    lattice's length unit (the lattice spacing for :func:`~oddbands.triangular`).

    The mode amplitude of any state is :math:`a = \sum_p \tfrac{2}{N_c}\,\mathbf
    w_{s(p)}^\dagger\mathbf u_p e^{-i\mathbf q\cdot\mathbf R_p}` with the *left*
    eigenvector :math:`\mathbf w` (:math:`\mathbf w^\dagger\mathbf v = 1`; D is not
    normal, so the right one would mix in the other bands); :math:`a(0) = c`.

    Raises
    ------
    SampleError
        The sample is not periodic, ``q_index`` is not a pair of integers, or
        :math:`2\mathbf q` is a reciprocal lattice vector (then :math:`-\mathbf q \equiv
        \mathbf q` and a real field cannot carry one complex mode alone).

    Returns
    -------
    xarray.Dataset
        ``u`` (site, xy) real, ``projector`` (site, xy) complex; scalars ``eigenvalue``,
        ``omega``, ``qx``, ``qy``, ``c``.
    """
    q = wavevector(sample, q_index)
    lat = sample.lattice
    amplitude = _positive(amplitude, "amplitude")
    if isinstance(band, bool) or not isinstance(band, (int, np.integer)) or not 0 <= band < lat.dim:
        raise SampleError(f"band must be an integer in [0, {lat.dim}), got {band!r}")
    kappa = lat.float_vectors() @ q / np.pi  # 2 q·a_j / 2π
    if np.allclose(kappa, np.round(kappa), atol=1e-9):
        raise SampleError(f"q_index {tuple(q_index)} gives 2q in the reciprocal lattice (q ≡ -q): "
                          "a real displacement cannot carry a single complex mode there")
    bond_constants(sample, params)
    ds = spectrum(lat, q[None, :], vectors=True, gauge="cell", gamma=gamma, **params)
    lam = complex(ds.eigenvalue.values[0, band])
    v = ds.right.values[0, :, band]
    w = ds.left.values[0, :, band]
    c = amplitude / float(_semi_major(v).max())
    R = sample.cell_index @ lat.float_vectors()
    phase = conventions.bloch_phase(q, R)
    u = (c * v.reshape(-1, 2)[sample.basis] * phase[:, None]).real
    proj = (2.0 / sample.n_cells) * np.conj(w.reshape(-1, 2))[sample.basis] * np.conj(phase)[:, None]
    coords = _coords(sample)
    out = xr.Dataset(
        {"u": (("site", "xy"), u, {"long_name": "initial displacement Re[c v e^{iq·R}]"}),
         "projector": (("site", "xy"), proj, {"long_name": "mode amplitude a = sum projector * u"}),
         "eigenvalue": ((), lam), "omega": ((), complex(conventions.omega_from_eigenvalue(lam, gamma))),
         "c": ((), c)},
        coords={**coords, "qx": float(q[0]), "qy": float(q[1]), "band": int(band),
                "m1": int(q_index[0]), "m2": int(q_index[1])},
        attrs=_attrs(sample, params, gamma=gamma, amplitude=amplitude,
                     amplitude_definition="largest semi-axis of the polarisation ellipses of the linear mode"),
    )
    return out


def _fit_frequency(t, a):
    r"""ω from :math:`\ln a(t) = \ln a_0 - i\omega t` by least squares (unwrapped phase, log modulus)."""
    if np.any(a == 0) or not np.all(np.isfinite(a)):
        raise RuntimeError("mode amplitude vanished or became non-finite; no frequency to measure")
    phase = np.unwrap(np.angle(a))
    slope_phase = np.polyfit(t, phase, 1)[0]
    slope_log = np.polyfit(t, np.log(np.abs(a)), 1)[0]
    return complex(-slope_phase, slope_log)


def plane_wave_frequency(lattice, cells, q_index, band, dt, t_final, amplitude, law="linear", *,
                         method="rk2", gamma=1.0, cell="primitive", progress="auto", **params) -> xr.Dataset:
    r"""Measure the complex frequency of a plane wave on a periodic sample and predict it twice.

    A :func:`plane_wave` of band ``band`` at :math:`\mathbf q = m_1\mathbf B_1 + m_2\mathbf
    B_2` (``q_index``) is evolved by :func:`run`; after every step its mode amplitude
    :math:`a(t)` is read with the left eigenvector, and ω is the least-squares slope of
    :math:`\ln a = \ln a_0 - i\omega t` (:math:`\mathrm{Re}\,\omega` from the unwrapped
    phase, :math:`\mathrm{Im}\,\omega` from :math:`\ln|a|`). Predictions:

    * ``predicted_continuous``: :math:`\omega = -i\lambda/\gamma`, λ from :func:`oddbands.spectrum`;
    * ``predicted_rk2`` / ``predicted_rk4``: :math:`\omega_h = i\ln G(\lambda h/\gamma)/h`,
      what the scheme does to that mode exactly (:func:`discrete_frequency`).

    For the linear law the measured value equals the prediction of the scheme used to
    round-off; the nonlinear law shifts it by :math:`O(\text{amplitude}^2)`.

    Supplementary Movie 2 is ``plane_wave_frequency(triangular(), (30, 30), (0, -1), 1,
    0.005, 100, 0.2, "nonlinear", k=0, ko=1)``: a 30 x 30 torus of primitive cells
    (:math:`\mathbf q = -\mathbf b_2/30`, along :math:`-\hat y`, the longest wave the
    box allows in that direction; band 1 has :math:`\mathrm{Re}\,\omega > 0`, so its
    phase moves along :math:`-\hat y`). "Amplitude 0.2" is read as in :func:`plane_wave`:
    the largest displacement of any particle, 0.2 lattice spacings (here the x
    semi-axis; the ellipse is 0.2 x 0.115). With k = 0, D = k^o ε A(q) has eigenvalues
    :math:`\pm i k^o\sqrt{\det A}`: the linear wave neither grows nor decays, and RK2
    multiplies it by :math:`|G_2| = (1 + \theta^4/4)^{1/2} > 1` per step.

    Parameters
    ----------
    lattice : Lattice
    cells : pair of int
    q_index : pair of int
    band : int
        Band index in the order of ``conventions`` item 5.
    dt, t_final : float
    amplitude : float
        See :func:`plane_wave`.
    law : {"linear", "nonlinear"}
    method : {"rk2", "rk4"}
    gamma : float
    cell : {"primitive", "rectangular"}
    **params : float

    Returns
    -------
    xarray.Dataset
        Complex scalars ``measured``, ``predicted_continuous``, ``predicted_rk2``,
        ``predicted_rk4``, ``error_continuous`` (measured − continuous), ``error_discrete``
        (measured − the prediction of ``method``), real ``relative_error_continuous``;
        the time series ``mode`` (obs_time); coords ``qx``, ``qy``, ``band``; attrs.

    Examples
    --------
    >>> import oddbands as ob
    >>> from oddbands.dynamics import plane_wave_frequency
    >>> r = plane_wave_frequency(ob.triangular(), (6, 6), (0, -1), 1, 0.05, 5.0, 0.1, k=0.0, ko=1.0)
    >>> bool(abs(complex(r.error_discrete)) < 1e-12), bool(complex(r.measured).real > 0)
    (True, True)
    """
    _check_method(method)
    sample = finite_sample(lattice, cells, periodic=True, cell=cell)
    pw = plane_wave(sample, q_index, band, amplitude, gamma=gamma, **params)
    lam = complex(pw.eigenvalue)
    dt, n_steps = _steps(dt, t_final, None)
    omega = complex(pw.omega)
    if abs(omega.real) * dt >= np.pi / 2:
        raise ValueError(f"|Re ω| dt = {abs(omega.real) * dt:.3g}: the phase per step is too large to unwrap")
    res = run(sample, pw.u.values, dt=dt, n_steps=n_steps, law=law, method=method, gamma=gamma,
              record_every=n_steps, observe={"mode": pw.projector.values}, progress=progress, **params)
    a = res["mode"].values
    t = res.obs_time.values
    measured = _fit_frequency(t, a)
    pred = {m_: complex(discrete_frequency(lam, dt, m_, gamma)) for m_ in METHODS}
    err_c = measured - omega
    err_d = measured - pred[method]
    data = {
        "measured": ((), measured, {"long_name": "measured ω (fit of ln a = ln a0 - iωt)"}),
        "predicted_continuous": ((), omega, {"long_name": "ω = -iλ/γ from the spectrum"}),
        "predicted_rk2": ((), pred["rk2"], {"long_name": "ω_h = i ln(1 - z + z²/2)/dt, z = λ dt/γ"}),
        "predicted_rk4": ((), pred["rk4"], {"long_name": "ω_h = i ln G4(z)/dt"}),
        "error_continuous": ((), err_c),
        "error_discrete": ((), err_d, {"long_name": f"measured - predicted_{method}"}),
        "relative_error_continuous": ((), abs(err_c) / abs(omega) if omega != 0 else abs(err_c)),
        "rk2_growth_per_step": ((), float(abs(amplification_factor(lam * dt / gamma, "rk2")))),
        "eigenvalue": ((), lam),
        "mode": ("obs_time", a, {"long_name": "mode amplitude a(t) (left-eigenvector projection)"}),
    }
    attrs = dict(res.attrs)
    attrs.update(amplitude=float(amplitude), amplitude_definition=pw.attrs["amplitude_definition"],
                 t_final=n_steps * dt, q_index=json.dumps([int(x) for x in q_index]))
    return xr.Dataset(data, coords={"obs_time": t, "qx": float(pw.qx), "qy": float(pw.qy), "band": int(band)},
                      attrs=attrs)


# ----------------------------------------------------------------------------------------
# stability of a sample
# ----------------------------------------------------------------------------------------
def _label(lattice, q):
    """Name of the high-symmetry point that q is (modulo the reciprocal lattice), or ''."""
    try:
        pts = high_symmetry_points(lattice)
    except ValueError:
        pts = {"G": (0.0, 0.0)}
    a = lattice.float_vectors()
    for name, p in pts.items():
        k = a @ (np.asarray(q) - np.asarray(p)) / (2 * np.pi)
        if np.allclose(k, np.round(k), atol=1e-7):
            return name
    return ""


def _growth(lam, gamma, mass):
    """Largest Re s of modes ∝ e^{st} for eigenvalues λ of D (overdamped or inertial)."""
    lam = np.asarray(lam, dtype=complex)
    if mass is None:
        return (-lam / gamma).real
    root = np.sqrt(gamma**2 - 4 * mass * lam)
    return np.maximum(((-gamma + root) / (2 * mass)).real, ((-gamma - root) / (2 * mass)).real)


def linear_stability(sample: Sample, *, gamma=1.0, mass=None, dt=None, method=None, clamped=None,
                     **params) -> xr.Dataset:
    r"""Least-stable linear mode of a sample, and whether a time step amplifies.

    Periodic samples: the spectrum of D(q) at every wavevector the box allows (exact for
    the sample). Open samples: the dense spectrum of the sparse D (clamped particles
    removed) up to ``DENSE_LIMIT`` degrees of freedom; above, sparse shift-invert
    searches at :math:`\sigma = -f\,\overline{|D_{ii}|}` for :math:`f` in
    ``SHIFT_FRACTIONS`` (complete only inside the disks reported in ``source``, i.e. for
    growth rates up to about :math:`2|\sigma|`; edge modes included) together with the
    infinite lattice (:func:`oddbands.stability`).

    Returns
    -------
    xarray.Dataset
        Scalars ``min_re`` (smallest Re λ, excluding the rigid zero modes),
        ``growth_rate`` (largest Re s of :math:`e^{st}`, overdamped :math:`-\mathrm{Re}\,
        \lambda/\gamma`), ``stable``, ``eigenvalue``; for periodic samples ``qx``, ``qy``,
        ``band``, ``label`` (high-symmetry name or ''); with ``dt``/``method``,
        ``max_amplification`` :math:`\max|G(\lambda h/\gamma)|` (overdamped only). attr
        ``summary`` is a sentence for messages.
    """
    gamma = _positive(gamma, "gamma")
    bond_constants(sample, params)
    lat = sample.lattice
    info = {}
    if sample.fully_periodic:
        m, q = allowed_wavevectors(sample)
        ds = spectrum(lat, q, **params)
        lam = ds.eigenvalue.values  # (Nq, bands)
        at_gamma = np.all(m == 0, axis=-1)
        # the two translations at Γ are exact zeros; exclude them, keep the rest of Γ
        lam_g = lam.copy()
        if at_gamma.any():
            kq = np.flatnonzero(at_gamma)[0]
            small = np.argsort(np.abs(lam[kq]))[:2]
            lam_g[kq, small] = np.inf
        excluded = np.isinf(lam_g.real)
        growth = np.where(excluded, -np.inf, _growth(np.where(excluded, 0, lam_g), gamma, mass))
        kq, band = np.unravel_index(int(np.argmax(growth)), growth.shape)
        worst = lam[kq, band]
        info.update(qx=float(q[kq, 0]), qy=float(q[kq, 1]), band=int(band), label=_label(lat, q[kq]),
                    m1=int(m[kq, 0]), m2=int(m[kq, 1]))
        source = "Bloch spectrum of the periodic sample"
        all_lam = lam[np.isfinite(lam_g.real)]
        scale = float(np.abs(lam).max())
    elif sample.dim <= DENSE_LIMIT:
        D = force_matrix(sample, **params)
        free, _ = _mask(sample, clamped)
        keep = np.flatnonzero(free)
        Dd = D.toarray()[np.ix_(keep, keep)]
        lam = sla.eigvals(Dd)
        scale = float(np.abs(lam).max())
        n_rigid = 0 if len(keep) < sample.dim else (2 if any(sample.periodic) else 3)
        order = np.argsort(np.abs(lam))
        rest = lam[order[n_rigid:]]
        growth = _growth(rest, gamma, mass)
        worst = rest[int(np.argmax(growth))]
        all_lam = rest
        source = f"dense spectrum of the {'clamped ' if len(keep) < sample.dim else ''}sample"
    else:
        # Too large for a dense solve: shift-invert searches of the sample's own sparse D
        # at a few shifts σ on the negative real axis (each returns every eigenvalue in
        # the disk |λ - σ| < r, r the distance of the farthest one returned; the rigid
        # zeros sit on the rim), plus the infinite lattice for the bulk.
        D = force_matrix(sample, **params)
        free, _ = _mask(sample, clamped)
        keep = np.flatnonzero(free)
        A = D[keep][:, keep].tocsc()
        diag = float(np.abs(A.diagonal()).mean())
        found, disks = [], []
        for frac in SHIFT_FRACTIONS:
            sigma = -frac * diag
            try:
                lam_s = spla.eigs(A, k=8, sigma=sigma, which="LM", return_eigenvectors=False, tol=1e-10)
            except (spla.ArpackNoConvergence, spla.ArpackError, RuntimeError):
                continue
            found.append(lam_s)
            disks.append(f"|λ + {-sigma:.3g}| < {float(np.abs(lam_s - sigma).max()):.3g}")
        found = np.concatenate(found) if found else np.zeros(0, dtype=complex)
        nonzero = found[np.abs(found) > 1e-9 * diag]
        st = stability(lat, **params)
        f = numeric_dynamical_matrix(lat)
        qv = np.array([float(st.qx), float(st.qy)])
        lam_q = eig_sorted(f(qv, **params))
        bulk = lam_q[int(np.argmin(lam_q.real))]
        scale = float(st.max_abs)
        search = (f"shift-invert search of the sample's D, complete within {' and '.join(disks)}"
                  if disks else "shift-invert search failed")
        cand = nonzero[np.argmax(_growth(nonzero, gamma, mass))] if nonzero.size else None
        if cand is not None and _growth(cand, gamma, mass) > _growth(bulk, gamma, mass) and _growth(cand, gamma, mass) > 0:
            worst = cand
            source = f"{search} (a mode of the finite sample: edges included)"
        else:
            worst = bulk
            info.update(qx=float(qv[0]), qy=float(qv[1]), band=int(st.band), label=_label(lat, qv))
            source = f"infinite lattice (oddbands.stability) and {search}"
        all_lam = np.concatenate([nonzero, [bulk]])
    rate = float(_growth(worst, gamma, mass))
    stable = bool(rate <= 1e-10 * max(scale, 1e-300) / gamma)
    out = {"min_re": float(np.min(np.asarray(all_lam).real)), "growth_rate": rate, "stable": stable,
           "eigenvalue": complex(worst)}
    out.update(info)
    where = ""
    if "qx" in info:
        lab = f" (the {info['label']} point)" if info["label"] else ""
        where = f" at q = ({info['qx']:.6g}, {info['qy']:.6g}){lab}, band {info['band']}"
    if stable:
        smallest = out["min_re"] if abs(out["min_re"]) > 1e-10 * max(scale, 1e-300) else 0.0
        summary = (f"Linear spectrum ({source}): stable, no mode with Re λ < 0 "
                   f"(smallest Re λ {smallest:.3g}, rigid zero modes excluded).")
    else:
        summary = (f"Linear spectrum ({source}): UNSTABLE, fastest-growing mode{where} λ = {complex(worst):.6g}, "
                   f"predicted growth rate {rate:.4g} per unit time.")
    if mass is not None:
        # inertial runs: name the exponent of m s² + γ s + λ = 0 (conventions item 10), and
        # the criterion, which is not Re λ < 0 (γ² Re λ < m (Im λ)² grows, oddbands.inertia)
        s_worst = conventions.inertial_exponents(worst, mass, gamma)
        s_worst = complex(s_worst[int(np.argmax(s_worst.real))])
        if stable:
            summary = (f"Linear spectrum ({source}), inertial (m = {mass:g}, γ = {gamma:g}): stable, every mode "
                       f"has Re s <= 0 (largest Re s {rate:.3g}, rigid zero modes excluded).")
        else:
            summary = summary[:-1] + f": inertial mode e^(st) with s = {s_worst:.6g} (m = {mass:g}, γ = {gamma:g})."
    if dt is not None and method is not None and mass is None:
        G = np.abs(amplification_factor(np.asarray(all_lam) * dt / gamma, method))
        out["max_amplification"] = float(G.max())
        if stable and G.max() > 1 + 1e-6:
            summary += (f" The {method} step amplifies by up to |G| = {G.max():.6g} per step at dt = {dt}:"
                        " a numerical instability, reduce dt.")
        elif stable:
            summary += " No linear instability: the growth is nonlinear."
    attrs = _attrs(sample, params, source=source, summary=summary, gamma=gamma)
    return xr.Dataset({k: ((), v) for k, v in out.items()}, attrs=attrs)


# ----------------------------------------------------------------------------------------
# statics: linear response, strain fits, uniaxial compression
# ----------------------------------------------------------------------------------------
def _rigid_modes(sample):
    """Columns: translations, and the rotation if no direction is periodic; (2N, 2 or 3)."""
    N = sample.n_particles
    cols = []
    for i in range(2):
        t = np.zeros((N, 2))
        t[:, i] = 1.0
        cols.append(t.ravel())
    if not any(sample.periodic):
        r = sample.positions - sample.positions.mean(axis=0)
        cols.append(np.stack([-r[:, 1], r[:, 0]], axis=-1).ravel())  # counter-clockwise rotation
    return np.stack(cols, axis=-1)


def static_response(sample: Sample, force, *, clamped=None, gamma=1.0, **params) -> xr.Dataset:
    r"""Long-time state of the linear law under a constant force: :math:`D\mathbf u = \mathbf f - \gamma\dot{\mathbf u}_{\rm rigid}`.

    With clamped particles (held at zero) this is the sparse direct solve of the free
    block, :math:`D_{ff}\mathbf u_f = \mathbf f_f`. A free sample has rigid modes R
    (translations; rotation too when no direction is periodic) in the kernel of D, but
    odd springs exert torques, so the left kernel of D is *not* R and :math:`\mathbf f`
    need not be balanced: the exact long-time solution of :math:`\gamma\dot{\mathbf u} =
    -D\mathbf u + \mathbf f` (when the sample is linearly stable) is a static deformation
    plus a uniform rigid drift, :math:`\mathbf u(t) \to \mathbf u_s + R\mathbf c\,t/\gamma`,

    .. math:: D\mathbf u_s + R\mathbf c = \mathbf f,\qquad R^T\mathbf u_s = 0

    (no mean translation or rotation). It is solved with one sparse LU of D with as many
    degrees of freedom pinned as there are rigid modes; the pinned rows then fix
    :math:`\mathbf c`. This is the static answer; it says nothing about stability (see
    :func:`linear_stability`).

    Returns
    -------
    xarray.Dataset
        ``u`` (site, xy) the static deformation; ``velocity`` (xy) and
        ``angular_velocity`` (counter-clockwise, about the centroid) of the rigid drift;
        ``residual`` :math:`\|D\mathbf u_s + R\mathbf c - \mathbf f\|/\|\mathbf f\|`.

    Raises
    ------
    SampleError
        The sample has zero modes beyond the rigid ones (a floppy sample): no unique
        static state.
    """
    gamma = _positive(gamma, "gamma")
    f = _external(sample, force)
    D = force_matrix(sample, **params)
    free, cl = _mask(sample, clamped)
    n = sample.dim
    R = np.zeros((n, 0)) if cl.size else _rigid_modes(sample)
    if cl.size:
        pinned = np.zeros(0, dtype=np.int64)
        keep = np.flatnonzero(free)
    else:
        # Pin as many degrees of freedom as there are rigid modes, so that the free block
        # D_FF is regular and sparse (a dense border would fill the LU in): both
        # components of particle 0 and, against the rotation, the component of the
        # particle farthest from it that the rotation moves most.
        pinned = [0, 1]
        if R.shape[1] == 3:
            r = sample.positions - sample.positions[0]
            far = int(np.argmax(np.hypot(r[:, 0], r[:, 1])))
            rot = np.array([-r[far, 1], r[far, 0]])
            pinned.append(2 * far + int(np.argmax(np.abs(rot))))
        pinned = np.array(pinned)
        keep = np.setdiff1d(np.arange(n), pinned)
    A = D[keep][:, keep].tocsc()
    try:
        lu = spla.splu(A)
        X = lu.solve(np.column_stack([f[keep], R[keep]]))
    except RuntimeError as exc:
        raise SampleError(f"the static problem is singular ({exc}): the sample has zero modes beyond "
                          "the rigid ones (floppy), so no unique static state") from None
    u = np.zeros(n)
    coef = np.zeros(R.shape[1])
    if R.shape[1]:
        # D u + R c = f on the pinned rows too fixes the drift c (3x3 or 2x2)
        DPF = D[pinned][:, keep]
        lhs = R[pinned] - DPF @ X[:, 1:]
        coef = np.linalg.solve(lhs, f[pinned] - DPF @ X[:, 0])
        u[keep] = X[:, 0] - X[:, 1:] @ coef
        u -= R @ np.linalg.solve(R.T @ R, R.T @ u)  # no mean rigid motion (D R = 0)
        resid_vec = D @ u + R @ coef - f
    else:
        u[keep] = X[:, 0]
        resid_vec = (D @ u - f)[keep]
    c = np.zeros(3)
    c[:len(coef)] = coef
    fn = float(np.linalg.norm(f)) or 1.0
    residual = float(np.linalg.norm(resid_vec)) / fn
    if not np.all(np.isfinite(u)) or residual > 1e-6:
        raise SampleError(f"the static solve is ill-conditioned (relative residual {residual:.3g}): the sample "
                          "is (nearly) floppy")
    coords = _coords(sample)
    coords["xy"] = ["x", "y"]
    return xr.Dataset(
        {"u": (("site", "xy"), u.reshape(-1, 2), {"long_name": "static displacement (no mean rigid motion)"}),
         "velocity": ("xy", c[:2] / gamma, {"long_name": "rigid drift velocity"}),
         "angular_velocity": ((), c[2] / gamma, {"long_name": "rigid drift angular velocity (ccw)"}),
         "residual": ((), residual)},
        coords=coords,
        attrs=_attrs(sample, params, law="linear", equation="D u_s + R c = f, R^T u_s = 0", gamma=gamma),
    )


def fit_strain(sample: Sample, u, *, bulk=0.25) -> xr.DataArray:
    r"""Displacement gradient :math:`G_{mn} = \partial_m u_n` by least squares on bulk particles.

    Fits :math:`\mathbf u_p = \mathbf w_{s(p)} + \mathbf r_p\cdot G` with one offset
    :math:`\mathbf w_s` per basis site (the sublattice relaxation of Cauchy–Born) over the
    particles whose fractional position along each open direction is within
    ``[bulk, 1 - bulk]`` of the sample's extent (all particles along periodic directions).

    Returns
    -------
    xarray.DataArray, shape (2, 2), dims ("m", "n")
        ``conventions`` item 6 index order: ``G.sel(m="y", n="x")`` is :math:`\partial_y u_x`.
        attrs: ``n_fit`` particles, ``rms_residual``.
    """
    u = _check_displacement(sample, u, "u")
    if not (isinstance(bulk, (int, float)) and 0 <= bulk < 0.5):
        raise ValueError(f"bulk must be in [0, 0.5), got {bulk!r}")
    frac = sample.positions @ np.linalg.inv(sample.box)
    sel = np.ones(sample.n_particles, dtype=bool)
    for j in range(2):
        if not sample.periodic[j]:
            lo, hi = frac[:, j].min(), frac[:, j].max()
            s = (frac[:, j] - lo) / (hi - lo)
            sel &= (s >= bulk - 1e-12) & (s <= 1 - bulk + 1e-12)
    ns = sample.lattice.n_sites
    X = np.zeros((int(sel.sum()), ns + 2))
    X[np.arange(len(X)), sample.basis[sel]] = 1.0
    r = sample.positions[sel]
    X[:, ns:] = r - r.mean(axis=0)
    if len(X) < ns + 3:
        raise SampleError(f"only {len(X)} particles in the bulk region: too few to fit a strain")
    beta, *_ = np.linalg.lstsq(X, u[sel], rcond=None)
    G = beta[ns:]  # rows m (gradient direction), columns n (component)
    rms = float(np.sqrt(np.mean((X @ beta - u[sel]) ** 2)))
    return xr.DataArray(G, dims=("m", "n"), coords={"m": ["x", "y"], "n": ["x", "y"]},
                        attrs={"definition": "G_mn = d u_n / d x_m", "n_fit": int(len(X)), "rms_residual": rms,
                               "conventions": conventions.CONVENTIONS_VERSION})


def uniaxial_load(sample: Sample, stress) -> np.ndarray:
    r"""Forces (N, 2) for a uniaxial stress :math:`\sigma_{yy} = p` through the top and bottom rows.

    The traction on a boundary of outward normal :math:`\hat n` is :math:`n_i\sigma_{ij}`
    (``conventions`` item 6), so the top row gets :math:`+p\,W` in y in total and the
    bottom row :math:`-p\,W`, shared equally, with :math:`W = |\mathbf L_1|` the width.
    :math:`p < 0` compresses.
    """
    p = float(stress)
    if not math.isfinite(p):
        raise ValueError(f"stress must be finite, got {stress!r}")
    top, bottom = edge_sites(sample, "top"), edge_sites(sample, "bottom")
    W = float(np.linalg.norm(sample.box[0]))
    f = np.zeros((sample.n_particles, 2))
    f[top, 1] = p * W / len(top)
    f[bottom, 1] = -p * W / len(bottom)
    return f


def _moduli(lattice, params):
    from .moduli import cauchy_born
    from .symbolic import parameter_symbol

    mod = cauchy_born(lattice).moduli
    subs = {parameter_symbol(p): float(v) for p, v in check_parameters(lattice, params).items()}
    return {k: float(mod[k].subs(subs)) for k in ("B", "mu", "A", "Ko")}


def uniaxial_compression(lattice, cells, *, strain=0.01, stress=None, bulk=0.25, cell="rectangular",
                         relax="static", law="linear", dt=None, t_final=None, progress="auto",
                         check_sample=True, **params) -> xr.Dataset:
    r"""Poisson ratio ν and odd ratio ν^o of an open sample under uniaxial stress (Fig. 2c).

    An open ``cells`` sample with free sides is loaded through its top and bottom rows
    (:func:`uniaxial_load`) with :math:`\sigma_{yy} = p`, by default
    :math:`p = -\epsilon E` with :math:`E` the continuum Young modulus (the paper's
    "pressure εE"); the strain :math:`G_{mn} = \partial_m u_n` of the bulk is fitted
    (:func:`fit_strain`) and, with the symmetric strain :math:`u^s = (G + G^T)/2`,

    .. math:: \nu = -u^s_{xx}/u^s_{yy},\qquad \nu^o = -u^s_{yx}/u^s_{yy},\qquad E = p/u^s_{yy}

    (Methods Eqs. ``Pois``, ``Oddrat``, ``young``). Relaxation: ``"static"`` is the exact
    linear answer (:func:`static_response`: one sparse solve, rigid drift removed);
    ``"rk2"`` integrates :func:`run` (``law``, ``dt``, ``t_final``) from the paper's
    affine initial strain (:math:`u_{yy} = \epsilon`, :math:`u_{xx} = -\nu\epsilon`,
    :math:`u_{yx} = -\nu^o\epsilon` with continuum ν, ν^o, here with ε = p/E).

    The continuum prediction uses the exact Cauchy–Born moduli of ``lattice``
    (:func:`oddbands.continuum.poisson_ratios`, valid for A = 0).

    With ``check_sample`` the finite sample itself is checked too
    (:func:`linear_stability`): free edges can be unstable where the bulk is not (for
    the Fig. 2 honeycomb family the semi-infinite free zigzag edge is, from
    :math:`k^o_1 = 3.90264` (:func:`oddbands.edge_threshold`). The finite sample's own
    spectrum decides, not that threshold: a finite edge need not host the unstable
    q_par = π mode, so e.g. the 60 x 30 sample is still stable at 4.0).

    Raises
    ------
    LinearlyUnstable
        When :func:`oddbands.stability` finds the infinite lattice linearly unstable, or
        (``check_sample``) the open sample is: there is no reachable static state and no
        ratio; the message names the mode.
    """
    from .continuum import poisson_ratios

    st = stability(lattice, **params)
    if not bool(st.stable):
        raise LinearlyUnstable(
            f"{lattice.name} at {json.dumps({p: float(v) for p, v in params.items()})} is linearly unstable: "
            f"min Re λ = {float(st.min_re):.4g} at q = ({float(st.qx):.6g}, {float(st.qy):.6g})"
            f"{' (the ' + _label(lattice, [float(st.qx), float(st.qy)]) + ' point)' if _label(lattice, [float(st.qx), float(st.qy)]) else ''}; "
            "no static state exists, so no Poisson or odd ratio", stability=st)
    mod = _moduli(lattice, params)
    torque_free = abs(mod["A"]) <= 1e-12 * max(abs(mod["B"]), abs(mod["mu"]), 1e-300)
    pred = poisson_ratios(mod["B"], mod["mu"], mod["Ko"]) if torque_free else None
    if stress is None:
        if pred is None:
            raise ValueError("A ≠ 0: no continuum Young modulus to set the stress; give stress=")
        stress = -float(strain) * pred["E"]
    p = float(stress)
    sample = finite_sample(lattice, cells, periodic=False, cell=cell)
    if check_sample:
        ls = linear_stability(sample, **params)
        if not bool(ls.stable):
            raise LinearlyUnstable(
                f"the open {cells[0]} x {cells[1]} sample of {lattice.name} is linearly unstable although the "
                f"infinite lattice is stable: a mode of its free edges grows. {ls.attrs['summary']} "
                "The static solution exists but is never reached; no Poisson or odd ratio", stability=ls)
    f = uniaxial_load(sample, p)
    drift = np.nan
    if relax == "static":
        if law != "linear":
            raise ValueError("relax='static' is the linear answer; use relax='rk2' for the nonlinear law")
        sr = static_response(sample, f, **params)
        u = sr.u.values
        drift = float(sr.angular_velocity)
    elif relax == "rk2":
        if pred is None:
            raise ValueError("the affine initial strain needs the continuum ratios (A = 0)")
        eps = p / pred["E"]
        G0 = np.array([[-pred["nu"] * eps, 0.0], [-pred["nu_odd"] * eps * 2, eps]])  # rows m, cols n
        # u^s_yx = (G_yx + G_xy)/2 with G_xy = 0 (the paper's u_xy = 0): G_yx = 2 u^s_yx
        r = sample.positions - sample.positions.mean(axis=0)
        out = run(sample, r @ G0, dt=dt, t_final=t_final, law=law, method="rk2", force=f,
                  record_every=None, progress=progress, **params)
        u = out.u.values[-1]
    else:
        raise ValueError(f"unknown relax {relax!r}; choose 'static' or 'rk2'")
    G = fit_strain(sample, u, bulk=bulk)
    Gs = 0.5 * (G.values + G.values.T)
    uxx, uyy, uyx = Gs[0, 0], Gs[1, 1], Gs[1, 0]
    data = {
        "nu": ((), -uxx / uyy, {"long_name": "Poisson ratio -u^s_xx/u^s_yy"}),
        "nu_odd": ((), -uyx / uyy, {"long_name": "odd ratio -u^s_yx/u^s_yy"}),
        "E": ((), p / uyy, {"long_name": "Young modulus p/u^s_yy"}),
        "gradient": G,
        "stress": ((), p),
        "angular_velocity": ((), drift, {"long_name": "rigid drift (static relax only)"}),
    }
    for k, v in mod.items():
        data[k] = ((), v)
    if pred is not None:
        data["predicted_nu"] = ((), pred["nu"])
        data["predicted_nu_odd"] = ((), pred["nu_odd"])
        data["predicted_E"] = ((), pred["E"])
    attrs = _attrs(sample, params, relax=relax, law=law, bulk=bulk, torque_free=int(torque_free))
    if relax != "static":
        data.pop("angular_velocity")
    return xr.Dataset(data, attrs=attrs)

