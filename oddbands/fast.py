r"""Fast paths for sweeps, each tied to the symbolic D(q) by tests.

* **2x2 (one site per cell)**: eigenvalues in closed form from the symbolic trace T,
  determinant Δ and stable discriminant :math:`(D_{00} - D_{11})^2 + 4D_{01}D_{10}`,
  lambdified together (common subexpressions shared), with the stable quadratic formula
  :math:`\lambda_1 = T/2 + s\sqrt{\mathrm{Disc}}/2` (s chosen so there is no
  cancellation), :math:`\lambda_2 = \Delta/\lambda_1`. No (N, 2, 2) stack is built.
* **n x n with inversion symmetry**: D in the site gauge obeys
  :math:`D(\mathbf q)^* = P D(\mathbf q) P` for the site permutation P of the inversion,
  so :math:`S = (1 + iP)/\sqrt2` makes :math:`D_r = S^{-1}DS` real (:math:`S^*S^{-1} =
  -iP`). Real eigen-solves (LAPACK ``dgeev``) are several times cheaper than complex ones,
  and real conjugate pairs come out exactly conjugate.

Both keep the sort order of ``conventions`` item 5.

**Generated code is cached on disk.** The sources generated from sympy (the fused 2x2
kernel and its numpy twin) are written once to a cache directory (``$ODDBANDS_CACHE_DIR``,
else ``$XDG_CACHE_HOME/oddbands`` or ``~/.cache/oddbands``), keyed by the lattice's exact
geometry, the package version, ``conventions.CONVENTIONS_VERSION`` and this module's own
source, and compiled by numba with ``cache=True``: a fresh process loads machine code
instead of recompiling (about 1.5 s). Only generated Python source is stored, never a
pickle; an unwritable cache directory falls back to in-memory compilation.

**Fork safety and small sweeps.** Each kernel exists serial and parallel. The parallel one
runs only for large sweeps (``PARALLEL_MIN`` points) and never in a process forked from
one that already started numba's threads: GNU OpenMP aborts a forked child that opens a
parallel region, which made ``multiprocessing.Pool.map`` (fork) hang. A child therefore
runs the serial kernels (``os.register_at_fork``).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from functools import lru_cache
from itertools import permutations
from pathlib import Path

import numpy as np
import sympy as sp

from . import conventions
from .lattice import Lattice
from .numeric import numeric_dynamical_matrix
from .symbolic import dynamical_matrix, parameter_symbol, qx, qy

__all__ = ["closed_form_2x2", "eigenvalues_2x2", "inversion_permutation", "real_form", "numeric_real_form",
           "kernel_source", "HAVE_NUMBA"]

# optional: a fused compiled kernel; the numpy path below is the fallback. Imported on the
# first compiled sweep, not here: small calls never pay numba's ~0.3 s import.
HAVE_NUMBA = importlib.util.find_spec("numba") is not None


def _numba():
    import numba

    return numba


#: Points per block of the numpy path: keeps its temporaries in cache.
BLOCK = 1 << 13
#: Sweeps at least this long run the parallel kernel (below, thread start-up dominates).
PARALLEL_MIN = 1 << 15
#: Below this many points without a loaded numba kernel, the numpy path runs (no numba import).
NUMPY_MAX = 256

_FORKED = False


def _after_fork_in_child():
    global _FORKED
    _FORKED = True


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def use_parallel(n):
    """Whether a sweep of ``n`` points runs the parallel kernel in this process."""
    return n >= PARALLEL_MIN and not _FORKED


# -- on-disk cache of generated source ------------------------------------------------------
def cache_dir():
    """Directory of generated kernels (created on demand); see the module docstring."""
    env = os.environ.get("ODDBANDS_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "oddbands"


@lru_cache(maxsize=None)
def _generator_fingerprint():
    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()


def lattice_key(lattice: Lattice):
    """Exact text of a lattice's geometry and constant names (``srepr``: floats to all bits)."""
    parts = [sp.srepr(tuple(lattice.vectors))]
    parts += [f"{s.name}:{sp.srepr(tuple(s.position))}" for s in lattice.sites]
    parts += [f"{b.tail}>{b.head}@{tuple(b.cell)}:{b.k},{b.ko}" for b in lattice.bonds]
    return "\n".join(parts)


def _cache_key(kind, lattice):
    from . import __version__

    text = "\n".join([kind, lattice_key(lattice), __version__, conventions.CONVENTIONS_VERSION,
                      _generator_fingerprint()])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def generated_module(kind, lattice, generate):
    """The module of generated source ``generate()`` for (kind, lattice), from the disk cache.

    Returns ``(module, on_disk)``. The file is written atomically (temporary file and
    rename), so concurrent processes never read half a file.
    """
    name = f"oddbands_{kind}_{_cache_key(kind, lattice)}"
    path = cache_dir() / f"{name}.py"
    try:
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(generate())
            os.replace(tmp, path)
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        sys.modules[name] = mod  # numba's cache re-imports a kernel's module by name
        return mod, True
    except OSError:
        import types

        mod = types.ModuleType(name)
        exec(compile(generate(), f"<oddbands {kind} {lattice.name}>", "exec"), mod.__dict__)  # noqa: S102
        return mod, False


def _args(lattice):
    return (qx, qy, *(parameter_symbol(p) for p in lattice.parameters))


@lru_cache(maxsize=None)
def closed_form_2x2(lattice: Lattice):
    """Lambdified ``(T, Disc, Det)`` of a one-site lattice's D(q), broadcasting.

    Returns a callable ``f(qx, qy, *params) -> (T, Disc, Det)`` (arguments sorted as in
    :func:`oddbands.numeric_dynamical_matrix`) and the three sympy expressions.
    """
    exprs = _closed_form_exprs(lattice)
    func = sp.lambdify(_args(lattice), exprs, modules="numpy", cse=True)
    return func, exprs


@lru_cache(maxsize=None)
def _closed_form_exprs(lattice):
    D = dynamical_matrix(lattice)
    if D.shape != (2, 2):
        raise ValueError(f"closed_form_2x2 needs a one-site lattice; {lattice.name!r} has {lattice.n_sites}")
    return [D[0, 0] + D[1, 1], (D[0, 0] - D[1, 1]) ** 2 + 4 * D[0, 1] * D[1, 0],
            D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0]]


def _roots_numpy(T, disc, det):
    """Band-sorted roots of λ² - Tλ + det with real T, disc = T² - 4det (computed stably)."""
    out = np.empty(T.shape + (2,), dtype=complex)
    real = disc >= 0
    r = np.sqrt(np.abs(disc))
    # real pair: λ1 = (T + sign(T) r)/2 adds magnitudes; λ2 = det/λ1 (no cancellation)
    big = 0.5 * (T + np.copysign(r, T))
    with np.errstate(invalid="ignore", divide="ignore"):
        small = np.where(big != 0, det / np.where(big != 0, big, 1.0), 0.5 * (T - np.copysign(r, T)))
    lo, hi = np.minimum(big, small), np.maximum(big, small)
    # complex pair: T/2 ∓ i r/2, exactly conjugate, ordered by Im λ (conventions item 5)
    out.real[..., 0] = np.where(real, lo, 0.5 * T)
    out.real[..., 1] = np.where(real, hi, 0.5 * T)
    out.imag[..., 0] = np.where(real, 0.0, -0.5 * r)
    out.imag[..., 1] = np.where(real, 0.0, 0.5 * r)
    return out


def eigenvalues_2x2(lattice: Lattice, q, params, *, use_numba=None, gamma=None):
    """Eigenvalues (..., 2), band-sorted, of a one-site lattice without forming D.

    ``q`` (..., 2) float array; ``params`` {name: array broadcastable to q[..., 0]}.
    One-site D(q) is real, so T, Disc and Det are real. ``use_numba`` (default: when
    available and the sweep is not tiny) runs the fused compiled kernel of
    :func:`kernel_source`; otherwise numpy in cache-sized blocks. With ``gamma``, also
    returns ω = -iλ/γ (``conventions`` item 4), written by the same pass.
    Scalar parameters are read in place (stride 0), never copied to the sweep's length.
    """
    names = lattice.parameters
    shape = np.broadcast_shapes(q.shape[:-1], *(np.shape(params[p]) for p in names))
    n = int(np.prod(shape))
    out = np.empty((n, 2), dtype=complex)
    om = np.empty((n, 2), dtype=complex) if gamma is not None else out
    if use_numba is None:
        use_numba = HAVE_NUMBA and (n > NUMPY_MAX or _loaded_kernel(lattice))
    if use_numba and n:
        # views, not copies: a 1e7-point sweep must not duplicate its wavevectors
        qb = q.reshape(-1, 2) if q.shape[:-1] == shape else np.broadcast_to(q, shape + (2,)).reshape(-1, 2)
        pargs = []
        for p in names:
            v = np.asarray(params[p], float)
            if v.size == 1:
                pargs += [v.reshape(1), 0]
            else:
                pargs += [np.ascontiguousarray(np.broadcast_to(v, shape).reshape(-1)), 1]
        kern = _kernel(lattice, use_parallel(n))
        kern(qb[:, 0], qb[:, 1], *pargs, 1.0 if gamma is None else float(gamma), out, om, gamma is not None)
    elif n:
        qb = np.broadcast_to(q, shape + (2,)).reshape(-1, 2)
        pb = [np.broadcast_to(np.asarray(params[p], float), shape).reshape(-1) for p in names]
        block = _module_2x2(lattice).block
        for start in range(0, n, BLOCK):
            sl = slice(start, start + BLOCK)
            T, disc, det = block(qb[sl, 0], qb[sl, 1], *(p[sl] for p in pb))
            m = qb[sl].shape[0]
            out[sl] = _roots_numpy(*(np.broadcast_to(np.asarray(x, float), (m,)) for x in (T, disc, det)))
        if gamma is not None:
            om[:] = conventions.omega_from_eigenvalue(out, gamma)
    if gamma is None:
        return out.reshape(shape + (2,))
    return out.reshape(shape + (2,)), om.reshape(shape + (2,))


def _kernel_body(lattice):
    """Scalar code of T, disc, det at one point (indented 8), and the parameter count."""
    from sympy.printing.pycode import PythonCodePrinter

    exprs = _closed_form_exprs(lattice)
    names = lattice.parameters
    rename = {qx: sp.Symbol("_qx"), qy: sp.Symbol("_qy"),
              **{parameter_symbol(p): sp.Symbol(f"_p{i}") for i, p in enumerate(names)}}
    exprs = [e.xreplace(rename) for e in exprs]
    reps, (T, disc, det) = sp.cse(exprs, symbols=sp.numbered_symbols("_c"))
    pr = PythonCodePrinter({"standard": "python3"})
    lines = [f"        {pr.doprint(sym)} = {pr.doprint(val)}" for sym, val in reps]
    lines += [f"        T = {pr.doprint(T)}", f"        disc = {pr.doprint(disc)}", f"        det = {pr.doprint(det)}"]
    return lines, exprs, len(names)


def kernel_source(lattice: Lattice, loop="prange", name="kernel"):
    """Python source of the fused 2x2 kernel (scalar maths per q-point; compiled by numba).

    Generated from the sympy trace, discriminant and determinant after common
    subexpression elimination. Every symbol is renamed (``_qx``, ``_qy``, ``_p0``…) so
    no user-supplied name reaches the code; only sympy-printed numbers and ``math``.
    Arguments: ``QX, QY, P0, S0, P1, S1, …, G, OUT, OM, WITH_OMEGA`` with each parameter
    read as ``P[i * S]`` (stride 0 for a scalar), γ = ``G``; ω = -iλ/γ goes to ``OM``.
    """
    body, _, npar = _kernel_body(lattice)
    pargs = [x for i in range(npar) for x in (f"P{i}", f"S{i}")]
    args = ", ".join(["QX", "QY", *pargs, "G", "OUT", "OM", "WITH_OMEGA"])
    lines = [f"def {name}({args}):", f"    for i in {loop}(QX.shape[0]):",
             "        _qx = QX[i]", "        _qy = QY[i]"]
    lines += [f"        _p{i} = P{i}[i * S{i}]" for i in range(npar)]
    lines += body
    lines += ["        if disc >= 0.0:",
              "            r = math.sqrt(disc)",
              "            big = 0.5 * (T + math.copysign(r, T))",
              "            small = det / big if big != 0.0 else 0.5 * (T - math.copysign(r, T))",
              "            lo = min(big, small)",
              "            hi = max(big, small)",
              "            OUT[i, 0] = lo",
              "            OUT[i, 1] = hi",
              "            if WITH_OMEGA:",
              "                OM[i, 0] = complex(0.0, -lo / G)",
              "                OM[i, 1] = complex(0.0, -hi / G)",
              "        else:",
              "            r = 0.5 * math.sqrt(-disc)",
              "            h = 0.5 * T",
              "            OUT[i, 0] = complex(h, -r)",
              "            OUT[i, 1] = complex(h, r)",
              "            if WITH_OMEGA:",
              "                OM[i, 0] = complex(-r / G, -h / G)",
              "                OM[i, 1] = complex(r / G, -h / G)"]
    return "\n".join(lines) + "\n"


def _numpy_source(lattice):
    from sympy.printing.numpy import NumPyPrinter

    _, exprs, npar = _kernel_body(lattice)
    reps, (T, disc, det) = sp.cse(exprs, symbols=sp.numbered_symbols("_c"))
    pr = NumPyPrinter({"standard": "python3"})
    args = ", ".join(["_qx", "_qy", *(f"_p{i}" for i in range(npar))])
    lines = [f"def block({args}):"]
    lines += [f"    {pr.doprint(sym)} = {pr.doprint(val)}" for sym, val in reps]
    lines += [f"    return ({pr.doprint(T)}, {pr.doprint(disc)}, {pr.doprint(det)})"]
    return "\n".join(lines) + "\n"


def _source_2x2(lattice):
    return "\n".join([f"# generated by oddbands.fast for lattice {lattice.name!r}; do not edit",
                       "import math", "import numpy", "prange = range  # replaced by numba.prange before compiling",
                       "", _numpy_source(lattice), kernel_source(lattice, "range", "kernel_serial"),
                       kernel_source(lattice, "prange", "kernel_parallel")])


@lru_cache(maxsize=None)
def _module_2x2(lattice: Lattice):
    return generated_module("2x2", lattice, lambda: _source_2x2(lattice))[0]


_KERNELS = {}


def _loaded_kernel(lattice):
    return any(key[0] == lattice for key in _KERNELS)


def _kernel(lattice: Lattice, parallel=True):
    key = (lattice, bool(parallel))
    if key not in _KERNELS:
        mod, on_disk = generated_module("2x2", lattice, lambda: _source_2x2(lattice))
        numba = _numba()
        mod.prange = numba.prange
        fn = mod.kernel_parallel if parallel else mod.kernel_serial
        _KERNELS[key] = numba.njit(parallel=bool(parallel), fastmath=False, cache=on_disk)(fn)
    return _KERNELS[key]


@lru_cache(maxsize=None)
def inversion_permutation(lattice: Lattice):
    """The site permutation P with ``D_site(q)* = P D_site(q) P`` for all q and parameters,
    or None (checked numerically at random q and parameters, to round-off)."""
    n = lattice.n_sites
    if n > 6:
        return None
    f = numeric_dynamical_matrix(lattice, "site")
    rng = np.random.default_rng(0)
    samples = []
    for _ in range(3):
        q = rng.uniform(-4, 4, 2)
        p = {name: rng.uniform(0.3, 1.7) for name in lattice.parameters}
        samples.append(f(q, **p))
    for perm in permutations(range(n)):
        P = np.kron(np.eye(n)[list(perm)], np.eye(2))
        if all(np.allclose(np.conj(D), P @ D @ P, atol=1e-12 * np.abs(D).max()) for D in samples):
            return perm
    return None


@lru_cache(maxsize=None)
def real_form(lattice: Lattice):
    r"""Real sympy matrix :math:`D_r = S^{-1}D_{\rm site}S`, :math:`S = (1 + iP)/\sqrt2`, and S.

    Raises ValueError when the lattice has no inversion permutation.
    """
    perm = inversion_permutation(lattice)
    if perm is None:
        raise ValueError(f"lattice {lattice.name!r} has no inversion symmetry: no real form of D(q)")
    n = lattice.n_sites
    P = sp.kronecker_product(sp.Matrix(n, n, lambda i, j: 1 if perm[i] == j else 0), sp.eye(2))
    S = (sp.eye(2 * n) + sp.I * P) / sp.sqrt(2)
    Sinv = (sp.eye(2 * n) - sp.I * P) / sp.sqrt(2)  # P² = 1
    D = dynamical_matrix(lattice, "site")
    # S^{-1} D S = (D + PDP)/2 + i(DP - PD)/2 = Re D - (Im D) P, since PDP = D*: only the
    # real and imaginary parts of each entry are needed (no simplification; it took ~10 s)
    parts = [sp.expand_complex(e) for e in D]
    re = sp.Matrix(D.shape[0], D.shape[1], [sp.re(e) for e in parts])
    im = sp.Matrix(D.shape[0], D.shape[1], [sp.im(e) for e in parts])
    del Sinv
    return re - im * P, S


@lru_cache(maxsize=None)
def numeric_real_form(lattice: Lattice):
    """Lambdified real form: ``f(qx, qy, *params) -> list of entries`` and the numeric S."""
    Dr, S = real_form(lattice)
    func = sp.lambdify(_args(lattice), list(Dr), modules="numpy", cse=True)
    return func, np.array(S.evalf(), dtype=complex)


def real_matrices(lattice: Lattice, q, params):
    """The real form D_r at q (N, 2) as a float array (N, m, m)."""
    func, _ = numeric_real_form(lattice)
    m = lattice.dim
    entries = func(q[..., 0], q[..., 1], *(params[p] for p in lattice.parameters))
    out = np.empty(q.shape[:-1] + (m, m))
    for (i, j), e in zip(np.ndindex(m, m), entries):
        out[..., i, j] = e
    return out
