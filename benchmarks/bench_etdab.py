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
kernel, extended to φ_5).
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
from oddbands.dynamics.exponential import _Stepper, _c2r, _r2c, bloch_operator, phi_blocks
from oddbands.dynamics._etdkernels import _NU, _U
from oddbands.dynamics.system import kernel_args, force_function, rhs as system_rhs
from oddbands.evaluator.realspace import _system, jit
from oddbands.dynamics.exponential import _absmax

DEG = 16  # Taylor degree at ||B||_1 <= 1/2 (H1's choice: truncation below 1e-19 relative)
PMAX = 6  # φ_0 .. φ_5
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


def stability_radius(s, thetas, n_dir=72, r_max=3.0):
    """Largest r such that every root of the ETD-AB(s) recurrence for u' = iθ/h u + (λ'/h) u with
    |hλ'| <= r (all directions) has modulus <= 1 + 1e-12, for each hL = iθ (scalar test problem).

    r^s = e^{iθ} r^{s-1} + Σ_j b_j(iθ) y r^{s-1-j}, y = hλ'. Bisection on |y| per direction.
    """
    w = ab_weights(s)
    out = []
    for th in thetas:
        z = 1j * th
        Z = np.zeros((s + 2, s + 2), complex)
        Z[0, 0] = z
        for j in range(s + 1):
            Z[j, j + 1] = 1.0
        X = sla.expm(Z)
        ph = X[0, 1:s + 1]  # φ_1..φ_s (z)
        b = w @ ph  # b_j = Σ_k w_jk φ_{k+1}
        e = np.exp(z)

        def maxroot(y):
            c = np.zeros(s + 1, complex)
            c[0] = 1.0
            c[1] = -(e + b[0] * y)
            c[2:] = -b[1:] * y
            return np.abs(np.roots(c)).max()
        rads = []
        for ang in np.linspace(0, 2 * np.pi, n_dir, endpoint=False):
            d = np.exp(1j * ang)
            if maxroot(1e-9 * d) > 1 + 1e-12 and maxroot(1e-6 * d) > 1:
                rads.append(0.0)
                continue
            lo, hi = 0.0, r_max
            if maxroot(hi * d) <= 1 + 1e-12:
                rads.append(hi)
                continue
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if maxroot(mid * d) <= 1 + 1e-12 else (lo, mid)
            rads.append(lo)
        out.append(rads)
    return np.array(out)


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
    return best


def make_pc(s, op, args, y0, h, n_steps, mode="PECE", threshold=1e3, project=True):
    """Predictor–corrector, numpy glue (a correctness/stability probe, not timed): ETD-AB(s) predictor,
    ETD-AM(s) corrector (nodes 1, 0, ..., 2 - s). ``PECE`` re-evaluates N at the corrected u_{n+1}
    (2 evaluations per step), ``PEC`` keeps N(u^p_{n+1}) in the history (1 per step).
    Returns a callable -> (y, nfev, max RMS |corrector - predictor|)."""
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


def stability_growth(s, thetas, eps, mode="AB"):
    """Spurious growth per step, log max|root| - Re(y), of the scalar test u' = (iθ + y)/h u with
    y = i eps (a conservative perturbation: the exact |u| is constant), for ETD-AB(s)."""
    w = ab_weights(s)
    out = []
    for th in thetas:
        z = 1j * th
        Z = np.zeros((s + 2, s + 2), complex)
        Z[0, 0] = z
        for j in range(s + 1):
            Z[j, j + 1] = 1.0
        ph = sla.expm(Z)[0, 1:s + 1]
        b = w @ ph
        row = []
        for y in eps:
            c = np.zeros(s + 1, complex)
            c[0] = 1.0
            c[1] = -(np.exp(z) + b[0] * y)
            c[2:] = -b[1:] * y
            row.append(np.log(np.abs(np.roots(c)).max()) - y.real)
        out.append(row)
    return np.array(out)


@jit
def _pece_predict(U, G, Lh, E, Bp, hist, idx, EU, Up):
    """PECE, first pass, 2 x 2 blocks: N̂_n = Ĝ - L̂Û_n into hist[idx] (G = transform of g(u_n)),
    then EU = E Û_n and the predictor Û^p = EU + Σ_j Bp_j N̂_{n-j}."""
    K, s = U.shape[0], Bp.shape[0]
    for k in range(K):
        x0, x1 = U[k, 0], U[k, 1]
        hist[idx, k, 0] = G[k, 0] - Lh[k, 0, 0] * x0 - Lh[k, 0, 1] * x1
        hist[idx, k, 1] = G[k, 1] - Lh[k, 1, 0] * x0 - Lh[k, 1, 1] * x1
        e0 = E[k, 0, 0] * x0 + E[k, 0, 1] * x1
        e1 = E[k, 1, 0] * x0 + E[k, 1, 1] * x1
        EU[k, 0], EU[k, 1] = e0, e1
        for j in range(s):
            i = idx - j
            if i < 0:
                i += s
            n0, n1 = hist[i, k, 0], hist[i, k, 1]
            e0 += Bp[j, k, 0, 0] * n0 + Bp[j, k, 0, 1] * n1
            e1 += Bp[j, k, 1, 0] * n0 + Bp[j, k, 1, 1] * n1
        Up[k, 0], Up[k, 1] = e0, e1


@jit
def _pece_correct(U, G, Lh, Bc, hist, idx, EU, Up):
    """PECE, second pass: N̂^p = Ĝ - L̂Û^p (G = transform of g(u^p)), the corrector
    Û_{n+1} = EU + Bc_0 N̂^p + Σ_{j>=1} Bc_j N̂_{n+1-j} into U; returns Σ |Û_{n+1} - Û^p|² (Milne)."""
    K, s = U.shape[0], Bc.shape[0]
    d = 0.0
    for k in range(K):
        x0, x1 = Up[k, 0], Up[k, 1]
        n0 = G[k, 0] - Lh[k, 0, 0] * x0 - Lh[k, 0, 1] * x1
        n1 = G[k, 1] - Lh[k, 1, 0] * x0 - Lh[k, 1, 1] * x1
        r0 = EU[k, 0] + Bc[0, k, 0, 0] * n0 + Bc[0, k, 0, 1] * n1
        r1 = EU[k, 1] + Bc[0, k, 1, 0] * n0 + Bc[0, k, 1, 1] * n1
        for j in range(1, s):
            i = idx - j + 1
            if i < 0:
                i += s
            n0, n1 = hist[i, k, 0], hist[i, k, 1]
            r0 += Bc[j, k, 0, 0] * n0 + Bc[j, k, 0, 1] * n1
            r1 += Bc[j, k, 1, 0] * n0 + Bc[j, k, 1, 1] * n1
        d += abs(r0 - x0) ** 2 + abs(r1 - x1) ** 2
        U[k, 0], U[k, 1] = r0, r1
    return d


def make_pece_fast(s, st, args, y0, h, n_steps, threshold=1e3):
    """The whole compiled PECE run from the setup ``st``: Bloch operator, φ sets, s - 1 ETDRK4
    start-up steps, then ETD-AB(s) / ETD-AM(s) PECE steps (two evaluations, four transforms,
    two compiled passes each). A callable -> (y(T), nfev, Milne's RMS |corrector - predictor| max)."""
    n = st.sample.dim

    def run():
        op, _ = bloch_operator(st)
        K, m = op.blocks.shape[:2]
        n2, nh, n1 = op.half[0], op.half[1], op.grid[1]
        ph = phis(op.blocks, h, s + 1)
        wp, wc = ab_weights(s, 0), ab_weights(s, 1)
        E = ph[0]
        flat = ph[1:].reshape(s, -1)
        Bp = (h * wp @ flat).reshape((s,) + op.blocks.shape)
        Bc = (h * wc @ flat).reshape((s,) + op.blocks.shape)
        rk = _Stepper(op, args)
        P4 = phi_blocks(op.blocks, h)
        hist = np.empty((s, K, m), np.complex128)
        y = np.array(y0, float)
        rk.start(y)
        for i in range(s - 1):  # ETDRK4 start-up; its stage 0 leaves N̂(u_i) in W[_NU]
            y = rk.step(y, P4)
            hist[i] = rk.W[_NU]
        U = np.array(rk.W[_U])
        EU, Up, G = (np.empty((K, m), np.complex128) for _ in range(3))
        Uh, Uph, Gh = U.reshape(op.half), Up.reshape(op.half), G.reshape(op.half)
        x, gx = np.empty(n), np.empty(n)
        x3, g3 = x.reshape(op.grid), gx.reshape(op.grid)
        idx, dmax = s - 1, 0.0
        for _ in range(n_steps - (s - 1)):
            _c2r(Uh, n1, x3)
            if not _absmax(x, n) <= threshold:
                raise FloatingPointError("blow-up")
            _system(*args, x, gx)
            _r2c(g3, Gh)
            _pece_predict(U, G, op.blocks, E, Bp, hist, idx, EU, Up)
            _hermitian(Up, n2, nh, n1)
            _c2r(Uph, n1, x3)
            _system(*args, x, gx)
            _r2c(g3, Gh)
            d = _pece_correct(U, G, op.blocks, Bc, hist, idx, EU, Up)
            _hermitian(U, n2, nh, n1)
            dmax = max(dmax, d)
            idx = idx + 1 if idx + 1 < s else 0
        _c2r(Uh, n1, x3)
        return x.copy(), rk.nfev + 2 * (n_steps - (s - 1)), math.sqrt(dmax / (K * m)) / math.sqrt(n)
    return run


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
    pece = make_pece_real(5, st, args, y0, 2.0, 50)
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
    pece47 = make_pece_real(5, st, args, y0, T / 47, 47)
    rows = {"ETD-AB5/AM5 PECE, h = 2": pece, "ETD-AB5/AM5 PECE, h = 100/47": pece47, "ETD-AB4, h = 0.5": ab4_whole,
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


@jit
def _mv_acc(M, j, k, x0r, x0i, x1r, x1i, a0r, a0i, a1r, a1i):
    """(a0, a1) + M[j, k] @ (x0, x1) in real arithmetic; M a float view (.., K, 2, 2, 2) of complex blocks."""
    br, bi = M[j, k, 0, 0, 0], M[j, k, 0, 0, 1]
    a0r += br * x0r - bi * x0i
    a0i += br * x0i + bi * x0r
    br, bi = M[j, k, 0, 1, 0], M[j, k, 0, 1, 1]
    a0r += br * x1r - bi * x1i
    a0i += br * x1i + bi * x1r
    br, bi = M[j, k, 1, 0, 0], M[j, k, 1, 0, 1]
    a1r += br * x0r - bi * x0i
    a1i += br * x0i + bi * x0r
    br, bi = M[j, k, 1, 1, 0], M[j, k, 1, 1, 1]
    a1r += br * x1r - bi * x1i
    a1i += br * x1i + bi * x1r
    return a0r, a0i, a1r, a1i


@jit
def _pece_predict_r(U, G, LE, Bp, Bc, hist, idx, CU, Up):
    """:func:`_pece_predict` in real arithmetic on float views (complex (K, 2) -> (K, 2, 2)), fused with
    the corrector's history part: LE = (L̂, E) (2, K, 2, 2, 2); CU = E Û_n + Σ_{j>=1} Bc_j N̂_{n+1-j}
    (everything of the corrector but its N̂^p term), Up = E Û_n + Σ_j Bp_j N̂_{n-j}."""
    K, s = U.shape[0], Bp.shape[0]
    for k in range(K):
        x0r, x0i, x1r, x1i = U[k, 0, 0], U[k, 0, 1], U[k, 1, 0], U[k, 1, 1]
        n0r, n0i, n1r, n1i = _mv_acc(LE, 0, k, x0r, x0i, x1r, x1i, 0.0, 0.0, 0.0, 0.0)
        hist[idx, k, 0, 0] = G[k, 0, 0] - n0r
        hist[idx, k, 0, 1] = G[k, 0, 1] - n0i
        hist[idx, k, 1, 0] = G[k, 1, 0] - n1r
        hist[idx, k, 1, 1] = G[k, 1, 1] - n1i
        e0r, e0i, e1r, e1i = _mv_acc(LE, 1, k, x0r, x0i, x1r, x1i, 0.0, 0.0, 0.0, 0.0)
        p0r, p0i, p1r, p1i = e0r, e0i, e1r, e1i
        for j in range(s):
            i = idx - j
            if i < 0:
                i += s
            h0r, h0i, h1r, h1i = hist[i, k, 0, 0], hist[i, k, 0, 1], hist[i, k, 1, 0], hist[i, k, 1, 1]
            p0r, p0i, p1r, p1i = _mv_acc(Bp, j, k, h0r, h0i, h1r, h1i, p0r, p0i, p1r, p1i)
            if j < s - 1:
                e0r, e0i, e1r, e1i = _mv_acc(Bc, j + 1, k, h0r, h0i, h1r, h1i, e0r, e0i, e1r, e1i)
        CU[k, 0, 0], CU[k, 0, 1], CU[k, 1, 0], CU[k, 1, 1] = e0r, e0i, e1r, e1i
        Up[k, 0, 0], Up[k, 0, 1], Up[k, 1, 0], Up[k, 1, 1] = p0r, p0i, p1r, p1i


@jit
def _pece_correct_r(U, G, LE, Bc, CU, Up):
    """Û_{n+1} = CU + Bc_0 (Ĝ - L̂Û^p) into U (float views); returns Σ |Û_{n+1} - Û^p|² (Milne)."""
    K = U.shape[0]
    d = 0.0
    for k in range(K):
        x0r, x0i, x1r, x1i = Up[k, 0, 0], Up[k, 0, 1], Up[k, 1, 0], Up[k, 1, 1]
        l0r, l0i, l1r, l1i = _mv_acc(LE, 0, k, x0r, x0i, x1r, x1i, 0.0, 0.0, 0.0, 0.0)
        n0r, n0i, n1r, n1i = G[k, 0, 0] - l0r, G[k, 0, 1] - l0i, G[k, 1, 0] - l1r, G[k, 1, 1] - l1i
        r0r, r0i, r1r, r1i = _mv_acc(Bc, 0, k, n0r, n0i, n1r, n1i, CU[k, 0, 0], CU[k, 0, 1], CU[k, 1, 0],
                                     CU[k, 1, 1])
        d += (r0r - x0r) ** 2 + (r0i - x0i) ** 2 + (r1r - x1r) ** 2 + (r1i - x1i) ** 2
        U[k, 0, 0], U[k, 0, 1], U[k, 1, 0], U[k, 1, 1] = r0r, r0i, r1r, r1i
    return d


def _fv(a):
    """Float view of a complex array: (..., ) -> (..., 2)."""
    return a.view(np.float64).reshape(a.shape + (2,))


def make_pece_real(s, st, args, y0, h, n_steps, threshold=1e3, shared=True):
    """:func:`make_pece_fast` with the real-arithmetic fused passes (same sums, same results to round-off)."""
    n = st.sample.dim

    def run():
        op, _ = bloch_operator(st)
        K, m = op.blocks.shape[:2]
        n2, nh, n1 = op.half[0], op.half[1], op.grid[1]
        ph, ph2 = phis(op.blocks, h, max(s + 1, 4), with_half=True)
        flat = ph[1:s + 1].reshape(s, -1)
        Bp = _fv((h * ab_weights(s, 0) @ flat).reshape((s,) + op.blocks.shape))
        Bc = _fv((h * ab_weights(s, 1) @ flat).reshape((s,) + op.blocks.shape))
        LE = _fv(np.stack([op.blocks, ph[0]]))
        rk = _Stepper(op, args)
        P4 = etdrk4_set(ph, ph2, h) if shared else phi_blocks(op.blocks, h)
        hist_c = np.empty((s, K, m), np.complex128)
        y = np.array(y0, float)
        rk.start(y)
        for i in range(s - 1):  # ETDRK4 start-up; its stage 0 leaves N̂(u_i) in W[_NU]
            y = rk.step(y, P4)
            hist_c[i] = rk.W[_NU]
        U = np.array(rk.W[_U])
        CU, Up, G = (np.empty((K, m), np.complex128) for _ in range(3))
        Uh, Uph, Gh = U.reshape(op.half), Up.reshape(op.half), G.reshape(op.half)
        Ur, Upr, Gr, CUr, hist = _fv(U), _fv(Up), _fv(G), _fv(CU), _fv(hist_c)
        x, gx = np.empty(n), np.empty(n)
        x3, g3 = x.reshape(op.grid), gx.reshape(op.grid)
        idx, dmax = s - 1, 0.0
        for _ in range(n_steps - (s - 1)):
            _c2r(Uh, n1, x3)
            if not _absmax(x, n) <= threshold:
                raise FloatingPointError("blow-up")
            _system(*args, x, gx)
            _r2c(g3, Gh)
            _pece_predict_r(Ur, Gr, LE, Bp, Bc, hist, idx, CUr, Upr)
            _hermitian(Up, n2, nh, n1)
            _c2r(Uph, n1, x3)
            _system(*args, x, gx)
            _r2c(g3, Gh)
            dmax = max(dmax, _pece_correct_r(Ur, Gr, LE, Bc, CUr, Upr))
            _hermitian(U, n2, nh, n1)
            idx = idx + 1 if idx + 1 < s else 0
        _c2r(Uh, n1, x3)
        return x.copy(), rk.nfev + 2 * (n_steps - (s - 1)), math.sqrt(dmax / (K * m)) / math.sqrt(n)
    return run


if __name__ == "__main__":
    if "--timing" in sys.argv:
        timing(repeats=3)
    else:
        main(sys.argv[1:])
