"""Bounded caches that hand out immutable values.

Every per-lattice cache in the package goes through :func:`cached`: a cache that hands a
mutable object to its callers lets one caller corrupt every later result
(``D = dynamical_matrix(lat); D[0, 0] = 0``). So each value is frozen once, when it is
computed: sympy matrices become ``ImmutableMatrix``, numpy arrays read-only, lists
tuples, dicts read-only mappings, recursively. Objects of other types (compiled
functions, frozen dataclasses) are returned as they are and must not be mutable.

The bound keeps a long session that builds many lattices (a parameter study over
geometries) from growing without limit; evicted entries are simply rebuilt.
"""
from __future__ import annotations

import functools
import threading
import types

import numpy as np

__all__ = ["cached", "cached_by_identity", "freeze", "DEFAULT_MAXSIZE"]

#: entries kept per cache; each entry is one lattice's derived object
DEFAULT_MAXSIZE = 128


def freeze(value):
    """Return ``value`` made immutable (recursively for containers).

    Parameters
    ----------
    value : object
        A sympy matrix, numpy array, list, tuple, dict, or any other object.

    Returns
    -------
    object
        ``ImmutableMatrix`` for a sympy ``MutableDenseMatrix``/``MutableSparseMatrix``;
        the same numpy array with ``writeable=False``; a tuple for a list or tuple; a
        ``MappingProxyType`` over a frozen copy for a dict; other objects unchanged.
    """
    if isinstance(value, np.ndarray):
        value.setflags(write=False)
        return value
    if isinstance(value, (list, tuple)) and not hasattr(value, "_fields"):
        return tuple(freeze(v) for v in value)
    if isinstance(value, tuple):  # a namedtuple: keep its type
        return type(value)(*(freeze(v) for v in value))
    if isinstance(value, dict):
        return types.MappingProxyType({k: freeze(v) for k, v in value.items()})
    mutable = getattr(value, "as_immutable", None)
    if mutable is not None and type(value).__module__.startswith("sympy"):
        return value.as_immutable()
    return value


def cached(maxsize: int | None = DEFAULT_MAXSIZE):
    """Decorator: an ``lru_cache`` of at most ``maxsize`` entries whose values are frozen.

    Parameters
    ----------
    maxsize : int
        Entries kept (least recently used evicted first). ``None`` is refused: every
        cache in the package is bounded.

    Returns
    -------
    callable
        The decorator. The wrapped function keeps ``cache_info`` and ``cache_clear``.
    """
    if maxsize is None or maxsize < 1:
        raise ValueError("caches in oddbands are bounded: give maxsize >= 1")

    def decorate(func):
        @functools.lru_cache(maxsize=maxsize)
        def frozen(*args, **kwargs):
            return freeze(func(*args, **kwargs))

        functools.update_wrapper(frozen, func)
        return frozen

    return decorate


def cached_by_identity(maxsize: int = DEFAULT_MAXSIZE, *, by_value: bool = True):
    """Decorator: :func:`cached` for a function of one object (and optional further hashable
    arguments), looked up by the object's identity first.

    For the hot paths of one-point calls: a :class:`~oddbands.lattice.Lattice` hashes its
    exact sympy geometry (3-5 µs, several times per call through value-keyed caches), while
    the whole budget of a warm one-point :func:`~oddbands.spectrum` is ~100 µs. A hit on the
    same object (and equal further arguments, e.g. a parameter row) costs one dict lookup; a
    miss goes through the value-keyed :func:`cached` (equal lattices still share one value).
    Each entry holds its object, so its ``id`` cannot be reused while the entry lives; at most
    ``maxsize`` entries (oldest dropped).

    Parameters
    ----------
    maxsize : int
        Entries kept at each level.
    by_value : bool
        False for an object that does not hash by value (a tuple of arrays): then identity
        only, the value computed (and frozen) on each miss.

    Returns
    -------
    callable
        The decorator; the wrapped function keeps ``cache_info`` (of the value-keyed
        cache, or of the identity level without one) and ``cache_clear`` (both levels).
    """
    if maxsize is None or maxsize < 1:
        raise ValueError("caches in oddbands are bounded: give maxsize >= 1")

    def decorate(func):
        by_val = cached(maxsize)(func) if by_value else None
        memo = {}
        lock = threading.Lock()  # eviction iterates the dict: another thread must not resize it then
        counts = [0, 0]  # identity-level hits, misses (for cache_info without a value level)

        def lookup(arg, *rest):
            key = (id(arg), *rest)
            hit = memo.get(key)  # a hit needs no lock (one atomic dict read)
            if hit is not None and hit[0] is arg:
                counts[0] += 1
                return hit[1]
            counts[1] += 1
            value = by_val(arg, *rest) if by_value else freeze(func(arg, *rest))
            with lock:
                if len(memo) >= maxsize:
                    memo.pop(next(iter(memo), None), None)  # the oldest entry (dicts keep insertion order)
                memo[key] = (arg, value)
            return value

        def cache_clear():
            with lock:
                memo.clear()
            if by_value:
                by_val.cache_clear()

        def identity_info():
            return functools._CacheInfo(counts[0], counts[1], maxsize, len(memo))

        functools.update_wrapper(lookup, func)
        lookup.cache_info = by_val.cache_info if by_value else identity_info
        lookup.cache_clear = cache_clear
        return lookup

    return decorate
