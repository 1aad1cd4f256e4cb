r"""``run(..., rtol=...)`` for the linear law: the exact exponential, through a Krylov space.

The linear law makes the first-order system affine, :math:`\dot y = My + c` (overdamped
:math:`M = -sD`, :math:`c = s\mathbf f`; inertial the block matrix of
:mod:`oddbands.dynamics.system`; clamps folded into both), so one step of length τ is

.. math::

    y(t + \tau) = e^{\tau M}y + \tau\varphi_1(\tau M)\,c
    = \big[e^{\tau\tilde M}\tilde y\big]_{1..n}, \qquad
    \tilde M = \begin{pmatrix}M & c/\eta\\ 0 & 0\end{pmatrix},\quad
    \tilde y = \begin{pmatrix}y\\ \eta\end{pmatrix}

(Sidje 1998, Expokit; η a scale). Arnoldi builds :math:`\tilde M V_j = V_j H_j + s\,v_{j+1}
e_j^T` with one right-hand side per dimension (the compiled kernels of
:mod:`oddbands.evaluator.realspace`, no Python per matvec), and the step is Saad's corrected
approximation :math:`\beta V_{j+1}\exp(\tau\bar H)e_1`, :math:`\bar H = \begin{pmatrix}H_j & 0\\
s e_j^T & 0\end{pmatrix}`, with the error estimate :math:`\beta|(\exp\tau\bar H)_{j+1,1}|`
(the weight of the next, unused direction). The dimension grows until the estimate meets
the tolerance for the whole remaining run (or ``MAX_DIM``, then τ shrinks on the same
basis); every snapshot inside a step reuses its basis.

Why it is fast where an explicit pair is not: an explicit s-stage scheme needs at least
about one right-hand side per unit of :math:`|\lambda|_{max}t` (its stability interval on the
imaginary axis), whatever the solution contains. The Krylov polynomial only has to be
accurate on the part of the spectrum the state actually carries: for Movie 2 (a plane
wave, an invariant pair of M) the space closes after two dimensions and t_f = 100 takes 3
products against ~940 right-hand sides of DOP853. A state that carries a broad band of
the spectrum (a Gaussian pulse three bonds wide on the 30 x 30 torus) gains less: 608
products against 1405 at the same error, each also paying the orthogonalisation against up
to ``MAX_DIM`` vectors (SIMD dot products) and a small exponential; 1.6x faster than the
compiled DOP853 in wall time there (``benchmarks/stepper_report.md``).

Tolerance: each step's local estimate is held below
``(atol + rtol max(rms(y), rms(y_new))) sqrt(n) τ / t_final`` (2-norm; both ends, so a run
from rest is held to what the force builds up), so the local estimates summed over the run,
reported as the attr ``error_estimate`` (RMS over components), stay below
``atol + rtol max_t rms(y)``: ``rtol`` targets the *global* error at ``t_final``, not a
per-step one as in the Runge–Kutta pairs. The sum is an *estimate*, not a bound: an error
made at t reaches ``t_final`` multiplied by :math:`e^{(t_f - t)M}`, which the sum leaves out
(and each local term is itself the weight of the next Krylov direction, not a proof). It
bounds the global error (as far as the local terms do) when M does not amplify,
:math:`\|e^{tM}\|_2 \le 1` for t ≥ 0, i.e. :math:`M + M^T \preceq 0` (the overdamped law
with :math:`k^o = 0`: D symmetric positive semidefinite, on the free degrees of freedom).
With odd constants (non-normal D), with inertia, or for an unstable M an error can grow by
up to
:math:`\max_t\|e^{tM}\|_2 \le e^{\mu_2(M) t_f}` (:math:`\mu_2` the largest eigenvalue of
:math:`(M + M^T)/2`) before ``t_final``; the tests check the error against exact
propagators, not against this estimate.
"""
from __future__ import annotations

import math

import numpy as np

from ..evaluator.realspace import HAVE_NUMBA, _system, jit

if HAVE_NUMBA:
    import numba

    # reassociation lets the dot products of the orthogonalisation use SIMD lanes (each lane
    # sums its own share); the round-off changes with the lane count, not the result's accuracy
    _simd = numba.njit(cache=True, fastmath={"reassoc", "contract"})
else:  # pragma: no cover
    def _simd(fn):
        return fn

__all__ = ["MAX_DIM", "krylov_integrate", "OK", "BLOWUP"]

#: status codes (those of :mod:`oddbands.dynamics.adaptive`)
OK, BLOWUP = 0, 1
#: largest Krylov dimension of one step (Expokit's default)
MAX_DIM = 30
#: dimensions at which the error estimate is tried (a small exponential each)
_CHECKS = (1, 2, 3, 4, 6, 8, 10, 12, 15, 18, 21, 24, 27, 30)


@jit
def _matmul(A, B):
    """A @ B of small C-contiguous square matrices (BLAS; 5x the plain loop at 31 x 31)."""
    return A @ B


@jit
def _solve(A, B):
    """A^-1 B by Gaussian elimination with partial pivoting (A well conditioned: the Padé
    denominator at ||X|| <= 1/2; numba's LAPACK binding costs tens of seconds to compile)."""
    k = A.shape[0]
    A = A.copy()
    B = B.copy()
    for c in range(k):
        p = c
        for r in range(c + 1, k):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        if p != c:
            for j in range(k):
                A[c, j], A[p, j] = A[p, j], A[c, j]
                B[c, j], B[p, j] = B[p, j], B[c, j]
        for r in range(c + 1, k):
            m = A[r, c] / A[c, c]
            if m != 0.0:
                for j in range(c, k):
                    A[r, j] -= m * A[c, j]
                for j in range(k):
                    B[r, j] -= m * B[c, j]
    for c in range(k - 1, -1, -1):
        for j in range(k):
            acc = B[c, j]
            for l in range(c + 1, k):
                acc -= A[c, l] * B[l, j]
            B[c, j] = acc / A[c, c]
    return B


@jit
def _expm(X):
    """exp(X) of a small real matrix: diagonal Padé (6, 6) with scaling and squaring."""
    k = X.shape[0]
    nrm = 0.0
    for i in range(k):
        r = 0.0
        for j in range(k):
            r += abs(X[i, j])
        nrm = max(nrm, r)
    sq = 0
    if nrm > 0.5:
        sq = int(math.ceil(math.log2(nrm / 0.5)))
    Y = X.copy()
    _scale(Y, 0.5 ** sq)
    # ||Y|| <= 1/2: the (6, 6) Padé error is ~ ||Y||^13 / (13! C(12,6)) < 1e-17
    c = (1.0, 0.5, 5.0 / 44.0, 1.0 / 66.0, 1.0 / 792.0, 1.0 / 15840.0, 1.0 / 665280.0)
    Y2 = _matmul(Y, Y)
    Y4 = _matmul(Y2, Y2)
    Y6 = _matmul(Y4, Y2)
    odd = np.empty((k, k))
    even = np.empty((k, k))
    for i in range(k):
        for j in range(k):
            odd[i, j] = c[3] * Y2[i, j] + c[5] * Y4[i, j]
            even[i, j] = c[2] * Y2[i, j] + c[4] * Y4[i, j] + c[6] * Y6[i, j]
        odd[i, i] += c[1]
        even[i, i] += c[0]
    U = _matmul(Y, odd)
    P = np.empty((k, k))
    Q = np.empty((k, k))
    for i in range(k):
        for j in range(k):
            P[i, j] = even[i, j] - U[i, j]
            Q[i, j] = even[i, j] + U[i, j]
    E = _solve(P, Q)
    for _ in range(sq):
        E = _matmul(E, E)
    return E


@jit
def _first_column(H, j, s, tau):
    """exp(τ H̄)[:, 0] for H̄ = [[H_j, 0], [s e_j^T, 0]] ((j + 1) entries)."""
    Hb = np.zeros((j + 1, j + 1))
    for a in range(j):
        for b in range(j):
            Hb[a, b] = tau * H[a, b]
    Hb[j, j - 1] = tau * s
    return _expm(Hb)[:, 0].copy()


@jit
def _combine(V, f, beta, j, n, out):
    """out = beta * sum_i f_i V_i[:n] over the j + 1 basis vectors."""
    for m in range(n):
        out[m] = 0.0
    for i in range(j + 1):
        w = beta * f[i]
        if w != 0.0:
            for m in range(n):
                out[m] += w * V[i, m]


@jit
def _hold(y, y0, free, n_u, inertial):
    """Clamped degrees of freedom (free[i] == 0) keep y0 exactly (the basis sum would move
    them by round-off); with inertia their velocities too."""
    for i in range(n_u):
        if free[i] == 0.0:
            y[i] = y0[i]
            if inertial:
                y[n_u + i] = y0[n_u + i]


@jit
def _blown(y, n_u, threshold):
    """A displacement above the threshold, or any non-finite entry (velocities too).

    Per component: ``max(amp, nan)`` would silently drop a NaN.
    """
    for i in range(y.shape[0]):
        if not (abs(y[i]) <= (threshold if i < n_u else math.inf)):
            return True
    return False


@jit
def _norm(y):
    return math.sqrt(_dot(y, y))


@jit
def _scale(A, a):
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            A[i, j] *= a


@jit
def _rms(y):
    acc = 0.0
    for m in range(y.shape[0]):
        acc += y[m] * y[m]
    return math.sqrt(acc / y.shape[0])


@_simd
def _dot(a, b):
    acc = 0.0
    for m in range(a.shape[0]):
        acc += a[m] * b[m]
    return acc


@jit
def _arnoldi_step(law, lin, non, inertial, n_u, gamma, scale_v, c, eta, V, H, j, w):
    """Column j of the Arnoldi relation of M̃ (modified Gram–Schmidt): returns s = |w|.

    A second pass only when the first removed most of w (Kahan–Parlett "twice is enough").
    """
    n = c.shape[0]
    _system(law, lin, non, inertial, n_u, gamma, scale_v, V[j, :n], w[:n])
    last = V[j, n] / eta
    for m in range(n):
        w[m] += c[m] * last
    w[n] = 0.0
    before = _norm(w)
    s = 0.0
    for rep in range(2):
        for i in range(j + 1):
            Vi = V[i]
            h = _dot(Vi, w)
            H[i, j] += h
            for m in range(n + 1):
                w[m] -= h * Vi[m]
        s = _norm(w)
        if s > 0.7 * before:
            break
        before = s
    return s


@jit
def _estimate(H, j, s, tau, beta, eta, n, rtol, atol, T, rms0):
    """(f, error, allowed) of a step τ on a j-dimensional basis.

    f = exp(τ H̄) e1; error = β |f_j| (2-norm); allowed = (atol + rtol max(rms(y),
    rms(y_new))) sqrt(n) τ / T, with |y_new|² = β² |f|² - η² (the basis is orthonormal; the
    last entry stays η). Both ends, so that a run from rest (rms(y) = 0) is held to the size
    of what the force builds up, and no ratio of the two can grow without bound.
    """
    f = _first_column(H, j, s, tau)
    err = beta * abs(f[j])
    fj = 0.0
    for i in range(j):
        fj += f[i] * f[i]
    new = math.sqrt(max(beta * beta * fj - eta * eta, 0.0) / n)
    return f, err, (atol + rtol * max(rms0, new)) * math.sqrt(n) * tau / T


@jit
def _step(law, lin0, non, inertial, n_u, gamma, scale_v, c, eta, y, tau, full, rtol, atol, T, max_dim, checks,
          V, H, w):
    """One Krylov step from y over (at most) τ: (f, τ, j, s, error, allowed, matvecs, shrinks).

    The basis grows until the estimate meets the tolerance at τ (checked at the dimensions
    ``checks``; straight to ``max_dim`` when ``full``, the last step needed it), else τ
    shrinks on the full basis, h ∝ (allowed/error)^(1/j) (the error grows as τ^(j+1)); by
    10x while the small exponential overflows (then the state itself outgrows the floats
    over τ unless τ is shortened). A NaN falls through: the caller reports the blow-up.
    """
    n = y.shape[0]
    beta = math.sqrt(_norm(y) ** 2 + eta * eta)
    for m in range(n):
        V[0, m] = y[m] / beta
    V[0, n] = eta / beta
    rms0 = _rms(y)
    j, s, ci, nmv, shrinks = 0, 0.0, 0, 0, 0
    f, err, allowed = np.zeros(1), 0.0, 0.0
    for a in range(H.shape[0]):
        for b in range(H.shape[1]):
            H[a, b] = 0.0
    while True:
        s = _arnoldi_step(law, lin0, non, inertial, n_u, gamma, scale_v, c, eta, V, H, j, w)
        nmv += 1
        H[j + 1, j] = s
        col = 0.0
        for i in range(j + 1):
            col = max(col, abs(H[i, j]))
        breakdown = s <= 1e-13 * col + 1e-300
        for m in range(n + 1):
            V[j + 1, m] = 0.0 if breakdown else w[m] / s
        j += 1
        while ci < checks.shape[0] and checks[ci] < j:
            ci += 1
        at_check = not full and ci < checks.shape[0] and checks[ci] == j
        if breakdown or j == max_dim or at_check:
            f, err, allowed = _estimate(H, j, s, tau, beta, eta, n, rtol, atol, T, rms0)
            if err <= allowed or breakdown or j == max_dim:
                break
    while not (err <= allowed and allowed < math.inf) and not math.isnan(err) and shrinks < 100:
        finite = err < math.inf and allowed < math.inf
        tau *= max(0.1, 0.9 * (allowed / err) ** (1.0 / j)) if finite else 0.1
        f, err, allowed = _estimate(H, j, s, tau, beta, eta, n, rtol, atol, T, rms0)
        shrinks += 1
    return f, tau, j, s, err, allowed, nmv, shrinks


@jit
def _krylov(law, lin, lin0, non, inertial, n_u, gamma, scale_v, y0, t_out, rtol, atol, threshold, max_dim,
            records, checks):
    """Integrate y' = M y + c to each t_out (t_out[0] = 0), writing records[j].

    Returns (status, records written, steps, step shrinks, matvecs, t reached, summed
    error estimate (RMS), largest dimension used).
    """
    n = y0.shape[0]
    c = np.empty(n)
    _system(law, lin, non, inertial, n_u, gamma, scale_v, np.zeros(n), c)  # g(0) = c
    cn = _norm(c)
    y = y0.copy()
    records[0, :] = y
    V = np.zeros((max_dim + 1, n + 1))
    H = np.zeros((max_dim + 1, max_dim))
    w = np.empty(n + 1)
    T = t_out[-1]
    t, tau_try, jo, full = 0.0, T, 1, False
    steps, shrinks, nmv, err_sum, dim_used = 0, 0, 0, 0.0, 0
    while jo < t_out.shape[0]:
        tau = min(tau_try, T - t)
        if T - t - tau < 1e-12 * T:
            tau = T - t
        # η is free per step: with η >= τ|c| the augmented column c/η adds at most 1 to
        # |τ M̃| (a start far below the force's response would otherwise make it huge and
        # the small exponential overflow); with η >= |y| neither part of ỹ is lost
        yn = _norm(y)
        eta = max(yn, tau * cn)
        if eta == 0.0:
            eta = 1.0
        beta = math.sqrt(yn * yn + eta * eta)
        f, tau, j, s, err, allowed, mv, sh = _step(law, lin0, non, inertial, n_u, gamma, scale_v, c, eta, y, tau,
                                                   full, rtol, atol, T, max_dim, checks, V, H, w)
        nmv += mv
        shrinks += sh
        dim_used = max(dim_used, j)
        # snapshots inside the step, from the same basis
        while jo < t_out.shape[0] and t_out[jo] <= t + tau * (1 + 1e-13):
            fo = f if abs(t_out[jo] - (t + tau)) <= 1e-13 * T else _first_column(H, j, s, t_out[jo] - t)
            _combine(V, fo, beta, j, n, records[jo])
            _hold(records[jo], y0, non[6], n_u, inertial)
            if _blown(records[jo], n_u, threshold):
                return BLOWUP, jo + 1, steps + 1, shrinks, nmv, t_out[jo], err_sum, dim_used
            jo += 1
        _combine(V, f, beta, j, n, y)
        _hold(y, y0, non[6], n_u, inertial)
        if jo < t_out.shape[0] and _blown(y, n_u, threshold):  # between snapshots (a NaN τ would never end)
            records[jo, :] = y
            return BLOWUP, jo + 1, steps + 1, shrinks, nmv, t + tau, err_sum, dim_used
        t = T if jo == t_out.shape[0] else t + tau
        steps += 1
        err_sum += err / math.sqrt(n)
        full = j == max_dim and sh > 0
        grow = 10.0 if err == 0.0 else min(10.0, 0.9 * (allowed / err) ** (1.0 / j))
        tau_try = tau * max(grow, 1.0) if j < max_dim else tau * grow
    return OK, jo, steps, shrinks, nmv, t, err_sum, dim_used


def krylov_integrate(args, y0, t_out, rtol, atol, threshold, records, max_dim=MAX_DIM):
    """Run :func:`_krylov` on the kernels' tuple ``args`` (:func:`oddbands.evaluator.realspace.system_args`).

    Returns (status, records written, steps, step shrinks, matvecs, t reached, error
    estimate, largest dimension).
    """
    law, lin, non, inertial, n_u, gamma, scale_v = args
    if law != 0:
        raise ValueError("the Krylov route needs the linear law (an affine system y' = M y + c)")
    lin0 = (lin[0], lin[1], lin[2], np.zeros_like(lin[3]))  # the same matrix without its constant
    return _krylov(law, lin, lin0, non, inertial, n_u, gamma, scale_v, y0, t_out, rtol, atol, threshold,
                   int(max_dim), records, np.array(_CHECKS, dtype=np.int64))
