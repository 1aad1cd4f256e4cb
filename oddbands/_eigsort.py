"""Eigenpairs of stacks of matrices in band order (``conventions`` item 5): the general solver.

:func:`eig_sorted` and the band sort ``_finish`` of raw eigenpairs, shared by
:mod:`oddbands.spectra` (which re-exports both), the strips, the edges and the stability
scan. D is non-Hermitian: the general solver (real arithmetic where D is real), never ``eigh``.
"""
from __future__ import annotations

import numpy as np

from . import conventions

__all__ = ["eig_sorted"]


def _finish(lam, V=None):
    """Sort (and gauge-fix, and add left vectors to) raw eigenpairs, conventions item 5."""
    order = conventions.sort_order(lam)
    lam = np.take_along_axis(lam, order, axis=-1).astype(complex)
    if V is None:
        return lam
    V = conventions.fix_gauge(np.take_along_axis(V, order[..., None, :], axis=-1))
    try:
        Vinv = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        # Exactly defective (an exceptional point to machine precision): no biorthogonal
        # basis exists; the pseudo-inverse keeps the result finite and flags itself by
        # its huge norm.
        Vinv = np.linalg.pinv(V)
    W = np.conj(np.swapaxes(Vinv, -1, -2))
    return lam, V, W


def _eig_raw(D, vectors):
    D = np.asarray(D)
    if np.iscomplexobj(D) and not np.any(D.imag):
        D = D.real  # real arithmetic returns exact conjugate pairs
    if vectors:
        lam, V = np.linalg.eig(D)
        return lam.astype(complex), V.astype(complex)
    return np.linalg.eigvals(D).astype(complex), None


def eig_sorted(D, *, vectors=False):
    """Eigenvalues (and right/left eigenvectors) of a stack of matrices, in band order.

    Parameters
    ----------
    D : numpy.ndarray, shape (..., m, m)
    vectors : bool

    Returns
    -------
    lam : numpy.ndarray, complex, shape (..., m)
    right, left : numpy.ndarray, complex, shape (..., m, m), only if ``vectors``
        Columns ``right[..., :, n]`` and ``left[..., :, n]`` with
        ``left[..., :, n].conj() @ right[..., :, m] = δ_nm``.
    """
    lam, V = _eig_raw(D, vectors)
    return _finish(lam, V)
