r"""Time stepping of a finite sample: :func:`run`, at a fixed step or to a tolerance.

Equations of motion (``conventions`` items 2 and 4), for displacements :math:`\mathbf u_p`:

* overdamped (the paper's, Methods "Numerics"): :math:`\gamma\,\dot{\mathbf u} =
  \mathbf F(\mathbf u) + \mathbf f`;
* inertial: :math:`m\,\ddot{\mathbf u} + \gamma\,\dot{\mathbf u} = \mathbf F(\mathbf u) +
  \mathbf f`,

with :math:`\mathbf F` the nonlinear pair law or its linearisation :math:`-D\mathbf u`
(:mod:`oddbands.forces`), :math:`\mathbf f` a constant external force and clamped particles
held at their initial displacement. The schemes are in :mod:`oddbands.dynamics.schemes`;
the right-hand side is :mod:`oddbands.dynamics.system`; the tolerance-driven run is
:mod:`oddbands.dynamics.adaptive`. A blow-up is reported through a diagnosis hook
(default :func:`oddbands.dynamics.stability.diagnose_blowup`, the linear spectrum); the
stepper itself knows no stability analysis.
"""
from __future__ import annotations

import json
import math
import time as _time
from dataclasses import dataclass

import numpy as np
import xarray as xr

from .._cache import cached
from ..geometry import SampleError, check_displacement
from ._common import BlowUp, Setup, attrs, coords, positive, positive_int, setup, steps
from .schemes import ADAPTIVE, STEPS, check_method
from .stability import diagnose_blowup

__all__ = ["run", "PROGRESS_AFTER_SECONDS"]

#: ``progress="auto"`` shows a bar when a run is projected to take longer than this (s).
PROGRESS_AFTER_SECONDS = 3.0


@dataclass(frozen=True)
class FixedRun:
    """A fixed-step schedule: step ``dt``, ``n_steps``, snapshot steps, observables, checks."""

    method: str
    dt: float
    n_steps: int
    record_steps: np.ndarray
    observe: np.ndarray | None
    names: tuple
    check_every: int
    progress: object


def run(sample, u0, *, dt=None, t_final=None, n_steps=None, law="linear", method=None,
        gamma=1.0, mass=None, v0=None, force=None, clamped=None, record_every=None,
        observe=None, blowup_threshold=None, check_every=10, progress="auto", rtol=None, atol=None,
        diagnose=diagnose_blowup, **params) -> xr.Dataset:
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
    method : {"rk2", "rk4", "dop853", "dopri5", "krylov", "etdrk4", "etdab5"}
        Fixed step (with ``dt``): ``"rk2"`` (the default) is the Methods midpoint scheme,
        kept to reproduce the paper; ``"rk4"`` the classical scheme.
        To a tolerance (with ``rtol``), the route depends on the law:

        * ``law="linear"``: ``"krylov"`` (the default). The system is affine,
          :math:`\dot y = My + c`, so each step is its exact exponential
          :math:`e^{\tau M}y + \tau\varphi_1(\tau M)c`, computed in a Krylov space of the
          compiled right-hand side (:mod:`oddbands.dynamics.krylov`); the step and the
          dimension follow from the tolerance and the state's own spectral content, not
          from the stability limit :math:`|\lambda|_{max}` of an explicit scheme.
          ``rtol`` targets the *global* error at ``t_final``: the per-step estimates,
          summed into the attr ``error_estimate`` (RMS over components), stay below
          ``atol + rtol max_t rms(y)``. The sum is an estimate, not a bound (local errors
          are not propagated): it bounds only where :math:`\|e^{tM}\| \le 1` (e.g.
          overdamped with :math:`k^o = 0`); with odd constants, inertia or an unstable M
          the true error can exceed it. The gain is largest when the state carries a
          narrow band of the spectrum (eigenmodes, plane waves, long-wave fields: Movie 2
          takes 3 products); a broad-band state (a sharp pulse) takes about half the
          products of DOP853, each dearer (measured 1.6x faster in wall time).
        * ``law="nonlinear"`` on a fully periodic, overdamped, unclamped sample with
          primitive cells: ``"etdrk4"``, Cox & Matthews' exponential RK4
          with the linear part :math:`-D/\gamma` exact, Bloch block by Bloch block
          (:mod:`oddbands.dynamics.exponential`). Its step is fixed for the run and set
          from ``rtol`` by a Richardson pilot (12 evaluations): the modelled *global*
          error at ``t_final``, reported as the attr ``error_estimate`` (RMS), is held
          below a quarter of ``atol + rtol rms(u0)`` (a model, not a bound: measured true
          errors 0.04-2.2 times the estimate, 0.13-0.53 times the tolerance on the tests'
          cases; rtol is a target for the global error, as for any integrator). It is not held to the stability limit of
          an explicit scheme (Movie 2: 192 evaluations at the Methods RK2's final error,
          against ~740 for DOP853), but each evaluation also pays two FFTs of the field
          and the block products, so in time it gains less (see
          ``benchmarks/stepper_report.md``; Movie 2 takes about the time of DOP853).
          The estimate is conservative where the start carries a decaying transient (it
          assumes the first step's error persists). It is the default where its pilot
          predicts it cheaper than DOP853 (fewer evaluations x their cost than DOP853's
          stability-limited count); otherwise DOP853 runs, the pilot's 12 evaluations
          counted and the reason in the attr ``route_choice``. On a linearly unstable
          sample (some block has Re λ = σ > 0 with σ t_f > 0.01) the nonlinear law never
          takes it: the pilot at u0 cannot see the growth (the default runs DOP853 and says
          why; ``method="etdrk4"`` or ``"etdab5"`` is a ValueError).
        * ``method="etdab5"`` (only when asked for) on such a sample with one site per
          cell and equal snapshot intervals: an exponential Adams–Bashforth/Moulton
          predictor–corrector of order 5 over the same blocks, two evaluations per step,
          started by ETDRK4 (:mod:`oddbands.dynamics.etdab`; Movie 2: 124 evaluations, the
          trial's 18 included). Its step is set from a trial step by Milne's device. It is
          not the default because its fixed step is not uniformly stable (measured: a
          6 x 6 torus wave blows up at h = 1 though stable at h = 2; with noise 1e-3 it
          grows at every h >= 0.5); a step whose estimate grows past 100 times the trial's
          stops it and DOP853 restarts (``route_choice`` says so, all evaluations
          counted), but a slowly growing parasitic mode can pass that guard.
        * ``law="nonlinear"`` otherwise (open, clamped or inertial samples; attr
          ``route_choice`` says why), or when asked for: ``"dop853"`` or ``"dopri5"``,
          Hairer's 8(5,3) and the Dormand–Prince 5(4) embedded pairs, compiled
          (:mod:`oddbands.dynamics.adaptive`): each step is chosen so that the *local*
          error estimate stays below ``atol + rtol |y|`` (RMS over components). On
          weakly nonlinear waves these pairs sit at their stability limit (Movie 2:
          709-757 evaluations for any rtol from 1e-3 to 1e-8). The pairs also take the
          linear law.

        Every adaptive run lands exactly on the snapshot times; its attrs record
        ``route``, ``route_choice``, ``rhs_evaluations`` (Krylov: matrix-vector products)
        and the steps.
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
    diagnose : callable or None
        Called as ``diagnose(setup, dt=..., method=...)`` on a blow-up; returns an
        xarray.Dataset with a ``summary`` attr that the message quotes (default: the
        linear spectrum, :func:`oddbands.dynamics.stability.diagnose_blowup`), or None.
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
        measured growth rate and the hook's diagnosis (the least-stable linear mode).
    ParameterError, SampleError, ValueError
        Bad parameters, shapes or step sizes.
    """
    adaptive = rtol is not None or method in ADAPTIVE
    if not adaptive:
        if atol is not None:
            raise ValueError("atol needs rtol (the adaptive run)")
        method = "rk2" if method is None else method
        check_method(method)
        if dt is None:
            raise ValueError("give dt (a fixed-step run) or rtol (an adaptive run)")
        dt, n_steps = steps(dt, t_final, n_steps)
    st = setup(sample, params, law=law, gamma=gamma, mass=mass, force=force, clamped=clamped)
    y0 = initial_state(st, u0, v0)
    threshold = blowup_limit(st, y0, blowup_threshold)
    if adaptive:
        from .adaptive import run_adaptive, schedule

        plan = schedule(st, y0, method=method, rtol=rtol, atol=atol, dt=dt, t_final=t_final, n_steps=n_steps,
                        observe=observe, record_every=record_every)
        return run_adaptive(st, y0, plan, threshold, diagnose)
    plan = _fixed_plan(st, y0, method, dt, n_steps, record_every, observe, check_every, progress)
    return _run_fixed(st, y0, plan, threshold, diagnose)


def initial_state(st: Setup, u0, v0):
    """The state y0: u0 (2N,) overdamped, (u0, v0) (4N,) inertial (clamped velocities zero)."""
    u0 = check_displacement(st.sample, u0, "u0").ravel()
    if st.mass is None:
        if v0 is not None:
            raise ValueError("v0 needs inertial dynamics (give mass)")
        return u0
    v0 = np.zeros(st.sample.dim) if v0 is None else check_displacement(st.sample, v0, "v0").ravel()
    return np.concatenate([u0, v0 * st.free])


def blowup_limit(st: Setup, y0, blowup_threshold):
    """The blow-up threshold: given, or ``max(100 max|u0|, |L1| + |L2|)``."""
    if blowup_threshold is None:
        box = st.sample.box
        size = float(np.linalg.norm(box[0]) + np.linalg.norm(box[1]))
        blowup_threshold = max(100 * float(np.max(np.abs(y0[:st.sample.dim]))), size)
    return positive(blowup_threshold, "blowup_threshold")


def _fixed_plan(st, y0, method, dt, n_steps, record_every, observe, check_every, progress):
    check_every = positive_int(check_every, "check_every")
    if progress not in ("auto", True, False):
        raise ValueError(f"progress must be 'auto', True or False, got {progress!r}")
    every = max(1, n_steps // 100) if record_every is None else positive_int(record_every, "record_every")
    rec = list(range(0, n_steps + 1, every))
    if rec[-1] != n_steps:
        rec.append(n_steps)
    names, P = (), None
    if observe:
        names = tuple(observe)
        _check_observable_names(st, names)
        P = np.zeros((len(names), len(y0)), dtype=complex)
        for i, name in enumerate(names):
            w = np.asarray(observe[name])
            if w.shape != (st.sample.n_particles, 2) or not np.all(np.isfinite(w)):
                raise SampleError(f"observable {name!r} must be finite weights of shape ({st.sample.n_particles}, 2)")
            P[i, :st.sample.dim] = w.ravel()
    return FixedRun(method, dt, n_steps, np.array(rec), P, names, check_every, progress)


def run_attrs(st: Setup, **extra):
    """Attrs of a run's result: the setup's labels plus ``extra``."""
    out = attrs(st.sample, st.values, law=st.law, **extra, gamma=st.gamma, dynamics=st.dynamics,
                equation=st.equation, clamped=json.dumps(st.clamped.tolist()), forced=int(np.any(st.fext != 0)))
    if st.mass is not None:
        out["mass"] = st.mass
    return out


def trajectory(st: Setup, records, times, run_attrs_, obs=None, obs_times=None, names=()):
    """The result Dataset: ``u`` (and ``v``) on (time, site, xy), observables on ``obs_time``."""
    N, n = st.sample.n_particles, st.sample.dim
    T = len(times)
    data = {"u": (("time", "site", "xy"), records[:T, :n].reshape(T, N, 2), {"long_name": "displacement u = x - r"})}
    if st.mass is not None:
        data["v"] = (("time", "site", "xy"), records[:T, n:].reshape(T, N, 2), {"long_name": "velocity"})
    extra = {"time": np.asarray(times, dtype=float)}
    if obs is not None:
        extra["obs_time"] = obs_times
        for j, name in enumerate(names):
            data[name] = ("obs_time", obs[:, j], {"long_name": f"observable {name}: sum W u"})
    try:
        return _direct(st.sample, data, extra, run_attrs_)
    except (AttributeError, TypeError):  # pragma: no cover - an xarray without the direct constructor
        return _public(st.sample, data, extra, run_attrs_)


def _public(sample, data, extra, attrs_):
    """The Dataset through xarray's public constructor (what :func:`_direct` must equal: tested)."""
    c = coords(sample)
    c.update(extra)
    return xr.Dataset(data, coords=c, attrs=attrs_)


class _SiteCoords:
    """The sample's coordinate variables and indexes (site, xy, x0, y0, basis), built once.

    Every result of the sample shares their buffers, so each is made read-only here: a write
    into one result's ``basis`` must raise, not change later results and this cache (x0 and y0
    are views of the sample's read-only positions; the index coordinates are read-only).
    """

    __slots__ = ("variables", "indexes")

    def __init__(self, sample):
        c = xr.Coordinates(coords(sample))
        self.variables, self.indexes = dict(c.variables), dict(c.xindexes)
        for name, v in self.variables.items():
            if name not in self.indexes:
                v.data.setflags(write=False)


@cached(maxsize=16)
def _site_coords(sample):
    """The sample's :class:`_SiteCoords`, keyed by identity (``Sample(eq=False)``): up to 16
    samples are kept alive."""
    return _SiteCoords(sample)


def _check_observable_names(st, names):
    """Refuse an observable named like a variable or coordinate of the result (it would replace
    it, or be replaced: xarray's public constructor raises on the clash)."""
    taken = set(_site_coords(st.sample).variables) | {"u", "time", "obs_time"}
    if st.mass is not None:
        taken.add("v")
    clash = [name for name in names if name in taken]
    if clash:
        raise SampleError(f"observable name {clash[0]!r} is taken by the result's variables and coordinates "
                          f"({', '.join(sorted(taken))}); choose another name")


def _direct(sample, data, extra, attrs_):
    """The Dataset of :func:`_public` without xarray's merge and index building of the sample's
    coordinates (~0.45 of 0.55 ms per run on Movie 2's torus): they are built once per sample, and
    each result gets its own shallow copies (no attrs shared between results; the arrays are the
    sample's read-only ones, as before)."""
    base = _site_coords(sample)
    new = xr.Coordinates(extra)
    variables = {k: xr.Variable(*v) for k, v in data.items()}
    coord_vars = {k: v.copy(deep=False) for k, v in base.variables.items()}
    coord_vars.update(new.variables)
    clash = variables.keys() & coord_vars.keys()
    if clash:  # the public constructor's error: a data variable must not vanish behind a coordinate
        raise ValueError(f"variables {clash!r} are found in both data_vars and coords")
    variables.update(coord_vars)
    indexes = dict(base.indexes)
    indexes.update(new.xindexes)
    dims = {}
    for v in variables.values():
        for d, size in zip(v.dims, v.shape):
            if dims.setdefault(d, size) != size:
                raise ValueError(f"conflicting sizes for dimension {d!r}: {dims[d]} and {size}")
    return xr.Dataset._construct_direct(variables, set(coord_vars), dims, dict(attrs_), indexes)


def growth_rate(history):
    """Exponential growth rate fitted on the last e^6 of growth of the state's 2-norm.

    ``history`` holds (time, largest component, 2-norm) triples.
    """
    t = np.array([h[0] for h in history])
    a = np.array([h[2] for h in history])
    ok = np.isfinite(a) & (a > 0)
    t, a = t[ok], a[ok]
    if len(t) < 2:
        return float("nan")
    la = np.log(a)
    before = np.flatnonzero(la < la[-1] - 6.0)
    start = before[-1] + 1 if len(before) else 0
    if len(t) - start < 2:
        start = len(t) - 2
    return float(np.polyfit(t[start:], la[start:], 1)[0])


def blow_up(st: Setup, history, threshold, what_method, diagnose, partial, step=None, **where):
    """Raise the BlowUp of a run whose last check is ``history[-1]``, quoting the diagnosis."""
    t, amp = history[-1][0], history[-1][1]
    rate = growth_rate(history)
    pred = None
    if diagnose is not None:
        try:
            pred = diagnose(st, **where)
        except (ValueError, RuntimeError, np.linalg.LinAlgError, MemoryError):
            pred = None  # the diagnosis must not hide the blow-up itself
    what = "became non-finite" if not math.isfinite(amp) else f"reached {amp:.3g} > threshold {threshold:.3g}"
    at = f"t = {t:.6g}" if step is None else f"t = {t:.6g} (step {step})"
    msg = (f"blow-up: the largest displacement {what} at {at}; measured growth rate {rate:.4g} per unit "
           f"time (law {st.law!r}, {what_method}).")
    if pred is not None:
        msg += " " + pred.attrs["summary"]
    raise BlowUp(msg, time=t, amplitude=amp, threshold=threshold, growth_rate=rate, predicted=pred, partial=partial)


def image_error(t):
    """The SampleError of a spring whose minimum image became another copy at time t."""
    return SampleError(
        f"at t = {t:.6g} a spring spans half the periodic box: its minimum image is another "
        "copy. The sample is too small for these displacements; use more cells")


class _Progress:
    """A tqdm bar for ``progress=True``, or from ``"auto"`` once a run is projected to be long."""

    def __init__(self, progress, total):
        self.mode, self.total, self.bar, self.shown = progress, total, None, 0
        self.probe = min(20, total)
        self.started = _time.perf_counter()
        if progress is True:
            self.bar = self._make(True)

    def _make(self, demand):
        try:
            from tqdm.auto import tqdm
        except ImportError:
            if demand:
                raise ImportError("progress=True needs tqdm: pip install tqdm") from None
            return None
        return tqdm(total=self.total, unit="step", mininterval=0.5)

    def update(self, n):
        if n == self.probe and self.mode == "auto":
            elapsed = _time.perf_counter() - self.started
            if elapsed / self.probe * self.total > PROGRESS_AFTER_SECONDS:
                self.bar = self._make(False)
        if self.bar is not None and (n - self.shown >= max(1, self.total // 200) or n == self.total):
            self.bar.update(n - self.shown)
            self.shown = n

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _run_fixed(st: Setup, y0, plan: FixedRun, threshold, diagnose):
    """The fixed-step loop: snapshots, per-step observables, blow-up and minimum-image checks."""
    from .system import rhs

    g = rhs(st)
    step, dt, n_u, rec = STEPS[plan.method], plan.dt, st.sample.dim, plan.record_steps
    y = np.array(y0, dtype=float)
    records = np.empty((len(rec), len(y)))
    records[0], ri = y, 1
    obs = None if plan.observe is None else np.empty((plan.n_steps + 1, len(plan.names)), dtype=complex)
    if obs is not None:
        obs[0] = plan.observe @ y
    # (time, largest component, 2-norm): the threshold acts on the first, the growth
    # rate is fitted on the smoother second
    history = [(0.0, float(np.max(np.abs(y[:n_u]))), float(np.linalg.norm(y[:n_u])))]
    labels = run_attrs(st, method=plan.method, dt=dt, n_steps=plan.n_steps)
    bar = _Progress(plan.progress, plan.n_steps)
    for n in range(1, plan.n_steps + 1):
        y = step(g, y, dt)
        if obs is not None:
            obs[n] = plan.observe @ y
        if n % plan.check_every == 0 or n == plan.n_steps:
            history.append((n * dt, float(np.max(np.abs(y[:n_u]))), float(np.linalg.norm(y[:n_u]))))
            if not history[-1][1] <= threshold:  # also catches NaN
                bar.close()
                partial = trajectory(st, records, rec[:ri] * dt, labels) if ri else None
                blow_up(st, history, threshold, f"{plan.method}, dt = {dt}", diagnose, partial, step=n,
                        dt=dt, method=plan.method)
            if g.images_ok is not None and not g.images_ok(y[:n_u]):
                bar.close()
                raise image_error(n * dt)
        if ri < len(rec) and n == rec[ri]:
            records[ri], ri = y, ri + 1
        bar.update(n)
    bar.close()
    obs_times = None if obs is None else np.arange(plan.n_steps + 1) * dt
    return trajectory(st, records, rec * dt, labels, obs, obs_times, plan.names)
