"""Input validation for the whole package: the ground floor every public entry stands on.

Public functions validate their input here once, at the entry; the inner loops they call
take plain float arrays and do not validate again. This module imports nothing from the
package (and not sympy): every other module may import it.

* :class:`ParameterError`: parameters that do not match a lattice, or are not finite;
* :func:`real_array`: numeric input only (text and complex values refused, never parsed);
* :func:`check_parameters`: one value per parameter name of a lattice;
* :func:`as_wavevectors`: Cartesian wavevectors, a trailing axis of length 2;
* :func:`bracket_numbers`: an interval ``(lo, hi)``.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["ParameterError", "real_array", "check_parameters", "as_wavevectors", "bracket_numbers", "gauge_name"]


class ParameterError(ValueError):
    """Parameters that do not match a lattice, or are not finite."""


def check_parameters(lattice, params: dict, names=None) -> dict:
    """Validate spring constants for ``lattice``.

    Parameters
    ----------
    lattice : Lattice
        Anything with a ``parameters`` tuple of names and a ``name``.
    params : dict
        ``{name: number or array}``.
    names : tuple of str, optional
        ``lattice.parameters``, if the caller has it already (the property recomputes it).

    Returns
    -------
    dict
        ``{name: float ndarray}`` in the lattice's sorted parameter order.

    Raises
    ------
    ParameterError
        A name the lattice does not have, a missing name, or a non-finite value.
    """
    known = lattice.parameters if names is None else names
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
    """``(lo, hi)`` as two finite floats with lo < hi.

    Raises
    ------
    ParameterError
        Naming ``what``: a string, a wrong-length entry, non-numbers or lo >= hi (a string
        is refused, never parsed).
    """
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
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ParameterError(f"{what} must be two finite numbers lo < hi, got {b!r}")
    return lo, hi


def _is_complex_object(x):
    """A Python complex, or a sympy number known not to be real (sympy is not imported)."""
    if isinstance(x, complex):
        return True
    return type(x).__module__.startswith("sympy") and getattr(x, "is_real", None) is False


def _short(value, limit=80):
    """``repr(value)``, cut to ``limit`` characters (a 400-digit integer in a message is noise)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _refuse_non_real(x, what):
    """ParameterError naming ``what`` if the scalar ``x`` is None, a bool or complex."""
    if x is None:
        raise ParameterError(f"{what} must be a real number, got None")
    if isinstance(x, (bool, np.bool_)):
        raise ParameterError(f"{what} must be a real number, got the bool {x!r}")
    if _is_complex_object(x) or isinstance(x, np.complexfloating):
        raise ParameterError(f"{what} must be real, got the complex value {x!r}")


def real_array(value, what="value", *, finite=True):
    """``value`` as a finite float ndarray, from numeric input only.

    Numbers, numpy numeric arrays, (nested) sequences of numbers and sympy numbers are
    converted with ``float``; nothing is parsed or evaluated. Text (``str``, ``bytes``,
    numpy string arrays, 0-d included, or sequences holding any) is refused, so is a
    complex value or dtype (even with a zero imaginary part), booleans (``True`` is not 1.0)
    and None. A float64 array is returned as it is (not copied).

    Raises
    ------
    ParameterError
        Text, complex, boolean, None, non-numeric, too large for a float or non-finite input;
        the message names ``what``.
    """
    if type(value) is float:  # the common scalar: no numpy round trip through the checks below
        if finite and not math.isfinite(value):
            raise ParameterError(f"{what} has non-finite values: {value!r}")
        return np.array(value)
    if type(value) is np.ndarray and value.dtype == np.float64:  # the common array: nothing to refuse
        if finite and not _all_finite(value):
            raise ParameterError(f"{what} has non-finite values: {value!r}")
        return value
    if isinstance(value, (str, bytes)):
        raise ParameterError(f"{what} must be numeric, got the string {value!r}")
    _refuse_non_real(value, what)
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be real numbers, got {_short(value)}") from None
    if arr.dtype.kind in "USV":
        raise ParameterError(f"{what} must be numeric, got text {value!r}")
    if arr.dtype.kind == "O":
        for x in arr.ravel():
            if isinstance(x, (str, bytes)):
                raise ParameterError(f"{what} must be numeric, got the string {x!r}")
            _refuse_non_real(x, what)
    if arr.dtype.kind in "bc":
        # a bool is not a spring constant (True would pass as 1.0), and a complex dtype is
        # refused even with a zero imaginary part (the caller computed something complex)
        kind = "booleans" if arr.dtype.kind == "b" else "complex values"
        raise ParameterError(f"{what} must be real numbers, got {kind} {_short(value)}")
    try:
        arr = arr.astype(float, copy=False)  # a 1e7-point sweep must not copy its input
    except OverflowError:
        raise ParameterError(f"{what} = {_short(value)} is too large for a float") from None
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be real numbers, got {_short(value)}") from None
    if finite and not _all_finite(arr):
        raise ParameterError(f"{what} has non-finite values: {value!r}")
    return arr


def _all_finite(arr):
    # a sum is a cheap pass that is finite only if every entry is (inf - inf is NaN); only
    # if it is not (a NaN/inf, or an overflow of huge finite entries) is the elementwise
    # check needed
    if arr.size <= 8:  # one-point calls: Python floats are cheaper than a numpy reduction
        return all(map(math.isfinite, arr.ravel().tolist()))
    if arr.size >= 64:
        with np.errstate(over="ignore", invalid="ignore"):
            if np.isfinite(arr.sum()):
                return True
    return bool(np.all(np.isfinite(arr)))


def as_wavevectors(q):
    """Cartesian wavevectors as a float array of shape (..., 2), validated.

    Raises
    ------
    ParameterError
        Non-numeric input (a ``ValueError``).
    ValueError
        No trailing axis of length 2, or non-finite values.
    """
    arr = real_array(q, "wavevectors", finite=False)
    if arr.ndim == 0 or arr.shape[-1] != 2:
        raise ValueError(f"wavevectors need a trailing axis of length 2 (qx, qy); got shape {arr.shape}")
    if not _all_finite(arr):
        raise ValueError("wavevectors contain non-finite values")
    return arr


#: ``conventions.GAUGES``, read once (a function-level import costs ~1.5 µs, and every
#: evaluator lookup of a one-point call checks its gauge here)
_GAUGES = []


def gauge_name(gauge, allowed=None):
    """``gauge`` if it is one of ``allowed`` (default ``conventions.GAUGES``), else ValueError."""
    if allowed is None:
        if not _GAUGES:
            from .conventions import GAUGES

            _GAUGES.append(GAUGES)
        allowed = _GAUGES[0]
    if not isinstance(gauge, str) or gauge not in allowed:
        raise ValueError(f"gauge must be one of {list(allowed)}, got {gauge!r}")
    return gauge
