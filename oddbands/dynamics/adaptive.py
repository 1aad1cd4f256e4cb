r"""``run(..., rtol=...)``: a compiled embedded Runge–Kutta pair, the step chosen by the tolerance.

:func:`integrate` runs Hairer's DOP853 (8th order, errors of 5th and 3rd order; the
default) or the Dormand–Prince 5(4) pair (:data:`~oddbands.dynamics.schemes.DOPRI5_TABLEAU`),
both first-same-as-last with local extrapolation, the whole loop compiled over the kernels
of :mod:`oddbands.evaluator.realspace`: per step it costs 12 (6) right-hand sides and a few
passes over the state, nothing else (no Python between stages, unlike
``scipy.integrate.solve_ivp`` with the same coefficients). It stops on blow-up (largest displacement above a threshold, or non-finite) and, for
periodic nonlinear samples, when a spring's minimum image stops being the spring itself.
"""
from __future__ import annotations

import json
import math
import time as _time
from dataclasses import dataclass

import numpy as np

from ..evaluator.realspace import _images_ok, _system, jit
from ._common import Setup, positive
from .schemes import ADAPTIVE, PAIRS, tableau

__all__ = ["AdaptiveRun", "schedule", "run_adaptive", "integrate", "integrate_dopri5", "OK", "BLOWUP", "IMAGE",
           "MAXSTEPS"]

#: status codes of :func:`integrate`
OK, BLOWUP, IMAGE, MAXSTEPS = 0, 1, 2, 3
#: steps (accepted + rejected) after which an adaptive run gives up
MAX_STEPS = 10_000_000
#: memory exponent beta of the PI step-size controller, h_new = h * 0.9 err^-alpha err_old^beta with
#: alpha = 1/(order + 1) - 0.75 beta (the defaults of Hairer's dopri5.f and dop853.f)
PI_BETA = {"dopri5": 0.04, "dop853": 0.0}


@dataclass(frozen=True)
class AdaptiveRun:
    """A tolerance-driven schedule: output times ``t_out`` (t_out[0] = 0), ``rtol``, ``atol``."""

    method: str
    t_out: np.ndarray
    rtol: float
    atol: float
    interval: float
    #: why this route (the default's choice, e.g. why a nonlinear run is not on ETDRK4)
    choice: str = ""
    #: the exponential route's cached objects (:class:`oddbands.dynamics._prepared.Prepared`), built while
    #: choosing it
    operator: object = None


def schedule(st: Setup, y0, *, method, rtol, atol, dt, t_final, n_steps, observe, record_every) -> AdaptiveRun:
    """Validate the arguments of an adaptive run once and fix its output times."""
    method, choice, op = _route(st, method)
    if method not in ADAPTIVE:
        raise ValueError(f"rtol runs use an adaptive method {ADAPTIVE}; {method!r} takes a fixed dt")
    if method == "krylov" and st.law != "linear":
        raise ValueError("method 'krylov' needs law='linear' (an affine system y' = M y + c); the nonlinear law "
                         f"takes an embedded pair {PAIRS}")
    if rtol is None:
        raise ValueError(f"method {method!r} needs rtol")
    rtol = positive(rtol, "rtol")
    if n_steps is not None:
        raise ValueError("an adaptive run takes t_final, not n_steps")
    if t_final is None:
        raise ValueError("an adaptive run needs t_final")
    t_final = positive(t_final, "t_final")
    if observe:
        raise ValueError("observe records after every fixed step: give dt (a fixed-step run), not rtol")
    if record_every is not None:
        raise ValueError("record_every counts fixed steps; with rtol give dt, the snapshot interval")
    interval = t_final / 100 if dt is None else positive(dt, "dt")
    n_out = int(math.floor(t_final / interval * (1 + 1e-12)))
    t_out = np.arange(n_out + 1) * interval
    if t_final - t_out[-1] > 1e-12 * t_final:
        t_out = np.append(t_out, t_final)
    t_out[-1] = t_final
    if method in ("etdrk4", "etdab5"):
        _check_multistep(op, t_out, method)
        why = _growing(st, op, t_final)
        if why is not None and choice == "requested":
            raise ValueError(f"method {method!r}: {why}; use method='dop853' (its step follows the local error)")
        if why is not None:
            method, choice, op = "dop853", f"dop853, not etdrk4: {why}", None
    if atol is None:
        amp = float(np.max(np.abs(y0)))
        rest = np.asarray(st.sample.rest)
        atol = rtol * (amp if amp > 0 else 1e-3 * float(np.mean(np.hypot(rest[:, 0], rest[:, 1]))))
    return AdaptiveRun(method, t_out, rtol, positive(atol, "atol"), interval, choice, op)


def _route(st: Setup, method):
    """(method, why, Bloch operator or None): the default route of ``st``, or the one asked for, checked."""
    if method is None and st.law == "linear":  # affine: its exact exponential (see run's docstring)
        return "krylov", "default for the linear law", None
    if method not in (None, "etdrk4", "etdab5"):
        return method, "requested", None
    from ._prepared import prepared

    prep = prepared(st)  # cached per (sample, constants, law, force, clamps): see _prepared
    op, why = prep.op, prep.why
    if op is not None:
        return method or "etdrk4", "requested" if method else "default for periodic overdamped samples", prep
    if method in ("etdrk4", "etdab5"):
        raise ValueError(f"method {method!r} needs a fully periodic, overdamped, unclamped sample: {why}")
    return "dop853", f"dop853, not etdrk4: {why}", None


def _etdab5_route(st: Setup, plan: AdaptiveRun, y0, threshold, records):
    """The ETD-AB5/AM5 PECE run (only when asked for), or the reason to restart with DOP853 (unstable).

    Returns (method, route_choice, evaluations spent before DOP853, the run's result tuple or None, attrs).
    """
    from .etdab import GROWTH, UNSTABLE, Trial, etdab5_integrate

    trial = Trial(plan.operator, y0, plan.t_out, plan.rtol, plan.atol)
    _cap(trial.per * (len(plan.t_out) - 1), trial.h, "etdab5")
    out = etdab5_integrate(st, plan.operator, y0, plan.t_out, threshold, records, trial)
    if out[0] == UNSTABLE:  # the fixed step proved unstable: DOP853 from the start, all evaluations counted
        return "dop853", (f"dop853 after etdab5 stopped at t = {out[4]:.4g}: Milne's estimate grew past {GROWTH:g} x "
                          f"the trial's (the step h = {trial.h:.3g} is unstable for this state)"), out[3], None, {}
    extra = dict(error_estimate=float(out[5]), step_sizes=json.dumps([trial.h]), pilots=int(trial.trials),
                 route="ETD Adams-Bashforth/Moulton 5 PECE over Bloch blocks, linear part exact, ETDRK4 start; fixed "
                       "step from a trial step; error_estimate = sum of Milne's local estimates (RMS)")
    return "etdab5", plan.choice, 0, out, extra


def _check_multistep(prep, t_out, method):
    """The default exponential route is ETDRK4; ETD-AB5/AM5 PECE runs only when asked for
    (``method="etdab5"``: its fixed step is not uniformly stable, see :mod:`oddbands.dynamics.etdab`),
    and where it cannot run that is a ValueError naming why."""
    if method != "etdab5":
        return
    from .etdab import unsuitable

    why = unsuitable(prep.op, t_out)
    if why is not None:
        raise ValueError(f"method 'etdab5': {why}")


#: σ t_f (σ = max Re λ of the Bloch blocks) above which the exponential routes' error model is not trusted
#: (below, growth changes the modelled error by < 1 %); σ must also exceed the blocks' eigenvalue round-off
GROWTH_LIMIT = 1e-2


def _growing(st: Setup, prep, t_final):
    """Why the exponential routes' error model fails on this linearly unstable sample, or None.

    Their step comes from one pilot at y0, the local errors summed without growth. With
    σ = max Re λ(L̂) > 0 the state grows like e^{σt}, N(u) ~ u² like e^{2σt} and with it the local
    error constant, and each error is amplified by e^{σ(t_f - t)}: E = C_0 h^4 e^{σt_f}(e^{σt_f} - 1)/σ,
    but only while the unstable mode is small and dominant; once it saturates neither holds, so no
    factor fixed at y0 is sound (review 6: errors 10^2-10^3 x rtol, 10^7 x the estimate). The linear
    law is exempt: N is then constant (the force) and every step is exact.
    """
    if st.law == "linear":
        return None
    sigma = prep.sigma
    # eigenvalue round-off of a block: ~eps |λ|max, ~sqrt(eps) |λ|max at an exceptional point
    if sigma > 1e-7 * prep.lam_max and sigma * t_final > GROWTH_LIMIT:
        return (f"linearly unstable (σ = max Re λ = {sigma:.3g}, σ t_f = {sigma * t_final:.3g}): the pilot's "
                "error model assumes no growth")
    return None


def _cap(steps, h, method):
    """The fixed-step routes' step cap, checked before they run (the pairs count as they go): a
    RuntimeError naming the count where it exceeds ``MAX_STEPS``."""
    if steps > MAX_STEPS:
        raise RuntimeError(f"the {method} run would take {steps} steps of h = {h:.3g} (more than "
                           f"{MAX_STEPS}, the adaptive runs' cap); use method='dop853' or a looser rtol")


def _first_step(args, y0, rtol, atol, t_final):
    """Hairer, Nørsett & Wanner I, II.4: h0 = 0.01 |y0| / |g(y0)| in the error norm."""
    g0 = np.empty_like(y0)
    _system(*args, y0, g0)
    sc = atol + rtol * np.abs(y0)
    d0, d1 = np.sqrt(np.mean((y0 / sc) ** 2)), np.sqrt(np.mean((g0 / sc) ** 2))
    h0 = 1e-6 if d0 < 1e-5 or not d1 >= 1e-5 else 0.01 * d0 / d1  # (a non-finite g0 too)
    return min(h0, t_final)


def _image_args(st: Setup, F):
    """Arrays of the compiled minimum-image check, and whether it is needed at all."""
    springs = getattr(F, "springs", None)
    if st.law == "nonlinear" and bool(springs.wrap):
        return True, (springs.r0, springs.tail.astype(np.int64), springs.head.astype(np.int64), springs.rest,
                      np.ascontiguousarray(springs.W), np.ascontiguousarray(springs.L),
                      np.array([1e-9 * np.abs(springs.L).max()]))
    return False, (np.zeros((1, 2)), np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros((1, 2)),
                   np.zeros((2, 2)), np.zeros((2, 2)), np.zeros(1))


def run_adaptive(st: Setup, y0, plan: AdaptiveRun, threshold, diagnose):
    """:func:`oddbands.dynamics.run` with ``rtol``: integrate, label, report a blow-up."""
    from .stepper import blow_up, image_error, run_attrs, trajectory
    from .system import force_function, kernel_args

    t_out = plan.t_out
    if plan.operator is not None:  # the exponential route: the force law's arrays are cached with it
        F, args = plan.operator.F, plan.operator.args
    else:
        F = force_function(st)
        args = kernel_args(st, F)
    records = np.empty((len(t_out), len(y0)))
    started = _time.perf_counter()
    method, choice, pre_nfev, extra = plan.method, plan.choice, 0, {}
    if method == "etdrk4":
        from .exponential import etdrk4_integrate, pilot

        pl = pilot(plan.operator.op, args, y0, t_out, plan.rtol, plan.atol, plan.operator.lam_max)
        if pl.worthwhile or choice == "requested":
            _cap(sum(max(1, math.ceil(span / pl.h * (1 - 1e-12))) for span in np.diff(t_out)), pl.h, "etdrk4")
            status, nrec, acc, nfev, t_end, err, steps = etdrk4_integrate(
                st, pl, y0, t_out, threshold, plan.operator.check_images, plan.operator.img, records)
            rej = 0
            extra = dict(error_estimate=float(err), step_sizes=json.dumps(steps), pilots=int(pl.pilots),
                         route="ETDRK4 over Bloch blocks, linear part exact; fixed step from a Richardson pilot, "
                               "error_estimate = t_final C h^4 (RMS)")
        else:  # the pilot predicts DOP853 to be cheaper: its evaluations are counted, not hidden
            method, choice, pre_nfev = "dop853", f"dop853, not etdrk4: {pl.why}", pl.nfev
    if method == "etdab5":
        method, choice, pre_nfev, out, extra = _etdab5_route(st, plan, y0, threshold, records)
        if out is not None:
            status, nrec, acc, nfev, t_end, err = out
            rej = 0
    if method == "krylov":
        from .krylov import MAX_DIM, krylov_integrate

        status, nrec, acc, rej, nfev, t_end, err, dim = krylov_integrate(args, y0, t_out, plan.rtol, plan.atol,
                                                                       threshold, records)
        extra = dict(error_estimate=float(err), krylov_dim_max=int(dim), krylov_dim_limit=MAX_DIM,
                     route="Krylov exponential of the affine linear system (exact up to the estimate)")
    elif method not in ("etdrk4", "etdab5"):
        check_images, img = _image_args(st, F)
        h0 = _first_step(args, y0, plan.rtol, plan.atol, float(t_out[-1]))
        status, nrec, acc, rej, nfev, t_end = integrate(method, args, y0, t_out, plan.rtol, plan.atol, h0,
                                                        threshold, check_images, img, records)
        nfev += pre_nfev
        extra = dict(route="compiled embedded Runge-Kutta pair, local error per step <= atol + rtol |y|")
    labels = run_attrs(st, method=method, rtol=plan.rtol, atol=plan.atol, t_final=float(t_out[-1]),
                       snapshot_interval=plan.interval, steps_accepted=int(acc), steps_rejected=int(rej),
                       rhs_evaluations=int(nfev), seconds=_time.perf_counter() - started,
                       route_choice=choice, **extra)
    times = t_out[:nrec].copy()
    if nrec < len(t_out):
        times[-1] = t_end
    if status == BLOWUP:
        n = st.sample.dim
        history = [(float(tt), float(np.max(np.abs(r[:n]))), float(np.linalg.norm(r[:n])))
                   for tt, r in zip(np.append(t_out[:nrec - 1], t_end), records[:nrec])]
        blow_up(st, history, threshold, f"{method}, rtol = {plan.rtol}", diagnose,
                trajectory(st, records, times, labels))
    if status == IMAGE:
        raise image_error(t_end)
    if status == MAXSTEPS:
        raise RuntimeError(f"the adaptive run took more than {MAX_STEPS:.0e} steps and stopped at t = {t_end:.6g}")
    return trajectory(st, records, times, labels)


@jit
def _erk_step(law, lin, non, inertial, n_u, gamma, scale_v, y, h, K, A, b, e5, e3, ys, yn, ws, w5, w3, rtol, atol):
    """One step of an embedded explicit pair from (y, K[0] = g(y)): yn, K[1:], and the error in tolerances.

    The stages are the generic ``y + h sum_j A_ij K_j``; K[s] = g(yn) is the next step's
    K[0] (first same as last). The error is the RMS of ``h e5·K / scale`` or, with ``e3``,
    Hairer's DOP853 combination ``|E5|² / sqrt(|E5|² + 0.01 |E3|²)``.
    """
    s = b.shape[0]
    n = y.shape[0]
    # stage sums as contiguous passes over the state, one per non-zero coefficient (SIMD;
    # an inner loop over the stages j would stride by n), accumulated apart from y and
    # added once, in the order of the plain sum (the same rounding as y + h sum_j a_ij K_j)
    for i in range(1, s):
        ws[:] = 0.0
        for j in range(i):
            a = A[i, j]
            if a != 0.0:
                Kj = K[j]
                for m in range(n):
                    ws[m] += a * Kj[m]
        for m in range(n):
            ys[m] = y[m] + h * ws[m]
        _system(law, lin, non, inertial, n_u, gamma, scale_v, ys, K[i])
    ws[:] = 0.0
    for j in range(s):
        a = b[j]
        if a != 0.0:
            Kj = K[j]
            for m in range(n):
                ws[m] += a * Kj[m]
    for m in range(n):
        yn[m] = y[m] + h * ws[m]
    _system(law, lin, non, inertial, n_u, gamma, scale_v, yn, K[s])
    two = False
    for j in range(s + 1):
        two = two or e3[j] != 0.0
    w5[:] = 0.0
    w3[:] = 0.0
    for j in range(s + 1):
        Kj = K[j]
        if e5[j] != 0.0:
            for m in range(n):
                w5[m] += e5[j] * Kj[m]
        if e3[j] != 0.0:
            for m in range(n):
                w3[m] += e3[j] * Kj[m]
    err5, err3 = 0.0, 0.0
    for m in range(n):
        sc = atol + rtol * max(abs(y[m]), abs(yn[m]))
        err5 += (w5[m] / sc) ** 2
        err3 += (w3[m] / sc) ** 2
    if not two:
        err = abs(h) * np.sqrt(err5 / n)
    elif err5 == 0.0 and err3 == 0.0:
        err = 0.0
    else:
        err = abs(h) * err5 / np.sqrt((err5 + 0.01 * err3) * n)
    return err if np.isfinite(err) else 1e300


@jit
def _erk(law, lin, non, inertial, gamma, scale_v, y0, n_u, t_out, rtol, atol, h0, threshold,
         check_images, img, max_steps, records, A, b, e5, e3, alpha, beta):
    """Integrate to each time of t_out (t_out[0] = 0), writing records[j]. Returns
    (status, records written, steps accepted, steps rejected, rhs evaluations, t reached).

    Step control: h_new = h * 0.9 err^-alpha err_old^beta, within [0.2, 10] (PI control,
    Hairer, Nørsett & Wanner I, IV.2: the memory of the last error damps the step-size
    oscillation an explicit scheme shows at its stability boundary).
    """
    n = y0.shape[0]
    s = b.shape[0]
    y = y0.copy()
    K = np.empty((s + 1, n))
    ys, yn, ws, w5, w3 = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    records[0, :] = y
    _system(law, lin, non, inertial, n_u, gamma, scale_v, y, K[0])
    nfev, t, h, acc, rej, j, failed, err_old = 1, 0.0, h0, 0, 0, 1, False, 1e-4
    while j < t_out.shape[0]:
        if acc + rej >= max_steps:
            return MAXSTEPS, j, acc, rej, nfev, t
        target = t_out[j]
        # land on the output time (a slightly longer step is fine; a sliver is not)
        last = t + h >= target * (1 - 1e-14) or t + 1.1 * h >= target
        hh = target - t if last else h
        err = _erk_step(law, lin, non, inertial, n_u, gamma, scale_v, y, hh, K, A, b, e5, e3, ys, yn, ws, w5, w3,
                        rtol, atol)
        nfev += s
        if err > 1.0:
            rej += 1
            failed = True
            h = hh * max(0.2, 0.9 * err ** -(alpha + 0.75 * beta))
            if not err < 1e300 and not h > 1e-12 * t_out[-1]:  # (a NaN h too)
                # non-finite stages at every step size (e.g. coinciding particles: the
                # pair force divides by r = 0): a blow-up, not ever-smaller steps
                records[j, :] = yn
                return BLOWUP, j + 1, acc, rej, nfev, t
            continue
        t = target if last else t + hh
        acc += 1
        y[:] = yn
        K[0, :] = K[s]
        fac = 10.0 if err == 0.0 else min(10.0, max(0.2, 0.9 * err ** -alpha * err_old ** beta))
        err_old = max(err, 1e-4)
        if failed:
            fac = min(fac, 1.0)
        failed = False
        h = hh * fac if not last else (max(h, hh) if fac >= 1.0 else min(h, hh * fac))
        blown = False
        for i in range(n_u):  # per component: max() would drop a NaN and let it through
            if not abs(y[i]) <= threshold:
                blown = True
                break
        if blown:
            records[j, :] = y
            return BLOWUP, j + 1, acc, rej, nfev, t
        if check_images and not _images_ok(img[0], img[1], img[2], img[3], img[4], img[5], y, img[6][0]):
            return IMAGE, j, acc, rej, nfev, t
        if last:
            records[j, :] = y
            j += 1
    return OK, j, acc, rej, nfev, t


def integrate(method, args, y0, t_out, rtol, atol, h0, threshold, check_images, img, records, max_steps=MAX_STEPS):
    """Run the compiled pair ``method`` ("dopri5" or "dop853") on the kernels' tuple ``args``.

    Returns (status, records written, steps accepted, steps rejected, rhs evaluations, t reached).
    """
    T = tableau(method)
    beta = PI_BETA[method]
    alpha = 1.0 / (T["order"] + 1) - 0.75 * beta
    return _erk(*args[:4], args[5], args[6], y0, args[4], t_out, rtol, atol, h0, threshold, check_images, img,
                max_steps, records, T["A"], T["b"], T["e5"], T["e3"], alpha, beta)


def integrate_dopri5(law, lin, non, inertial, gamma, scale_v, y0, n_u, t_out, rtol, atol, h0, threshold,
                     check_images, img, max_steps, records):
    """The Dormand–Prince 5(4) run with the argument order of the old ``oddbands.stepper``."""
    args = (law, lin, non, inertial, n_u, gamma, scale_v)
    return integrate("dopri5", args, y0, t_out, rtol, atol, h0, threshold, check_images, img, records, max_steps)
