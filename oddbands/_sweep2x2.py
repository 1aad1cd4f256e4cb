"""The compiled one-site sweep of :func:`oddbands.spectrum`: inputs to raw arrays in one parallel pass.

For a plain (n, 2) float array of wavevectors and scalar parameters, the fused 2x2 kernel
(:meth:`oddbands.evaluator.BlochEvaluator.sweep_2x2`) checks q for finiteness and writes the
result's own copy of it, λ, ω and the error bound in one parallel pass: no serial pass over q
(copy, ``isfinite``) precedes it, and every output is first touched by the thread that computes
its block. The numbers are those of the general route (:func:`oddbands._layout.grid`, then
``BlochEvaluator.eigenvalues_2x2``), bit for bit: the same per-point code.
"""
from __future__ import annotations

import numpy as np

from . import _layout, fast
from .evaluator.bloch import evaluator
from .lattice import Lattice

__all__ = ["sweep_2x2"]


def sweep_2x2(lattice, q, params, gamma, omega, bound):
    """``(grid, raw)`` for :func:`oddbands.spectra._assemble`, or None where this route does not
    apply (a DataArray, swept parameters, a small sweep, no numba, more than one site: the
    caller takes the general route, which validates and words every error).

    Raises
    ------
    ValueError
        ``q`` contains non-finite values.
    """
    if (type(q) is not np.ndarray or q.ndim != 2 or q.shape[0] <= fast.NUMPY_MAX or not fast.HAVE_NUMBA
            or type(lattice) is not Lattice or lattice.dim != 2):
        return None
    got = _layout.grid_unchecked(lattice, q, params)
    if got is None:
        return None
    g, owned = got
    p2 = {n: np.float64(v) for n, v in g.scalars.items()}
    lam, om, bnd, qc = evaluator(lattice).sweep_2x2(q, p2, gamma=gamma if omega else None, bound=bound,
                                                    copy_q=not owned)
    if qc is not None:
        _layout.set_wavevectors(g, qc)
    raw = {"eigenvalue": lam}
    if bound:
        raw["error_bound"] = bnd
    if omega:
        raw["omega"] = om
    return g, raw
