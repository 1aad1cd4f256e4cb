"""Prototype (session 7, H1b): ETDRK4's step loop as ONE compiled call, transforms by rocket-fft.

rocket-fft (BSD, DUCC0 = the library behind scipy.fft) makes pocketfft's r2c / c2r callable inside
``numba.njit``; the route's Python loop (oddbands.dynamics.exponential._Stepper) calls scipy's
pypocketfft per stage, ~4 µs of Python per evaluation. Here the same stages (``_stage2``), the same
kernel (``realspace.overdamped_kernel``) and the same transforms run in one njit loop.

Run: ``python -m benchmarks.bench_etdloop`` (single thread). Prints the Movie-2 step loop's cost
per evaluation both ways, the whole run projected, and solve_ivp DOP853 on the package's RHS,
interleaved, and the two loops' trajectories' difference.

Measured (session 7, 06:07 UTC, load 6, single thread; benchmarks/stepper_report.md): the trajectory is
bit for bit the Python loop's (rocket-fft's r2c / c2r give pocketfft's bits); per evaluation 27.5-28.6 µs
against 32.4-34.1 µs (inside njit: RHS 10.5, r2c + c2r 10.9, stage glue 4.7); the run projected with
every evaluation compiled is 2.43-2.49x DOP853 in CPU (now 2.14-2.16x, same process), and even with
no stage glue at all 2.94-3.12x: below 3x with margin, so not made the route's loop. Compile: 3.8 s
cold, 2.4 s per process with numba's cache (the dispatcher argument and rocket-fft's overloads).
"""
from __future__ import annotations

import os
import time

import numba
import numpy as np
import rocket_fft
from scipy.integrate import solve_ivp

import oddbands as ob
from oddbands import dynamics as dyn
from oddbands import sample as smp
from oddbands.dynamics._common import setup
from oddbands.dynamics._etdkernels import _A, _G, _U, _stage2
from oddbands.dynamics._prepared import phi_set, prepared
from oddbands.dynamics.exponential import _Stepper
from oddbands.dynamics.system import rhs as system_rhs


@numba.njit(cache=True)
def etd_loop(rhs, rhs_args, Lh, P, W, y, n, grid):
    """n ETDRK4 steps from y (W[_U] its transform), all in one call: the final y (a new array)."""
    n2, n1, m = grid
    h1 = n1 // 2 + 1
    ax = np.array([0, 1])
    inv = 1.0 / (n1 * n2)
    x = y.copy()
    gx = np.empty_like(x)
    x3, g3 = x.reshape((n2, n1, m)), gx.reshape((n2, n1, m))
    G = W[_G].reshape((n2, h1, m))
    for _ in range(n):
        rhs(*rhs_args, x, gx)
        rocket_fft.r2c(g3, G, ax, True, 1.0, 1)
        _stage2(0, W, Lh, P)
        for which in (1, 2, 3):
            rocket_fft.c2r(W[_A + which - 1].reshape((n2, h1, m)), x3, ax, False, inv, 1)
            rhs(*rhs_args, x, gx)
            rocket_fft.r2c(g3, G, ax, True, 1.0, 1)
            _stage2(which, W, Lh, P)
        rocket_fft.c2r(W[_U].reshape((n2, h1, m)), x3, ax, False, inv, 1)
    return x


def components(stp, op, Pset, y0, reps=2000):
    """(RHS, r2c + c2r pair, one stage's glue) in µs, each timed in its own njit loop (thread time, best of 5)."""
    @numba.njit
    def rhs_loop(rhs, a, y, out, n):
        for _ in range(n):
            rhs(*a, y, out)

    @numba.njit
    def fft_loop(x3, G, n):
        ax = np.array([0, 1])
        for _ in range(n):
            rocket_fft.r2c(x3, G, ax, True, 1.0, 1)
            rocket_fft.c2r(G, x3, ax, False, 1.0 / (x3.shape[0] * x3.shape[1]), 1)

    @numba.njit
    def glue_loop(W, Lh, P, n):
        for _ in range(n):
            for w in range(4):
                _stage2(w, W, Lh, P)

    out, W = np.empty_like(y0), stp.W.copy()
    x3 = y0.copy().reshape(op.grid)
    G = np.empty(op.half, complex)
    calls = [lambda: rhs_loop(stp.rhs, stp.rhs_args, y0, out, reps), lambda: fft_loop(x3, G, reps),
             lambda: glue_loop(W, op.blocks, Pset, reps // 4)]
    best = [np.inf] * 3
    for _ in range(6):
        W[:] = 1e-3  # bounded: repeated stages of a fixed state
        for i, fn in enumerate(calls):
            c0 = time.thread_time()
            fn()
            best[i] = min(best[i], (time.thread_time() - c0) / reps * 1e6)
    return best


def main():
    n, T = 30, 100.0
    s = smp.finite_sample(ob.triangular(), (n, n))
    P = dict(k=0.0, ko=1.0)
    u0 = dyn.plane_wave(s, (0, -1), 1, 0.2, **P).u.values
    y0 = u0.ravel().copy()
    rtol_etd, rtol_dop = 10 ** -6.5, None
    ds = dyn.run(s, u0, t_final=T, dt=T, rtol=rtol_etd, atol=rtol_etd * 0.2, law="nonlinear", **P)
    steps = ds.attrs["steps_accepted"]
    h = T / steps
    print("route:", ds.attrs["method"], "steps", steps, "evaluations", ds.attrs["rhs_evaluations"], "h", h)
    st = setup(s, P, law="nonlinear", force=None)
    prep = prepared(st)
    op, args = prep.op, prep.args
    Pset = phi_set(op, h)
    stp = _Stepper(op, args)
    rhs, rhs_args = stp.rhs, stp.rhs_args

    def python_loop():
        return stp.advance(y0, h, steps, Pset)

    def compiled_loop():
        stp.start(y0)
        return etd_loop(rhs, rhs_args, op.blocks, Pset, stp.W, y0, steps, op.grid)

    t0 = time.perf_counter()
    yc = compiled_loop()
    print(f"compile {time.perf_counter() - t0:.2f} s")
    yp = python_loop()
    print("trajectory: max |compiled - python| / max |y| =", np.abs(yc - yp).max() / np.abs(yp).max(),
          " final state vs run():", np.abs(yp - ds.u.values[-1].ravel()).max())
    g = system_rhs(st)
    ref = solve_ivp(lambda t, yy: g(yy), (0, T), y0, method="DOP853", rtol=1e-13, atol=1e-13 * 0.2).y[:, -1]
    # DOP853's loosest quarter-decade rtol at the RK2 error (6.24e-9), as bench_stepper finds it
    for k in np.arange(6.0, 12.01, 0.25):
        sol = solve_ivp(lambda t, yy: g(yy), (0, T), y0, method="DOP853", rtol=10 ** -k, atol=0.2 * 10 ** -k)
        if np.abs(sol.y[:, -1] - ref).max() <= 6.24e-9:
            rtol_dop = 10 ** -k
            break
    print(f"DOP853 rtol {rtol_dop:.3g}, nfev {sol.nfev}, error {np.abs(sol.y[:, -1] - ref).max():.3g};"
          f" ETDRK4 error {np.abs(ds.u.values[-1].ravel() - ref).max():.3g}")
    dop = lambda: solve_ivp(lambda t, yy: g(yy), (0, T), y0, method="DOP853", rtol=rtol_dop,  # noqa: E731
                            atol=0.2 * rtol_dop, t_eval=[T])
    run = lambda: dyn.run(s, u0, t_final=T, dt=T, rtol=rtol_etd, atol=rtol_etd * 0.2, law="nonlinear", **P)  # noqa
    rhs_us, fft_us, glue_us = components(stp, op, Pset, y0)
    ev = 4 * steps
    print(f"per evaluation inside njit: RHS {rhs_us:.1f} µs, r2c + c2r {fft_us:.1f} µs, stage glue {glue_us:.1f} µs"
          f" (sum {rhs_us + fft_us + glue_us:.1f})")
    calls = {"route run()": run, "python loop": python_loop, "compiled loop": compiled_loop, "solve_ivp DOP853": dop}
    for rep in range(int(os.environ.get("REPEATS", 3))):
        wall = {k: np.inf for k in calls}
        cpu = dict(wall)
        for _ in range(7):
            for k, fn in calls.items():
                c0, t0 = time.thread_time(), time.perf_counter()
                fn()
                wall[k] = min(wall[k], time.perf_counter() - t0)
                cpu[k] = min(cpu[k], time.thread_time() - c0)
        # the run's costs other than evaluations: run() minus its loop minus the pilot's evaluations
        nfev = ds.attrs["rhs_evaluations"]
        fixed = cpu["route run()"] - cpu["python loop"] * nfev / ev
        proj = fixed + cpu["compiled loop"] * nfev / ev  # every evaluation (pilot's too) in the compiled loop
        bound = fixed + nfev * (rhs_us + fft_us) * 1e-6  # ... and no stage glue at all
        dop = cpu["solve_ivp DOP853"]
        print(f"repeat {rep + 1} load {os.getloadavg()[0]:.1f}, wall/CPU: " + ", ".join(
            f"{k} {wall[k] * 1e3:.2f}/{cpu[k] * 1e3:.2f} ms" for k in calls)
            + f" | per evaluation python {cpu['python loop'] / ev * 1e6:.1f} µs, compiled "
              f"{cpu['compiled loop'] / ev * 1e6:.1f} µs | fixed {fixed * 1e3:.2f} ms | CPU ratio DOP853 / run: "
              f"current {dop / cpu['route run()']:.2f}, compiled loop (projected) {dop / proj:.2f}, "
              f"compiled with zero glue (bound) {dop / bound:.2f}")


if __name__ == "__main__":
    main()
