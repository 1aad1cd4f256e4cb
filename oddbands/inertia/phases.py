r"""The phase diagram of the inertial problem over activity and the inertia number."""
from __future__ import annotations

import json

import numpy as np
import xarray as xr

from .. import conventions
from ..bz import bz_grid, high_symmetry_points
from ..lattice import Lattice
from ..numeric import ParameterError
from ..spectra import spectrum
from .companion import MODE_RTOL, _site_values
from .stability import critical_mass

__all__ = ["PHASES", "inertial_phase_diagram"]

#: Phases of :func:`inertial_phase_diagram`.
PHASES = {0: "overdamped", 1: "underdamped", 2: "growing"}
#: Re s or Im s counts as nonzero above max(4 error_bound, MODE_RTOL * max|s| at that q).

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
    activity, inertia, gamma, k_ref, coef = _phase_inputs(lattice, activity, inertia, stiffness, odd, gamma, fixed)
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


def _phase_inputs(lattice, activity, inertia, stiffness, odd, gamma, fixed):
    """Validated (activity, inertia, γ, k_ref, odd coefficients) of :func:`inertial_phase_diagram`."""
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
    return activity, inertia, float(g_site[0]), k_ref, coef
