r"""Exceptional points: discriminants, classification, location, thresholds and charge.

The discriminant of the characteristic polynomial of D(q),
:math:`\mathrm{Disc} = \prod_{i<j}(\lambda_i - \lambda_j)^2`, vanishes where two
eigenvalues coalesce. For a real characteristic polynomial (every library lattice: single
sites give a real D(q), the others are inversion symmetric;
:func:`real_characteristic_polynomial` decides it per lattice) it is real, EPs have
codimension 1, and a coalescing pair is a complex pair (waves) where its factor is negative
and a real pair (overdamped) where it is positive. For a complex one (a lattice without
inversion symmetry) Disc is complex, EPs have codimension 2 (points in a plane, with a
charge), and :func:`find_exceptional_points` searches two coordinates.

Near an exceptional point (EP) the eigenvalues themselves are ill-conditioned (errors
:math:`\sim\sqrt{\epsilon}\|D\|`), so the discriminant is never formed from them naively:

* 2x2: :math:`(D_{00} - D_{11})^2 + 4D_{01}D_{10}` straight from the entries (not
  :math:`\mathrm{tr}^2 - 4\det`, which cancels), with the stable sin² entries of D.
* n x n: the coalescing pair's factor is the 2x2 discriminant of the compression
  :math:`B = Q_2^\dagger D Q_2` onto the pair's invariant subspace (ordered Schur
  vectors). That subspace is well conditioned even at the EP, so the factor has absolute
  error :math:`O(\epsilon\|D\|^2)`; the other factors are differences of well-separated
  eigenvalues.

Point classes (``KINDS``): overdamped (real, distinct), waves (a complex pair),
exceptional (a coalescent, non-diagonalisable pair), diabolic (coalescent and
diagonalisable, e.g. Γ, or the triangular K point at k^o = 0), unstable (Re λ < 0).
"""
from __future__ import annotations

import json
from functools import lru_cache

import numpy as np
import sympy as sp
import xarray as xr
from scipy import linalg, optimize

from . import conventions
from .bz import bz_grid, bz_path, fold, reciprocal_vectors
from .lattice import Lattice
from ._scale import scale_free
from .numeric import ParameterError, as_wavevectors, bracket_numbers, check_parameters, numeric_dynamical_matrix
from .symbolic import dynamical_matrix, qx, qy

__all__ = [
    "real_characteristic_polynomial", "KINDS", "discriminant", "discriminant_values", "pair_discriminant", "classify",
    "find_exceptional_points", "CodimensionWarning", "ep_signatures", "critical_ratio", "wave_region", "wave_fraction", "ConvergenceWarning",
    "ep_contour", "discriminant_winding", "ep_charge",
]

#: Classification codes, in order of priority (a point gets the highest that applies).
KINDS = {0: "overdamped", 1: "waves", 2: "exceptional", 3: "diabolic", 4: "unstable"}
_PRIORITY = [4, 2, 3, 1, 0]

#: Below this fraction of the indicator's scale a threshold search calls r_c zero.
COALESCE_RTOL = 1e-12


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


@lru_cache(maxsize=None)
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
    from itertools import permutations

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
    if D.shape == (2, 2):
        lam = np.linalg.eigvals(D).astype(complex)
        d = complex(_disc2(D))
        return {"pair": (0, 1), "lam": lam, "disc": d, "block": D.astype(complex), "full": d}
    lam = np.linalg.eigvals(D).astype(complex)
    m = len(lam)
    gaps = np.abs(lam[:, None] - lam[None, :]) + np.diag(np.full(m, np.inf))
    i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
    centre = 0.5 * (lam[i] + lam[j])
    half = 0.5 * abs(lam[i] - lam[j])
    others = [abs(lam[k] - centre) for k in range(m) if k not in (i, j)]
    radius = half + 0.5 * (min(others) - half) if others else np.inf
    disc = (lam[i] - lam[j]) ** 2
    block = None
    if radius > half:
        T, Z, sdim = linalg.schur(D.astype(complex), output="complex",
                                  sort=lambda z: abs(z - centre) <= radius)
        if sdim == 2:
            Q2 = Z[:, :2]
            block = Q2.conj().T @ D @ Q2
            disc = complex(_disc2(block))
    full = disc
    for a in range(m):
        for b in range(a + 1, m):
            if {a, b} != {i, j}:
                full *= (lam[a] - lam[b]) ** 2
    return {"pair": (int(i), int(j)), "lam": lam, "disc": complex(disc), "block": block, "full": complex(full)}


def discriminant_values(lattice: Lattice, q, **params):
    """Stable discriminant of D at wavevectors ``q`` (..., 2) and parameter values.

    Returns a complex ``xarray.DataArray`` over the broadcast shape (dims ``q`` or
    ``q1, q2, …`` as in :func:`oddbands.spectrum`): the whole discriminant ``Π(λi - λj)²``.
    """
    f = numeric_dynamical_matrix(lattice)
    D = f(as_wavevectors(q), **params)
    if lattice.dim == 2:
        d = _disc2(D)
    else:
        flat = D.reshape(-1, lattice.dim, lattice.dim)
        d = np.array([pair_discriminant(M)["full"] for M in flat]).reshape(D.shape[:-2])
    return xr.DataArray(d, dims=_dims(d.ndim), name="discriminant")


def _dims(ndim):
    return () if ndim == 0 else ("q",) if ndim == 1 else tuple(f"q{i + 1}" for i in range(ndim))


# -- classification --------------------------------------------------------------------
def _reference_scale(lattice, params):
    """‖D‖ at a generic wavevector: the scale against which "D ≈ 0" is judged (at Γ and its
    images D vanishes only to round-off, ~1e-32, which must not set the tolerances)."""
    b = reciprocal_vectors(lattice)
    return float(np.abs(numeric_dynamical_matrix(lattice)(0.31 * b[0] + 0.17 * b[1], **params)).max())


def _matrix_bounds(D, lam, eta=None):
    """Error bounds of the eigenvalues ``lam`` of one bare matrix (no lattice known):
    backward error 4mε‖D‖_F and κ from the left and right vectors
    (:func:`oddbands.accuracy.error_bound` documents the formula)."""
    from .accuracy import _general_bound

    m = D.shape[-1]
    if eta is None:
        eta = 4 * m * np.finfo(float).eps * np.linalg.norm(D)
    return _general_bound(D[None], lam[None], np.full((1, 1), eta))[0]


def _judge(lam, bound, block_of):
    r"""Kind code and flags from eigenvalues, their error bounds and the closest pair's block.

    Every verdict is judged against the error bound (pair-relative, not against max|λ|):

    * the closest pair (i, j) is *coalescent* when its splitting is within the error,
      :math:`|\lambda_i - \lambda_j| \le b_i + b_j`; then *diabolic* when its 2x2
      compression B is :math:`\mu 1` within the error,
      :math:`\|B - \mu 1\|_F \le 4(b_i + b_j)` (at an EP it is the coupling t, far above
      the :math:`\sqrt{t\eta}` error), else *exceptional*;
    * *unstable* when some :math:`\mathrm{Re}\,\lambda < -b`; *marginal* when not unstable
      and some :math:`\mathrm{Re}\,\lambda \le b` (neutral within the error: zero modes,
      purely odd lattices);
    * *waves* when some :math:`|\mathrm{Im}\,\lambda| > b`.
    """
    m = len(lam)
    gaps = np.abs(lam[:, None] - lam[None, :]) + np.diag(np.full(m, np.inf))
    i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
    tol = bound[i] + bound[j]
    coalescent = bool(abs(lam[i] - lam[j]) <= tol)
    diag = False
    if coalescent:
        B = block_of(int(i), int(j))
        if B is not None:
            mu = 0.5 * np.trace(B)
            diag = bool(np.linalg.norm(B - mu * np.eye(2)) <= 4 * tol)
    flags = {"unstable": bool(np.any(lam.real < -bound)),
             "exceptional": coalescent and not diag, "diabolic": coalescent and diag,
             "waves": bool(np.any(np.abs(lam.imag) > bound))}
    flags["marginal"] = (not flags["unstable"]) and bool(np.any(lam.real <= bound))
    code = 0
    for c in _PRIORITY:
        if c == 0 or flags.get(KINDS[c], False):
            code = c
            break
    return code, flags, (int(i), int(j))


def _classify_matrix(D, ref=0.0):
    """Kind code, flags and pair diagnostics of one bare matrix (see :func:`_judge`)."""
    info = pair_discriminant(D)
    lam = info["lam"]
    eta = 4 * D.shape[-1] * np.finfo(float).eps * max(np.linalg.norm(D), ref)
    bound = _matrix_bounds(np.asarray(D, complex), lam, eta)

    def block_of(i, j):
        if {i, j} == set(info["pair"]):
            return info["block"]
        return _pair_block(D, lam, i, j)

    code, flags, _ = _judge(lam, bound, block_of)
    return code, flags, info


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
    if radius <= half:
        return None
    T, Z, sdim = linalg.schur(np.asarray(M, complex), output="complex", sort=lambda z: abs(z - centre) <= radius)
    if sdim != 2:
        return None
    Q2 = Z[:, :2]
    return Q2.conj().T @ M @ Q2


@scale_free({"pair_discriminant": 2, "splitting": 1, "splitting_error": 1})
def classify(lattice: Lattice, q, *, mass=None, **params):
    """Classify wavevectors as overdamped, waves, exceptional, diabolic or unstable.

    Eigenvalues and their error bounds come from :func:`oddbands.spectrum` (so the slow
    modes near Γ are the refined ones), and every verdict is judged against those bounds
    (:func:`_judge`): a pair is coalescent when its splitting is below its own error, not
    below a fraction of the largest eigenvalue, so the slow pair near Γ (splitting
    O(q²)) is judged on its own scale.

    With ``mass`` (and optionally ``gamma``) the inertial problem is classified instead:
    :func:`oddbands.inertia.inertial_classify`.

    Parameters
    ----------
    lattice : Lattice
    q : array_like (..., 2)
    **params : float
        Scalar parameter values.

    Returns
    -------
    xarray.Dataset
        ``kind`` (int codes of ``KINDS``; attrs ``flag_values``/``flag_meanings``), the
        boolean flags ``waves``, ``exceptional``, ``diabolic``, ``unstable`` (a point can be
        unstable and carry waves), ``marginal`` (not unstable, but some Re λ is zero within
        its error), the stable pair discriminant ``pair_discriminant`` and the closest
        pair's ``splitting`` and its error ``splitting_error``. attrs record
        ``real_characteristic_polynomial``.
    """
    from .inertia import needs_mass
    needs_mass("classify", mass, params)
    if mass is not None:
        from .inertia import inertial_classify
        return inertial_classify(lattice, q, mass=mass, **params)
    from .accuracy import slow_matrix
    from .spectra import spectrum

    q = as_wavevectors(q)
    values = check_parameters(lattice, params)
    for p, v in values.items():
        if v.ndim:
            raise ValueError(f"classify takes scalar parameters; {p} has shape {v.shape}")
    flat = q.reshape(-1, 2)
    ds = spectrum(lattice, flat, omega=False, **params)
    lams = ds.eigenvalue.values.reshape(-1, lattice.dim)
    bounds = ds.error_bound.values.reshape(-1, lattice.dim)
    f = numeric_dynamical_matrix(lattice)
    D = f(flat, **params).reshape(-1, lattice.dim, lattice.dim)
    names = ("waves", "exceptional", "diabolic", "unstable", "marginal")
    codes, flags, discs, split, split_err = [], {k: [] for k in names}, [], [], []
    for n, M in enumerate(D):
        lam, bound = lams[n], bounds[n]

        def block_of(i, j, M=M, lam=lam, n=n):
            S = slow_matrix(lattice, flat[n], values, 0.5 * (lam[i] + lam[j]), lam)
            if S is not None and S[1] is not None and {i, j} <= set(S[1]):
                Sm, slow = S
                sub = np.linalg.eigvals(Sm)
                a = int(np.argmin(np.abs(sub - lam[i])))
                b = int(np.argmin(np.abs(sub - lam[j]) + np.where(np.arange(len(sub)) == a, np.inf, 0)))
                return _pair_block(Sm, sub, a, b)
            return _pair_block(M, lam, i, j)

        c, fl, (i, j) = _judge(lam, bound, block_of)
        codes.append(c)
        blk = block_of(i, j)
        discs.append(complex(_disc2(blk)) if blk is not None else complex((lam[i] - lam[j]) ** 2))
        split.append(abs(lam[i] - lam[j]))
        split_err.append(bound[i] + bound[j])
        for k in flags:
            flags[k].append(fl[k])
    shape = q.shape[:-1]
    dims = _dims(len(shape))
    data = {"kind": (dims, np.array(codes, np.int8).reshape(shape),
                     {"flag_values": np.arange(5, dtype=np.int8), "flag_meanings": " ".join(KINDS.values())})}
    for k, v in flags.items():
        data[k] = (dims, np.array(v, bool).reshape(shape))
    data["pair_discriminant"] = (dims, np.array(discs).reshape(shape))
    data["splitting"] = (dims, np.array(split).reshape(shape))
    data["splitting_error"] = (dims, np.array(split_err).reshape(shape))
    return xr.Dataset(data, coords={"qx": (dims, q[..., 0]), "qy": (dims, q[..., 1])},
                      attrs={"lattice": lattice.name, "parameters": json.dumps({p: float(v) for p, v in values.items()}),
                             "real_characteristic_polynomial": int(real_characteristic_polynomial(lattice)),
                             "conventions": conventions.CONVENTIONS_VERSION})


# -- locating EPs in one parameter ------------------------------------------------------
def _wave_indicator_from_eigs(lam):
    """min over real-part-adjacent pairs of Re (λ_i - λ_j)²: < 0 iff a complex pair exists."""
    lam = np.asarray(lam)
    order = np.argsort(lam.real, axis=-1, kind="stable")
    s = np.take_along_axis(lam, order, axis=-1)
    return np.min(((s[..., 1:] - s[..., :-1]) ** 2).real, axis=-1)


def _indicator(lattice, q, params):
    """A real function of (q, params) whose sign marks waves (< 0); stable for 2x2."""
    f = numeric_dynamical_matrix(lattice)
    D = f(q, **params)
    if lattice.dim == 2:
        d = _disc2(D)
        return d.real
    return _wave_indicator_from_eigs(np.linalg.eigvals(D))


def _path_point(path_q, s):
    """Wavevector at path coordinate ``s`` on a bz_path DataArray (piecewise linear)."""
    sv = path_q["s"].values
    qv = path_q.values
    return np.stack([np.interp(s, sv, qv[:, 0]), np.interp(s, sv, qv[:, 1])], axis=-1)


class CodimensionWarning(UserWarning):
    """A search that cannot find EPs generically (a 1-parameter scan of a complex
    characteristic polynomial, or a 2-D point search where EPs form lines)."""


#: Certification of an EP: the measured splitting exponent within this of 1/2.
EXPONENT_TOL = 0.05


def _ep_dataset(lattice, names, rows, attrs):
    """The result of :func:`find_exceptional_points` from certified records."""
    n = len(rows)
    data = {name: ("ep", np.array([r["coords"][k] for r in rows], float)) for k, name in enumerate(names)}
    if len(names) == 1:
        data["value"] = ("ep", np.array([r["coords"][0] for r in rows], float))  # the pre-2-D name
    data.update({
        "eigenvalue": ("ep", np.array([r["eigenvalue"] for r in rows], complex)),
        "kind": ("ep", np.array(["exceptional"] * n, dtype="<U11")),
        "splitting_exponent": ("ep", np.array([r["splitting_exponent"] for r in rows], float)),
        "petermann": ("ep", np.array([r["petermann"] for r in rows], float)),
        "phase_rigidity": ("ep", np.array([r["phase_rigidity"] for r in rows], float)),
        "condition": ("ep", np.array([r["condition"] for r in rows], float)),
        "charge": ("ep", np.array([r["charge"] for r in rows], int)),
    })
    attrs = {"lattice": lattice.name, "over": " ".join(names),
             "real_characteristic_polynomial": int(real_characteristic_polynomial(lattice)),
             "conventions": conventions.CONVENTIONS_VERSION, **attrs}
    return xr.Dataset(data, coords={"ep": np.arange(n)}, attrs=attrs)


def _certify(matrix_of, x0, scale, lattice_ref):
    """Signatures of a candidate EP at ``x0`` of a 1-parameter family, or the reason it fails.

    Certified when the pair is coalescent within its error bound and not diabolic
    (:func:`_judge`), and the splitting grows like δ^(1/2 ± EXPONENT_TOL)."""
    M = matrix_of(x0)
    code, flags, info = _classify_matrix(M, lattice_ref)
    if not flags["exceptional"]:
        return None, "diabolic" if flags["diabolic"] else "gap does not close"
    sig = ep_signatures(matrix_of, x0, scale=scale)
    if not abs(sig["splitting_exponent"] - 0.5) <= EXPONENT_TOL:
        return None, f"splitting exponent {sig['splitting_exponent']:.3g}"
    block = info["block"] if info["block"] is not None else np.diag(info["lam"][list(info["pair"])])
    return {**sig, "eigenvalue": complex(0.5 * np.trace(block))}, None


@scale_free({"eigenvalue": 1}, vary_param_rates=True)
def find_exceptional_points(lattice: Lattice, over, q=None, region=None, *, n_scan=400, n_grid=40,
                            mass=None, **params):
    r"""Every exceptional point (EP) of D in a bracket (one coordinate) or a box (two).

    Coordinates are ``"qx"``, ``"qy"``, any lattice parameter, or (alone) ``"s"``, the path
    coordinate of ``q`` (a label string like ``"GMKG"`` or a :func:`oddbands.bz_path`).

    *Which search applies* is decided by :func:`real_characteristic_polynomial`:

    * real characteristic polynomial (every library lattice): the discriminant is real,
      EPs have codimension 1 and form lines in a plane, so ``over`` is one name and EPs
      are the sign changes of the wave indicator along it (scan of ``n_scan`` steps,
      Brent's method to round-off). A pair of names is refused with a
      :class:`CodimensionWarning` and an empty result (use :func:`ep_contour`).
    * complex characteristic polynomial (no inversion symmetry): EPs are the common zeros
      of the real and imaginary parts of the pair discriminant, codimension 2, so ``over``
      is a pair. The box is covered by an ``n_grid`` x ``n_grid`` grid; each cell whose
      boundary the discriminant's phase winds around (edges refined until each step turns
      the phase by < π/4), each grid minimum of |Disc|, and each leaf of the cells where
      |Disc| is small against its change across the cell (subdivided ``SUBDIVIDE`` levels:
      a zero winding does not mean no zero, an opposite-charge pair in one cell cancels)
      seeds a Newton solve of the two real equations, converged to round-off (≲ 1e-13
      relative). On the lines of the box where the polynomial is real (a mirror line of
      the zone; found by probing), the EPs have winding 0 and are the sign changes of the
      real Disc along the line, found by a 1-D scan and Brent's method. The grid is
      doubled until the certified set is the same on n and 2n (``attrs["n_grid"]``,
      ``attrs["stable"]``; a :class:`ConvergenceWarning` if not by 8 ``n_grid``). A
      1-parameter scan returns no EP, with a :class:`CodimensionWarning` saying so.

    A candidate is reported only when certified: the pair coalesces within its error
    bound and is not diabolic, and the splitting grows like δ^(0.5 ± 0.05) along
    ``over[0]``. Rejected candidates are counted in ``attrs["rejected"]`` with reasons.

    With ``mass`` (and optionally ``gamma``), or ``vary="mass"``, the EPs of the inertial
    problem instead: :func:`oddbands.inertia.inertial_exceptional_points`.

    Parameters
    ----------
    over : str or (str, str)
    q : array_like (2,), path, or None
        The wavevector when neither coordinate is a q component; the other component when
        one is; the path for ``"s"``.
    region : (lo, hi) or ((x0, x1), (y0, y1)) or None
        Bracket or box. ``None``: the whole path for ``"s"``, the reciprocal cell (every
        EP of the zone once, folded into the first zone) for ``("qx", "qy")``. Path
        brackets are clipped to the path.
    **params : float
        Every parameter not in ``over``.

    Returns
    -------
    xarray.Dataset
        On dim ``ep`` (length 0 when there is none): one variable per coordinate named as
        in ``over`` (and ``value`` for one coordinate), ``eigenvalue`` (the coalesced λ,
        the pair's mean), ``splitting_exponent``, ``petermann``, ``phase_rigidity``,
        ``condition``, ``charge`` (winding of the discriminant's phase around the EP in
        the ``over`` plane; 0 for a 1-D search), ``kind`` ("exceptional"). attrs:
        ``real_characteristic_polynomial``, ``rejected``, ``message``.
    """
    from .inertia import needs_mass
    if over != "mass":  # varying the mass needs no mass=; varying gamma does
        needs_mass("find_exceptional_points", mass, {**params, "gamma": 0} if over == "gamma" else params)
    if mass is not None or over == "mass":
        from .inertia import inertial_exceptional_points
        return inertial_exceptional_points(lattice, over, q, region, n_scan, mass=mass, **params)
    import warnings

    names = (over,) if isinstance(over, str) else tuple(over)
    real = real_characteristic_polynomial(lattice)
    if len(names) == 1:
        if real:
            return _find_1d(lattice, names[0], q, region, n_scan, params)
        # complex in general, but maybe real all along this scan (a mirror line of the zone):
        # then its EPs have codimension 1 there and the sign-change scan finds them
        found = _find_1d(lattice, names[0], q, region, n_scan, params, only_if_real=True)
        if found is not None:
            return found
        msg = (f"the characteristic polynomial of {lattice.name!r} is complex (no inversion symmetry): its EPs "
               f"have codimension 2, so a scan of the single coordinate {names[0]!r} crosses none "
               f"generically. Search a plane: find_exceptional_points(lattice, ('qx', 'qy'), ...) over the "
               f"zone, or a pair of constants, e.g. ({names[0]!r}, '<another constant>') with a box region.")
        warnings.warn(msg, CodimensionWarning, stacklevel=2)
        return _ep_dataset(lattice, names, [], {"message": msg, "rejected": "[]"})
    if len(names) != 2:
        raise ValueError(f"over must be one name or a pair of names, got {over!r}")
    if real:
        msg = (f"the characteristic polynomial of {lattice.name!r} is real (single site or inversion "
               f"symmetric): its EPs have codimension 1 and form lines in the {names} plane, not points. "
               f"Use ep_contour for the lines in (qx, qy), or scan one coordinate.")
        warnings.warn(msg, CodimensionWarning, stacklevel=2)
        return _ep_dataset(lattice, names, [], {"message": msg, "rejected": "[]"})
    return _find_2d(lattice, names, q, region, n_grid, params)


def _real_on_scan(matrix_of, lo, hi):
    r"""Whether the characteristic polynomial is real along a scan: the imaginary parts of
    its coefficients c_k (``numpy.poly``, from a backward-stable eigensolve, so the error
    is ~ε‖D‖^k even at an EP) are below 1e-10 ‖D‖^k at three interior points. On a scan
    where it is complex they are O(‖D‖^k) at generic points; a polynomial real at three
    generic points of a line and not on all of it would need a coincidence."""
    for x in lo + (hi - lo) * np.array([0.137, 0.5, 0.863]):
        M = matrix_of(x)
        c = np.poly(M)
        if np.any(np.abs(c.imag) > 1e-10 * np.linalg.norm(M) ** np.arange(len(c))):
            return False
    return True


def sign_change_roots(g, lo, hi, n_scan):
    """Zeros of a real function ``g`` on [lo, hi]: the sign changes of an ``n_scan``-step
    scan, each refined to round-off by Brent's method (exact zeros of the scan kept)."""
    xs = np.linspace(lo, hi, n_scan + 1)
    vals = np.array([g(x) for x in xs])
    roots = []
    for a, b, ga, gb in zip(xs[:-1], xs[1:], vals[:-1], vals[1:]):
        if ga == 0:
            roots.append(a)
        elif ga * gb < 0:
            roots.append(optimize.brentq(g, a, b, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500))
    if vals[-1] == 0:
        roots.append(hi)
    return roots


def _find_1d(lattice, vary, q, bracket, n_scan, fixed, only_if_real=False):
    """The sign-change scan; with ``only_if_real``, None unless the characteristic
    polynomial is real all along the scan (:func:`_real_on_scan`)."""
    if vary == "s":
        path_q = bz_path(lattice, "GMKG" if q is None else q, 2000) if q is None or isinstance(q, (str, list, tuple)) \
            else q
        s_end = float(path_q["s"].values[-1])
        lo, hi = (0.0, s_end) if bracket is None else bracket_numbers(bracket, "region (the bracket of 's')")
        clipped = lo < 0 or hi > s_end
        lo, hi = max(lo, 0.0), min(hi, s_end)  # the path ends there: no extrapolation past it
        if not hi > lo:
            raise ValueError(f"bracket {bracket!r} lies outside the path, whose coordinate runs over [0, {s_end}]")
        check_parameters(lattice, fixed)

        def point(x):
            return _path_point(path_q, x), fixed
    else:
        if bracket is None:
            raise ValueError(f"give a bracket (lo, hi) for {vary!r}")
        lo, hi = bracket_numbers(bracket, f"region (the bracket of {vary!r})")
        clipped = False
        if vary not in lattice.parameters:
            raise ValueError(f"vary must be 's' or one of {list(lattice.parameters)}, got {vary!r}")
        q = as_wavevectors(q)
        check_parameters(lattice, {**fixed, vary: 0.0})

        def point(x):
            return q, {**fixed, vary: x}

    if only_if_real:
        f = numeric_dynamical_matrix(lattice)
        if not _real_on_scan(lambda x: f(point(x)[0], **point(x)[1]), lo, hi):
            return None

    def g(x):
        qq, pp = point(x)
        return float(np.asarray(_indicator(lattice, qq, pp)))

    roots = sign_change_roots(g, lo, hi, n_scan)
    f = numeric_dynamical_matrix(lattice)

    def matrix_of(x):
        qq, pp = point(x)
        return f(qq, **pp)

    records, rejected = [], []
    for r in roots:
        sig, why = _certify(matrix_of, r, max(abs(r), hi - lo), _reference_scale(lattice, point(r)[1]))
        if sig is None:
            rejected.append({vary: float(r), "reason": why})
            continue
        records.append({"coords": (float(r),), "charge": 0, **sig})
    return _ep_dataset(lattice, (vary,), records,
                       {"bracket": [lo, hi], "clipped_to_path": int(clipped), "rejected": json.dumps(rejected),
                        "real_on_scan": 1,
                        "fixed": json.dumps({k: float(v) for k, v in fixed.items()}), "message": ""})


def _snap_to_real_line(u, pair_disc, floor, denominators=(2, 3, 4, 6, 12)):
    """Refine a zero that lies on a line of the plane where the discriminant is real.

    A symmetry (e.g. a mirror line of the zone) can make the characteristic polynomial
    real on a line; there Im Disc vanishes *quadratically* across the line, the zero is
    not simple (winding 0) and Newton stalls ~sqrt(ε) off the line. If a coordinate
    (in the unit box) is within 1e-5 of a simple fraction and Im Disc vanishes to
    round-off along that line, solve Re Disc = 0 on the line by Brent's method instead."""
    for axis in (0, 1):
        for den in denominators:
            c = np.round(u[axis] * den) / den
            if abs(c - u[axis]) > 1e-5:
                continue
            v = u.copy()
            v[axis] = c
            other = 1 - axis

            def on_line(t, v=v, other=other):
                w = v.copy()
                w[other] = v[other] + t
                return pair_disc(w)

            probes = [on_line(t) for t in (-1e-3, 0.0, 1e-3)]
            if max(abs(z.imag) for z in probes) > 1e3 * floor:
                continue
            a, b = -1e-3, 1e-3
            ga, gb = on_line(a).real, on_line(b).real
            if ga * gb > 0:
                continue
            t = optimize.brentq(lambda t: on_line(t).real, a, b, xtol=1e-16, rtol=4 * np.finfo(float).eps)
            v[other] += t
            return v
    return u


#: A grid cell is searched further when the linear model's zero lies within this many
#: cells of it (:func:`_near_zero`).
NEAR_ZERO = 0.25
#: ... or when min|F| at its corners is below this fraction of the largest change of F
#: along one of its edges (~|grad F| h), which catches the cells a linear model misreads
#: (two close zeros of opposite charge).
NEAR_ZERO_RATIO = 0.3
#: Levels of 2x2 subdivision of such cells (cell size / 8: separates the close pairs that
#: cancel in one cell's winding).
SUBDIVIDE = 3
#: Grid doubling stops (with a ConvergenceWarning) at this multiple of the requested n_grid.
STABLE_MAX_FACTOR = 8


def _near_zero(c, ratio=True):
    """Whether the cell with corner values c (F at its corners (0,0), (1,0), (1,1), (0,1))
    may hold a zero: min|F| <= NEAR_ZERO_RATIO |ΔF|, or from some corner the Newton step of the linear model fitted to its
    two edges, |δ| = |J⁻¹F| (of order min|F| / (|∇F| h) in cells), lands within NEAR_ZERO
    cells of the cell. A simple zero inside a cell small enough for F to be linear across
    it is the target from every corner; grid doubling checks that the cells are small
    enough."""
    c = np.asarray(c, complex)
    if ratio and np.abs(c).min() <= NEAR_ZERO_RATIO * max(abs(c[(k + 1) % 4] - c[k]) for k in range(4)):
        return True  # |F| small against |grad F| h: e.g. two close zeros (F not linear)
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    nb = ((1, 3), (0, 2), (3, 1), (2, 0))  # corner -> (its x-neighbour, its y-neighbour)
    for k in range(4):
        kx, ky = nb[k]
        dx = (c[kx] - c[k]) / (pts[kx, 0] - pts[k, 0])
        dy = (c[ky] - c[k]) / (pts[ky, 1] - pts[k, 1])
        J = np.array([[dx.real, dy.real], [dx.imag, dy.imag]])
        if abs(np.linalg.det(J)) <= 1e-300:
            return True
        tgt = pts[k] + np.linalg.solve(J, [-c[k].real, -c[k].imag])
        if np.all(tgt >= -NEAR_ZERO) and np.all(tgt <= 1 + NEAR_ZERO):
            return True
    return False


def _subdivide(F, edge_turn, u0, h, c, depth):
    """Seeds (unit-box points) inside the cell [u0, u0 + h]²: its centre if ``depth`` is 0,
    else the seeds of those of its four children that wind or are near zero."""
    x, y = u0
    if depth == 0:
        return [(x + h / 2, y + h / 2, h, 12)]
    f = {(0, 0): c[0], (2, 0): c[1], (2, 2): c[2], (0, 2): c[3]}
    keys = ((1, 0), (0, 1), (1, 1), (2, 1), (1, 2))
    f.update(zip(keys, F([(x + k[0] * h / 2, y + k[1] * h / 2) for k in keys])))
    out = []
    for a in (0, 1):
        for b in (0, 1):
            ks = [(a, b), (a + 1, b), (a + 1, b + 1), (a, b + 1)]
            cc = tuple(f[k] for k in ks)
            pts = [(x + k[0] * h / 2, y + k[1] * h / 2) for k in ks]
            w = sum(edge_turn(pts[k], pts[(k + 1) % 4], cc[k], cc[(k + 1) % 4]) for k in range(4))
            if abs(w) > np.pi or _near_zero(cc, ratio=False):
                out.extend(_subdivide(F, edge_turn, pts[0], h / 2, cc, depth - 1))
    return out


def _real_lines(F, denominators=(2, 3, 4, 6, 12)):
    """Lines u[axis] = c (c a simple fraction, the candidates of :func:`_snap_to_real_line`)
    of the unit box on which F is real: |Im F| <= 1e-9 |F| at five points of the line
    (on a line where it is complex, Im F / |F| is O(1) at generic points)."""
    from fractions import Fraction

    cs = sorted({Fraction(m, d) for d in denominators for m in range(d + 1)})
    probes = (0.0731, 0.2419, 0.4877, 0.6613, 0.9137)
    lines = []
    for axis in (0, 1):
        for c in cs:
            U = np.zeros((len(probes), 2))
            U[:, axis], U[:, 1 - axis] = float(c), probes
            vals = F(U)
            if all(abs(v.imag) <= 1e-9 * abs(v) for v in vals):
                lines.append((axis, float(c)))
    return lines


def _line_roots(F_many, F, lines, n):
    """Sign changes of the real F along each real line (``n`` steps of the batched
    ``F_many``), refined by Brent's method on the stable ``F``: the EPs on those lines,
    where F does not wind (Im F vanishes there to second order across the line)."""
    out = []
    for axis, c in lines:
        def g(t, axis=axis, c=c):
            u = [0.0, 0.0]
            u[axis], u[1 - axis] = c, t
            return float(F(tuple(u)).real)

        ts = np.linspace(0.0, 1.0, n + 1)
        U = np.zeros((n + 1, 2))
        U[:, axis], U[:, 1 - axis] = c, ts
        vals = F_many(U).real
        for a, b, ga, gb in zip(ts[:-1], ts[1:], vals[:-1], vals[1:]):
            if ga * gb < 0:
                # the batched values' sign can be off right next to the EP: bracket with the
                # stable F, on a finer grid of the neighbourhood if need be
                sub = np.linspace(max(a - (b - a), 0.0), min(b + (b - a), 1.0), 13)
                gs = [g(x) for x in sub]
                k = next((k for k in range(12) if gs[k] * gs[k + 1] <= 0), None)
                if k is None:
                    continue
                t = sub[k] if gs[k] == 0 else optimize.brentq(g, sub[k], sub[k + 1], xtol=1e-16,
                                                              rtol=4 * np.finfo(float).eps, maxiter=200)
                u = np.zeros(2)
                u[axis], u[1 - axis] = c, t
                out.append(u)
    return out


def _same_points(r1, r2, zone, axes):
    """Whether two lists of certified records hold the same EPs (same count, each within
    1e-8 of the box size of one in the other, with the same charge)."""
    if len(r1) != len(r2):
        return False
    scale = np.abs(axes).max()
    p2 = np.array([r["coords"] for r in r2]).reshape(-1, 2)
    for r in r1:
        d = np.linalg.norm(p2 - np.array(r["coords"]), axis=1)
        k = int(np.argmin(d))
        if d[k] > 1e-8 * scale or r2[k]["charge"] != r["charge"]:
            return False
    return True


def _find_2d(lattice, names, q, region, n_grid, params):
    allowed = {"qx", "qy", *lattice.parameters}
    if len(set(names)) != 2 or not set(names) <= allowed:
        raise ValueError(f"over must be two different names among {sorted(allowed)}, got {names!r}")
    qnames = [c for c in names if c in ("qx", "qy")]
    zone = set(names) == {"qx", "qy"} and region is None
    if len(qnames) < 2:
        if q is None:
            raise ValueError(f"give q, the wavevector (or its other component) fixed while {names} vary")
        q_fixed = as_wavevectors(q)
    else:
        q_fixed = np.zeros(2)
    check_parameters(lattice, {**params, **{c: 0.0 for c in names if c not in ("qx", "qy")}})
    if zone:
        b = reciprocal_vectors(lattice)
        origin = -0.5 * (b[0] + b[1])
        axes = np.array([b[0], b[1]]) if names == ("qx", "qy") else np.array([b[0][::-1], b[1][::-1]])
        origin = origin if names == ("qx", "qy") else origin[::-1]
    else:
        if region is None:
            raise ValueError(f"give a box region ((x0, x1), (y0, y1)) for {names}")
        try:
            rx, ry = region
        except (TypeError, ValueError):
            raise ParameterError(f"region must be a box ((x0, x1), (y0, y1)) for {names}, got {region!r}") from None
        x0, x1 = bracket_numbers(rx, f"region for {names[0]!r}")
        y0, y1 = bracket_numbers(ry, f"region for {names[1]!r}")
        origin = np.array([x0, y0], float)
        axes = np.array([[x1 - x0, 0.0], [0.0, y1 - y0]])
    f = numeric_dynamical_matrix(lattice)

    def coords(u):  # unit-square coordinates -> the over-plane
        return origin + u[0] * axes[0] + u[1] * axes[1]

    def matrix_at(xy):
        vals = dict(zip(names, xy))
        qq = np.array([vals.get("qx", q_fixed[0]), vals.get("qy", q_fixed[1])])
        pp = {**params, **{k: v for k, v in vals.items() if k not in ("qx", "qy")}}
        return f(qq, **pp)

    def disc_full(u):
        return pair_discriminant(matrix_at(coords(u)))["full"]

    def pair_disc(u):
        return pair_discriminant(matrix_at(coords(u)))["disc"]

    def disc_many(U):
        """The whole discriminant at unit-box points U (m, 2), batched: the product of
        (λa - λb)² from eigvals (a grid value: its relative error near an EP, ~sqrt(ε),
        does not change a phase or a sign; Newton and Brent use the stable form)."""
        U = np.asarray(U, float).reshape(-1, 2)
        XY = origin + U[:, :1] * axes[0] + U[:, 1:] * axes[1]
        vals = dict(zip(names, XY.T))
        qq = np.stack([vals.get("qx", np.full(len(U), q_fixed[0])), vals.get("qy", np.full(len(U), q_fixed[1]))], -1)
        pp = {**params, **{k: v for k, v in vals.items() if k not in ("qx", "qy")}}
        D = f(qq, **pp)
        if lattice.dim == 2:
            return _disc2(D)
        lam = np.linalg.eigvals(D)
        a, b = np.triu_indices(lattice.dim, 1)
        return np.prod((lam[:, a] - lam[:, b]) ** 2, axis=-1)

    lines = _real_lines(disc_many)

    def search(n):
        """Candidate EPs (unit-box points) from an n x n grid: winding and near-zero
        cells, subdivided; Newton from each; plus the 1-D scans of the real lines."""
        grid = np.linspace(0.0, 1.0, n + 1)
        G1, G2 = np.meshgrid(grid, grid, indexing="ij")
        F = disc_many(np.stack([G1, G2], -1)).reshape(n + 1, n + 1)
        scale2 = np.abs(F).max()

        def edge_turn(u0, u1, f0, f1, depth=0):
            d = np.angle(f1 / f0) if f0 != 0 and f1 != 0 else np.pi
            if abs(d) <= np.pi / 4 or depth > 12:
                return d
            um = 0.5 * (np.asarray(u0) + np.asarray(u1))
            fm = disc_many(um)[0]
            return edge_turn(u0, um, f0, fm, depth + 1) + edge_turn(um, u1, fm, f1, depth + 1)

        seeds = []
        hturn = {}
        for i in range(n):
            for j in range(n + 1):
                hturn[i, j] = edge_turn((grid[i], grid[j]), (grid[i + 1], grid[j]), F[i, j], F[i + 1, j])
        vturn = {}
        for i in range(n + 1):
            for j in range(n):
                vturn[i, j] = edge_turn((grid[i], grid[j]), (grid[i], grid[j + 1]), F[i, j], F[i, j + 1])
        for i in range(n):
            for j in range(n):
                w = hturn[i, j] + vturn[i + 1, j] - hturn[i, j + 1] - vturn[i, j]
                if abs(w) > np.pi:  # a non-zero winding: a zero inside
                    seeds.append(((grid[i] + grid[i + 1]) / 2, (grid[j] + grid[j + 1]) / 2, 1.0 / n, 60))
        A = np.abs(F)
        for i in range(1, n):
            for j in range(1, n):
                if A[i, j] <= 1e-3 * scale2 and A[i, j] == A[i - 1:i + 2, j - 1:j + 2].min():
                    seeds.append((grid[i], grid[j], 1.0 / n, 60))
        # A zero winding does not mean no zero: an opposite-charge pair in one cell cancels,
        # and a zero on a real line has winding 0. Cells where |F| is small against
        # |grad F| h (the linear model's zero is in or next to the cell) are subdivided,
        # SUBDIVIDE levels deep, keeping the children that wind or are again near zero.
        for i in range(n):
            for j in range(n):
                c = (F[i, j], F[i + 1, j], F[i + 1, j + 1], F[i, j + 1])
                if _near_zero(c):
                    seeds.extend(_subdivide(disc_many, edge_turn, (grid[i], grid[j]), grid[1] - grid[0], c,
                                            SUBDIVIDE))

        h = 1e-7
        found, rejected, ends = [], [], []
        for *seed, size, iters in seeds:
            # a leaf seed is within a leaf of its zero: Newton converges in a few steps, and
            # one that does not is near Γ's multiple zero (D = 0), not an EP
            u = np.array(seed, float)
            if iters < 60 and any(np.max(np.abs(u - v)) <= 3 * size for v in ends):
                continue  # a leaf next to a zero already solved for: the same zero
            ok = False
            for _ in range(iters):
                M = matrix_at(coords(u))
                d0 = pair_discriminant(M)["disc"]
                floor = 64 * np.finfo(float).eps * np.linalg.norm(M) ** 2  # the pair factor's round-off
                J = np.empty((2, 2))
                for k in range(2):
                    e = np.zeros(2)
                    e[k] = h
                    dd = (pair_disc(u + e) - pair_disc(u - e)) / (2 * h)
                    J[:, k] = dd.real, dd.imag
                try:
                    step = np.linalg.solve(J, [-d0.real, -d0.imag])
                except np.linalg.LinAlgError:
                    break
                if np.linalg.norm(step) > 2.0 * size:  # stay near the seed's cell
                    step *= (2.0 * size) / np.linalg.norm(step)
                u = u + step
                if np.linalg.norm(step) <= 1e-14 or abs(d0) <= floor:
                    ok = True
                    if abs(d0) <= floor:
                        # at the round-off floor: one last step, then stop (more only adds noise)
                        break
            ends.append(np.mod(u, 1.0) if zone else u.copy())
            if not ok and abs(pair_disc(u)) > 1e4 * floor:
                rejected.append({"seed": list(map(float, coords(np.array(seed)))), "reason": "Newton did not converge"})
                continue
            u = _snap_to_real_line(u, pair_disc, floor)
            inside = -1e-9 <= u[0] <= 1 + 1e-9 and -1e-9 <= u[1] <= 1 + 1e-9
            if zone:
                u = np.mod(u, 1.0)  # the reciprocal cell is periodic: every EP once
                inside = True
            if not inside:
                continue
            if any(np.linalg.norm(((u - v + 0.5) % 1.0) - 0.5 if zone else u - v) < 1e-7 for v in found):
                continue
            found.append(u)
        # on a line where the polynomial is real the EPs are sign changes of the real F
        for u in _line_roots(disc_many, disc_full, lines, 8 * n):
            if zone:
                u = np.mod(u, 1.0)
            if not any(np.linalg.norm(((u - v + 0.5) % 1.0) - 0.5 if zone else u - v) < 1e-7 for v in found):
                found.append(u)
        return found, rejected, len(seeds)

    def certified(n):
        found, rejected, n_seeds = search(n)
        return _certify_2d(found, rejected), n_seeds

    def _certify_2d(found, rejected):
        records = []
        xy_scale = np.abs(axes).max()
        for k, u in enumerate(found):
            xy = coords(u)
            direction = axes[0] / np.linalg.norm(axes[0])

            def along(t, xy=xy, direction=direction):
                return matrix_at(xy + t * direction)

            sig, why = _certify(along, 0.0, xy_scale, 0.0)
            if sig is None:
                rejected.append({**dict(zip(names, map(float, xy))), "reason": why})
                continue
            others = [np.linalg.norm(coords(v) - xy) for j, v in enumerate(found) if j != k]
            radius = min([1e-3 * xy_scale] + [0.25 * d for d in others])
            t = 2 * np.pi * np.arange(32) / 32
            loop = np.stack([xy[0] + radius * np.cos(t), xy[1] + radius * np.sin(t)], axis=-1)
            wind = discriminant_winding(lambda x, y: matrix_at(np.array([x, y])), loop)
            if zone:
                xy = fold(lattice, xy if names == ("qx", "qy") else xy[::-1])
                xy = xy if names == ("qx", "qy") else xy[::-1]
            records.append({"coords": tuple(map(float, xy)), "charge": int(wind["winding"]), **sig})
        return records, rejected

    # refine until the certified set is the same on the grid and on the doubled grid
    n = int(n_grid)
    if n < 2:
        raise ValueError(f"n_grid must be an integer >= 2, got {n_grid!r}")
    (records, rejected), n_seeds = certified(n)
    stable, message = False, ""
    while True:
        (finer, rej2), seeds2 = certified(2 * n)
        if _same_points(records, finer, zone, axes):
            stable = True
            break
        n, records, rejected, n_seeds = 2 * n, finer, rej2, seeds2
        if n >= STABLE_MAX_FACTOR * int(n_grid):
            message = (f"the EP count did not settle under grid doubling up to n_grid={n}: some EPs may be "
                       f"missed or doubled; pass a larger n_grid")
            import warnings
            warnings.warn(message, ConvergenceWarning, stacklevel=3)
            break
    attrs = {"region": "zone" if zone else json.dumps([list(map(float, r)) for r in region]),
             "n_grid": n, "n_grid_checked": 2 * n, "stable": int(stable), "real_lines": len(lines),
             "seeds": n_seeds, "rejected": json.dumps(rejected), "message": message,
             "fixed": json.dumps({k: float(v) for k, v in params.items()})}
    if q is not None and len(qnames) < 2:
        attrs["q"] = list(map(float, q_fixed))
    return _ep_dataset(lattice, names, records, attrs)


def ep_signatures(matrix_of, x0, scale=1.0, deltas=None):
    r"""Confirm an EP at ``x0`` of a one-parameter family ``matrix_of(x)``.

    Measures, on whichever side of ``x0`` the pair splits, the splitting
    :math:`|\lambda_1 - \lambda_2|` at offsets δ (default ``scale * 10^-10 … 10^-4``) and fits
    its power law (1/2 at an EP, 1 at a diabolic crossing); and, at the smallest δ, the
    Petermann factor :math:`K = \|w\|^2\|v\|^2/|w^\dagger v|^2` of the pair (diverges as
    1/δ at an EP), the phase rigidity :math:`|w^\dagger v|/(\|w\|\|v\|) = K^{-1/2}` and the
    eigenvector condition number.

    Returns
    -------
    dict with ``splitting_exponent``, ``petermann``, ``phase_rigidity``, ``condition``.
    """
    deltas = scale * np.logspace(-10, -4, 7) if deltas is None else np.asarray(deltas)
    best = None
    for side in (+1, -1):
        split = []
        for d in deltas:
            info = pair_discriminant(matrix_of(x0 + side * d))
            split.append(np.sqrt(abs(info["disc"])))
        split = np.array(split)
        if np.all(split > 0):
            slope = np.polyfit(np.log(deltas), np.log(split), 1)[0]
            if best is None or split[-1] > best[1]:
                best = (slope, split[-1], side)
    slope = best[0] if best else np.nan
    side = best[2] if best else 1
    M = matrix_of(x0 + side * deltas[0])
    lam, V = np.linalg.eig(M)
    W = np.conj(np.linalg.inv(V)).T
    info = pair_discriminant(M)
    i, _ = info["pair"]
    # eig's order may differ from pair_discriminant's: match by value
    k = int(np.argmin(np.abs(lam - info["lam"][i])))
    v, w = V[:, k], W[:, k]
    pet = float(np.linalg.norm(w) ** 2 * np.linalg.norm(v) ** 2 / abs(np.vdot(w, v)) ** 2)
    return {"splitting_exponent": float(slope), "petermann": pet, "phase_rigidity": float(pet ** -0.5),
            "condition": float(np.linalg.cond(V))}


# -- thresholds ------------------------------------------------------------------------
def _ratio_params(lattice, fixed, r):
    fam = lattice.families
    bad = sorted(set(fixed) - set(fam))
    if bad:
        raise ParameterError(f"critical_ratio sets every odd constant to r times its spring constant; "
                         f"give only spring constants {list(fam)}, not {bad}")
    missing = [k for k in fam if k not in fixed]
    if missing:
        raise ParameterError(f"critical_ratio needs the spring constants {missing}")
    from .numeric import real_array

    ks = {k: float(real_array(fixed[k], f"parameter {k}")) for k in fam}
    return {**ks, **{ko: r * ks[k] for k, ko in fam.items()}}


@scale_free()
def critical_ratio(lattice: Lattice, q, r_max=1e7, *, mass=None, **fixed):
    r"""Threshold :math:`r_c(\mathbf q) = |k^o/k|` above which waves propagate at q.

    Every odd constant is set to :math:`k^o_f = r\,k_f` (families scale together); ``fixed``
    gives the spring constants. :math:`r_c` is the smallest r at which a pair of
    eigenvalues turns complex: 0 where the pair is already degenerate (the triangular K
    point), ``inf`` if none does up to ``r_max``. At Γ exactly (D = 0) the value is the
    q → 0 limit along the path direction (x for a lone point).

    Parameters
    ----------
    q : array_like (..., 2), or a path (label string / :func:`oddbands.bz_path` DataArray)

    Returns
    -------
    xarray.DataArray
        r_c on the q dims (with ``s`` for paths). With ``mass`` (and optionally ``gamma``)
        the threshold of the inertial problem: :func:`oddbands.inertia.inertial_critical_ratio`.
    """
    from .inertia import needs_mass
    needs_mass("critical_ratio", mass, fixed)
    if mass is not None:
        from .inertia import inertial_critical_ratio
        return inertial_critical_ratio(lattice, q, r_max, mass=mass, **fixed)
    _require_real(lattice, "critical_ratio")
    if isinstance(q, str):
        q = bz_path(lattice, q, 200)
    qda = q if isinstance(q, xr.DataArray) else None
    qv = as_wavevectors(q.values if qda is not None else q)
    flat = qv.reshape(-1, 2)
    scale = np.linalg.norm(reciprocal_vectors(lattice), axis=1).max()
    flat = flat.copy()
    for n, qq in enumerate(flat):
        if np.hypot(*qq) == 0:
            nb = flat[n + 1] if n + 1 < len(flat) and np.hypot(*flat[n + 1]) > 0 else \
                (flat[n - 1] if n > 0 and np.hypot(*flat[n - 1]) > 0 else np.array([1.0, 0.0]))
            flat[n] = 1e-5 * scale * nb / np.hypot(*nb)
    res = _critical_many(lattice, flat, fixed, r_max).reshape(qv.shape[:-1])
    if qda is not None:
        dims = tuple(d for d in qda.dims if d != "xy")
        coords = {k: v for k, v in qda.coords.items() if k != "xy" and set(v.dims) <= set(dims)}
        return xr.DataArray(res, dims=dims, coords=coords, name="critical_ratio", attrs=dict(qda.attrs))
    return xr.DataArray(res, dims=_dims(res.ndim), name="critical_ratio")


def _critical_many(lattice, q, fixed, r_max):
    """:func:`_critical_at` at every row of q (n, 2) at once: the scan of r is one batched
    evaluation of the indicator, the root a batched bisection of each sign change to
    4 ulps (what brentq's rtol gives one point at a time)."""
    _ratio_params(lattice, fixed, 0.0)  # validation
    fam = lattice.families
    n = len(q)
    if n == 0:
        return np.zeros(0)

    def g(qs, r):
        r = np.asarray(r, float)
        params = {**{k: np.full(r.shape, float(fixed[k])) for k in fam},
                  **{ko: r * float(fixed[k]) for k, ko in fam.items()}}
        return np.asarray(_indicator(lattice, qs, params), float)

    grid = np.concatenate([[0.0], np.logspace(-8, np.log10(r_max), 400)])
    out = np.full(n, np.inf)
    g0 = g(q, np.zeros(n))
    zero = ((g0 <= COALESCE_RTOL * np.abs(g(q, np.ones(n)))) & (g0 <= 0)) | (g(q, np.full(n, 1e-12)) < 0)
    out[zero] = 0.0
    live = np.flatnonzero(~zero)
    if live.size == 0:
        return out
    vals = np.empty((live.size, grid.size))
    vals[:, 0] = g0[live]
    block = max(1, (1 << 16) // grid.size)  # bounded temporaries: ~65k matrices per call
    for i in range(0, live.size, block):
        rows = live[i:i + block]
        Q = np.repeat(q[rows], grid.size - 1, axis=0)
        vals[i:i + block, 1:] = g(Q, np.tile(grid[1:], len(rows))).reshape(len(rows), -1)
    neg = vals[:, 1:] < 0
    has = neg.any(axis=1)
    j = np.argmax(neg, axis=1) + 1
    idx, lo, hi = live[has], grid[j[has] - 1], grid[j[has]]
    eps4 = 4 * np.finfo(float).eps
    # Illinois (regula falsi with the stale end's value halved): superlinear, and the
    # bracket [lo, hi] (g(lo) >= 0 > g(hi)) is kept, so the root cannot be lost
    flo = vals[has, j[has] - 1]
    fhi = vals[has, j[has]]
    side = np.zeros(idx.size, dtype=np.int8)
    act = np.ones(idx.size, dtype=bool)
    for it in range(400):
        act &= (hi - lo) > eps4 * np.abs(hi) + 1e-300
        if not act.any():
            break
        a = np.flatnonzero(act)
        x = hi[a] - fhi[a] * (hi[a] - lo[a]) / (fhi[a] - flo[a])
        bad = ~((x > lo[a]) & (x < hi[a])) | (it % 8 == 7)  # a bisection step now and then
        x[bad] = 0.5 * (lo[a][bad] + hi[a][bad])
        fx = g(q[idx[a]], x)
        below = fx < 0
        ab, aa = a[below], a[~below]
        hi[ab], fhi[ab] = x[below], fx[below]
        flo[ab[side[ab] == -1]] *= 0.5
        side[ab] = -1
        lo[aa], flo[aa] = x[~below], fx[~below]
        fhi[aa[side[aa] == 1]] *= 0.5
        side[aa] = 1
    # the end of the bracket where the indicator is negative (brentq's side of a sign change)
    out[idx] = hi
    return out


def _critical_at(lattice, q, fixed, r_max):
    def g(r):
        return float(np.asarray(_indicator(lattice, q, _ratio_params(lattice, fixed, r))))

    g0 = g(0.0)
    if g0 <= COALESCE_RTOL * abs(g(1.0)) and g0 <= 0:
        return 0.0
    if g(1e-12) < 0:
        return 0.0
    grid = np.concatenate([[0.0], np.logspace(-8, np.log10(r_max), 400)])
    prev, gprev = grid[0], g0
    for r in grid[1:]:
        gr = g(r)
        if gr < 0:
            return optimize.brentq(g, prev, r, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500)
        prev, gprev = r, gr
    return np.inf


def _require_real(lattice, what):
    """The wave indicator (sign of Re(λi - λj)² over real-part neighbours) marks complex
    *conjugate* pairs, which only a real characteristic polynomial guarantees. With a complex
    one the eigenvalues are complex for any k^o ≠ 0 generically (no threshold, no wave
    region boundary, EPs isolated points), so these tools do not apply."""
    if not real_characteristic_polynomial(lattice):
        raise ValueError(
            f"{what} needs a real characteristic polynomial (single-site or inversion-symmetric lattice); "
            f"{lattice.name!r} has a complex one, so its eigenvalues are generically complex for any k^o != 0 "
            f"and its EPs are isolated points: use find_exceptional_points(lattice, ('qx', 'qy'), ...) and "
            f"spectrum() instead")


# -- regions of the Brillouin zone -----------------------------------------------------
def wave_region(lattice: Lattice, n=128, **params):
    """Boolean map of the zone where waves propagate, on :func:`oddbands.bz_grid` (n x n)."""
    _require_real(lattice, "wave_region")
    grid = bz_grid(lattice, n)
    g = _indicator(lattice, grid.values, params)
    return xr.DataArray(g < 0, dims=("q1", "q2"), coords={"qx": (("q1", "q2"), grid.values[..., 0]),
                                                      "qy": (("q1", "q2"), grid.values[..., 1])},
                        name="waves", attrs={"lattice": lattice.name, "parameters": json.dumps(params)})


def _negative_fraction(f):
    """Area fraction where the piecewise-linear interpolant of periodic grid values is < 0.

    Each grid square is cut into two triangles; on a triangle with one vertex of the other
    sign, the region beyond the zero line is a corner triangle of area
    :math:`a^2/((a-b)(a-c))` of the whole. O(h²) for a smooth boundary."""
    f00 = f
    f10 = np.roll(f, -1, axis=0)
    f01 = np.roll(f, -1, axis=1)
    f11 = np.roll(f10, -1, axis=1)
    total = 0.0
    for a, b, c in ((f00, f10, f11), (f00, f11, f01)):
        tri = np.stack([a, b, c], axis=-1).reshape(-1, 3)
        neg = (tri < 0).sum(axis=1)
        frac = np.where(neg == 3, 1.0, 0.0)
        for want, sign in ((1, 1.0), (2, -1.0)):
            sel = neg == want
            if not np.any(sel):
                continue
            t = tri[sel]
            # the lone vertex: negative one when want == 1, positive one when want == 2
            lone = np.argmax((t < 0) if want == 1 else (t >= 0), axis=1)
            va = t[np.arange(len(t)), lone]
            vb = t[np.arange(len(t)), (lone + 1) % 3]
            vc = t[np.arange(len(t)), (lone + 2) % 3]
            corner = va * va / ((va - vb) * (va - vc))
            frac[sel] = corner if want == 1 else 1.0 - corner
        total += frac.sum()
    return total / (2 * f.size)


class ConvergenceWarning(UserWarning):
    """An estimator stopped before reaching its requested accuracy."""


@scale_free()
def wave_fraction(lattice: Lattice, rtol=1e-4, n0=32, n_max=2048, *, strict=False, **params):
    r"""Fraction of the Brillouin zone where waves propagate, with an error estimate.

    Integrates the sign of a smooth wave indicator (the stable discriminant for 2x2) with
    piecewise-linear triangles on periodic n x n grids, n = n0, 2 n0, …, and Richardson-
    extrapolates successive values assuming O(h²) convergence, :math:`R_k = v_k +
    (v_k - v_{k-1})/3`.

    Convergence is claimed only when refinements agree: at least three grids, and both the
    last Richardson correction :math:`|v_k - v_{k-1}|/3` and the change of the
    extrapolated value :math:`|R_k - R_{k-1}|` are below ``rtol`` (absolute, as a fraction
    of the zone). The reported ``error`` is the larger of the two (a single correction
    alone under-reports when the grids are not yet in the asymptotic regime).

    Parameters
    ----------
    n0 : int
        First grid; at least 8 (a coarser grid cannot resolve a region, and its "agreement"
        with the next would mean nothing).
    strict : bool
        Raise instead of warning when ``rtol`` is not reached by ``n_max``.

    Returns
    -------
    xarray.Dataset
        ``value``, ``error``, ``raw`` fractions on dim ``n``; attrs ``converged``, ``rtol``.

    Warns
    -----
    ConvergenceWarning
        When ``rtol`` is not reached, saying how far it got (or raises ``RuntimeError``
        with ``strict=True``).
    """
    import warnings

    check_parameters(lattice, params)
    _require_real(lattice, "wave_fraction")
    if not isinstance(n0, (int, np.integer)) or n0 < 8:
        raise ValueError(f"n0 must be an integer >= 8, got {n0!r}")
    if not (np.isfinite(rtol) and rtol > 0):
        raise ValueError(f"rtol must be a positive number, got {rtol!r}")
    ns, vals, rich = [], [], []
    n = n0
    err = np.inf
    value = np.nan
    while n <= n_max:
        grid = bz_grid(lattice, n, folded=False)
        g = _indicator(lattice, grid.values, params)
        vals.append(_negative_fraction(np.asarray(g)))
        ns.append(n)
        if len(vals) >= 2:
            rich.append(vals[-1] + (vals[-1] - vals[-2]) / 3)  # h² Richardson
            value = rich[-1]
            corr = abs(vals[-1] - vals[-2]) / 3
            err = max(corr, abs(rich[-1] - rich[-2])) if len(rich) >= 2 else np.inf
            if err <= rtol:
                break
        n *= 2
    if len(vals) == 1:
        value = vals[0]
    converged = bool(err <= rtol)
    if not converged:
        msg = (f"wave_fraction did not reach rtol={rtol:g} by n_max={n_max}: value {value:.6g}, error estimate "
               f"{err:.3g} after grids {ns}; raise n_max or rtol")
        if strict:
            raise RuntimeError(msg)
        warnings.warn(msg, ConvergenceWarning, stacklevel=2)
    return xr.Dataset({"value": value, "error": err, "raw": ("n", np.array(vals))}, coords={"n": ns},
                      attrs={"lattice": lattice.name, "parameters": json.dumps({k: float(v) for k, v in params.items()}),
                             "converged": int(converged), "rtol": rtol})


def ep_contour(lattice: Lattice, n=96, *, mass=None, **params):
    """EP lines in the zone: zero contours of the wave indicator, refined by Newton steps.

    Contours of the indicator on the periodic reciprocal cell (contourpy), then each vertex
    is moved along the indicator's gradient until it vanishes to round-off (a 1-D Brent
    solve on the normal line). Diabolic zeros (Γ, where D = 0) are dropped.

    Returns
    -------
    xarray.Dataset
        On dim ``point``: ``qx``, ``qy``, ``segment`` (which contour line), ``residual``
        (|indicator| after refinement). With ``mass`` (and optionally ``gamma``) the EP
        lines of the inertial problem: :func:`oddbands.inertia.inertial_ep_contour`.
    """
    from .inertia import needs_mass
    needs_mass("ep_contour", mass, params)
    if mass is not None:
        from .inertia import inertial_ep_contour
        return inertial_ep_contour(lattice, n, mass=mass, **params)
    import contourpy

    check_parameters(lattice, params)
    _require_real(lattice, "ep_contour")
    b = reciprocal_vectors(lattice)
    f = np.arange(n + 1) / n
    F1, F2 = np.meshgrid(f, f, indexing="ij")
    q = F1[..., None] * b[0] + F2[..., None] * b[1]
    g = np.asarray(_indicator(lattice, q, params), float)
    gen = contourpy.contour_generator(F1, F2, g)
    lines = gen.lines(0.0)

    def ind(qq):
        return float(np.asarray(_indicator(lattice, qq, params)))

    h = 1e-6 * np.linalg.norm(b[0])
    f_D = numeric_dynamical_matrix(lattice)
    ref = _reference_scale(lattice, params)
    pts, seg, res = [], [], []
    for s, line in enumerate(lines):
        for f1, f2 in line:
            p = f1 * b[0] + f2 * b[1]
            grad = np.array([ind(p + [h, 0]) - ind(p - [h, 0]), ind(p + [0, h]) - ind(p - [0, h])]) / (2 * h)
            nrm = np.linalg.norm(grad)
            if nrm > 0:
                u = grad / nrm
                step = 2.0 / n * np.linalg.norm(b[0])
                a_, b_ = -step, step
                ga, gb = ind(p + a_ * u), ind(p + b_ * u)
                if ga * gb < 0:
                    t = optimize.brentq(lambda t: ind(p + t * u), a_, b_, xtol=1e-15 * np.linalg.norm(b[0]))
                    p = p + t * u
            if KINDS[_classify_matrix(f_D(p, **params), ref)[0]] == "diabolic":
                continue  # a touching zero (e.g. Γ, where D = 0), not an EP line
            pts.append(p)
            seg.append(s)
            res.append(abs(ind(p)))
    pts = np.array(pts).reshape(-1, 2)
    return xr.Dataset({"qx": ("point", pts[:, 0]), "qy": ("point", pts[:, 1]),
                       "segment": ("point", np.array(seg, int)), "residual": ("point", np.array(res))},
                      attrs={"lattice": lattice.name, "parameters": json.dumps(params)})


# -- charge ----------------------------------------------------------------------------
def discriminant_winding(matrix_of, loop, max_step=np.pi / 8, max_refine=20):
    r"""Winding number of the discriminant's phase around a closed loop, and the eigenvalue swap.

    Parameters
    ----------
    matrix_of : callable (x, y) -> (m, m) array
    loop : array_like (N, 2)
        Points of a closed loop in the (x, y) plane (the last joins the first).

    Returns
    -------
    dict
        ``winding`` (an integer: the phase change / 2π of the stable pair discriminant,
        with the loop refined until no step changes the phase by more than ``max_step``),
        ``swapped`` (whether continuing the eigenvalues around the loop permutes them) and
        ``points`` used.
    """
    pts = [np.asarray(p, float) for p in np.asarray(loop, float)]
    pts.append(pts[0])

    def disc(p):
        return pair_discriminant(matrix_of(*p))["full"]

    values = [disc(p) for p in pts]
    v = np.array(values)
    if np.all(np.abs(v.imag) <= 1e-9 * np.abs(v)):
        raise ValueError(
            "the discriminant is real on this loop (a real characteristic polynomial, e.g. a single-site "
            "or inversion-symmetric lattice in the (qx, qy) plane): its EPs form lines, not points, and "
            "carry no winding. Choose a plane in which the discriminant is complex, e.g. two odd "
            "constants of a lattice without inversion symmetry."
        )
    for _ in range(max_refine):
        phases = np.angle(np.array(values[1:]) / np.array(values[:-1]))
        bad = np.flatnonzero(np.abs(phases) > max_step)
        if len(bad) == 0:
            break
        for k in bad[::-1]:
            mid = 0.5 * (pts[k] + pts[k + 1])
            pts.insert(k + 1, mid)
            values.insert(k + 1, disc(mid))
    phases = np.angle(np.array(values[1:]) / np.array(values[:-1]))
    winding = int(np.rint(phases.sum() / (2 * np.pi)))
    # continuation of the eigenvalues by nearest matching along the (refined) loop
    lam0 = np.linalg.eigvals(matrix_of(*pts[0]))
    cur = lam0.copy()
    for p in pts[1:]:
        new = np.linalg.eigvals(matrix_of(*p))
        cost = np.abs(cur[:, None] - new[None, :])
        r, c = optimize.linear_sum_assignment(cost)
        cur = new[c[np.argsort(r)]]
    perm = np.argmin(np.abs(cur[:, None] - lam0[None, :]), axis=1)
    swapped = bool(np.any(perm != np.arange(len(lam0))))
    return {"winding": winding, "swapped": swapped, "points": len(pts) - 1}


def ep_charge(lattice: Lattice, centre, radius, plane=("qx", "qy"), n=64, *, mass=None, **params):
    """EP charge: :func:`discriminant_winding` on a circle in a plane of (qx, qy, parameters).

    Parameters
    ----------
    centre : (float, float)
        Centre of the circle in the plane's two variables.
    plane : pair of str
        Two of ``"qx"``, ``"qy"`` and the lattice's parameter names; the rest are fixed by
        ``params`` (and ``q=(qx, qy)`` if only one of them is in the plane).
    mass, gamma : optional
        The inertial problem's charge: :func:`oddbands.inertia.inertial_ep_charge`.
    """
    from .inertia import needs_mass
    needs_mass("ep_charge", mass, params)
    if mass is not None:
        from .inertia import inertial_ep_charge
        return inertial_ep_charge(lattice, centre, radius, plane, n, mass=mass, **params)
    names = tuple(plane)
    allowed = {"qx", "qy", *lattice.parameters}
    if len(names) != 2 or not set(names) <= allowed:
        raise ValueError(f"plane must be two of {sorted(allowed)}, got {plane!r}")
    q_fixed = params.pop("q", (0.0, 0.0))
    f = numeric_dynamical_matrix(lattice)

    def matrix_of(x, y):
        vals = dict(zip(names, (x, y)))
        qq = np.array([vals.get("qx", q_fixed[0]), vals.get("qy", q_fixed[1])])
        pp = {**params, **{k: v for k, v in vals.items() if k not in ("qx", "qy")}}
        return f(qq, **pp)

    t = 2 * np.pi * np.arange(n) / n
    loop = np.stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)], axis=-1)
    out = discriminant_winding(matrix_of, loop)
    out.update(centre=tuple(map(float, centre)), radius=float(radius), plane=names)
    return out
