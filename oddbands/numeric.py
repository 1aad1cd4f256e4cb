"""Numeric D(q) for users: a validating wrapper around the compiled seam.

:func:`numeric_dynamical_matrix` returns a :class:`NumericDynamicalMatrix`, a frozen,
printable object that keeps the sympy matrix it was built from, around the function
compiled once by :func:`oddbands.evaluator.bloch.compiled_matrix` (common subexpressions
eliminated, arguments sorted: ``qx, qy`` then the parameter names in sorted order).
Calling it validates its input and broadcasts over wavevector arrays of any shape and
over parameter arrays, constant entries included (which ``sympy.lambdify`` alone returns
as scalars). Inner loops of the package call the compiled function directly.

:func:`reference_dynamical_matrix` is the slow, obvious version: an explicit loop over
bonds at one wavevector, using the naive Bloch phases. It exists to test the fast path.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass, field

import numpy as np

from . import conventions
from ._cache import cached
from .evaluator.bloch import compiled_matrix
from .lattice import Lattice
# validation lives on the ground floor (oddbands.validation); these names stay importable
# from here for the modules that import them from numeric
from .validation import ParameterError, as_wavevectors, bracket_numbers, check_parameters, real_array

__all__ = [
    "NumericDynamicalMatrix",
    "numeric_dynamical_matrix",
    "numeric_translation_basis_matrix",
    "reference_dynamical_matrix",
    "check_parameters",
    "as_wavevectors",
    "real_array",
    "ParameterError",
    "bracket_numbers",
]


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
    matrix: sympy.Matrix = field(repr=False)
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


def _wrap(lattice, label):
    compiled = compiled_matrix(lattice, label)
    return NumericDynamicalMatrix(lattice, label, compiled.matrix, compiled.args, compiled.func)


@cached(maxsize=64)
def numeric_dynamical_matrix(lattice: Lattice, gauge: str = conventions.DEFAULT_GAUGE):
    """D(q) of ``lattice`` as a validating, broadcasting numpy function; cached per lattice and
    gauge (compiled once in :mod:`oddbands.evaluator.bloch`)."""
    return _wrap(lattice, gauge)


@cached(maxsize=64)
def numeric_translation_basis_matrix(lattice: Lattice):
    """Lambdified :func:`oddbands.symbolic.translation_basis_matrix` (label "translations")."""
    return _wrap(lattice, "translations")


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
