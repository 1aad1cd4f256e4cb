r"""Compiled Bloch matrices: every numeric evaluation of D(q) is compiled here.

One :class:`BlochEvaluator` per (lattice, gauge) says what it was built from and which
route its sweeps take:

* ``"closed-form 2x2"`` (one site per cell): the fused kernel of
  :func:`oddbands.fast.kernel_source` writes λ, ω = -iλ/γ and the error bound of
  :mod:`oddbands.accuracy` in one pass into preallocated arrays (numba; numpy in
  cache-sized blocks for tiny sweeps or without numba);
* ``"real form"`` (inversion symmetry): :math:`D_r = S^{-1}D_{\rm site}S` real
  (:func:`oddbands.fast.real_form` derives it); eigenvalues, ω and the plain error bound in
  one pass of the fused kernel of :mod:`oddbands._realkernel` (:meth:`BlochEvaluator.eigenvalues_real`,
  :func:`real_kernel`), eigenvectors by LAPACK on the lambdified D_r;
* ``"general"``: the lambdified complex D(q) itself.

Everything compiled from sympy goes through this module: :func:`compiled_matrix` (D in
either gauge, or the translation basis), :func:`compiled_real_form`
and :func:`numba_kernel`. The functions here take validated
float arrays (wavevectors (..., 2), parameters ``{name: array broadcastable}``): the
public entry points validate once (:mod:`oddbands.validation`), inner loops call these
directly.
"""
from __future__ import annotations

import math
import types

import numpy as np

from .. import conventions, fast
from .._cache import cached
from ..lattice import Lattice
from ..validation import gauge_name
from ..symbolic import dynamical_matrix, translation_basis_matrix
from .._matrixcode import LambdifiedMatrix, stored_matrix

__all__ = ["BlochEvaluator", "evaluator", "compiled_matrix", "compiled_real_form",
           "numba_kernel", "real_kernel"]


def _lambdify(lattice, kind, build, dtype=complex):
    """The :class:`LambdifiedMatrix` of the sympy matrix ``build()``: its generated code stored
    on disk (:mod:`oddbands._matrixcode`), so a warm process needs no sympy."""
    return stored_matrix(kind, lattice, build, dtype)


def compiled_matrix(lattice: Lattice, gauge: str = conventions.DEFAULT_GAUGE):
    """D(q) of ``lattice`` in ``gauge`` (``"cell"``, ``"site"``; ``"translations"`` for
    :func:`oddbands.symbolic.translation_basis_matrix`) as a :class:`LambdifiedMatrix`.

    Built once per (lattice, gauge) however it is asked for (``compiled_matrix(lat)``,
    ``compiled_matrix(lat, "cell")`` and ``gauge="cell"`` are one cache entry: lambdifying
    a kagome D costs ~0.1 s)."""
    return _compiled_matrix(lattice, gauge_name(gauge, (*conventions.GAUGES, "translations")))


@cached(maxsize=64)
def _compiled_matrix(lattice, gauge):
    if gauge == "translations":
        return _lambdify(lattice, gauge, lambda: translation_basis_matrix(lattice))
    return _lambdify(lattice, gauge, lambda: dynamical_matrix(lattice, gauge))


@cached(maxsize=64)
def compiled_real_form(lattice: Lattice):
    """The real form D_r (:func:`oddbands.fast.real_form`) as a float :class:`LambdifiedMatrix`
    and the numeric similarity S (complex, (m, m)) with D_site = S D_r S^{-1}."""
    return _lambdify(lattice, "real", lambda: fast.real_form(lattice)[0], float), fast.similarity(lattice)


@cached(maxsize=64)
def _module_2x2(lattice: Lattice):
    return fast.generated_module("2x2", lattice, lambda: fast.source_2x2(lattice))


@cached(maxsize=256)
def numba_kernel(lattice: Lattice, *, parallel=True):
    """The compiled fused 2x2 kernel (serial or parallel) of :func:`oddbands.fast.kernel_source`;
    machine code cached on disk by numba when its source is (``fast.generated_module``)."""
    # numpy's error model: the common path divides on both sides of a select (its divisors are
    # not zero where the quotient is used); Python's checks each divisor, a branch per division
    return _compile(*_module_2x2(lattice), parallel, fastmath=False, error_model="numpy")


def _compile(mod, on_disk, parallel, **options):
    """``kernel_parallel`` or ``kernel_serial`` of a generated module, compiled by numba (machine
    code cached on disk when the module's source is)."""
    numba = fast._numba()
    mod.prange = numba.prange
    if hasattr(mod, "_block2x2") and not hasattr(mod, "_block2x2_py"):
        # the 2x2 kernels' block (fast.kernel_source), compiled once for both (they find it as a
        # global of their module); its Python text is kept for the Python twin (_python_2x2)
        mod._block2x2_py = mod._block2x2
        mod._block2x2 = numba.njit(cache=on_disk, **options)(mod._block2x2_py)
    fn = mod.kernel_parallel if parallel else mod.kernel_serial
    return numba.njit(parallel=bool(parallel), cache=on_disk, **options)(fn)


def _python_2x2(mod):
    """``kernel_serial`` of a generated 2x2 module run by Python, on the block's Python text even
    once :func:`_compile` has made the module's ``_block2x2`` a numba dispatcher: called from
    Python, the dispatcher would compile a specialisation of its own for arrays numba types
    differently from the kernels' call (a one-point q is C-contiguous, read-only q, a parameter
    array), seconds each. The same operations in the same order: the same bits (tests/test_fast.py)."""
    fn = mod.kernel_serial
    block = mod.__dict__.get("_block2x2_py", mod._block2x2)
    return types.FunctionType(fn.__code__, {**mod.__dict__, "_block2x2": block}, fn.__name__)


@cached(maxsize=64)
def _module_real(lattice: Lattice):
    from .. import _realkernel

    return fast.generated_module(_realkernel.source_key(), lattice, lambda: _realkernel.source(lattice))


@cached(maxsize=256)
def real_kernel(lattice: Lattice, *, parallel=True):
    """The compiled fused real-form kernel (serial or parallel) of :mod:`oddbands._realkernel`;
    machine code cached on disk by numba when its source is (``fast.generated_module``)."""
    from .._realkernel import compiled_point

    mod, on_disk = _module_real(lattice)
    mod.point = compiled_point()
    return _compile(mod, on_disk, parallel, error_model="numpy", nogil=True)


class BlochEvaluator:
    """The compiled D(q) of one (lattice, gauge), and the route its sweeps take.

    Built once per (lattice, gauge) by :func:`evaluator`; ``repr`` and :meth:`describe` say
    what it was built from. Methods take validated arrays and do not validate again.
    Immutable (assigning an attribute raises ``AttributeError``): one evaluator is shared by
    every later call on its lattice, so changing it (``names``, ``path``) would corrupt
    them all.
    """

    __slots__ = ("lattice", "gauge", "path", "key", "names", "_compiled")

    def __init__(self, lattice: Lattice, gauge: str = conventions.DEFAULT_GAUGE):
        if lattice.dim == 2:
            path = "closed-form 2x2"
        elif fast.inversion_permutation(lattice) is not None:
            path = "real form"
        else:
            path = "general"
        fields = {"lattice": lattice, "gauge": gauge_name(gauge), "path": path,
                  "names": tuple(lattice.parameters),  # computed by the lattice on every access
                  "key": fast.cache_key("2x2" if lattice.dim == 2 else "bloch", lattice),
                  # compiled kernels and the generated module, filled on first use (private):
                  # a lattice hashes its exact sympy geometry, which costs more than a
                  # one-point kernel call, so the hot path looks nothing up by lattice
                  "_compiled": {"kernels": {}, "module": None, "python": None}}
        for name, value in fields.items():
            object.__setattr__(self, name, value)

    def __setattr__(self, name, value):
        raise AttributeError(f"a BlochEvaluator is immutable (shared by every call on its lattice); "
                             f"cannot set {name!r}")

    def __delattr__(self, name):
        raise AttributeError(f"a BlochEvaluator is immutable; cannot delete {name!r}")

    def __repr__(self):
        lat = self.lattice
        return (f"BlochEvaluator(lattice={lat.name!r}, sites={lat.n_sites}, bonds={len(lat.bonds)}, "
                f"gauge={self.gauge!r}, path={self.path!r}, key={self.key!r})")

    def describe(self):
        """Several lines: the lattice, its sites and bonds, argument order, route and cache key."""
        lat = self.lattice
        lines = [repr(self), f"  D(q): {lat.dim}x{lat.dim}, arguments (qx, qy, {', '.join(lat.parameters)})"]
        lines += [f"  site {s.name} at {tuple(s.position)}" for s in lat.sites]
        lines += [f"  bond {b.tail}->{b.head} cell {tuple(b.cell)}: {b.k}, {b.ko}" for b in lat.bonds]
        lines.append({"closed-form 2x2": "  route: fused numba kernel (λ, ω, error bound in one pass)",
                      "real form": "  route: real form S^-1 D_site S: fused numba kernel (D_r, λ, ω, bound, order)",
                      "general": "  route: lambdified complex D(q), general eigensolver"}[self.path])
        return "\n".join(lines)

    def matrix(self, q, params):
        """D(q) in this gauge: complex (..., m, m)."""
        return compiled_matrix(self.lattice, self.gauge)(q, params)

    def real_matrices(self, q, params):
        """The real form D_r(q): float (..., m, m) (``path == "real form"`` only)."""
        return compiled_real_form(self.lattice)[0](q, params)

    @property
    def similarity(self):
        """S (m, m) complex of the real form: D_site = S D_r S^{-1} (:func:`oddbands.fast.similarity`)."""
        return fast.similarity(self.lattice)

    def eigenvalues_2x2(self, q, params, *, use_numba=None, gamma=None, bound=False):
        """λ (..., 2), band-sorted, of a one-site lattice, without forming D; ω and the bound.

        Parameters
        ----------
        q : numpy.ndarray (..., 2) float
        params : {name: float array broadcastable to q[..., 0]}
            Scalars are read in place (stride 0), never copied to the sweep's length.
        use_numba : bool, optional
            Default: the fused kernel when numba is available and the sweep is not tiny
            (or the kernel is already loaded); else numpy in cache-sized blocks.
        gamma : float, optional
            With it, ω = -iλ/γ (``conventions`` item 4) too, from the same pass.
        bound : bool
            Also the error bound of :mod:`oddbands.accuracy` (2x2 closed form), same pass.

        Returns
        -------
        lam : complex (..., 2); om : complex (..., 2) or None; bnd : float (..., 2) or None
        """
        shape = np.broadcast_shapes(q.shape[:-1], *(np.shape(params[p]) for p in self.names))
        n = math.prod(shape)
        out = np.empty((n, 2), dtype=complex)
        om = np.empty((n, 2), dtype=complex) if gamma is not None else None
        bnd = np.empty((n, 2)) if bound else None
        if use_numba is None:
            use_numba = fast.HAVE_NUMBA and (n > fast.NUMPY_MAX or bool(self._compiled["kernels"]))
        if n and (use_numba or n <= SCALAR_MAX):
            # a handful of points: the kernel's own source run by Python (no numba, no numpy
            # call per operation) is the cheapest route, and gives the same bits
            self._run_kernel(q, params, shape, n, gamma, out, om, bnd, compiled=use_numba and n > SCALAR_MAX)
        elif n:
            self._run_numpy(q, params, shape, n, gamma, out, om, bnd)
        return tuple(None if a is None else a.reshape(shape + (2,)) for a in (out, om, bnd))

    @property
    def module(self):
        """The generated module of the 2x2 kernels (numpy ``block``, Python/numba kernels)."""
        c = self._compiled
        if c["module"] is None:
            c["module"] = _module_2x2(self.lattice)[0]
        return c["module"]

    def _python_kernel(self):
        c = self._compiled
        if c["python"] is None:
            c["python"] = _python_2x2(self.module)
        return c["python"]

    def _kernel(self, parallel):
        kernels = self._compiled["kernels"]
        if parallel not in kernels:
            kernels[parallel] = numba_kernel(self.lattice, parallel=parallel)
        return kernels[parallel]

    def eigenvalues_real(self, q, params, *, bound=True, gamma=None, slow_rtol=0.0, kappa_cheap=math.inf):
        """The fused real-form pass (:mod:`oddbands._realkernel`; ``path == "real form"``).

        Parameters
        ----------
        q : numpy.ndarray (..., 2) float; params : {name: float array broadcastable to q[..., 0]}
        bound : bool
            Also the plain (Smith) error bound.
        gamma : float, optional
            With it, ω = -iλ/γ (``conventions`` item 4) too, from the same pass.
        slow_rtol, kappa_cheap : float
            ``oddbands.accuracy.SLOW_RTOL`` and ``KAPPA_CHEAP`` (the flags' thresholds).

        Returns
        -------
        lam : complex (n, m) band-sorted; bnd : float (n, m) or None; om : complex (n, m) or None;
        flag : uint8 (n,)
            ``n`` points of the broadcast shape, flattened; flag bits as in :mod:`oddbands._realkernel`.
        """
        shape = fast.sweep_shape(q, params, self.names)
        n, m = math.prod(shape), self.lattice.dim
        lam = np.empty((n, m), dtype=complex)
        bnd = np.empty((n, m)) if bound else np.empty((1, m))
        om = np.empty((n, m), dtype=complex) if gamma is not None else np.empty((1, m), dtype=complex)
        flag = np.zeros(n, dtype=np.uint8)
        if n:
            qb, pargs = self._kernel_args(q, params, shape)
            # one machine-code signature whatever the caller's arrays: C-contiguous, read-only
            # inputs (numba types layout and writability; each new combination would compile
            # the kernel again, seconds)
            inputs = [np.ascontiguousarray(qb)] + [np.ascontiguousarray(a) if i % 2 == 0 else a
                                                   for i, a in enumerate(pargs)]
            for i, a in enumerate(inputs):
                if isinstance(a, np.ndarray):
                    inputs[i] = a.view()
                    inputs[i].flags.writeable = False
            kern = self._compiled["kernels"].get(("real", fast.use_parallel(n)))
            if kern is None and n <= fast.NUMPY_MAX:
                # a fresh process's first small calls: the generated kernel run by Python, the
                # same bits without numba's start-up (_realkernel.python_twin)
                from .._realkernel import python_twin

                kern = python_twin(_module_real(self.lattice)[0], n)
            if kern is None:
                kern = self._compiled["kernels"][("real", fast.use_parallel(n))] = real_kernel(
                    self.lattice, parallel=fast.use_parallel(n))
            kern(*inputs, float(slow_rtol), float(kappa_cheap), lam, bnd, bool(bound), om,
                 1.0 / float(gamma or 1.0), gamma is not None, flag)
        return lam, (bnd if bound else None), (om if gamma is not None else None), flag

    def _kernel_args(self, q, params, shape):
        """Flat wavevectors (n, 2) and the ``P, S`` parameter arguments of a generated kernel."""
        # views, not copies: a 1e7-point sweep must not duplicate its wavevectors
        qb = q.reshape(-1, 2) if q.shape[:-1] == shape else np.broadcast_to(q, shape + (2,)).reshape(-1, 2)
        pargs = []
        for p in self.names:
            v = np.asarray(params[p], float)
            if v.size == 1 or (v.ndim == 1 and v.strides == (0,)):  # a scalar, or a broadcast one
                pargs += [np.ascontiguousarray(v.reshape(-1)[:1]), 0]
            else:
                pargs += [np.ascontiguousarray(np.broadcast_to(v, shape).reshape(-1)), 1]
        return qb, pargs

    def _run_kernel(self, q, params, shape, n, gamma, out, om, bnd, *, compiled=True):
        qb, pargs = self._kernel_args(q, params, shape)
        inputs = [qb[:, 0], qb[:, 1], *pargs]
        kern = self._kernel(fast.use_parallel(n)) if compiled else self._python_kernel()
        kern(*(_read_only(inputs) if compiled else inputs), 1.0 if gamma is None else float(gamma), out,
             out if om is None else om, om is not None, _NOBOUND if bnd is None else bnd, bnd is not None,
             _NOBOUND, False)

    def sweep_2x2(self, q, params, *, gamma=None, bound=True, copy_q=True):
        """The compiled 2x2 pass of a whole sweep, q's finiteness check and copy included.

        :meth:`eigenvalues_2x2` for wavevectors not yet checked: the kernel reads each q once,
        writes the result's own copy of it (``copy_q``; first touched, like every output, by
        the thread that computes that block) and counts the non-finite ones, so no serial pass
        over q precedes the parallel one.

        Parameters
        ----------
        q : numpy.ndarray (n, 2) float, not checked for finiteness
        params : {name: float array broadcastable to (n,)} (checked)
        gamma, bound : as for :meth:`eigenvalues_2x2`
        copy_q : bool
            Also return a copy of ``q`` (n, 2) written in the same pass (else None).

        Returns
        -------
        lam : complex (n, 2); om : complex (n, 2) or None; bnd : float (n, 2) or None;
        qc : float (n, 2) or None

        Raises
        ------
        ValueError
            ``q`` contains non-finite values (as :func:`oddbands.validation.as_wavevectors`).
        """
        n = q.shape[0]
        lam = np.empty((n, 2), dtype=complex)
        om = np.empty((n, 2), dtype=complex) if gamma is not None else lam
        bnd = np.empty((n, 2)) if bound else _NOBOUND
        qc = np.empty((n, 2)) if copy_q else _NOBOUND
        _, pargs = self._kernel_args(q, params, (n,))
        bad = self._kernel(fast.use_parallel(n))(*_read_only([q[:, 0], q[:, 1], *pargs]),
                                                 1.0 if gamma is None else float(gamma),
                                                 lam, om, gamma is not None, bnd, bool(bound), qc, bool(copy_q))
        if bad:
            raise ValueError("wavevectors contain non-finite values")
        return lam, (om if gamma is not None else None), (bnd if bound else None), (qc if copy_q else None)

    def _run_numpy(self, q, params, shape, n, gamma, out, om, bnd):
        qb = np.broadcast_to(q, shape + (2,)).reshape(-1, 2)
        pb = [np.broadcast_to(np.asarray(params[p], float), shape).reshape(-1) for p in self.names]
        block = self.module.block
        for start in range(0, n, fast.BLOCK):
            sl = slice(start, start + fast.BLOCK)
            m = qb[sl].shape[0]
            T, disc, det, b2, s = (np.broadcast_to(np.asarray(x, float), (m,))
                                   for x in block(qb[sl, 0], qb[sl, 1], *(p[sl] for p in pb)))
            out[sl] = fast._roots_numpy(T, disc, det)
            tiny = np.flatnonzero((s < fast.UNDERFLOW_S) & np.any(qb[sl] != 0.0, axis=-1))
            scaled = None
            if tiny.size:  # Disc and Det may underflow: from scaled entries (the kernel's branch)
                rows = qb[sl][tiny]
                out[sl][tiny], sb = fast.tiny_roots(self.module.entries, rows[:, 0], rows[:, 1],
                                                    [p[sl][tiny] for p in pb], s[tiny])
                scaled = (tiny, sb)
            if bnd is not None:
                bnd[sl] = fast.bound_numpy(disc, b2, s, out[sl], np.any(qb[sl] != 0.0, axis=-1), scaled)[:, None]
        if om is not None:
            conventions.omega_into(out, gamma, om)


def _read_only(inputs):
    """Read-only views of the array ``inputs`` of a compiled 2x2 kernel (ints pass through): one
    machine-code signature whether the caller's q and parameters are writable, read-only or
    broadcast (numba types writability; each new combination compiles the kernel again, seconds)."""
    out = []
    for a in inputs:
        if isinstance(a, np.ndarray):
            a = a.view()
            a.flags.writeable = False
        out.append(a)
    return out


_NOBOUND = np.empty((1, 2))
#: Sweeps of at most this many points run the kernel's Python source (no numba import)
SCALAR_MAX = 4


def evaluator(lattice: Lattice, gauge: str = conventions.DEFAULT_GAUGE) -> BlochEvaluator:
    """The :class:`BlochEvaluator` of (lattice, gauge), built once (bounded cache): the same
    object however the gauge is given (``evaluator(lat) is evaluator(lat, gauge="cell")``).

    Raises
    ------
    ValueError
        ``gauge`` not one of ``conventions.GAUGES``.
    """
    return _evaluator(lattice, gauge_name(gauge))


@cached(maxsize=128)
def _evaluator(lattice, gauge):
    return BlochEvaluator(lattice, gauge)
