r"""Accuracy of computed spectra: slow-subspace refinement near Γ and per-eigenvalue error bounds.

Bond form of D
--------------
In the site gauge :math:`D(\mathbf q) = \sum_b P_b^\dagger K_b P_b`, where bond b (tail t,
head h, rest vector :math:`\mathbf d_b`, stiffness :math:`K_b = (k_b + k^o_b\epsilon)
\hat{\mathbf d}_b\hat{\mathbf d}_b^T`) has the elongation operator
:math:`P_b\mathbf u = e^{i\mathbf q\cdot\mathbf d_b}\mathbf u_h - \mathbf u_t`
(``conventions`` items 2 and 3). Everything below is built from this form.

Slow subspace (:func:`refine_slow`)
-----------------------------------
At Γ, :math:`D(0)` has a kernel of dimension z: the two translations, plus every floppy
mode (kagome's twist; any user lattice with more). Near Γ those z eigenvalues are
:math:`O(q^2)` while a general eigensolver's absolute error is :math:`\epsilon\|D\|`, so
they come back as noise below :math:`|q|\sim\sqrt\epsilon`. Take the right kernel
:math:`N` and left kernel of :math:`D(0)` (SVD), complete them to :math:`X = [N, Y]`
with :math:`Y \perp` the left kernel, and :math:`X^{-1} = [L^\dagger; Z^\dagger]`. For a
kernel vector :math:`K_b(N_h - N_t) = 0` and :math:`K_b^T(L_h - L_t) = 0` bond by bond,
so with :math:`s_b = e^{i\mathbf q\cdot\mathbf d_b} - 1 = 2i\sin(\mathbf q\cdot\mathbf
d_b/2)e^{i\mathbf q\cdot\mathbf d_b/2}` the blocks of :math:`X^{-1}DX` are, entry by
entry and without cancellation,

.. math::
   T = \sum_b |s_b|^2 L_h^T K_b N_h = O(q^2),\quad
   C = \sum_b \bar s_b L_h^T K_b P_b Y = O(q),\quad
   R = \sum_b s_b (P_b Z)^\dagger K_b N_h = O(q),\quad O = Z^\dagger D Y.

A slow eigenvalue solves the z x z problem :math:`\lambda\in\mathrm{spec}\,S(\lambda)`,
:math:`S(\lambda) = T - C(O - \lambda)^{-1}R`, iterated to a fixed point per branch
(contraction :math:`O(|\lambda|/\mathrm{gap})`). For two-site lattices this is the
translation-basis refinement; for kagome it also refines the twist branch.

Error bound (:func:`error_bound`)
---------------------------------
A first-order a-posteriori estimate per eigenvalue, documented here once:

* backward error :math:`\eta = c\,\epsilon\,\sum_b \|K_b\|_F w_b(\mathbf q)`, with
  :math:`\|K_b\|_F = \sqrt{k_b^2 + k_b^{o2}}`, :math:`w_b = 2` for a bond between two
  sites and :math:`w_b = 4\sin^2(\mathbf q\cdot\mathbf d_b/2)` for a bond from a site to
  its own image (the magnitude of the terms each entry of D is summed from; it bounds
  :math:`\|D\|_F`), and :math:`c = 4m` (m = matrix size) for the eigensolver's backward
  error;
* the eigenvalue condition number :math:`\kappa_i = \|w_i\|\|v_i\|/|w_i^\dagger v_i|`:
  2x2 in closed form, :math:`\kappa^2 = \tfrac12 + \|D - \tfrac{\mathrm{tr}D}2\|_F^2/
  |\mathrm{Disc}|` (the same for both eigenvalues); n x n first by Smith's bound
  :math:`\kappa_i \le (1 + \mathrm{dep}^2/((m-1)g_i^2))^{(m-1)/2}` with the departure
  from normality :math:`\mathrm{dep}^2 = \|D\|_F^2 - \sum|\lambda|^2` (no eigenvectors
  needed), and where that exceeds ``KAPPA_CHEAP`` from a fresh eig's left and right
  vectors (the given eigenvalue matched to the fresh ones at distance :math:`d_i`, which
  is added; κ taken as the worst within :math:`2d_i + 4\eta`);
* :math:`b_i = \min\big(\kappa_i\eta,\; 4\sqrt{\eta(\kappa_i g_i + \eta)}\big)` with
  :math:`g_i` the distance to the nearest other eigenvalue. The first term is the
  first-order bound; it grows like :math:`\delta^{-1/2}` toward an EP at distance δ. The
  second is the square-root regime of a nearly defective pair (the perturbed pair solves
  :math:`(\lambda-\lambda_1)(\lambda-\lambda_2) = O(t\eta)` with coupling
  :math:`t \approx \kappa g`; the factor 4 allows a backward error up to 16η there), so
  the bound stays finite at an EP itself.
* Slow eigenvalues near Γ (when their |λ| are below ``SLOW_RTOL`` of the largest) take
  the smaller of that bound and the slow-subspace one: the fixed-point residual
  :math:`|\lambda - \mathrm{eig}\,S(\lambda)|` plus the same formula for the z x z
  :math:`S`, whose backward error is :math:`c\epsilon` times the term magnitudes of
  :math:`T + C(O-\lambda)^{-1}R`. The residual makes it an a-posteriori bound: it holds
  whether or not the eigenvalues were refined.

The bound is an estimate, not a proof (first order, constants as stated); tests check
that it covers the true error against mpmath on random lattices and hard cases.
"""
from __future__ import annotations

import math

import numpy as np

from . import conventions
from .bz import fold
from .lattice import Lattice
from ._cache import cached, cached_by_identity
from .evaluator.bloch import compiled_matrix, evaluator

__all__ = ["SLOW_RTOL", "bond_arrays", "backward_error", "refine_slow", "error_bound", "condition_2x2", "slow_matrix"]

#: Slow eigenvalues near Γ are refined (and bounded by the slow subspace) when the z
#: smallest |λ| are all below this fraction of the largest.
SLOW_RTOL = 1e-3
#: Kernel of D(0): singular values below this fraction of the largest.
KERNEL_RTOL = 1e-10
_EPS = np.finfo(float).eps
#: Above this Smith bound on κ, the error bound takes κ from a fresh eigen-solve.
KAPPA_CHEAP = 100.0
#: Rounding of a phase argument q·d in units of ε(|q_x d_x| + |q_y d_y|): ~1.5 for the
#: rounded d, product and sum; 2 allows for the printed expression's extra steps.
PHASE_C = 2.0
#: Points per block of the error-bound pass (bounds temporary memory).
CHUNK = 1 << 14


@cached_by_identity(maxsize=128)
def bond_arrays(lattice: Lattice):
    """Per-bond float data: tail and head indices, unit vectors, rest vectors, names."""
    tails = np.array([lattice.site_index(b.tail) for b in lattice.bonds])
    heads = np.array([lattice.site_index(b.head) for b in lattice.bonds])
    d = lattice.float_bond_vectors()  # correctly rounded; a library lattice's without sympy
    return tails, heads, d, tuple(b.k for b in lattice.bonds), tuple(b.ko for b in lattice.bonds)


def _rows(v, N):
    """Parameter ``v`` as a float array (N,): as it is when it already is one (the flagged-point
    routes pass such arrays; np.broadcast_to costs ~5 µs a call)."""
    if type(v) is np.ndarray and v.shape == (N,) and v.dtype == np.float64:
        return v
    return np.broadcast_to(np.asarray(v, float), (N,))


def _stiffness(lattice, params, N):
    """K_b for every bond at N parameter points: (N, nb, 2, 2)."""
    tails, heads, d, ks, kos = bond_arrays(lattice)
    k = np.stack([_rows(params[n], N) for n in ks], axis=-1)
    ko = np.stack([_rows(params[n], N) for n in kos], axis=-1)
    return conventions.bond_stiffness(np.broadcast_to(d, (N,) + d.shape), k, ko), k, ko


def backward_error(lattice: Lattice, q, params):
    r"""η (N,) of the module docstring: :math:`4m\epsilon\sum_b\|K_b\|_F w_b(\mathbf q)
    + c_\phi\epsilon\sum_b\|K_b\|_F v_b(|q_xd_{b,x}| + |q_yd_{b,y}|)`, the second term the
    rounding of the phase arguments (``PHASE_C`` = :math:`c_\phi`; it dominates at large |q|;
    :math:`v_b = 2` between two sites, :math:`4|\sin(\mathbf q\cdot\mathbf d_b/2)|` to an image)."""
    q = np.asarray(q, float).reshape(-1, 2)
    N = q.shape[0]
    tails, heads, d, ks, kos = bond_arrays(lattice)
    k = np.stack([_rows(params[n], N) for n in ks], axis=-1)
    ko = np.stack([_rows(params[n], N) for n in kos], axis=-1)
    image = tails == heads
    s = np.sin(0.5 * (q @ d.T))
    w = np.where(image, 4 * s ** 2, 2.0)
    # the rounded phase argument: |δ(q·d_b)| <= PHASE_C ε (|q_x d_x| + |q_y d_y|) (d, the
    # products and the sum each rounded, plus the printed form's own steps); the phase
    # factors move by v_b|δ|: e^{±iq·d} between sites v_b = 2 (two entries), 4 sin²(q·d/2)
    # to an image by 2|sin q·d||δ| <= 4|sin(q·d/2)||δ| (second order near Γ, like λ)
    a = np.abs(q[:, None, 0] * d[:, 0]) + np.abs(q[:, None, 1] * d[:, 1])
    v = np.where(image, 4 * np.abs(s), 2.0)
    nk = np.hypot(k, ko)
    return 4 * lattice.dim * _EPS * np.sum(nk * w, axis=-1) + PHASE_C * _EPS * np.sum(nk * v * a, axis=-1)


def _cap(kappa, kg, eta):
    """min(κη, 4 sqrt(η(κg + η))); the first term counts as infinite where κ is (an EP)."""
    # the square root split: η·(κg + η) overflows for η ~ ε|q·d| at |q| ~ 1e300
    with np.errstate(invalid="ignore"):
        first = np.where(np.isfinite(kappa), kappa * eta, np.inf)
    return np.minimum(first, 4 * (np.sqrt(eta) * np.sqrt(kg + eta)))


def condition_2x2(D):
    r"""κ of both eigenvalues of 2x2 matrices (..., 2, 2), and κ·gap, in closed form.

    :math:`\kappa^2 = \tfrac12 + \|B\|_F^2/|\mathrm{Disc}|`, :math:`B = D - \tfrac{\mathrm{tr}D}2`,
    :math:`\mathrm{Disc} = (D_{00}-D_{11})^2 + 4D_{01}D_{10}`: from the Schur form
    :math:`\begin{pmatrix}\lambda_1 & t\\0&\lambda_2\end{pmatrix}`, :math:`\kappa^2 = 1 +
    |t|^2/|\lambda_1-\lambda_2|^2` and :math:`|t|^2 = \|B\|_F^2 - |\mathrm{Disc}|/2`.
    Returns ``(kappa, kappa_gap)``; ``kappa_gap`` :math:`= \sqrt{|\mathrm{Disc}|/2 + \|B\|_F^2}`
    stays finite at an EP.
    """
    a, b, c, d = D[..., 0, 0], D[..., 0, 1], D[..., 1, 0], D[..., 1, 1]
    disc = np.abs((a - d) ** 2 + 4 * b * c)
    nb = 0.5 * np.abs(a - d) ** 2 + np.abs(b) ** 2 + np.abs(c) ** 2
    kg = np.sqrt(0.5 * disc + nb)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.where(disc > 0, kg / np.sqrt(np.where(disc > 0, disc, 1.0)), np.inf)
    return kappa, kg


def condition_numbers(lam, V):
    r"""κ_i and κ_i g_i of eigenvalues ``lam`` (N, m) with right vectors ``V`` (N, m, m).

    :math:`\kappa_i = \|v_i\|\|w_i\|`, the left vectors :math:`w_i` the rows of
    :math:`V^{-1}` (so :math:`w_i v_i = 1`); :math:`g_i = \min_{j\ne i}|\lambda_i-\lambda_j|`.
    κ is infinite where V is singular (an EP to machine precision), and κg is then 0 (the
    square-root regime of :func:`_cap` takes over).
    """
    try:
        W = np.linalg.inv(V)
        kap = np.linalg.norm(V, axis=-2) * np.linalg.norm(W, axis=-1)
    except np.linalg.LinAlgError:
        kap = np.full(lam.shape, np.inf)
    kap = np.where(np.isfinite(kap), kap, np.inf)
    m = lam.shape[-1]
    diff = np.abs(lam[..., :, None] - lam[..., None, :])
    diff[..., np.arange(m), np.arange(m)] = np.inf
    gap = diff.min(axis=-1)
    return kap, np.where(np.isfinite(kap), kap * gap, 0.0)


def _general_bound(D, lam, eta):
    r"""Bound (N, m) of the given eigenvalues ``lam`` of ``D`` (N, m, m) from a fresh eig.

    κ_j and gaps g_j come from the fresh solve's left and right vectors. The given values
    may come from another (equally backward-stable) route, so each is matched to the fresh
    ones by distance :math:`d_i`; :math:`d_i` is added (the two solves disagree by about
    their error), and κ, κg are the largest over the fresh eigenvalues within
    :math:`2d_i + 4\eta` (a cluster is bounded by its worst member, not by whichever
    value happens to be nearest).
    """
    ev, V = np.linalg.eig(D)
    kap, kg = condition_numbers(ev, V)
    dist = np.abs(lam[..., :, None] - ev[..., None, :])  # (N, given, fresh)
    d = dist.min(axis=-1)
    near = dist <= (2 * d + 4 * eta)[..., None]
    kappa = np.where(near, kap[..., None, :], 0.0).max(axis=-1)
    kgap = np.where(near, kg[..., None, :], 0.0).max(axis=-1)
    return d + _cap(kappa, kgap, eta)


def _plain_bound(lattice, q, params, lam):
    """κη-type bound of every eigenvalue (N, m) at flat points ``q`` (N, 2)."""
    D = compiled_matrix(lattice)(q, params).reshape(-1, lattice.dim, lattice.dim)
    eta = backward_error(lattice, q, params)[:, None]
    if lattice.dim == 2:
        kappa, kg = condition_2x2(D)
        return _cap(kappa[:, None], kg[:, None], eta)
    # Smith's bound κ_i <= (1 + dep²/((m-1) g_i²))^((m-1)/2), dep² = ‖D‖_F² - Σ|λ|² the
    # departure from normality: exact for m = 2, cheap (no eigenvectors), and tight
    # enough where the eigenvalues are well conditioned. Elsewhere (it exceeds
    # KAPPA_CHEAP) κ comes from a fresh eig's left and right vectors.
    m = lattice.dim
    fro2 = np.sum(np.abs(D) ** 2, axis=(-2, -1))
    dep2 = np.maximum(fro2 - np.sum(np.abs(lam) ** 2, axis=-1), 4 * m * _EPS * fro2)[:, None]
    diff = np.abs(lam[:, :, None] - lam[:, None, :])
    diff[:, np.arange(m), np.arange(m)] = np.inf
    gap = diff.min(axis=-1)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        kappa = (1 + dep2 / ((m - 1) * gap ** 2)) ** (0.5 * (m - 1))
    # dep² = 0 (e.g. every constant zero, D = 0, all gaps 0): D is normal, κ = 1, not 0/0
    kappa = np.where(dep2 == 0, 1.0, kappa)
    out = eta * kappa
    hard = np.flatnonzero(np.any(~(kappa <= KAPPA_CHEAP), axis=-1))
    if len(hard):
        Dh = D[hard]
        if evaluator(lattice).path == "real form":
            # the real form is a unitary similarity (same κ), and real eig is cheaper
            Dh = evaluator(lattice).real_matrices(q[hard], {n: _rows(v, len(q))[hard] for n, v in params.items()})
        out[hard] = _general_bound(Dh, lam[hard], eta[hard])
    return out


# -- the slow subspace ------------------------------------------------------------------
def _kernels(lattice, params_rows):
    """Slow-subspace bases at distinct parameter rows (U, nparams).

    Returns a list of ``None`` (no usable kernel: D(0) defective at 0, or no kernel beyond
    nothing) or ``(z, N, X, Xinv)``.
    """
    return [_basis(lattice, tuple(float(x) for x in row)) for row in params_rows]


def _by_identity(memo, key, obj, compute):
    """``compute()`` memoised under ``key`` while ``obj`` (held by the entry, so its id cannot
    be reused) is the very object: a hit costs a dict lookup, not a hash of a lattice's bonds
    (several µs of a one-point call). At most 4096 entries, oldest dropped."""
    hit = memo.get(key)
    if hit is not None and hit[0] is obj:
        return hit[1]
    value = compute()
    if len(memo) >= 4096:
        memo.pop(next(iter(memo)), None)
    memo[key] = (obj, value)
    return value


_BASES: dict = {}
_NORMS: dict = {}


def _basis(lattice, row):
    """:func:`_kernel` looked up by the lattice's identity first (a miss asks :func:`_kernel`,
    so equal lattices still share one basis)."""
    return _by_identity(_BASES, (id(lattice), row), lattice, lambda: _kernel(lattice, row))


def _basis_norm(basis):
    """‖X‖₂‖X⁻¹‖₂ of a slow basis, once per basis (two SVDs a call otherwise)."""
    return _by_identity(_NORMS, id(basis), basis,
                        lambda: np.linalg.norm(basis[2], 2) * np.linalg.norm(basis[3], 2))


@cached(maxsize=4096)
def _kernel(lattice, row):
    """The slow basis at one parameter row (cached: every chunk of a sweep must use the
    very same basis, or results would depend on the chunking in the last bit)."""
    f = compiled_matrix(lattice, "site")
    names = lattice.parameters
    out = []
    for row in (row,):
        D0 = f(np.zeros(2), {n: np.float64(v) for n, v in zip(names, row)})
        U, s, Vh = np.linalg.svd(D0)
        z = int(np.sum(s <= KERNEL_RTOL * max(s.max(), np.finfo(float).tiny)))
        if z == 0 or z == lattice.dim:
            out.append(None)
            continue
        m = lattice.dim
        N = Vh[m - z:].conj().T  # right kernel
        Y = U[:, :m - z]  # orthogonal to the left kernel U[:, m-z:]
        X = np.concatenate([N, Y], axis=1)
        if np.linalg.cond(X) > 1e8:  # kernel and range not complementary: a Jordan block at 0
            out.append(None)
            continue
        out.append((z, N, X, np.linalg.inv(X)))
    return out[0]


def _slow_blocks(lattice, q, params, basis):
    """T, C, R, O (stable, per the module docstring) and the magnitudes of T and of C, R,
    at points ``q`` (N, 2) sharing one slow basis."""
    z, N, X, Xinv = basis
    m = lattice.dim
    tails, heads, d, ks, kos = bond_arrays(lattice)
    npts = q.shape[0]
    K, k, ko = _stiffness(lattice, params, npts)  # (N, nb, 2, 2)
    phase = q[:, 0, None] * d[:, 0] + q[:, 1, None] * d[:, 1]  # (N, nb)
    # scalar libm sin/cos: numpy's SIMD loops round differently by position in the array,
    # and a point's refined value must not depend on which other points share the call
    sin_h = _scalar(math.sin, 0.5 * phase)
    cos_h = _scalar(math.cos, 0.5 * phase)
    e_h = cos_h + 1j * sin_h
    e = e_h * e_h
    s = 2j * sin_h * e_h
    Lh = Xinv[:z].conj().T  # columns of L (real up to round-off)
    Zc = Xinv[z:].conj().T
    Y = X[:, z:]

    # every bond at once, as per-point matmuls of stacked per-bond operands, then summed over
    # bonds one at a time in bond order: the result of each point must not depend on how
    # many points share the call (einsum's summation order does), and one call per
    # operation instead of one per bond keeps the few flagged points of a call cheap
    def rows2(A, idx):  # the 2-row blocks A[2i:2i+2] of each bond's site i: (nb, 2, ·)
        return np.stack([A[2 * i:2 * i + 2] for i in idx])

    Nh, Yh, Yt, Zh, Zt = rows2(N, heads), rows2(Y, heads), rows2(Y, tails), rows2(Zc, heads), rows2(Zc, tails)
    LhT = np.conj(np.swapaxes(rows2(Lh, heads), -1, -2))  # (nb, z, 2)
    e4 = e[:, :, None, None]
    KN = K @ Nh  # K_b N_h, (N, nb, 2, z)
    PY = e4 * Yh - Yt  # (N, nb, 2, m-z)
    PZh = np.conj(np.swapaxes(e4 * Zh - Zt, -1, -2))  # (P_b Z)^†, (N, nb, m-z, 2)
    KPY = K @ PY
    Tb = (np.abs(s) ** 2)[:, :, None, None] * (LhT @ KN)
    Cb = s.conj()[:, :, None, None] * (LhT @ KPY)
    Rb = s[:, :, None, None] * (PZh @ KN)
    Ob = PZh @ KPY
    T = np.zeros((npts, z, z), complex)
    C = np.zeros((npts, z, m - z), complex)
    R = np.zeros((npts, m - z, z), complex)
    O = np.zeros((npts, m - z, m - z), complex)
    for b_ in range(len(tails)):
        T += Tb[:, b_]
        C += Cb[:, b_]
        R += Rb[:, b_]
        O += Ob[:, b_]
    nK = np.hypot(k, ko)  # ‖K_b‖_F, (N, nb)
    mag_T = np.sum(nK * np.abs(s) ** 2, axis=-1)
    mag_s = np.sum(nK * np.abs(s), axis=-1)  # scale of C and R (times the basis norms ~1)
    return T, C, R, O, mag_T, mag_s


def _scalar(fn, x):
    return np.frompyfunc(fn, 1, 1)(x).astype(float)


def _schur(T, C, R, O, mu):
    eye = np.eye(O.shape[-1])
    return T - C @ np.linalg.solve(O - mu[:, None, None] * eye, R)


def _groups(lattice, params, N):
    """Indices of points sharing a parameter row, and that row's slow basis."""
    names = lattice.parameters
    P = np.stack([_rows(params[n], N) for n in names], axis=-1)
    if N == 0 or np.all(P == P[0]):  # the common case: one set of constants (no sort needed)
        return [(np.arange(N), _basis(lattice, tuple(float(x) for x in P[0])) if N else None)]
    rows, inverse = np.unique(P, axis=0, return_inverse=True)
    inverse = np.asarray(inverse).reshape(-1)
    bases = _kernels(lattice, rows)
    return [(np.flatnonzero(inverse == u), bases[u]) for u in range(len(rows))]


def _slow_points(lattice, q, params, lam, groups=None, blocks=None):
    """Per parameter group with a usable kernel: the rows whose z smallest |λ| are slow, their
    band indices (rows, z), the basis, the folded q and the slow-subspace blocks there.

    ``groups`` (from :func:`_groups`) and ``blocks`` (a dict, filled here: group number ->
    rows, folded q, blocks) let two passes over the same points (refinement, then the bound)
    share one set of blocks; each point's blocks depend on that point only, so taking them
    from a larger batch gives the same numbers bit for bit.
    """
    N = q.shape[0]
    for u, (pts, basis) in enumerate(_groups(lattice, params, N) if groups is None else groups):
        if basis is None or not len(pts):
            continue
        sel, idx = _slow_selection(lam[pts], basis[0])
        if not sel.any():
            continue
        rows = pts[sel]
        have = None if blocks is None else blocks.get(u)
        if have is not None:
            pos = np.searchsorted(have[0], rows)
            if np.all(pos < len(have[0])) and np.array_equal(have[0][np.minimum(pos, len(have[0]) - 1)], rows):
                yield rows, idx[sel], basis, have[1][pos], tuple(b[pos] for b in have[2])
                continue
        sub = {n: _rows(v, N)[rows] for n, v in params.items()}
        qf = fold(lattice, q[rows])  # slow near every G, but the site-gauge blocks need q ≈ 0
        blk = _slow_blocks(lattice, qf, sub, basis)
        if blocks is not None and have is None:
            blocks[u] = (rows, qf, blk)
        yield rows, idx[sel], basis, qf, blk


def _slow_selection(lam, z):
    """Points whose z smallest |λ| are all below SLOW_RTOL of the largest, and those z."""
    mag = np.abs(lam)
    sel = np.zeros(len(mag), dtype=bool)
    idx = np.zeros((len(mag), z), dtype=int)
    cand = np.flatnonzero(mag.min(axis=-1) <= SLOW_RTOL * mag.max(axis=-1))  # necessary; cheap
    if len(cand):
        i = np.argsort(mag[cand], axis=-1)[:, :z]
        idx[cand] = i
        sel[cand] = np.take_along_axis(mag[cand], i, axis=-1).max(axis=-1) <= SLOW_RTOL * mag[cand].max(axis=-1)
    return sel, idx


def refine_slow(lattice: Lattice, q, params, lam, V, gauge, *, groups=None, blocks=None):
    r"""Recompute the z slow eigenpairs near Γ from the stable slow-subspace blocks.

    Parameters
    ----------
    q : numpy.ndarray (N, 2); params : {name: array broadcastable to (N,)}
    lam : numpy.ndarray (N, m), modified in place; V : (N, m, m) or None, in place.
    gauge : {"cell", "site"}
    groups, blocks : optional
        Shared with a later :func:`error_bound` on the same points (:func:`_slow_points`).

    Returns
    -------
    numpy.ndarray of bool (N,)
        Points whose slow eigenvalues were refined (converged fixed points).
    """
    N = q.shape[0]
    refined = np.zeros(N, dtype=bool)
    if N == 0:
        return refined
    for rows, idx, basis, qf, (T, C, R, O, _, _) in _slow_points(lattice, q, params, lam, groups, blocks):
        mu, ok = _fixed_points(T, C, R, O, basis[0])
        good = rows[ok]
        lam[good[:, None], idx[ok]] = mu[ok]
        if V is not None:
            _slow_vectors(lattice, q[good], qf[ok], T[ok], C[ok], R[ok], O[ok], mu[ok], basis, V, good, idx[ok],
                          gauge)
        refined[good] = True
    return refined


def _fixed_points(T, C, R, O, z):
    """The z slow eigenvalues μ (n, z) as fixed points μ ∈ spec S(μ), from μ ∈ spec S(0), and
    whether every branch of a point converged (n,).

    The n z (point, branch) pairs iterate side by side, each on its own: a pair that has
    converged stops (its value must not depend on how long the other pairs, of this point or
    of other points of the call, take: results are bitwise independent of the batch)."""
    n = T.shape[0]
    mu = np.linalg.eigvals(_schur(T, C, R, O, np.zeros(n, complex)))
    pt = np.repeat(np.arange(n), z)  # the point of each (point, branch) pair
    m_ = mu.reshape(-1).copy()
    done = np.zeros(n * z, dtype=bool)
    for _ in range(60):
        act = np.flatnonzero(~done)
        if not act.size:
            break
        p = pt[act]
        ev = np.linalg.eigvals(_schur(T[p], C[p], R[p], O[p], m_[act]))
        new = np.take_along_axis(ev, np.argmin(np.abs(ev - m_[act, None]), axis=-1)[:, None], -1)[:, 0]
        done[act] = np.abs(new - m_[act]) <= 4 * _EPS * np.abs(new)
        m_[act] = new
    return m_.reshape(n, z), done.reshape(n, z).all(axis=-1)


def _slow_vectors(lattice, q, qf, T, C, R, O, mu, basis, V, rows, idx, gauge):
    z, N, X, Xinv = basis
    eye = np.eye(O.shape[-1])
    used = [[] for _ in range(len(rows))]
    tau = lattice.float_positions()
    for b in range(z):
        S = _schur(T, C, R, O, mu[:, b])
        ev, vs = np.linalg.eig(S)
        s = np.empty((len(rows), z), complex)
        for n in range(len(rows)):
            # degenerate branches (Γ: S = 0) take different eigenvectors of S
            order = np.argsort(np.abs(ev[n] - mu[n, b]))
            c = next(c for c in order if c not in used[n])
            used[n].append(c)
            s[n] = vs[n][:, c]
        rest = -np.linalg.solve(O - mu[:, b, None, None] * eye, R @ s[..., None])[..., 0]
        v = np.einsum("ij,nj->ni", X, np.concatenate([s, rest], axis=-1))  # site gauge at qf
        # cell gauge: the same vector at q and at the folded qf = q - G (D_cell is periodic)
        v = v * np.repeat(conventions.bloch_phase(qf[:, None, :], tau[None, :, :]), 2, axis=-1)
        if gauge == "site":
            v = v / np.repeat(conventions.bloch_phase(q[:, None, :], tau[None, :, :]), 2, axis=-1)
        V[rows, :, idx[:, b]] = v


def _slow_bound(lattice, q, params, lam, groups=None, blocks=None):
    """Slow-subspace bound of the z smallest |λ| at each point (others inf): (N, m).

    The z branches of every point are bounded side by side as n z (point, branch) pairs (each
    pair's numbers depend on that pair only)."""
    out = np.full(lam.shape, np.inf)
    for rows, idx, basis, _, (T, C, R, O, mag_T, mag_s) in _slow_points(lattice, q, params, lam, groups, blocks):
        z = basis[0]
        cz = 4 * lattice.dim * _EPS * _basis_norm(basis)
        pt = np.repeat(np.arange(len(rows)), z)
        li = lam[rows[:, None], idx].reshape(-1)  # (n z,): point-major, branch-minor
        S = _schur(T[pt], C[pt], R[pt], O[pt], li)
        Oinv = np.linalg.norm(np.linalg.inv(O[pt] - li[:, None, None] * np.eye(O.shape[-1])), 2, axis=(-2, -1))
        eta = cz * (mag_T[pt] + mag_s[pt] ** 2 * Oinv + np.abs(li))
        ev = np.linalg.eigvals(S)
        if z == 2:
            kappa, kg = condition_2x2(S)
            bnd = _cap(kappa, kg, eta)
        else:
            bnd = _general_bound(S, ev, eta[:, None])
        c = np.argmin(np.abs(ev - li[:, None]), axis=-1)
        resid = np.abs(np.take_along_axis(ev, c[:, None], -1)[:, 0] - li)
        bb = bnd if bnd.ndim == 1 else np.take_along_axis(bnd, c[:, None], -1)[:, 0]
        out[rows[:, None], idx] = (resid + bb).reshape(len(rows), z)
    return out


def slow_matrix(lattice: Lattice, q, params, mu, lam):
    """The z x z slow-subspace matrix S(μ) at one wavevector ``q`` (2,), if the eigenvalues
    ``lam`` (m,) there are in the slow regime near Γ: ``(S, indices of the z slow ones)``;
    else None."""
    if lattice.n_sites == 1:
        return None
    names = lattice.parameters
    row = tuple(float(np.asarray(params[n])) for n in names)
    basis = _basis(lattice, row)
    if basis is None:
        return None
    lam = np.asarray(lam)[None]
    sel, idx = _slow_selection(lam, basis[0])
    if not sel[0]:
        return None
    sub = {n: np.array([v]) for n, v in zip(names, row)}
    T, C, R, O, _, _ = _slow_blocks(lattice, fold(lattice, np.asarray(q, float).reshape(1, 2)), sub, basis)
    return _schur(T, C, R, O, np.array([mu], complex))[0], [int(i) for i in idx[0]]


def error_bound(lattice: Lattice, q, params, lam):
    """Per-eigenvalue error estimate (module docstring) of eigenvalues ``lam``.

    Parameters
    ----------
    q : numpy.ndarray (N, 2)
    params : {name: array broadcastable to (N,)}
    lam : numpy.ndarray, complex (N, m)
        The computed eigenvalues (any order; refined or not).

    Returns
    -------
    numpy.ndarray, float (N, m)
    """
    q = np.asarray(q, float).reshape(-1, 2)
    lam = np.asarray(lam).reshape(q.shape[0], lattice.dim)
    N = q.shape[0]
    out = np.empty(lam.shape)
    for start in range(0, N, CHUNK):
        sl = slice(start, start + CHUNK)
        sub = {n: _rows(v, N)[sl] for n, v in params.items()}
        out[sl] = _bound(lattice, q[sl], sub, lam[sl])
    return out


def _bound(lattice, q, params, lam, groups=None, blocks=None):
    b = _plain_bound(lattice, q, params, lam)
    if lattice.n_sites > 1:
        b = np.minimum(b, _slow_bound(lattice, q, params, lam, groups, blocks))
    return b
