"""The outer layer of the spectra: validated inputs in, one xarray Dataset out.

:func:`grid` validates wavevectors and parameters once and flattens them to the raw
arrays the compiled evaluators take (``flat_q`` (N, 2), parameters as length-N views,
scalars read in place with stride 0); :func:`dataset` wraps the raw result arrays into an
``xarray.Dataset`` without re-validating them (:func:`variable`, which fills a Variable's
four slots directly where this xarray's layout allows it, checked once at import, else
``xr.Variable(..., fastpath=True)``; and the Dataset's direct constructor: about 10x
cheaper than the public constructor, which re-checks every variable, for the same object).
Nothing between the two touches xarray.

One-point calls are all overhead (issue 11: a warm single-q spectrum in ≤ 100 µs), so the
scalar route of :func:`grid` reads plain float parameters without numpy, the lattice's
parameter names are looked up by identity (:func:`parameter_names`; ``lattice.parameters``
recomputes them and a value-keyed cache hashes the sympy geometry), and indexes are built
from pandas Indexes (from a numpy array xarray's duck-array checks import dask, ~0.1 s
in a fresh process). ``tests/test_per_call.py`` checks each shortcut against the general
route.

Coordinates: parameter dims, then q dims, then matrix dims; ``qx``, ``qy`` on the q dims,
each scalar parameter as a 0-d coordinate, every coordinate of a wavevector DataArray (path
coordinate ``s``, grid fractions) kept. A result owns its coordinates: wavevectors the
caller can still write are copied (one (N, 2) copy; a result must not change when the
caller reuses its buffer), and so are a DataArray's coordinates (data, attrs, encoding);
only arrays that are read-only down to their owner (what the package's caches hand out)
are shared.
"""
from __future__ import annotations

import copy
import math
from typing import NamedTuple

import numpy as np
import xarray as xr

from ._cache import cached, cached_by_identity
from .validation import as_wavevectors, check_parameters

__all__ = ["Grid", "grid", "grid_unchecked", "set_wavevectors", "dataset", "lazy", "q_dataarray",
           "parameter_dataarrays", "range_coordinate", "own_index_variable", "variable", "parameter_names",
           "scalar_values", "params_json"]


class Grid(NamedTuple):
    """Validated, flattened inputs of a spectrum.

    dims, shape : the result's leading dims and their sizes (parameter dims, then q dims)
    flat_q : float (N, 2); flat_p : {name: float (N,) view}; scalars : {name: float}
    variables, indexes : coordinates (xarray Variables) and their indexes
    swept : names of swept parameters; q_attrs : attrs of a wavevector DataArray
    """

    dims: tuple
    shape: tuple
    flat_q: np.ndarray
    flat_p: dict
    scalars: dict
    variables: dict
    indexes: dict
    swept: tuple
    q_attrs: dict


def _slots(cls):
    return {name for c in cls.__mro__ for name in getattr(c, "__slots__", ())}


def _direct_variable_works():
    """Whether an ``xarray.Variable`` is exactly its four slots (``_data``, ``_dims``,
    ``_attrs``, ``_encoding``) on this xarray: then :func:`variable` may fill them directly.
    Checked once, against the constructor, on a sample; any other layout takes the constructor."""
    try:
        data, attrs = np.zeros((2, 1)), {"units": "1"}
        ref = xr.Variable(("a", "b"), data, attrs, fastpath=True)
        if _slots(xr.Variable) != {"_data", "_dims", "_attrs", "_encoding"} or hasattr(ref, "__dict__"):
            return False
        new = object.__new__(xr.Variable)
        new._data, new._dims, new._attrs, new._encoding = data, ("a", "b"), dict(attrs), None
        import pandas as pd  # a pandas Index, as _range_index builds: a numpy array would import dask

        iref = xr.IndexVariable(("a",), pd.Index(np.arange(2)), fastpath=True)
        inew = object.__new__(xr.IndexVariable)
        inew._data, inew._dims, inew._attrs, inew._encoding = iref._data, ("a",), None, None
        iref = xr.IndexVariable(("a",), iref._data, fastpath=True)  # as own_index_variable builds it
        return (new._data is ref._data and new._dims == ref._dims and new._attrs == ref._attrs
                and new._encoding == ref._encoding and new.identical(ref)
                and _slots(xr.IndexVariable) == _slots(xr.Variable) and not hasattr(iref, "__dict__")
                and inew._data is iref._data and inew._dims == iref._dims and inew._attrs == iref._attrs
                and inew._encoding == iref._encoding and inew.identical(iref))
    except Exception:  # pragma: no cover - an xarray with another layout
        return False


_DIRECT_VARIABLE = _direct_variable_works()
_DIRECT_TYPES = (np.ndarray, np.float64)


def variable(dims, data, attrs=None):
    """``xarray.Variable(dims, data, attrs, fastpath=True)`` for a numpy array (or float64
    scalar) and a tuple of distinct dims, its slots filled directly where this xarray
    allows it (:func:`_direct_variable_works`): the constructor's dimension parsing costs
    ~1 µs per variable, and a one-point result has eight of them. The same object either
    way (``tests/test_spectrum.py`` compares them)."""
    if (_DIRECT_VARIABLE and type(data) in _DIRECT_TYPES and type(dims) is tuple and len(dims) == data.ndim
            and (len(dims) < 2 or len(set(dims)) == len(dims))):
        v = object.__new__(xr.Variable)
        v._data, v._dims, v._attrs, v._encoding = data, dims, (dict(attrs) if attrs else None), None
        return v
    return xr.Variable(dims, data, attrs, fastpath=True)


_var = variable


def _q_dims(lead):
    return () if not lead else ("q",) if len(lead) == 1 else tuple(f"q{i + 1}" for i in range(len(lead)))


def _read_only(arr):
    """Whether no writeable array reaches the memory of ``arr``: read-only down to its owner
    (the arrays the package's caches hand out), so a view of it cannot change later."""
    while isinstance(arr, np.ndarray):
        if arr.flags.writeable:
            return False
        arr = arr.base
    return arr is None or isinstance(arr, bytes)


def _own(arr):
    """``arr``, copied unless :func:`_read_only`: the result's coordinates must not be views of
    an array the caller may write again (a reused buffer)."""
    return arr if _read_only(arr) else arr.copy()


#: attrs values that ``copy.deepcopy`` returns as they are
_IMMUTABLE = (str, bytes, int, float, complex, bool, type(None))


def _copy_attrs(attrs):
    """``copy.deepcopy(attrs)`` for the attrs wavevectors carry (text, numbers, numeric
    arrays: a path's ``ticks``) without deepcopy's generic machinery (~5 µs of every band
    path); anything else through ``copy.deepcopy``. None stays None."""
    if not attrs:
        return copy.deepcopy(attrs)
    out = {}
    for k, v in attrs.items():
        if type(v) in _IMMUTABLE:
            out[k] = v
        elif type(v) is np.ndarray and v.dtype.kind in "biufc":
            out[k] = v.copy(order="K")  # what ndarray.__deepcopy__ returns for plain dtypes
        else:
            return copy.deepcopy(attrs)
    return out


def _own_coordinate(v):
    """A coordinate Variable of the caller's DataArray as the result's own: new attrs and
    encoding, and its data copied unless it is an index (pandas-backed, immutable). A plain
    numeric Variable is copied field by field where :func:`variable` may fill slots (what
    ``v.copy(deep=True)`` returns, without its generic deepcopy)."""
    if (_DIRECT_VARIABLE and type(v) is xr.Variable and type(v._data) is np.ndarray
            and v._data.dtype.kind in "biufc"):
        new = object.__new__(xr.Variable)
        new._data, new._dims = v._data.copy(order="K"), v._dims
        # as the constructor stores them: empty attrs as None, encoding a (deep-copied) dict
        new._attrs, new._encoding = (_copy_attrs(v._attrs) or None), copy.deepcopy(v._encoding)
        return new
    return v.copy(deep=not isinstance(v, xr.IndexVariable))


def _wavevector_array(q):
    """Validated (..., 2) array of q (the result's own, see the module docstring), its dims,
    coordinate variables, indexes and attrs."""
    if not isinstance(q, xr.DataArray):
        arr = _own(as_wavevectors(q))
        return arr, _q_dims(arr.shape[:-1]), {}, {}, {}
    if "xy" not in q.dims or q.sizes["xy"] != 2:
        raise ValueError(f"a wavevector DataArray needs a dim 'xy' of length 2; has dims {q.dims}")
    if q.dims[-1] != "xy":
        q = q.transpose(..., "xy")
    arr = _own(as_wavevectors(q.values))
    keep = {k: _own_coordinate(v) for k, v in q.coords.variables.items() if "xy" not in v.dims}
    idx = {k: v for k, v in q.xindexes.items() if k in keep}
    return arr, tuple(d for d in q.dims if d != "xy"), keep, idx, _copy_attrs(dict(q.attrs))


#: Parameter values taken by the scalar route without numpy (the one-point calls); ints
#: only where float() is exact.
_PLAIN = (float, np.float64)
_EXACT_INT = 2**53


@cached_by_identity(maxsize=128)
def parameter_names(lattice):
    """The lattice's parameter names (sorted tuple), looked up by identity: ``lattice.parameters``
    recomputes them from the bonds and a value-keyed cache hashes the sympy geometry, each a
    few µs of a one-point call."""
    return tuple(lattice.parameters)


def scalar_values(lattice, params):
    """``{name: float}`` in the lattice's order if ``params`` are exactly its names, each a
    finite Python or numpy float or int; else None (the general route validates and words
    the error)."""
    names = parameter_names(lattice)
    if len(params) != len(names):
        return None
    try:
        values = {n: params[n] for n in names}
    except KeyError:
        return None
    for v in values.values():
        if type(v) is int:
            if not -_EXACT_INT <= v <= _EXACT_INT:
                return None
        elif type(v) not in _PLAIN or not math.isfinite(v):
            return None
    return {n: float(v) for n, v in values.items()}


def grid(lattice, q, params) -> Grid:
    """Validate and flatten ``q`` and ``params`` once (see the module docstring).

    Scalar parameters take a direct route (no xarray broadcasting); 1-D arrays (a swept dim
    named after the parameter) and DataArrays are broadcast by xarray against ``q``.

    Raises
    ------
    ParameterError, ValueError
        Unknown, missing or non-finite parameters; malformed wavevectors; clashing dims.
    """
    scalars = scalar_values(lattice, params)
    if scalars is None:
        if any(isinstance(v, xr.DataArray) or np.ndim(v) > 0 for v in params.values()):
            return _broadcast_grid(lattice, q, params)
        scalars = {n: float(v) for n, v in check_parameters(lattice, params).items()}
    return _scalar_grid(scalars, *_wavevector_array(q))


def grid_unchecked(lattice, q, params):
    """:func:`grid` of a plain float64 array ``q`` (n, 2) and scalar parameters, with q's finiteness
    check and copy left to the caller (the fused 2x2 kernel does both in its parallel pass);
    None for any other input (:func:`grid` validates it and words the errors).

    Returns ``(g, owned)``: ``g.flat_q`` is ``q`` itself and ``qx``, ``qy`` are views of it;
    unless ``owned`` (``q`` read-only down to its owner) the caller must replace them by its
    copy (:func:`set_wavevectors`) and raise for non-finite values.
    """
    if type(q) is not np.ndarray or q.dtype != np.float64 or q.ndim != 2 or q.shape[1] != 2:
        return None
    scalars = scalar_values(lattice, params)
    if scalars is None:
        return None
    return _scalar_grid(scalars, q, _q_dims(q.shape[:-1]), {}, {}, {}), _read_only(q)


def set_wavevectors(g, arr):
    """Point the ``qx``, ``qy`` coordinates of ``g`` (from :func:`grid_unchecked`) at ``arr`` (n, 2)."""
    g.variables["qx"], g.variables["qy"] = _var(g.dims, arr[..., 0]), _var(g.dims, arr[..., 1])


def _scalar_grid(scalars, arr, dims, variables, indexes, attrs):
    """The Grid of checked wavevectors ``arr`` (..., 2) and scalar parameters (``{name: float}``)."""
    flat_q = arr.reshape(-1, 2)
    N = flat_q.shape[0]
    variables = dict(variables)
    variables["qx"], variables["qy"] = _var(dims, arr[..., 0]), _var(dims, arr[..., 1])
    # one read-only array of the values: each 0-d coordinate is one of its float64 items, each
    # parameter column a stride-0 row of one (k, N) view of it (one ndarray constructor for
    # all k columns: they are ~2 µs each of a one-point call)
    vals = np.array(list(scalars.values()), dtype=float)
    vals.flags.writeable = False
    cols = np.ndarray((len(vals), N), float, vals, 0, (8, 0)) if len(vals) else ()
    flat_p = {}
    for i, n in enumerate(scalars):
        variables[n] = _var((), vals[i])
        flat_p[n] = cols[i]
    return Grid(dims, arr.shape[:-1], flat_q, flat_p, scalars, variables, dict(indexes), (), attrs)


def params_json(scalars):
    """``json.dumps(scalars)`` for ``{name: finite float}`` with plain names (identifiers):
    the text json writes (``float.__repr__`` for each value), without its encoder (~4 µs of a
    one-point call); anything else through ``json.dumps``."""
    if all(type(v) is float and math.isfinite(v) and k.isidentifier() and k.isascii() for k, v in scalars.items()):
        return "{" + ", ".join(f'"{k}": {v!r}' for k, v in scalars.items()) + "}"
    import json

    return json.dumps(scalars)


def parameter_dataarrays(lattice, params, qdims):
    """Validated parameters as DataArrays: scalars 0-d, a 1-D array on a dim named after the
    parameter, DataArrays as given (dims must not clash with the wavevectors' ``qdims``)."""
    check_parameters(lattice, {k: (v.values if isinstance(v, xr.DataArray) else v) for k, v in params.items()})
    out = {}
    for name, v in params.items():
        if isinstance(v, xr.DataArray):
            da = v.astype(float)
        else:
            arr = np.asarray(v, dtype=float)
            if arr.ndim == 0:
                da = xr.DataArray(arr)
            elif arr.ndim == 1:
                da = xr.DataArray(arr, dims=(name,), coords={name: arr})
            else:
                raise ValueError(
                    f"parameter {name}: give a scalar, a 1-D array (a swept dim named {name!r}) "
                    f"or an xarray.DataArray, not an array of shape {arr.shape}"
                )
        clash = set(da.dims) & set(qdims)
        if clash:
            raise ValueError(f"parameter {name} uses dims {sorted(clash)} that the wavevectors use")
        out[name] = da
    return out


def q_dataarray(q):
    """Wavevectors as a validated DataArray with a trailing 'xy' dim and named q dims, the
    caller's own (data and coordinates copied unless read-only: see the module docstring)."""
    arr, dims, variables, indexes, attrs = _wavevector_array(q)
    if isinstance(q, xr.DataArray):
        return q.transpose(..., "xy").copy(deep=True, data=arr)
    return xr.DataArray(arr, dims=dims + ("xy",), coords={"xy": ["x", "y"]})


def _broadcast_grid(lattice, q, params):
    qda = q_dataarray(q)
    qdims = tuple(d for d in qda.dims if d != "xy")
    pdas = parameter_dataarrays(lattice, params, qdims)
    names = list(pdas)
    *pb, qxb, qyb = xr.broadcast(*(pdas[n] for n in names), qda.sel(xy="x", drop=True), qda.sel(xy="y", drop=True))
    if all(pdas[n].ndim == 0 for n in names):
        # a view of the result's own q (q_dataarray copied it once, if it had to): no second copy
        flat_q = qda.values.reshape(-1, 2)
    else:
        flat_q = np.stack([qxb.values.ravel(), qyb.values.ravel()], axis=-1)
    N = flat_q.shape[0]
    # scalars as stride-0 views: no parameter array as long as the sweep is built
    flat_p = {n: (b.values.ravel() if pdas[n].ndim else np.broadcast_to(pdas[n].values, (N,)))
              for n, b in zip(names, pb)}
    variables = dict(qxb.coords.variables)
    indexes = dict(qxb.xindexes)
    variables["qx"], variables["qy"] = _var(qxb.dims, qxb.values), _var(qxb.dims, qyb.values)
    scalars = {n: float(pdas[n]) for n in names if pdas[n].ndim == 0}
    for n, v in scalars.items():
        variables[n] = _var((), np.float64(v))
    swept = tuple(n for n in names if pdas[n].ndim > 0)
    return Grid(qxb.dims, qxb.shape, flat_q, flat_p, scalars, variables, indexes, swept, dict(qda.attrs))


def own_index_variable(var):
    """A new index Variable on the (immutable, shared) data of ``var``, with its own attrs and
    encoding: a cached index Variable handed to every result would let one result's
    ``ds.band.attrs[...] = ...`` (or ``.encoding``) show up on all later ones. The slots
    are filled directly where :func:`variable` may (the data is already the pandas adapter
    the constructor would wrap it in); else the constructor (~3-8 µs)."""
    data = var._data
    if _DIRECT_VARIABLE and type(var) is xr.IndexVariable and len(var._dims) == 1:
        v = object.__new__(xr.IndexVariable)
        v._data, v._dims, v._attrs, v._encoding = data, var._dims, None, None
        return v
    return xr.IndexVariable(var.dims, data, fastpath=True)


@cached(maxsize=64)
def _range_index(name, m):
    """The index ``name`` = 0..m-1 and its index variable (cached; the variable is only a
    template for :func:`range_coordinate`)."""
    import pandas as pd
    from xarray.core.indexes import PandasIndex

    # from a pandas Index, not the numpy array: xarray casts an array through its duck-array
    # checks, which import dask (~100-180 ms on the first result of a process) if installed
    idx = PandasIndex(pd.Index(np.arange(m)), name)
    return idx, idx.create_variables()[name]


def range_coordinate(name, m):
    """``(index, variable)`` of the coordinate ``name`` = 0..m-1 of one result: the index and
    the data are shared between results (immutable), the variable is the result's own
    (:func:`own_index_variable`)."""
    idx, var = _range_index(name, m)
    return idx, own_index_variable(var)


def dataset(g: Grid, data: dict, attrs: dict, *, matrix_dims=("band",), m=1, extra=None) -> xr.Dataset:
    """The result Dataset from raw arrays, without re-validation.

    Parameters
    ----------
    g : Grid
    data : {name: (trailing dims, array of shape (N, *trailing sizes) or (*g.shape, ...), attrs)}
    attrs : dict
    matrix_dims : dims of length ``m`` given a range index (``band``, ``component``)
    extra : {name: xarray.Variable}, more coordinates (on matrix dims)
    """
    variables = dict(g.variables)
    indexes = dict(g.indexes)
    sizes = dict(zip(g.dims, g.shape))
    for d in matrix_dims:
        indexes[d], variables[d] = range_coordinate(d, m)
        sizes[d] = m
    variables.update(extra or {})
    coord_names = set(variables)
    for name, (trailing, arr, vattrs) in data.items():
        shape = g.shape + tuple(sizes[d] for d in trailing)
        arr = arr if isinstance(arr, xr.core.indexing.ExplicitlyIndexed) else arr.reshape(shape)
        variables[name] = variable(g.dims + trailing, arr, vattrs)
    try:
        return xr.Dataset._construct_direct(variables, coord_names, sizes, dict(attrs), indexes)
    except AttributeError:  # pragma: no cover - an xarray without the direct constructor
        return xr.Dataset({k: v for k, v in variables.items() if k not in coord_names},
                          coords={k: variables[k] for k in coord_names}, attrs=attrs)


class _Lazy(xr.backends.BackendArray):
    """A read-only array computed from others on access (``fn(*arrays at key)``)."""

    def __init__(self, fn, arrays, dtype):
        self.fn, self.arrays = fn, arrays
        self.shape, self.dtype = arrays[0].shape, np.dtype(dtype)

    def __getitem__(self, key):
        from xarray.core import indexing

        return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.BASIC, self._raw)

    def _raw(self, key):
        return self.fn(*(np.asarray(a[key]) for a in self.arrays))


def lazy(fn, arrays, dtype, shape):
    """Data for :func:`dataset` computed by ``fn`` from ``arrays`` (reshaped to ``shape``) on first
    access and kept (a huge sweep never holds it unless it is used)."""
    from xarray.core import indexing

    arrays = [a.reshape(shape) for a in arrays]
    return indexing.MemoryCachedArray(indexing.LazilyIndexedArray(_Lazy(fn, arrays, dtype)))
