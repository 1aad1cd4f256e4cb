r"""The 1-D EP search: certified sign changes of the wave indicator along one coordinate.

With a real characteristic polynomial the EPs of a one-parameter family (a constant at
one q, or the path coordinate ``s``) are the sign changes of the wave indicator (the
stable discriminant :math:`(D_{00}-D_{11})^2 + 4D_{01}D_{10}` for 2x2). The family is
evaluated once, batched, on the whole scan (:class:`_Family`); each sign change is
refined to round-off (a bracketed Newton step on the stable discriminant for a 2x2
constant scan, Brent's method otherwise) and certified (:func:`judge._certify_many`).

A constant scan needs two evaluations of D only: D is linear in every constant
(``conventions``: the bond stiffness is :math:`k\,1 + k^o\varepsilon`), so
:math:`D(x) = D_0 + x D_1` exactly, with :math:`D_0` at x = 0 and :math:`D_1` the
coefficient of x. A third evaluation at the bracket's midpoint checks it to round-off.
The hot case (a one-site lattice, every argument plain: :func:`one_point`, which
:func:`~oddbands.exceptional.find_exceptional_points` calls first) reads
D0 and D1 from one call of the lattice's coefficient function (linearity checked
symbolically once) and the scan's roots from a few of its values
(:meth:`AffinePair.scan_roots`, the full scan's roots bit for bit); anything else takes
the general route, which validates and words any error.
"""
from __future__ import annotations

import json
import math
from typing import NamedTuple

import numpy as np

from .._cache import cached
from .._layout import _EXACT_INT, _PLAIN, scalar_values
from ..bz import bz_path
from ..numeric import as_wavevectors, bracket_numbers, check_parameters, numeric_dynamical_matrix
from .polynomial import _disc2, _wave_indicator_from_eigs, compiled_matrices
from .affine import AffinePair, lattice_facts, linspace_points, point_entries
from .judge import _certify_many, _reference_scale
from .results import _ep_dataset, _ep_table

_EPS = np.finfo(float).eps
_F64 = np.dtype(np.float64)


@cached(maxsize=64)
def scan_points(lo, hi, n):
    """``numpy.linspace(lo, hi, n)``, read-only and cached (a repeated bracket is the rule)."""
    return np.linspace(lo, hi, n)


def _path_point(path_q, s):
    """Wavevector at path coordinate ``s`` on a bz_path DataArray (piecewise linear)."""
    sv = path_q["s"].values
    qv = path_q.values
    return np.stack([np.interp(s, sv, qv[:, 0]), np.interp(s, sv, qv[:, 1])], axis=-1)


class _Family(NamedTuple):  # a NamedTuple: built on every search, ~5x cheaper than a frozen dataclass
    """A one-parameter family of matrices on the bracket [lo, hi].

    ``matrices(xs)`` maps coordinates (any shape) to D (..., m, m); ``ref(xs)`` gives the
    reference norm ‖D‖ at a generic wavevector (the scale of "D ≈ 0") there; ``affine``
    holds the entries (e0, e1, g0, g1) of D0, D1, Dg0, Dg1 when D(x) = D0 + x D1 and
    D(q_generic, x) = Dg0 + x Dg1 (a constant scan), else None."""

    matrices: object
    ref: object
    lo: float
    hi: float
    clipped: bool
    affine: tuple = None


def _path_family(lattice, q, bracket, fixed):
    """The family along a zone path (``q`` labels or a bz_path) in its coordinate s."""
    path_q = bz_path(lattice, "GMKG" if q is None else q, 2000) if q is None or isinstance(q, (str, list, tuple)) \
        else q
    s_end = float(path_q["s"].values[-1])
    lo, hi = (0.0, s_end) if bracket is None else bracket_numbers(bracket, "region (the bracket of 's')")
    clipped = lo < 0 or hi > s_end
    lo, hi = max(lo, 0.0), min(hi, s_end)  # the path ends there: no extrapolation past it
    if not hi > lo:
        raise ValueError(f"bracket {bracket!r} lies outside the path, whose coordinate runs over [0, {s_end}]")
    values = check_parameters(lattice, fixed)
    ref = _reference_scale(lattice, fixed)

    def matrices(xs):  # validated once, above
        return compiled_matrices(lattice, _path_point(path_q, np.asarray(xs, float)), values)

    return _Family(matrices, lambda xs: np.full(np.shape(xs), ref), lo, hi, clipped)


def _constant_family(lattice, vary, q, bracket, fixed):
    """The family D(x) = D0 + x D1 of one constant ``vary`` at one wavevector ``q``, from
    five evaluations of D: at q with x = 0 and with only x = 1 set, the same at the
    generic wavevector of the reference norm, and at q with x = the midpoint (the check).
    ``affine`` holds their entries (e0, e1, g0, g1) (:class:`AffinePair`)."""
    if bracket is None:
        raise ValueError(f"give a bracket (lo, hi) for {vary!r}")
    lo, hi = bracket_numbers(bracket, f"region (the bracket of {vary!r})")
    facts = lattice_facts(lattice)  # names, generic q: looked up once, by identity
    names = facts.names
    if vary not in names:
        raise ValueError(f"vary must be 's' or one of {list(names)}, got {vary!r}")
    q = as_wavevectors(q)
    if q.size != 2:
        raise ValueError(f"a scan of {vary!r} takes one wavevector q (2,), got shape {q.shape}")
    q = q.reshape(2)
    given = {**fixed, vary: 0.0}
    values = scalar_values(lattice, given)  # plain finite numbers: no numpy round trip
    if values is None:  # anything else: validated (and refused) in the general words
        values = check_parameters(lattice, given, names)
        for p, v in values.items():
            if v.ndim:
                raise ValueError(f"find_exceptional_points takes scalar parameters; {p} has shape {v.shape}")
    mid = 0.5 * (lo + hi)
    # rows: q at x = 0, q with only x = 1, the generic q likewise, q at the midpoint
    j = names.index(vary)
    base = [float(values[p]) for p in names]
    unit = [0.0] * len(names)
    unit[j] = 1.0
    at_mid = list(base)
    at_mid[j] = mid
    qq, qg = tuple(q.tolist()), tuple(facts.generic_q.tolist())
    e0, e1, g0, g1, emid = point_entries(lattice, (qq, qq, qg, qg, qq), (base, unit, base, unit, at_mid))
    err = max(abs(w - (u + mid * v)) for u, v, w in zip(e0, e1, emid))
    if not err <= 64 * _EPS * (max(map(abs, e0)) + abs(mid) * max(map(abs, e1))):
        # not linear to round-off (never for odd springs): evaluate D directly instead
        f, qg = numeric_dynamical_matrix(lattice), facts.generic_q
        return _Family(lambda xs: f(q, **{**fixed, vary: np.asarray(xs, float)}),
                       lambda xs: np.abs(f(qg, **{**fixed, vary: np.asarray(xs, float)})).max(axis=(-2, -1)),
                       lo, hi, False)
    m = facts.dim

    def matrices(xs):  # the general route (m > 2); a 2x2 scan runs on AffinePair instead
        D0, D1 = (np.array(e, complex).reshape(m, m) for e in (e0, e1))
        return D0 + np.asarray(xs, float)[..., None, None] * D1

    def ref(xs):
        Dg0, Dg1 = (np.array(e, complex).reshape(m, m) for e in (g0, g1))
        return np.abs(Dg0 + np.asarray(xs, float)[..., None, None] * Dg1).max(axis=(-2, -1))

    return _Family(matrices, ref, lo, hi, False, (e0, e1, g0, g1))


def _indicator_of(M):
    """The wave indicator of matrices M (..., m, m): < 0 where a complex pair exists."""
    if M.shape[-1] == 2:
        return _disc2(M).real
    return _wave_indicator_from_eigs(np.linalg.eigvals(M))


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


def sign_change_roots(g, lo, hi, n_scan, g_many=None):
    """Zeros of a real function ``g`` on [lo, hi]: the sign changes of an ``n_scan``-step
    scan, each refined to round-off by Brent's method (exact zeros of the scan kept).
    ``g_many``, if given, evaluates g on the whole scan (an array) at once."""
    from scipy import optimize  # here, not at import: scipy.optimize costs ~0.4 s to load
    xs = np.linspace(lo, hi, n_scan + 1)
    vals = np.asarray(g_many(xs), float) if g_many is not None else np.array([g(x) for x in xs])
    return _roots_from_scan(xs, vals, lambda a, b, ga, gb: optimize.brentq(
        g, a, b, xtol=1e-300, rtol=4 * _EPS, maxiter=500))


def _roots_from_scan(xs, vals, refine):
    """Scan points where the values vanish, and ``refine(a, b, g(a), g(b))`` of each
    interval where they change sign."""
    roots = []
    # candidates: sign g(x_k) sign g(x_k+1) not > 0 (a sign change, a zero at either end, or
    # a NaN); then the zero at x_k itself, or a sign change (a zero at x_k+1 is the next
    # interval's left end). Products of the signs, not of the values: those overflow (a
    # warning) for |g| > 1e154, and where they do not, they have the same signs
    signs = np.sign(vals)
    for k in np.flatnonzero(~(signs[:-1] * signs[1:] > 0)).tolist():
        if vals[k] == 0:
            roots.append(xs[k])
        elif signs[k] * signs[k + 1] < 0:
            roots.append(refine(xs[k], xs[k + 1], vals[k], vals[k + 1]))
    if vals[-1] == 0:
        roots.append(xs[-1])
    return roots


def _family(lattice, vary, q, bracket, fixed):
    """The validated family of a 1-D search: a path or a constant at one wavevector."""
    if vary == "s":
        return _path_family(lattice, q, bracket, fixed)
    return _constant_family(lattice, vary, q, bracket, fixed)


def _plain_pair(v):
    """``(a, b)``, two finite floats, if ``v`` is two real numbers as a user writes them (a
    float64 array of shape (2,) or (1, 2), or a list or tuple of two floats or exact ints),
    else None: anything else takes the general route, which validates it and words any error."""
    if type(v) is np.ndarray:
        shape, dt = v.shape, v.dtype
        if not (shape == (2,) or shape == (1, 2)) or dt is not _F64 and dt != _F64:
            return None
        a, b = v.tolist() if len(shape) == 1 else v.tolist()[0]
    elif type(v) in (list, tuple) and len(v) == 2:
        a, b = v
        if not (type(a) in _PLAIN or type(a) is int and abs(a) <= _EXACT_INT) or \
                not (type(b) in _PLAIN or type(b) is int and abs(b) <= _EXACT_INT):
            return None
        a, b = float(a), float(b)
    else:
        return None
    return (a, b) if math.isfinite(a) and math.isfinite(b) else None


def _point_pair(lattice, vary, q, bracket, fixed):
    r"""The hot case of a 1-D search, a constant ``vary`` of a one-site lattice at one
    wavevector with every argument plain, as ``(AffinePair, lo, hi)``; None for anything
    else (the general :func:`_constant_family` then validates and words any error).

    D(x) = D0 + x D1 from one call of the lattice's coefficient function
    (:func:`affine.point_coefficients`): :math:`D_1 = C_x(q)`,
    :math:`D_0 = \sum_{p \ne x} p\,C_p(q)`, and the same at the generic wavevector (a
    constant of the lattice). No midpoint check: linearity was checked symbolically."""
    facts = lattice_facts(lattice)
    pc = facts.coefficients
    names = facts.names
    if pc is None or vary not in names or len(fixed) != len(names) - 1:
        return None
    qq, lohi = _plain_pair(q), _plain_pair(bracket)
    if qq is None or lohi is None or not lohi[1] > lohi[0]:
        return None
    at, gen = pc.at(*qq), pc.generic
    e0 = g0 = (0.0, 0.0, 0.0, 0.0)
    first = True
    for i, p in enumerate(names):  # written out per entry: tuple(generator) costs ~1 µs a tuple
        j = 4 * i
        if p == vary:
            e1, g1 = (at[j], at[j + 1], at[j + 2], at[j + 3]), gen[j:j + 4]
            continue
        v = fixed.get(p)
        if not (type(v) in _PLAIN or type(v) is int and abs(v) <= _EXACT_INT) or not math.isfinite(v):
            return None
        v = float(v)
        if first:  # the first term alone (0 + v c is v c)
            e0 = (v * at[j], v * at[j + 1], v * at[j + 2], v * at[j + 3])
            g0 = (v * gen[j], v * gen[j + 1], v * gen[j + 2], v * gen[j + 3])
            first = False
        else:
            e0 = (e0[0] + v * at[j], e0[1] + v * at[j + 1], e0[2] + v * at[j + 2], e0[3] + v * at[j + 3])
            g0 = (g0[0] + v * gen[j], g0[1] + v * gen[j + 1], g0[2] + v * gen[j + 2], g0[3] + v * gen[j + 3])
    return AffinePair.of_floats(e0, e1, g0, g1), lohi[0], lohi[1]


def _fixed_json(fixed):
    """``json.dumps({k: float(v) for k, v in fixed.items()})``, written out (the same text:
    names through json's own string encoder, floats by ``float.__repr__``, as json does for
    finite floats) at a tenth of the cost; non-finite values through json itself."""
    vals = [float(v) for v in fixed.values()]
    if not all(map(math.isfinite, vals)):
        return json.dumps(dict(zip(fixed, vals)))
    keys = _json_keys(tuple(fixed))
    if len(vals) == 1:  # the one-constant call of a two-constant lattice
        return "{" + keys[0] + float.__repr__(vals[0]) + "}"
    return "{" + ", ".join([k + float.__repr__(v) for k, v in zip(keys, vals)]) + "}"


@cached(maxsize=64)
def _json_keys(names):
    """``'"name": '`` for each name, as json writes a key (its own string encoder)."""
    return tuple(json.encoder.encode_basestring_ascii(k) + ": " for k in names)


def one_point(lattice, vary, q, bracket, n_scan, fixed):
    """:func:`_find_1d`'s result for its hot case (:func:`_point_pair`: a constant of a
    one-site lattice at one plain q, every argument plain), or None for anything else."""
    hot = _point_pair(lattice, vary, q, bracket, fixed)
    if hot is None or type(n_scan) is not int:
        return None
    pair, lo, hi = hot
    return _pair_result(lattice, vary, pair, lo, hi, n_scan + 1, False, fixed)


def _pair_result(lattice, vary, pair, lo, hi, n, clipped, fixed):
    """The result of a 2x2 constant scan of ``n`` points on [lo, hi] (:class:`AffinePair`):
    the scan's roots from a few of its values where that is shown exact, else from all of
    them, each certified in closed form."""
    grid = linspace_points(lo, hi, n)
    roots = None if grid is None else pair.scan_roots(grid)
    unit = 1.0
    if roots is None:
        pair, unit = _unit_pair(pair, lo, hi)
        xs = scan_points(lo, hi, n)
        roots = _roots_from_scan(xs, pair.discriminant(xs).real, pair.root)
    floats, eigenvalues, rejected = [], [], []
    width = hi - lo
    for r in roots:
        r = float(r)
        cert = pair.certificate(r, abs(r) if abs(r) > width else width)  # max(|r|, hi - lo)
        if type(cert) is str:
            rejected.append({vary: r, "reason": cert})
        else:
            floats.append((r, *cert[:4]))
            eigenvalues.append(cert[4] if unit == 1.0 else cert[4] * unit)
    return _ep_table(lattice, (vary,), floats, eigenvalues, [0] * len(floats),
                     {"bracket": [lo, hi], "clipped_to_path": int(clipped),
                      "rejected": json.dumps(rejected) if rejected else "[]", "real_on_scan": 1,
                      "fixed": _fixed_json(fixed), "message": ""})


#: log2 of the largest scan value the rescaled scan of :func:`_unit_pair` allows: finite
#: with room for the rounding, and as large as that, so that the values at the small end
#: of a bracket spanning 1 to 1e300 stay normal numbers (they are ~2^1016 / M there)
_LOG2_TOP = 1016


def _unit_pair(pair, lo, hi):
    r"""``(pair, 1.0)`` where the scan of the stable discriminant
    :math:`g = (\alpha_0 + x\alpha_1)^2 + 4(b_0 + xb_1)(c_0 + xc_1)` on [lo, hi] is finite by
    bound: :math:`M = (|\alpha_1|X + |\alpha_0|)^2 + 4(|b_1|X + |b_0|)(|c_1|X + |c_0|)`,
    X = max(|lo|, |hi|), below :math:`2^{1016}` (then no value overflows: the scan as it
    always was). Else (a bracket ~1e154 times the constants' scale or wider, as
    ``k=1e-300`` with ``ko`` in (0.1, 5), which scale_free makes O(1) and 1e300) the pair
    with every entry times :math:`2^{-s}`, its scan values then :math:`2^{-2s} g` (a power of
    two: exact, barring underflow) below :math:`2^{1016}`, and :math:`2^s`, the unit of
    its eigenvalues. The signs of g, its roots and the certificate (ratios of entries) are
    the same for both; only the eigenvalue scales."""
    X = abs(lo) if abs(lo) >= abs(hi) else abs(hi)
    t = math.frexp(X)[1]  # M in units of 4^t, which stay finite for any finite X (entries O(1))
    (a0, b0, c0, d0), (a1, b1, c1, d1) = pair.e0, pair.e1
    Y = math.ldexp(X, -t)
    m = abs(a1 - d1) * Y + math.ldexp(abs(a0 - d0), -t)
    Mt = m * m + 4 * (abs(b1) * Y + math.ldexp(abs(b0), -t)) * (abs(c1) * Y + math.ldexp(abs(c0), -t))
    if not 0 < Mt < math.inf:  # D = 0 (no scale to set), or entries beyond any constant's scale
        return pair, 1.0
    s = (2 * t + math.frexp(Mt)[1] - _LOG2_TOP + 1) // 2  # M 4^-s <= 2^1016
    if s <= 0:
        return pair, 1.0
    f = 2.0 ** -s  # (s <= ~530: a normal number)
    e0, e1, g0, g1 = ([u * f for u in e] for e in (pair.e0, pair.e1, pair.g0, pair.g1))
    return AffinePair(tuple(e0), tuple(e1), tuple(g0), tuple(g1)), 2.0 ** s


def _find_1d(lattice, vary, q, bracket, n_scan, fixed, only_if_real=False):
    """The sign-change scan of :func:`find_exceptional_points` over one coordinate; with
    ``only_if_real``, None unless the characteristic polynomial is real all along the scan
    (:func:`_real_on_scan`)."""
    if vary != "s" and not only_if_real:
        found = one_point(lattice, vary, q, bracket, n_scan, fixed)
        if found is not None:
            return found
    fam = _family(lattice, vary, q, bracket, fixed)
    if only_if_real and not _real_on_scan(fam.matrices, fam.lo, fam.hi):
        return None
    lo, hi = fam.lo, fam.hi
    n = int(n_scan) + 1
    if fam.affine is not None and len(fam.affine[0]) == 4:
        return _pair_result(lattice, vary, AffinePair(*fam.affine), lo, hi, n, fam.clipped, fixed)
    from scipy import optimize  # here, not at import (~0.4 s): the 2x2 constant scan needs none

    def g(x):
        return float(_indicator_of(fam.matrices(x)))

    xs = scan_points(lo, hi, n)
    roots = np.array(_roots_from_scan(xs, _indicator_of(fam.matrices(xs)), lambda a, b, ga, gb: optimize.brentq(
        g, a, b, xtol=1e-300, rtol=4 * _EPS, maxiter=500)), float)
    verdicts = _certify_many(fam.matrices, roots, np.maximum(np.abs(roots), hi - lo), fam.ref(roots))
    records, rejected = [], []
    for r, (sig, why) in zip(roots, verdicts):
        if sig is None:
            rejected.append({vary: float(r), "reason": why})
        else:  # (each certificate's dict is a fresh one: completed in place)
            sig["coords"], sig["charge"] = (float(r),), 0
            records.append(sig)
    return _ep_dataset(lattice, (vary,), records,
                       {"bracket": [lo, hi], "clipped_to_path": int(fam.clipped),
                        "rejected": json.dumps(rejected) if rejected else "[]", "real_on_scan": 1,
                        "fixed": _fixed_json(fixed), "message": ""})
