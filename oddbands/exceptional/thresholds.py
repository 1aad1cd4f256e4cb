r"""Thresholds: the activity :math:`r_c = |k^o/k|` above which waves propagate at q.

Every odd constant is set to :math:`k^o_f = r\,k_f`; :math:`r_c(\mathbf q)` is the first
sign change of the wave indicator in r. :func:`critical_ratio` scans r for all q in
one batched evaluation and refines every sign change at once (:func:`_illinois`);
:func:`_critical_at` is the one-point reference it is tested against.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .._scale import scale_free
from ..bz import bz_path, reciprocal_vectors
from ..lattice import Lattice
from ..numeric import ParameterError, as_wavevectors, numeric_dynamical_matrix, real_array
from .polynomial import _dims, _indicator, _wave_indicator_from_eigs, real_characteristic_polynomial

__all__ = ["critical_ratio", "COALESCE_RTOL"]

#: Below this fraction of the indicator's scale a threshold search calls r_c zero.
COALESCE_RTOL = 1e-12


def _ratio_params(lattice, fixed, r):
    """Spring constants ``fixed`` and every odd constant r times its family's spring constant."""
    fam = lattice.families
    bad = sorted(set(fixed) - set(fam))
    if bad:
        raise ParameterError(f"critical_ratio sets every odd constant to r times its spring constant; "
                         f"give only spring constants {list(fam)}, not {bad}")
    missing = [k for k in fam if k not in fixed]
    if missing:
        raise ParameterError(f"critical_ratio needs the spring constants {missing}")
    ks = {k: float(real_array(fixed[k], f"parameter {k}")) for k in fam}
    return {**ks, **{ko: r * ks[k] for k, ko in fam.items()}}


@scale_free()
def critical_ratio(lattice: Lattice, q, r_max=1e7, *, mass=None, **fixed):
    r"""Threshold :math:`r_c(\mathbf q) = |k^o/k|` above which waves propagate at q.

    Every odd constant is set to :math:`k^o_f = r\,k_f` (families scale together); ``fixed``
    gives the spring constants. :math:`r_c` is the smallest r at which a pair of
    eigenvalues turns complex: 0 where the pair is already degenerate (the triangular K
    point), ``inf`` if none does up to ``r_max``. At Γ exactly (D = 0) the value is the
    q → 0 limit along the path direction (x for a lone point).

    Parameters
    ----------
    q : array_like (..., 2), or a path (label string / :func:`oddbands.bz_path` DataArray)

    Returns
    -------
    xarray.DataArray
        r_c on the q dims (with ``s`` for paths). With ``mass`` (and optionally ``gamma``)
        the threshold of the inertial problem: :func:`oddbands.inertia.inertial_critical_ratio`.
    """
    from ..inertia import needs_mass
    needs_mass("critical_ratio", mass, fixed)
    if mass is not None:
        from ..inertia import inertial_critical_ratio
        return inertial_critical_ratio(lattice, q, r_max, mass=mass, **fixed)
    _require_real(lattice, "critical_ratio")
    qda, qv, flat = threshold_points(lattice, q)
    res = _critical_many(lattice, flat, fixed, r_max).reshape(qv.shape[:-1])
    return on_q_dims(res, qda, {})


def threshold_points(lattice, q):
    """The wavevectors of a threshold search: ``(path DataArray or None, q (..., 2), flat
    (n, 2))``, with Γ itself (D = 0, no pair to judge) moved 1e-5 |b| towards its path
    neighbour (x for a lone point): the q → 0 limit along the path."""
    if isinstance(q, str):
        q = bz_path(lattice, q, 200)
    qda = q if isinstance(q, xr.DataArray) else None
    qv = as_wavevectors(q.values if qda is not None else q)
    flat = qv.reshape(-1, 2).copy()
    scale = np.linalg.norm(reciprocal_vectors(lattice), axis=1).max()
    for n in np.flatnonzero((flat[:, 0] == 0) & (flat[:, 1] == 0)):  # the points at Γ
        nb = flat[n + 1] if n + 1 < len(flat) and np.hypot(*flat[n + 1]) > 0 else \
            (flat[n - 1] if n > 0 and np.hypot(*flat[n - 1]) > 0 else np.array([1.0, 0.0]))
        flat[n] = 1e-5 * scale * nb / np.hypot(*nb)
    return qda, qv, flat


def on_q_dims(res, qda, attrs):
    """r_c values as a DataArray on the q dims (those of the path ``qda`` if given)."""
    if qda is not None:
        dims = tuple(d for d in qda.dims if d != "xy")
        coords = {k: v for k, v in qda.coords.items() if k != "xy" and set(v.dims) <= set(dims)}
        return xr.DataArray(res, dims=dims, coords=coords, name="critical_ratio", attrs={**qda.attrs, **attrs})
    return xr.DataArray(res, dims=_dims(res.ndim), name="critical_ratio", attrs=attrs)


def _critical_many(lattice, q, fixed, r_max):
    """:func:`_critical_at` at every row of q (n, 2) at once: the scan of r is one batched
    evaluation of the indicator, the root a batched bisection of each sign change to
    4 ulps (what brentq's rtol gives one point at a time)."""
    _ratio_params(lattice, fixed, 0.0)  # validation
    n = len(q)
    if n == 0:
        return np.zeros(0)

    g = _ratio_family(lattice, q, fixed)
    rows_all = np.arange(n)
    grid = np.concatenate([[0.0], np.logspace(-8, np.log10(r_max), 400)])
    out = np.full(n, np.inf)
    g0 = g(rows_all, np.zeros(n))
    zero = ((g0 <= COALESCE_RTOL * np.abs(g(rows_all, np.ones(n)))) & (g0 <= 0)) | (g(rows_all, np.full(n, 1e-12)) < 0)
    out[zero] = 0.0
    live = np.flatnonzero(~zero)
    if live.size == 0:
        return out
    vals = np.empty((live.size, grid.size))
    vals[:, 0] = g0[live]
    block = max(1, (1 << 16) // grid.size)  # bounded temporaries: ~65k points per call
    for i in range(0, live.size, block):
        rows = live[i:i + block]
        vals[i:i + block, 1:] = g(rows[:, None], grid[None, 1:])
    neg = vals[:, 1:] < 0
    has = neg.any(axis=1)
    j = np.argmax(neg, axis=1) + 1
    idx = live[has]
    out[idx] = _illinois(lambda rows, x: g(idx[rows], x), grid[j[has] - 1], grid[j[has]],
                         vals[has, j[has] - 1], vals[has, j[has]])
    return out


def _ratio_family(lattice, q, fixed):
    r"""``g(rows, r)``: the wave indicator at wavevectors ``q[rows]`` and activity r (integer
    and float arrays that broadcast), from two evaluations of D per wavevector.

    D is linear in the constants, so with every :math:`k^o_f = r k_f`,
    :math:`D(\mathbf q; r) = D_0(\mathbf q) + r D_1(\mathbf q)` (:math:`D_0` with the odd
    constants zero, :math:`D_1` with the spring constants zero and :math:`k^o_f = k_f`);
    the scan over r and its refinement are then arithmetic on these, not fresh
    evaluations of the trigonometric entries. Checked at r = 1 against D itself to
    round-off (else the indicator is evaluated directly)."""
    fam = lattice.families
    ks = {k: float(real_array(fixed[k], f"parameter {k}")) for k in fam}
    f = numeric_dynamical_matrix(lattice)
    D0 = f(q, **ks, **{ko: 0.0 for ko in fam.values()})
    D1 = f(q, **{k: 0.0 for k in fam}, **{ko: ks[k] for k, ko in fam.items()})
    Dr = f(q, **_ratio_params(lattice, fixed, 1.0))
    scale = np.abs(D0).max() + np.abs(D1).max()
    if not np.abs(Dr - (D0 + D1)).max() <= 64 * np.finfo(float).eps * scale:
        def direct(rows, r):  # not linear to round-off (never for odd springs)
            r = np.asarray(r, float)
            params = {**{k: np.full(r.shape, v) for k, v in ks.items()}, **{ko: r * ks[k] for k, ko in fam.items()}}
            return np.asarray(_indicator(lattice, q[np.asarray(rows)], params), float)
        return direct
    if D0.shape[-1] == 2:
        if not (np.any(D0.imag) or np.any(D1.imag)):
            D0, D1 = D0.real, D1.real  # a real D (one site): real arithmetic, the same values
        al0, al1 = D0[:, 0, 0] - D0[:, 1, 1], D1[:, 0, 0] - D1[:, 1, 1]
        b0, b1, c0, c1 = D0[:, 0, 1], D1[:, 0, 1], D0[:, 1, 0], D1[:, 1, 0]

        def disc(rows, r):  # the stable discriminant (α0 + r α1)² + 4 (b0 + r b1)(c0 + r c1)
            al = al0[rows] + r * al1[rows]
            return (al * al + 4 * (b0[rows] + r * b1[rows]) * (c0[rows] + r * c1[rows])).real
        return disc

    def eig_indicator(rows, r):
        return _wave_indicator_from_eigs(np.linalg.eigvals(D0[rows] + np.asarray(r, float)[..., None, None] * D1[rows]))
    return eig_indicator


def _illinois(g, lo, hi, flo, fhi):
    """Roots of sign changes g(lo) >= 0 > g(hi), all at once, to 4 ulps (what brentq's
    rtol gives one point at a time); ``g(rows, x)`` evaluates the functions ``rows`` at x.

    Illinois (regula falsi with the stale end's value halved): superlinear, and the
    bracket is kept, so no root is lost. Returns the end where g < 0 (brentq's side)."""
    lo, hi, flo, fhi = (np.array(v, float) for v in (lo, hi, flo, fhi))
    eps4 = 4 * np.finfo(float).eps
    side = np.zeros(lo.size, dtype=np.int8)
    act = np.ones(lo.size, dtype=bool)
    for it in range(400):
        act &= (hi - lo) > eps4 * np.abs(hi) + 1e-300
        if not act.any():
            break
        a = np.flatnonzero(act)
        x = hi[a] - fhi[a] * (hi[a] - lo[a]) / (fhi[a] - flo[a])
        bad = ~((x > lo[a]) & (x < hi[a])) | (it % 8 == 7)  # a bisection step now and then
        x[bad] = 0.5 * (lo[a][bad] + hi[a][bad])
        fx = g(a, x)
        below = fx < 0
        ab, aa = a[below], a[~below]
        hi[ab], fhi[ab] = x[below], fx[below]
        flo[ab[side[ab] == -1]] *= 0.5
        side[ab] = -1
        lo[aa], flo[aa] = x[~below], fx[~below]
        fhi[aa[side[aa] == 1]] *= 0.5
        side[aa] = 1
    return hi


def _critical_at(lattice, q, fixed, r_max):
    """r_c at one wavevector, one point at a time (scan and brentq): the reference of
    :func:`_critical_many`."""
    from scipy import optimize  # here, not at import: scipy.optimize costs ~0.4 s to load
    def g(r):
        return float(np.asarray(_indicator(lattice, q, _ratio_params(lattice, fixed, r))))

    g0 = g(0.0)
    if g0 <= COALESCE_RTOL * abs(g(1.0)) and g0 <= 0:
        return 0.0
    if g(1e-12) < 0:
        return 0.0
    grid = np.concatenate([[0.0], np.logspace(-8, np.log10(r_max), 400)])
    prev, gprev = grid[0], g0
    for r in grid[1:]:
        gr = g(r)
        if gr < 0:
            return optimize.brentq(g, prev, r, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500)
        prev, gprev = r, gr
    return np.inf


def _require_real(lattice, what):
    """The wave indicator (sign of Re(λi - λj)² over real-part neighbours) marks complex
    *conjugate* pairs, which only a real characteristic polynomial guarantees. With a complex
    one the eigenvalues are complex for any k^o ≠ 0 generically (no threshold, no wave
    region boundary, EPs isolated points), so these tools do not apply."""
    if not real_characteristic_polynomial(lattice):
        raise ValueError(
            f"{what} needs a real characteristic polynomial (single-site or inversion-symmetric lattice); "
            f"{lattice.name!r} has a complex one, so its eigenvalues are generically complex for any k^o != 0 "
            f"and its EPs are isolated points: use find_exceptional_points(lattice, ('qx', 'qy'), ...) and "
            f"spectrum() instead")
