r"""``run(..., rtol=...)``: the compiled Dormand–Prince 5(4) pair, the step chosen by the tolerance.

:func:`integrate_dopri5` is the Dormand–Prince 5(4) embedded pair
(:data:`~oddbands.dynamics.schemes.DOPRI5_TABLEAU`; FSAL, the error of the 4th-order
solution controls the step, local extrapolation), the whole loop compiled over the kernels
of :mod:`oddbands.evaluator.realspace`: per step it costs six right-hand sides and nothing
else. It stops on blow-up (largest displacement above a threshold, or non-finite) and, for
periodic nonlinear samples, when a spring's minimum image stops being the spring itself.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np

from ..evaluator.realspace import _images_ok, _system, jit
from ._common import Setup, positive
from .schemes import ADAPTIVE

__all__ = ["AdaptiveRun", "schedule", "run_adaptive", "integrate_dopri5", "OK", "BLOWUP", "IMAGE", "MAXSTEPS"]

#: status codes of :func:`integrate_dopri5`
OK, BLOWUP, IMAGE, MAXSTEPS = 0, 1, 2, 3
#: steps (accepted + rejected) after which an adaptive run gives up
MAX_STEPS = 10_000_000
#: exponents of the PI step-size controller: h_new = h * 0.9 err^-alpha err_old^beta
PI_ALPHA, PI_BETA = 0.2 - 0.75 * 0.04, 0.04


@dataclass(frozen=True)
class AdaptiveRun:
    """A tolerance-driven schedule: output times ``t_out`` (t_out[0] = 0), ``rtol``, ``atol``."""

    method: str
    t_out: np.ndarray
    rtol: float
    atol: float
    interval: float


def schedule(st: Setup, y0, *, method, rtol, atol, dt, t_final, n_steps, observe, record_every) -> AdaptiveRun:
    """Validate the arguments of an adaptive run once and fix its output times."""
    method = "dopri5" if method is None else method
    if method not in ADAPTIVE:
        raise ValueError(f"rtol runs use an adaptive method {ADAPTIVE}; {method!r} takes a fixed dt")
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
    if atol is None:
        amp = float(np.max(np.abs(y0)))
        rest = np.asarray(st.sample.rest)
        atol = rtol * (amp if amp > 0 else 1e-3 * float(np.mean(np.hypot(rest[:, 0], rest[:, 1]))))
    return AdaptiveRun(method, t_out, rtol, positive(atol, "atol"), interval)


def _first_step(args, y0, rtol, atol, t_final):
    """Hairer, Nørsett & Wanner I, II.4: h0 = 0.01 |y0| / |g(y0)| in the error norm."""
    g0 = np.empty_like(y0)
    _system(*args, y0, g0)
    sc = atol + rtol * np.abs(y0)
    d0, d1 = np.sqrt(np.mean((y0 / sc) ** 2)), np.sqrt(np.mean((g0 / sc) ** 2))
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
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

    F = force_function(st)
    args = kernel_args(st, F)
    check_images, img = _image_args(st, F)
    t_out = plan.t_out
    records = np.empty((len(t_out), len(y0)))
    h0 = _first_step(args, y0, plan.rtol, plan.atol, float(t_out[-1]))
    started = _time.perf_counter()
    status, nrec, acc, rej, nfev, t_end = integrate_dopri5(
        *args[:4], args[5], args[6], y0, args[4], t_out, plan.rtol, plan.atol, h0, threshold, check_images, img,
        MAX_STEPS, records)
    labels = run_attrs(st, method=plan.method, rtol=plan.rtol, atol=plan.atol, t_final=float(t_out[-1]),
                       snapshot_interval=plan.interval, steps_accepted=int(acc), steps_rejected=int(rej),
                       rhs_evaluations=int(nfev), seconds=_time.perf_counter() - started)
    times = t_out[:nrec].copy()
    if nrec < len(t_out):
        times[-1] = t_end
    if status == BLOWUP:
        n = st.sample.dim
        history = [(float(tt), float(np.max(np.abs(r[:n]))), float(np.linalg.norm(r[:n])))
                   for tt, r in zip(np.append(t_out[:nrec - 1], t_end), records[:nrec])]
        blow_up(st, history, threshold, f"{plan.method}, rtol = {plan.rtol}", diagnose,
                trajectory(st, records, times, labels))
    if status == IMAGE:
        raise image_error(t_end)
    if status == MAXSTEPS:
        raise RuntimeError(f"the adaptive run took more than {MAX_STEPS:.0e} steps and stopped at t = {t_end:.6g}")
    return trajectory(st, records, times, labels)


@jit
def _dopri5_step(law, lin, non, inertial, n_u, gamma, scale_v, y, hh, k1, k2, k3, k4, k5, k6, k7, ys, yn, rtol,
                 atol):
    """One Dormand–Prince step of size hh from (y, k1 = g(y)): yn, k2..k7, and the RMS error in tolerances."""
    a21 = 1 / 5
    a31, a32 = 3 / 40, 9 / 40
    a41, a42, a43 = 44 / 45, -56 / 15, 32 / 9
    a51, a52, a53, a54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
    a61, a62, a63, a64, a65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
    b1, b3, b4, b5, b6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
    e1, e3, e4, e5, e6, e7 = 71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40
    n = y.shape[0]
    for i in range(n):
        ys[i] = y[i] + hh * a21 * k1[i]
    _system(law, lin, non, inertial, n_u, gamma, scale_v, ys, k2)
    for i in range(n):
        ys[i] = y[i] + hh * (a31 * k1[i] + a32 * k2[i])
    _system(law, lin, non, inertial, n_u, gamma, scale_v, ys, k3)
    for i in range(n):
        ys[i] = y[i] + hh * (a41 * k1[i] + a42 * k2[i] + a43 * k3[i])
    _system(law, lin, non, inertial, n_u, gamma, scale_v, ys, k4)
    for i in range(n):
        ys[i] = y[i] + hh * (a51 * k1[i] + a52 * k2[i] + a53 * k3[i] + a54 * k4[i])
    _system(law, lin, non, inertial, n_u, gamma, scale_v, ys, k5)
    for i in range(n):
        ys[i] = y[i] + hh * (a61 * k1[i] + a62 * k2[i] + a63 * k3[i] + a64 * k4[i] + a65 * k5[i])
    _system(law, lin, non, inertial, n_u, gamma, scale_v, ys, k6)
    for i in range(n):
        yn[i] = y[i] + hh * (b1 * k1[i] + b3 * k3[i] + b4 * k4[i] + b5 * k5[i] + b6 * k6[i])
    _system(law, lin, non, inertial, n_u, gamma, scale_v, yn, k7)
    err = 0.0
    for i in range(n):
        sc = atol + rtol * max(abs(y[i]), abs(yn[i]))
        d = hh * (e1 * k1[i] + e3 * k3[i] + e4 * k4[i] + e5 * k5[i] + e6 * k6[i] + e7 * k7[i]) / sc
        err += d * d
    err = np.sqrt(err / n)
    return err if np.isfinite(err) else 1e300


@jit
def _dopri5(law, lin, non, inertial, gamma, scale_v, y0, n_u, t_out, rtol, atol, h0, threshold,
            check_images, img, max_steps, records):
    """Integrate to each time of t_out (t_out[0] = 0), writing records[j]. Returns
    (status, records written, steps accepted, steps rejected, rhs evaluations, t reached)."""
    n = y0.shape[0]
    y = y0.copy()
    k1, k2, k3, k4, k5, k6, k7 = (np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
                                  np.empty(n))
    ys, yn = np.empty(n), np.empty(n)
    records[0, :] = y
    _system(law, lin, non, inertial, n_u, gamma, scale_v, y, k1)
    nfev, t, h, acc, rej, j, failed = 1, 0.0, h0, 0, 0, 1, False
    err_old = 1e-4
    while j < t_out.shape[0]:
        if acc + rej >= max_steps:
            return MAXSTEPS, j, acc, rej, nfev, t
        target = t_out[j]
        # land on the output time (a slightly longer step is fine; a sliver is not)
        last = t + h >= target * (1 - 1e-14) or t + 1.1 * h >= target
        hh = target - t if last else h
        err = _dopri5_step(law, lin, non, inertial, n_u, gamma, scale_v, y, hh, k1, k2, k3, k4, k5, k6, k7, ys,
                           yn, rtol, atol)
        nfev += 6
        if err > 1.0:
            rej += 1
            failed = True
            h = hh * max(0.2, 0.9 * err ** -0.2)
            continue
        t = target if last else t + hh
        acc += 1
        y[:] = yn
        k1[:] = k7
        # PI control (Hairer, Nørsett & Wanner I, IV.2; dopri5.f with beta = 0.04): the
        # memory of the last error damps the step-size oscillation an explicit scheme
        # shows at its stability boundary, where a loose tolerance would otherwise cost
        # more steps than a tight one
        fac = 10.0 if err == 0.0 else min(10.0, max(0.2, 0.9 * err ** -PI_ALPHA * err_old ** PI_BETA))
        err_old = max(err, 1e-4)
        if failed:
            fac = min(fac, 1.0)
        failed = False
        if not last:
            h = hh * fac
        else:
            h = max(h, hh) if fac >= 1.0 else min(h, hh * fac)
        amp = 0.0
        for i in range(n_u):
            amp = max(amp, abs(y[i]))
        if not amp <= threshold:
            records[j, :] = y
            return BLOWUP, j + 1, acc, rej, nfev, t
        if check_images and not _images_ok(img[0], img[1], img[2], img[3], img[4], img[5], y, img[6][0]):
            return IMAGE, j, acc, rej, nfev, t
        if last:
            records[j, :] = y
            j += 1
    return OK, j, acc, rej, nfev, t


integrate_dopri5 = _dopri5
