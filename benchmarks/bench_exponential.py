r"""``python -m benchmarks.bench_stepper --only exponential``: how far an exponential scheme gets on Movie 2.

Not collected by pytest; the first prototype (numpy.fft, einsum), kept as a measurement for
``stepper_report.md``. The package route is :mod:`oddbands.dynamics.exponential` (``run(...,
rtol=..., method="etdrk4")``), in the ``stepper`` tables.
The nonlinear Movie 2 (30 x 30 triangular torus, k = 0, k^o = 1, plane wave of amplitude
0.2, t_f = 100) holds every explicit pair at its stability limit, |λ|max t_f = 450. An
exponential integrator takes the linear part :math:`L = -D` exactly and steps only the
remainder :math:`N(u) = g(u) - Lu`. Here: Cox & Matthews' ETDRK4 (J. Comput. Phys. 176,
430 (2002)), four evaluations of g per step,

.. math:: a = e^{hL/2}u + \tfrac h2\varphi_1(hL/2)N(u),\quad b = e^{hL/2}u + \tfrac h2\varphi_1(hL/2)N(a),
          c = e^{hL/2}a + \tfrac h2\varphi_1(hL/2)(2N(b) - N(u)),

.. math:: u_{n+1} = e^{hL}u + h[(\varphi_1 - 3\varphi_2 + 4\varphi_3)N(u) + 2(\varphi_2 - 2\varphi_3)(N(a) + N(b))
          + (4\varphi_3 - \varphi_2)N(c)],

with the φ_k of each Bloch block exact: the torus is translation invariant, so L is block
circulant and a 2D FFT over the cell grid makes it block diagonal. The blocks come from the
package's own sparse D (the FFT of its columns at cell 0: no Bloch convention restated);
φ_0..φ_3 of each block from one augmented matrix exponential. Every stage transforms its
state back to real space for g and the result forward again (numpy.fft).
"""
from __future__ import annotations

import time

import numpy as np
import scipy.linalg as sla
from scipy.integrate import solve_ivp

import oddbands as ob
from oddbands import dynamics as dyn
from oddbands import sample as smp
from oddbands.dynamics._common import setup
from oddbands.dynamics.system import rhs as system_rhs


def _blocks(sample, L, m):
    """FFT over the cell grid and its inverse for a (2N,) field, and the Bloch blocks of L."""
    n1 = int(sample.cell_index[:, 0].max()) + 1
    n2 = int(sample.cell_index[:, 1].max()) + 1
    shape = (n2, n1, m)  # particles are cell-major, the first cell index fastest

    def fwd(x):
        return np.fft.fft2(x.reshape(shape), axes=(0, 1)).reshape(-1, m)

    def bwd(X):
        return np.fft.ifft2(X.reshape(shape), axes=(0, 1)).real.ravel()

    cols = np.stack([fwd(L[:, [b]].toarray().ravel()) for b in range(m)], axis=-1)  # (K, m, m)
    return fwd, bwd, cols


def _phis(Lhat, h, m):
    """φ_0..φ_3(h L(k)) of every block: exp of [[hL, I, 0, 0], [0, 0, I, 0], [0, 0, 0, I], 0]."""
    Z = np.zeros((len(Lhat), 4 * m, 4 * m), complex)
    Z[:, :m, :m] = h * Lhat
    for j in range(3):
        Z[:, j * m:(j + 1) * m, (j + 1) * m:(j + 2) * m] = np.eye(m)
    X = sla.expm(Z)
    return [X[:, :m, j * m:(j + 1) * m] for j in range(4)]


def etdrk4(sample, params, u0, h, T):
    """A callable running ETDRK4 at the fixed step h to T: returns (u(T) flat, evaluations)."""
    g = system_rhs(setup(sample, params, law="nonlinear"))
    L = -smp.force_matrix(sample, **params).tocsc()
    m = 2 * sample.lattice.n_sites
    fwd, bwd, Lhat = _blocks(sample, L, m)
    e, p1, p2, p3 = _phis(Lhat, h, m)
    e2, p12, _, _ = _phis(Lhat, h / 2, m)
    Q, f1, f2, f3 = h / 2 * p12, h * (p1 - 3 * p2 + 4 * p3), h * (2 * p2 - 4 * p3), h * (4 * p3 - p2)

    def mv(A, X):
        return np.einsum("kab,kb->ka", A, X)

    def Nh(U):
        return fwd(g(bwd(U))) - mv(Lhat, U)

    y0 = u0.ravel().copy()
    n = int(round(T / h))

    def run():
        U = fwd(y0)
        for _ in range(n):
            Nu = Nh(U)
            eU = mv(e2, U)
            A = eU + mv(Q, Nu)
            Na = Nh(A)
            B = eU + mv(Q, Na)
            Nb = Nh(B)
            C = mv(e2, A) + mv(Q, 2 * Nb - Nu)
            Nc = Nh(C)
            U = mv(e, U) + mv(f1, Nu) + mv(f2, Na + Nb) + mv(f3, Nc)
        return bwd(U), 4 * n

    # the transform pair reproduces L exactly (block check against the sparse product)
    x = np.random.default_rng(0).standard_normal(len(y0))
    assert np.abs(bwd(mv(Lhat, fwd(x))) - L @ x).max() < 1e-12 * np.abs(L @ x).max()
    return run, g, fwd, bwd


def _best(calls, rounds):
    best = [np.inf] * len(calls)
    for _ in range(rounds):
        for i, fn in enumerate(calls):
            t0 = time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - t0)
    return best


def section_exponential(quick):
    n, T = (12, 10.0) if quick else (30, 100.0)
    s = smp.finite_sample(ob.triangular(), (n, n))
    P = dict(k=0.0, ko=1.0)
    u0 = dyn.plane_wave(s, (0, -1), 1, 0.2, **P).u.values
    y0 = u0.ravel().copy()
    g = system_rhs(setup(s, P, law="nonlinear"))
    pkg = lambda t, yy: g(yy)  # noqa: E731
    ref = solve_ivp(pkg, (0.0, T), y0, method="DOP853", rtol=1e-13, atol=2e-14, t_eval=[T]).y[:, -1]
    target = float(np.abs(dyn.run(s, u0, dt=0.005, t_final=T, law="nonlinear", record_every=10**9,
                                  progress=False, **P).u.values[-1].ravel() - ref).max())
    rows, chosen = [], None
    for h in [h for h in (0.5, 1.0, 2.0, 2.5, 4.0, 5.0) if abs(round(T / h) * h - T) < 1e-9 * T]:
        run, _, fwd, bwd = etdrk4(s, P, u0, h, T)
        u, nfev = run()
        err = float(np.abs(u - ref).max())
        rows.append(f"| ETDRK4, h = {h:g} | {nfev} | {err:.2e} | {'yes' if err <= target else 'no'} |")
        if err <= target:  # ascending h: the last match is the coarsest
            chosen = (h, run, nfev)
    counts = {}
    for rtol in (1e-3, 1e-5, 1e-7, 5.6e-8):
        ds = dyn.run(s, u0, t_final=T, dt=T, rtol=rtol, atol=0.2 * rtol, law="nonlinear", **P)
        counts[rtol] = (ds.attrs["rhs_evaluations"], float(np.abs(ds.u.values[-1].ravel() - ref).max()))
    lines = ["## An exponential scheme on Movie 2 (nonlinear law): evaluations and cost", "",
             f"Target: the final error of the Methods RK2 at dt = 0.005, {target:.2e} (reference: solve_ivp "
             "DOP853 at rtol = 1e-13 on the package's RHS). Compiled DOP853 (`run(rtol=…)`) against its tolerance: "
             + "; ".join(f"rtol {r:g}: {c[0]} evaluations, error {c[1]:.1e}" for r, c in counts.items())
             + " (the count hardly moves: the stability limit, not the accuracy, sets the step).", "",
             "| scheme | RHS evaluations | final error | matches the RK2 error |", "| --- | --- | --- | --- |"] + rows
    if chosen is not None:
        h, run, nfev = chosen
        ours = lambda: dyn.run(s, u0, t_final=T, dt=T, rtol=5.6e-8, atol=1.12e-8, law="nonlinear", **P)  # noqa: E731
        theirs = lambda: solve_ivp(pkg, (0.0, T), y0, method="DOP853", rtol=5.6e-9, atol=1.12e-9,  # noqa: E731
                                   t_eval=[T])
        calls = [run, ours, theirs, lambda: [g(y0) for _ in range(100)], lambda: [bwd(fwd(y0)) for _ in range(100)]]
        t_etd, t_ours, t_theirs, t_g, t_fft = _best(calls, 5)
        lines += ["", f"Wall times, fastest of 5 interleaved rounds, one thread: ETDRK4 (h = {h:g}, {nfev} evaluations, "
                  f"numpy FFTs) {t_etd * 1e3:.1f} ms; compiled DOP853 `run(rtol=5.6e-8)` {t_ours * 1e3:.1f} ms; "
                  f"solve_ivp DOP853 (rtol = 5.6e-9) on the package's RHS {t_theirs * 1e3:.1f} ms. One RHS "
                  f"{t_g * 1e4:.1f} µs; one forward + inverse FFT pair of the field {t_fft * 1e4:.1f} µs."]
    return lines
