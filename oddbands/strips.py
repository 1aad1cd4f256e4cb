r"""Spectra of strips (ribbons): D(q∥) from exact harmonics, its eigenpairs, edge weights.

The strip itself (:class:`Strip`, :func:`strip`: supercell, termination, edges) is built in
:mod:`oddbands.strip_geometry` and re-exported here.

**Harmonics.** D(q∥) is a trigonometric polynomial, :math:`D(q_\parallel) =
\sum_{|\alpha|\le R}\sum_p p\,H_{p\alpha}\,e^{i\alpha q_\parallel|\mathbf T|}`, linear in
every parameter p. The constant matrices :math:`H_{p\alpha}` are read off the lambdified
symbolic D exactly (a discrete Fourier transform on 2R + 1 phases, exact for a polynomial
of degree R, to round-off); sweeps, open pieces and windings use them. In real space,
:math:`(D\mathbf u)_n = \sum_\alpha H_\alpha\mathbf u_{n+\alpha}` for cell ``n`` along T.
"""
from __future__ import annotations

import json

import numpy as np
import xarray as xr

from . import conventions
from ._cache import cached
from .numeric import ParameterError, check_parameters, numeric_dynamical_matrix
from .strip_geometry import EDGES, Strip, strip

__all__ = ["Strip", "strip", "strip_matrix", "strip_spectrum", "strip_bands", "hopping", "edge_weights", "inversion",
           "EDGES", "EDGE_CELLS"]

#: Default depth of the edge region, in transverse cells, for the edge weight.
EDGE_CELLS = 2


@cached(maxsize=64)
def _harmonics(s: Strip):
    r"""Exact harmonics: ``(alphas, H)`` with H of shape (n_params, 2R + 1, m, m).

    Sampled from the lambdified symbolic D of the supercell at the 2R + 1 phases
    :math:`\theta_k = 2\pi k/(2R+1)`, one unit parameter at a time (D is linear in each),
    and Fourier transformed: exact for a trigonometric polynomial of degree R.
    """
    sc = s.supercell
    R = max(abs(b.cell[0]) for b in sc.bonds)
    M = 2 * R + 1
    theta = 2 * np.pi * np.arange(M) / M
    names = sc.parameters
    f = numeric_dynamical_matrix(sc)
    q = np.repeat((theta / s.period)[:, None] * s.tangent[None, :], len(names), axis=0)
    params = {p: np.tile(np.eye(len(names))[i], M) for i, p in enumerate(names)}
    D = f(q, **params).reshape(M, len(names), sc.dim, sc.dim)
    idx = np.concatenate([2 * s.free[:, None] + np.arange(2)]).ravel()
    D = D[:, :, idx[:, None], idx[None, :]]
    alphas = np.arange(-R, R + 1)
    # the Bloch sign of conventions item 3: D(θ) = Σ_α H_α e^{±iαθ}, so H_α is the inverse transform
    phase = np.exp(-conventions.BLOCH_SIGN * 1j * np.outer(alphas, theta)) / M  # (2R+1, M)
    H = np.einsum("ak,kpij->paij", phase, D)
    # entries are sums of a few bond terms: below this they are Fourier round-off
    tiny = 64 * np.finfo(float).eps * np.abs(H).max(axis=(1, 2, 3), keepdims=True)
    H = np.where(np.abs(H.real) > tiny, H.real, 0) + 1j * np.where(np.abs(H.imag) > tiny, H.imag, 0)
    H.setflags(write=False)
    return alphas, H


def _values(s, params):
    vals = check_parameters(s.lattice, params)
    for p, v in vals.items():
        if v.ndim:
            raise ParameterError(f"this strip routine takes scalar parameters; {p} has shape {v.shape}")
    return np.array([float(vals[p]) for p in s.supercell.parameters])


def hopping(s: Strip, **params):
    r"""Real-space blocks :math:`H_\alpha`, ``(alphas, H)`` with H (2R + 1, m, m), at scalar
    parameters: :math:`(D\mathbf u)_n = \sum_\alpha H_\alpha\mathbf u_{n+\alpha}`."""
    alphas, H = _harmonics(s)
    return alphas, np.einsum("p,paij->aij", _values(s, params), H)


def strip_matrix(s: Strip, q_par, **params):
    r"""D(q∥) of a strip, cell gauge, from its harmonics.

    Parameters
    ----------
    s : Strip
    q_par : array_like, shape (N,)
        Wavevectors along T̂ (include 2π; the zone is ``[-π/|T|, π/|T|)``).
    **params : float

    Returns
    -------
    numpy.ndarray, complex, shape (N, m, m)
        :math:`\sum_\alpha H_\alpha e^{i\alpha q_\parallel|\mathbf T|}`.
    """
    q = _q_par(q_par)
    alphas, H = hopping(s, **params)
    ph = np.exp(conventions.BLOCH_SIGN * 1j * np.outer(q * s.period, alphas))
    return np.einsum("na,aij->nij", ph, H)


def _q_par(q_par):
    try:
        q = np.atleast_1d(np.asarray(q_par, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"q_par must be real numbers, got {q_par!r}") from None
    if q.ndim != 1:
        raise ValueError(f"a strip takes a 1-D wavevector q_par (along the strip), got shape {q.shape}; "
                         "for Cartesian (qx, qy) use the bulk lattice")
    if not np.all(np.isfinite(q)):
        raise ValueError("q_par contains non-finite values")
    return q


def edge_weights(s: Strip, right, depth=None):
    r"""Edge weight and localisation length of eigenvectors.

    ``edge_weight[..., e, band]`` is the fraction of :math:`|\mathbf u|^2` on sites within
    ``depth`` (default ``EDGE_CELLS`` cell widths) of edge ``e`` (0 lower, 1 upper),
    measured from that edge's outermost row. The localisation length is
    :math:`\xi = 2\sum_s\rho_s\,d_s`, :math:`\rho_s` the weight on site s and :math:`d_s`
    its distance from the nearer edge: for :math:`|\mathbf u|^2\propto
    e^{-2d/\xi}` with :math:`\xi` much smaller than the width this is the amplitude decay
    length ξ; an extended mode gives a value of order the width.

    Parameters
    ----------
    right : numpy.ndarray, shape (..., m, n_bands)

    Returns
    -------
    weight : numpy.ndarray, shape (..., 2, n_bands)
    xi : numpy.ndarray, shape (..., n_bands)
    """
    depth = EDGE_CELLS * s.cell_width if depth is None else float(depth)
    if not depth > 0:
        raise ValueError(f"edge depth must be positive, got {depth!r}")
    rho = np.abs(right) ** 2
    rho = rho[..., 0::2, :] + rho[..., 1::2, :]
    rho = rho / rho.sum(axis=-2, keepdims=True)
    tol = 1e-9 * max(s.cell_width, 1.0)
    d_lo, d_hi = s.h - s.h.min(), s.h.max() - s.h
    lower = np.einsum("...sb,s->...b", rho, (d_lo <= depth - tol).astype(float))
    upper = np.einsum("...sb,s->...b", rho, (d_hi <= depth - tol).astype(float))
    xi = 2 * np.einsum("...sb,s->...b", rho, np.minimum(d_lo, d_hi))
    return np.stack([lower, upper], axis=-2), xi


@cached(maxsize=64)
def inversion(s: Strip):
    r"""Component permutation P of an inversion centre of the strip, or None.

    P maps site (x, h) to the site at (c - x mod |T|, h_min + h_max - h); it is accepted
    when :math:`D_{
m site}(q)^* = P D_{
m site}(q) P` holds to round-off at random q
    and parameters, with :math:`D_{
m site} = \Phi^{-1}D\Phi`,
    :math:`\Phi = {
m diag}(e^{iqx_s})` (``conventions`` item 3). Then
    :math:`S = (1 + iP)/\sqrt2` makes :math:`S^\dagger D_{
m site}S = {
m Re}\,D_{
m site}
    - {
m Im}(D_{
m site}P)` real, as for the bulk (:mod:`oddbands.fast`).
    """
    h, x, n = s.h, s.x, s.n_sites
    H = h.min() + h.max()
    tol = 1e-9 * max(1.0, s.period, s.cell_width)

    def wrapped(v):
        return np.abs((v / s.period + 0.5) % 1.0 - 0.5) * s.period

    rng = np.random.default_rng(1)
    q = rng.uniform(-3, 3, 2) / s.period
    params = {p: rng.uniform(0.3, 1.7) for p in s.parameters}
    D = strip_matrix(s, q, **params)
    D = _to_site(s, q, D)
    for j0 in np.flatnonzero(np.abs(h - (H - h[0])) < tol):
        c = x[0] + x[j0]
        site = []
        for i in range(n):
            m = np.flatnonzero((np.abs(h - (H - h[i])) < tol) & (wrapped(x + x[i] - c) < tol))
            if len(m) != 1:
                break
            site.append(int(m[0]))
        else:
            perm = np.repeat(2 * np.array(site), 2) + np.tile([0, 1], n)
            if np.all(perm[perm] == np.arange(2 * n)) and np.allclose(
                    np.conj(D), D[:, perm][:, :, perm], atol=1e-12 * np.abs(D).max(), rtol=0):
                perm.setflags(write=False)
                return perm
    return None


def _phases(s, q):
    return np.repeat(np.exp(conventions.BLOCH_SIGN * 1j * np.outer(q, s.x)), 2, axis=-1)  # (N, m)


def _to_site(s, q, D):
    ph = _phases(s, q)
    return np.conj(ph)[:, :, None] * D * ph[:, None, :]


def strip_eigvals(s: Strip, q_par, *, fast=True, **params):
    """Eigenvalues of D(q_par), unsorted, shape (N, m): the real form where it exists."""
    q = _q_par(q_par)
    D = strip_matrix(s, q, **params)
    perm = inversion(s) if fast else None
    if perm is None:
        return np.linalg.eigvals(D)
    Ds = _to_site(s, q, D)
    return np.linalg.eigvals(Ds.real - Ds[:, :, perm].imag).astype(complex)


def _eig(s, q, D, fast=True, left=True):
    """Band-sorted, gauge-fixed eigenpairs of the stack D(q) (cell gauge), and the
    biorthonormal left vectors if ``left`` (else None): the real form when the strip has an
    inversion centre (``fast``), else the general complex solver."""
    from .spectra import _finish

    perm = inversion(s) if fast else None
    if perm is None:
        lam, V = np.linalg.eig(D)
    else:
        Ds = _to_site(s, q, D)
        lam, Vr = np.linalg.eig(Ds.real - Ds[:, :, perm].imag)  # Re D - Im(D P): real
        ph = _phases(s, q)[:, :, None] / np.sqrt(2)
        V = ph * Vr + (1j * ph) * Vr[:, perm, :]  # Φ S Vr: back to the cell gauge
    lam = lam.astype(complex)
    if left:
        return _finish(lam, V)
    order = conventions.sort_order(lam)
    lam = np.take_along_axis(lam, order, axis=-1)
    V = conventions.fix_gauge(np.take_along_axis(V, order[..., None, :], axis=-1))
    return lam, V, None


def _bound(lam, V, eta):
    r"""Per-eigenvalue bound of :mod:`oddbands.accuracy` from this solve's own right vectors
    ``V`` (the edge weights need them anyway; a fresh eig for the bound cost 2-7x the solve):
    :math:`\kappa_i = \|v_i\|\|w_i\|` with the left vectors the rows of :math:`V^{-1}`,
    :math:`g_i` the gap, a cluster within 4η bounded by its worst member, then
    ``accuracy._cap`` (κη, or the square-root regime near an EP)."""
    from .accuracy import _cap, condition_numbers

    kap, kg = condition_numbers(lam, V)
    diff = np.abs(lam[..., :, None] - lam[..., None, :])
    near = diff <= 4 * eta[..., None]  # a cluster (the diagonal included) is bounded by its worst member
    kappa = np.where(near, kap[..., None, :], 0.0).max(axis=-1)
    kgap = np.where(near, kg[..., None, :], 0.0).max(axis=-1)
    return _cap(kappa, kgap, eta)


def strip_spectrum(s: Strip, q_par, *, vectors=False, gamma=1.0, omega=True, edge_depth=None, fast=True,
                   error_bound=True, **params):
    r"""Spectrum of a strip: eigenvalues, edge weights and localisation lengths on (q_par, band).

    Called by :func:`oddbands.spectrum` when given a :class:`Strip`. Eigenpairs of
    D(q∥) by the general solver (conventions items 4, 5); the edge weight and
    localisation length as in :func:`edge_weights`. Parameters are scalars, or 1-D arrays
    each sweeping a dim of its name (an outer product). ``fast``: a strip with an
    inversion centre (:func:`inversion`) is solved in its real form (``dgeev``, several
    times cheaper); ``False`` always uses the complex solver (the reference).

    Near q∥ = 0 the two acoustic eigenvalues keep the solver's absolute accuracy
    ε‖D‖ (the bulk's translation-basis refinement is not applied to strips), and
    ``error_bound`` says so.

    ``error_bound`` (default True): per eigenvalue, the first-order estimate of
    :mod:`oddbands.accuracy` (κ_i from this solve's left and right vectors, capped by the
    square-root regime near an EP: :func:`_bound`) with the backward error
    :math:`\eta = 4m\epsilon\|D(q_\parallel)\|_F`, the bulk's constant for an m x m
    eigensolve with ‖D‖_F in place of its bond-sum bound of ‖D‖_F.

    Returns
    -------
    xarray.Dataset
        ``eigenvalue``, ``error_bound``, ``omega`` (q_par, band); ``edge_weight`` (q_par, edge, band) with
        ``edge = ["lower", "upper"]``; ``localisation_length`` (q_par, band); with
        ``vectors``, ``right`` and ``left`` (q_par, component, band) and per-component
        coords ``site``, ``axis``, ``cell``, ``h``. Swept parameters come first.
    """
    if not np.isfinite(gamma) or gamma <= 0:
        raise ValueError(f"gamma must be a positive finite number, got {gamma!r}")
    q = _q_par(q_par)
    check_parameters(s.lattice, params)
    for p, v in params.items():
        if np.ndim(v) > 1:
            raise ParameterError(f"parameter {p}: give a scalar or a 1-D array, not shape {np.shape(v)}")
    options = dict(vectors=vectors, gamma=gamma, omega=omega, edge_depth=edge_depth, fast=fast,
                   error_bound=error_bound)
    swept = {p: np.asarray(v, float) for p, v in params.items() if np.ndim(v) == 1}
    if swept:
        return _swept_strip_spectrum(s, q, swept, params, options)
    D = strip_matrix(s, q, **params)
    lam, right, left = _eig(s, q, D, fast, left=vectors)
    weight, xi = edge_weights(s, right, edge_depth)
    m = s.dim
    data = {
        "eigenvalue": (("q_par", "band"), lam, {"long_name": "eigenvalue λ of D(q_par)",
                                                 "definition": "D u = λ u; u ∝ exp(-λ t/γ)", "units": "k"}),
        "edge_weight": (("q_par", "edge", "band"), weight,
                        {"long_name": "fraction of |u|² within edge_depth of each edge"}),
        "localisation_length": (("q_par", "band"), xi,
                                {"long_name": "2 × mean distance from the heavier edge", "units": "a"}),
    }
    if error_bound:
        eta = 4 * m * np.finfo(float).eps * np.linalg.norm(D, axis=(-2, -1))[:, None]
        data["error_bound"] = (("q_par", "band"), _bound(lam, right, eta),
                               {"long_name": "error estimate of λ", "units": "k",
                                "definition": "oddbands.accuracy (κ η, η = 4 m ε ‖D‖_F)"})
    if omega:
        data["omega"] = (("q_par", "band"), conventions.omega_from_eigenvalue(lam, gamma),
                         {"long_name": "complex frequency ω", "definition": "ω = -i λ / γ", "units": "k/γ"})
    if vectors:
        data["right"] = (("q_par", "component", "band"), right, {"long_name": "right eigenvectors (columns)"})
        data["left"] = (("q_par", "component", "band"), left,
                        {"long_name": "left eigenvectors (columns), left^H right = 1"})
    return xr.Dataset(data, coords=_coords(s, q, params, vectors), attrs=_attrs(s, params, gamma, edge_depth))


def _swept_strip_spectrum(s, q, swept, params, options):
    """One swept parameter at a time (recursively), each value a scalar solve, stacked on a
    dim of the parameter's name; swept dims come first."""
    name = next(iter(swept))
    parts = [strip_spectrum(s, q, **options, **{**params, name: float(v)}) for v in swept[name]]
    ds = xr.concat(parts, dim=name, coords="minimal", compat="override", join="override", combine_attrs="override")
    ds.attrs["swept"] = " ".join(swept)
    ds.attrs["parameters"] = json.dumps({p: float(v) for p, v in params.items() if p not in swept})
    names = [n for n in ds.eigenvalue.dims if n in swept]
    return ds.transpose(*names, "q_par", ...)


def _coords(s, q, params, vectors):
    """Coords of a strip spectrum: q_par with its (qx, qy), band, edge, the scalar
    parameters and, with ``vectors``, per-component site, axis, cell and h."""
    coords = {"q_par": q, "band": np.arange(s.dim), "edge": ["lower", "upper"],
              "qx": ("q_par", q * s.tangent[0]), "qy": ("q_par", q * s.tangent[1])}
    for p, v in params.items():
        coords[p] = float(v)
    if vectors:
        names = [s.supercell.sites[i].name for i in s.free]
        coords["component"] = np.arange(s.dim)
        coords["site"] = ("component", np.repeat(names, 2))
        coords["axis"] = ("component", ["x", "y"] * s.n_sites)
        coords["cell"] = ("component", np.repeat(s.cell, 2))
        coords["h"] = ("component", np.repeat(s.h, 2))
    return coords


def _attrs(s, params, gamma, edge_depth):
    return {
        "lattice": s.lattice.name,
        "strip": json.dumps(s.describe()),
        "direction": list(s.direction),
        "width": s.width,
        "edges": " ".join(s.edges),
        "period": s.period,
        "edge_depth": EDGE_CELLS * s.cell_width if edge_depth is None else float(edge_depth),
        "parameters": json.dumps({p: float(v) for p, v in params.items()}),
        "swept": "",
        "gauge": "cell",
        "gamma": float(gamma),
        "conventions": conventions.CONVENTIONS_VERSION,
        "band_order": "ascending Re λ, ties by Im λ",
    }


def strip_bands(s: Strip, path=None, n=200, *, connect=False, **kwargs):
    """:func:`strip_spectrum` on ``n`` points of the strip's zone ``[-π/|T|, π/|T|]``.

    ``path`` may be None (the whole zone), ``"half"`` (``[0, π/|T|]``) or a pair
    ``(q_min, q_max)``. Adds coord ``s`` (= q_par) and attrs ``ticks``, ``tick_labels``
    (``-X G X``), as :func:`oddbands.bands` does for paths.
    """
    if connect:
        raise ValueError("connect=True is not available for strips: many bands cross; use the sort order")
    X = np.pi / s.period
    if path is None:
        lo, hi, ticks, labels = -X, X, [-X, 0.0, X], "-X G X"
    elif path == "half":
        lo, hi, ticks, labels = 0.0, X, [0.0, X], "G X"
    else:
        try:
            lo, hi = (float(v) for v in path)
        except (TypeError, ValueError):
            raise ValueError(f"a strip path is None, 'half' or (q_min, q_max); got {path!r}") from None
        ticks, labels = [lo, hi], f"{lo:.4g} {hi:.4g}"
    if not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    q = np.linspace(lo, hi, int(n))
    ds = strip_spectrum(s, q, **kwargs)
    ds = ds.assign_coords(s=("q_par", q))
    ds.attrs.update(ticks=list(ticks), tick_labels=labels, path=labels)
    return ds
