"""Exact numbers from user input, and their correctly rounded floats (for :mod:`oddbands.lattice`).

A lattice stores its geometry exactly: :func:`_number` turns a Python, numpy or sympy real into
an exact-where-possible sympy number (ints and Fractions exactly, other reals as 53-bit sympy
Floats) and :func:`_vector` a pair of them; :func:`correctly_rounded` is the float nearest an
exact value, the rounding every float view of the geometry uses (a library lattice's floats,
computed without sympy, are bit for bit these). Split from ``lattice.py`` (its size); the names
are re-exported there, which stays their public home. Imports nothing of the package; sympy
only inside the functions that need it.
"""
from __future__ import annotations

import math
import numbers
from fractions import Fraction

__all__ = ["LatticeError", "correctly_rounded"]


class LatticeError(ValueError):
    """A lattice, site or bond that does not describe a valid rest state."""

    __module__ = "oddbands.lattice"  # its public home (re-exported there): reprs and pickles name it so


def _number(x, what):
    """An exact-where-possible sympy number from a Python/numpy/sympy real number."""
    import sympy as sp

    if isinstance(x, (bool, str, bytes)):
        raise TypeError(f"{what} must be a real number, not {type(x).__name__} {x!r}")
    if isinstance(x, sp.Basic):
        if x.free_symbols:
            raise LatticeError(f"{what} must be a number; {x} has free symbols {x.free_symbols}")
        value = x
    elif isinstance(x, Fraction):
        value = sp.Rational(x.numerator, x.denominator)
    elif isinstance(x, numbers.Integral):
        value = sp.Integer(int(x))
    elif isinstance(x, numbers.Real):
        value = sp.Float(float(x))
    else:
        raise TypeError(f"{what} must be a real number, not {type(x).__name__}")
    f = complex(sp.N(value))
    if f.imag != 0 or not math.isfinite(f.real):
        raise LatticeError(f"{what} must be finite and real, got {x!r}")
    return value


def correctly_rounded(c):
    """The float nearest to the exact real number ``c`` (a sympy number or expression, or a
    Python/numpy real), ties to even.

    ``float(c)`` of a sympy expression such as ``23*sqrt(3)/2`` evaluates it at 53 bits and can
    be 1 ulp off; the library's deferred lattices round their geometry correctly, so the eager
    build must too (equal lattices must give bit-identical floats). Rationals round through
    :class:`fractions.Fraction`; other expressions are evaluated with ``evalf`` at increasing
    precision until the interval of its error rounds to a single float.
    """
    if not hasattr(c, "evalf"):
        return float(c)  # Python/numpy numbers: float() of an int or a Fraction rounds correctly
    if c.is_Rational:
        return float(Fraction(int(c.p), int(c.q)))
    if c.is_Float:
        return float(c)  # a Float is a binary number: its double is its nearest
    import sympy as sp

    for dps in (40, 80, 160, 320):
        r = sp.Rational(c.evalf(dps))  # the binary value evalf returned, exactly
        if r == 0:
            return 0.0
        err = abs(r) / 10 ** (dps - 5)  # evalf's error is below 10^(1-dps) relative
        lo, hi = float(Fraction(int((r - err).p), int((r - err).q))), float(Fraction(int((r + err).p), int((r + err).q)))
        if lo == hi:
            return lo
    return float(c.evalf(320))  # a value within 10^-315 relative of a rounding boundary


def _vector(v, what):
    try:
        items = tuple(v)
    except TypeError:
        raise TypeError(f"{what} must be a pair of numbers, got {v!r}") from None
    if len(items) != 2:
        raise LatticeError(f"{what} must have 2 components, got {len(items)}")
    return tuple(_number(c, f"{what}[{i}]") for i, c in enumerate(items))
