"""A library of lattices of odd springs: one small factory each.

Geometry is exact (sympy). Each factory states its orientation, because the
high-symmetry points of :func:`oddbands.high_symmetry_points` follow it.

Each factory returns its lattice *deferred* (``oddbands.lattice``, "Deferred lattices")
when the lattice constant is an integer or a fraction of moderate size: the exact geometry
is then built by the same code on first access, and until then nothing imports sympy. The
float geometry a deferred lattice hands out is computed here from a table of exact
coefficients (:data:`_FLOATS`), each entry correctly rounded like ``float`` of the sympy
number (tests compare every entry bit for bit).
"""
from __future__ import annotations

import functools
import hashlib
import math
import numbers
import sys
from fractions import Fraction
from pathlib import Path

from ._cache import cached
from .lattice import Bond, Lattice, Recipe, Site, _number

__all__ = ["triangular", "honeycomb", "square", "kagome"]


def _s3():
    import sympy as sp

    return sp.sqrt(3)


def triangular(a=1):
    """Triangular lattice with nearest-neighbour odd springs ``k``, ``ko``.

    ``a1 = a (1, 0)``, ``a2 = a (1/2, √3/2)``; one site; bonds along ``a1``, ``a2`` and
    ``a2 - a1`` (the orientation of the paper's SI matrix A(q)). Lattice spacing ``a``.
    """
    return _make("triangular", a)


def _triangular(a):
    a = _number(a, "lattice spacing a")
    return Lattice(
        vectors=((a, 0), (a / 2, a * _s3() / 2)),
        sites=(Site("A", (0, 0)),),
        bonds=tuple(Bond(*b) for b in _BONDS["triangular"]),
        name="triangular",
    )


def honeycomb(a=1, *, nnn=True):
    """Honeycomb lattice, NN springs ``k1``, ``ko1`` and NNN springs ``k2``, ``ko2``.

    The default ``a = 1`` is the lattice constant, i.e. the *next-nearest-neighbour*
    distance; the NN distance is ``a/√3``. This is the length scale (and the cell, site
    placement and orientation) of the paper's printed honeycomb D(q) (SI Eq. ``hondyn``):
    ``a1 = a (0, 1)``, ``a2 = a (√3/2, -1/2)``, site A at the origin and site B at
    ``a (√3/6, -1/2)``, so one NN bond points along ``-x``. Moduli are scale-free in 2D;
    pass ``a=sqrt(3)`` for a unit NN distance.

    Parameters
    ----------
    a : number
        Lattice constant (NNN distance).
    nnn : bool
        Include the next-nearest-neighbour springs (two triangular sublattices).
    """
    return _make("honeycomb" if nnn else "honeycomb-nn", a)


def _honeycomb(a, name):
    a = _number(a, "lattice constant a")
    s3 = _s3()
    return Lattice(
        vectors=((0, a), (a * s3 / 2, -a / 2)),
        sites=(Site("A", (0, 0)), Site("B", (a * s3 / 6, -a / 2))),
        bonds=tuple(Bond(*b) for b in _BONDS[name]),
        name=name,
    )


def square(a=1, *, diagonals=False):
    """Square lattice, ``a1 = a (1, 0)``, ``a2 = a (0, 1)``.

    Without diagonals the springs are ``k``, ``ko``; with diagonals the edges are ``k1``,
    ``ko1`` and the diagonals ``k2``, ``ko2``.
    """
    return _make("square-diagonals" if diagonals else "square", a)


def _square(a, name):
    a = _number(a, "lattice spacing a")
    return Lattice(
        vectors=((a, 0), (0, a)),
        sites=(Site("A", (0, 0)),),
        bonds=tuple(Bond(*b) for b in _BONDS[name]),
        name=name,
    )


def kagome(a=1):
    """Kagome lattice with NN odd springs ``k``, ``ko``; lattice constant ``a``.

    ``a1 = a (1, 0)``, ``a2 = a (1/2, √3/2)``; sites at ``0``, ``a1/2``, ``a2/2``; bond
    length ``a/2``.
    """
    return _make("kagome", a)


def _kagome(a):
    a = _number(a, "lattice constant a")
    a1, a2 = (a, 0), (a / 2, a * _s3() / 2)
    half = lambda v: (v[0] / 2, v[1] / 2)  # noqa: E731
    return Lattice(
        vectors=(a1, a2),
        sites=(Site("A", (0, 0)), Site("B", half(a1)), Site("C", half(a2))),
        bonds=tuple(Bond(*b) for b in _BONDS["kagome"]),
        name="kagome",
    )


#: Bonds of each lattice as ``(tail, head, cell, k, ko)``.
_BONDS = {
    "triangular": (("A", "A", (1, 0), "k", "ko"), ("A", "A", (0, 1), "k", "ko"), ("A", "A", (-1, 1), "k", "ko")),
    "honeycomb-nn": (("A", "B", (0, 0), "k1", "ko1"), ("A", "B", (1, 0), "k1", "ko1"),
                     ("A", "B", (0, -1), "k1", "ko1")),
    "square": (("A", "A", (1, 0), "k", "ko"), ("A", "A", (0, 1), "k", "ko")),
    "square-diagonals": (("A", "A", (1, 0), "k1", "ko1"), ("A", "A", (0, 1), "k1", "ko1"),
                         ("A", "A", (1, 1), "k2", "ko2"), ("A", "A", (-1, 1), "k2", "ko2")),
    "kagome": (("A", "B", (0, 0), "k", "ko"), ("A", "C", (0, 0), "k", "ko"), ("B", "C", (0, 0), "k", "ko"),
               ("B", "A", (1, 0), "k", "ko"), ("C", "A", (0, 1), "k", "ko"), ("C", "B", (-1, 1), "k", "ko")),
}
_BONDS["honeycomb"] = _BONDS["honeycomb-nn"] + tuple(
    (s, s, cell, "k2", "ko2") for s in ("A", "B") for cell in ((1, 0), (0, 1), (1, 1)))

#: The eager (sympy) build of each lattice name, a function of ``a``.
_EXACT = {"triangular": _triangular, "kagome": _kagome,
          **{n: functools.partial(_honeycomb, name=n) for n in ("honeycomb", "honeycomb-nn")},
          **{n: functools.partial(_square, name=n) for n in ("square", "square-diagonals")}}

_H, _Q, _S = Fraction(1, 2), Fraction(1, 4), Fraction(1, 6)
#: The geometry of each lattice as multiples of ``a``: ``(vectors, {site: position})``, each
#: coordinate ``(c, r)`` meaning ``c √r a`` (the same numbers as the exact builds above).
_FLOATS = {
    "triangular": ((((1, 1), (0, 1)), ((_H, 1), (_H, 3))), {"A": ((0, 1), (0, 1))}),
    "honeycomb": ((((0, 1), (1, 1)), ((_H, 3), (-_H, 1))), {"A": ((0, 1), (0, 1)), "B": ((_S, 3), (-_H, 1))}),
    "square": ((((1, 1), (0, 1)), ((0, 1), (1, 1))), {"A": ((0, 1), (0, 1))}),
    "kagome": ((((1, 1), (0, 1)), ((_H, 1), (_H, 3))),
               {"A": ((0, 1), (0, 1)), "B": ((_H, 1), (0, 1)), "C": ((_Q, 1), (_Q, 3))}),
}
_FLOATS["honeycomb-nn"], _FLOATS["square-diagonals"] = _FLOATS["honeycomb"], _FLOATS["square"]

#: Lattice constants deferred: rationals with |a| in [2^-LOG2_RANGE, 2^LOG2_RANGE] (every
#: check of the eager build passes for them; other inputs are built eagerly, as before).
LOG2_RANGE = 400


def _rational(a):
    """``a`` as a Fraction if it is an int (not bool) or Fraction (not sympy), else None."""
    if isinstance(a, bool) or type(a).__module__.startswith("sympy"):
        return None
    if isinstance(a, Fraction):
        return a
    if isinstance(a, numbers.Integral):
        return Fraction(int(a))
    return None


def _exact_argument(a):
    """Canonical exact text of a lattice constant, as ``_number`` reads it (after it accepted ``a``)."""
    r = _rational(a)
    sp = sys.modules.get("sympy")
    if r is None and sp is not None and isinstance(a, sp.Basic):
        r = Fraction(int(a.p), int(a.q)) if a.is_Rational else None
        return f"rational {r.numerator}/{r.denominator}" if r is not None else f"sympy {sp.srepr(a)}"
    if r is not None:
        return f"rational {r.numerator}/{r.denominator}"
    return f"float {float(a).hex()}"  # _number keeps other reals as 53-bit sympy Floats


def _surd(c, r, a):
    """``c √r a`` correctly rounded to a float, for rationals ``c``, ``a`` and an integer ``r``
    (integer arithmetic: the root to >= 70 bits, with a sticky bit for an inexact root)."""
    x = Fraction(c) * a
    if r == 1 or x == 0:
        return float(x)
    sq = x * x * r  # (c √r a)² exactly
    p, q = sq.numerator, sq.denominator
    k = max(0, 70 - (p.bit_length() - q.bit_length()) // 2)
    num = p << (2 * k)
    n = math.isqrt(num // q)
    inexact = n * n * q != num
    return math.copysign(float(Fraction(2 * n + inexact, 1 << (k + 1))), x)


def _make(name, a):
    """The lattice ``name`` with constant ``a``: deferred when ``a`` is a moderate rational, else built."""
    build = functools.partial(_EXACT[name], a)
    r = _rational(a)
    if r is None or r == 0 or abs(r.numerator.bit_length() - r.denominator.bit_length()) > LOG2_RANGE:
        lat = build()  # validates a, and raises what it always raised
        recipe = Recipe(_key(name, a), build, lat.site_names)
        object.__setattr__(lat, "_recipe", recipe)
        return lat
    vectors, positions = _FLOATS[name]
    recipe = Recipe(_key(name, a), build, tuple(positions),
                    tuple(tuple(_surd(c, s, r) for c, s in v) for v in vectors),
                    tuple(tuple(_surd(c, s, r) for c, s in p) for p in positions.values()),
                    _bond_floats(name, r))
    return Lattice._deferred(recipe, tuple(trusted_bond(*b) for b in _BONDS[name]), name)


def _bond_floats(name, a):
    """Rest bond vectors ``head + n1 a1 + n2 a2 - tail`` of lattice ``name`` correctly rounded,
    from the ``c √r`` coordinates of ``_FLOATS`` (exact in Fractions), or None when a
    coordinate mixes two surds (then the exact lattice gives them)."""
    vectors, positions = _FLOATS[name]
    out = []
    for tail, head, cell, _, _ in _BONDS[name]:
        d = []
        for i in range(2):
            terms = [positions[head][i], (cell[0] * vectors[0][i][0], vectors[0][i][1]),
                     (cell[1] * vectors[1][i][0], vectors[1][i][1]), (-positions[tail][i][0], positions[tail][i][1])]
            sums = {}
            for c, s in terms:
                if c:
                    sums[s] = sums.get(s, 0) + Fraction(c)
            sums = [(c, s) for s, c in sums.items() if c]
            if len(sums) > 1:
                return None
            d.append(_surd(*sums[0], a) if sums else 0.0)
        out.append(tuple(d))
    return tuple(out)


def _key(name, a):
    return f"oddbands.library {name}(a={_exact_argument(a)}) sources {source_fingerprint()}"


@cached(maxsize=1)
def source_fingerprint():
    """Digest of the sources that turn a factory call into geometry (this module,
    ``oddbands/lattice.py`` and its number helpers ``oddbands/_exact.py``): part of every
    :class:`~oddbands.lattice.Recipe` key, so an edited factory never loads a stale kernel."""
    here = Path(__file__).parent
    files = ("lattice.py", "_exact.py", "library.py")
    return hashlib.sha256(b"".join((here / f).read_bytes() for f in files)).hexdigest()[:16]


def trusted_bond(tail, head, cell=(0, 0), k="k", ko="ko"):
    """A :class:`Bond` of the library's fixed tables, without the constructor's checks.

    The checks' reserved-name test reads sympy's namespace, which a deferred lattice must not
    import; the eager build of the same lattice checks the same bonds (tests build it for every
    factory)."""
    bond = object.__new__(Bond)
    for attr, value in zip(("tail", "head", "cell", "k", "ko"), (tail, head, tuple(cell), k, ko)):
        object.__setattr__(bond, attr, value)
    return bond


#: Factories by name, for the command line.
LIBRARY = {
    "triangular": triangular,
    "honeycomb": honeycomb,
    "square": square,
    "square-diagonals": lambda: square(diagonals=True),
    "kagome": kagome,
}
