"""What the EP searches return: their warnings and their result Dataset, built cheaply.

A single-q EP search takes tens of microseconds; the public ``xarray.Dataset``
constructor alone takes ~400 µs (merging, alignment and index building for a dozen
one-dimensional variables that need none of it). :func:`_ep_dataset` builds the same
object from ready variables (:func:`_direct_dataset`); a test checks it is identical to
the public constructor's.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .. import conventions
from .._layout import _DIRECT_VARIABLE, range_coordinate, variable
from .affine import lattice_facts

__all__ = ["CodimensionWarning", "ConvergenceWarning"]


class CodimensionWarning(UserWarning):
    """A search that cannot find EPs generically (a 1-parameter scan of a complex
    characteristic polynomial, or a 2-D point search where EPs form lines)."""


class ConvergenceWarning(UserWarning):
    """An estimator stopped before reaching its requested accuracy."""


#: The per-EP variables of :func:`find_exceptional_points` after ``eigenvalue`` and ``kind``.
_EP_FIELDS = (("splitting_exponent", float), ("petermann", float), ("phase_rigidity", float),
              ("condition", float), ("charge", int))
_FLOAT_FIELDS = tuple(name for name, kind in _EP_FIELDS if kind is float)


def _direct_dataset(dim, n, data, attrs):
    """``xr.Dataset({k: (dim, v)}, coords={dim: arange(n)}, attrs=attrs)`` for 1-D numpy
    arrays ``v`` of length n, without the public constructor's merge (its result is the
    same; ``tests/test_exceptional.py`` checks it). Falls back to the public constructor
    if this xarray lacks the direct path."""
    try:
        index, ivar = range_coordinate(dim, n)  # the variable is this result's own
        dims, new, var_type = (dim,), object.__new__, xr.Variable
        variables = {}
        for k, v in data.items():
            if _DIRECT_VARIABLE and type(v) is np.ndarray and v.ndim == 1:
                # _layout.variable's direct route inlined (its call and checks were ~half of
                # each variable's cost, and a one-EP result has ten)
                var = new(var_type)
                var._data, var._dims, var._attrs, var._encoding = v, dims, None, None
            else:
                var = variable(dims, np.asarray(v))
            variables[k] = var
        variables[dim] = ivar
        return xr.Dataset._construct_direct(variables, {dim}, dims={dim: n}, attrs=attrs, indexes={dim: index})
    except (AttributeError, TypeError):  # an xarray without the direct path
        return xr.Dataset({k: (dim, v) for k, v in data.items()}, coords={dim: np.arange(n)}, attrs=attrs)


def _ep_dataset(lattice, names, rows, attrs):
    """The result of :func:`find_exceptional_points` from certified records.

    ``rows`` is a list of dicts with ``coords`` (one value per name), ``eigenvalue`` and
    the fields of ``_EP_FIELDS``."""
    n, k = len(rows), len(names)
    # the float columns (coordinates, ``value`` for one coordinate, then the float fields)
    # are the rows of one fresh (columns, n) array, filled by one numpy call: a numpy call
    # per column was most of a one-EP result. Rows of one array share no element, so each
    # variable's data is its own.
    lead = 1 if k == 1 else 0
    width = k + lead + len(_FLOAT_FIELDS)
    flat = [(*r["coords"], *r["coords"][:lead], *(r[f] for f in _FLOAT_FIELDS)) for r in rows]
    cols = np.array(flat[0] if n == 1 else flat, float).reshape(n, width).T
    if n > 1:
        cols = cols.copy()  # contiguous rows
    data = {name: cols[j] for j, name in enumerate(names)}
    if lead:
        data["value"] = cols[1]  # the pre-2-D name
    data["eigenvalue"] = np.array([r["eigenvalue"] for r in rows], complex)
    data["kind"] = np.array(["exceptional"] * n, dtype="<U11")  # np.full: the same, 3x the cost
    for j, name in enumerate(_FLOAT_FIELDS, k + lead):
        data[name] = cols[j]
    data["charge"] = np.array([r["charge"] for r in rows], int)
    attrs = {"lattice": lattice.name, "over": " ".join(names),
             "real_characteristic_polynomial": int(lattice_facts(lattice).real),
             "conventions": conventions.CONVENTIONS_VERSION, **attrs}
    return _direct_dataset("ep", n, data, attrs)
