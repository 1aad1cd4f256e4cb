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
  whether or not the eigenvalues were refined. Near a reciprocal vector G ≠ 0 (the blocks
  are built at the folded :math:`\mathbf q - \mathbf G`) it adds the rounding of G, ``FOLD_C``.

The bound is an estimate, not a proof (first order, constants as stated); tests check
that it covers the true error against mpmath on random lattices and hard cases.
"""
from __future__ import annotations

import numpy as np

from . import conventions
from .lattice import Lattice
from ._cache import cached_by_identity
from .evaluator.bloch import compiled_matrix, evaluator

# refine_slow and slow_matrix resolve through __getattr__ (oddbands._slow)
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
#: Near a reciprocal vector G ≠ 0 the slow subspace works at the folded q_f = q - G, G rounded
#: (a few ulps of |G_x| + |G_y|): the slow bound adds :math:`|\lambda|(t + t^2/4)`,
#: :math:`t = c_G\epsilon(|G_x| + |G_y|)/|q_f|` (a slow λ is quadratic in q_f; 16 = 2 for the
#: derivative, 8 ulps for G; the square where |q_f| is below the rounding of G).
FOLD_C = 16.0
#: Points per block of the error-bound pass (bounds temporary memory).
CHUNK = 1 << 14


@cached_by_identity(maxsize=128)
def bond_arrays(lattice: Lattice):
    """Per-bond float data: tail and head indices, unit vectors, rest vectors, names."""
    tails = np.array([lattice.site_index(b.tail) for b in lattice.bonds])
    heads = np.array([lattice.site_index(b.head) for b in lattice.bonds])
    d = _stored_bond_vectors(lattice)
    if d is None:  # the same floats as the stored ones: each exact coordinate correctly rounded
        d = lattice.float_bond_vectors()
    return tails, heads, d, tuple(b.k for b in lattice.bonds), tuple(b.ko for b in lattice.bonds)


def _stored_bond_vectors(lattice):
    """The rest vectors (nb, 2) stored in the fused real-form kernel's module when its file is in
    the disk cache (the same floats as from the exact vectors, read without sympy), else None."""
    from . import fast

    d = getattr(fast._stored_real(lattice), "BOND_VECTORS", None)
    return None if d is None or len(d) != len(lattice.bonds) else np.array(d, float).reshape(-1, 2)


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
        from ._slow import _slow_bound  # the slow subspace imports this module's bound pieces

        b = np.minimum(b, _slow_bound(lattice, q, params, lam, groups, blocks))
    return b


def __getattr__(name):
    # the slow-subspace names moved to oddbands._slow (which imports this module): resolved
    # there on first access, so ``from oddbands.accuracy import refine_slow`` still works
    if name in ("refine_slow", "slow_matrix"):
        from . import _slow

        return getattr(_slow, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
