"""Saving and loading results: netCDF and JSON, never pickle.

netCDF has no complex type. A complex variable ``x`` with dims ``(..., band)`` is written
as a real variable with one more trailing dim ``reim`` of length 2 (``reim = 0`` the real
part, ``1`` the imaginary part) and the attribute ``oddbands_complex = 1``; :func:`load`
undoes this. The file is plain netCDF-3 (the scipy engine, no extra dependency), readable
by any netCDF tool. Boolean variables are stored as int8 with ``oddbands_bool = 1``; every
variable records its dtype (``oddbands_dtype``: int64 coords narrowed to int32, or to
float64 when they exceed it, text as characters) and boolean attributes their names
(``oddbands_bool_attrs``), so that :func:`load` gives back the same dtypes.

Every file is written atomically (:mod:`oddbands._atomic`: a temporary file in the same
directory, fsync, rename), so an interrupted or failed save leaves either the previous file
or nothing, never a short one. :func:`save` records the format version
(``oddbands_format``) and a SHA-256 checksum of every variable's dims, shape and values and
of the attrs (``oddbands_sha256``); :func:`load` recomputes it and refuses a truncated,
damaged or foreign file with :class:`DamagedFileError` naming the file.

JSON (:func:`to_json`) writes each variable as nested lists with complex numbers as
``[re, im]`` pairs, plus its dims, and the coords and attrs. The document is strict JSON
(RFC 8259 has no NaN or infinity): a non-finite float is written as one of the strings
``"NaN"``, ``"Infinity"``, ``"-Infinity"``, which :func:`from_json` turns back into floats.
"""
from __future__ import annotations

import hashlib
import json
import math
from io import BytesIO
from pathlib import Path

import numpy as np
import xarray as xr

from ._atomic import OutputError, atomic_path, write_text

__all__ = ["save", "load", "to_json", "from_json", "write_json", "DamagedFileError", "OutputError", "FORMAT"]

#: Format tag written into (and required from) every netCDF file.
FORMAT = "oddbands-netcdf-1"
_CHECKSUM = "oddbands_sha256"


class DamagedFileError(ValueError):
    """A file that is not a complete, unmodified result written by :func:`save`."""


#: Global attribute names that the netCDF-3 writer (scipy) uses for itself.
_RESERVED_ATTRS = {"oddbands_format", _CHECKSUM, "mode", "filename", "fp", "version_byte", "dimensions", "variables", "use_mmap",
                   "maskandscale", "_attributes", "_dims", "_recs", "_recsize"}


def _narrow(name, values):
    """Integers in a type netCDF-3 holds exactly (it has no 64-bit or unsigned 32-bit ones)."""
    if values.size == 0 or (values.min() >= -2**31 and values.max() < 2**31):
        return values.astype(np.int32)
    if values.min() >= -2**53 and values.max() <= 2**53:
        return values.astype(np.float64)  # exact: every integer up to 2**53 is a double
    raise ValueError(f"variable {name!r} holds integers beyond ±2**53, which netCDF-3 cannot store "
                     "exactly; save them as text or split them")


def _encode(ds: xr.Dataset) -> xr.Dataset:
    clash = sorted(set(ds.attrs) & _RESERVED_ATTRS)
    if clash:
        raise ValueError(f"attribute name(s) {clash} are reserved by the netCDF-3 writer; rename them")
    out = ds.copy()
    for name in list(out.variables):
        var = out[name]
        # the dtype the file cannot keep (int64 -> int32, <U -> char, bool -> int8) is recorded
        # and restored by load, so that a round trip gives back the same dtypes
        attrs = dict(var.attrs, oddbands_dtype=var.dtype.str)
        if np.iscomplexobj(var.values):
            parts = np.stack([var.values.real, var.values.imag], axis=-1)
            out = out.drop_vars(name)
            out[name] = xr.Variable(var.dims + ("reim",), parts, dict(attrs, oddbands_complex=1))
        elif var.dtype == bool:
            out[name] = xr.Variable(var.dims, var.values.astype(np.int8), dict(attrs, oddbands_bool=1))
        elif var.dtype.kind in "iu":
            out[name] = xr.Variable(var.dims, _narrow(name, var.values), attrs)
        else:
            out[name] = xr.Variable(var.dims, var.values, attrs)
    bool_attrs = [k for k, v in out.attrs.items() if isinstance(v, (bool, np.bool_))]
    for key in bool_attrs:
        out.attrs[key] = int(out.attrs[key])
    if bool_attrs:
        out.attrs["oddbands_bool_attrs"] = json.dumps(bool_attrs)
    return out


def _complex(parts):
    """Complex array from its trailing (re, im) axis, bit for bit.

    ``re + 1j * im`` would not be: ``1j * im`` has real part ``0 * im``, which turns a
    real part of -0.0 into +0.0 and is NaN where ``im`` is infinite.
    """
    parts = np.asarray(parts, dtype=float)
    out = np.empty(parts.shape[:-1], dtype=complex)
    out.real, out.imag = parts[..., 0], parts[..., 1]
    return out


def _decode(ds: xr.Dataset) -> xr.Dataset:
    out = ds.copy()
    for name in list(out.variables):
        var = out[name]
        attrs = {k: v for k, v in var.attrs.items() if k not in ("oddbands_complex", "oddbands_bool", "oddbands_dtype")}
        dtype = var.attrs.get("oddbands_dtype")
        if var.attrs.get("oddbands_complex") == 1:
            values, dims = _complex(var.values), var.dims[:-1]
            out = out.drop_vars(name)
        else:
            values, dims = var.values, var.dims
        if dtype is not None:
            values = values.astype(np.dtype(dtype), copy=False)
        elif var.attrs.get("oddbands_bool") == 1:  # files written before dtypes were recorded
            values = values.astype(bool)
        out[name] = xr.Variable(dims, values, attrs)
    bool_attrs = json.loads(out.attrs.pop("oddbands_bool_attrs", "[]"))
    for key in bool_attrs:
        out.attrs[key] = bool(out.attrs[key])
    return out


def _canonical(value):
    """A JSON-able, netCDF-round-trip-stable form of a value for the checksum."""
    arr = np.asarray(value)
    if arr.dtype.kind in "biuf":
        return [repr(float(x)) for x in arr.ravel()] + [list(arr.shape)]
    if arr.dtype.kind in "USO":
        return [str(x) for x in arr.ravel()] + [list(arr.shape)]
    return [str(value)]


def _checksum(ds: xr.Dataset) -> str:
    """SHA-256 over the names, dims, attrs and values of every variable and the global attrs.

    Values are hashed as float64 / int64 / UTF-8 text, so the dtype narrowing of netCDF-3
    (int64 -> int32, unicode -> char) does not change the checksum.
    """
    h = hashlib.sha256()
    for name in sorted(ds.variables):
        var = ds[name].variable
        values = np.asarray(var.values)
        vattrs = {k: _canonical(v) for k, v in var.attrs.items()}
        h.update(json.dumps([name, list(var.dims), list(values.shape), values.dtype.kind in "USO", vattrs],
                            sort_keys=True).encode())
        if values.dtype.kind == "f":
            h.update(np.ascontiguousarray(values, dtype="<f8").tobytes())
        elif values.dtype.kind in "biu":
            h.update(np.ascontiguousarray(values, dtype="<i8").tobytes())
        else:
            h.update(json.dumps([str(x) for x in values.ravel()]).encode())
    attrs = {k: _canonical(v) for k, v in ds.attrs.items() if k not in ("oddbands_format", _CHECKSUM)}
    h.update(json.dumps(attrs, sort_keys=True).encode())
    return h.hexdigest()


def save(ds: xr.Dataset, path) -> None:
    """Write a result Dataset to netCDF atomically, with a format tag and a checksum.

    Raises
    ------
    OutputError
        The file could not be written (missing or read-only directory, full disk); any
        earlier file at ``path`` is unchanged and no partial file is left.
    """
    enc = _encode(ds)
    enc.attrs["oddbands_format"] = FORMAT
    enc.attrs[_CHECKSUM] = _checksum(enc)
    with atomic_path(path) as tmp:
        enc.to_netcdf(tmp, engine="scipy")


def load(path, *, verify=True) -> xr.Dataset:
    """Read a file written by :func:`save`, restoring complex and boolean variables.

    The format tag and checksum are checked (``verify=False`` reads a foreign or
    damaged netCDF-3 file anyway, at the caller's risk).

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    DamagedFileError
        Not a readable netCDF-3 file (truncated, overwritten), not written by
        :func:`save`, or its contents differ from the checksum recorded at save time.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no result file {path}")
    raw = path.read_bytes()  # parse from memory: a damaged file must not leave a handle open
    try:
        with xr.open_dataset(BytesIO(raw), engine="scipy", mask_and_scale=True) as f:
            ds = f.load()
    except Exception as e:  # scipy raises anything from ValueError to IndexError on bad bytes
        reason = f"{type(e).__name__}: {e}".replace("\n", " ")
        raise DamagedFileError(f"{path} is not a readable netCDF-3 file (truncated or damaged?): "
                               f"{reason}") from None
    if verify:
        fmt = ds.attrs.get("oddbands_format")
        if fmt != FORMAT:
            raise DamagedFileError(f"{path} was not written by oddbands.storage.save (format tag {fmt!r}, "
                                   f"expected {FORMAT!r}); load(..., verify=False) reads it unchecked")
        if _checksum(ds) != ds.attrs.get(_CHECKSUM):
            raise DamagedFileError(f"{path} is damaged: its contents do not match the checksum "
                                   "recorded when it was saved")
    ds.attrs.pop("oddbands_format", None)
    ds.attrs.pop(_CHECKSUM, None)
    return _decode(ds)


def _plain(values):
    arr = np.asarray(values)
    if np.iscomplexobj(arr):
        return np.stack([arr.real, arr.imag], axis=-1).tolist()
    if arr.dtype.kind in "US O":
        return arr.astype(str).tolist()
    return arr.tolist()


_NONFINITE = {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}


def _strict(x):
    """``x`` with numpy scalars made Python and non-finite floats spelled as strings."""
    if isinstance(x, dict):
        return {str(k): _strict(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_strict(v) for v in x]
    if isinstance(x, np.ndarray):
        return _strict(_plain(x))
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if math.isfinite(x):
            return x
        return "NaN" if math.isnan(x) else ("Infinity" if x > 0 else "-Infinity")
    if isinstance(x, (complex, np.complexfloating)):
        return [_strict(x.real), _strict(x.imag)]
    return x


def to_json(ds: xr.Dataset) -> str:
    """A strict JSON document of the Dataset: variables, coords (with dims) and attrs.

    Non-finite floats appear as the strings ``"NaN"``, ``"Infinity"``, ``"-Infinity"``
    (JSON has no such numbers); :func:`from_json` restores them.
    """
    def entry(var):
        return {"dims": list(var.dims), "data": _plain(var.values),
                "complex": bool(np.iscomplexobj(var.values))}

    doc = {
        "data_vars": {n: entry(v) for n, v in ds.data_vars.items()},
        "coords": {n: entry(v) for n, v in ds.coords.items()},
        "attrs": dict(ds.attrs),
    }
    return json.dumps(_strict(doc), allow_nan=False, ensure_ascii=False)


def _restore(x):
    if isinstance(x, list):
        return [_restore(v) for v in x]
    if isinstance(x, str) and x in _NONFINITE:
        return _NONFINITE[x]
    return x


def from_json(text: str) -> xr.Dataset:
    """The Dataset of a :func:`to_json` document (non-finite strings back to floats).

    Raises
    ------
    DamagedFileError
        Not JSON, or not a document of the shape :func:`to_json` writes.
    """
    try:
        doc = json.loads(text)
        def var(e):
            data = _restore(e["data"])
            arr = np.array(data)
            if e.get("complex"):
                arr = _complex(arr)
            elif arr.dtype.kind in "U" and any(isinstance(v, float) for v in np.ravel(np.array(data, object))):
                raise ValueError("mixed text and numbers in a numeric variable")
            return tuple(e["dims"]), arr

        coords = {n: var(e) for n, e in doc["coords"].items()}
        data_vars = {n: var(e) for n, e in doc["data_vars"].items()}
        attrs = {k: np.array(_restore(v)) if isinstance(v, list) else _restore(v) for k, v in doc["attrs"].items()}
        return xr.Dataset(data_vars, coords=coords, attrs=attrs)
    except (ValueError, KeyError, TypeError, IndexError) as e:
        raise DamagedFileError(f"not an oddbands JSON document: {type(e).__name__}: {e}".replace("\n", " ")) from None


def write_json(ds: xr.Dataset, path) -> None:
    """Write :func:`to_json` of ``ds`` to ``path`` atomically."""
    write_text(path, to_json(ds))
