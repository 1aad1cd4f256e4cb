r"""Open-boundary spectra and the non-Hermitian skin effect of strips.

**Skin effect.** A strip is a 1-D system: :math:`(D\mathbf u)_n = \sum_\alpha H_\alpha
\mathbf u_{n+\alpha}` over cells n along T (:mod:`oddbands.strips`), with Bloch matrix
:math:`D(\theta) = \sum_\alpha H_\alpha e^{i\alpha\theta}`, :math:`\theta = q_\parallel|T|`.
Its spectral winding about a reference point is

.. math:: W(\lambda_{\rm ref}) = \frac{1}{2\pi}\oint_0^{2\pi} d\theta\,
          \partial_\theta \arg\det\big(D(\theta) - \lambda_{\rm ref}\big).

For a finite piece of L cells with open ends, eigenmodes at eigenvalues with
:math:`W(\lambda) > 0` pile up at the **start** (cell 0, the :math:`-\mathbf T` end) and
with :math:`W < 0` at the **end** (cell L-1). (Scalar check: :math:`D = a e^{i\theta} + b
e^{-i\theta}`, :math:`|a| > |b|`, has W(0) = +1 and open modes :math:`u_n \propto
(b/a)^{n/2}\sin(\ldots)`, decaying away from n = 0.) When the characteristic polynomial is
real, :math:`\det(D(\theta) - \lambda) = \det(D(-\theta) - \lambda)` (e.g. a strip with
an inversion centre), W = 0 everywhere and there is no skin effect.

The open piece's matrix is far from normal when W ≠ 0: its eigenvalues are
ill-conditioned, so :func:`open_spectrum` reports each eigenvalue's condition number
:math:`\kappa_i = \|w_i\|\|v_i\|/|w_i^\dagger v_i|` (left/right eigenvectors) and the
first-order error bound :math:`\kappa_i\,N\varepsilon\,\|D\|_2` (N the size).
"""
from __future__ import annotations

import json
import numbers

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import xarray as xr

from . import conventions
from .strips import Strip, hopping, strip_matrix

__all__ = ["spectral_winding", "winding_by_roots", "open_matrix", "open_spectrum", "DENSE_LIMIT"]


def _complex_number(x, name):
    """A user's complex number (never parsed from a string), finite."""
    if isinstance(x, (str, bytes, bool)) or not isinstance(x, (numbers.Number, np.number)):
        raise ValueError(f"{name} must be a number (complex allowed), got {x!r}")
    z = complex(x)
    if not np.isfinite(z):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return z


def spectral_winding(s: Strip, lambda_ref, *, n=256, max_n=1 << 12, **params) -> int:
    r"""Winding number of :math:`\det(D(\theta) - \lambda_{\rm ref})` as θ goes once round.

    The phase of the determinant (from the eigenvalues, a product of unit factors: no
    overflow) is followed on a θ grid, doubled until every step turns it by less than π/4.

    Raises
    ------
    ValueError
        When ``lambda_ref`` is within 1e-8 max|λ| of the periodic spectrum (W undefined).
    """
    lam_ref = _complex_number(lambda_ref, "lambda_ref")
    while True:
        theta = 2 * np.pi * np.arange(n) / n
        lam = np.linalg.eigvals(strip_matrix(s, theta / s.period, **params))
        d = lam - lam_ref
        dist = np.abs(d)
        if dist.min() <= 1e-8 * np.abs(lam).max():
            raise ValueError(f"lambda_ref = {lam_ref} lies on the periodic spectrum (distance {dist.min():.3g}); "
                             "the winding is undefined there")
        phase = np.prod(d / dist, axis=-1)
        step = np.angle(np.roll(phase, -1) * np.conj(phase))
        if np.abs(step).max() < np.pi / 4 or n >= max_n:
            break
        n *= 2
    if np.abs(step).max() >= np.pi / 4:
        raise ValueError(f"lambda_ref = {lam_ref} is within {dist.min():.3g} of the periodic spectrum: the "
                         f"determinant's phase is not resolved with {n} points (W is undefined on the spectrum)")
    return int(np.rint(step.sum() / (2 * np.pi)))


def winding_by_roots(s: Strip, lambda_ref, **params) -> int:
    r"""The same winding from the roots of :math:`P(z) = z^{Rm}\det(\sum_\alpha H_\alpha z^\alpha
    - \lambda_{\rm ref})`: (number of roots with :math:`|z| < 1`) − Rm (argument principle),
    the roots from the block companion pencil. An independent route for tests."""
    alphas, H = hopping(s, **params)
    R = int(alphas.max())
    m = s.dim
    C = [H[a].copy() for a in range(2 * R + 1)]  # coefficient of z^(alpha + R)
    C[R] = C[R] - _complex_number(lambda_ref, "lambda_ref") * np.eye(m)
    deg = 2 * R
    A = np.zeros((deg * m, deg * m), dtype=complex)
    B = np.eye(deg * m, dtype=complex)
    A[:-m, m:] = np.eye((deg - 1) * m)
    for k in range(deg):
        A[-m:, k * m:(k + 1) * m] = -C[k]
    B[-m:, -m:] = C[deg]
    z = sla.eig(A, B, right=False)
    inside = np.sum(np.isfinite(z) & (np.abs(z) < 1))
    return int(inside) - R * m


def open_matrix(s: Strip, length: int, *, ends="free", **params) -> sps.csr_array:
    r"""Real-space D of a piece of ``length`` cells of the strip, open at both ends.

    :math:`D_{n, n+\alpha} = H_\alpha` for cells :math:`0\le n, n+\alpha < L`. With free
    ends every bond that would leave the piece is removed: its contribution to the
    diagonal block of its inner end, :math:`-\sum_b (H_\alpha)_{ab}` per site a (a bond
    adds K to its ends' blocks and −K to the coupling, ``conventions`` item 3), is taken
    off. ``ends="clamped"`` keeps it (the cells beyond are fixed). Index ``n m + c``.
    """
    if not isinstance(length, (int, np.integer)) or isinstance(length, bool) or length < 1:
        raise ValueError(f"length must be a positive integer, got {length!r}")
    if ends not in ("free", "clamped"):
        raise ValueError(f"ends must be 'free' or 'clamped', got {ends!r}")
    alphas, H = hopping(s, **params)
    m = s.dim
    L = int(length)
    D = sps.csr_array((L * m, L * m), dtype=complex)
    for a, Ha in zip(alphas, H):
        if np.any(Ha):
            D = D + sps.kron(sps.eye_array(L, k=int(a)), sps.csr_array(Ha), format="csr")
    if ends == "free":
        corr = np.zeros((L, m, m), dtype=complex)
        for a, Ha in zip(alphas, H):
            if a == 0:
                continue
            # the site-block row sums sum_b (H_alpha)_{ab}, on site a's own 2x2 block
            rs = Ha.reshape(m // 2, 2, m // 2, 2).sum(axis=2)
            onsite = np.zeros((m, m), dtype=complex)
            for i in range(m // 2):
                onsite[2 * i:2 * i + 2, 2 * i:2 * i + 2] = rs[i]
            n = np.arange(L)
            out = (n + a < 0) | (n + a >= L)
            corr[out] += onsite
        D = D + sps.block_diag(list(corr), format="csr")
    return sps.csr_array(D)


def _left_vectors(D, lam, floor, steps=8):
    r"""Left eigenvectors of sparse ``D`` at its computed eigenvalues ``lam``, and each one's
    residual :math:`\|D^\dagger w - \bar\lambda_i w\|` (w unit).

    Inverse iteration on :math:`D^\dagger - \bar\lambda_i` (one sparse LU per eigenvalue), so
    each left vector belongs to the very λ_i of its right vector. (A second ARPACK run on
    :math:`D^\dagger` returns its own set of eigenvalues, which at κ ≳ 1e8 need not be the
    same set: pairing the two mixed up the conditions by factors up to 1e6.) The shift is
    λ_i itself, so a step or two converges, down to the backward error λ_i really has; the
    iteration stops when the residual is below ``floor``.
    """
    from scipy.sparse.linalg import splu

    N = D.shape[0]
    A = sps.csc_array(D.conj().T.astype(complex))
    eye = sps.eye_array(N, dtype=complex, format="csc")
    rng = np.random.default_rng(0)
    out = np.empty((N, len(lam)), dtype=complex)
    res = np.empty(len(lam))
    for i, z in enumerate(lam):
        # off the computed λ by a round-off so that the LU is never exactly singular
        lu = splu(sps.csc_array(A - (np.conj(z) + floor[i]) * eye))
        w = rng.standard_normal(N) + 1j * rng.standard_normal(N)
        for _ in range(steps):
            w = lu.solve(w)
            w = w / np.linalg.norm(w)
            res[i] = np.linalg.norm(A @ w - np.conj(z) * w)
            if res[i] <= floor[i]:
                break
        out[:, i] = w
    return out, res


#: Largest open piece solved densely by default.
DENSE_LIMIT = 2500


def open_spectrum(s: Strip, length: int, *, ends="free", n_modes=None, target=0.0, vectors=False, winding=False,
                  **params) -> xr.Dataset:
    r"""Open-boundary spectrum of a piece of ``length`` cells of a strip, with skin weights.

    Parameters
    ----------
    s : Strip
    length : int
        Cells along T.
    ends : {"free", "clamped"}
        See :func:`open_matrix`.
    n_modes : int or None
        None: every eigenvalue (dense, up to ``DENSE_LIMIT`` degrees of freedom). An
        integer: the ``n_modes`` eigenvalues nearest ``target`` by sparse shift-invert
        (ARPACK). (Not ``k``, ARPACK's name: ``k`` is a spring constant.)
    target : complex
        Shift for ``n_modes``.
    vectors : bool
        Keep the right eigenvectors.
    winding : bool
        Also compute :func:`spectral_winding` at every eigenvalue (NaN where it is
        undefined) and ``predicted_end`` = -sign(W): -1 the start (cell 0), +1 the end.

    Returns
    -------
    xarray.Dataset on dim ``mode``
        ``eigenvalue``; ``condition`` κ_i; ``error_bound`` κ_i N ε ‖D‖₂ (first order, with
        the backward-error growth factor p(N) = N of the QR algorithm: what double
        precision can promise for that eigenvalue; for ``n_modes``, with the larger of
        that and the residuals of the right (ARPACK) and left (inverse iteration at the
        same λ_i) vectors as the backward error); ``skin`` = Σ_n ρ_n
        sign(n − (L−1)/2) ∈ [−1, 1] (−1: all weight in the first half, at the start);
        ``profile`` (mode, n) the weight per cell; with ``vectors``, ``right``.
    """
    D = open_matrix(s, length, ends=ends, **params)
    if n_modes is None:
        lam, vl, vr, norm2, eta = _dense_eigenpairs(D)
    else:
        lam, vl, vr, norm2, eta = _sparse_eigenpairs(D, n_modes, target)
    order = conventions.sort_order(lam)
    lam, vl, vr, eta = lam[order].astype(complex), vl[:, order], vr[:, order], eta[order]
    vr = vr / np.linalg.norm(vr, axis=0)
    vl = vl / np.linalg.norm(vl, axis=0)
    with np.errstate(divide="ignore"):
        cond = 1.0 / np.abs(np.einsum("im,im->m", vl.conj(), vr))
    rho = (np.abs(vr) ** 2).reshape(length, s.dim, -1).sum(axis=1)  # (n, mode)
    sign = np.sign(np.arange(length) - (length - 1) / 2)
    data = {
        "eigenvalue": (("mode",), lam, {"long_name": "open-boundary eigenvalue λ", "units": "k"}),
        "condition": (("mode",), cond, {"long_name": "eigenvalue condition number ‖w‖‖v‖/|w^H v|"}),
        "error_bound": (("mode",), cond * eta, {"long_name": "first-order bound κ η, η = N ε ‖D‖₂ "
                                                 "(sparse: or the pair's residual if larger)", "units": "k"}),
        "skin": (("mode",), sign @ rho, {"long_name": "Σ_n ρ_n sign(n - (L-1)/2): -1 start, +1 end"}),
        "profile": (("n", "mode"), rho, {"long_name": "weight |u|² per cell along T"}),
    }
    if vectors:
        data["right"] = (("component", "mode"), vr)
    if winding:
        W = _windings(s, lam, params)
        data["winding"] = (("mode",), W)
        data["predicted_end"] = (("mode",), -np.sign(W), {"long_name": "-sign W: -1 start, +1 end, 0 none"})
    attrs = {"strip": json.dumps(s.describe()), "lattice": s.lattice.name, "length": int(length), "ends": ends,
             "norm2": norm2, "solver": "dense LAPACK geev" if n_modes is None else f"ARPACK shift-invert at {complex(target)}",
             "parameters": json.dumps({p: float(v) for p, v in params.items()}),
             "conventions": conventions.CONVENTIONS_VERSION}
    return xr.Dataset(data, coords={"mode": np.arange(len(lam)), "n": np.arange(length)}, attrs=attrs)


def _dense_eigenpairs(D):
    """Every eigenvalue of sparse ``D`` (N x N) densely with left and right vectors; ‖D‖₂ and
    the backward error N ε ‖D‖₂ of each (the QR algorithm's growth factor p(N) = N)."""
    N = D.shape[0]
    if N > DENSE_LIMIT:
        raise ValueError(f"an open piece of {N} degrees of freedom is above DENSE_LIMIT = {DENSE_LIMIT}; "
                         "give n_modes (and target) for a sparse shift-invert solve")
    Dd = D.toarray()
    if not np.any(Dd.imag):
        Dd = Dd.real
    lam, vl, vr = sla.eig(Dd, left=True, right=True)
    norm2 = float(np.linalg.norm(Dd, 2))
    return lam, vl, vr, norm2, np.full(len(lam), N * np.finfo(float).eps * norm2)


def _sparse_eigenpairs(D, n_modes, target):
    """The ``n_modes`` eigenvalues nearest ``target`` (ARPACK shift-invert), their right and
    left vectors (:func:`_left_vectors`), ‖D‖₂ (one singular value) and each one's backward
    error: the larger of N ε ‖D‖₂ and the pair's residuals."""
    from scipy.sparse.linalg import eigs, svds

    N = D.shape[0]
    if not isinstance(n_modes, (int, np.integer)) or not 0 < n_modes < N - 1:
        raise ValueError(f"n_modes must be an integer with 0 < n_modes < {N - 1}, got {n_modes!r}")
    sigma = _complex_number(target, "target")
    lam, vr = eigs(D.astype(complex), k=int(n_modes), sigma=sigma, which="LM")
    norm2 = float(svds(D.astype(complex), k=1, return_singular_vectors=False)[0])
    vr = vr / np.linalg.norm(vr, axis=0)
    # ARPACK's λ_i have their own backward error (its tolerance acts on (D - σ)^-1): the
    # right and left residuals join N ε ‖D‖ in the bound
    resid = np.linalg.norm(D @ vr - vr * lam, axis=0)
    floor = np.maximum(resid, N * np.finfo(float).eps * norm2)
    vl, resl = _left_vectors(D, lam, floor)
    return lam, vl, vr, norm2, np.maximum(np.maximum(resid, resl), N * np.finfo(float).eps * norm2)


def _windings(s, lam, params):
    """:func:`spectral_winding` at each eigenvalue, NaN where it is undefined (on the periodic
    spectrum)."""
    W = np.full(len(lam), np.nan)
    for i, x in enumerate(lam):
        try:
            W[i] = spectral_winding(s, x, **params)
        except ValueError:
            pass
    return W
