"""Saving and loading results: netCDF and JSON, never pickle.

netCDF has no complex type. A complex variable ``x`` with dims ``(..., band)`` is written
as a real variable with one more trailing dim ``reim`` of length 2 (``reim = 0`` the real
part, ``1`` the imaginary part) and the attribute ``oddbands_complex = 1``; :func:`load`
undoes this. The file is plain netCDF-3 (the scipy engine, no extra dependency), readable
by any netCDF tool. Boolean variables are stored as int8 with ``oddbands_bool = 1``.

JSON (:func:`to_json`) writes each variable as nested lists with complex numbers as
``[re, im]`` pairs, plus its dims, and the coords and attrs.
"""
from __future__ import annotations

import json

import numpy as np
import xarray as xr

__all__ = ["save", "load", "to_json"]


#: Global attribute names that the netCDF-3 writer (scipy) uses for itself.
_RESERVED_ATTRS = {"mode", "filename", "fp", "version_byte", "dimensions", "variables", "use_mmap",
                   "maskandscale", "_attributes", "_dims", "_recs", "_recsize"}


def _encode(ds: xr.Dataset) -> xr.Dataset:
    clash = sorted(set(ds.attrs) & _RESERVED_ATTRS)
    if clash:
        raise ValueError(f"attribute name(s) {clash} are reserved by the netCDF-3 writer; rename them")
    out = ds.copy()
    for name in list(out.variables):
        var = out[name]
        if np.iscomplexobj(var.values):
            parts = np.stack([var.values.real, var.values.imag], axis=-1)
            attrs = dict(var.attrs, oddbands_complex=1)
            out = out.drop_vars(name)
            out[name] = xr.Variable(var.dims + ("reim",), parts, attrs)
        elif var.dtype == bool:
            out[name] = xr.Variable(var.dims, var.values.astype(np.int8), dict(var.attrs, oddbands_bool=1))
    for key, value in list(out.attrs.items()):
        if isinstance(value, (bool, np.bool_)):
            out.attrs[key] = int(value)
    return out


def _decode(ds: xr.Dataset) -> xr.Dataset:
    out = ds.copy()
    for name in list(out.variables):
        var = out[name]
        if var.attrs.get("oddbands_complex") == 1:
            attrs = {k: v for k, v in var.attrs.items() if k != "oddbands_complex"}
            values = var.values[..., 0] + 1j * var.values[..., 1]
            out = out.drop_vars(name)
            out[name] = xr.Variable(var.dims[:-1], values, attrs)
        elif var.attrs.get("oddbands_bool") == 1:
            attrs = {k: v for k, v in var.attrs.items() if k != "oddbands_bool"}
            out[name] = xr.Variable(var.dims, var.values.astype(bool), attrs)
    return out


def save(ds: xr.Dataset, path) -> None:
    """Write a result Dataset to netCDF (complex data encoded as described above)."""
    _encode(ds).to_netcdf(path, engine="scipy")


def load(path) -> xr.Dataset:
    """Read a file written by :func:`save`, restoring complex and boolean variables."""
    with xr.open_dataset(path, engine="scipy") as f:
        ds = f.load()
    return _decode(ds)


def _plain(values):
    arr = np.asarray(values)
    if np.iscomplexobj(arr):
        return np.stack([arr.real, arr.imag], axis=-1).tolist()
    if arr.dtype.kind in "US O":
        return arr.astype(str).tolist()
    return arr.tolist()


def to_json(ds: xr.Dataset) -> str:
    """A JSON document of the Dataset: variables, coords (with dims) and attrs."""
    def entry(var):
        return {"dims": list(var.dims), "data": _plain(var.values),
                "complex": bool(np.iscomplexobj(var.values))}

    doc = {
        "data_vars": {n: entry(v) for n, v in ds.data_vars.items()},
        "coords": {n: entry(v) for n, v in ds.coords.items()},
        "attrs": {k: _plain(v) if isinstance(v, np.ndarray) else v for k, v in ds.attrs.items()},
    }
    return json.dumps(doc)
