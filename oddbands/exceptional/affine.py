r"""A 2x2 constant scan in closed form: D(x) = D0 + x D1, root and certificate in scalars.

A one-constant scan at one q is the hot case of :func:`find_exceptional_points` (tens of
microseconds in all). D is linear in every constant, so the family is fixed by two
matrices, and for 2x2 everything the search needs has a closed form in their entries:
the stable discriminant :math:`g(x) = (\alpha_0 + \alpha_1 x)^2 + 4(b_0 + b_1x)(c_0 + c_1x)`,
:math:`\alpha = D_{00} - D_{11}`, :math:`b = D_{01}`, :math:`c = D_{10}` (a quadratic, so
a bracketed Newton iteration converges in a few steps), the eigenvalue condition number
of :func:`oddbands.accuracy.condition_2x2`, and so :func:`judge._judge`'s verdict and
:func:`judge.ep_signatures`' signatures. :class:`AffinePair` evaluates them in Python
complex arithmetic (a numpy call per scalar costs more than the arithmetic); the tests
check it against the batched and the general routes. For a one-site lattice the entries
of D0 and D1 at any q come from one call (:func:`point_coefficients`, D = Σ_p p C_p), and
the scan's sign changes from the values around the quadratic's roots
(:meth:`AffinePair.scan_roots`).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._cache import cached_by_identity
from .._scale import unit_lattice
from ..numeric import numeric_dynamical_matrix
from .polynomial import compiled_matrices, real_characteristic_polynomial
from .judge import EXPONENT_TOL, generic_wavevector

_EPS = float(np.finfo(float).eps)
#: Offsets of the splitting fit, in units of the scan's scale (as ep_signatures').
_DELTAS = tuple(10.0 ** k for k in range(-10, -3))
# the fit's abscissae log(scale δ) centred: log(δ) - mean log(δ), whatever the scale
_LOG_DX = tuple(math.log(d) - sum(map(math.log, _DELTAS)) / len(_DELTAS) for d in _DELTAS)
_LOG_SXX = sum(u * u for u in _LOG_DX)
_HEAD_DELTAS = _DELTAS[:-1]  # the largest offset's splitting is the side's end, computed first


class LatticeFacts(NamedTuple):
    """What a one-point search reads of its lattice on every call, looked up by identity
    (:func:`lattice_facts`): parameter names (sorted), whether the characteristic
    polynomial is real, the generic wavevector of the reference norm, the compiled entries
    of D(q) (``raw(qx, qy, *values)``, row-major, or None), m, the scalar entries and point
    coefficients of a one-site lattice (or None), and the unit L of :func:`~oddbands._scale.unit_lattice`."""

    names: tuple
    real: bool
    generic_q: np.ndarray
    raw: object
    dim: int
    scalar: object = None
    coefficients: object = None
    unit_length: float = 1.0


@cached_by_identity(maxsize=128)
def lattice_facts(lattice) -> LatticeFacts:
    """:class:`LatticeFacts` of ``lattice``: one dict lookup per call instead of a value-keyed
    cache per fact, each of which hashes the lattice's sympy geometry (3-5 µs)."""
    raw = getattr(numeric_dynamical_matrix(lattice), "_func", None)
    generic_q = generic_wavevector(lattice)
    return LatticeFacts(tuple(lattice.parameters), bool(real_characteristic_polynomial(lattice)),
                        generic_q, raw, lattice.dim, _scalar_entries(lattice), point_coefficients(lattice, generic_q),
                        unit_lattice(lattice)[1])


class PointCoefficients(NamedTuple):
    r"""D(q) of a one-site lattice as :math:`\sum_p p\,C_p(q)`, one term per constant p
    (D is linear in every constant: ``conventions``' bond stiffness :math:`k\,1 + k^o\varepsilon`).

    ``at(qx, qy)`` returns the entries of every :math:`C_p` (row-major, p in the lattice's
    parameter order: 4P Python floats) from one call; ``generic`` holds them at the generic
    wavevector of the reference norm (a constant of the lattice, computed once)."""

    at: object
    generic: tuple


def point_coefficients(lattice, generic_q):
    r""":class:`PointCoefficients` of a one-site lattice with real D, or None (more sites, a D
    with complex entries, or one not linear in its constants).

    :math:`C_p = \partial D/\partial p` of sympy's D (the stable sin² entries), printed
    for the ``math`` module with common subexpressions shared, so that a one-point search
    reads D at its q for every value of the scanned constant from a single call;
    linearity, :math:`D = \sum_p p\,C_p`, is checked symbolically here, once."""
    if lattice.dim != 2:
        return None
    import sympy as sp  # already loaded: _scalar_entries printed the same D

    from ..symbolic import dynamical_matrix, parameter_symbol, wavevector_symbols

    D = dynamical_matrix(lattice)
    if D.has(sp.I):
        return None
    syms = [parameter_symbol(p) for p in lattice.parameters]
    parts = [D.diff(s) for s in syms]
    rest = D - sum((s * C for s, C in zip(syms, parts)), sp.zeros(2, 2))
    if any(sp.expand(e) != 0 for e in rest) or any(C.has(*syms) for C in parts):
        return None
    at = sp.lambdify(wavevector_symbols(), [e for C in parts for e in C], modules="math", cse=True)
    return PointCoefficients(at, tuple(float(v) for v in at(*(float(c) for c in generic_q))))


def _scalar_entries(lattice):
    """The entries of a one-site lattice's D(q) as one function of Python floats,
    ``f(qx, qy, *values) -> [D00, D01, D10, D11]`` (sympy's cell-gauge D printed for the
    ``math`` module, common subexpressions shared), or None (more sites, or a D with
    complex entries). A one-point search evaluates D at five points: numpy's per-call cost
    on arrays of five (~1 µs an operation) is most of that, the float arithmetic ~1 µs."""
    if lattice.dim != 2:
        return None
    import sympy as sp  # already loaded: numeric_dynamical_matrix lambdified the same D

    from ..symbolic import dynamical_matrix, parameter_symbol, wavevector_symbols

    D = dynamical_matrix(lattice)
    if D.has(sp.I):
        return None
    args = (*wavevector_symbols(), *(parameter_symbol(p) for p in lattice.parameters))
    return sp.lambdify(args, list(D), modules="math", cse=True)


def point_entries(lattice, qs, rows):
    """:func:`compiled_entries` at a few points in float arithmetic where
    :func:`_scalar_entries` applies (the same expressions, rounded by ``math`` instead of
    numpy: equal to a few ulps), else :func:`compiled_entries`. ``qs``: k (qx, qy) pairs of
    floats; ``rows``: k tuples of parameter values in the lattice's order (validated)."""
    f = lattice_facts(lattice).scalar
    if f is None:
        names = lattice_facts(lattice).names
        return compiled_entries(lattice, np.array(qs, float),
                                {p: np.array([r[i] for r in rows], float) for i, p in enumerate(names)})
    return [tuple(f(qx, qy, *r)) for (qx, qy), r in zip(qs, rows)]


class LinspacePoints:
    """The points of ``numpy.linspace(lo, hi, n)`` one at a time, the same numbers, without
    the array (a new bracket per call is common: a q-dependent bracket; the array and its
    cache entry cost more than the few points :meth:`AffinePair.scan_roots` reads).
    linspace's formula: point k < n - 1 is fl(fl(k step) + lo), step = fl(fl(hi - lo)/(n - 1)),
    the last one hi. ``len`` and ``item(k)`` as for the array."""

    __slots__ = ("lo", "hi", "step", "n")

    def __init__(self, lo, hi, n):
        self.lo, self.hi, self.n = lo, hi, n
        self.step = (hi - lo) / (n - 1)

    def __len__(self):
        return self.n

    def item(self, k):
        return self.hi if k == self.n - 1 else k * self.step + self.lo


_LINSPACE_CHECKED = []  # [True] once this numpy's linspace is shown to be that formula


def linspace_points(lo, hi, n):
    """:class:`LinspacePoints` of the scan, or None where it would not be linspace's numbers
    (fewer than 2 points, a subnormal step, which linspace treats apart, or a numpy whose
    linspace differs from the formula: checked once, on two scans, bit for bit)."""
    if not _LINSPACE_CHECKED:
        _LINSPACE_CHECKED.append(all(
            np.linspace(a, b, m).tolist() == [LinspacePoints(a, b, m).item(k) for k in range(m)]
            for a, b, m in ((0.3, 1.0, 401), (-2.7, 3.1e-3, 57))))
    if n < 2 or not _LINSPACE_CHECKED[0]:
        return None
    grid = LinspacePoints(float(lo), float(hi), n)
    return grid if grid.step != 0 and math.isfinite(grid.step) else None


def compiled_entries(lattice, qs, values):
    """The entries of D, row by row, at k points: wavevectors qs (k, 2) and constants
    ``values`` (name -> (k,) array), already validated at the entry, as k tuples of Python
    complex numbers (:func:`oddbands.exceptional.polynomial.compiled_matrices`'s numbers,
    without the (k, m, m) array in between)."""
    qs = np.asarray(qs, float)
    facts = lattice_facts(lattice)
    mm = facts.dim * facts.dim
    if facts.raw is not None:
        entries = facts.raw(qs[:, 0], qs[:, 1], *(np.asarray(values[p], float) for p in facts.names))
        if isinstance(entries, (list, tuple)) and len(entries) == mm:
            cols = np.empty((mm, len(qs)), dtype=complex)
            for k, e in enumerate(entries):
                cols[k] = e  # constant entries broadcast, as in compiled_matrices
            return [tuple(row) for row in cols.T.tolist()]
    return [tuple(row) for row in compiled_matrices(lattice, qs, values).reshape(len(qs), -1).tolist()]


def _kappa(a, b, c, d):
    """κ of both eigenvalues of [[a, b], [c, d]] and κ·gap (``accuracy.condition_2x2``)."""
    disc = abs((a - d) * (a - d) + 4 * b * c)
    nb = 0.5 * abs(a - d) ** 2 + abs(b) ** 2 + abs(c) ** 2
    kg = math.sqrt(0.5 * disc + nb)
    return (kg / math.sqrt(disc) if disc > 0 else math.inf), kg, nb


def _one_signed(abc, p, q, T, slack):
    """+1 (-1) if the quadratic :math:`G = Ax^2 + Bx + C` exceeds T (is below -T) all over
    [p, q], shown by its range there (the values at the ends, and at the vertex if it may
    lie inside: within ``slack`` of [p, q], the rounding of -B/2A), else 0."""
    A, B, C = abc
    gp, gq = (A * p + B) * p + C, (A * q + B) * q + C
    # min(u, w) and max(u, w) written out (the first unless the second is strictly beyond,
    # as the builtins decide, NaN included): the builtins' argument parsing costs more
    lo, hi = (gq if gq < gp else gp), (gq if gq > gp else gp)
    if A != 0:
        v = -B / (2 * A)
        if p - slack <= v <= q + slack:
            gv = (A * v + B) * v + C
            lo, hi = (gv if gv < lo else lo), (gv if gv > hi else hi)
    if not (math.isfinite(lo) and math.isfinite(hi)):  # an overflow in A p (a tiny bracket, huge A)
        return 0
    return 1.0 if lo > T else -1.0 if hi < -T else 0


def _points_around_roots(A, B, C, x_lo, step, n):
    """Sorted indices of the two scan points (of ``x_lo + k step``, k = 0…n) around each real
    root of :math:`Ax^2 + Bx + C` (a NaN or inf root: none)."""
    guesses = []
    if A != 0:
        disc = B * B - 4 * A * C
        if disc >= 0:
            h = -0.5 * (B + math.copysign(math.sqrt(disc), B))
            guesses = [h / A, C / h] if h != 0 else [0.0]
    elif B != 0:
        guesses = [-C / B]
    pts = set()
    for r in guesses:
        u = (r - x_lo) / step
        if -1 < u < n + 1:
            k = math.floor(u)
            k = 0 if k < 0 else n - 1 if k > n - 1 else k
            pts.update((k, k + 1))
    return sorted(pts)


def _run_signs(abc, at, pts, n, T, slack, x_lo, x_hi):
    """``{k: ±1}`` at the ends of the runs of scan points 0…n between the evaluated ``pts``,
    each run shown by :func:`_one_signed` to keep one sign; None where one cannot be shown.
    ``x_lo``, ``x_hi``: the points 0 and n, known already."""
    sign = {}
    k1 = 0  # the first point of the run that ends before the next evaluated point
    for k2 in (*pts, n + 1):
        if k1 <= k2 - 1:  # (else no run between two evaluated points)
            side = _one_signed(abc, x_lo if k1 == 0 else at(k1), x_hi if k2 == n + 1 else at(k2 - 1), T, slack)
            if side == 0:
                return None
            sign[k1] = sign[k2 - 1] = side  # the ends: where runs meet evaluated points
        k1 = k2 + 1
    return sign


class AffinePair:
    """The 2x2 family D0 + x D1 (and Dg0 + x Dg1 at the generic wavevector of the
    reference norm), each given by its entries (a, b, c, d) as Python complex numbers.
    (A slotted class: one is built per search, and a frozen dataclass's ``__init__``
    costs a few µs of a one-point search's ~100.)"""

    __slots__ = ("e0", "e1", "g0", "g1", "_real")

    def __init__(self, e0, e1, g0, g1):
        self.e0, self.e1, self.g0, self.g1 = e0, e1, g0, g1
        # Real entries (every one-site lattice): the certificate's arithmetic in floats. With
        # every imaginary part exactly 0 each complex product and sum has the same real part,
        # bit for bit, and only moduli of it are used (squares written as products: a
        # complex ** 2 is one); the eigenvalue stays complex arithmetic.
        every = e0 + e1 + g0 + g1
        if all(type(u) is float for u in every):  # point_entries' float route: real already
            self._real = (e0, e1, g0, g1)
            return
        self._real = None if any(u.imag for u in every) else (
            tuple(u.real for u in e0), tuple(u.real for u in e1), tuple(u.real for u in g0), tuple(u.real for u in g1))

    @classmethod
    def of_floats(cls, e0, e1, g0, g1):
        """The pair of four tuples of Python floats (a real D: :func:`point_coefficients`),
        without the type check of ``__init__``."""
        self = object.__new__(cls)
        self.e0, self.e1, self.g0, self.g1 = e0, e1, g0, g1
        self._real = (e0, e1, g0, g1)
        return self

    def __repr__(self):
        return f"AffinePair(e0={self.e0}, e1={self.e1}, g0={self.g0}, g1={self.g1})"

    def entries(self, x):
        """(a, b, c, d) of D(x) as Python complex numbers."""
        return tuple(u + x * v for u, v in zip(self.e0, self.e1))

    def discriminant(self, xs):
        """The stable discriminant at scan points xs (array), batched. Real entries (every
        one-site lattice) are scanned in real arithmetic: with every imaginary part exactly
        0 the complex products have the same real parts, bit for bit, at a third the cost."""
        (a0, b0, c0, d0), (a1, b1, c1, d1) = self.e0, self.e1
        if not any(u.imag for u in self.e0 + self.e1):
            a0, b0, c0, d0, a1, b1, c1, d1 = (u.real for u in self.e0 + self.e1)
        # al² + 4bc in place (three arrays, not nine): 4(b0 + x b1) = 4b0 + x(4b1) exactly
        # (a power of two), so these are the bits of the formula as written
        al = xs * (a1 - d1)
        al += a0 - d0
        bc = xs * (4 * b1)
        bc += 4 * b0
        c = xs * c1
        c += c0
        bc *= c
        al *= al
        al += bc
        return al

    def scan_roots(self, xs):
        r"""The roots :func:`scan._roots_from_scan` finds from :meth:`discriminant` on the scan
        points ``xs`` (the (n,) array, or its :class:`LinspacePoints`), the same numbers bit for bit, from a
        few scan values instead of all of them; None where that cannot be shown (complex
        entries, an extreme scale, a near-double root), and the caller scans every point.

        The scan's value at x is fl(al² + 4bc), al = α0 + xα1, 4b = 4b0 + x(4b1),
        c = c0 + xc1; in exact arithmetic a quadratic :math:`G = Ax^2 + Bx + C`. Only the
        four scan points around each real root of G (and the ends of the runs next to them)
        are evaluated, with the scan's own operations in its order (the same bits). Every
        other run of scan points has one sign and no zero, shown by the range of G over the
        run (its ends, and its vertex if inside) clearing :math:`T = 32\varepsilon M(X)`:
        with :math:`M(x) = (|\alpha_1||x| + |\alpha_0|)^2 + (4|b_1||x| + 4|b_0|)(|c_1||x| + |c_0|)`,
        increasing in |x|, and X = max |xs|, the scan's rounding is below 6εM, that of A, B,
        C below 3εM and that of evaluating G below 5εM. The roots of G only choose where to
        look; a misplaced one fails the range check of its run (then None)."""
        n = len(xs) - 1
        if self._real is None or n < 4:
            return None
        at = xs.item  # a scan point as a Python float (the array's own number)
        (a0, b0, c0, d0), (a1, b1, c1, d1) = self._real[0], self._real[1]
        al0, al1, be0, be1 = a0 - d0, a1 - d1, 4 * b0, 4 * b1
        x_lo, x_hi = at(0), at(n)
        X = abs(x_lo) if abs(x_lo) >= abs(x_hi) else abs(x_hi)  # (both finite)
        m = abs(al1) * X + abs(al0)
        M = m * m + (abs(be1) * X + abs(be0)) * (abs(c1) * X + abs(c0))  # (** 2 raises on overflow)
        if not 1e-250 < M < 1e250:  # relative bounds fail near underflow (and M = 0: D = 0)
            return None
        T = 32 * _EPS * M
        A, B, C = al1 * al1 + be1 * c1, 2 * al0 * al1 + be0 * c1 + be1 * c0, al0 * al0 + be0 * c0
        pts = _points_around_roots(A, B, C, x_lo, (x_hi - x_lo) / n, n)
        sign = _run_signs((A, B, C), at, pts, n, T, 4 * _EPS * X, x_lo, x_hi)
        if sign is None:
            return None

        vals, points, lefts = {}, {}, []  # the scan's values and points where evaluated
        for k in pts:  # the scan's value at each: its operations in its order (_value)
            x = points[k] = at(k)
            al = x * al1 + al0
            vals[k] = al * al + (x * be1 + be0) * (x * c1 + c0)
            # the left ends j of the pairs (j, j + 1) that touch an evaluated point, in scan
            # order (pts ascend, so these do: each new one is past the last or equal to it)
            for j in (k - 1, k):
                if 0 <= j < n and (not lefts or j > lefts[-1]):
                    lefts.append(j)
        roots = []
        for j in lefts:
            g, gn = vals.get(j), vals.get(j + 1)
            if g is None or gn is None:  # one end in a run: its value only if the signs differ
                known, run = (gn, sign[j]) if g is None else (g, sign[j + 1])
                if known * run > 0:
                    continue
                i = j if g is None else j + 1
                x = points[i] = at(i)
                if g is None:
                    g = vals[j] = self._value(x)
                else:
                    gn = vals[j + 1] = self._value(x)
            if not g * gn > 0:
                if g == 0:
                    roots.append(points[j])
                elif g * gn < 0:
                    roots.append(self.root(points[j], points[j + 1], g, gn))
        if vals.get(n) == 0:  # (in a run, x_n is no zero)
            roots.append(x_hi)
        return roots

    def _value(self, x):
        """The scan's value at x (:meth:`scan_roots`' operations in its order), real entries."""
        (a0, b0, c0, d0), (a1, b1, c1, d1) = self._real[0], self._real[1]
        al = x * (a1 - d1) + (a0 - d0)
        return al * al + (x * (4 * b1) + 4 * b0) * (x * c1 + c0)

    def root(self, lo, hi, glo, ghi):
        """The zero of Re g in [lo, hi] (g(lo) g(hi) < 0): Newton from the secant's root,
        a step that leaves the bracket replaced by bisection, to a step of 2 ulps."""
        (a0, b0, c0, d0), (a1, b1, c1, d1) = self.e0, self.e1
        a0, a1 = a0 - d0, a1 - d1
        lo, hi, glo, ghi = float(lo), float(hi), float(glo), float(ghi)
        x = lo - glo * (hi - lo) / (ghi - glo)
        if not -math.inf < x < math.inf:  # glo (hi - lo) overflowed (a scan of |g| ~ 1e300): divide first
            x = lo - glo / (ghi - glo) * (hi - lo)
        for _ in range(2100):  # from far, each step halves the distance at worst: 2^2098 spans the floats
            al, b, c = a0 + a1 * x, b0 + b1 * x, c0 + c1 * x
            gx = (al * al + 4 * b * c).real
            if gx == 0:
                return x
            if (gx < 0) == (glo < 0):
                lo, glo = x, gx
            else:
                hi = x
            dg = (2 * a1 * al + 4 * (b1 * c + c1 * b)).real
            new = x - gx / dg if dg != 0 else 0.5 * (lo + hi)
            if not lo < new < hi:
                new = 0.5 * (lo + hi)
            if abs(new - x) <= 2 * _EPS * abs(x) or hi - lo <= 2 * _EPS * abs(hi):
                return new
            x = new
        return x

    def verdict(self, x):
        """``(exceptional, diabolic)`` at x: :func:`judge._judge_2x2` in scalars."""
        real = self._real
        if real is not None:  # written out: the same operations without three generators
            (a0, b0, c0, d0), (a1, b1, c1, d1), (p0, q0, r0, s0), (p1, q1, r1, s1) = real
            a, b, c, d = a0 + x * a1, b0 + x * b1, c0 + x * c1, d0 + x * d1
            ref = abs(p0 + x * p1)
            for v in (abs(q0 + x * q1), abs(r0 + x * r1), abs(s0 + x * s1)):  # max(...) written out
                if v > ref:
                    ref = v
        else:
            a, b, c, d = self.entries(x)
            ref = max(abs(u + x * v) for u, v in zip(self.g0, self.g1))
        # (builtin min/max of two written as conditionals with their semantics: on this
        # Python each call parses keyword arguments, ~2k instructions)
        norm = math.sqrt(abs(a) ** 2 + abs(b) ** 2 + abs(c) ** 2 + abs(d) ** 2)
        eta = 8 * _EPS * (ref if ref > norm else norm)
        kappa, kg, nb = _kappa(a, b, c, d)
        u, w = kappa * eta if math.isfinite(kappa) else math.inf, 4 * math.sqrt(eta * (kg + eta))
        bound = w if w < u else u
        coalescent = math.sqrt(abs((a - d) * (a - d) + 4 * b * c)) <= 2 * bound
        diag = math.sqrt(nb) <= 8 * bound
        return coalescent and not diag, coalescent and diag

    def _signature_values(self, x0, scale):
        """``(splitting exponent, κ)`` of :meth:`signatures`: the slope of log |λ1 - λ2|
        against log δ over the offsets ``scale δ`` on one side of x0, and κ at the smallest."""
        (a0, b0, c0, d0), (a1, b1, c1, d1) = (self.e0, self.e1) if self._real is None else self._real[:2]
        al0, al1, sqrt, log = a0 - d0, a1 - d1, math.sqrt, math.log
        # the side whose largest offset splits most (+1 on a tie), among the sides that split
        # at every offset: the largest offsets first, then the whole fit of one side only
        # (of the other too only if the first fails to split somewhere)
        big = scale * _DELTAS[-1]
        # |g(x)|^{1/2} at x = x0 + h: al = al0 + x al1, then al² + 4 (b0 + x b1)(c0 + x c1)
        x = x0 + big
        al = al0 + x * al1
        up = sqrt(abs(al * al + 4 * (b0 + x * b1) * (c0 + x * c1)))
        x = x0 + -big
        al = al0 + x * al1
        down = sqrt(abs(al * al + 4 * (b0 + x * b1) * (c0 + x * c1)))
        slope, side = math.nan, 1.0
        for s in ((1.0, -1.0) if up >= down else (-1.0, 1.0)):
            sc = s * scale
            split = [sqrt(abs((u := al0 + z * al1) * u + 4 * (b0 + z * b1) * (c0 + z * c1)))
                     for z in [x0 + sc * dl for dl in _HEAD_DELTAS]]  # (the same operations)
            split.append(up if s > 0 else down)  # s * scale * δ is ±big exactly at the largest
            if min(split) > 0:
                # the least-squares slope over the centred abscissae (sums of lists: C loops)
                y = [log(v) for v in split]
                ym = sum(y) / len(_DELTAS)
                slope, side = sum([u * (v - ym) for u, v in zip(_LOG_DX, y)]) / _LOG_SXX, s
                break
        x = x0 + side * scale * _DELTAS[0]  # (u + x v of each entry, as entries(), in floats if real)
        return slope, _kappa(a0 + x * a1, b0 + x * b1, c0 + x * c1, d0 + x * d1)[0]

    def signatures(self, x0, scale):
        """:func:`judge._signatures_2x2` at one point, in scalars."""
        slope, kappa = self._signature_values(x0, scale)
        c = math.sqrt(max(1 - 1 / kappa**2, 0.0)) if kappa > 0 else 0.0
        return {"splitting_exponent": slope, "petermann": kappa**2, "phase_rigidity": 1 / kappa,
                "condition": (1 + c) * kappa}

    def certificate(self, x0, scale):
        """:meth:`certify` as a tuple: ``(splitting_exponent, petermann, phase_rigidity,
        condition, eigenvalue)``, or the reason it fails (a str)."""
        exceptional, diabolic = self.verdict(x0)
        if not exceptional:
            return "diabolic" if diabolic else "gap does not close"
        slope, kappa = self._signature_values(x0, scale)
        if not abs(slope - 0.5) <= EXPONENT_TOL:
            return f"splitting exponent {slope:.3g}"
        t = 1 - 1 / kappa**2 if kappa > 0 else 0.0
        c = math.sqrt(0.0 if 0.0 > t else t)  # max(t, 0.0)
        (a0, _, _, d0), (a1, _, _, d1) = self.e0, self.e1  # (D's entries at x0, as entries())
        return slope, kappa**2, 1 / kappa, (1 + c) * kappa, complex(0.5 * ((a0 + x0 * a1) + (d0 + x0 * d1)))

    def certify(self, x0, scale):
        """:func:`judge._certify` at one candidate: (signatures with ``eigenvalue``, None)
        or (None, the reason it fails)."""
        cert = self.certificate(x0, scale)
        if type(cert) is str:
            return None, cert
        return dict(zip(("splitting_exponent", "petermann", "phase_rigidity", "condition", "eigenvalue"), cert)), None
