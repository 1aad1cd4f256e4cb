r"""The least-stable mode over the Brillouin zone (:func:`stability`, exported by
:mod:`oddbands.spectra`): a zone-grid scan of :func:`~oddbands.spectra.spectrum`, a
Nelder–Mead refinement of the smallest Re λ, and a verdict that knows its own error.
"""
from __future__ import annotations

import json

import numpy as np
import xarray as xr

from . import conventions
from .bz import bz_grid
from .evaluator.bloch import compiled_matrix
from .lattice import Lattice
from ._scale import scale_free
from .validation import check_parameters

__all__ = ["stability"]


@scale_free({"min_re": 1, "max_abs": 1, "error_bound": 1})
def stability(lattice: Lattice, n=48, *, refine=True, rtol=0.0, **params):
    r"""Least-stable mode over the Brillouin zone: :math:`\min_{\mathbf q,\,n}\mathrm{Re}\,\lambda_n`,
    with a verdict that knows its own error.

    Scans an ``n`` x ``n`` zone grid, then (``refine``) minimises the smallest Re λ over q
    from the best grid point (Nelder–Mead). Each eigenvalue carries its ``error_bound``
    b (:mod:`oddbands.accuracy`), and the verdict is

    * ``"unstable"`` when some mode has :math:`\mathrm{Re}\,\lambda < -b` (certainly
      growing),
    * ``"marginal"`` when none does but some mode away from Γ has
      :math:`\mathrm{Re}\,\lambda \le b` (neutral within the error: floppy families, purely
      odd springs with k = 0, whose exact Re λ is 0),
    * ``"stable"`` otherwise (the translations at Γ itself are always neutral and are not
      counted).

    Parameters
    ----------
    lattice : Lattice
    n : int
        Grid resolution.
    rtol : float
        An extra tolerance, as a fraction of max|λ|, added to every error bound (0: the
        bounds alone decide).
    **params : float
        Scalar parameter values (sweep by calling repeatedly, or use :func:`spectrum`).

    Returns
    -------
    xarray.Dataset
        Scalars ``min_re`` (the minimum Re λ off Γ), ``qx``, ``qy`` (where), ``band``
        (which), ``error_bound`` (of that eigenvalue), ``max_abs`` (the scale), ``verdict``,
        ``marginal`` and ``stable`` (True unless the verdict is "unstable": no mode grows).
    """
    from .spectra import spectrum  # the layer that exports this function (no cycle at load)

    values = check_parameters(lattice, params)
    for p, v in values.items():
        if v.ndim:
            raise ValueError(f"stability takes scalar parameters; {p} has shape {v.shape}")
    ds = spectrum(lattice, bz_grid(lattice, n), omega=False, **params)
    scan = _grid_scan(ds, rtol)
    best_q = scan["q"]
    if refine:
        best_q = _refine_minimum(lattice, values, best_q, scan["re_min"], scan["scale"])
    at = spectrum(lattice, best_q, omega=False, **params)
    lam, b = at.eigenvalue.values, at.error_bound.values + rtol * scan["scale"]
    band = int(np.argmin(lam.real))
    if float(lam.real[band]) > scan["re_min"]:  # the grid point stays the least stable one found
        best_q, lam, b = scan["q"], scan["lam"], scan["bound"]
        band = int(np.argmin(lam.real))
    certified = min(scan["certified"], float(np.min(lam.real + b)))
    neutral = min(scan["neutral"], float(np.min(lam.real - b)))
    verdict = "unstable" if certified < 0 else ("marginal" if neutral <= 0 else "stable")
    return xr.Dataset(
        {
            "min_re": float(lam.real[band]),  # from the bounded spectrum, not the plain search
            "qx": float(best_q[0]),
            "qy": float(best_q[1]),
            "band": band,
            "error_bound": float(b[band]),
            "max_abs": scan["scale"],
            "verdict": verdict,
            "marginal": verdict == "marginal",
            "stable": verdict != "unstable",
        },
        attrs={"lattice": lattice.name, "parameters": json.dumps({p: float(v) for p, v in values.items()}),
               "grid": n, "conventions": conventions.CONVENTIONS_VERSION},
    )


def _grid_scan(ds, rtol):
    """The zone-grid part of :func:`stability`: the least stable grid point off Γ (its q, λ and
    bounds), the scale max|λ|, and the grid's certified (min Re λ + b) and neutral
    (min Re λ - b off Γ) margins."""
    re = ds.eigenvalue.real.values
    scale = float(np.abs(ds.eigenvalue).max())
    bound = ds.error_bound.values + rtol * scale
    at_gamma = (np.hypot(ds.qx, ds.qy) == 0).values
    re_min = np.where(at_gamma, np.inf, re[..., 0])
    idx = np.unravel_index(int(np.argmin(re_min)), re_min.shape)
    return {"q": np.array([float(ds.qx.values[idx]), float(ds.qy.values[idx])]), "re_min": float(re_min[idx]),
            "lam": ds.eigenvalue.values[idx], "bound": bound[idx], "scale": scale,
            "certified": float(np.min(re + bound)),  # < 0: some mode certainly grows
            "neutral": float(np.min(np.where(at_gamma[..., None], np.inf, re - bound)))}


def _refine_minimum(lattice, values, q0, best, scale):
    """Nelder–Mead on the smallest Re λ(q) from grid point ``q0``; the minimiser if it beats
    ``best`` away from Γ, else ``q0``."""
    from scipy import optimize  # here, not at import: scipy.optimize costs ~0.5 s to load

    from .spectra import eig_sorted

    f = compiled_matrix(lattice)
    p = {n: np.float64(v) for n, v in values.items()}

    def objective(qv):
        return float(eig_sorted(f(qv, p))[0].real)

    res = optimize.minimize(objective, q0, method="Nelder-Mead",
                            options={"xatol": 1e-10, "fatol": 1e-14 * max(scale, 1.0)})
    return res.x if res.fun < best and np.hypot(*res.x) > 0 else q0
