r"""Stability of the inertial modes: the Routh–Hurwitz condition and the zone's fastest mode.

:func:`stability_condition` derives :math:`\gamma^2 a > m b^2` symbolically; the closed
forms follow from it; :func:`inertial_stability` finds the fastest-growing mode over the
zone and, for uniform m and γ, the critical mass above which some mode grows.
"""
from __future__ import annotations

import json

import numpy as np
import sympy as sp
import xarray as xr
from scipy import optimize

from .. import conventions
from ..bz import bz_grid, high_symmetry_points
from ..lattice import Lattice
from ..numeric import ParameterError, check_parameters, numeric_dynamical_matrix
from ..spectra import _solve as _solve_d
from ..spectra import spectrum
from .companion import _EPS, _diagonals, companion_matrix
from .modes import inertial_spectrum

__all__ = ["stability_condition", "stable_closed_form", "growth_rate_closed_form", "critical_mass",
           "inertial_stability", "RESOLVED_RTOL"]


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

    out = _fastest_mode(lattice, pts, params, m_diag, g_diag, refine, rtol,
                        inertial_spectrum(lattice, pts, mass=mass, gamma=gamma, fast=fast, **params).s.values)
    if uniform:
        out["critical_mass"] = _critical_mass_over(lattice, pts, values, g_diag[0], refine)
        out["stable_closed_form"] = bool(m_diag[0] < out["critical_mass"])
    attrs = {"lattice": lattice.name, "parameters": json.dumps({p: float(v) for p, v in values.items()}),
             "mass": json.dumps(m_diag[::2].tolist()), "gamma": json.dumps(g_diag[::2].tolist()),
             "grid": n, "conventions": conventions.CONVENTIONS_VERSION}
    return xr.Dataset({k: ((), v) for k, v in out.items()}, attrs=attrs)


def _fastest_mode(lattice, pts, params, m_diag, g_diag, refine, rtol, s):
    """The largest Re s over the points ``pts`` with exponents s (P, 2m), Γ's translations
    excluded, then (``refine``) Nelder–Mead on the companion solve from the best point."""
    f = numeric_dynamical_matrix(lattice)

    def exps(q):
        # the companion solve alone (no xarray): Nelder-Mead calls this hundreds of times
        L, sigma = companion_matrix(f(np.atleast_2d(q), **params), m_diag, g_diag)
        return np.linalg.eigvals(L) * sigma[:, None]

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
    return {"growth_rate": best, "s": complex(s_best[mode]), "qx": float(best_q[0]), "qy": float(best_q[1]),
            "mode": mode, "max_abs": scale, "stable": bool(best <= rtol * scale)}


def _critical_mass_over(lattice, pts, values, gamma, refine):
    """min over ``pts`` (and, ``refine``, Nelder–Mead from the best) of the closed-form
    critical mass γ²a/b² of every eigenvalue a + ib of D, zero modes excluded."""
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
        return np.where(zero, np.inf, critical_mass(np.where(zero, 1, lam), gamma)).min(axis=-1)

    mc = mc_at(pts)
    i = int(np.argmin(mc))
    mcrit = float(mc[i])
    if refine and 0 < mcrit < np.inf:
        res = optimize.minimize(lambda qv: float(mc_at(qv)[0]), pts[i], method="Nelder-Mead",
                                options={"xatol": 1e-10, "fatol": 1e-15})
        if res.fun < mcrit and _resolved(lattice, res.x, values, gamma, float(res.fun)):
            mcrit = float(res.fun)
    return mcrit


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
