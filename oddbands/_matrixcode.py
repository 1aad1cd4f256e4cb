r"""A symbolic matrix of the package as generated numpy code, stored on disk.

Every lambdified matrix (D(q) in either gauge or the translation basis, the real form
:math:`D_r = S^{-1} D_{\rm site} S`) is the code ``sympy.lambdify(..., modules="numpy",
cse=True)`` writes for it. :func:`stored_matrix` writes that code once into a module of the
disk cache (:func:`oddbands.fast.generated_module`, keyed by the lattice's exact geometry,
the package, sympy and this module), with the numpy functions it calls imported by name,
and a later process runs it from there: the same code on the same functions, so the same
bits, without importing sympy or deriving D(q) (the near-Γ points of a honeycomb band path
need D(q) itself, and the derivation with sympy's import costs ~1-3 s of a fresh process).

The sympy matrix itself is still what every result is derived from: :class:`LambdifiedMatrix`
keeps the way to build it and builds it when ``matrix`` (or ``args``) is asked for.
``tests/test_symbolic.py`` ties the stored code to a fresh lambdify of the symbolic matrix.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from . import fast
from ._cache import cached

__all__ = ["LambdifiedMatrix", "stored_matrix", "matrix_source"]


def _fill(entries, shape, m, dtype):
    """Entries of a lambdified m x m matrix into one (shape, m, m) array (constants and
    lower-rank entries broadcast by numpy)."""
    out = np.empty(shape + (m, m), dtype=dtype)
    for (i, j), e in zip(np.ndindex(m, m), entries):
        out[..., i, j] = e
    return out


class LambdifiedMatrix:
    """A sympy matrix lambdified (common subexpressions shared) as ``f(q, params)``.

    Immutable (one object per lattice is shared by every call on it).

    Attributes
    ----------
    names : tuple of str
        The parameter names, sorted: the function's arguments are ``qx, qy, *names``.
    func : callable
        The generated numpy function ``func(qx, qy, *params) -> list of entries``.
    dtype : type
        ``complex`` (D(q)) or ``float`` (the real form).
    size : int
        m of the m x m matrix.
    matrix : sympy.ImmutableMatrix
        The symbolic source (built on first access: sympy is imported then).
    args : tuple of sympy.Symbol
        ``qx, qy, *sorted parameters``.
    """

    __slots__ = ("names", "func", "dtype", "size", "_build", "_matrix")

    def __init__(self, names, func, dtype, size, build):
        for k, v in (("names", tuple(names)), ("func", func), ("dtype", dtype), ("size", int(size)),
                     ("_build", build), ("_matrix", None)):
            object.__setattr__(self, k, v)

    def __setattr__(self, name, value):
        raise AttributeError(f"a LambdifiedMatrix is immutable (shared by every call on its lattice); "
                             f"cannot set {name!r}")

    def __repr__(self):
        return f"LambdifiedMatrix({self.size}x{self.size} {self.dtype.__name__}, args=(qx, qy, {', '.join(self.names)}))"

    @property
    def matrix(self):
        if self._matrix is None:
            import sympy as sp

            object.__setattr__(self, "_matrix", sp.ImmutableMatrix(self._build()))
        return self._matrix

    @property
    def args(self):
        from .symbolic import parameter_symbol, wavevector_symbols

        return (*wavevector_symbols(), *(parameter_symbol(p) for p in self.names))

    def __call__(self, q, params):
        """The matrix at wavevectors ``q`` (..., 2) and parameter arrays broadcastable to
        ``q[..., 0]``: (broadcast shape, m, m). No validation (callers validated once)."""
        inputs = [q[..., 0], q[..., 1], *(params[p] for p in self.names)]
        shape = np.broadcast_shapes(*(np.shape(x) for x in inputs))
        return _fill(self.func(*inputs), shape, self.size, self.dtype)


@cached(maxsize=1)
def _own_key():
    # the stored text is this module's way of writing lambdify's code, of a D(q) built with the
    # signs of conventions: a change to either must not load a file written before it (fast's
    # key adds symbolic, lattice, fast, accuracy, the lattice's exact text and sympy's version)
    here = Path(__file__).parent
    return hashlib.sha256(b"".join((here / f).read_bytes() for f in ("_matrixcode.py", "conventions.py"))).hexdigest()[:12]


def _lambdified(lattice, M):
    import sympy as sp

    from .symbolic import parameter_symbol, wavevector_symbols

    args = (*wavevector_symbols(), *(parameter_symbol(p) for p in lattice.parameters))
    return sp.lambdify(args, list(M), modules="numpy", cse=True)


def matrix_source(lattice, M, label):
    """The module text of matrix ``M`` (m x m sympy) of ``lattice``: lambdify's code as the
    function ``func``, the numpy names it calls imported by name, ``SIZE`` and ``NAMES``.

    Raises
    ------
    ValueError
        The code calls something that is not numpy's own function of that name (it then
        cannot run outside lambdify's namespace: the caller keeps the lambdified function).
    """
    import inspect

    func = _lambdified(lattice, M)
    names = sorted(func.__code__.co_names)
    bad = [n for n in names if getattr(np, n, None) is not func.__globals__.get(n)]
    if bad:
        raise ValueError(f"lambdified code of {label} calls {bad}: not numpy functions")
    src = inspect.getsource(func).replace(f"def {func.__name__}(", "def func(", 1)
    lines = [f"# generated by oddbands._matrixcode: {label} of lattice {lattice.name!r}; do not edit",
             "# (sympy.lambdify(..., modules='numpy', cse=True) of the symbolic matrix)"]
    if names:
        lines.append(f"from numpy import {', '.join(names)}")
    lines += [f"SIZE = {M.shape[0]}", f"NAMES = {tuple(lattice.parameters)!r}", "", "", src]
    return "\n".join(lines)


def stored_matrix(kind, lattice, build, dtype=complex):
    """The :class:`LambdifiedMatrix` of the symbolic matrix ``build()`` of ``lattice``, its code
    read from the disk cache when stored (no sympy), else generated and stored.

    ``kind`` names the matrix in the cache key (``"cell"``, ``"site"``, ``"translations"``,
    ``"real"``).
    """
    names = tuple(lattice.parameters)
    made = {}

    def generate():
        made["M"] = M = build()
        return matrix_source(lattice, M, kind)

    try:
        mod, _ = fast.generated_module(f"matrix-{kind}-{_own_key()}", lattice, generate)
    except ValueError:  # not storable: lambdify's own function, in memory
        M = made.get("M")
        M = build() if M is None else M
        return LambdifiedMatrix(names, _lambdified(lattice, M), dtype, M.shape[0], build)
    if tuple(mod.NAMES) != names:  # pragma: no cover - a key collision
        raise RuntimeError(f"stored {kind} matrix of {lattice.name!r} has parameters {mod.NAMES}, not {names}")
    return LambdifiedMatrix(names, mod.func, dtype, mod.SIZE, build)
