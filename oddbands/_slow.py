r"""The slow subspace near Γ: the refinement of the z slow eigenvalues and their bound
(the numpy reference route; :mod:`oddbands.accuracy` derives both, its sections "Slow
subspace" and "Error bound"). Split from :mod:`oddbands.accuracy`, whose public names
``refine_slow`` and ``slow_matrix`` still resolve there; the flagged points of the fused
kernel use it through :mod:`oddbands._flagged`."""
from __future__ import annotations

import math

import numpy as np

from . import conventions
from .accuracy import (FOLD_C, KERNEL_RTOL, SLOW_RTOL, _EPS, _cap, _general_bound, _rows, _stiffness, bond_arrays,
                       condition_2x2)
from .bz import fold
from .lattice import Lattice
from ._cache import cached, cached_by_identity

__all__ = ["refine_slow", "slow_matrix"]


def _kernels(lattice, params_rows):
    """Slow-subspace bases at distinct parameter rows (U, nparams).

    Returns a list of ``None`` (no usable kernel: D(0) defective at 0, or no kernel beyond
    nothing) or ``(z, N, X, Xinv)``.
    """
    return [_basis(lattice, tuple(float(x) for x in row)) for row in params_rows]


@cached_by_identity(maxsize=4096)
def _basis(lattice, row):
    """:func:`_kernel` looked up by the lattice's identity first (a hit costs a dict lookup, not
    a hash of the lattice's bonds: several µs of a one-point call; a miss asks :func:`_kernel`,
    so equal lattices still share one basis)."""
    return _kernel(lattice, row)


@cached_by_identity(maxsize=4096, by_value=False)  # a tuple of arrays: by identity only
def _basis_norm(basis):
    """‖X‖₂‖X⁻¹‖₂ of a slow basis, once per basis (two SVDs a call otherwise)."""
    return np.linalg.norm(basis[2], 2) * np.linalg.norm(basis[3], 2)


@cached(maxsize=4096)
def _kernel(lattice, row):
    """The slow basis at one parameter row (cached: every chunk of a sweep must use the
    very same basis, or results would depend on the chunking in the last bit)."""
    out = []
    for row in (row,):
        D0 = _gamma_matrix(lattice, row)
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


def _gamma_matrix(lattice, row):
    r"""D(0) (m, m) complex from the bond form :math:`\sum_b P_b^T K_b P_b`, :math:`P_b\mathbf u =
    \mathbf u_h - \mathbf u_t` (module docstring of :mod:`oddbands.accuracy`) at the parameter
    ``row`` (values in ``lattice.parameters`` order): no symbolic D, so a warm process needs no
    sympy here (the float bond data of :func:`oddbands.accuracy.bond_arrays`)."""
    tails, heads, d, ks, kos = bond_arrays(lattice)
    value = dict(zip(lattice.parameters, row))
    K = conventions.bond_stiffness(d, np.array([value[n] for n in ks], float), np.array([value[n] for n in kos], float))
    D0 = np.zeros((lattice.dim, lattice.dim))
    for b, (t, h) in enumerate(zip(tails, heads)):
        if t == h:  # a bond to the site's own image does not stretch at q = 0
            continue
        t, h = 2 * t, 2 * h
        D0[t:t + 2, t:t + 2] += K[b]
        D0[h:h + 2, h:h + 2] += K[b]
        D0[t:t + 2, h:h + 2] -= K[b]
        D0[h:h + 2, t:t + 2] -= K[b]
    return D0.astype(complex)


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
    for rows, idx, basis, qf, (T, C, R, O, mag_T, mag_s) in _slow_points(lattice, q, params, lam, groups, blocks):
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
        out[rows[:, None], idx] = (resid + bb + _fold_term(q[rows][pt], qf[pt], li)).reshape(len(rows), z)
    return out


def _fold_term(q, qf, li):
    r"""The rounding of G = q - q_f in the slow bound (``accuracy.FOLD_C``): (n,) for λ ``li``
    (n,) at points ``q``, folded ``qf`` (n, 2); 0 at q_f = q (no fold).

    A slow λ is quadratic in q_f, so a rounding δ = c ε|G|/2 of q_f moves it by at most
    :math:`|\lambda|((1 + \delta/r)^2 - 1) = |\lambda|(t + t^2/4)`, t = 2δ/r = FOLD_C ε|G|/r:
    the square matters where |q_f| is below the rounding of G (the relative error exceeds 1).
    """
    g = np.abs(q[:, 0] - qf[:, 0]) + np.abs(q[:, 1] - qf[:, 1])
    r = np.hypot(qf[:, 0], qf[:, 1])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.where((g > 0) & (r > 0), FOLD_C * _EPS * g / np.where(r > 0, r, 1.0), 0.0)
        return np.abs(li) * (t + 0.25 * t * t)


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
