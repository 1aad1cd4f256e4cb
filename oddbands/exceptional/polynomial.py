r"""The characteristic polynomial's case and the stable discriminant of D(q).

:func:`real_characteristic_polynomial` decides once per lattice whether
:math:`\det(\lambda - D(\mathbf q))` is real (EPs of codimension 1) or complex
(codimension 2). The discriminant :math:`\prod_{i<j}(\lambda_i - \lambda_j)^2` is never
formed from the ill-conditioned eigenvalues near an EP: for 2x2 it is
:math:`(D_{00} - D_{11})^2 + 4D_{01}D_{10}` from the entries, for n x n the coalescing
pair's factor is the 2x2 discriminant of the compression onto the pair's invariant
subspace (:func:`pair_discriminant`; the package docstring gives the error argument).
"""
from __future__ import annotations

from itertools import permutations

import numpy as np
import sympy as sp
import xarray as xr

from .._cache import cached
from ..lattice import Lattice
from ..numeric import as_wavevectors, numeric_dynamical_matrix
from ..symbolic import dynamical_matrix, qx, qy


# -- which case a lattice is in --------------------------------------------------------
def _bond_keys(lattice, perm=None, flip=False):
    """Orientation-free multiset of bonds (sites, rounded vector, constants), optionally with
    the sites permuted and the vectors reversed."""
    L = max(np.hypot(*[float(c) for c in lattice.bond_vector(b)]) for b in lattice.bonds)
    keys = []
    for b in lattice.bonds:
        t, h = lattice.site_index(b.tail), lattice.site_index(b.head)
        d = np.array([float(c) for c in lattice.bond_vector(b)])
        if perm is not None:
            t, h = perm[t], perm[h]
        if flip:
            d = -d
        fwd = (t, h, tuple(np.round(d / L, 10) + 0.0))
        rev = (h, t, tuple(np.round(-d / L, 10) + 0.0))
        keys.append((min(fwd, rev), b.k, b.ko))
    return sorted(keys)


@cached(maxsize=256)
def real_characteristic_polynomial(lattice: Lattice) -> bool:
    r"""Whether :math:`\det(\lambda - D(\mathbf q))` has real coefficients for every real
    wavevector and every set of real constants.

    Criterion. The real-space force constants are real, so :math:`D(-\mathbf q) =
    \overline{D(\mathbf q)}` and the coefficients obey :math:`c_k(-\mathbf q) =
    \overline{c_k(\mathbf q)}`: they are real for all q if and only if the characteristic
    polynomial is even in q, :math:`p(\lambda; \mathbf q) = p(\lambda; -\mathbf q)`.

    Decision, made once per lattice:

    1. *Sufficient (exact)*: a permutation π of the sites that maps the bond list onto
       itself with every bond vector reversed, :math:`(t, h, \mathbf d, k, k^o) \mapsto
       (\pi t, \pi h, -\mathbf d, k, k^o)` (orientation-free; an inversion, which in 2D is
       a proper rotation by π and so keeps :math:`k^o`). Then, in the site gauge
       :math:`D = \sum_b P_b^\dagger K_b P_b` with :math:`P_b = e^{i\mathbf q\cdot\mathbf
       d_b}E_h - E_t`, so :math:`D(-\mathbf q) = \Pi D(\mathbf q)\Pi^T` with
       :math:`\Pi = \pi\otimes 1_2`: similar matrices, the same polynomial. Every
       one-site lattice passes with π = 1 (each bond is its own reverse), so its D is real.
    2. *Otherwise*, the coefficients are evaluated in 50-digit arithmetic (mpmath) at three
       random wavevectors and constants. A non-zero imaginary part (above 1e-30 of the
       coefficient's scale) is a witness, hence a proof, that the polynomial is complex;
       the imaginary parts being trigonometric polynomials, vanishing at random points
       means vanishing identically (with probability one).

    Returns
    -------
    bool
    """
    n = lattice.n_sites
    target = _bond_keys(lattice)
    if n <= 7:
        for perm in permutations(range(n)):
            if _bond_keys(lattice, perm, flip=True) == target:
                return True
    return not _complex_witness(lattice)


def _complex_witness(lattice):
    import mpmath

    D = dynamical_matrix(lattice, "site")
    rng = np.random.default_rng(2024)
    syms = [sp.Symbol(p, real=True) for p in lattice.parameters]
    with mpmath.workdps(50):
        for _ in range(3):
            subs = {qx: sp.Rational(int(rng.integers(1, 97)), int(rng.integers(7, 53))),
                    qy: sp.Rational(int(rng.integers(1, 97)), int(rng.integers(7, 53))),
                    **{s_: sp.Rational(int(rng.integers(1, 97)), int(rng.integers(7, 53))) for s_ in syms}}
            M = mpmath.matrix([[mpmath.mpc(complex(0)) + mpmath.mpmathify(sp.N(e.xreplace(subs), 60))
                                for e in D.row(i)] for i in range(D.rows)])
            ev = mpmath.eig(M, left=False, right=False)
            c = [mpmath.mpc(1)]
            for e in ev:  # prod (x - e): coefficients by repeated multiplication
                c = [a - e * b for a, b in zip(c + [0], [0] + c)]
            scale = max(abs(x) for x in c)
            if max(abs(x.imag) for x in c) > mpmath.mpf(10) ** -30 * scale:
                return True
    return False


# -- the discriminant ------------------------------------------------------------------
def _disc2(M):
    """Stable discriminant of 2x2 matrices (..., 2, 2): (a - d)² + 4 b c."""
    return (M[..., 0, 0] - M[..., 1, 1]) ** 2 + 4 * M[..., 0, 1] * M[..., 1, 0]


def discriminant(lattice: Lattice):
    r"""Symbolic discriminant of the characteristic polynomial of D(q).

    2x2: :math:`(D_{00} - D_{11})^2 + 4D_{01}D_{10}`. n x n: the generic discriminant of a
    degree-2n polynomial evaluated on the coefficients of ``D.charpoly`` (exact, but slow to
    build for n >= 3 sites and, evaluated in floating point, cancelling: use
    :func:`discriminant_values` for numbers).
    """
    D = dynamical_matrix(lattice)
    if D.shape == (2, 2):
        return sp.expand(_disc2(np.array(D.tolist(), dtype=object)))
    x = sp.Symbol("lambda_")
    coeffs = D.charpoly(x).all_coeffs()
    a = sp.symbols(f"a0:{len(coeffs)}")
    generic = sp.discriminant(sum(a[i] * x ** (len(coeffs) - 1 - i) for i in range(len(coeffs))), x)
    return generic.subs(dict(zip(a, coeffs)), simultaneous=True)


def pair_discriminant(D):
    """The coalescing pair of one matrix and its stable discriminant factor.

    Parameters
    ----------
    D : numpy.ndarray, shape (m, m)

    Returns
    -------
    dict
        ``pair`` (indices into ``lam``), ``lam`` (eigenvalues, unsorted), ``disc`` (the
        pair's factor (λ_i - λ_j)², stably), ``block`` (the 2x2 compression on the pair's
        invariant subspace), ``full`` (the whole discriminant, stably).
    """
    D = np.asarray(D)
    lam = np.linalg.eigvals(D).astype(complex)
    if D.shape == (2, 2):
        d = complex(_disc2(D))
        return {"pair": (0, 1), "lam": lam, "disc": d, "block": D.astype(complex), "full": d}
    m = len(lam)
    gaps = np.abs(lam[:, None] - lam[None, :]) + np.diag(np.full(m, np.inf))
    i, j = (int(k) for k in np.unravel_index(np.argmin(gaps), gaps.shape))
    block = _pair_block(D, lam, i, j)
    disc = complex(_disc2(block)) if block is not None else complex((lam[i] - lam[j]) ** 2)
    full = disc
    for a in range(m):
        for b in range(a + 1, m):
            if {a, b} != {i, j}:
                full *= (lam[a] - lam[b]) ** 2
    return {"pair": (i, j), "lam": lam, "disc": disc, "block": block, "full": complex(full)}


def discriminant_values(lattice: Lattice, q, **params):
    """Stable discriminant of D at wavevectors ``q`` (..., 2) and parameter values.

    Returns a complex ``xarray.DataArray`` over the broadcast shape (dims ``q`` or
    ``q1, q2, …`` as in :func:`oddbands.spectrum`): the whole discriminant ``Π(λi - λj)²``,
    the coalescing pair's factor stably (absolute error O(ε‖D‖²) even at an EP; see
    :func:`pair_discriminants`).
    """
    f = numeric_dynamical_matrix(lattice)
    D = f(as_wavevectors(q), **params)
    if lattice.dim == 2:
        d = _disc2(D)
    else:
        d = pair_discriminants(D.reshape(-1, lattice.dim, lattice.dim)).reshape(D.shape[:-2])
    return xr.DataArray(d, dims=_dims(d.ndim), name="discriminant")


def pair_discriminants(D):
    r"""The whole stable discriminant of matrices D (N, m, m), batched: what
    :func:`pair_discriminant`'s ``full`` is per matrix, in a few batched LAPACK calls.

    Per matrix: eigenvalues (one batched ``eigvals``, the same LAPACK call per matrix as
    :func:`pair_discriminant`), the closest pair (i, j) chosen as there, and its factor as
    the 2x2 discriminant of the compression :math:`B = Q_2^\dagger D Q_2` onto the pair's
    invariant subspace. Here that subspace is the range of
    :math:`M = \prod_{k\ne i,j}(D - \lambda_k)` (which annihilates the other eigenvectors
    and maps the pair's subspace onto itself), :math:`Q_2` its two leading left singular
    vectors (a batched SVD) instead of ordered Schur vectors. The others' eigenvalues are
    well conditioned (separated), so M's range is the subspace to O(ε) relative to its gap
    :math:`\sigma_2(M)/\sigma_3(M)`, B is D's compression to O(ε‖D‖) and the factor has
    the same O(ε‖D‖²) absolute error as the Schur route. Matrices whose pair is not
    separated from the rest (the per-matrix route's own test) or whose M shows no clear rank
    2 (:math:`\sigma_3 > 10^{-6}\sigma_2`) go through :func:`pair_discriminant` itself.
    The other factors multiply in the per-matrix order.

    Parameters
    ----------
    D : numpy.ndarray, shape (N, m, m), m >= 2

    Returns
    -------
    numpy.ndarray, complex, shape (N,)
    """
    D = np.asarray(D)
    n, m = len(D), D.shape[-1]
    if m == 2:
        return _disc2(D).astype(complex)
    lam = np.linalg.eigvals(D).astype(complex)
    gaps = np.abs(lam[:, :, None] - lam[:, None, :]) + np.diag(np.full(m, np.inf))
    i, j = np.unravel_index(np.argmin(gaps.reshape(n, -1), axis=-1), (m, m))
    rows = np.arange(n)
    li, lj = lam[rows, i], lam[rows, j]
    k = np.arange(m)
    rest = np.sort(np.where((k == i[:, None]) | (k == j[:, None]), m, k), axis=-1)[:, :m - 2]
    others = np.take_along_axis(lam, rest, -1)
    centre, half = 0.5 * (li + lj), 0.5 * np.abs(li - lj)
    with np.errstate(invalid="ignore"):
        ok = half + 0.5 * (np.abs(others - centre[:, None]).min(-1) - half) > half
    M = np.broadcast_to(np.eye(m, dtype=complex), D.shape).copy()
    for c in range(m - 2):  # Π (D - λ_k), k over the others
        M = M @ (D - others[:, c, None, None] * np.eye(m))
    Dc = D.astype(complex)
    with np.errstate(invalid="ignore", over="ignore"):
        U, s, _ = np.linalg.svd(np.where(ok[:, None, None], M, np.eye(m)))
    ok &= s[:, 2] <= 1e-6 * s[:, 1]
    Q2 = U[:, :, :2]
    full = _disc2(np.conj(np.swapaxes(Q2, -1, -2)) @ Dc @ Q2)
    for a in range(m):
        for b in range(a + 1, m):
            pair = ((i == a) & (j == b)) | ((i == b) & (j == a))
            full = np.where(pair, full, full * (lam[:, a] - lam[:, b]) ** 2)
    for r in np.flatnonzero(~ok):  # not separated or no clear rank 2: the per-matrix route
        full[r] = pair_discriminant(D[r])["full"]
    return full


def _dims(ndim):
    return () if ndim == 0 else ("q",) if ndim == 1 else tuple(f"q{i + 1}" for i in range(ndim))


def _wave_indicator_from_eigs(lam):
    """min over real-part-adjacent pairs of Re (λ_i - λ_j)²: < 0 iff a complex pair exists."""
    lam = np.asarray(lam)
    order = np.argsort(lam.real, axis=-1, kind="stable")
    s = np.take_along_axis(lam, order, axis=-1)
    return np.min(((s[..., 1:] - s[..., :-1]) ** 2).real, axis=-1)


def _indicator(lattice, q, params):
    """A real function of (q, params) whose sign marks waves (< 0); stable for 2x2.

    ``params`` must be validated already (at the public entry): for 2x2 the compiled
    entries of D are called directly and the discriminant formed from them, without the
    (N, 2, 2) complex array (this is the inner loop of the zone and threshold scans)."""
    f = numeric_dynamical_matrix(lattice)
    raw = getattr(f, "_func", None)
    if lattice.dim == 2 and raw is not None:
        q = np.asarray(q, float)
        values = [np.asarray(params[p], float) for p in lattice.parameters]
        entries = raw(q[..., 0], q[..., 1], *values)
        if isinstance(entries, (list, tuple)) and len(entries) == 4:  # row-major D00, D01, D10, D11
            a, b, c, d = entries
            shape = np.broadcast_shapes(q.shape[:-1], *(np.shape(v) for v in values))
            return np.broadcast_to(((a - d) ** 2 + 4 * b * c).real, shape)
    D = compiled_matrices(lattice, q, params)
    if lattice.dim == 2:
        return _disc2(D).real
    return _wave_indicator_from_eigs(np.linalg.eigvals(D))


def compiled_matrices(lattice, q, params):
    """D at wavevectors q (..., 2) and parameters (arrays that broadcast with q[..., 0])
    validated at the entry: :func:`oddbands.numeric.numeric_dynamical_matrix`'s compiled
    entries called directly (the inner loops of the searches call this thousands of times;
    the public call would validate the same numbers each time)."""
    f = numeric_dynamical_matrix(lattice)
    raw = getattr(f, "_func", None)
    m = lattice.dim
    if raw is not None:
        q = np.asarray(q, float)
        values = [np.asarray(params[p], float) for p in lattice.parameters]
        if q.shape == (2,) and all(v.ndim == 0 for v in values):
            # one point (the Newton steps and certificates of the 2-D search: thousands of
            # calls): the entries from numpy scalars, not 0-d arrays (190 -> 120 µs for
            # the generic 4x4), the same scalar ufunc loops (bitwise the 0-d route; tested)
            entries = raw(float(q[0]), float(q[1]), *(float(v) for v in values))
            if isinstance(entries, (list, tuple)) and len(entries) == m * m:
                return np.array(entries, dtype=complex).reshape(m, m)
        entries = raw(q[..., 0], q[..., 1], *values)
        if isinstance(entries, (list, tuple)) and len(entries) == m * m:
            shape = np.broadcast_shapes(q.shape[:-1], *(np.shape(v) for v in values))
            out = np.empty(shape + (m, m), dtype=complex)
            for k, e in enumerate(entries):
                out[..., k // m, k % m] = e  # constant entries broadcast
            return out
    return f(q, **params)


def _pair_block(M, lam, i, j):
    """2x2 compression of M onto the invariant subspace of its eigenvalues i, j (ordered
    Schur), or None where that pair is not separated from the rest."""
    m = len(lam)
    if m == 2:
        return np.asarray(M, complex)
    centre = 0.5 * (lam[i] + lam[j])
    half = 0.5 * abs(lam[i] - lam[j])
    others = [abs(lam[k] - centre) for k in range(m) if k not in (i, j)]
    radius = half + 0.5 * (min(others) - half)
    if not radius > half:  # not separated from the rest (a NaN too)
        return None
    _, Z, sdim = _sorted_schur(np.asarray(M, complex), lambda z: abs(z - centre) <= radius)
    if sdim != 2:
        return None
    Q2 = Z[:, :2]
    return Q2.conj().T @ M @ Q2


def _sorted_schur(a, select):
    """``scipy.linalg.schur(a, output="complex", sort=select)`` for a complex square array:
    the same LAPACK ``zgees`` call with the same workspace (its size queried once per order
    and kept), without the wrapper's per-call checks and second (workspace) ``zgees`` call,
    which were half of the cost on 4x4 (the 2-D EP search calls this thousands of times)."""
    from scipy import linalg  # here, not at import: scipy.linalg costs ~0.4 s to load

    n = a.shape[0]
    gees, = linalg.get_lapack_funcs(("gees",), (a,))
    t, sdim, _, z, _, info = gees(select, a, lwork=_gees_lwork(a.dtype.char, n), overwrite_a=False, sort_t=1)
    if info == n + 1:
        raise linalg.LinAlgError("Eigenvalues could not be separated for reordering.")
    if info == n + 2:
        raise linalg.LinAlgError("Leading eigenvalues do not satisfy sort condition.")
    if info != 0:
        raise linalg.LinAlgError(f"Schur form not found (zgees info {info}).")
    return t, z, sdim


@cached(maxsize=16)
def _gees_lwork(typecode, n):
    """zgees's optimal workspace for order n (LAPACK's query; it depends on n only)."""
    from scipy import linalg

    gees, = linalg.get_lapack_funcs(("gees",), (np.zeros((n, n), typecode),))
    return int(gees(lambda x: None, np.zeros((n, n), typecode), lwork=-1)[-2][0].real)
