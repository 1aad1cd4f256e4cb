"""What the EP searches return: their warnings and their result Dataset, built cheaply.

A single-q EP search takes tens of microseconds; the public ``xarray.Dataset``
constructor alone takes ~400 µs (merging, alignment and index building for a dozen
one-dimensional variables that need none of it). :func:`_ep_table` builds the same
object from its columns (:func:`_ep_dataset` from records), its variables and the
Dataset's slots filled directly (:func:`_direct_dataset`, where this xarray's layout is
the one checked once at import); tests check both against the public constructor.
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


def _dataset_slots_work():
    """Whether ``Dataset._construct_direct`` only fills the Dataset's slots through
    xarray's ``__setattr__`` (a Python-level wrapper of ``object.__setattr__``): then
    :func:`_direct_dataset` fills them itself, without seven Python calls. Checked once,
    on a sample, against ``_construct_direct``; any other xarray takes ``_construct_direct``."""
    try:
        from xarray.core.common import AttrAccessMixin

        v = xr.Variable(("a",), np.zeros(1))
        ref = xr.Dataset._construct_direct({"v": v}, set(), {"a": 1}, {"x": 1}, {})
        got = _fill_dataset({"v": v}, set(), {"a": 1}, {"x": 1}, {})
        return (xr.Dataset.__setattr__ is AttrAccessMixin.__setattr__ and not hasattr(got, "__dict__")
                and all(getattr(got, k) is getattr(ref, k) or getattr(got, k) == getattr(ref, k) for k in _DS_SLOTS)
                and got.identical(ref))
    except Exception:  # pragma: no cover - an xarray with another layout
        return False


#: The slots ``Dataset._construct_direct`` fills (``_cache`` it leaves unset).
_DS_SLOTS = ("_variables", "_coord_names", "_dims", "_indexes", "_attrs", "_close", "_encoding")


def _fill_dataset(variables, coord_names, dims, attrs, indexes):
    """``Dataset._construct_direct(variables, coord_names, dims, attrs, indexes)``, its
    slots set by ``object.__setattr__`` directly (xarray's ``__setattr__`` only wraps it)."""
    obj = object.__new__(xr.Dataset)
    put = object.__setattr__
    put(obj, "_variables", variables)
    put(obj, "_coord_names", coord_names)
    put(obj, "_dims", dims)
    put(obj, "_indexes", indexes)
    put(obj, "_attrs", attrs)
    put(obj, "_close", None)
    put(obj, "_encoding", None)
    return obj


_DIRECT_DATASET = _dataset_slots_work()


def _direct_dataset(dim, n, data, attrs):
    """``xr.Dataset({k: (dim, v)}, coords={dim: arange(n)}, attrs=attrs)`` for 1-D numpy
    arrays ``v`` of length n, without the public constructor's merge (its result is the
    same; ``tests/test_exceptional_scan.py`` checks it). Falls back to the public constructor
    if this xarray lacks the direct path."""
    try:
        index, ivar = range_coordinate(dim, n)  # the variable is this result's own
        dims, new, var_type = (dim,), object.__new__, xr.Variable
        if _DIRECT_VARIABLE:
            # _layout.variable's direct route inlined (its call and checks were ~half of
            # each variable's cost, and a one-EP result has ten; every caller hands 1-D
            # numpy arrays, which is all that route needs)
            variables = {}
            for k, v in data.items():
                var = variables[k] = new(var_type)
                var._data, var._dims, var._attrs, var._encoding = v, dims, None, None
        else:
            variables = {k: variable(dims, np.asarray(v)) for k, v in data.items()}
        variables[dim] = ivar
        if _DIRECT_DATASET:
            return _fill_dataset(variables, {dim}, {dim: n}, attrs, {dim: index})
        return xr.Dataset._construct_direct(variables, {dim}, dims={dim: n}, attrs=attrs, indexes={dim: index})
    except (AttributeError, TypeError):  # an xarray without the direct path
        return xr.Dataset({k: (dim, v) for k, v in data.items()}, coords={dim: np.arange(n)}, attrs=attrs)


def _ep_dataset(lattice, names, rows, attrs):
    """The result of :func:`find_exceptional_points` from certified records.

    ``rows`` is a list of dicts with ``coords`` (one value per name), ``eigenvalue`` and
    the fields of ``_EP_FIELDS``."""
    floats = [(*r["coords"], *(r[f] for f in _FLOAT_FIELDS)) for r in rows]
    return _ep_table(lattice, names, floats, [r["eigenvalue"] for r in rows], [r["charge"] for r in rows], attrs)


def _ep_table(lattice, names, floats, eigenvalues, charges, attrs):
    """The result of :func:`find_exceptional_points` from its columns: ``floats`` holds one
    tuple per EP (its coordinates, one per name, then the ``_FLOAT_FIELDS``), with
    ``eigenvalues`` and ``charges`` lists; ``attrs`` follow the four every result has."""
    n, k = len(floats), len(names)
    # the float columns (coordinates, ``value`` for one coordinate, then the float fields)
    # are the rows of one fresh (columns, n) array, filled by one numpy call: a numpy call
    # per column was most of a one-EP result. Rows of one array share no element, so each
    # variable's data is its own.
    lead = 1 if k == 1 else 0
    width = k + lead + len(_FLOAT_FIELDS)
    if n == 1:
        row = floats[0]
        cols = np.array((row[0], *row) if lead else row, float).reshape(width, 1)
    else:
        flat = [(r[0], *r) for r in floats] if lead else floats
        cols = np.array(flat, float).reshape(n, width).T.copy()  # contiguous rows
    data = {name: cols[j] for j, name in enumerate(names)}
    if lead:
        data["value"] = cols[1]  # the pre-2-D name
    if n == 1:  # copies of one-element templates, each set: a third cheaper than np.array of a list
        data["eigenvalue"] = ev = _ONE_COMPLEX.copy()
        ev[0] = eigenvalues[0]
        data["kind"] = _KIND1.copy()
    else:
        data["eigenvalue"] = np.array(eigenvalues, complex)
        data["kind"] = np.array(["exceptional"] * n, dtype="<U11")  # np.full: 3x the cost
    for j, name in enumerate(_FLOAT_FIELDS, k + lead):
        data[name] = cols[j]
    if n == 1:
        data["charge"] = ch = _ONE_INT.copy()
        ch[0] = charges[0]
    else:
        data["charge"] = np.array(charges, int)
    attrs = {"lattice": lattice.name, "over": names[0] if lead else " ".join(names),
             "real_characteristic_polynomial": int(lattice_facts(lattice).real),
             "conventions": conventions.CONVENTIONS_VERSION, **attrs}
    return _direct_dataset("ep", n, data, attrs)


# copied into each one-EP result (np.array's dtypes for a list of str, complex and int)
_KIND1, _ONE_COMPLEX, _ONE_INT = np.array(["exceptional"], dtype="<U11"), np.zeros(1, complex), np.zeros(1, int)
