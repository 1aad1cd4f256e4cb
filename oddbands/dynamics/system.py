r"""The first-order system of a finite sample, :math:`\dot y = g(y)`, built once from a :class:`Setup`.

Overdamped, :math:`y = \mathbf u` and :math:`g = (\mathbf F(\mathbf u) + \mathbf f)\,s` with
:math:`s` = free mask / γ; inertial, :math:`y = (\mathbf u, \mathbf v)` and :math:`g =
(\mathbf v\,s_0, (\mathbf F + \mathbf f - \gamma\mathbf v)\,s_m)`, :math:`s_m` = free mask / m.
Clamped particles keep their initial displacement. :func:`rhs` evaluates it through the
compiled kernels of :mod:`oddbands.evaluator.realspace`; :func:`numpy_rhs` is the vectorised
reference they are tested against.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sps

from ..evaluator import realspace
from ..forces import law_of
from ._common import Setup

__all__ = ["force_function", "kernel_args", "rhs", "numpy_rhs"]


def force_function(st: Setup):
    """The force law of ``st`` (:func:`oddbands.forces.force_law`), without validating again."""
    return law_of(st.sample, st.law, st.k, st.ko)


def kernel_args(st: Setup, F=None):
    """The plain tuple of :func:`oddbands.evaluator.realspace.system` for ``st``."""
    F = force_function(st) if F is None else F
    return realspace.system_args(st.law, getattr(F, "matrix", None), getattr(F, "springs", None), st.sample.dim,
                                 st.gamma, st.mass, st.fext, st.free)


def rhs(st: Setup):
    """``g(y) -> dy/dt`` (shape (2N,) or (4N,)), compiled when numba is installed.

    Attributes: ``system_args`` (the kernels' tuple), ``images_ok`` (the nonlinear law's
    minimum-image check, or None) and ``force`` (the force law).
    """
    F = force_function(st)
    args = kernel_args(st, F)
    g = realspace.evaluator(args) if realspace.HAVE_NUMBA else numpy_rhs(st, F)
    g.system_args = args
    g.images_ok = getattr(F, "images_ok", None)
    g.force = F
    return g


def numpy_rhs(st: Setup, F=None):
    """The same ``g(y)`` with scipy.sparse and :mod:`oddbands.forces` only (the reference)."""
    F = force_function(st) if F is None else F
    n, free, fext = st.sample.dim, st.free, st.fext
    if st.mass is None:
        scale = free / st.gamma
        if st.law == "linear":
            # fold drag and clamps into one sparse matrix: g(u) = A u + b
            A = -(sps.diags(scale) @ F.matrix).tocsr()
            b = scale * fext

            def g(u):
                return A @ u + b
        else:
            def g(u):
                return (F(u) + fext) * scale
        return g

    inv_m, gamma = free / st.mass, st.gamma

    def g(y):
        u, v = y[:n], y[n:]
        return np.concatenate([v * free, (F(u) + fext - gamma * v) * inv_m])

    return g
