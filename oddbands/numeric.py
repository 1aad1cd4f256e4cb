"""Numeric D(q): the one seam between the symbolic matrix and numpy sweeps.

:func:`numeric_dynamical_matrix` lambdifies :func:`oddbands.symbolic.dynamical_matrix`
(common subexpressions eliminated, arguments sorted: ``qx, qy`` then the parameter names
in sorted order) into a :class:`NumericDynamicalMatrix`, a frozen, printable object that
keeps the sympy matrix it was built from. Calling it broadcasts over wavevector arrays of
any shape and over parameter arrays, constant entries included (which ``sympy.lambdify``
alone returns as scalars).

:func:`reference_dynamical_matrix` is the slow, obvious version: an explicit loop over
bonds at one wavevector, using the naive Bloch phases. It exists to test the fast path.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import sympy as sp

from . import conventions
from .lattice import Lattice
from .symbolic import dynamical_matrix, parameter_symbol, qx, qy, translation_basis_matrix

__all__ = [
    "NumericDynamicalMatrix",
    "numeric_dynamical_matrix",
    "numeric_translation_basis_matrix",
    "reference_dynamical_matrix",
    "check_parameters",
    "as_wavevectors",
    "real_array",
]


class ParameterError(ValueError):
    """Parameters that do not match a lattice, or are not finite."""


def check_parameters(lattice: Lattice, params: dict) -> dict:
    """Validate spring constants for ``lattice``.

    Returns ``{name: float ndarray}`` in the lattice's sorted parameter order.

    Raises
    ------
    ParameterError
        A name the lattice does not have, a missing name, or a non-finite value.
    """
    known = lattice.parameters
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise ParameterError(
            f"lattice {lattice.name!r} has no parameter(s) {unknown}; its parameters are {list(known)}"
        )
    missing = [p for p in known if p not in params]
    if missing:
        raise ParameterError(f"lattice {lattice.name!r} needs values for {missing}")
    return {p: real_array(params[p], f"parameter {p}") for p in known}


def bracket_numbers(b, what):
    """``(lo, hi)`` as two finite floats, or a ParameterError naming ``what`` (a string or a
    wrong-length entry is refused, never parsed)."""
    try:
        items = list(b)
    except TypeError:
        items = None
    if items is None or len(items) != 2 or any(isinstance(v, (str, bytes)) for v in items):
        raise ParameterError(f"{what} must be two finite numbers (lo, hi), got {b!r}")
    try:
        lo, hi = (float(v) for v in items)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be two finite numbers (lo, hi), got {b!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise ParameterError(f"{what} must be two finite numbers lo < hi, got {b!r}")
    return lo, hi


def real_array(value, what="value", *, finite=True):
    """``value`` as a finite float ndarray, from numeric input only.

    Numbers, numpy numeric arrays, (nested) sequences of numbers and sympy numbers are
    converted with ``float``; nothing is parsed or evaluated. Text (``str``, ``bytes``,
    numpy string arrays, 0-d included, or sequences holding any) is refused, so is a
    complex value with a nonzero imaginary part (it would otherwise be dropped).

    Raises
    ------
    ParameterError
        Text, complex, non-numeric or non-finite input; the message names ``what``.
    """
    if isinstance(value, (str, bytes)):
        raise ParameterError(f"{what} must be numeric, got the string {value!r}")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be real numbers, got {value!r}") from None
    if arr.dtype.kind in "USV":
        raise ParameterError(f"{what} must be numeric, got text {value!r}")
    if arr.dtype.kind == "O":
        for x in arr.ravel():
            if isinstance(x, (str, bytes)):
                raise ParameterError(f"{what} must be numeric, got the string {x!r}")
            if isinstance(x, complex) or (isinstance(x, sp.Basic) and x.is_real is False):
                raise ParameterError(f"{what} must be real, got the complex value {x!r}")
    if arr.dtype.kind == "c":
        if np.any(arr.imag != 0):
            raise ParameterError(f"{what} must be real, got complex values {value!r} (the imaginary "
                                 "part would be dropped)")
        arr = arr.real
    try:
        arr = arr.astype(float)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be real numbers, got {value!r}") from None
    if finite and not np.all(np.isfinite(arr)):
        raise ParameterError(f"{what} has non-finite values: {value!r}")
    return arr


def as_wavevectors(q):
    """Cartesian wavevectors as a float array of shape (..., 2), validated."""
    arr = real_array(q, "wavevectors", finite=False)
    if arr.ndim == 0 or arr.shape[-1] != 2:
        raise ValueError(f"wavevectors need a trailing axis of length 2 (qx, qy); got shape {arr.shape}")
    # a sum is a cheap pass that is finite whenever every entry is; only if it is not (a
    # NaN/inf, or an overflow of huge finite entries) is the elementwise check needed
    if not np.isfinite(arr.sum()) and not np.all(np.isfinite(arr)):
        raise ValueError("wavevectors contain non-finite values")
    return arr


@dataclass(frozen=True)
class NumericDynamicalMatrix:
    """D(q) of one lattice as a broadcasting numpy function.

    Attributes
    ----------
    lattice : Lattice
    gauge : str
        ``"cell"`` or ``"site"``, or ``"translations"`` for the centre-of-mass basis of
        :func:`oddbands.symbolic.translation_basis_matrix`.
    matrix : sympy.Matrix
        The symbolic source.
    args : tuple of sympy.Symbol
        Argument order of the compiled function: ``qx, qy, *sorted parameters``.
    """

    lattice: Lattice
    gauge: str
    matrix: sp.Matrix = field(repr=False)
    args: tuple
    _func: object = field(repr=False, compare=False)

    def __repr__(self):
        names = ", ".join(str(a) for a in self.args)
        return (f"NumericDynamicalMatrix(lattice={self.lattice.name!r}, gauge={self.gauge!r}, "
                f"args=({names}), matrix={self.matrix.shape[0]}x{self.matrix.shape[1]} sympy)")

    @property
    def source(self):
        """The generated numpy code (what the fast path actually runs)."""
        return inspect.getsource(self._func)

    def __call__(self, q, **params):
        """Evaluate D at wavevectors ``q`` (..., 2) and broadcastable parameter arrays.

        Returns
        -------
        numpy.ndarray, complex, shape (broadcast(q[..., 0], *params), 2n, 2n)
        """
        q = as_wavevectors(q)
        values = check_parameters(self.lattice, params)
        inputs = [q[..., 0], q[..., 1], *(values[p] for p in self.lattice.parameters)]
        shape = np.broadcast_shapes(*(np.shape(x) for x in inputs))
        entries = self._func(*inputs)
        n = self.lattice.dim
        out = np.empty(shape + (n, n), dtype=complex)
        for (i, j), e in zip(np.ndindex(n, n), entries):
            out[..., i, j] = e  # numpy broadcasts constants and lower-rank entries
        return out


def _compile(lattice, label, D):
    args = (qx, qy, *(parameter_symbol(p) for p in lattice.parameters))
    func = sp.lambdify(args, list(D), modules="numpy", cse=True)
    return NumericDynamicalMatrix(lattice, label, D, args, func)


@lru_cache(maxsize=None)
def numeric_dynamical_matrix(lattice: Lattice, gauge: str = conventions.DEFAULT_GAUGE):
    """Lambdify the symbolic D(q) of ``lattice``; cached per lattice and gauge."""
    return _compile(lattice, gauge, dynamical_matrix(lattice, gauge))


@lru_cache(maxsize=None)
def numeric_translation_basis_matrix(lattice: Lattice):
    """Lambdified :func:`oddbands.symbolic.translation_basis_matrix` (label "translations")."""
    return _compile(lattice, "translations", translation_basis_matrix(lattice))


def reference_dynamical_matrix(lattice: Lattice, q, gauge=conventions.DEFAULT_GAUGE, **params):
    """D at a single wavevector by an explicit loop over bonds (slow; for tests).

    Uses the naive phases ``K (1 - e^{iφ})`` etc., independent of the symbolic route.

    Parameters
    ----------
    q : array_like, shape (2,)
    params : float
        One number per parameter name.

    Returns
    -------
    numpy.ndarray, complex, shape (2n, 2n)
    """
    values = {p: float(v) for p, v in check_parameters(lattice, params).items()}
    q = np.asarray(q, dtype=float)
    n = lattice.dim
    D = np.zeros((n, n), dtype=complex)
    for bond in lattice.bonds:
        a = lattice.site_index(bond.tail)
        b = lattice.site_index(bond.head)
        d = np.array([float(c) for c in lattice.bond_vector(bond)])
        K = conventions.bond_stiffness(d, values[bond.k], values[bond.ko])
        phi = d if gauge == "site" else np.array([float(c) for c in lattice.cell_vector(bond.cell)])
        e = complex(conventions.bloch_phase(q, phi))
        sa, sb = slice(2 * a, 2 * a + 2), slice(2 * b, 2 * b + 2)
        D[sa, sa] += K
        D[sb, sb] += K
        D[sa, sb] -= K * e
        D[sb, sa] -= K * np.conj(e)
    return D
