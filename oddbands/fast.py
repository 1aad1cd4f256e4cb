r"""Fast paths for sweeps, each tied to the symbolic D(q) by tests.

* **2x2 (one site per cell)**: eigenvalues in closed form from the symbolic trace T,
  determinant Δ and stable discriminant :math:`(D_{00} - D_{11})^2 + 4D_{01}D_{10}`,
  lambdified together (common subexpressions shared), with the stable quadratic formula
  :math:`\lambda_1 = T/2 + s\sqrt{\mathrm{Disc}}/2` (s chosen so there is no
  cancellation), :math:`\lambda_2 = \Delta/\lambda_1`. No (N, 2, 2) stack is built.
* **n x n with inversion symmetry**: D in the site gauge obeys
  :math:`D(\mathbf q)^* = P D(\mathbf q) P` for the site permutation P of the inversion,
  so :math:`S = (1 + iP)/\sqrt2` makes :math:`D_r = S^{-1}DS` real (:math:`S^*S^{-1} =
  -iP`). Real eigen-solves (LAPACK ``dgeev``) are several times cheaper than complex ones,
  and real conjugate pairs come out exactly conjugate.

Both keep the sort order of ``conventions`` item 5.
"""
from __future__ import annotations

from functools import lru_cache
from itertools import permutations

import numpy as np
import sympy as sp

from . import conventions
from .lattice import Lattice
from .numeric import numeric_dynamical_matrix
from .symbolic import dynamical_matrix, parameter_symbol, qx, qy

__all__ = ["closed_form_2x2", "eigenvalues_2x2", "inversion_permutation", "real_form", "numeric_real_form",
           "kernel_source", "HAVE_NUMBA"]

try:  # optional: a fused compiled kernel; the numpy path below is the fallback
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None
    HAVE_NUMBA = False

#: Points per block of the numpy path: keeps its temporaries in cache.
BLOCK = 1 << 13


def _args(lattice):
    return (qx, qy, *(parameter_symbol(p) for p in lattice.parameters))


@lru_cache(maxsize=None)
def closed_form_2x2(lattice: Lattice):
    """Lambdified ``(T, Disc, Det)`` of a one-site lattice's D(q), broadcasting.

    Returns a callable ``f(qx, qy, *params) -> (T, Disc, Det)`` (arguments sorted as in
    :func:`oddbands.numeric_dynamical_matrix`) and the three sympy expressions.
    """
    D = dynamical_matrix(lattice)
    if D.shape != (2, 2):
        raise ValueError(f"closed_form_2x2 needs a one-site lattice; {lattice.name!r} has {lattice.n_sites}")
    exprs = [D[0, 0] + D[1, 1], (D[0, 0] - D[1, 1]) ** 2 + 4 * D[0, 1] * D[1, 0],
             D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0]]
    func = sp.lambdify(_args(lattice), exprs, modules="numpy", cse=True)
    return func, exprs


def _roots_numpy(T, disc, det):
    """Band-sorted roots of λ² - Tλ + det with real T, disc = T² - 4det (computed stably)."""
    out = np.empty(T.shape + (2,), dtype=complex)
    real = disc >= 0
    r = np.sqrt(np.abs(disc))
    # real pair: λ1 = (T + sign(T) r)/2 adds magnitudes; λ2 = det/λ1 (no cancellation)
    big = 0.5 * (T + np.copysign(r, T))
    with np.errstate(invalid="ignore", divide="ignore"):
        small = np.where(big != 0, det / np.where(big != 0, big, 1.0), 0.5 * (T - np.copysign(r, T)))
    lo, hi = np.minimum(big, small), np.maximum(big, small)
    # complex pair: T/2 ∓ i r/2, exactly conjugate, ordered by Im λ (conventions item 5)
    out.real[..., 0] = np.where(real, lo, 0.5 * T)
    out.real[..., 1] = np.where(real, hi, 0.5 * T)
    out.imag[..., 0] = np.where(real, 0.0, -0.5 * r)
    out.imag[..., 1] = np.where(real, 0.0, 0.5 * r)
    return out


def eigenvalues_2x2(lattice: Lattice, q, params, *, use_numba=None):
    """Eigenvalues (..., 2), band-sorted, of a one-site lattice without forming D.

    ``q`` (..., 2) float array; ``params`` {name: array broadcastable to q[..., 0]}.
    One-site D(q) is real, so T, Disc and Det are real. ``use_numba`` (default: when
    available) runs the fused compiled kernel of :func:`kernel_source`; otherwise numpy in
    cache-sized blocks.
    """
    names = lattice.parameters
    shape = np.broadcast_shapes(q.shape[:-1], *(np.shape(params[p]) for p in names))
    # views, not copies: a 1e7-point sweep must not duplicate its wavevectors
    qb = np.broadcast_to(q, shape + (2,)).reshape(-1, 2)
    pb = [np.broadcast_to(np.asarray(params[p], float), shape).reshape(-1) for p in names]
    n = qb.shape[0]
    out = np.empty((n, 2), dtype=complex)
    if (HAVE_NUMBA if use_numba is None else use_numba) and n:
        _kernel(lattice)(qb[:, 0], qb[:, 1], *pb, out)
        return out.reshape(shape + (2,))
    func, _ = closed_form_2x2(lattice)
    for start in range(0, n, BLOCK):
        sl = slice(start, start + BLOCK)
        T, disc, det = func(qb[sl, 0], qb[sl, 1], *(p[sl] for p in pb))
        m = qb[sl].shape[0]
        out[sl] = _roots_numpy(*(np.broadcast_to(np.asarray(x, float), (m,)) for x in (T, disc, det)))
    return out.reshape(shape + (2,))


def kernel_source(lattice: Lattice):
    """Python source of the fused 2x2 kernel (scalar maths per q-point; compiled by numba).

    Generated from the sympy trace, discriminant and determinant after common
    subexpression elimination. Every symbol is renamed (``_qx``, ``_qy``, ``_p0``…) so
    no user-supplied name reaches the code; only sympy-printed numbers and ``math``.
    """
    from sympy.printing.pycode import PythonCodePrinter

    _, exprs = closed_form_2x2(lattice)
    names = lattice.parameters
    rename = {qx: sp.Symbol("_qx"), qy: sp.Symbol("_qy"),
              **{parameter_symbol(p): sp.Symbol(f"_p{i}") for i, p in enumerate(names)}}
    exprs = [e.xreplace(rename) for e in exprs]
    reps, (T, disc, det) = sp.cse(exprs, symbols=sp.numbered_symbols("_c"))
    pr = PythonCodePrinter({"standard": "python3"})
    args = ", ".join(["QX", "QY", *(f"P{i}" for i in range(len(names))), "OUT"])
    lines = [f"def kernel({args}):", "    for i in prange(QX.shape[0]):",
             "        _qx = QX[i]", "        _qy = QY[i]"]
    lines += [f"        _p{i} = P{i}[i]" for i in range(len(names))]
    lines += [f"        {pr.doprint(sym)} = {pr.doprint(val)}" for sym, val in reps]
    lines += [f"        T = {pr.doprint(T)}", f"        disc = {pr.doprint(disc)}", f"        det = {pr.doprint(det)}",
              "        if disc >= 0.0:",
              "            r = math.sqrt(disc)",
              "            big = 0.5 * (T + math.copysign(r, T))",
              "            small = det / big if big != 0.0 else 0.5 * (T - math.copysign(r, T))",
              "            OUT[i, 0] = min(big, small)",
              "            OUT[i, 1] = max(big, small)",
              "        else:",
              "            r = 0.5 * math.sqrt(-disc)",
              "            OUT[i, 0] = complex(0.5 * T, -r)",
              "            OUT[i, 1] = complex(0.5 * T, r)"]
    return "\n".join(lines) + "\n"


@lru_cache(maxsize=None)
def _kernel(lattice: Lattice):
    import math

    namespace = {"math": math, "prange": numba.prange}
    exec(compile(kernel_source(lattice), f"<oddbands kernel {lattice.name}>", "exec"), namespace)  # noqa: S102
    return numba.njit(parallel=True, fastmath=False, cache=False)(namespace["kernel"])


@lru_cache(maxsize=None)
def inversion_permutation(lattice: Lattice):
    """The site permutation P with ``D_site(q)* = P D_site(q) P`` for all q and parameters,
    or None (checked numerically at random q and parameters, to round-off)."""
    n = lattice.n_sites
    if n > 6:
        return None
    f = numeric_dynamical_matrix(lattice, "site")
    rng = np.random.default_rng(0)
    samples = []
    for _ in range(3):
        q = rng.uniform(-4, 4, 2)
        p = {name: rng.uniform(0.3, 1.7) for name in lattice.parameters}
        samples.append(f(q, **p))
    for perm in permutations(range(n)):
        P = np.kron(np.eye(n)[list(perm)], np.eye(2))
        if all(np.allclose(np.conj(D), P @ D @ P, atol=1e-12 * np.abs(D).max()) for D in samples):
            return perm
    return None


@lru_cache(maxsize=None)
def real_form(lattice: Lattice):
    r"""Real sympy matrix :math:`D_r = S^{-1}D_{\rm site}S`, :math:`S = (1 + iP)/\sqrt2`, and S.

    Raises ValueError when the lattice has no inversion permutation.
    """
    perm = inversion_permutation(lattice)
    if perm is None:
        raise ValueError(f"lattice {lattice.name!r} has no inversion symmetry: no real form of D(q)")
    n = lattice.n_sites
    P = sp.kronecker_product(sp.Matrix(n, n, lambda i, j: 1 if perm[i] == j else 0), sp.eye(2))
    S = (sp.eye(2 * n) + sp.I * P) / sp.sqrt(2)
    Sinv = (sp.eye(2 * n) - sp.I * P) / sp.sqrt(2)  # P² = 1
    D = dynamical_matrix(lattice, "site")
    Dr = (Sinv * D * S).applyfunc(lambda e: sp.simplify(sp.re(sp.expand(e, complex=True))))
    return Dr, S


@lru_cache(maxsize=None)
def numeric_real_form(lattice: Lattice):
    """Lambdified real form: ``f(qx, qy, *params) -> list of entries`` and the numeric S."""
    Dr, S = real_form(lattice)
    func = sp.lambdify(_args(lattice), list(Dr), modules="numpy", cse=True)
    return func, np.array(S.evalf(), dtype=complex)


def real_matrices(lattice: Lattice, q, params):
    """The real form D_r at q (N, 2) as a float array (N, m, m)."""
    func, _ = numeric_real_form(lattice)
    m = lattice.dim
    entries = func(q[..., 0], q[..., 1], *(params[p] for p in lattice.parameters))
    out = np.empty(q.shape[:-1] + (m, m))
    for (i, j), e in zip(np.ndindex(m, m), entries):
        out[..., i, j] = e
    return out
