r"""Compiled eigenvalues of stacks of small real matrices (n = 2..8), for the real form.

For an inversion-symmetric lattice the dynamical matrix is made real by a unitary change
of basis (:mod:`oddbands.fast`), :math:`D_r(\mathbf q) = S^{-1} D(\mathbf q) S \in
\mathbb R^{n\times n}`, so its eigenvalues, the roots of :math:`\det(\lambda - D_r) = 0`,
are real or complex-conjugate pairs. LAPACK's ``dgeev`` called once per matrix from
``np.linalg.eigvals`` spends most of its time in per-call overhead at n = 4; here each
matrix goes through the same algorithm inline, in a numba loop parallel over the batch:

1. scaling by a power of two so that :math:`\max|a_{ij}| \in [1/2, 1)` (exact: the
   computation on :math:`2^k A` is bit for bit that on :math:`A`, and nothing over- or
   underflows for any finite input);
2. Householder reduction to upper Hessenberg form (LAPACK ``dgehd2``);
3. Francis double-shift QR with the Ahues--Kressner deflation test and exceptional shifts
   (LAPACK ``dlahqr``, eigenvalues only); 2x2 blocks are split by ``dlanv2``, which makes
   the two eigenvalues of a complex block exact conjugates. Two changes to the shifts,
   which decide only how fast the iteration converges, never what it converges to: the
   first sweep on each new active block uses a real quadratic factor of the block's
   characteristic polynomial (for a 4x4 by Ferrari's method, else Bairstow's iteration),
   and two real eigenvalues of the trailing 2x2 are both used (Francis' original double
   shift; ``dlahqr`` repeats the nearer one). On the honeycomb real form this takes 2.0
   sweeps per 4x4 matrix instead of 5.9 (3.3 with Bairstow's factor).

Every step is an orthogonal similarity, so the eigenvalues are those of
:math:`A + E` with :math:`\|E\|_F \lesssim c\,n\,\epsilon\|A\|_F` (normwise backward
stable, like ``dgeev``); the forward error of :math:`\lambda_i` is
:math:`\lesssim \kappa_i \|E\|`, with the condition number :math:`\kappa_i` of
:func:`condition_batch`, or :math:`O(\sqrt{\epsilon})` at a defective pair.

A matrix on which the iteration does not converge in ``30 max(10, n)`` sweeps (LAPACK's
limit), or whose result is not finite, is solved again by ``np.linalg.eigvals``; such
fallbacks are counted (``return_fallbacks=True`` and :func:`fallback_count`), never
silent.

**Threads and caching** follow :mod:`oddbands.fast`: the kernels are compiled on first
use (``cache=True``: a fresh process loads machine code, its cache files named with a digest
of ``_francis``, ``_francis4`` and this file, :func:`cache_tagged`, so an edit of a callee
never loads stale code); whether the parallel one runs
is ``fast.use_parallel`` (at least ``fast.PARALLEL_MIN`` matrices, and never in a
process forked after numba's threads started: GNU OpenMP aborts such a child).
"""
from __future__ import annotations

import hashlib
import math
import types
from pathlib import Path

import numpy as np

from . import _francis

__all__ = ["eigvals_real_batch", "condition_batch", "eig_real_batch_with_bound", "fallback_count"]

#: Matrices per parallel work item: one scratch allocation per item, not per matrix.
BLOCK = 256
#: Largest matrix size the compiled kernels accept (beyond it LAPACK's blocked code wins).
N_MAX = 8

_FALLBACKS = 0


def fallback_count():
    """Number of matrices handed to LAPACK since import (the QR iteration failed on them)."""
    return _FALLBACKS


def _batch_serial(A, out, failed):
    n = A.shape[1]
    h, wr, wi, c = np.empty((n, n)), np.empty(n), np.empty(n), np.empty((n + 1, n + 1))
    for t in range(A.shape[0]):
        failed[t] = _francis._solve_one(A, t, h, wr, wi, c, out)


def _batch_parallel(A, out, failed):
    N, n = A.shape[0], A.shape[1]
    nblocks = (N + BLOCK - 1) // BLOCK
    for b in prange(nblocks):  # noqa: F821 -- numba.prange, bound in _compiled
        h, wr, wi, c = np.empty((n, n)), np.empty(n), np.empty(n), np.empty((n + 1, n + 1))
        for t in range(b * BLOCK, min(N, (b + 1) * BLOCK)):
            failed[t] = _francis._solve_one(A, t, h, wr, wi, c, out)


def _adjugate_norm(M, x, y):
    r""":math:`\|\mathrm{adj}\,M\|_F` of a matrix M (n, n, complex; destroyed) of rank
    about n - 1, from its LU factors with complete pivoting.

    :math:`M = P^T L U Q^T` with the smallest pivot :math:`u_{nn}` last. Up to terms of
    relative size :math:`|u_{nn}/u_{n-1,n-1}|`, :math:`\mathrm{adj}\,M = \pm\prod_{k<n}
    u_{kk}\; Q x\, \ell^T P` with :math:`Ux = u_{nn}e_n`, :math:`x_n = 1`, and
    :math:`\ell^T L = e_n^T`: rank one, so its norm is :math:`\prod_{k<n}|u_{kk}|\,
    \|x\|\|\ell\|` (permutations keep norms), and no minor is formed."""
    n = M.shape[0]
    prod = 1.0
    for k in range(n - 1):
        p, q, best = k, k, -1.0
        for i in range(k, n):
            for j in range(k, n):
                mag = abs(M[i, j].real) + abs(M[i, j].imag)
                if mag > best:
                    p, q, best = i, j, mag
        if best == 0.0:
            return 0.0  # rank < n - 1: the adjugate vanishes
        for j in range(n):
            M[k, j], M[p, j] = M[p, j], M[k, j]
        for i in range(n):
            M[i, k], M[i, q] = M[i, q], M[i, k]
        prod *= abs(M[k, k])
        for i in range(k + 1, n):
            M[i, k] /= M[k, k]
            for j in range(k + 1, n):
                M[i, j] -= M[i, k] * M[k, j]
    # x by back substitution on U, l by forward substitution on the unit lower L, both
    # with last entry 1
    xs = 1.0
    ls = 1.0
    x[n - 1] = 1.0
    y[n - 1] = 1.0
    for k in range(n - 2, -1, -1):
        sx = 0.0j
        sy = 0.0j
        for j in range(k + 1, n):
            sx += M[k, j] * x[j]
            sy += M[j, k] * y[j]
        x[k] = -sx / M[k, k]
        y[k] = -sy
        xs += abs(x[k]) ** 2
        ls += abs(y[k]) ** 2
    return prod * math.sqrt(xs) * math.sqrt(ls)


def _condition_one(A, lam, t, h, M, x, y, kappa):
    r"""κ_i of A[t] at each lam[t, i]: :math:`\|\mathrm{adj}(\lambda_i - A)\|_F /
    |\prod_{j\ne i}(\lambda_i - \lambda_j)|` (the scale 2^-e cancels in the ratio)."""
    n = h.shape[0]
    e, status = _francis._load_scaled(A, t, h)
    for i in range(n):
        li = lam[t, i]
        kappa[t, i] = -1.0
        if li.imag != 0.0:
            for j in range(i):  # a real matrix: κ(conj λ) = κ(λ)
                if lam[t, j] == li.conjugate() and kappa[t, j] >= 0.0:
                    kappa[t, i] = kappa[t, j]
        if kappa[t, i] >= 0.0:
            continue
        if n == 1:
            kappa[t, i] = 1.0
            continue
        if status == 0:  # the zero matrix: λ = 0 is n-fold
            kappa[t, i] = math.inf
            continue
        # in the units of h (2^-e A): the scale cancels in κ, and no product overflows
        ls = complex(math.ldexp(li.real, -e), math.ldexp(li.imag, -e))
        den = 1.0
        for j in range(n):
            if j != i:
                den *= math.ldexp(abs(li - lam[t, j]), -e)
        if den == 0.0:
            kappa[t, i] = math.inf
            continue
        for p in range(n):
            for q in range(n):
                M[p, q] = (ls if p == q else 0.0) - h[p, q]
        kappa[t, i] = max(_adjugate_norm(M, x, y) / den, 1.0)  # κ >= 1: an adjugate of 0 is rank loss


def _condition_serial(A, lam, kappa):
    n = A.shape[1]
    h, M = np.empty((n, n)), np.empty((n, n), np.complex128)
    x, y = np.empty(n, np.complex128), np.empty(n, np.complex128)
    for t in range(A.shape[0]):
        _condition_one(A, lam, t, h, M, x, y, kappa)


def _condition_parallel(A, lam, kappa):
    N, n = A.shape[0], A.shape[1]
    nblocks = (N + BLOCK - 1) // BLOCK
    for b in prange(nblocks):  # noqa: F821 -- numba.prange, bound in _compiled
        h, M = np.empty((n, n)), np.empty((n, n), np.complex128)
        x, y = np.empty(n, np.complex128), np.empty(n, np.complex128)
        for t in range(b * BLOCK, min(N, (b + 1) * BLOCK)):
            _condition_one(A, lam, t, h, M, x, y, kappa)


# -- compilation and the public wrappers ------------------------------------------------------
_SCALAR = ("_adjugate_norm", "_condition_one")
_KERNELS = {}


def callee_tag(files):
    """sha256 (16 hex digits) of the package files ``files``: the sources compiled into a
    kernel's machine code (its callees included), for :func:`cache_tagged`."""
    here = Path(__file__).parent
    return hashlib.sha256(b"".join((here / f).read_bytes() for f in files)).hexdigest()[:16]


def cache_tagged(fn, tag):
    """``fn`` (same code and globals) under the qualname ``<qualname>__<tag>``, for numba's
    ``cache=True``: numba names a function's cache files by its qualname and checks only the
    stamp of the function's own file, but the machine code it stores includes the callees
    from other files. With ``tag`` a digest of all those files (:func:`callee_tag`), an edit of
    any callee compiles afresh instead of loading stale machine code."""
    f = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__)
    f.__qualname__ = f"{fn.__qualname__}__{tag}"
    f.__doc__ = fn.__doc__
    return f


def _compiled():
    """The four batch kernels, compiled on first use (numba imported only then)."""
    if not _KERNELS:
        import numba

        g = globals()
        # numba resolves a kernel's callees from this module's globals when it compiles, so
        # the scalar helpers are replaced by their compiled dispatchers first
        g["prange"] = numba.prange
        # error_model="numpy": a division by zero gives inf/NaN (caught by the finiteness
        # check, then LAPACK) instead of a branch to raise at every division; nogil: a
        # caller's thread pool over chunks (as spectra's for LAPACK) runs them concurrently
        opts = dict(cache=True, error_model="numpy", nogil=True)
        tag = callee_tag(("_francis.py", "_francis4.py", "_smalleig.py"))
        for ns, names in ((vars(_francis), _francis.SCALAR), (g, _SCALAR)):
            for name in names:
                if not isinstance(ns[name], numba.core.dispatcher.Dispatcher):
                    ns[name] = numba.njit(**opts)(cache_tagged(ns[name], tag))
        _KERNELS.update(
            eig_serial=numba.njit(**opts)(cache_tagged(_batch_serial, tag)),
            eig_parallel=numba.njit(parallel=True, **opts)(cache_tagged(_batch_parallel, tag)),
            cond_serial=numba.njit(**opts)(cache_tagged(_condition_serial, tag)),
            cond_parallel=numba.njit(parallel=True, **opts)(cache_tagged(_condition_parallel, tag)))
    return _KERNELS


def _as_stack(A):
    """A (..., n, n) of float or integer dtype -> contiguous float64 (N, n, n), and the batch shape."""
    A = np.asarray(A)
    if A.ndim < 2 or A.shape[-1] != A.shape[-2]:
        raise ValueError(f"A must be a stack of square matrices (..., n, n); got shape {A.shape}")
    if not 1 <= A.shape[-1] <= N_MAX:
        raise ValueError(f"matrix size n = {A.shape[-1]} outside 1..{N_MAX} (use np.linalg.eigvals)")
    if np.iscomplexobj(A) or not (np.issubdtype(A.dtype, np.floating) or np.issubdtype(A.dtype, np.integer)):
        raise ValueError(f"A must be real (float or integer dtype); got dtype {A.dtype}")
    n = A.shape[-1]
    return np.ascontiguousarray(A.reshape(-1, n, n), dtype=np.float64), A.shape[:-2]


def _parallel(N, parallel):
    """Threaded kernel or not: the package's one rule (size and fork state) of fast.py."""
    from . import fast

    if parallel is None:
        return fast.use_parallel(N)
    return bool(parallel) and fast.use_parallel(fast.PARALLEL_MIN)


def eigvals_real_batch(A, *, return_fallbacks=False, parallel=None):
    r"""Eigenvalues of each real matrix in a stack: the roots of :math:`\det(\lambda - A) = 0`.

    Parameters
    ----------
    A : array_like, real, shape (..., n, n), 1 <= n <= 8
        Finite entries (a NaN or inf raises ValueError).
    return_fallbacks : bool
        Also return how many matrices went to ``np.linalg.eigvals`` because the QR
        iteration did not converge (see the module docstring).
    parallel : bool or None
        Run the threaded kernel; None: as ``fast.use_parallel`` decides (size, fork state).

    Returns
    -------
    lam : numpy.ndarray, complex128, shape (..., n)
        In no particular order; a complex pair of a real matrix as exact conjugates.
    fallbacks : int, only if ``return_fallbacks``
    """
    global _FALLBACKS
    A, batch = _as_stack(A)
    N, n = A.shape[0], A.shape[-1]
    out = np.empty((N, n), np.complex128)
    status = np.zeros(N, np.uint8)
    if N:
        k = _compiled()
        (k["eig_parallel"] if _parallel(N, parallel) else k["eig_serial"])(A, out, status)
    bad = np.flatnonzero(status == 2)
    if bad.size:
        raise ValueError(f"A has non-finite entries in {bad.size} of {N} matrices (first: index {bad[0]})")
    redo = np.flatnonzero(status)
    if redo.size:
        out[redo] = np.linalg.eigvals(A[redo])
        _FALLBACKS += redo.size
    out = out.reshape(batch + (n,))
    return (out, int(redo.size)) if return_fallbacks else out


def condition_batch(A, lam, *, parallel=None):
    r"""Eigenvalue condition numbers :math:`\kappa_i = \|x_i\|\|y_i\|/|y_i^H x_i|`, without
    eigenvectors.

    For a simple eigenvalue :math:`\mathrm{adj}(\lambda_i - A) = c\,x_i y_i^H` has rank one
    and its trace is :math:`p'(\lambda_i) = \prod_{j\ne i}(\lambda_i - \lambda_j)`, so
    :math:`\kappa_i = \|\mathrm{adj}(\lambda_i - A)\|_F / |\prod_{j\ne i}(\lambda_i -
    \lambda_j)|`. The adjugate (well defined also where :math:`\lambda_i - A` is
    singular) is formed in its rank-one form from an LU factorisation
    with complete pivoting. inf where two given eigenvalues coincide exactly.
    Accurate where the gaps :math:`|\lambda_i - \lambda_j|` are resolved (well above
    :math:`\epsilon\|A\|`); below that κ is as uncertain as the eigenvalues themselves.

    Parameters
    ----------
    A : array_like, real, shape (..., n, n)
    lam : array_like, complex, shape (..., n)
        All eigenvalues of each matrix (e.g. from :func:`eigvals_real_batch`).

    Returns
    -------
    kappa : numpy.ndarray, float64, shape (..., n), each >= 1 up to rounding
    """
    A, batch = _as_stack(A)
    N, n = A.shape[0], A.shape[-1]
    lam = np.ascontiguousarray(np.asarray(lam, dtype=np.complex128).reshape(-1, n))
    if lam.shape[0] != N:
        raise ValueError(f"lam must have shape {batch + (n,)}; got {lam.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(lam))):
        raise ValueError("A and lam must be finite")
    kappa = np.empty((N, n))
    if N:
        k = _compiled()
        (k["cond_parallel"] if _parallel(N, parallel) else k["cond_serial"])(A, lam, kappa)
    return kappa.reshape(batch + (n,))


def eig_real_batch_with_bound(A, *, parallel=None):
    r"""Eigenvalues and their condition numbers, for the error bound
    :math:`b_i \approx \kappa_i\,\eta` (:mod:`oddbands.accuracy`).

    Parameters
    ----------
    A : array_like, real, shape (..., n, n)

    Returns
    -------
    lam : numpy.ndarray, complex128, shape (..., n)
        As :func:`eigvals_real_batch`.
    kappa : numpy.ndarray, float64, shape (..., n)
        As :func:`condition_batch`, in the order of ``lam``.
    """
    lam = eigvals_real_batch(A, parallel=parallel)
    return lam, condition_batch(A, lam, parallel=parallel)
