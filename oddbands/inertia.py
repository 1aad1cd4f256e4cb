r"""Inertial spectra of odd lattices: underdamped waves, their stability and their EPs.

With masses and drags on the sites (``conventions`` item 10),
:math:`M\ddot{\mathbf u} + \Gamma\dot{\mathbf u} = -D\mathbf u`, a Bloch mode
:math:`\mathbf v e^{st}` solves the quadratic eigenproblem

.. math:: P(s)\,\mathbf v \equiv (s^2 M + s\Gamma + D(\mathbf q))\,\mathbf v = 0,

:math:`2m` exponents per wavevector for a :math:`m\times m` matrix D (``m = 2 n_sites``).

Two solvers, each tested against the other:

* **general** (any masses and drags): the scaled first companion form
  :math:`\hat L = \begin{pmatrix}0 & 1\\ -M^{-1}D/\sigma^2 & -M^{-1}\Gamma/\sigma\end{pmatrix}`,
  :math:`s = \sigma\hat s`, with :math:`\sigma = \|M^{-1}D\|_F^{1/2}` (so both blocks are
  O(1): Fan, Lin and Van Dooren's scaling), solved in batch by ``numpy.linalg.eig``. The
  eigenvectors are :math:`(\mathbf v, \hat s\mathbf v)`; the left ones, biorthonormal to
  them, give :math:`\mathbf w = M^{-1}\hat{\mathbf y}_2` with
  :math:`\mathbf w^\dagger P(s) = 0`.
* **fast** (uniform m and γ): each eigenvalue λ of D (from :func:`oddbands.spectrum`, with
  its accurate acoustic branches near Γ) gives :math:`m s^2 + \gamma s + \lambda = 0`
  (``conventions.inertial_exponents``), with the same right vector and
  :math:`\mathbf w = \mathbf w_D/\overline{(2ms + \gamma)}`.

Left vectors are normalised by :math:`\mathbf w^\dagger P'(s)\mathbf v = \mathbf
w^\dagger(2sM + \Gamma)\mathbf v = 1`, which is the biorthonormality of the companion
pencil; then the first-order change of s is :math:`\delta s = -\mathbf w^\dagger\,\delta P\,
\mathbf v`.

**Error bound** (``error_bound``), first order, per exponent: general path
:math:`\sigma\,p\,\epsilon\,\|\hat L\|_F\,\kappa(\hat s)` with the Wilkinson condition
number :math:`\kappa = \|\hat{\mathbf x}\|\|\hat{\mathbf y}\|/|\hat{\mathbf y}^\dagger
\hat{\mathbf x}|` of the scaled companion matrix and :math:`p = 2m` its dimension (LAPACK
Users' Guide §4.8 gives ``EPSMCH*ABNRM/RCONDE`` without the factor p, the modest
polynomial of the QR algorithm's backward error; without it the bound was exceeded by
2x against a 60-digit reference); fast path :math:`m\,\epsilon\|D\|_F\,\kappa_D(\lambda)/
|2ms + \gamma| + 4\epsilon|s|` (the error of λ through :math:`ds/d\lambda = -1/(2ms+\gamma)`,
plus the rounding of the root formula). Both diverge at an exceptional point, where first
order fails (the true error there is :math:`\sim\sqrt{\epsilon}`).

**Stability** (uniform m > 0, γ >= 0; derived in :func:`stability_condition` by
Routh–Hurwitz on the real quartic :math:`p\bar p`): both roots of
:math:`m s^2 + \gamma s + a + ib` have :math:`\mathrm{Re}\,s < 0` iff

.. math:: \gamma^2 a > m\,b^2

(which implies a > 0). So any mode with :math:`b \neq 0` (a wave of the overdamped
problem) grows once :math:`m > m_c = \gamma^2 a/b^2`: inertia destabilises odd waves.

**Mode kinds** (``MODE_KINDS``): overdamped (real s <= 0), underdamped (Im s != 0,
Re s <= 0), growing (Re s > 0). **Exceptional points** of the quadratic problem (two s
coalesce): for uniform m, γ they are :math:`\gamma^2 = 4m\lambda` with λ real, and the EPs
of D itself (each then a double root twice); :func:`inertial_exceptional_points` locates
them in any one parameter on the companion matrix with the machinery of
:mod:`oddbands.exceptional` (a sign change of a real pair indicator refined by Brent,
confirmed by :func:`oddbands.exceptional.ep_signatures`).
"""
from __future__ import annotations

import json

import numpy as np
import sympy as sp
import xarray as xr
from scipy import optimize

from . import conventions
from .bz import bz_grid, bz_path, high_symmetry_points
from .lattice import Lattice
from .numeric import ParameterError, as_wavevectors, check_parameters, numeric_dynamical_matrix
from .spectra import _solve as _solve_d
from .spectra import spectrum

__all__ = [
    "MODE_KINDS", "inertial_spectrum", "inertial_bands", "inertial_stability", "stability_condition",
    "stable_closed_form", "growth_rate_closed_form", "critical_mass", "companion_matrix",
    "inertial_classify", "inertial_exceptional_points", "inertial_phase_diagram", "PHASES",
    "inertial_critical_ratio", "inertial_ep_contour", "inertial_ep_charge",
]

#: Mode classification codes of :func:`inertial_spectrum` (``kind``).
MODE_KINDS = {0: "overdamped", 1: "underdamped", 2: "growing"}
#: Phases of :func:`inertial_phase_diagram`.
PHASES = {0: "overdamped", 1: "underdamped", 2: "growing"}
#: Re s or Im s counts as nonzero above max(4 error_bound, MODE_RTOL * max|s| at that q).
MODE_RTOL = 1e-10

_EPS = np.finfo(float).eps
#: Exponents are real, or conjugate to each other, to this × max|s| (:func:`_ep_indicator`).
PAIR_RTOL = 1e-6
#: A refined sign change of the closest-pair discriminant is an EP when |disc| <= this × max|s|².
EP_ACCEPT_RTOL = 1e-8


# -- masses and drags -------------------------------------------------------------------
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


def inertial_spectrum(lattice: Lattice, q, *, mass, gamma=1.0, vectors=False, fast=True,
                      gauge=conventions.DEFAULT_GAUGE, **params):
    r"""Exponents s of the inertial modes :math:`\mathbf v e^{st}` at any set of wavevectors.

    Solves :math:`(s^2M + s\Gamma + D(\mathbf q))\mathbf v = 0` (``conventions`` item 10).

    Parameters
    ----------
    lattice : Lattice
    q : array_like (..., 2) or xarray.DataArray with a dim ``xy``
        As for :func:`oddbands.spectrum`.
    mass : float or dict
        Mass m > 0 of every site, or a dict site name -> mass.
    gamma : float or dict
        Drag γ >= 0 (γ = 0: undamped), likewise.
    vectors : bool
        Also return right vectors ``right`` (unit norm, gauge of ``conventions`` item 5)
        and left vectors ``left`` with :math:`\mathbf w^\dagger(2sM+\Gamma)\mathbf v = 1`.
    fast : bool
        Uniform mass and drag: the scalar quadratic per eigenvalue of D. ``False`` (or
        site-dependent values) uses the companion form.
    gauge : {"cell", "site"}
    **params
        Lattice parameters, scalars, 1-D sweeps or DataArrays as for :func:`oddbands.spectrum`.

    Returns
    -------
    xarray.Dataset
        ``s`` (..., mode) with 2m modes per q in the order ``conventions.inertial_sort_order``;
        ``omega`` = i s; ``frequency`` = Re ω = -Im s; ``decay_rate`` = -Re s;
        ``error_bound`` (first-order bound on |δs|, see the module docstring); ``kind``
        (codes of ``MODE_KINDS``); with ``vectors``, ``right`` and ``left``
        (..., component, mode). Dims and coords as :func:`oddbands.spectrum`, ``band``
        replaced by ``mode``.

    Examples
    --------
    >>> import oddbands as ob
    >>> ds = ob.inertial_spectrum(ob.triangular(), [[0.3, 0.1]], mass=1.0, gamma=0.5, k=1.0, ko=0.4)
    >>> ds.s.dims, ds.sizes["mode"]
    (('q', 'mode'), 4)
    """
    m_diag, g_diag, uniform = _diagonals(lattice, mass, gamma)
    use_fast = fast and uniform
    # fast=False: the real form of oddbands.fast only speeds up huge sweeps, and building it
    # symbolically costs far more than the companion solves here
    ds = spectrum(lattice, q, vectors=use_fast, gauge=gauge, omega=False, fast=False, **params)
    flat_q, flat_p, dims, shape = _flat_points(ds, lattice)
    m = lattice.dim
    Dflat = numeric_dynamical_matrix(lattice, gauge)(flat_q, **flat_p).reshape(-1, m, m)
    if use_fast:
        lam = ds.eigenvalue.transpose(*dims, "band").values.reshape(-1, m)
        Vd = ds.right.transpose(*dims, "component", "band").values.reshape(-1, m, m)
        Wd = ds.left.transpose(*dims, "component", "band").values.reshape(-1, m, m)
        s, bound, V, W = _solve_uniform(lam, Vd, Wd, Dflat, m_diag[0], g_diag[0], vectors)
    else:
        s, bound, V, W = _solve_general(Dflat, m_diag, g_diag, vectors)
    order = conventions.inertial_sort_order(s)
    s = np.take_along_axis(s, order, -1)
    bound = np.take_along_axis(bound, order, -1)
    kind = _kinds(s, bound)
    mdims = tuple(dims) + ("mode",)
    full = tuple(shape) + (2 * m,)
    # plain tuples: a DataArray would bring back the path coordinate "s", the exponent's name here
    coords = {("path" if c == "s" else c): (v.dims, v.values, v.attrs) for c, v in ds.coords.items()
              if "band" not in v.dims and "component" not in v.dims}
    coords["mode"] = np.arange(2 * m)
    omega = conventions.omega_from_exponent(s)
    data = {
        "s": (mdims, s.reshape(full), {"long_name": "exponent s of the mode v e^{st}",
                                       "definition": "(s² M + s Γ + D) v = 0", "units": "1/time"}),
        "omega": (mdims, omega.reshape(full), {"long_name": "complex frequency ω", "definition": "ω = i s"}),
        "frequency": (mdims, omega.real.reshape(full), {"long_name": "frequency Re ω = -Im s"}),
        "decay_rate": (mdims, -s.real.reshape(full), {"long_name": "decay rate -Re s"}),
        "error_bound": (mdims, bound.reshape(full), {"long_name": "first-order bound on |δs|"}),
        "kind": (mdims, kind.reshape(full), {"flag_values": np.arange(3, dtype=np.int8),
                                             "flag_meanings": " ".join(MODE_KINDS.values())}),
    }
    if vectors:
        V = np.take_along_axis(V, order[:, None, :], -1)
        W = np.take_along_axis(W, order[:, None, :], -1)
        comp = tuple(dims) + ("component", "mode")
        data["right"] = (comp, V.reshape(tuple(shape) + (m, 2 * m)), {"long_name": "right vectors v (columns)"})
        data["left"] = (comp, W.reshape(tuple(shape) + (m, 2 * m)),
                        {"long_name": "left vectors w (columns), w^H (2sM + Γ) v = 1"})
        coords["component"] = np.arange(m)
        coords["site"] = ("component", [st.name for st in lattice.sites for _ in range(2)])
        coords["axis"] = ("component", ["x", "y"] * lattice.n_sites)
    attrs = {k: v for k, v in ds.attrs.items() if k not in ("gamma", "band_order")}
    attrs.update(mass=json.dumps(dict(zip([st.name for st in lattice.sites], m_diag[::2].tolist()))),
                 gamma=json.dumps(dict(zip([st.name for st in lattice.sites], g_diag[::2].tolist()))),
                 solver="scalar quadratic per eigenvalue of D" if use_fast else "scaled companion form",
                 mode_order="conventions.inertial_sort_order: ascending Re(-s), ties by Im(-s)",
                 equation="(s² M + s Γ + D(q)) v = 0, modes v e^{st}, ω = i s")
    return xr.Dataset(data, coords=coords, attrs=attrs)


def inertial_bands(lattice: Lattice, path="GMKG", n=200, *, mass, gamma=1.0, **kwargs):
    """:func:`inertial_spectrum` along a labelled zone path (:func:`oddbands.bz_path`).

    The path coordinate is ``path`` (``s`` is the exponent); attrs ``ticks``, ``tick_labels``.
    """
    return inertial_spectrum(lattice, bz_path(lattice, path, n), mass=mass, gamma=gamma, **kwargs)


# -- stability --------------------------------------------------------------------------
def stability_condition():
    r"""Derive, with sympy, when both roots of :math:`m s^2 + \gamma s + a + ib` have Re s < 0.

    A complex polynomial p is Hurwitz iff the real polynomial :math:`p\bar p` is (its
    roots are those of p and their conjugates, with the same real parts). For the quartic
    :math:`p\bar p = \sum_j c_j s^j` Routh–Hurwitz requires every :math:`c_j > 0` and
    :math:`\Delta_3 = c_3c_2c_1 - c_1^2c_4 - c_3^2c_0 > 0`.

    Returns
    -------
    dict
        ``coefficients`` (c_4 … c_0), ``hurwitz`` (Δ_2, Δ_3, factored) and ``condition``
        (the remaining factor that must be positive, in a, b, m, γ).
    """
    a, b, s = sp.symbols("a b s", real=True)
    m, g = sp.symbols("m gamma", positive=True)
    p = m * s**2 + g * s + a + sp.I * b
    pbar = m * s**2 + g * s + a - sp.I * b
    quartic = sp.Poly(sp.expand(p * pbar), s)
    c4, c3, c2, c1, c0 = quartic.all_coeffs()
    d2 = sp.factor(c3 * c2 - c4 * c1)
    d3 = sp.factor(c3 * c2 * c1 - c1**2 * c4 - c3**2 * c0)
    _, factors = sp.factor_list(d3)
    cond = [f for f, _ in factors if f.free_symbols & {a, b}]
    return {"coefficients": (c4, c3, c2, c1, c0), "hurwitz": (d2, d3),
            "condition": cond[0] if len(cond) == 1 else sp.Mul(*cond), "symbols": (a, b, m, g)}


def stable_closed_form(lam, mass, gamma):
    r"""Closed-form stability of :math:`m s^2 + \gamma s + \lambda`: :math:`\gamma^2\,\mathrm{Re}\,\lambda
    > m\,(\mathrm{Im}\,\lambda)^2` (see :func:`stability_condition`). Boolean array like ``lam``."""
    lam = np.asarray(lam, dtype=complex)
    return gamma**2 * lam.real > mass * lam.imag**2


def growth_rate_closed_form(lam, mass, gamma):
    r"""Largest Re s of the two roots of :math:`m s^2 + \gamma s + \lambda`:
    :math:`(\mathrm{Re}\sqrt{\gamma^2 - 4m\lambda} - \gamma)/(2m)`."""
    lam = np.asarray(lam, dtype=complex)
    return (np.sqrt(gamma**2 - 4 * mass * lam).real - gamma) / (2 * mass)


def critical_mass(lam, gamma):
    r"""Mass :math:`m_c = \gamma^2 a/b^2` above which the mode of λ = a + ib grows (inf if b = 0
    and a > 0; 0 if a <= 0)."""
    lam = np.asarray(lam, dtype=complex)
    a, b2 = lam.real, lam.imag**2
    with np.errstate(divide="ignore", invalid="ignore"):
        mc = np.where(b2 > 0, gamma**2 * a / np.where(b2 > 0, b2, 1), np.inf)
    return np.where(a <= 0, 0.0, mc)


def inertial_stability(lattice: Lattice, *, mass, gamma=1.0, n=48, refine=True, rtol=1e-10, fast=True, **params):
    r"""Fastest-growing inertial mode over the Brillouin zone: :math:`\max_{\mathbf q,j}\mathrm{Re}\,s_j`.

    Like :func:`oddbands.stability`: an ``n`` x ``n`` zone grid (plus the high-symmetry
    points), then (``refine``) Nelder–Mead from the best grid point. At Γ the translation
    modes (s = 0) are excluded. Stable when the maximum is ``<= rtol * max|s|``.

    For uniform m, γ also the closed form (:func:`stability_condition`): ``critical_mass``
    :math:`\min_{\mathbf q, n}\gamma^2 a_n/b_n^2` over the same points (refined likewise), the
    mass above which some mode grows. Its eigenvalues are :func:`oddbands.spectrum`'s, accurate
    near Γ: there the acoustic λ = O(q²) have m_c = O(1/q²) → ∞, so Γ's optical modes (not
    the translations) set m_c at Γ, and a refined m_c is kept only below the grid value and
    where its eigenvalue is resolved (``RESOLVED_RTOL``).

    Returns
    -------
    xarray.Dataset
        Scalars ``growth_rate``, ``s`` (the fastest mode), ``qx``, ``qy``, ``mode``,
        ``max_abs``, ``stable``; for uniform m, γ ``critical_mass`` and ``stable_closed_form``.
    """
    values = check_parameters(lattice, params)
    for p, v in values.items():
        if v.ndim:
            raise ParameterError(f"inertial_stability takes scalar parameters; {p} has shape {v.shape}")
    m_diag, g_diag, uniform = _diagonals(lattice, mass, gamma)
    grid = bz_grid(lattice, n).values.reshape(-1, 2)
    pts = np.concatenate([grid, np.array(list(high_symmetry_points(lattice).values()), float)])

    f = numeric_dynamical_matrix(lattice)

    def exps(q):
        # the companion solve alone (no xarray): Nelder-Mead calls this hundreds of times
        L, sigma = companion_matrix(f(np.atleast_2d(q), **params), m_diag, g_diag)
        return np.linalg.eigvals(L) * sigma[:, None]

    s = inertial_spectrum(lattice, pts, mass=mass, gamma=gamma, fast=fast, **params).s.values
    scale = float(np.abs(s).max())
    at_gamma = np.hypot(pts[:, 0], pts[:, 1]) == 0
    re = np.where(at_gamma[:, None] & (np.abs(s) <= 1e-9 * scale), -np.inf, s.real)
    i, j = np.unravel_index(int(np.argmax(re)), re.shape)
    best, best_q = float(re[i, j]), pts[i]
    if refine:
        res = optimize.minimize(lambda qv: -float(exps(qv)[0].real.max()), best_q, method="Nelder-Mead",
                                options={"xatol": 1e-10, "fatol": 1e-14 * max(scale, 1.0)})
        if -res.fun > best and np.hypot(*res.x) > 0:
            best, best_q = float(-res.fun), res.x
    s_best = exps(best_q)[0]
    mode = int(np.argmax(s_best.real))
    out = {"growth_rate": best, "s": complex(s_best[mode]), "qx": float(best_q[0]), "qy": float(best_q[1]),
           "mode": mode, "max_abs": scale, "stable": bool(best <= rtol * scale)}
    if uniform:
        g0, m0 = g_diag[0], m_diag[0]

        def mc_at(qs):
            # spectrum's eigenvalues of D: near Γ its acoustic pair comes from the translation
            # basis. A plain eig has absolute error ε‖D‖ there, so for |q| ≲ 1e-7 it returns
            # Re λ <= 0 and m_c = 0, while the true acoustic λ = O(q²) has γ²a/b² = O(1/q²) → ∞
            # (and at Γ itself the optical modes, not the translations, set m_c).
            qs = np.atleast_2d(qs)
            lam = _solve_d(lattice, qs, {p: np.full(len(qs), float(v)) for p, v in values.items()},
                           False, "cell", True, False)
            # zero modes (Γ's translations, and floppy modes anywhere: kagome's) give the
            # roots s = 0 and -γ/m, marginal at every mass: they set no m_c. (|λ| below 1e-9
            # of the largest is zero to this tolerance; a true acoustic λ that small near Γ
            # has m_c = γ²a/b² = O(1/q²), far above any other, so nothing is lost.)
            zero = np.abs(lam) <= 1e-9 * np.abs(lam).max(axis=-1, keepdims=True)
            return np.where(zero, np.inf, critical_mass(np.where(zero, 1, lam), g0)).min(axis=-1)

        mc = mc_at(pts)
        i = int(np.argmin(mc))
        mcrit = float(mc[i])
        if refine and 0 < mcrit < np.inf:
            res = optimize.minimize(lambda qv: float(mc_at(qv)[0]), pts[i], method="Nelder-Mead",
                                    options={"xatol": 1e-10, "fatol": 1e-15})
            if res.fun < mcrit and _resolved(lattice, res.x, values, g0, float(res.fun)):
                mcrit = float(res.fun)
        out["critical_mass"] = mcrit
        out["stable_closed_form"] = bool(m0 < mcrit)
    attrs = {"lattice": lattice.name, "parameters": json.dumps({p: float(v) for p, v in values.items()}),
             "mass": json.dumps(m_diag[::2].tolist()), "gamma": json.dumps(g_diag[::2].tolist()),
             "grid": n, "conventions": conventions.CONVENTIONS_VERSION}
    return xr.Dataset({k: ((), v) for k, v in out.items()}, attrs=attrs)


#: A refined critical mass is kept only where the eigenvalue that sets it carries digits:
#: its first-order error bound m ε ‖D‖_F κ(λ) is at most this × |λ| (:func:`_resolved`).
RESOLVED_RTOL = 1e-8


def _resolved(lattice, q, values, gamma, mcrit):
    """Whether the eigenvalue of D(q) with the smallest γ²a/b² is resolved to RESOLVED_RTOL.

    Guards the Nelder–Mead refinement of :func:`inertial_stability` where spectrum's
    acoustic refinement does not apply (extra zero modes): there λ below the round-off
    level ε‖D‖ has no significant digit and its m_c is noise, not a threshold.
    """
    ds = spectrum(lattice, np.atleast_2d(q), vectors=True, omega=False, fast=False,
                  **{p: float(v) for p, v in values.items()})
    lam = ds.eigenvalue.values[0]
    j = int(np.argmin(critical_mass(lam, gamma)))
    D = numeric_dynamical_matrix(lattice)(np.atleast_2d(q), **values)[0]
    bound = lattice.dim * _EPS * np.linalg.norm(D) * np.linalg.norm(ds.left.values[0][:, j])
    return bool(bound <= RESOLVED_RTOL * abs(lam[j]) and np.isclose(critical_mass(lam[j], gamma), mcrit,
                                                                      rtol=1e-6, atol=0))


# -- classification and exceptional points ----------------------------------------------
#: Point kinds of :func:`inertial_classify`, in priority order growing > exceptional > ...
POINT_KINDS = {0: "overdamped", 1: "underdamped", 2: "exceptional", 3: "growing"}


def _ep_indicator(L):
    r"""Re :math:`(s_i - s_j)^2` of the closest *admissible* pair of exponents of one matrix.

    Admissible pairs can coalesce in a real characteristic polynomial: two real exponents
    or a conjugate pair (each to ``PAIR_RTOL`` max|s|).
    The value is positive for a real pair, :math:`-4(\mathrm{Im}\,s)^2` for a conjugate
    one, and passes through zero at *every* EP, also where two pairs coalesce at once (an
    EP of D with uniform m, γ, which the sign of the whole discriminant misses). Near an
    EP it is the pair's discriminant, accurate to :math:`O(\epsilon\|L\|^2)` although each
    s is only accurate to :math:`\sqrt\epsilon`. A sign change can also be a switch of
    which pair is closest; such jumps are rejected after refinement (no coalescence).
    Returns (value, max|s|).
    """
    s = np.linalg.eigvals(L).astype(complex)
    scale = float(np.abs(s).max())
    i, j = np.triu_indices(len(s), 1)
    tol = PAIR_RTOL * max(scale, 1e-300)
    real = np.abs(s.imag) <= tol
    # only pairs that can coalesce: two real exponents or a conjugate pair (two unrelated
    # complex exponents would cross zero where |ΔRe| = |ΔIm|, without meeting)
    ok = (real[i] & real[j]) | (np.abs(s[i] - np.conj(s[j])) <= tol)
    if not ok.any():
        return np.inf, scale
    v = ((s[i] - s[j]) ** 2).real[ok]
    return float(v[np.argmin(np.abs(v))]), scale


def inertial_classify(lattice: Lattice, q, *, mass, gamma=1.0, **params):
    """Classify wavevectors of the inertial problem: overdamped, underdamped, exceptional, growing.

    A point is ``exceptional`` where two exponents coalesce into a non-diagonalisable pair
    (the closest pair of the companion matrix's eigenvalues meets within its error bound and
    its 2x2 block is not diagonal, as judged by ``oddbands.exceptional``), ``growing`` where some
    Re s > 0 (Γ's translations excluded), ``underdamped`` where some mode oscillates.

    Returns
    -------
    xarray.Dataset
        ``kind`` (codes of ``POINT_KINDS``) and ``pair_discriminant`` (in units of σ²).
    """
    from .exceptional import _classify_matrix

    qa = as_wavevectors(q)
    values = check_parameters(lattice, params)
    m_diag, g_diag, _ = _diagonals(lattice, mass, gamma)
    ds = inertial_spectrum(lattice, qa.reshape(-1, 2), mass=mass, gamma=gamma, **params)
    D = numeric_dynamical_matrix(lattice)(qa.reshape(-1, 2), **params).reshape(-1, lattice.dim, lattice.dim)
    L, sigma = companion_matrix(D, m_diag, g_diag)
    kinds, discs = [], []
    for Lk, kk in zip(L, ds.kind.values):
        # coalescence and diagonalisability judged against the pair's own error bound,
        # as for the overdamped problem (exceptional._judge)
        _, flags, info = _classify_matrix(Lk)
        code = 3 if np.any(kk == 2) else 2 if flags["exceptional"] else 1 if np.any(kk == 1) else 0
        kinds.append(code)
        discs.append(info["disc"])
    shape = qa.shape[:-1]
    dims = ("q",) if len(shape) == 1 else () if not shape else tuple(f"q{i + 1}" for i in range(len(shape)))
    return xr.Dataset(
        {"kind": (dims, np.array(kinds, np.int8).reshape(shape),
                  {"flag_values": np.arange(4, dtype=np.int8), "flag_meanings": " ".join(POINT_KINDS.values())}),
         "pair_discriminant": (dims, np.array(discs).reshape(shape))},
        coords={"qx": (dims, qa[..., 0]), "qy": (dims, qa[..., 1])},
        attrs={"lattice": lattice.name, "parameters": json.dumps({p: float(v) for p, v in values.items()}),
               "conventions": conventions.CONVENTIONS_VERSION})


def inertial_exceptional_points(lattice: Lattice, vary, q, bracket, n_scan=400, *, mass=None, gamma=1.0,
                                **fixed):
    r"""Values of one parameter in ``bracket`` where two inertial exponents s coalesce.

    Parameters
    ----------
    lattice : Lattice
    vary : str
        A lattice parameter (``q`` one wavevector), ``"s"`` (the path coordinate, ``q`` a
        path as in :func:`oddbands.find_exceptional_points`), or ``"mass"`` / ``"gamma"``
        (uniform, ``q`` one wavevector; the other one given).
    q, bracket, n_scan
        As :func:`oddbands.find_exceptional_points`.
    mass, gamma : float or dict
        Masses and drags (``mass`` ignored when ``vary="mass"``).
    **fixed : float
        Lattice parameters.

    Returns
    -------
    xarray.Dataset
        On dim ``ep``: ``value``, ``s`` (the coalesced exponent: the mean of the pair from
        its Schur compression), ``kind`` ("exceptional" or "diabolic"), and the signatures
        of :func:`oddbands.exceptional.ep_signatures` on the companion matrix
        (``splitting_exponent`` 1/2 at an EP, ``petermann``, ``phase_rigidity``,
        ``condition``).

    Notes
    -----
    For uniform m, γ the EPs are where :math:`\gamma^2 = 4m\lambda` for a real eigenvalue λ
    of D, and the EPs of D itself. Sign changes of :func:`_ep_indicator` locate a real
    pair turning complex (or back); for a lattice with a complex characteristic polynomial (no
    inversion symmetry) EPs are not met in a generic one-parameter scan.
    """
    from .exceptional import ep_signatures, pair_discriminant, sign_change_roots

    lo, hi = map(float, bracket)
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise ValueError(f"bracket must be two finite numbers lo < hi, got {bracket!r}")
    f = numeric_dynamical_matrix(lattice)
    if vary == "s":
        path_q = bz_path(lattice, q, 2000) if isinstance(q, (str, list, tuple)) else q
        check_parameters(lattice, fixed)
        sv, qv = path_q["s"].values, path_q.values

        def parts(x):
            qq = np.stack([np.interp(x, sv, qv[:, 0]), np.interp(x, sv, qv[:, 1])], -1)
            return qq, fixed, mass, gamma
    elif vary in ("mass", "gamma"):
        qq0 = as_wavevectors(q)
        check_parameters(lattice, fixed)
        if vary == "mass":
            _site_values(lattice, gamma, "gamma", zero_ok=True)
        else:
            _site_values(lattice, mass, "mass", zero_ok=False)
        if lo < 0 or (vary == "mass" and lo <= 0):
            raise ParameterError(f"a bracket of {vary} must be positive, got {bracket!r}")

        def parts(x):
            return (qq0, fixed, x, gamma) if vary == "mass" else (qq0, fixed, mass, x)
    else:
        if vary not in lattice.parameters:
            raise ValueError(f"vary must be 's', 'mass', 'gamma' or one of {list(lattice.parameters)}, got {vary!r}")
        qq0 = as_wavevectors(q)
        check_parameters(lattice, {**fixed, vary: 0.0})

        def parts(x):
            return qq0, {**fixed, vary: x}, mass, gamma
    if vary != "mass":
        _site_values(lattice, mass, "mass", zero_ok=False)

    def matrix_of(x):
        qq, pp, mm, gg = parts(x)
        md, gd, _ = _diagonals(lattice, mm, gg)
        L, sigma = companion_matrix(f(qq, **pp), md, gd)
        return L * sigma  # unscaled eigenvalues s, O(1) entries are not needed here

    def g(x):
        return _ep_indicator(matrix_of(x))[0]

    roots = sign_change_roots(g, lo, hi, n_scan)
    # a closest-pair switch is a jump, not a zero: keep only coalescences
    roots = [r for r in roots if abs(g(r)) <= EP_ACCEPT_RTOL * max(_ep_indicator(matrix_of(r))[1], 1e-300) ** 2]
    records = []
    for r in roots:
        L = matrix_of(r)
        info = pair_discriminant(L)
        block = info["block"] if info["block"] is not None else np.diag(info["lam"][list(info["pair"])])
        scale = max(np.abs(info["lam"]).max(), np.finfo(float).tiny)
        diabolic = np.linalg.norm(block - 0.5 * np.trace(block) * np.eye(2)) <= 1e-7 * scale
        sig = ep_signatures(matrix_of, r, scale=max(abs(r), hi - lo))
        records.append((r, 0.5 * np.trace(block), "diabolic" if diabolic else "exceptional", sig))
    return xr.Dataset(
        {"value": ("ep", np.array([r[0] for r in records], float)),
         "s": ("ep", np.array([r[1] for r in records], complex)),
         "kind": ("ep", np.array([r[2] for r in records], dtype="<U11")),
         **{k: ("ep", np.array([r[3][k] for r in records], float))
            for k in ("splitting_exponent", "petermann", "phase_rigidity", "condition")}},
        coords={"ep": np.arange(len(records))},
        attrs={"lattice": lattice.name, "vary": vary, "bracket": [lo, hi], "problem": "inertial",
               "mass": json.dumps(mass) if vary != "mass" else "varied",
               "gamma": json.dumps(gamma) if vary != "gamma" else "varied",
               "fixed": json.dumps({k: float(v) for k, v in fixed.items()}),
               "conventions": conventions.CONVENTIONS_VERSION},
    )



# -- the overdamped EP tools with mass= (dispatched from oddbands.exceptional) ----------
def needs_mass(tool, mass, params):
    """ParameterError if ``gamma`` is given to an EP tool without ``mass``."""
    if mass is None and "gamma" in params:
        raise ParameterError(f"{tool}: gamma is the drag of the inertial problem and needs mass= "
                             f"(without mass the overdamped spectrum is in units of γ and takes none)")


def _exponents(lattice, q, params, mass, gamma):
    """Exponents s (..., 2m) of the companion form at wavevectors q (..., 2)."""
    m_diag, g_diag, _ = _diagonals(lattice, mass, gamma)
    L, sigma = companion_matrix(numeric_dynamical_matrix(lattice)(q, **params), m_diag, g_diag)
    return np.linalg.eigvals(L) * sigma[..., None]


def _wave_indicator(lattice, q, params, mass, gamma):
    """min over real-part-adjacent pairs of Re (s_i - s_j)²: < 0 iff some mode oscillates
    (a complex pair of exponents), as :func:`oddbands.exceptional.critical_ratio`'s for λ."""
    from .exceptional import _wave_indicator_from_eigs

    return _wave_indicator_from_eigs(_exponents(lattice, q, params, mass, gamma))


def inertial_critical_ratio(lattice: Lattice, q, r_max=1e7, *, mass, gamma=1.0, **fixed):
    r"""Threshold :math:`r_c(\mathbf q) = |k^o/k|` above which some inertial mode at q oscillates.

    As :func:`oddbands.exceptional.critical_ratio` (every :math:`k^o_f = r\,k_f`), for the
    exponents s of :math:`s^2M + s\Gamma + D`. For uniform m, γ a mode oscillates iff its λ
    is complex or :math:`4m\lambda > \gamma^2`, so :math:`r_c` is the overdamped threshold
    when :math:`4m\lambda < \gamma^2` up to it (m → 0), earlier where a real λ reaches
    :math:`\gamma^2/4m`, and 0 if one already has at r = 0 (or γ = 0).

    Returns
    -------
    xarray.DataArray
        r_c on the q dims (with ``s`` for paths).
    """
    from .bz import reciprocal_vectors
    from .exceptional import COALESCE_RTOL, _dims, _ratio_params

    _diagonals(lattice, mass, gamma)
    if isinstance(q, str):
        q = bz_path(lattice, q, 200)
    qda = q if isinstance(q, xr.DataArray) else None
    qv = as_wavevectors(q.values if qda is not None else q)
    flat = qv.reshape(-1, 2)
    scale = np.linalg.norm(reciprocal_vectors(lattice), axis=1).max()
    grid = np.concatenate([[0.0], np.logspace(-8, np.log10(r_max), 400)])
    out = np.full(len(flat), np.inf)
    for n, qq in enumerate(flat):
        if np.hypot(*qq) == 0:  # Γ: the q → 0 limit along the path, as critical_ratio
            nb = flat[n + 1] if n + 1 < len(flat) and np.hypot(*flat[n + 1]) > 0 else \
                (flat[n - 1] if n > 0 and np.hypot(*flat[n - 1]) > 0 else np.array([1.0, 0.0]))
            qq = 1e-5 * scale * nb / np.hypot(*nb)

        def g(r, qq=qq):
            return float(_wave_indicator(lattice, qq, _ratio_params(lattice, fixed, r), mass, gamma))

        g0 = g(0.0)
        if g0 <= 0 and (g0 < 0 or g0 <= COALESCE_RTOL * abs(g(1.0))) or g(1e-12) < 0:
            out[n] = 0.0
            continue
        for lo, hi in zip(grid[:-1], grid[1:]):
            if g(hi) < 0:
                out[n] = optimize.brentq(g, lo, hi, xtol=1e-300, rtol=4 * _EPS, maxiter=500)
                break
    res = out.reshape(qv.shape[:-1])
    attrs = {"problem": "inertial", "mass": json.dumps(mass), "gamma": json.dumps(gamma)}
    if qda is not None:
        dims = tuple(d for d in qda.dims if d != "xy")
        coords = {k: v for k, v in qda.coords.items() if k != "xy" and set(v.dims) <= set(dims)}
        return xr.DataArray(res, dims=dims, coords=coords, name="critical_ratio", attrs={**qda.attrs, **attrs})
    return xr.DataArray(res, dims=_dims(res.ndim), name="critical_ratio", attrs=attrs)


def inertial_ep_contour(lattice: Lattice, n=96, *, mass, gamma=1.0, **params):
    r"""EP lines of the inertial problem in the zone: where a real pair of exponents turns complex.

    As :func:`oddbands.exceptional.ep_contour`, on the indicator of :func:`_wave_indicator`
    (exponents of the companion form); for uniform m, γ these are the lines
    :math:`4m\lambda(\mathbf q) = \gamma^2` (λ real) and the EP lines of D. Touching zeros
    where the closest pair is diabolic (Γ's translations) are dropped.

    Returns
    -------
    xarray.Dataset
        On dim ``point``: ``qx``, ``qy``, ``segment``, ``residual`` (|indicator|).
    """
    import contourpy

    from .bz import reciprocal_vectors
    from .exceptional import _classify_matrix

    values = check_parameters(lattice, params)
    m_diag, g_diag, _ = _diagonals(lattice, mass, gamma)
    b = reciprocal_vectors(lattice)
    fr = np.arange(n + 1) / n
    F1, F2 = np.meshgrid(fr, fr, indexing="ij")
    qg = F1[..., None] * b[0] + F2[..., None] * b[1]
    lines = contourpy.contour_generator(F1, F2, _wave_indicator(lattice, qg, params, mass, gamma)).lines(0.0)

    def ind(qq):
        return float(_wave_indicator(lattice, qq, params, mass, gamma))

    f = numeric_dynamical_matrix(lattice)
    h, step = 1e-6 * np.linalg.norm(b[0]), 2.0 / n * np.linalg.norm(b[0])
    pts, seg, res = [], [], []
    for k, line in enumerate(lines):
        for f1, f2 in line:
            p = f1 * b[0] + f2 * b[1]
            grad = np.array([ind(p + [h, 0]) - ind(p - [h, 0]), ind(p + [0, h]) - ind(p - [0, h])]) / (2 * h)
            if np.linalg.norm(grad) > 0:
                u = grad / np.linalg.norm(grad)
                if ind(p - step * u) * ind(p + step * u) < 0:
                    p = p + optimize.brentq(lambda t: ind(p + t * u), -step, step, xtol=1e-15 * np.linalg.norm(b[0])) * u
            L, sigma = companion_matrix(f(p, **params), m_diag, g_diag)
            if _classify_matrix(L * sigma)[1]["diabolic"]:  # judged against the pair's own error
                continue
            pts.append(p)
            seg.append(k)
            res.append(abs(ind(p)))
    pts = np.array(pts).reshape(-1, 2)
    return xr.Dataset({"qx": ("point", pts[:, 0]), "qy": ("point", pts[:, 1]),
                       "segment": ("point", np.array(seg, int)), "residual": ("point", np.array(res))},
                      attrs={"lattice": lattice.name, "problem": "inertial", "mass": json.dumps(mass),
                             "gamma": json.dumps(gamma),
                             "parameters": json.dumps({p: float(v) for p, v in values.items()})})


def inertial_ep_charge(lattice: Lattice, centre, radius, plane=("qx", "qy"), n=64, *, mass, gamma=1.0,
                       **params):
    """EP charge of the inertial problem: :func:`oddbands.exceptional.discriminant_winding` of
    the companion matrix (unscaled, eigenvalues s) on a circle; arguments as
    :func:`oddbands.exceptional.ep_charge`."""
    from .exceptional import discriminant_winding

    names = tuple(plane)
    allowed = {"qx", "qy", *lattice.parameters}
    if len(names) != 2 or not set(names) <= allowed:
        raise ValueError(f"plane must be two of {sorted(allowed)}, got {plane!r}")
    m_diag, g_diag, _ = _diagonals(lattice, mass, gamma)
    q_fixed = params.pop("q", (0.0, 0.0))
    f = numeric_dynamical_matrix(lattice)

    def matrix_of(x, y):
        vals = dict(zip(names, (x, y)))
        qq = np.array([vals.get("qx", q_fixed[0]), vals.get("qy", q_fixed[1])])
        pp = {**params, **{k: v for k, v in vals.items() if k not in ("qx", "qy")}}
        L, sigma = companion_matrix(f(qq, **pp), m_diag, g_diag)
        return L * sigma

    t = 2 * np.pi * np.arange(n) / n
    loop = np.stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)], axis=-1)
    out = discriminant_winding(matrix_of, loop)
    out.update(centre=tuple(map(float, centre)), radius=float(radius), plane=names, problem="inertial")
    return out


# -- phase diagram ----------------------------------------------------------------------
def inertial_phase_diagram(lattice: Lattice, activity, inertia, *, stiffness, odd=None, gamma=1.0, n=24,
                           **fixed):
    r"""Phases over activity and the inertia number :math:`m k/\gamma^2`, uniform m and γ.

    At activity :math:`r` the odd constants are :math:`k^o_f = c_f\,r\,k` with
    :math:`k` the spring constant named ``stiffness`` and :math:`c_f` from ``odd`` (default:
    every odd constant :math:`r` times its own spring constant); the mass is
    :math:`m = \mathcal I\gamma^2/k`. Each point is

    * ``growing`` if some mode has Re s > 0: :math:`m > m_c = \gamma^2 a/b^2` for some
      eigenvalue λ = a + ib of D (:func:`stability_condition`),
    * ``underdamped`` if not, but some mode oscillates (Im s != 0: b != 0, or
      :math:`4ma > \gamma^2`),
    * ``overdamped`` otherwise,

    over an ``n`` x ``n`` zone grid plus the high-symmetry points (Γ's translations
    excluded). The eigenvalues of D are computed once per activity; the phases follow for
    every inertia number from these closed forms of the scalar quadratic.

    Parameters
    ----------
    activity, inertia : 1-D array_like
        :math:`r = k^o/k` and :math:`\mathcal I = mk/\gamma^2` (dimensionless).
    stiffness : str
        Name of the reference spring constant k (it must be in ``fixed``).
    odd : dict, optional
        Odd constant name -> coefficient :math:`c_f`.
    gamma : float
        Uniform drag γ > 0 (it sets the units of the inertia number).
    **fixed : float
        Every spring constant.

    Returns
    -------
    xarray.Dataset
        On (activity, inertia): ``phase`` (codes of ``PHASES``), ``oscillating_fraction``
        (share of the zone points with an oscillating mode); on activity: ``critical_inertia`` :math:`k\min\gamma^2a/(b^2
        \gamma^2)` (growth above it) and ``overdamped_limit`` :math:`k/(4\max\lambda)` when
        every λ is real (else 0), the two phase boundaries in closed form on these points.
    """
    activity = np.asarray(activity, float)
    inertia = np.asarray(inertia, float)
    if activity.ndim != 1 or inertia.ndim != 1 or not (np.all(np.isfinite(activity)) and np.all(inertia > 0)):
        raise ParameterError("activity must be a 1-D array of numbers and inertia a 1-D array of positive numbers")
    fam = lattice.families
    if stiffness not in fam:
        raise ParameterError(f"stiffness must name a spring constant of {lattice.name}: one of {list(fam)}")
    missing = [k for k in fam if k not in fixed]
    if missing or set(fixed) - set(fam):
        raise ParameterError(f"give every spring constant {list(fam)} (and no odd constant): got {sorted(fixed)}")
    # the inertia number m k/γ² and the activity k^o/k divide by γ and k
    g_site = _site_values(lattice, gamma, "gamma", zero_ok=False)
    if not np.all(g_site == g_site[0]):
        raise ParameterError(f"inertial_phase_diagram takes a uniform drag gamma, got {gamma!r}")
    gamma = float(g_site[0])
    try:
        k_ref = float(fixed[stiffness]) if not isinstance(fixed[stiffness], (bool, str, bytes)) else np.nan
    except (TypeError, ValueError):
        k_ref = np.nan
    if not (np.isfinite(k_ref) and k_ref > 0):
        raise ParameterError(f"the reference stiffness {stiffness} must be a positive finite number "
                             f"(activity and inertia number are in its units), got {fixed[stiffness]!r}")
    coef = {ko: float(fixed[k]) / k_ref for k, ko in fam.items()} if odd is None else dict(odd)
    if set(coef) != set(fam.values()):
        raise ParameterError(f"odd must give a coefficient for each odd constant {list(fam.values())}")
    r = xr.DataArray(activity, dims=("activity",), coords={"activity": activity})
    params = {**{k: float(v) for k, v in fixed.items()}, **{ko: c * k_ref * r for ko, c in coef.items()}}
    pts = np.concatenate([bz_grid(lattice, n).values.reshape(-1, 2),
                          np.array(list(high_symmetry_points(lattice).values()), float)])
    lam = spectrum(lattice, pts, omega=False, fast=False, **params).eigenvalue.transpose("activity", "q", "band").values
    at_gamma = (np.hypot(pts[:, 0], pts[:, 1]) == 0)[None, :, None]
    lmax = np.abs(lam).max(axis=(-2, -1), keepdims=True)
    trans = at_gamma & (np.abs(lam) <= 1e-9 * lmax)
    # Closed forms per eigenvalue λ = a + ib (no roots needed): the pair of λ grows iff
    # m > m_c = γ² a/b² (stability_condition), oscillates iff b != 0 or 4 m a > γ².
    lam_ok = np.where(trans, np.nan, lam)
    mc = np.where(trans, np.inf, critical_mass(np.where(trans, 1, lam), gamma))
    crit = mc.min(axis=(-2, -1)) * k_ref / gamma**2
    complex_ = np.abs(np.nan_to_num(lam_ok.imag)) > MODE_RTOL * lmax
    with np.errstate(divide="ignore", invalid="ignore"):
        # mass above which a mode at this q oscillates: 0 with a complex λ, else γ²/(4 max a)
        m_osc = np.where(complex_.any(axis=-1), 0.0, gamma**2 / (4 * np.nanmax(np.where(
            np.isnan(lam_ok.real), -np.inf, lam_ok.real), axis=-1)))  # (A, q)
    m_osc = np.where(m_osc > 0, m_osc, np.where(complex_.any(axis=-1), 0.0, np.inf))
    inert_osc = m_osc * k_ref / gamma**2
    osc_frac = (inertia[None, :, None] > inert_osc[:, None, :]).mean(axis=-1)
    over = np.where(~complex_.any(axis=(-2, -1)), inert_osc.min(axis=-1), 0.0)
    phase = np.where(inertia[None, :] > crit[:, None], 2, np.where(osc_frac > 0, 1, 0)).astype(np.int8)
    return xr.Dataset(
        {"phase": (("activity", "inertia"), phase, {"flag_values": np.arange(3, dtype=np.int8),
                                                    "flag_meanings": " ".join(PHASES.values())}),
         "oscillating_fraction": (("activity", "inertia"), osc_frac,
                                  {"long_name": "fraction of zone points with an oscillating mode"}),
         "critical_inertia": ("activity", crit, {"long_name": "m_c k/γ²: some mode grows above it"}),
         "overdamped_limit": ("activity", over, {"long_name": "m k/γ² below which every mode is overdamped"})},
        coords={"activity": activity, "inertia": inertia},
        attrs={"lattice": lattice.name, "stiffness": stiffness, "odd": json.dumps(coef),
               "fixed": json.dumps({k: float(v) for k, v in fixed.items()}), "gamma": float(gamma), "grid": n,
               "activity_definition": f"k^o_f = c_f r {stiffness}", "inertia_definition": f"m {stiffness} / γ²",
               "conventions": conventions.CONVENTIONS_VERSION},
    )
