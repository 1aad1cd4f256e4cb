r"""Exceptional points: discriminants, classification, location, thresholds and charge.

The discriminant of the characteristic polynomial of D(q),
:math:`\mathrm{Disc} = \prod_{i<j}(\lambda_i - \lambda_j)^2`, vanishes where two
eigenvalues coalesce. For a real characteristic polynomial (every library lattice: single
sites give a real D(q), the others are inversion symmetric) it is real, and a coalescing
pair is a complex pair (waves) where its factor is negative and a real pair (overdamped)
where it is positive.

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

import numpy as np
import sympy as sp
import xarray as xr
from scipy import linalg, optimize

from . import conventions
from .bz import bz_grid, bz_path, reciprocal_vectors
from .lattice import Lattice
from .numeric import as_wavevectors, check_parameters, numeric_dynamical_matrix
from .symbolic import dynamical_matrix

__all__ = [
    "KINDS", "discriminant", "discriminant_values", "pair_discriminant", "classify",
    "find_exceptional_points", "ep_signatures", "critical_ratio", "wave_region", "wave_fraction",
    "ep_contour", "discriminant_winding", "ep_charge",
]

#: Classification codes, in order of priority (a point gets the highest that applies).
KINDS = {0: "overdamped", 1: "waves", 2: "exceptional", 3: "diabolic", 4: "unstable"}
_PRIORITY = [4, 2, 3, 1, 0]

#: A pair is coalescent when |its discriminant factor| <= COALESCE_RTOL * max|λ|².
COALESCE_RTOL = 1e-12
#: A coalescent pair is diabolic when its 2x2 compression is λ·1 to this fraction of max|λ|.
DIABOLIC_RTOL = 1e-7
#: Unstable when min Re λ < -STABLE_RTOL * max|λ| (translations sit at 0 ± round-off).
STABLE_RTOL = 1e-12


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


def _classify_matrix(D, ref=0.0):
    """Kind code and diagnostics of one matrix; ``ref`` a scale of D over the zone."""
    info = pair_discriminant(D)
    lam = info["lam"]
    scale = max(np.abs(lam).max(), 1e-12 * ref, np.finfo(float).tiny)
    flags = {}
    flags["unstable"] = bool(lam.real.min() < -STABLE_RTOL * scale)
    coalescent = abs(info["disc"]) <= COALESCE_RTOL * scale**2
    diag = False
    if coalescent:
        B = info["block"]
        if B is None:
            diag = False
        else:
            mu = 0.5 * np.trace(B)
            diag = np.linalg.norm(B - mu * np.eye(2)) <= DIABOLIC_RTOL * scale
    flags["exceptional"] = bool(coalescent and not diag)
    flags["diabolic"] = bool(coalescent and diag)
    d = info["disc"]
    pair_complex = (not coalescent) and (d.real < 0 and abs(d.imag) <= 1e-8 * abs(d))
    i, j = info["pair"]
    rest = [k for k in range(len(lam)) if k not in (i, j)]
    other_complex = bool(rest) and np.abs(lam[rest].imag).max() > 1e-9 * scale
    generic_complex = (not coalescent) and abs(d.imag) > 1e-8 * abs(d) and np.abs(lam.imag).max() > 1e-9 * scale
    flags["waves"] = bool(pair_complex or other_complex or generic_complex)
    code = 0
    for c in _PRIORITY:
        name = KINDS[c]
        if c == 0 or flags.get(name, False):
            code = c
            break
    return code, flags, info


def classify(lattice: Lattice, q, **params):
    """Classify wavevectors as overdamped, waves, exceptional, diabolic or unstable.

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
        unstable and carry waves), and the stable pair discriminant ``pair_discriminant``.
    """
    q = as_wavevectors(q)
    values = check_parameters(lattice, params)
    for p, v in values.items():
        if v.ndim:
            raise ValueError(f"classify takes scalar parameters; {p} has shape {v.shape}")
    f = numeric_dynamical_matrix(lattice)
    D = f(q, **params).reshape(-1, lattice.dim, lattice.dim)
    ref = _reference_scale(lattice, params)
    codes, flags, discs = [], {k: [] for k in ("waves", "exceptional", "diabolic", "unstable")}, []
    for M in D:
        c, fl, info = _classify_matrix(M, ref)
        codes.append(c)
        discs.append(info["disc"])
        for k in flags:
            flags[k].append(fl[k])
    shape = q.shape[:-1]
    dims = _dims(len(shape))
    data = {"kind": (dims, np.array(codes, np.int8).reshape(shape),
                     {"flag_values": np.arange(5, dtype=np.int8), "flag_meanings": " ".join(KINDS.values())})}
    for k, v in flags.items():
        data[k] = (dims, np.array(v, bool).reshape(shape))
    data["pair_discriminant"] = (dims, np.array(discs).reshape(shape))
    return xr.Dataset(data, coords={"qx": (dims, q[..., 0]), "qy": (dims, q[..., 1])},
                      attrs={"lattice": lattice.name, "parameters": json.dumps({p: float(v) for p, v in values.items()}),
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


def find_exceptional_points(lattice: Lattice, vary, q, bracket, n_scan=400, **fixed):
    r"""Parameter values in ``bracket`` where two eigenvalues of D coalesce.

    Parameters
    ----------
    lattice : Lattice
    vary : str
        A parameter name (then ``q`` is one wavevector (2,)), or ``"s"``, the path
        coordinate (then ``q`` is a path: a label string like ``"GMKG"`` or a
        :func:`oddbands.bz_path` DataArray).
    bracket : (float, float)
    n_scan : int
        Scan resolution for sign changes of the wave indicator (each refined by Brent's
        method to round-off, ≲ 1e-15 relative for a simple EP).
    **fixed : float
        Every other parameter.

    Returns
    -------
    xarray.Dataset
        On dim ``ep``: ``value`` (the parameter at the EP), ``eigenvalue`` (the coalesced
        λ), ``kind`` ("exceptional" or "diabolic"), and the signatures of
        :func:`ep_signatures` (``splitting_exponent``, ``petermann``, ``phase_rigidity``,
        ``condition``).
    """
    lo, hi = map(float, bracket)
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise ValueError(f"bracket must be two finite numbers lo < hi, got {bracket!r}")
    if vary == "s":
        path_q = bz_path(lattice, q, 2000) if isinstance(q, (str, list, tuple)) else q
        check_parameters(lattice, fixed)

        def point(x):
            return _path_point(path_q, x), fixed
    else:
        if vary not in lattice.parameters:
            raise ValueError(f"vary must be 's' or one of {list(lattice.parameters)}, got {vary!r}")
        q = as_wavevectors(q)
        check_parameters(lattice, {**fixed, vary: 0.0})

        def point(x):
            return q, {**fixed, vary: x}

    def g(x):
        qq, pp = point(x)
        return float(np.asarray(_indicator(lattice, qq, pp)))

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
    records = []
    f = numeric_dynamical_matrix(lattice)

    def matrix_of(x):
        qq, pp = point(x)
        return f(qq, **pp)

    for r in roots:
        code, flags, info = _classify_matrix(matrix_of(r), _reference_scale(lattice, point(r)[1]))
        sig = ep_signatures(matrix_of, r, scale=max(abs(r), hi - lo))
        block = info["block"] if info["block"] is not None else np.diag(info["lam"][list(info["pair"])])
        records.append((r, 0.5 * np.trace(block),  # the pair's mean: accurate, unlike each λ
                        "diabolic" if flags["diabolic"] else "exceptional", sig))
    ep = np.arange(len(records))
    return xr.Dataset(
        {"value": ("ep", np.array([r[0] for r in records], float)),
         "eigenvalue": ("ep", np.array([r[1] for r in records], complex)),
         "kind": ("ep", np.array([r[2] for r in records], dtype="<U11")),
         **{k: ("ep", np.array([r[3][k] for r in records], float))
            for k in ("splitting_exponent", "petermann", "phase_rigidity", "condition")}},
        coords={"ep": ep},
        attrs={"lattice": lattice.name, "vary": vary, "bracket": [lo, hi],
               "fixed": json.dumps({k: float(v) for k, v in fixed.items()}),
               "conventions": conventions.CONVENTIONS_VERSION},
    )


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
        raise ValueError(f"critical_ratio sets every odd constant to r times its spring constant; "
                         f"give only spring constants {list(fam)}, not {bad}")
    missing = [k for k in fam if k not in fixed]
    if missing:
        raise ValueError(f"critical_ratio needs the spring constants {missing}")
    return {**{k: float(fixed[k]) for k in fam}, **{ko: r * float(fixed[k]) for k, ko in fam.items()}}


def critical_ratio(lattice: Lattice, q, r_max=1e7, **fixed):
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
        r_c on the q dims (with ``s`` for paths).
    """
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


# -- regions of the Brillouin zone -----------------------------------------------------
def wave_region(lattice: Lattice, n=128, **params):
    """Boolean map of the zone where waves propagate, on :func:`oddbands.bz_grid` (n x n)."""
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


def wave_fraction(lattice: Lattice, rtol=1e-4, n0=32, n_max=2048, **params):
    r"""Fraction of the Brillouin zone where waves propagate, with an error estimate.

    Integrates the sign of a smooth wave indicator (the stable discriminant for 2x2) with
    piecewise-linear triangles on periodic n x n grids, n = n0, 2 n0, …, and estimates the
    error from successive values assuming the observed O(h²) convergence (Richardson).
    Stops when the estimate is below ``rtol`` (absolute, as a fraction of the zone).

    Returns
    -------
    xarray.Dataset
        ``value`` (Richardson-extrapolated), ``error`` (its estimate), ``raw`` fractions on
        dim ``n`` and the attr ``converged``.
    """
    check_parameters(lattice, params)
    ns, vals = [], []
    n = n0
    err = np.inf
    value = np.nan
    while n <= n_max:
        grid = bz_grid(lattice, n, folded=False)
        g = _indicator(lattice, grid.values, params)
        vals.append(_negative_fraction(np.asarray(g)))
        ns.append(n)
        if len(vals) >= 2:
            value = vals[-1] + (vals[-1] - vals[-2]) / 3  # h² Richardson
            err = abs(vals[-1] - vals[-2]) / 3
            if err <= rtol:
                break
        n *= 2
    if len(vals) == 1:
        value, err = vals[0], np.inf
    return xr.Dataset({"value": value, "error": err, "raw": ("n", np.array(vals))}, coords={"n": ns},
                      attrs={"lattice": lattice.name, "parameters": json.dumps({k: float(v) for k, v in params.items()}),
                             "converged": int(err <= rtol), "rtol": rtol})


def ep_contour(lattice: Lattice, n=96, **params):
    """EP lines in the zone: zero contours of the wave indicator, refined by Newton steps.

    Contours of the indicator on the periodic reciprocal cell (contourpy), then each vertex
    is moved along the indicator's gradient until it vanishes to round-off (a 1-D Brent
    solve on the normal line). Diabolic zeros (Γ, where D = 0) are dropped.

    Returns
    -------
    xarray.Dataset
        On dim ``point``: ``qx``, ``qy``, ``segment`` (which contour line), ``residual``
        (|indicator| after refinement).
    """
    import contourpy

    check_parameters(lattice, params)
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


def ep_charge(lattice: Lattice, centre, radius, plane=("qx", "qy"), n=64, **params):
    """EP charge: :func:`discriminant_winding` on a circle in a plane of (qx, qy, parameters).

    Parameters
    ----------
    centre : (float, float)
        Centre of the circle in the plane's two variables.
    plane : pair of str
        Two of ``"qx"``, ``"qy"`` and the lattice's parameter names; the rest are fixed by
        ``params`` (and ``q=(qx, qy)`` if only one of them is in the plane).
    """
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
