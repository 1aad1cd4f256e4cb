r"""Regions of the zone: where waves propagate, its area fraction, and the EP lines bounding it.

For a real characteristic polynomial the EPs form lines in the (qx, qy) plane: the zero
set of the wave indicator (the stable discriminant for 2x2), which bounds the wave
region. :func:`wave_fraction` integrates that region's area with an error estimate;
:func:`ep_contour` traces its boundary to round-off.
"""
from __future__ import annotations

import json
import warnings

import numpy as np
import xarray as xr

from .._cache import cached
from .._scale import scale_free
from ..bz import bz_grid, reciprocal_vectors
from ..lattice import Lattice
from ..numeric import check_parameters, numeric_dynamical_matrix
from .polynomial import _indicator
from .judge import KINDS, _classify_matrix, _reference_scale
from .results import ConvergenceWarning
from .thresholds import _require_real

__all__ = ["wave_region", "wave_fraction", "ep_contour"]


def wave_region(lattice: Lattice, n=128, **params):
    """Boolean map of the zone where waves propagate, on :func:`oddbands.bz_grid` (n x n)."""
    check_parameters(lattice, params)
    _require_real(lattice, "wave_region")
    grid = bz_grid(lattice, n)
    g = _indicator(lattice, grid.values, params)
    return xr.DataArray(g < 0, dims=("q1", "q2"), coords={"qx": (("q1", "q2"), grid.values[..., 0]),
                                                      "qy": (("q1", "q2"), grid.values[..., 1])},
                        name="waves", attrs={"lattice": lattice.name, "parameters": json.dumps(params)})


def _negative_fraction(f):
    """Area fraction where the piecewise-linear interpolant of periodic grid values is < 0.

    Each grid square is cut into two triangles; on a triangle with one vertex of the other
    sign, the region beyond the zero line is a corner triangle of area
    :math:`a^2/((a-b)(a-c))` of the whole. O(h²) for a smooth boundary."""
    f00 = f
    f10 = np.roll(f, -1, axis=0)
    f01 = np.roll(f, -1, axis=1)
    f11 = np.roll(f10, -1, axis=1)
    total = 0.0
    for a, b, c in ((f00, f10, f11), (f00, f11, f01)):
        tri = np.stack([a, b, c], axis=-1).reshape(-1, 3)
        neg = (tri < 0).sum(axis=1)
        frac = np.where(neg == 3, 1.0, 0.0)
        for want, sign in ((1, 1.0), (2, -1.0)):
            sel = neg == want
            if not np.any(sel):
                continue
            t = tri[sel]
            # the lone vertex: negative one when want == 1, positive one when want == 2
            lone = np.argmax((t < 0) if want == 1 else (t >= 0), axis=1)
            va = t[np.arange(len(t)), lone]
            vb = t[np.arange(len(t)), (lone + 1) % 3]
            vc = t[np.arange(len(t)), (lone + 2) % 3]
            corner = va * va / ((va - vb) * (va - vc))
            frac[sel] = corner if want == 1 else 1.0 - corner
        total += frac.sum()
    return total / (2 * f.size)


@scale_free()
def wave_fraction(lattice: Lattice, rtol=1e-4, n0=32, n_max=2048, *, strict=False, **params):
    r"""Fraction of the Brillouin zone where waves propagate, with an error estimate.

    Integrates the sign of a smooth wave indicator (the stable discriminant for 2x2) with
    piecewise-linear triangles on periodic n x n grids, n = n0, 2 n0, …, and Richardson-
    extrapolates successive values assuming O(h²) convergence, :math:`R_k = v_k +
    (v_k - v_{k-1})/3`.

    Convergence is claimed only when refinements agree: at least three grids, and both the
    last Richardson correction :math:`|v_k - v_{k-1}|/3` and the change of the
    extrapolated value :math:`|R_k - R_{k-1}|` are below ``rtol`` (absolute, as a fraction
    of the zone). The reported ``error`` is the larger of the two (a single correction
    alone under-reports when the grids are not yet in the asymptotic regime).

    Parameters
    ----------
    n0 : int
        First grid; at least 8 (a coarser grid cannot resolve a region, and its "agreement"
        with the next would mean nothing).
    strict : bool
        Raise instead of warning when ``rtol`` is not reached by ``n_max``.

    Returns
    -------
    xarray.Dataset
        ``value``, ``error``, ``raw`` fractions on dim ``n``; attrs ``converged``, ``rtol``.

    Warns
    -----
    ConvergenceWarning
        When ``rtol`` is not reached, saying how far it got (or raises ``RuntimeError``
        with ``strict=True``).
    """
    check_parameters(lattice, params)
    _require_real(lattice, "wave_fraction")
    if not isinstance(n0, (int, np.integer)) or n0 < 8:
        raise ValueError(f"n0 must be an integer >= 8, got {n0!r}")
    if not (np.isfinite(rtol) and rtol > 0):
        raise ValueError(f"rtol must be a positive number, got {rtol!r}")
    ns, vals, rich = [], [], []
    n = n0
    err = np.inf
    value = np.nan
    g = None
    while n <= n_max:
        g = _refined_indicator(lattice, n, params, g)
        vals.append(_negative_fraction(g))
        ns.append(n)
        if len(vals) >= 2:
            rich.append(vals[-1] + (vals[-1] - vals[-2]) / 3)  # h² Richardson
            value = rich[-1]
            corr = abs(vals[-1] - vals[-2]) / 3
            err = max(corr, abs(rich[-1] - rich[-2])) if len(rich) >= 2 else np.inf
            if err <= rtol:
                break
        n *= 2
    if len(vals) == 1:
        value = vals[0]
    converged = bool(err <= rtol)
    if not converged:
        msg = (f"wave_fraction did not reach rtol={rtol:g} by n_max={n_max}: value {value:.6g}, error estimate "
               f"{err:.3g} after grids {ns}; raise n_max or rtol")
        if strict:
            raise RuntimeError(msg)
        warnings.warn(msg, ConvergenceWarning, stacklevel=2)
    return xr.Dataset({"value": value, "error": err, "raw": ("n", np.array(vals))}, coords={"n": ns},
                      attrs={"lattice": lattice.name, "parameters": json.dumps({k: float(v) for k, v in params.items()}),
                             "converged": int(converged), "rtol": rtol})


def _refined_indicator(lattice, n, params, coarse=None):
    """The wave indicator on the n x n grid q = (i/n) b1 + (j/n) b2 of the reciprocal cell
    (:func:`oddbands.bz_grid` unfolded). ``coarse``, the values on the n/2 grid, are
    reused: its points are the even (i, j) of this one, exactly ((2i)/(2n) and i/n round
    to the same float), so only the other three quarters are evaluated."""
    b = cell_vectors(lattice)
    f = np.arange(n) / n
    if coarse is None:
        return np.asarray(_indicator(lattice, f[:, None, None] * b[0] + f[None, :, None] * b[1], params), float)
    g = np.empty((n, n))
    g[::2, ::2] = coarse
    for si, sj in ((slice(1, None, 2), slice(0, None, 2)), (slice(0, None, 2), slice(1, None, 2)),
                   (slice(1, None, 2), slice(1, None, 2))):
        g[si, sj] = _indicator(lattice, f[si, None, None] * b[0] + f[None, sj, None] * b[1], params)
    return g


@cached(maxsize=128)
def cell_vectors(lattice):
    """:func:`oddbands.bz.reciprocal_vectors` (2, 2), kept per lattice (read-only)."""
    return reciprocal_vectors(lattice)


def ep_contour(lattice: Lattice, n=96, *, mass=None, **params):
    """EP lines in the zone: zero contours of the wave indicator, refined by Newton steps.

    Contours of the indicator on the periodic reciprocal cell (contourpy), then each vertex
    is moved along the indicator's gradient until it vanishes to round-off (a 1-D Brent
    solve on the normal line). Diabolic zeros (Γ, where D = 0) are dropped.

    Returns
    -------
    xarray.Dataset
        On dim ``point``: ``qx``, ``qy``, ``segment`` (which contour line), ``residual``
        (|indicator| after refinement). With ``mass`` (and optionally ``gamma``) the EP
        lines of the inertial problem: :func:`oddbands.inertia.inertial_ep_contour`.
    """
    from ..inertia import needs_mass
    needs_mass("ep_contour", mass, params)
    if mass is not None:
        from ..inertia import inertial_ep_contour
        return inertial_ep_contour(lattice, n, mass=mass, **params)
    check_parameters(lattice, params)
    _require_real(lattice, "ep_contour")
    f_D = numeric_dynamical_matrix(lattice)
    ref = _reference_scale(lattice, params)

    def touching(p):  # a touching zero (e.g. Γ, where D = 0), not an EP line
        return KINDS[_classify_matrix(f_D(p, **params), ref)[0]] == "diabolic"

    pts, seg, res = zero_lines(lattice, n, lambda qq: np.asarray(_indicator(lattice, qq, params), float), touching)
    return xr.Dataset({"qx": ("point", pts[:, 0]), "qy": ("point", pts[:, 1]),
                       "segment": ("point", seg), "residual": ("point", res)},
                      attrs={"lattice": lattice.name, "parameters": json.dumps(params)})


def zero_lines(lattice, n, indicator, touching):
    """Zero lines of a real ``indicator(q)`` (q (..., 2) -> (...)) in the reciprocal cell.

    Contours (contourpy) of its values on an (n + 1)² grid of the periodic cell, then each
    vertex moved along the indicator's gradient (central differences, step 1e-6 |b1|) to
    its zero on the normal line (Brent, to 1e-15 |b1|) when that line brackets one within
    two grid steps. Vertices where ``touching(q)`` holds are dropped.

    Returns
    -------
    points : (k, 2) float array, segment : (k,) int array (contour line index),
    residual : (k,) float array (|indicator| after refinement).
    """
    from scipy import optimize  # here, not at import: scipy.optimize costs ~0.4 s to load
    import contourpy

    b = reciprocal_vectors(lattice)
    f = np.arange(n + 1) / n
    F1, F2 = np.meshgrid(f, f, indexing="ij")
    lines = contourpy.contour_generator(F1, F2, indicator(F1[..., None] * b[0] + F2[..., None] * b[1])).lines(0.0)

    def ind(qq):
        return float(indicator(qq))

    width = np.linalg.norm(b[0])
    h, step = 1e-6 * width, 2.0 / n * width
    pts, seg, res = [], [], []
    for s, line in enumerate(lines):
        for f1, f2 in line:
            p = f1 * b[0] + f2 * b[1]
            grad = np.array([ind(p + [h, 0]) - ind(p - [h, 0]), ind(p + [0, h]) - ind(p - [0, h])]) / (2 * h)
            nrm = np.linalg.norm(grad)
            if nrm > 0:
                u = grad / nrm
                if ind(p - step * u) * ind(p + step * u) < 0:
                    p = p + optimize.brentq(lambda t: ind(p + t * u), -step, step, xtol=1e-15 * width) * u
            if touching(p):
                continue
            pts.append(p)
            seg.append(s)
            res.append(abs(ind(p)))
    return np.array(pts).reshape(-1, 2), np.array(seg, int), np.array(res, float)
