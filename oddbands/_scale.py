r"""Scale-free entry points: results right for constants 1e-300..1e300, lengths 1e-200..1e200.

D(q) is linear in every spring constant, :math:`D(q; c\,k) = c\,D(q; k)`, and depends on
lengths only through bond directions and the phases :math:`\mathbf q\cdot\mathbf r`, so
:math:`D_{L\,\text{lattice}}(\mathbf q) = D_{\text{lattice}}(L\mathbf q)`. The numerics
inside (closed-form roots that square entries, tolerances such as ``1e-12 * scale``,
Nelder–Mead's ``fatol``) are written for O(1) numbers: at k = 1e-300 the closed form
underflows, at 1e300 it overflows to NaN. :func:`scale_free` wraps a public entry point so
that it works in scaled units:

* constants are divided by ``c``, the power of two with ``max|k| / c`` in [1, 2) (so
  inputs whose largest constant is already in [1, 2) pass untouched), and rates (λ, ω,
  min Re λ, error bounds; discriminants as ``c²``) are multiplied back;
* a lattice whose longest primitive-vector component is outside [2^-16, 2^16] is replaced
  by the same lattice in units ``L`` (a power of two), wavevector inputs are multiplied by
  ``L`` and wavevector outputs (``qx``, ``qy``, the path coordinate ``s``, ``ticks``)
  divided by it.

Powers of two make both steps exact in binary floating point (away from subnormals): the
wrapped function sees bit-for-bit the numbers it would see for an O(1) problem, and the
property λ(c k) = c λ(k) holds to round-off for every c.

The wrapper runs on every public call, so the common case costs a few µs: the usual call
shapes are read without ``inspect.Signature.bind`` (:class:`_QuickBinder`; ~10-40 µs
otherwise), and the lattice's parameter names and unit lattice are looked up by identity
(:func:`_front`); an O(1) problem then goes straight to the function. Everything else
(scaling, unusual call shapes) binds in full.
"""
from __future__ import annotations

import functools
import inspect
import json
import math

import numpy as np
import xarray as xr

from ._cache import cached, cached_by_identity
from .lattice import Lattice, Site
from .validation import ParameterError, bracket_numbers, real_array

__all__ = ["scale_free", "unit_lattice", "constant_scale", "LENGTH_RANGE"]

#: Lattices whose longest primitive-vector component is within [2^-16, 2^16] are used as given.
LENGTH_RANGE = 16


def _exponent(x):
    """e with 2^e <= x < 2^(e+1)."""
    return math.frexp(x)[1] - 1


@cached(maxsize=128)
def unit_lattice(lattice: Lattice):
    """``(lattice in units L, L)`` with L a power of two, or ``(lattice, 1.0)`` if O(1)."""
    m = float(np.abs(lattice.float_vectors()).max())
    e = _exponent(m)
    if abs(e) <= LENGTH_RANGE:
        return lattice, 1.0
    import sympy as sp

    f = sp.Integer(2) ** (-e)  # exact: sympy Floats and surds times a power of two

    def scaled(v):
        return tuple(c * f for c in v)

    unit = Lattice(vectors=tuple(scaled(v) for v in lattice.vectors),
                   sites=tuple(Site(s.name, scaled(s.position)) for s in lattice.sites),
                   bonds=lattice.bonds, name=lattice.name)
    return unit, math.ldexp(1.0, e)


@cached_by_identity(maxsize=128)
def _front(lattice: Lattice):
    """What the wrapper needs of a lattice on every call, by identity (no hashing of the
    sympy geometry per call): ``(parameter names as a frozenset, unit lattice, L)``."""
    unit, L = unit_lattice(lattice)
    return frozenset(lattice.parameters), unit, L


def constant_scale(lattice: Lattice, params: dict, names=None) -> float:
    """The power of two ``c`` with ``max |param| / c`` in [1, 2) (1 if all are zero).

    ``names``: the lattice's parameter names, if the caller has them. Raises ParameterError
    for non-numeric values (the caller then lets the wrapped function report them in its
    own words)."""
    m = 0.0
    if names is None:
        names = lattice.parameters  # computed by the lattice on each access: once here
    for name, v in params.items():
        if name not in names:
            continue
        if type(v) is float and math.isfinite(v) or type(v) is int and abs(v) < 2**1023:  # the common
            # one-point call, without numpy (an int too large for a float goes to real_array's error)
            m = max(m, abs(float(v)))
            continue
        arr = real_array(v.values if isinstance(v, xr.DataArray) else v, f"parameter {name}")
        if arr.size:
            m = max(m, float(np.abs(arr).max()))
    return math.ldexp(1.0, _exponent(m)) if m > 0 else 1.0


def _divide(name, v, c):
    if isinstance(v, xr.DataArray):
        return v / c  # its coords (the swept values) are untouched
    arr = real_array(v, f"parameter {name}")
    if arr.ndim == 1:
        # keep the caller's values as the coordinate; only the data is scaled
        return xr.DataArray(arr / c, dims=(name,), coords={name: arr})
    return arr / c if arr.ndim else float(arr) / c


def _scale_q(q, L):
    if isinstance(q, str) or q is None:
        return q
    if isinstance(q, xr.DataArray):
        out = q * L
        out.attrs = dict(q.attrs)
        if "s" in out.coords:
            out = out.assign_coords(s=out.s * L)
        if "ticks" in out.attrs:
            out.attrs["ticks"] = np.asarray(out.attrs["ticks"]) * L
        return out
    if isinstance(q, (list, tuple)) and q and all(isinstance(x, str) for x in q):
        return q  # a list of path labels
    return real_array(q, "wavevectors", finite=False) * L


def _restore_json(text, lattice, c):
    try:
        doc = json.loads(text)
    except (TypeError, ValueError):
        return text
    if not isinstance(doc, dict):
        return text
    return json.dumps({k: (v * c if k in lattice.parameters and isinstance(v, (int, float)) else v)
                       for k, v in doc.items()})


def _restore(out, lattice, originals, c, L, rates, lengths):
    if not isinstance(out, (xr.Dataset, xr.DataArray)):
        return out
    if c != 1:
        if isinstance(out, xr.Dataset):
            for name, power in rates.items():
                if name in out.data_vars:
                    # c² of a discriminant may leave the float range (1e-300² = 0): that
                    # is the representable answer, not an error
                    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
                        factor = np.float64(c) ** power
                        values = out[name].data
                        if not isinstance(values, np.ndarray):  # lazy (dask): stay lazy
                            out[name] = out[name] * factor
                            continue
                        if np.iscomplexobj(values):  # parts apart: inf * (x + 0j) is not inf + nan j
                            scaled = np.empty_like(values)
                            scaled.real, scaled.imag = values.real * factor, values.imag * factor
                        else:
                            scaled = values * factor
                        # a read-only array (eigenvalues a lazy ω reads) stays read-only
                        if isinstance(scaled, np.ndarray) and not values.flags.writeable:
                            scaled.flags.writeable = False
                        out[name] = out[name].copy(data=scaled)
        for name, v in originals.items():
            if name in out.coords and out.coords[name].ndim == 0:
                out = out.assign_coords({name: float(real_array(v))})
        for key in ("parameters", "fixed"):
            if isinstance(out.attrs.get(key), str):
                out.attrs[key] = _restore_json(out.attrs[key], lattice, c)
    if L != 1:
        for name in dict.fromkeys(("qx", "qy", "s", *lengths)):
            if name in out.coords:
                out = out.assign_coords({name: out.coords[name] / L})
            elif isinstance(out, xr.Dataset) and name in out.data_vars:
                out[name] = out[name] / L
        if "ticks" in out.attrs:
            out.attrs["ticks"] = np.asarray(out.attrs["ticks"]) / L
    return out


def _coordinate_factor(name, lattice, c, L):
    """The factor that takes a value of the search coordinate ``name`` from scaled units
    back to the caller's: ``c`` for a lattice constant, ``1/L`` for a wavevector component
    or path coordinate, 1 otherwise. The wrapper divides inputs by it (``region``) and
    multiplies outputs by it (variables, ``bracket``, ``region``, ``rejected``)."""
    if name in lattice.parameters:
        return c
    if name in ("s", "qx", "qy"):
        return 1 / L
    return 1.0


def _restore_search_attrs(attrs, names, lattice, c, L):
    """Put the parameter- and wavevector-valued attrs of a :func:`find_exceptional_points`
    result back in the caller's units (in place): ``bracket``, the ``region`` box, each
    candidate of ``rejected`` (its coordinates by name, or its 2-D ``seed``) and the fixed
    wavevector ``q``. (``fixed`` is restored with ``parameters`` by :func:`_restore`.)"""
    back = [_coordinate_factor(n, lattice, c, L) for n in names]
    if len(names) == 1 and "bracket" in attrs:
        attrs["bracket"] = [float(x) * back[0] for x in attrs["bracket"]]
    if isinstance(attrs.get("region"), str) and attrs["region"] != "zone":
        box = json.loads(attrs["region"])
        attrs["region"] = json.dumps([[float(x) * f for x in side] for side, f in zip(box, back)])
    if isinstance(attrs.get("rejected"), str):
        rows = []
        for row in json.loads(attrs["rejected"]):
            row = dict(row)
            for n, f in zip(names, back):
                if isinstance(row.get(n), (int, float)):
                    row[n] = float(row[n]) * f
            if isinstance(row.get("seed"), list):
                row["seed"] = [float(x) * f for x, f in zip(row["seed"], back)]
            rows.append(row)
        attrs["rejected"] = json.dumps(rows)
    if "q" in attrs and L != 1:
        attrs["q"] = [float(x) / L for x in attrs["q"]]


def _scale_varied(arguments, lattice, c, L, local):
    """For ``vary_param_rates``: the varied names (``over``), their units in ``local`` (rates
    of a varied parameter; lengths of a wavevector or path coordinate), and ``region``
    rewritten in scaled units in ``arguments``. Returns ``(lengths, names, boxes)``."""
    over = arguments.get("over")
    names = (over,) if isinstance(over, str) else tuple(over)
    region = arguments.get("region")
    boxes = None if region is None else ([region] if len(names) == 1 else list(region))
    lengths, scaled_box = (), []
    for k, name in enumerate(names):
        if name in lattice.parameters:
            local[name] = 1
            if len(names) == 1:
                local["value"] = 1
        elif name in ("s", "qx", "qy"):
            lengths += (name,) + (("value",) if len(names) == 1 else ())
        if boxes is not None:
            lo, hi = bracket_numbers(boxes[k], f"region for {name!r}")
            factor = 1 / _coordinate_factor(name, lattice, c, L)
            scaled_box.append((lo * factor, hi * factor))
    if boxes is not None:
        arguments["region"] = scaled_box[0] if len(names) == 1 else tuple(scaled_box)
    return lengths, names, boxes


class _QuickBinder:
    """The arguments :func:`scale_free` reads (lattice, the ``**params``, ``mass``, ``over``)
    from a call without ``inspect.Signature.bind``, for call shapes whose binding is plain:
    at most as many positional arguments as the signature has positional parameters and no
    keyword repeating one given positionally. Returns None for any other shape (the wrapper
    then binds in full, so errors are inspect's and the function's own)."""

    def __init__(self, sig):
        kinds = [p.kind for p in sig.parameters.values()]
        P = inspect.Parameter
        self.varkw = next(n for n, p in sig.parameters.items() if p.kind is P.VAR_KEYWORD)
        self.usable = P.VAR_POSITIONAL not in kinds and P.POSITIONAL_ONLY not in kinds
        self.positional = tuple(n for n, p in sig.parameters.items() if p.kind is P.POSITIONAL_OR_KEYWORD)
        self.named = frozenset(n for n, p in sig.parameters.items()
                               if p.kind in (P.POSITIONAL_OR_KEYWORD, P.KEYWORD_ONLY))
        # per number of positional arguments: the names they fill, and where each read
        # argument comes from (a position in args, or None: from kwargs)
        self.given = [frozenset(self.positional[:n]) for n in range(len(self.positional) + 1)]
        self.at = [tuple(self.positional.index(name) if name in self.positional[:n] else None
                         for name in ("lattice", "mass", "over")) for n in range(len(self.positional) + 1)]

    def __call__(self, args, kwargs):
        n = len(args)
        if not self.usable or n >= len(self.given):
            return None
        if kwargs and not self.given[n].isdisjoint(kwargs):
            return None  # "multiple values for argument": let bind say so
        named = self.named
        params = {k: v for k, v in kwargs.items() if k not in named}
        li, mi, oi = self.at[n]
        return (kwargs.get("lattice") if li is None else args[li], params,
                kwargs.get("mass") if mi is None else args[mi], kwargs.get("over") if oi is None else args[oi])


def scale_free(rates=None, *, vary_param_rates=False):
    """Decorator: run a ``(lattice, ..., **params)`` entry point in scaled units.

    Parameters
    ----------
    rates : dict, optional
        Output variables that scale like λ (``{"eigenvalue": 1}``; 2 for a discriminant).
    vary_param_rates : bool
        For :func:`find_exceptional_points`: ``region`` and the coordinate variables named
        as in ``over`` (and ``value``) are in the units of a varied parameter (scaled by
        ``c``) or of a wavevector / path coordinate (scaled by 1/L).
    """
    rates = dict(rates or {})

    def deco(func):
        sig = inspect.signature(func)
        quick = _QuickBinder(sig)
        varkw = quick.varkw

        @functools.wraps(func)
        def wrapper(*args, **kwargs):
            # the common call shapes, read without inspect.Signature.bind (~10-40 µs of a
            # one-point call's 100 µs budget); anything else takes the full bind below
            found = quick(args, kwargs)
            if found is not None:
                lattice, params, mass, over = found
                if not isinstance(lattice, Lattice) or mass is not None or over == "mass":
                    return func(*args, **kwargs)  # see the full route below
                try:
                    names, _, L = _front(lattice)
                    c = constant_scale(lattice, params, names)
                except ParameterError:
                    return func(*args, **kwargs)  # the function reports bad input itself
                if c == 1 and L == 1:  # already O(1): nothing to scale
                    return func(*args, **kwargs)
            try:
                bound = sig.bind(*args, **kwargs)
            except TypeError:
                return func(*args, **kwargs)
            lattice = bound.arguments.get("lattice")
            params = dict(bound.arguments.get(varkw, {}))
            if not isinstance(lattice, Lattice):
                return func(*args, **kwargs)
            if bound.arguments.get("mass") is not None or bound.arguments.get("over") == "mass":
                # inertial problems (m s² + γ s + λ = 0) are not homogeneous in the
                # constants alone: run them as given
                return func(*args, **kwargs)
            try:
                c = constant_scale(lattice, params)
                unit, L = unit_lattice(lattice)
                scaled = None
                if c != 1 or L != 1:
                    names = lattice.parameters
                    scaled = {k: (_divide(k, v, c) if k in names and c != 1 else v) for k, v in params.items()}
                    if "q" in bound.arguments and L != 1:
                        bound.arguments["q"] = _scale_q(bound.arguments["q"], L)
            except ParameterError:
                return func(*args, **kwargs)  # the function reports bad input itself
            if scaled is None:  # already O(1): nothing to scale
                return func(*args, **kwargs)
            bound.arguments["lattice"] = unit
            bound.arguments[varkw] = scaled
            local = dict(rates)
            lengths, names, boxes = (), (), None
            if vary_param_rates:
                lengths, names, boxes = _scale_varied(bound.arguments, lattice, c, L, local)
            out = func(*bound.args, **bound.kwargs)
            out = _restore(out, lattice, params, c, L, local, lengths)
            if vary_param_rates and isinstance(out, xr.Dataset):
                _restore_search_attrs(out.attrs, names, lattice, c, L)
            if isinstance(out, (xr.Dataset, xr.DataArray)) and "lattice" in out.attrs:
                out.attrs["lattice"] = lattice.name
            return out

        wrapper.__wrapped_scale_free__ = True
        return wrapper

    return deco
