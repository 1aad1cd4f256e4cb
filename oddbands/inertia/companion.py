r"""Masses, drags and the two solvers of :math:`(s^2M + s\Gamma + D)\mathbf v = 0`.

The general solver is the scaled first companion form (:func:`companion_matrix`,
:func:`_solve_general`); the fast one, for uniform m and γ, the scalar quadratic per
eigenvalue of D (:func:`_solve_uniform`). The package docstring gives both, their left
vectors and error bounds.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .. import conventions
from ..numeric import ParameterError

#: Mode classification codes of :func:`inertial_spectrum` (``kind``).
MODE_KINDS = {0: "overdamped", 1: "underdamped", 2: "growing"}
#: Re s or Im s counts as nonzero above max(4 error_bound, MODE_RTOL * max|s| at that q).
MODE_RTOL = 1e-10

_EPS = np.finfo(float).eps


def _site_values(lattice, value, name, *, zero_ok):
    """Per-site values (n_sites,) from a scalar or a dict site name -> value."""
    names = [s.name for s in lattice.sites]
    if isinstance(value, dict):
        unknown = sorted(set(value) - set(names))
        missing = [n for n in names if n not in value]
        if unknown or missing:
            raise ParameterError(f"{name} by site needs exactly the sites {names} of {lattice.name}; "
                                 f"unknown {unknown}, missing {missing}")
        vals = [value[n] for n in names]
    else:
        vals = [value] * len(names)
    out = []
    for n, v in zip(names, vals):
        if isinstance(v, (bool, str, bytes)) or np.ndim(v) != 0:
            raise ParameterError(f"{name} of site {n} must be a real number, got {v!r}")
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise ParameterError(f"{name} of site {n} must be a real number, got {v!r}") from None
        if not np.isfinite(x) or x < 0 or (x == 0 and not zero_ok):
            need = "non-negative" if zero_ok else "positive"
            raise ParameterError(f"{name} of site {n} must be a {need} finite number, got {v!r}")
        out.append(x)
    return np.array(out)


def _diagonals(lattice, mass, gamma):
    """(m_diag, g_diag) of length 2 n_sites, and whether both are uniform."""
    m = _site_values(lattice, mass, "mass", zero_ok=False)
    g = _site_values(lattice, gamma, "gamma", zero_ok=True)
    uniform = bool(np.all(m == m[0]) and np.all(g == g[0]))
    return np.repeat(m, 2), np.repeat(g, 2), uniform


def companion_matrix(D, m_diag, g_diag):
    r"""Scaled companion matrices :math:`\hat L` of :math:`s^2M + s\Gamma + D` and their scales σ.

    Parameters
    ----------
    D : numpy.ndarray, shape (..., m, m)
    m_diag, g_diag : numpy.ndarray, shape (m,)
        Diagonals of M (> 0) and Γ (>= 0).

    Returns
    -------
    L : numpy.ndarray, shape (..., 2m, 2m)
        Eigenvalues :math:`\hat s = s/\sigma`, eigenvectors :math:`(\mathbf v, \hat s\mathbf v)`.
    sigma : numpy.ndarray, shape (...)
    """
    D = np.asarray(D)
    m = D.shape[-1]
    A = -D / m_diag[:, None]  # -M^{-1} D
    B = -g_diag / m_diag
    sigma = np.sqrt(np.linalg.norm(A, axis=(-2, -1)))
    # at Γ (D = 0) the drag sets the scale; with neither, any scale is exact
    sigma = np.where(sigma > 0, sigma, np.max(np.abs(B)) if np.any(B) else 1.0)
    L = np.zeros(D.shape[:-2] + (2 * m, 2 * m), dtype=np.result_type(D, float))
    L[..., :m, m:] = np.eye(m)
    L[..., m:, :m] = A / sigma[..., None, None] ** 2
    L[..., m:, m:] = np.eye(m) * (B / sigma[..., None, None])
    return L, sigma


def _solve_general(D, m_diag, g_diag, vectors):
    """Exponents (N, 2m), error bounds, and optionally right/left vectors of the QEP."""
    m = D.shape[-1]
    L, sigma = companion_matrix(D, m_diag, g_diag)
    if np.iscomplexobj(L) and not np.any(L.imag):
        L = L.real
    sh, X = np.linalg.eig(L)
    sh, X = sh.astype(complex), X.astype(complex)
    # Y^H X = 1. Exactly defective points (an EP to machine precision, e.g. Γ with γ = 0,
    # where u = u0 + v0 t is a Jordan block) have no biorthogonal basis: the
    # pseudo-inverse keeps them finite, and their huge κ flags them.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        try:
            Xi = np.linalg.inv(X)
        except np.linalg.LinAlgError:
            Xi = np.full_like(X, np.inf)
        bad = ~np.all(np.isfinite(Xi) & (np.abs(Xi) < 1e150), axis=(-2, -1))
    if np.any(bad):
        Xi[bad] = np.linalg.pinv(X[bad])
    Y = np.conj(np.swapaxes(Xi, -1, -2))
    kappa = np.linalg.norm(X, axis=-2) * np.linalg.norm(Y, axis=-2)
    bound = sigma[..., None] * (2 * m) * _EPS * np.linalg.norm(L, axis=(-2, -1))[..., None] * kappa
    s = sigma[..., None] * sh
    if not vectors:
        return s, bound, None, None
    top, bot = X[..., :m, :], X[..., m:, :]
    # v from whichever block carries it more accurately (the bottom is ŝ v)
    use_top = (np.abs(sh) <= 1)[..., None, :]
    V = np.where(use_top, top, bot / np.where(sh == 0, 1, sh)[..., None, :])
    V = conventions.fix_gauge(V)
    W = Y[..., m:, :] / m_diag[:, None]
    W = _normalise_left(W, V, s, m_diag, g_diag)
    return s, bound, V, W


def _normalise_left(W, V, s, m_diag, g_diag):
    """Scale left vectors so that w^H (2 s M + Γ) v = 1."""
    Pv = (2 * s[..., None, :] * m_diag[:, None] + g_diag[:, None]) * V
    norm = np.einsum("...in,...in->...n", np.conj(W), Pv)
    return W / np.conj(np.where(norm != 0, norm, 1))[..., None, :]


def _solve_uniform(lam, Vd, Wd, Dflat, mass, gamma, vectors):
    """Fast path: the scalar quadratic per eigenvalue of D."""
    s2 = conventions.inertial_exponents(lam, mass, gamma)  # (N, m, 2)
    N, m = lam.shape
    s = s2.reshape(N, 2 * m)
    dP = np.abs(2 * mass * s + gamma)
    kappa_d = np.linalg.norm(Wd, axis=-2)  # ‖v‖ = 1 and w^H v = 1
    bound_lam = m * _EPS * np.linalg.norm(Dflat, axis=(-2, -1))[:, None] * kappa_d
    bound = np.repeat(bound_lam, 2, axis=-1) / np.where(dP > 0, dP, np.inf) + 4 * _EPS * np.abs(s)
    bound = np.where(dP > 0, bound, np.inf)
    if not vectors:
        return s, bound, None, None
    V = np.repeat(Vd, 2, axis=-1)
    W = np.repeat(Wd, 2, axis=-1) / np.conj(np.where(dP > 0, 2 * mass * s + gamma, 1))[:, None, :]
    return s, bound, V, W


def _flat_points(ds, lattice):
    """Flattened wavevectors and parameter values in the layout of a spectrum Dataset."""
    ref = ds.eigenvalue.isel(band=0, drop=True)
    qx, qy = xr.broadcast(ds.qx, ref)[0], xr.broadcast(ds.qy, ref)[0]
    q = np.stack([qx.transpose(*ref.dims).values.ravel(), qy.transpose(*ref.dims).values.ravel()], axis=-1)
    p = {n: xr.broadcast(ds[n], ref)[0].transpose(*ref.dims).values.ravel() for n in lattice.parameters}
    return q, p, ref.dims, ref.shape


def _kinds(s, bound):
    """Mode kind codes (MODE_KINDS) for exponents (..., 2m) with their error bounds."""
    scale = np.abs(s).max(axis=-1, keepdims=True)
    tol = np.maximum(4 * np.where(np.isfinite(bound), bound, 0), MODE_RTOL * scale)
    kind = np.where(np.abs(s.imag) > tol, 1, 0)
    return np.where(s.real > tol, 2, kind).astype(np.int8)
