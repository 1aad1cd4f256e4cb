r"""The overdamped EP tools with ``mass=``: thresholds, EP lines and charges of the inertial problem.

:func:`oddbands.exceptional.critical_ratio`, :func:`~oddbands.exceptional.ep_contour`
and :func:`~oddbands.exceptional.ep_charge` dispatch here when given a mass; the
machinery is theirs (:func:`~oddbands.exceptional.thresholds.threshold_points`,
:func:`~oddbands.exceptional.regions.zero_lines`,
:func:`~oddbands.exceptional.charge.plane_matrix`), applied to the exponents s of the
companion form instead of the eigenvalues of D.
"""
from __future__ import annotations

import json

import numpy as np
import xarray as xr
from scipy import optimize

from ..lattice import Lattice
from ..numeric import ParameterError, check_parameters, numeric_dynamical_matrix
from .companion import _EPS, _diagonals, companion_matrix

__all__ = ["needs_mass", "inertial_critical_ratio", "inertial_ep_contour", "inertial_ep_charge"]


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
    from ..exceptional import _wave_indicator_from_eigs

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
    from ..exceptional.thresholds import COALESCE_RTOL, _ratio_params, on_q_dims, threshold_points

    _diagonals(lattice, mass, gamma)
    qda, qv, flat = threshold_points(lattice, q)
    grid = np.concatenate([[0.0], np.logspace(-8, np.log10(r_max), 400)])
    out = np.full(len(flat), np.inf)
    for n, qq in enumerate(flat):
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
    return on_q_dims(out.reshape(qv.shape[:-1]), qda,
                     {"problem": "inertial", "mass": json.dumps(mass), "gamma": json.dumps(gamma)})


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
    from ..exceptional import _classify_matrix
    from ..exceptional.regions import zero_lines

    values = check_parameters(lattice, params)
    m_diag, g_diag, _ = _diagonals(lattice, mass, gamma)
    f = numeric_dynamical_matrix(lattice)

    def touching(p):  # judged against the pair's own error
        L, sigma = companion_matrix(f(p, **params), m_diag, g_diag)
        return _classify_matrix(L * sigma)[1]["diabolic"]

    pts, seg, res = zero_lines(lattice, n, lambda qq: _wave_indicator(lattice, qq, params, mass, gamma), touching)
    return xr.Dataset({"qx": ("point", pts[:, 0]), "qy": ("point", pts[:, 1]),
                       "segment": ("point", seg), "residual": ("point", res)},
                      attrs={"lattice": lattice.name, "problem": "inertial", "mass": json.dumps(mass),
                             "gamma": json.dumps(gamma),
                             "parameters": json.dumps({p: float(v) for p, v in values.items()})})


def inertial_ep_charge(lattice: Lattice, centre, radius, plane=("qx", "qy"), n=64, *, mass, gamma=1.0,
                       **params):
    """EP charge of the inertial problem: :func:`oddbands.exceptional.discriminant_winding` of
    the companion matrix (unscaled, eigenvalues s) on a circle; arguments as
    :func:`oddbands.exceptional.ep_charge`."""
    from ..exceptional.charge import circle, discriminant_winding, plane_matrix

    m_diag, g_diag, _ = _diagonals(lattice, mass, gamma)

    def unscaled_companion(D):
        L, sigma = companion_matrix(D, m_diag, g_diag)
        return L * sigma

    matrix_of = plane_matrix(lattice, plane, params.pop("q", (0.0, 0.0)), params, unscaled_companion)
    out = discriminant_winding(matrix_of, circle(centre, radius, n))
    out.update(centre=tuple(map(float, centre)), radius=float(radius), plane=tuple(plane), problem="inertial")
    return out
