r"""Band connection along a path: follow eigenvectors, not sort order.

Sorting eigenvalues at each point (``conventions`` item 5) makes bands jump wherever the
sort key changes owner, e.g. where a real eigenvalue passes the real part of a complex
pair. Connected bands instead follow each mode from point to point.

Rule (documented contract):

1. Between neighbouring points i-1 and i the cost of continuing band m of point i-1 by
   eigenpair n of point i is
   :math:`c_{mn} = (1 - O_{mn}) + |\lambda_n(i) - \hat\lambda_m(i)| / \Delta_i`, where
   :math:`O_{mn} = |w_m^\dagger(i-1)\,v_n(i)| / (\|w_m\|\|v_n\|)` is the biorthogonal
   overlap (1 for the same mode, 0 for another, by :math:`w_m^\dagger v_n = \delta_{mn}`),
   :math:`\hat\lambda_m(i)` is the linear extrapolation of band m from points i-2, i-1,
   and :math:`\Delta_i` is the largest step of that extrapolation (a scale).
2. The assignment minimising the total cost is taken (Hungarian algorithm).
3. At a crossing of two diagonalisable bands (distinct eigenvectors) the overlap term
   decides; near an exceptional point, where the pair's eigenvectors coalesce and their
   overlaps lose meaning, the overlap term is the same for both choices and the
   eigenvalue extrapolation decides. Exactly at an EP both continuations are continuous;
   the extrapolation picks one deterministically.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from . import conventions

__all__ = ["connect"]


def connect(ds):
    """Reorder the ``band`` axis of a path result so that bands are continuous.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`oddbands.spectrum` on a path, with ``right`` and ``left`` vectors and a
        single dim ``q`` besides the matrix dims (select swept parameters first).

    Returns
    -------
    xarray.Dataset
        Same variables, bands permuted per point; attr ``band_order`` says so.
    """
    if "right" not in ds or "left" not in ds:
        raise ValueError("connect needs eigenvectors: compute the spectrum with vectors=True")
    extra = [d for d in ds.eigenvalue.dims if d not in ("q", "band")]
    if extra:
        raise ValueError(f"connect works along one path dim 'q'; select {extra} first")
    lam = ds.eigenvalue.values.copy()
    V = ds.right.values.copy()
    W = ds.left.values.copy()
    N, m = lam.shape
    perm = np.tile(np.arange(m), (N, 1))
    for i in range(1, N):
        Wp = W[i - 1]
        Vi = V[i]
        overlap = np.abs(Wp.conj().T @ Vi)
        overlap /= np.linalg.norm(Wp, axis=0)[:, None] * np.linalg.norm(Vi, axis=0)[None, :]
        pred = 2 * lam[i - 1] - lam[i - 2] if i >= 2 else lam[i - 1]
        step = np.abs(pred - lam[i - 1]).max() if i >= 2 else 0.0
        scale = max(step, 1e-3 * np.abs(lam[i - 1]).max(), np.finfo(float).tiny)
        cost = (1 - overlap) + np.abs(lam[i][None, :] - pred[:, None]) / scale
        rows, cols = linear_sum_assignment(cost)
        order = cols[np.argsort(rows)]
        perm[i] = order
        lam[i] = lam[i][order]
        V[i] = V[i][:, order]
        W[i] = W[i][:, order]
    out = ds.copy()
    out["eigenvalue"] = (ds.eigenvalue.dims, lam, ds.eigenvalue.attrs)
    out["omega"] = (ds.omega.dims, conventions.omega_from_eigenvalue(lam, ds.attrs.get("gamma", 1.0)), ds.omega.attrs)
    out["right"] = (ds.right.dims, V, ds.right.attrs)
    out["left"] = (ds.left.dims, W, ds.left.attrs)
    out["band_index"] = (("q", "band"), perm, {"long_name": "sorted band index each connected band takes"})
    out.attrs["band_order"] = "connected by biorthogonal overlap and eigenvalue continuity (oddbands.connection)"
    return out
