r"""``python -m benchmarks.bench_etdab``: an exponential *multistep* scheme (ETD Adams–Bashforth) on Movie 2.

A measurement, not a package route (not collected by pytest). The question: does ETD-AB of
order s (Cox & Matthews, J. Comput. Phys. 176, 430 (2002), §2) reach the Methods RK2's final
error on the nonlinear Movie 2 (30 x 30 triangular torus, k = 0, k^o = 1, amplitude 0.2,
t_f = 100; target 6.24e-9) at least 3x faster than the best solve_ivp on the package's RHS?

The scheme. :math:`\dot u = Lu + N(u)`, L = -D/γ exact over the Bloch blocks (H1's
:class:`oddbands.dynamics.exponential.BlochOperator`). With p the polynomial through
:math:`N_n, \dots, N_{n-s+1}` (at τ = 0, -h, ..., -(s-1)h) and
:math:`\int_0^h e^{(h-\tau)L}\tau^k/k!\,d\tau = h^{k+1}\varphi_{k+1}(hL)`,

.. math:: u_{n+1} = e^{hL}u_n + \sum_{k<s} h^{k+1}\varphi_{k+1}(hL)\,p^{(k)}(0)
          = e^{hL}u_n + \sum_{j<s} B_j N_{n-j},\qquad
          B_j = h\sum_{k<s} k!\,c_{jk}\,\varphi_{k+1}(hL),

:math:`c_{jk}` the power-basis coefficients of the Lagrange polynomial :math:`\ell_j(\sigma)`
on the nodes σ = 0, -1, ..., -(s-1) (σ = τ/h). One evaluation of g per step and two
transforms (Û to real space for g, g back); the history N̂ stays in Fourier space. The first
s - 1 steps are H1's ETDRK4 at the same h (its stage 0 leaves N̂(u_n) in its work array).
The per-step glue (N̂ = Ĝ - L̂Û, the combination, the ring of N̂) is one compiled pass.
φ_0..φ_s of every block: Taylor series of the scaled block, then exact doublings (as H1's
kernel, extended to φ_7; checked against scipy's expm of the augmented matrix), one chain for
φ(hL̂) and φ(hL̂/2), so the ETDRK4 start-up needs no second set.

Run: ``python -m benchmarks.bench_etdab`` (error against h), ``--stability`` (the scalar test),
``--timing`` (interleaved CPU and wall against solve_ivp DOP853, three repeats).

Findings (2026-12-20, session 6, one thread, load 2.8-4; Movie-2 reference: solve_ivp DOP853
at rtol = 1e-13 on the package's RHS, as ``bench_stepper``; error = max |u - ref| at t_f):

1. *The history must stay the transform of a real field.* c2r reads one of each conjugate pair
   on the self-conjugate columns (k1 = 0, N1/2) and only the real part at the four
   self-conjugate points; a non-real part of Û is invisible to g, and N̂ = Ĝ - L̂Û feeds it back
   as -L̂Û: the test problem at hN' = -hL, which the extrapolation amplifies. Without the
   projection (:func:`_hermitian`, 0.4 µs per call) ETD-AB4 blows up at h = 0.4 ... 1 and
   IF-AB at every h. (A one-step scheme, H1's ETDRK4, does not suffer from it on Movie 2.)
2. *ETD-AB alone is unstable on a purely imaginary spectrum.* With the projection, ETD-AB4
   still fails for h = 0.625 ... 2.5 (6e-7 ... blow-up), and is order 4 only below: coarsest
   match h = 0.5, **209 evaluations** (ETD-AB5: h = 0.4, 262; ETD-AB3: none). The scalar test
   (hL = iθ, y = hN', :func:`stability_table`) gives the reason: for θ = |hλ| ≈ 1-4.5 the
   scheme invents growth of 3-8 |y| per step (ETD-AB4 at θ = 3: +4.7e-2 per step at
   |y| = 0.01, +0.32 at 0.1): an extrapolated history of a mode that rotates by θ per step.
   So ETD-AB's stability for small N' is *not* uniform in hL here: Movie 2's |λ|max = 4.5
   puts the fast modes at θ = 2-11 for h = 0.5-2.5. IF-AB (Lawson multistep, polynomial
   through e^{-τL}N) is stable at every h tried but less accurate (IF-AB5 h = 0.4: 262).
3. *Predictor–corrector fixes it.* ETD-AB(s) predictor, ETD-AM(s) corrector (nodes
   t_{n+1}, ..., t_{n+2-s}), PECE (two evaluations per step): the invented growth drops to
   0.3-0.8 |y| per step at θ = 2-3, and every h tried is stable. PEC (one evaluation: the
   history keeps N(u^p)) is not (blow-up at h <= 1.25). Coarsest PECE matches: order 4
   h = 1.25 (167 evaluations), **order 5 h = 2, 108 evaluations, error 4.51e-9** (h = 100/47:
   102, 6.17e-9); orders 6, 7 gain little (h = 2.27: 98 evaluations, 5.7e-9; the error at large h
   falls like h^5.5 whatever the order). H1's ETDRK4: 188. solve_ivp DOP853: 761.
4. *Time* (``--timing``, fastest of 7 interleaved rounds, three repeats in one process, two
   runs). PECE5 at h = 2 from the setup (operator, φ, start-up and steps included) against
   solve_ivp DOP853 on the package's RHS (rtol 5.6e-9, atol 1.1e-9, 761 evaluations,
   4.25e-9): run A (load 2.8) CPU **3.14x / 3.45x / 3.08x** (wall 2.8-3.1x); run B (load 4.7)
   **2.64x / 2.73x / 2.47x** (wall 2.4-3.5x). In the same rounds H1's ``run(method="etdrk4")``
   1.60-1.67x (A), 1.16-1.58x (B); ETD-AB4 at h = 0.5 1.56-1.69x. From (sample, params)
   (``setup`` and the kernel tuple inside): 2.59-3.29x (A), 2.53-2.68x (B). Cost of the PECE5
   run (thread time, a quiet moment): operator 0.34 ms, the φ chain 0.79 ms, start-up (4
   ETDRK4 steps, 16 evaluations) 0.54 ms, coefficients 0.05 ms; per PECE step about
   2 x (RHS 11.7 + r2c/c2r ~12) µs + glue ~10 µs (k-last passes) + Python ~8 µs.
5. *Through run() the floor is not met.* The same run plus ``run(method="dop853",
   t_final=0.01)`` (``run``'s validation, setup and Dataset, and 13 evaluations) in each
   round: **2.05x / 2.02x / 2.18x** CPU (run B), and that is still without a step chosen from
   rtol, which needs the error constant before the run (a trial at h_0: the start-up and one
   PECE step, ~18 evaluations, and a second φ chain when h differs, ~1.5 ms). So a route
   ``run(..., method="etdab5")`` would be ~1.3x faster than the ETDRK4 route, ~2x the best
   solve_ivp, not 3x. 3x through ``run`` needs its fixed costs (run's own ~1-1.5 ms, the φ
   chain, the start-up) below ~0.5 ms in total, or a cheaper transform pair per evaluation
   (H1's note: the complex view u_x + i u_y, one c2c of 30 x 30 each way).
6. *Since then (H7, same session)*: the route exists, ``run(..., method="etdab5")`` and the default
   for one-site periodic nonlinear samples (``oddbands/dynamics/etdab.py``): the setup's objects and
   the φ / coefficient sets cached by value, the step from a trial by Milne's device (18
   evaluations). Movie 2: 124 evaluations, 2.43x / 2.64x / 2.54x (CPU and wall) the best solve_ivp
   in three interleaved runs of ``bench_stepper --only stepper_nonlinear``: the floor is still not met
   (``benchmarks/stepper_report.md``, H7's section).
"""
from __future__ import annotations

import functools
import math
import os
import sys
import time
from fractions import Fraction

import numpy as np
import scipy.linalg as sla
from scipy.integrate import solve_ivp

import oddbands as ob
from oddbands import dynamics as dyn
from oddbands import sample as smp
from oddbands.dynamics._common import setup
from oddbands.dynamics._etdkernels import _NU, _U
from oddbands.dynamics.exponential import _absmax, _c2r, _r2c, _Stepper, bloch_operator, phi_blocks
from oddbands.dynamics.system import force_function, kernel_args
from oddbands.dynamics.system import rhs as system_rhs
from oddbands.evaluator.realspace import _system, jit
from oddbands.dynamics.etdab import _correct, _soa  # the route's own passes (this prototype was promoted into it)

DEG = 16  # Taylor degree at ||B||_1 <= 1/2 (H1's choice: truncation below 1e-19 relative)
PMAX = 8  # φ_0 .. φ_7
_INV = np.array([1.0 / math.factorial(j) for j in range(DEG + PMAX + 1)])
_FACT = np.array([float(math.factorial(j)) for j in range(PMAX + 1)])


@functools.lru_cache(maxsize=16)
def ab_weights(s, shift=0):
    """(s, s) array w[j, k] = k! c_jk: B_j = h sum_k w[j, k] φ_{k+1}(hL) (exact rationals, then float).

    Nodes σ_j = shift - j: ``shift=0`` the Adams–Bashforth (explicit) set, ``shift=1`` the
    Adams–Moulton (implicit, used as a corrector) set with node 1 = t_{n+1}.
    """
    w = np.zeros((s, s))
    nodes = [shift - j for j in range(s)]
    for j in range(s):
        poly = [Fraction(1)]  # ℓ_j(σ) = prod_{i != j} (σ - σ_i) / (σ_j - σ_i), power basis, lowest first
        for i in range(s):
            if i == j:
                continue
            den = Fraction(nodes[j] - nodes[i])
            new = [Fraction(0)] * (len(poly) + 1)
            for d, c in enumerate(poly):
                new[d + 1] += c / den
                new[d] += -nodes[i] * c / den
            poly = new
        for k in range(s):
            w[j, k] = float(math.factorial(k) * poly[k])
    return w


@jit
def _phis2(blocks, h, inv, fact, deg, P, out, half):
    """φ_0..φ_{P-1}(h L̂_k) of 2 x 2 blocks into out (P, K, 2, 2): Taylor of hL̂/2^s (s >= 1), s doublings;
    the level before the last doubling, φ(hL̂/2), into half (same shape; ETDRK4's start-up needs it).

    φ_p(B) = Σ_j B^j/(j+p)!; φ_k(2z) = 2^-k [φ_0(z) φ_k(z) + Σ_{j=1..k} φ_j(z)/(k-j)!].
    """
    K = blocks.shape[0]
    pw = np.empty((deg + 1, 4), np.complex128)
    ph = np.empty((P, 4), np.complex128)
    w = np.empty(4, np.complex128)
    for k in range(K):
        a0, a1, a2, a3 = blocks[k, 0, 0] * h, blocks[k, 0, 1] * h, blocks[k, 1, 0] * h, blocks[k, 1, 1] * h
        nrm = max(abs(a0) + abs(a2), abs(a1) + abs(a3))
        s = 1
        nrm *= 0.5
        while nrm > 0.5:
            nrm *= 0.5
            s += 1
        f = 0.5 ** s
        b0, b1, b2, b3 = a0 * f, a1 * f, a2 * f, a3 * f
        p0, p1, p2, p3 = 1.0 + 0j, 0j, 0j, 1.0 + 0j
        for j in range(deg + 1):
            pw[j, 0], pw[j, 1], pw[j, 2], pw[j, 3] = p0, p1, p2, p3
            p0, p1, p2, p3 = b0 * p0 + b1 * p2, b0 * p1 + b1 * p3, b2 * p0 + b3 * p2, b2 * p1 + b3 * p3
        for q in range(P):
            for e in range(4):
                acc = 0j
                for j in range(deg, -1, -1):
                    acc += pw[j, e] * inv[j + q]
                ph[q, e] = acc
        for d in range(s):
            if d == s - 1:
                for q in range(P):
                    for e in range(4):
                        half[q, k, e // 2, e % 2] = ph[q, e]
            e0, e1, e2, e3 = ph[0, 0], ph[0, 1], ph[0, 2], ph[0, 3]
            for q in range(P - 1, -1, -1):  # highest first: it reads the lower ones
                x0, x1, x2, x3 = ph[q, 0], ph[q, 1], ph[q, 2], ph[q, 3]
                w[0], w[1] = e0 * x0 + e1 * x2, e0 * x1 + e1 * x3
                w[2], w[3] = e2 * x0 + e3 * x2, e2 * x1 + e3 * x3
                c = 0.5 ** q
                for e in range(4):
                    acc = w[e]
                    for j in range(1, q + 1):
                        acc += ph[j, e] / fact[q - j]
                    ph[q, e] = acc * c
        for q in range(P):
            for e in range(4):
                out[q, k, e // 2, e % 2] = ph[q, e]


def phis(blocks, h, P, with_half=False):
    """φ_0..φ_{P-1}(hL̂) (P, K, 2, 2), and with ``with_half`` also φ_0..φ_{P-1}(hL̂/2)."""
    out = np.empty((P,) + blocks.shape, np.complex128)
    half = np.empty_like(out)
    _phis2(blocks, float(h), _INV, _FACT, DEG, P, out, half)
    return (out, half) if with_half else out


def etdrk4_set(full, half, h):
    """H1's six ETDRK4 coefficient blocks (E2, Q, E, F1, F2, F3; see ``exponential.phi_blocks``) from
    φ(hL̂) and φ(hL̂/2) of :func:`phis` (no second chain of doublings)."""
    return np.stack([half[0], 0.5 * h * half[1], full[0], h * (full[1] - 3 * full[2] + 4 * full[3]),
                     h * (2 * full[2] - 4 * full[3]), h * (4 * full[3] - full[2])])


def ab_coefficients(blocks, h, s, shift=0):
    """(E, B): E = e^{hL̂} (K, 2, 2) and B (s, K, 2, 2), B_j = h Σ_k w_jk φ_{k+1}."""
    ph = phis(blocks, h, s + 1)
    w = ab_weights(s, shift)
    B = h * np.einsum("jk,kabc->jabc", w, ph[1:])
    return np.ascontiguousarray(ph[0]), np.ascontiguousarray(B)


@jit
def _ab_glue2(U, G, Lh, E, B, hist, idx):
    """One ETD-AB step in Fourier space, 2 x 2 blocks: N̂ = Ĝ - L̂Û into hist[idx],
    then Û <- E Û + Σ_j B_j hist[(idx - j) mod s] (over U)."""
    K, s = U.shape[0], B.shape[0]
    for k in range(K):
        x0, x1 = U[k, 0], U[k, 1]
        hist[idx, k, 0] = G[k, 0] - Lh[k, 0, 0] * x0 - Lh[k, 0, 1] * x1
        hist[idx, k, 1] = G[k, 1] - Lh[k, 1, 0] * x0 - Lh[k, 1, 1] * x1
        r0 = E[k, 0, 0] * x0 + E[k, 0, 1] * x1
        r1 = E[k, 1, 0] * x0 + E[k, 1, 1] * x1
        for j in range(s):
            i = idx - j
            if i < 0:
                i += s
            n0, n1 = hist[i, k, 0], hist[i, k, 1]
            r0 += B[j, k, 0, 0] * n0 + B[j, k, 0, 1] * n1
            r1 += B[j, k, 1, 0] * n0 + B[j, k, 1, 1] * n1
        U[k, 0], U[k, 1] = r0, r1


def if_coefficients(blocks, h, s):
    """(E, B) of the integrating-factor (Lawson) Adams–Bashforth scheme: B_j = h β_j e^{(j+1)hL̂}.

    The polynomial is through M(τ) = e^{-τL}N(t_n + τ), not N itself, so that a perturbation
    δN = J δu whose δu rotates with L is extrapolated as a constant (stability of plain AB(s)
    in hJ, whatever hL); β_j = Σ_k w_jk/(k+1)! are the classical AB weights.
    """
    E = phis(blocks, h, 1)[0]
    beta = ab_weights(s) @ np.array([1.0 / math.factorial(k + 1) for k in range(s)])
    B = np.empty((s,) + blocks.shape, np.complex128)
    Ej = E.copy()
    for j in range(s):
        B[j] = h * beta[j] * Ej
        Ej = np.einsum("kab,kbc->kac", E, Ej)
    return np.ascontiguousarray(E), B


@jit
def _hermitian(U, n2, nh, n1):
    """Project Û (K = n2 nh, m) onto the transforms of real fields: on the self-conjugate columns
    (k1 = 0, and k1 = n1/2 for even n1) of the half plane, Û(k2) and Û(-k2) are made conjugate.

    c2r reads only one of each such pair (and the real part at the self-conjugate points), so a
    non-real component of Û is invisible to g: N̂ = Ĝ - L̂Û then feeds it back as -L̂Û, the test
    problem with hN' = -hL, which a multistep extrapolation amplifies (measured: blow-up).
    """
    m = U.shape[1]
    cols = 2 if n1 % 2 == 0 else 1
    for ci in range(cols):
        c = 0 if ci == 0 else nh - 1
        for k2 in range(n2 // 2 + 1):
            a = k2 * nh + c
            b = ((n2 - k2) % n2) * nh + c
            for e in range(m):
                v = 0.5 * (U[a, e] + U[b, e].conjugate())
                U[a, e] = v
                U[b, e] = v.conjugate()


def make_etdab(s, op, args, y0, h, n_steps, threshold=1e3, coefficients=None, project=True):
    """A callable: s-step ETD-AB at h for n_steps from y0 (start-up: s - 1 ETDRK4 steps) -> (y, nfev).

    ``coefficients=if_coefficients`` runs the integrating-factor variant instead (same glue)."""
    K, m = op.blocks.shape[:2]
    assert m == 2, "prototype: one site per cell"
    n = int(np.prod(op.grid))
    n1 = op.grid[1]

    def run():
        E, B = (coefficients or ab_coefficients)(op.blocks, h, s)
        hist = np.empty((s, K, m), np.complex128)
        rk = _Stepper(op, args)
        P4 = phi_blocks(op.blocks, h)
        y = np.array(y0, float)
        rk.start(y)
        for i in range(s - 1):  # start-up: ETDRK4; its stage 0 leaves N̂(u_i) in W[_NU]
            y = rk.step(y, P4)
            hist[i] = rk.W[_NU]
        U = np.array(rk.W[_U])
        Uh = U.reshape(op.half)
        G = np.empty((K, m), np.complex128)
        Gh = G.reshape(op.half)
        x, gx = np.empty(n), np.empty(n)
        x3, g3 = x.reshape(op.grid), gx.reshape(op.grid)
        idx = s - 1
        Lh = op.blocks
        for _ in range(n_steps - (s - 1)):
            _c2r(Uh, n1, x3)
            if not _absmax(x, n) <= threshold:
                raise FloatingPointError("blow-up")
            _system(*args, x, gx)
            _r2c(g3, Gh)
            _ab_glue2(U, G, Lh, E, B, hist, idx)
            if project:
                _hermitian(U, op.half[0], op.half[1], n1)
            idx = idx + 1 if idx + 1 < s else 0
        _c2r(Uh, n1, x3)
        return x.copy(), rk.nfev + n_steps - (s - 1)
    return run


def _check_phis(blocks, h):
    """φ_0..φ_5 of a few blocks against scipy's expm of the augmented matrix (an independent route)."""
    ph, ph2 = phis(blocks, h, PMAX, with_half=True)
    assert np.abs(ph2 - phis(blocks, h / 2, PMAX)).max() < 1e-13
    P4 = phi_blocks(blocks, h)
    assert np.abs(etdrk4_set(ph, ph2, h) - P4).max() < 1e-12 * np.abs(P4).max()
    for k in (0, 1, len(blocks) // 3, len(blocks) - 1):
        Z = np.zeros((2 * PMAX, 2 * PMAX), complex)
        Z[:2, :2] = h * blocks[k]
        for j in range(PMAX - 1):
            Z[2 * j:2 * j + 2, 2 * j + 2:2 * j + 4] = np.eye(2)
        X = sla.expm(Z)
        for q in range(PMAX):
            ref = X[:2, 2 * q:2 * q + 2]
            assert np.abs(ph[q, k] - ref).max() <= 1e-13 * max(1.0, np.abs(ref).max()), (q, k)


def movie2():
    s = smp.finite_sample(ob.triangular(), (30, 30))
    P = dict(k=0.0, ko=1.0)
    u0 = dyn.plane_wave(s, (0, -1), 1, 0.2, **P).u.values
    return s, P, u0


def reference(s, P, u0, T):
    """solve_ivp DOP853 at rtol = 1e-13, atol = 2e-14 on the package's RHS (as bench_stepper), and
    the Methods RK2's final error at dt = 0.005 (the target); cached in /tmp."""
    path = "/tmp/obcache_h6/movie2_ref.npz"
    if os.path.exists(path):
        z = np.load(path)
        return z["ref"], float(z["target"])
    g = system_rhs(setup(s, P, law="nonlinear"))
    y0 = u0.ravel().copy()
    ref = solve_ivp(lambda t, y: g(y), (0.0, T), y0, method="DOP853", rtol=1e-13, atol=1e-13 * 0.2,
                    t_eval=[T]).y[:, -1]
    u2 = dyn.run(s, u0, dt=0.005, t_final=T, method="rk2", law="nonlinear", record_every=10**9,
                 progress=False, **P).u.values[-1].ravel()
    target = float(np.abs(u2 - ref).max())
    os.makedirs(os.path.dirname(path), exist_ok=True)
    np.savez(path, ref=ref, target=target)
    return ref, target


def main(argv=None):
    T = 100.0
    s, P, u0 = movie2()
    ref, target = reference(s, P, u0, T)
    st = setup(s, P, law="nonlinear")
    F = force_function(st)
    args = kernel_args(st, F)
    op, why = bloch_operator(st)
    y0 = u0.ravel().copy()
    _check_phis(op.blocks, 1.7)
    print(f"target {target:.3e}; |λ|max = {np.abs(np.linalg.eigvals(op.blocks)).max():.4f}")
    hs = [0.4, 0.5, 0.625, 0.8, 1.0, 1.25, 1.5625, 2.0, 2.5]
    best = {}
    for name, order in [(kind, o) for kind in ("ETD-AB", "IF-AB") for o in (3, 4, 5)]:
        coef = if_coefficients if name == "IF-AB" else None
        for h in hs:
            n = int(round(T / h))
            try:
                y, nfev = make_etdab(order, op, args, y0, h, n, coefficients=coef)()
                err = float(np.abs(y - ref).max())
            except FloatingPointError:
                err, nfev = np.inf, 0
            ok = err <= target
            print(f"{name}{order} h = {h:<7g} steps {n:4d} evaluations {nfev:4d} error {err:.3e} {'yes' if ok else 'no'}")
            if ok:
                best[name, order] = (h, n, nfev, err)
    try:
        make_etdab(4, op, args, y0, 0.5, 200, project=False)()
        print("ETD-AB4 h = 0.5 without the Hermitian projection: no blow-up")
    except FloatingPointError:
        print("ETD-AB4 h = 0.5 without the Hermitian projection: blow-up (max|u| > 1e3)")
    for mode in ("PEC", "PECE"):
        for order in (4, 5):
            for h in (1.0, 1.25, 1.5625, 2.0, 2.5):
                n = int(round(T / h))
                try:
                    y, nfev, d = make_pc(order, op, args, y0, h, n, mode=mode)()
                    err = float(np.abs(y - ref).max())
                except FloatingPointError:
                    err, nfev, d = np.inf, 0, np.nan
                ok = err <= target
                print(f"ETD-AB{order}/AM{order} {mode} h = {h:<7g} evaluations {nfev:4d} error {err:.3e} "
                      f"max RMS |corr - pred| {d:.1e} {'yes' if ok else 'no'}")
                if ok:
                    best[mode, order] = (h, n, nfev, err)
    return best


def make_pc(s, op, args, y0, h, n_steps, mode="PECE", threshold=1e3, project=True):
    """Predictor–corrector, numpy glue (a correctness/stability probe, not timed): ETD-AB(s) predictor,
    ETD-AM(s) corrector (nodes 1, 0, ..., 2 - s). ``PECE`` re-evaluates N at the corrected u_{n+1}
    (2 evaluations per step), ``PEC`` keeps N(u^p_{n+1}) in the history (1 per step).
    Returns a callable -> (y, nfev, max RMS |corrector - predictor| over the Fourier coefficients of the
    unnormalised transform); nfev counts one evaluation more than :func:`make_pece_soa` (N̂ at the
    start-up's end is evaluated again, not taken from the ETDRK4 stage)."""
    K, m = op.blocks.shape[:2]
    n1 = op.grid[1]
    Lh = op.blocks

    def mv(A, X):
        return np.einsum("kab,kb->ka", A, X)

    def Nhat(U):
        x = _c2r(U.reshape(op.half), n1, None).reshape(-1)
        if not _absmax(x, len(x)) <= threshold:
            raise FloatingPointError("blow-up")
        gx = np.empty_like(x)
        _system(*args, x, gx)
        return _r2c(gx.reshape(op.grid), None).reshape(-1, m) - mv(Lh, U)

    def run():
        E, Bp = ab_coefficients(op.blocks, h, s, 0)
        _, Bc = ab_coefficients(op.blocks, h, s, 1)
        rk = _Stepper(op, args)
        P4 = phi_blocks(op.blocks, h)
        y = np.array(y0, float)
        rk.start(y)
        hist = []
        for i in range(s - 1):
            y = rk.step(y, P4)
            hist.insert(0, np.array(rk.W[_NU]))  # newest first
        U = np.array(rk.W[_U])
        nfev = rk.nfev
        Nn = Nhat(U)
        nfev += 1
        hist.insert(0, Nn)
        hist = hist[:s]
        dmax = 0.0
        for _ in range(n_steps - (s - 1)):
            EU = mv(E, U)
            Up = EU + sum(mv(Bp[j], hist[j]) for j in range(s))
            Np = Nhat(Up)
            nfev += 1
            new = [Np] + hist[:s - 1]
            Uc = EU + sum(mv(Bc[j], new[j]) for j in range(s))
            dmax = max(dmax, float(np.sqrt(np.mean(np.abs(Uc - Up) ** 2))))
            U = Uc
            if project:
                _hermitian(U, op.half[0], op.half[1], n1)
            if mode == "PECE":
                Np = Nhat(U)
                nfev += 1
            hist = [Np] + hist[:s - 1]
        return _c2r(U.reshape(op.half), n1, None).reshape(-1), nfev, dmax
    return run


def stability_growth(s, thetas, ys, mode="AB"):
    """Spurious growth per step, log max|root| - max(Re y, 0), for the scalar test u' = (iθ + y)/h u (hL = iθ
    purely imaginary, as at k = 0; y = hN'), of ETD-AB(s) (``mode="AB"``) or the ETD-AB(s)/AM(s) PECE
    pair (``"PECE"``): the eigenvalues of the one-step map of (u_n, ..., u_{n-s+1}). The exact solution
    grows by Re(y) per step, so a positive entry is growth the scheme invents (a decaying y that the
    scheme leaves undamped counts as 0, not as growth). Returns (len(thetas), len(ys))."""
    wp, wc = ab_weights(s, 0), ab_weights(s, 1)
    out = np.empty((len(thetas), len(ys)))
    for a, th in enumerate(thetas):
        Z = np.zeros((s + 2, s + 2), complex)
        Z[0, 0] = 1j * th
        for j in range(s + 1):
            Z[j, j + 1] = 1.0
        ph = sla.expm(Z)[0, :s + 1]  # φ_0..φ_s(iθ)
        bp, bc = wp @ ph[1:], wc @ ph[1:]
        for c, y in enumerate(ys):
            M = np.zeros((s, s), complex)
            M[1:, :-1] = np.eye(s - 1)
            pred = bp * y
            pred[0] += ph[0]
            if mode == "AB":
                M[0] = pred
            else:  # u_{n+1} = e u_n + bc_0 y u^p + Σ_{j>=1} bc_j y u_{n+1-j}
                M[0] = bc[0] * y * pred
                M[0, 0] += ph[0]
                M[0, :s - 1] += bc[1:] * y
            out[a, c] = np.log(np.abs(np.linalg.eigvals(M)).max()) - max(y.real, 0.0)
    return out


@jit(error_model="numpy")
def _predict_soa(Ur, Gr, L, E, Bp, Bc, hist, idx, accC, Upr):
    """PECE, first pass (2 x 2 blocks, real arithmetic): N̂_n = Ĝ - L̂Û_n into hist[idx] (G the transform
    of g(u_n)), the predictor Û^p = E Û_n + Σ_j Bp_j N̂_{n-j}, and the corrector's history part
    accC = E Û_n + Σ_{j>=1} Bc_j N̂_{n+1-j}. Blocks, history and sums are k-last ("structure of arrays")
    so that the k loops run in SIMD lanes: measured 17 against 33 µs for the k-major loop (interleaved).

    Ur, Gr, Upr: (K, 4) float views [x0r, x0i, x1r, x1i]; L, E: (8, K) [entry (4) x re/im];
    Bp, Bc: (s, 8, K); hist: (s, 4, K); accC: (4, K) (the corrector's part without N̂^p)."""
    K = Ur.shape[0]
    s = Bp.shape[0]
    accP = np.empty((4, K))
    for k in range(K):
        x0r, x0i, x1r, x1i = Ur[k, 0], Ur[k, 1], Ur[k, 2], Ur[k, 3]
        hist[idx, 0, k] = Gr[k, 0] - (L[0, k] * x0r - L[1, k] * x0i + L[2, k] * x1r - L[3, k] * x1i)
        hist[idx, 1, k] = Gr[k, 1] - (L[0, k] * x0i + L[1, k] * x0r + L[2, k] * x1i + L[3, k] * x1r)
        hist[idx, 2, k] = Gr[k, 2] - (L[4, k] * x0r - L[5, k] * x0i + L[6, k] * x1r - L[7, k] * x1i)
        hist[idx, 3, k] = Gr[k, 3] - (L[4, k] * x0i + L[5, k] * x0r + L[6, k] * x1i + L[7, k] * x1r)
        e0r = E[0, k] * x0r - E[1, k] * x0i + E[2, k] * x1r - E[3, k] * x1i
        e0i = E[0, k] * x0i + E[1, k] * x0r + E[2, k] * x1i + E[3, k] * x1r
        e1r = E[4, k] * x0r - E[5, k] * x0i + E[6, k] * x1r - E[7, k] * x1i
        e1i = E[4, k] * x0i + E[5, k] * x0r + E[6, k] * x1i + E[7, k] * x1r
        accP[0, k] = e0r; accP[1, k] = e0i; accP[2, k] = e1r; accP[3, k] = e1i
        accC[0, k] = e0r; accC[1, k] = e0i; accC[2, k] = e1r; accC[3, k] = e1i
    for j in range(s):
        i = idx - j
        if i < 0:
            i += s
        H = hist[i]
        for which in range(2):
            if which == 1 and j == s - 1:
                break
            M = Bp[j] if which == 0 else Bc[j + 1]
            A = accP if which == 0 else accC
            for k in range(K):
                n0r, n0i, n1r, n1i = H[0, k], H[1, k], H[2, k], H[3, k]
                A[0, k] += M[0, k] * n0r - M[1, k] * n0i + M[2, k] * n1r - M[3, k] * n1i
                A[1, k] += M[0, k] * n0i + M[1, k] * n0r + M[2, k] * n1i + M[3, k] * n1r
                A[2, k] += M[4, k] * n0r - M[5, k] * n0i + M[6, k] * n1r - M[7, k] * n1i
                A[3, k] += M[4, k] * n0i + M[5, k] * n0r + M[6, k] * n1i + M[7, k] * n1r
    for k in range(K):
        Upr[k, 0] = accP[0, k]; Upr[k, 1] = accP[1, k]; Upr[k, 2] = accP[2, k]; Upr[k, 3] = accP[3, k]


def make_pece_soa(s, st, args, y0, h, n_steps, threshold=1e3):
    """The whole compiled PECE run from the setup ``st``: Bloch operator, one φ chain (φ_0..φ_s at hL̂ and
    hL̂/2), s - 1 ETDRK4 start-up steps, then ETD-AB(s) / ETD-AM(s) PECE steps (two evaluations, four
    transforms and the two compiled passes :func:`_predict_soa` / :func:`_correct_soa` each).
    A callable -> (y(T), nfev, Milne's largest RMS |corrector - predictor| per step, in units of u)."""
    n = st.sample.dim

    def run():
        op, _ = bloch_operator(st)
        K, m = op.blocks.shape[:2]
        n2, nh, n1 = op.half[0], op.half[1], op.grid[1]
        ph, ph2 = phis(op.blocks, h, max(s + 1, 4), with_half=True)
        flat = ph[1:s + 1].reshape(s, -1)
        Bp = _soa((h * ab_weights(s, 0) @ flat).reshape((s,) + op.blocks.shape))
        Bc = _soa((h * ab_weights(s, 1) @ flat).reshape((s,) + op.blocks.shape))
        Ls, Es = _soa(op.blocks), _soa(ph[0])
        rk = _Stepper(op, args)
        P4 = etdrk4_set(ph, ph2, h)
        hist = np.empty((s, 4, K))
        y = np.array(y0, float)
        rk.start(y)
        for i in range(s - 1):  # ETDRK4 start-up; its stage 0 leaves N̂(u_i) in W[_NU]
            y = rk.step(y, P4)
            hist[i] = rk.W[_NU].view(np.float64).reshape(K, 4).T
        U = np.array(rk.W[_U])
        Up, G = np.empty((K, m), np.complex128), np.empty((K, m), np.complex128)
        accC = np.empty((4, K))
        Uh, Uph, Gh = U.reshape(op.half), Up.reshape(op.half), G.reshape(op.half)
        Ur, Upr, Gr = (a.view(np.float64).reshape(K, 4) for a in (U, Up, G))
        x, gx = np.empty(n), np.empty(n)
        x3, g3 = x.reshape(op.grid), gx.reshape(op.grid)
        idx, dmax = s - 1, 0.0
        for _ in range(n_steps - (s - 1)):
            _c2r(Uh, n1, x3)
            if not _absmax(x, n) <= threshold:
                raise FloatingPointError("blow-up")
            _system(*args, x, gx)
            _r2c(g3, Gh)
            _predict_soa(Ur, Gr, Ls, Es, Bp, Bc, hist, idx, accC, Upr)
            _hermitian(Up, n2, nh, n1)
            _c2r(Uph, n1, x3)
            _system(*args, x, gx)
            _r2c(g3, Gh)
            dmax = max(dmax, _correct(Ur, Gr, Ls, Bc[0], accC, Upr))
            _hermitian(U, n2, nh, n1)
            idx = idx + 1 if idx + 1 < s else 0
        _c2r(Uh, n1, x3)
        return x.copy(), rk.nfev + 2 * (n_steps - (s - 1)), math.sqrt(dmax / (K * m)) / math.sqrt(n)
    return run


def stability_table(thetas=(0.5, 1.0, 2.0, 3.0, 4.5, 6.0, 9.0), radii=(0.01, 0.1)):
    """Print the worst spurious growth per step over 72 directions of y = hN' at |y| = radii, per θ = |hλ|."""
    ang = np.exp(1j * np.linspace(0, 2 * np.pi, 72, endpoint=False))
    for mode, s in (("AB", 4), ("AB", 5), ("PECE", 4), ("PECE", 5)):
        worst = [stability_growth(s, thetas, list(r * ang), mode).max(axis=1) for r in radii]
        print(f"ETD-{mode}{s}: " + "; ".join(f"θ = {t:g}: " + ", ".join(f"{w[i]:+.1e}" for w in worst)
                                          for i, t in enumerate(thetas)))


def timing(rounds=7, repeats=1):
    """CPU (this thread) and wall, fastest of ``rounds`` interleaved rounds: PECE5 h = 2 and ETD-AB4
    h = 0.5 (whole runs from the setup: operator, φ sets, start-up, steps), H1's run(method="etdrk4")
    at its matching rtol, and solve_ivp DOP853 on the package's RHS at its loosest matching rtol."""
    from benchmarks.bench_stepper import _loosest

    T = 100.0
    s, P, u0 = movie2()
    ref, target = reference(s, P, u0, T)
    st = setup(s, P, law="nonlinear")
    args = kernel_args(st, force_function(st))
    y0 = u0.ravel().copy()
    g = system_rhs(st)
    pece_soa = make_pece_soa(5, st, args, y0, 2.0, 50)
    op, _ = bloch_operator(st)
    ab4 = make_etdab(4, op, args, y0, 0.5, 200)

    def ab4_whole():
        bloch_operator(st)
        return ab4()

    def theirs(rtol):
        sol = solve_ivp(lambda t, y: g(y), (0.0, T), y0, method="DOP853", rtol=rtol, atol=0.2 * rtol, t_eval=[T])
        return sol.y[:, -1], sol.nfev
    rt, err_d, nfev_d = _loosest(theirs, ref.ravel(), target)

    def etdrk4():
        ds = dyn.run(s, u0, t_final=T, dt=T, rtol=1.8e-7, atol=3.6e-8, law="nonlinear", method="etdrk4", **P)
        return ds.u.values[-1].ravel(), ds.attrs["rhs_evaluations"]
    pece47 = make_pece_soa(5, st, args, y0, T / 47, 47)
    def pece_from_sample():  # what a route pays besides run()'s validation and Dataset: setup, kernel tuple
        st1 = setup(s, P, law="nonlinear")
        return make_pece_soa(5, st1, kernel_args(st1, force_function(st1)), y0, 2.0, 50)()
    def run_overhead():  # run()'s own fixed cost: validation, setup, Dataset (+ 13 DOP853 evaluations)
        return dyn.run(s, u0, t_final=0.01, dt=0.01, rtol=1e-3, law="nonlinear", method="dop853", **P)

    def pece_with_run_overhead():  # a lower bound for a route through run(): no step selection
        run_overhead()
        return pece_from_sample()
    rows = {"ETD-AB5/AM5 PECE, h = 2": pece_soa,
            "the same from (sample, params)": pece_from_sample,
            "the same + run(dop853, t_final=0.01)": pece_with_run_overhead,
            "ETD-AB5/AM5 PECE, h = 100/47": pece47, "ETD-AB4, h = 0.5": ab4_whole,
            "run(method='etdrk4', rtol=1.8e-7) (H1)": etdrk4,
            f"solve_ivp DOP853, package RHS, rtol = {rt:.2g}": lambda: theirs(rt)}
    for name, fn in rows.items():
        out = fn()
        print(f"{name}: evaluations {out[1]}, error {np.abs(out[0] - ref.ravel()).max():.3e}")
    for rep in range(repeats):
        wall = {k: np.inf for k in rows}
        cpu = dict(wall)
        for _ in range(rounds):
            for name, fn in rows.items():
                c, w = time.thread_time(), time.perf_counter()
                fn()
                wall[name] = min(wall[name], time.perf_counter() - w)
                cpu[name] = min(cpu[name], time.thread_time() - c)
        base = f"solve_ivp DOP853, package RHS, rtol = {rt:.2g}"
        print(f"repeat {rep + 1}: load {os.getloadavg()[0]:.1f}")
        for name in rows:
            print(f"  {name:45s} CPU {cpu[name] * 1e3:7.2f} ms  wall {wall[name] * 1e3:7.2f} ms   "
                  f"solve_ivp/this: CPU {cpu[base] / cpu[name]:.2f}x, wall {wall[base] / wall[name]:.2f}x")


if __name__ == "__main__":
    if "--timing" in sys.argv:
        timing(repeats=3)
    elif "--stability" in sys.argv:
        stability_table()
    else:
        main(sys.argv[1:])
