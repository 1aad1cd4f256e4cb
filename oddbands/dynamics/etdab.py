r"""``run(..., rtol=..., method="etdab5")``: an exponential Adams predictor–corrector over Bloch blocks.

The overdamped periodic system is split as in :mod:`oddbands.dynamics.exponential`,
:math:`\dot u = Lu + N(u)`, :math:`L = -D/\gamma` exact block by block. With
:math:`\int_0^h e^{(h-\tau)L}\tau^k/k!\,d\tau = h^{k+1}\varphi_{k+1}(hL)` and the polynomial
through s values of :math:`\hat N` (Cox & Matthews, J. Comput. Phys. 176, 430 (2002), §2):

.. math::

    \hat u^p_{n+1} &= e^{hL}\hat u_n + \sum_{j<s} B^p_j\hat N_{n-j}, &
    \hat u_{n+1} &= e^{hL}\hat u_n + B^c_0\hat N(u^p_{n+1}) + \sum_{1\le j<s} B^c_j\hat N_{n+1-j},

:math:`B_j = h\sum_{k<s}k!\,c_{jk}\varphi_{k+1}(hL)`, :math:`c_{jk}` the power-basis coefficients
of the Lagrange polynomial :math:`\ell_j(\sigma)` on the nodes σ = 0, -1, ..., 1-s (predictor,
ETD-Adams–Bashforth) or 1, 0, ..., 2-s (corrector, ETD-Adams–Moulton), as exact fractions
(:func:`weights`). s = 5: order 5; PECE, two evaluations of g per step (N re-evaluated at the
corrected state: the PEC variant, one evaluation, blows up on Movie 2, and ETD-AB alone is
unstable on its purely imaginary spectrum for |hλ| ≈ 1-4.5; measured in
``benchmarks/bench_etdab.py``). With :math:`N \equiv 0` every step is the exact propagator.

Two things the scheme needs. (1) *The history is projected onto transforms of real fields*
(:func:`_hermitian`): c2r reads one of each conjugate pair on the self-conjugate columns of
the half plane, so a non-real part of :math:`\hat u` is invisible to g and returns as
:math:`-\hat L\hat u` through :math:`\hat N = \hat G - \hat L\hat u`, which the extrapolation
amplifies (without the projection: blow-up). (2) *A start*: the first s - 1 steps are
ETDRK4 (:class:`oddbands.dynamics.exponential._Stepper`) at the same h; its stage 0 leaves
:math:`\hat N(u_i)` in its work array.

The step, from the tolerance (fixed for the run). A trial at :math:`h_0 = 8/\max_k\|\hat L_k\|_1`
(the ETDRK4 pilot's): the start-up and one PECE step; Milne's device gives the local error
of the corrector, :math:`\ell \approx \frac{|C_c|}{|C_p - C_c|}\,\mathrm{rms}(u - u^p)`
with the classical constants :math:`C_p = 95/288`, :math:`C_c = -3/160` of AB5 / AM5
(exact in the limit hL → 0; an estimate here). The global error is modelled as the local
errors added up, :math:`E(h) = t_f\,C h^5`; the run takes the largest h with
:math:`E(h) \le` ``SAFETY`` (atol + rtol rms(y0)), a whole number of steps per snapshot
interval (trusted up to 2 h_0; beyond, one more trial at the larger step). The trial's
evaluations are counted. During the run the same device gives each step's local estimate;
their sum is the attr ``error_estimate`` (RMS).

Stability is the catch. The scheme treats :math:`N` explicitly, and the PECE pair's stability in
:math:`hN'` is not uniform in :math:`|h\lambda|` (``benchmarks/bench_etdab.py``'s scalar table).
Movie 2 (a long plane wave on the 30 x 30 torus) is stable at h = 2; a 6 x 6 torus wave at the
same strain is stable at h = 2 over t = 1000 but blows up at h = 1, and a wave with noise 1e-3
grows at every h >= 0.5 (``tests/test_etdab.py``). So each step's Milne estimate is compared with
the trial's :math:`Ch^6`: past ``GROWTH`` = 100 times it (or non-finite), the run stops with
status ``UNSTABLE`` and ``run`` restarts with DOP853 (all evaluations counted, the reason in
``route_choice``). The ETDRK4 start's own error is not in ``error_estimate``. The guard catches a
fast blow-up, not a parasitic mode growing slowly within the factor 100, so the route is *opt-in
only* (``method="etdab5"``): ``run``'s default is ETDRK4 or DOP853.

Measured (Movie 2 at the Methods RK2's error, rtol = 10^-6.5): 124 evaluations (18 of them the
trial), h = 100/49, error 5.0e-9, estimate 4.6e-8 (9x the true error). Cost: ~73 µs per
PECE step (2 x (RHS 13 + r2c 7 + c2r 8) + the passes 17), the trial 0.7 ms, the ETDRK4 start
0.56 ms; the coefficient blocks (1.6 ms) and the ETDRK4 set are cached per (operator, h).

Scope: one site per cell (2 x 2 blocks; the compiled passes are unrolled for them), equal
snapshot intervals. Anything else is a ValueError naming the reason.
"""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .._cache import cached
from ..evaluator.realspace import _images_ok, jit, overdamped_kernel
from ._prepared import phi_set
from ._etdkernels import _NU, _U
from .exponential import _absmax, _c2r, _image_safe_amplitude, _r2c, _rms, _Stepper

__all__ = ["weights", "unsuitable", "coefficients", "Trial", "etdab5_integrate", "ORDER", "SAFETY", "MILNE"]

#: steps in the history = order
ORDER = 5
#: the step is chosen for SAFETY times the tolerance (the error model is an estimate)
SAFETY = 0.5
#: Milne's factor |C_c| / |C_p - C_c| for AB5 (C_p = 95/288) and AM5 (C_c = -3/160)
MILNE = float(Fraction(3, 160) / (Fraction(95, 288) + Fraction(3, 160)))
OK, BLOWUP, IMAGE, UNSTABLE = 0, 1, 2, 4
#: a step whose Milne estimate exceeds GROWTH times the trial's C h^6 stops the run (status UNSTABLE):
#: the fixed step is unstable for this state (measured: a broad-band state on a k = 0 torus, where
#: h |N'| is not small for the fast modes, grows at every h >= 0.5), and ``run`` falls back to DOP853
GROWTH = 100.0
_DEG, _P = 16, ORDER + 1  # Taylor degree at ||B||_1 <= 1/2 (as the ETDRK4 kernel), φ_0..φ_5
_INV = np.array([1.0 / math.factorial(j) for j in range(_DEG + _P + 1)])
_FACT = np.array([float(math.factorial(j)) for j in range(_P + 1)])


def weights(s, shift):
    """(s, s) w[j, k] = k! c_jk (exact fractions, then float): B_j = h Σ_k w[j, k] φ_{k+1}(hL).

    Nodes σ_j = shift - j: ``shift=0`` ETD-Adams–Bashforth, ``shift=1`` ETD-Adams–Moulton.
    """
    w = np.zeros((s, s))
    nodes = [shift - j for j in range(s)]
    for j in range(s):
        poly = [Fraction(1)]  # ℓ_j(σ) = Π_{i≠j} (σ - σ_i)/(σ_j - σ_i), power basis, lowest degree first
        for i in range(s):
            if i != j:
                den = Fraction(nodes[j] - nodes[i])
                new = [Fraction(0)] * (len(poly) + 1)
                for d, c in enumerate(poly):
                    new[d + 1] += c / den
                    new[d] -= nodes[i] * c / den
                poly = new
        for k in range(s):
            w[j, k] = float(math.factorial(k) * poly[k])
    return w


def unsuitable(op, t_out):
    """Why the route cannot take this operator / schedule (a short reason), or None."""
    if op.blocks.shape[1] != 2:
        return f"one site per cell only ({op.blocks.shape[1] // 2} sites: 2 x 2 blocks are compiled)"
    iv = np.diff(t_out)
    if np.abs(iv - iv[0]).max() > 1e-12 * iv[0]:
        return "the snapshot intervals differ (t_final is not a whole number of intervals dt)"
    return None


@jit
def _phis2(blocks, h, inv, fact, deg, P, out):
    """φ_0..φ_{P-1}(h L̂_k) of 2 x 2 blocks into out (P, K, 2, 2): Taylor of hL̂/2^s, then s doublings
    φ_k(2z) = 2^-k [φ_0(z) φ_k(z) + Σ_{j=1..k} φ_j(z)/(k-j)!] (no division by λ)."""
    K = blocks.shape[0]
    pw = np.empty((deg + 1, 4), np.complex128)
    ph = np.empty((P, 4), np.complex128)
    w = np.empty(4, np.complex128)
    for k in range(K):
        a0, a1, a2, a3 = blocks[k, 0, 0] * h, blocks[k, 0, 1] * h, blocks[k, 1, 0] * h, blocks[k, 1, 1] * h
        nrm = 0.5 * max(abs(a0) + abs(a2), abs(a1) + abs(a3))
        s = 1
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
        for _ in range(s):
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


def phis(blocks, h):
    """φ_0..φ_5(h L̂) of 2 x 2 blocks (K, 2, 2): shape (6, K, 2, 2)."""
    out = np.empty((_P,) + blocks.shape, np.complex128)
    _phis2(blocks, float(h), _INV, _FACT, _DEG, _P, out)
    return out


def _soa(M):
    """Complex blocks (..., K, 2, 2) -> float (..., 8, K), k last (the compiled passes run over k in SIMD)."""
    f = M.view(np.float64).reshape(M.shape[:-3] + (M.shape[-3], 8))
    return np.ascontiguousarray(np.moveaxis(f, -1, -2))


class _Coefficients:
    """Ls, Es (8, K); Bp, Bc (s, 8, K): L̂, e^{hL̂} and the predictor / corrector blocks, k last."""

    __slots__ = ("Ls", "Es", "Bp", "Bc")

    def __init__(self, blocks, h):
        ph = phis(blocks, h)
        flat = ph[1:ORDER + 1].reshape(ORDER, -1)
        shape = (ORDER,) + blocks.shape
        self.Bp = _soa((h * weights(ORDER, 0) @ flat).reshape(shape))
        self.Bc = _soa((h * weights(ORDER, 1) @ flat).reshape(shape))
        self.Ls, self.Es = _soa(blocks), _soa(np.ascontiguousarray(ph[0]))


@cached(maxsize=32)
def _coefficients(op, h):
    return _Coefficients(op.blocks, h)


def coefficients(op, h):
    """The step's coefficient blocks of a (cached) Bloch operator, cached per (operator, h)."""
    return _coefficients(op, float(h))


@jit
def _hermitian(U, n2, nh, n1):
    """Project Û (K = n2 nh, m) onto the transforms of real fields: on the self-conjugate columns
    (k1 = 0, and k1 = n1/2 for even n1) Û(k2) and Û(-k2) are made conjugate (see the module docstring)."""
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


@jit(error_model="numpy")
def _predict(Ur, Gr, L, E, Bp, Bc, hist, idx, accC, accP, Upr):
    """First pass of a PECE step (2 x 2 blocks, real arithmetic, k last): N̂_n = Ĝ - L̂Û_n into hist[idx]
    (Ĝ the transform of g(u_n)), the predictor Û^p = E Û_n + Σ_j Bp_j N̂_{n-j} into Upr, and the
    corrector's known part accC = E Û_n + Σ_{j>=1} Bc_j N̂_{n+1-j}.

    Ur, Gr, Upr: (K, 4) float views [x0r, x0i, x1r, x1i]; L, E: (8, K); Bp, Bc: (s, 8, K);
    hist: (s, 4, K) (a ring, hist[idx] newest); accC, accP: (4, K).
    """
    K = Ur.shape[0]
    s = Bp.shape[0]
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
        accP[0, k], accP[1, k], accP[2, k], accP[3, k] = e0r, e0i, e1r, e1i
        accC[0, k], accC[1, k], accC[2, k], accC[3, k] = e0r, e0i, e1r, e1i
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
        Upr[k, 0], Upr[k, 1], Upr[k, 2], Upr[k, 3] = accP[0, k], accP[1, k], accP[2, k], accP[3, k]


@jit(error_model="numpy")
def _correct(Ur, Gr, L, B0, accC, Upr):
    """Û_{n+1} = accC + Bc_0 (Ĝ - L̂Û^p) into Ur (Ĝ the transform of g(u^p)); returns Σ |Û_{n+1} - Û^p|²."""
    K = Ur.shape[0]
    d = 0.0
    for k in range(K):
        x0r, x0i, x1r, x1i = Upr[k, 0], Upr[k, 1], Upr[k, 2], Upr[k, 3]
        n0r = Gr[k, 0] - (L[0, k] * x0r - L[1, k] * x0i + L[2, k] * x1r - L[3, k] * x1i)
        n0i = Gr[k, 1] - (L[0, k] * x0i + L[1, k] * x0r + L[2, k] * x1i + L[3, k] * x1r)
        n1r = Gr[k, 2] - (L[4, k] * x0r - L[5, k] * x0i + L[6, k] * x1r - L[7, k] * x1i)
        n1i = Gr[k, 3] - (L[4, k] * x0i + L[5, k] * x0r + L[6, k] * x1i + L[7, k] * x1r)
        r0r = accC[0, k] + B0[0, k] * n0r - B0[1, k] * n0i + B0[2, k] * n1r - B0[3, k] * n1i
        r0i = accC[1, k] + B0[0, k] * n0i + B0[1, k] * n0r + B0[2, k] * n1i + B0[3, k] * n1r
        r1r = accC[2, k] + B0[4, k] * n0r - B0[5, k] * n0i + B0[6, k] * n1r - B0[7, k] * n1i
        r1i = accC[3, k] + B0[4, k] * n0i + B0[5, k] * n0r + B0[6, k] * n1i + B0[7, k] * n1r
        d += (r0r - x0r) ** 2 + (r0i - x0i) ** 2 + (r1r - x1r) ** 2 + (r1i - x1i) ** 2
        Ur[k, 0], Ur[k, 1], Ur[k, 2], Ur[k, 3] = r0r, r0i, r1r, r1i
    return d


class _Multistep:
    """PECE steps of one setup at one h: the ETDRK4 start, then two evaluations per step (fixed buffers).

    ``step()`` advances Û (``self.U``) by one step and returns Milne's local error estimate (RMS, units
    of u); ``state(out)`` writes u into ``out``. The transforms are unnormalised: by Parseval
    Σ_x |u_x|² = Σ_k |Û_k|² / (N1 N2) over the full plane, about twice the half plane's sum, so the
    RMS over the 2N components is sqrt(2 Σ_half |ΔÛ|² / (N1 N2 2N)) (the self-conjugate columns,
    counted once, are ignored: an estimate).
    """

    def __init__(self, op, args, h, y0):
        self.op, self.args, self.h = op, args, h
        self.rhs, self.rhs_args = overdamped_kernel(args)  # g without the law branch's dispatch
        K = op.blocks.shape[0]
        self.c = coefficients(op, h)
        n = int(np.prod(op.grid))
        self.n, self.K = n, K
        self.hist = np.empty((ORDER, 4, K))
        rk = _Stepper(op, args)
        P4 = phi_set(op, h)
        y = np.array(y0, dtype=float)
        rk.start(y)
        self.startup = []  # u_1 .. u_{s-1} (snapshots may fall on them)
        for i in range(ORDER - 1):  # ETDRK4 start; its stage 0 leaves N̂(u_i) in W[_NU]
            y = rk.step(y, P4)
            self.startup.append(y)
            self.hist[i] = rk.W[_NU].view(np.float64).reshape(K, 4).T
        self.nfev = rk.nfev
        self.U = np.array(rk.W[_U])
        self.Up, self.G = np.empty_like(self.U), np.empty_like(self.U)
        self.accC, self.accP = np.empty((4, K)), np.empty((4, K))
        self.Uh, self.Uph, self.Gh = (a.reshape(op.half) for a in (self.U, self.Up, self.G))
        self.Ur, self.Upr, self.Gr = (a.view(np.float64).reshape(K, 4) for a in (self.U, self.Up, self.G))
        self.x, self.gx = np.empty(n), np.empty(n)
        self.x3, self.g3 = self.x.reshape(op.grid), self.gx.reshape(op.grid)
        self.idx = ORDER - 1
        self.scale = math.sqrt(2.0 / (op.grid[0] * op.grid[1] * n))  # Parseval, see the class docstring

    def state(self, out=None):
        """u at the current step (into out, (2N,), if given; else the internal buffer)."""
        _c2r(self.Uh, self.op.grid[1], self.x3)
        if out is not None:
            out[:] = self.x
        return self.x

    def step(self):
        """One PECE step (x must hold u_n: :meth:`state` first); Milne's local estimate of the step."""
        c, n1, half = self.c, self.op.grid[1], self.op.half
        self.rhs(*self.rhs_args, self.x, self.gx)
        _r2c(self.g3, self.Gh)
        _predict(self.Ur, self.Gr, c.Ls, c.Es, c.Bp, c.Bc, self.hist, self.idx, self.accC, self.accP, self.Upr)
        _hermitian(self.Up, half[0], half[1], n1)
        _c2r(self.Uph, n1, self.x3)
        self.rhs(*self.rhs_args, self.x, self.gx)
        _r2c(self.g3, self.Gh)
        d = _correct(self.Ur, self.Gr, c.Ls, c.Bc[0], self.accC, self.Upr)
        _hermitian(self.U, half[0], half[1], n1)
        self.idx = self.idx + 1 if self.idx + 1 < ORDER else 0
        self.nfev += 2
        return MILNE * math.sqrt(d) * self.scale


def _trial_step(op, args, y0, tol, t_final, h_max):
    """(h, C, trials, evaluations): the step for E(h) = t_final C h^5 <= SAFETY tol, from trial runs."""
    rho = float(np.abs(op.blocks).sum(axis=1).max())
    h0 = min(h_max, 8.0 / rho) if rho > 0 else h_max
    nfev = 0
    for trial in (1, 2):
        ms = _Multistep(op, args, h0, y0)
        ms.state()
        local = ms.step()
        nfev += ms.nfev
        C = local / h0 ** 6
        if not math.isfinite(C):
            return h0, C, trial, nfev
        h = (SAFETY * tol / (t_final * C)) ** 0.2 if C > 0 else math.inf
        if h <= 2 * h0 or h0 >= h_max or trial == 2:
            return min(h, 2 * h0, h_max), C, trial, nfev
        h0 = min(h, 4 * h0, h_max)
    raise AssertionError("unreachable")


class Trial:
    """What the trial found: the run's step, and whether the route pays against DOP853.

    Attributes
    ----------
    h : float
        The run's step: a whole number ``per`` of steps per snapshot interval.
    C, trials, nfev : the error constant (E(h) = t_f C h^5), trials run and their evaluations.
    evaluations : int
        Predicted evaluations of the run (start, PECE steps; the trials not included).
    worthwhile : bool
        Whether the run is predicted cheaper than DOP853 (``why`` says so in words): its evaluations,
        each ``COST_RATIO`` times dearer, against DOP853's stability-limited
        ``DOP853_EVALS_PER_UNIT |λ|max t_f`` (the constants of :mod:`oddbands.dynamics.exponential`).
    """

    def __init__(self, prep, y0, t_out, rtol, atol):
        from .exponential import COST_RATIO, DOP853_EVALS_PER_UNIT

        tol = atol + rtol * _rms(y0)
        span, t_final, n_iv = float(t_out[1] - t_out[0]), float(t_out[-1]), len(t_out) - 1
        h_want, self.C, self.trials, self.nfev = _trial_step(prep.op, prep.args, y0, tol, t_final, span)
        total = max(1, math.ceil(t_final / h_want * (1 - 1e-12))) if math.isfinite(self.C) else 1
        self.per = max(1, math.ceil(total / n_iv * (1 - 1e-12)))  # whole steps per snapshot interval
        self.h = span / self.per
        steps = max(self.per * n_iv, ORDER - 1)
        self.evaluations = 4 * (ORDER - 1) + 2 * (steps - ORDER + 1)
        ours = COST_RATIO * self.evaluations if math.isfinite(self.C) else math.inf
        theirs = DOP853_EVALS_PER_UNIT * prep.lam_max * t_final
        self.worthwhile = bool(ours < theirs)
        self.why = (f"the trial's step h = {self.h:.3g} needs {self.evaluations} evaluations, costing as much as "
                    f"{ours:.0f} of DOP853's; DOP853's stability limit alone takes ~{theirs:.0f} "
                    f"(|λ|max = {prep.lam_max:.3g})")


def etdab5_integrate(st, prep, y0, t_out, threshold, records, trial):
    """The PECE run at the trial's step to each time of ``t_out`` (t_out[0] = 0), into ``records``.

    Returns
    -------
    (status, records written, steps, evaluations (trials included), t reached, error estimate)
    """
    op, args = prep.op, prep.args
    t_final, h, per, trials, nfev0 = float(t_out[-1]), trial.h, trial.per, trial.trials, trial.nfev
    safe = _image_safe_amplitude(prep.img) if prep.check_images else 0.0
    ms = _Multistep(op, args, h, y0)
    records[0] = y0
    n_u, img, err, j_next = st.sample.dim, prep.img, 0.0, 1
    for i, y in enumerate(ms.startup, start=1):  # snapshots on the ETDRK4 start's steps
        if not _absmax(y, n_u) <= threshold:
            records[j_next] = y
            return BLOWUP, j_next + 1, i, ms.nfev + nfev0, i * h, err
        if i == per * j_next:
            records[j_next] = y
            j_next += 1
            if j_next == len(t_out):
                return OK, len(t_out), i, ms.nfev + nfev0, t_final, err
    t = (ORDER - 1) * h
    limit = GROWTH * trial.C * h ** 6 if trial.C > 0 else math.inf
    x = ms.state()
    steps = ORDER - 1
    while j_next < len(t_out):
        amax = _absmax(x, n_u)
        if not amax <= threshold:
            records[j_next] = x
            return BLOWUP, j_next + 1, steps, ms.nfev + nfev0, t, err
        if prep.check_images and not amax < safe and not _images_ok(img[0], img[1], img[2], img[3], img[4], img[5],
                                                                    x, img[6][0]):
            return IMAGE, j_next, steps, ms.nfev + nfev0, t, err
        local = ms.step()
        err += local
        steps += 1
        if not local <= limit:  # (a NaN too)
            return UNSTABLE, j_next, steps, ms.nfev + nfev0, t, err
        t = steps * h
        x = ms.state()
        if steps == per * j_next:
            records[j_next] = x
            t = float(t_out[j_next])
            j_next += 1
    return OK, len(t_out), steps, ms.nfev + nfev0, t, err
