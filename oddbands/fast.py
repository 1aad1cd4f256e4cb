r"""Fast paths for sweeps: the generated code and the symbolic forms behind them.

This module writes code and derives forms; :mod:`oddbands.evaluator.bloch` compiles and
runs them (the one numeric seam). Each fast path is tied to the symbolic D(q) by tests.

* **2x2 (one site per cell)**: eigenvalues in closed form from the symbolic trace T,
  determinant Δ and stable discriminant :math:`(D_{00} - D_{11})^2 + 4D_{01}D_{10}`
  (:func:`closed_form_exprs`), with the stable quadratic formula
  :math:`\lambda_1 = T/2 + s\sqrt{\mathrm{Disc}}/2` (s chosen so there is no
  cancellation), :math:`\lambda_2 = \Delta/\lambda_1`. No (N, 2, 2) stack is built. The
  fused kernel (:func:`kernel_source`) also writes ω and the error bound of
  :mod:`oddbands.accuracy` from the same common subexpressions.
* **n x n with inversion symmetry**: D in the site gauge obeys
  :math:`D(\mathbf q)^* = P D(\mathbf q) P` for the site permutation P of the inversion,
  so :math:`S = (1 + iP)/\sqrt2` makes :math:`D_r = S^{-1}DS` real (:math:`S^*S^{-1} =
  -iP`; :func:`real_form`). Real eigen-solves are several times cheaper than complex
  ones, and real conjugate pairs come out exactly conjugate.

Both keep the sort order of ``conventions`` item 5.

**Generated code is cached on disk** (:mod:`oddbands._gencache`, whose names this module
re-exports): keyed by the lattice's exact geometry, the package version,
``conventions.CONVENTIONS_VERSION``, this module's own source (with the other files
:mod:`oddbands._gencache` lists) and sympy's version, compiled by
numba with ``cache=True``, so a fresh process loads machine code instead of recompiling (about
1.5 s). The real-form kernel's module also holds, as numbers written once by the generator, the
inversion permutation and S (:func:`inversion_permutation` and :func:`similarity` read them
back), so a warm process never imports sympy (the near-Γ redo routes' D(q):
:mod:`oddbands._matrixcode`); the key hashes this module, ``symbolic`` and ``lattice`` (what
those constants are derived with) and ``accuracy`` (the constants of η written into the kernels).

**Fork safety and small sweeps.** Each kernel exists serial and parallel. The parallel one
runs only for large sweeps (``PARALLEL_MIN`` points) and never in a process forked from
one that already started numba's threads: GNU OpenMP aborts a forked child that opens a
parallel region, which made ``multiprocessing.Pool.map`` (fork) hang. A child therefore
runs the serial kernels (``os.register_at_fork``).
"""
from __future__ import annotations

import importlib.util
import os
from itertools import permutations

import numpy as np

from .lattice import Lattice
from . import _fastsin
from ._passes2x2 import block_passes
from ._cache import cached
# the disk cache of the generated text (its names are this module's for callers and tests)
from ._gencache import (_generator_fingerprint, cache_dir, cache_key, generated_module,  # noqa: F401
                        lattice_key, stored_module)
from .symbolic import dynamical_matrix, parameter_symbol, wavevector_symbols
# the numpy route's roots and bound, and the constants the kernels share with it
from ._roots2x2 import EPS8, SCALED_MIN_S, UNDERFLOW_S, _roots_numpy, bound_numpy, tiny_roots  # noqa: F401

__all__ = ["closed_form_exprs", "eigenvalues_2x2", "inversion_permutation", "real_form",
           "kernel_source", "source_2x2", "bound_numpy", "HAVE_NUMBA"]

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


def sweep_shape(q, params, names):
    """``np.broadcast_shapes(q.shape[:-1], *(np.shape(params[n]) for n in names))``, without it
    (~3-7 µs of a one-point call) when each parameter is 0-d or of q's own leading shape."""
    lead = q.shape[:-1]
    for n in names:
        s = getattr(params[n], "shape", None)
        if s != lead and s != ():
            return np.broadcast_shapes(lead, *(np.shape(params[n]) for n in names))
    return lead


# -- the on-disk cache of generated source lives in oddbands._gencache (names re-exported)
@cached(maxsize=64)
def closed_form_exprs(lattice: Lattice):
    r"""Sympy ``[T, Disc, Det, B2, S]`` of a one-site lattice's (real) D(q).

    T, Disc = :math:`(D_{00}-D_{11})^2 + 4D_{01}D_{10}` and Det give the eigenvalues;
    :math:`B_2 = \|D - \tfrac{T}2\|_F^2 = \tfrac12(D_{00}-D_{11})^2 + D_{01}^2 + D_{10}^2` the
    condition number and :math:`S = \sum_b \|K_b\|_F\,(4s_b^2 + \tfrac{c_\phi}2|s_b|(|q_xd_{b,x}| +
    |q_yd_{b,y}|))`, :math:`s_b = \sin(\mathbf q\cdot\mathbf d_b/2)`, the backward error :math:`\eta = 8\epsilon S` of :mod:`oddbands.accuracy` (every bond
    of a one-site lattice joins the site to its own image).
    """
    import sympy as sp

    qx, qy = wavevector_symbols()
    D = dynamical_matrix(lattice)
    if D.shape != (2, 2):
        raise ValueError(f"closed_form_2x2 needs a one-site lattice; {lattice.name!r} has {lattice.n_sites}")
    a, b, c, d = D[0, 0], D[0, 1], D[1, 0], D[1, 1]
    from .accuracy import PHASE_C  # a layer above: the phase-rounding term of backward_error

    # η = 8εS must be accuracy's η: its phase term PHASE_C·ε·Σ‖K_b‖·4|sin(q·d/2)|(|q_x d_x| + |q_y d_y|)
    phase = sp.Rational(PHASE_C) / 2
    weight = []
    for bond in lattice.bonds:
        dv = lattice.bond_vector(bond)
        nK = sp.sqrt(parameter_symbol(bond.k) ** 2 + parameter_symbol(bond.ko) ** 2)
        half = sp.sin((qx * dv[0] + qy * dv[1]) / 2)
        weight.append(nK * (4 * half ** 2 + phase * sp.Abs(half) * (sp.Abs(qx * dv[0]) + sp.Abs(qy * dv[1]))))
    return [a + d, (a - d) ** 2 + 4 * b * c, a * d - b * c,
            sp.Rational(1, 2) * (a - d) ** 2 + b ** 2 + c ** 2, sp.Add(*weight)]


#: |n| up to which x**n is printed as explicit products (see :func:`_products`)
PRODUCT_POWER_MAX = 8


def _products(printer, expr):
    """``x**n`` for an integer 2 <= |n| <= PRODUCT_POWER_MAX as explicit products
    ``(x*x*...*x)`` (``1/(...)`` for n < 0), else None.

    Every route of the 2x2 kernel must give the same bits: numba, numpy and Python's float
    pow each round ``x**n`` their own way (the square lattice's B2 holds ``_c0**4``: 236 of
    2000 bounds differed by 1 ulp), a chain of multiplies rounds the same everywhere.
    """
    n = expr.exp
    if not (n.is_Integer and 2 <= abs(int(n)) <= PRODUCT_POWER_MAX):
        return None
    base = printer.parenthesize(expr.base, 100)
    prod = "*".join([base] * abs(int(n)))
    return f"({prod})" if n > 0 else f"(1.0/({prod}))"


def _printers():
    """The Python (numba) and numpy printers of the generated 2x2 sources, both printing small
    integer powers by :func:`_products`."""
    from sympy.printing.numpy import NumPyPrinter
    from sympy.printing.pycode import PythonCodePrinter

    class Python(PythonCodePrinter):
        def _print_Pow(self, expr, rational=False):
            return _products(self, expr) or super()._print_Pow(expr, rational)

    class NumPy(NumPyPrinter):
        def _print_Pow(self, expr, rational=False):
            return _products(self, expr) or super()._print_Pow(expr, rational)

    return Python({"standard": "python3"}), NumPy({"standard": "python3"})


def _sine_args(exprs):
    """The arguments of every ``sin`` in ``exprs`` that vanish at q = 0, sorted (sympy): those the
    kernels' fast sine serves (a non-finite q is computed as q = 0, where each is sin(0) = 0);
    a sine of any other argument is left to libm."""
    import sympy as sp

    found = set().union(*(e.atoms(sp.sin) for e in exprs))
    return sorted((f.args[0] for f in found if f.args[0].subs({sp.Symbol("_qx"): 0, sp.Symbol("_qy"): 0}) == 0),
                  key=sp.default_sort_key)


def _kernel_body(lattice):
    """Scalar code of T, disc, det, b2, s at one point (indented 8), the renamed expressions, the
    parameter count and the sine arguments: each ``sin(a_j)`` of the expressions is the variable
    ``_s{j}`` (:mod:`oddbands._fastsin`, computed by the caller), ``a_j`` the j-th argument."""
    import sympy as sp

    qx, qy = wavevector_symbols()
    exprs = closed_form_exprs(lattice)
    names = lattice.parameters
    rename = {qx: sp.Symbol("_qx"), qy: sp.Symbol("_qy"),
              **{parameter_symbol(p): sp.Symbol(f"_p{i}") for i, p in enumerate(names)}}
    exprs = [e.xreplace(rename) for e in exprs]
    args = _sine_args(exprs)
    sines = {sp.sin(a): sp.Symbol(f"_s{j}") for j, a in enumerate(args)}
    reps, final = sp.cse([e.xreplace(sines) for e in exprs], symbols=sp.numbered_symbols("_c"))
    pr = _printers()[0]
    lines = [f"        {pr.doprint(sym)} = {pr.doprint(val)}" for sym, val in reps]
    lines += [f"        {name} = {pr.doprint(e)}" for name, e in zip(("T", "disc", "det", "b2", "s"), final)]
    return lines, (reps, final, args), len(names)


def _entry_code(lattice, printer):
    """Lines (unindented) of D's entries ``_ea, _eb, _ec, _ed`` (D00, D01, D10, D11) at one point,
    from the sympy D after common-subexpression elimination (names ``_e*``), for ``printer``."""
    import sympy as sp

    qx, qy = wavevector_symbols()
    D = dynamical_matrix(lattice)
    rename = {qx: sp.Symbol("_qx"), qy: sp.Symbol("_qy"),
              **{parameter_symbol(p): sp.Symbol(f"_p{i}") for i, p in enumerate(lattice.parameters)}}
    entries = [D[0, 0], D[0, 1], D[1, 0], D[1, 1]]
    reps, final = sp.cse([e.xreplace(rename) for e in entries], symbols=sp.numbered_symbols("_e"))
    lines = [f"{printer.doprint(sym)} = {printer.doprint(val)}" for sym, val in reps]
    return lines + [f"{n} = {printer.doprint(e)}" for n, e in zip(("_ea", "_eb", "_ec", "_ed"), final)]


def _roots(T, disc, det, ra, scale=None):
    """Per-point code (unindented) of the band-sorted roots of λ² - Tλ + det (variables named; ``ra``
    = √|disc|) into OUT and ω into OM; with ``scale`` (a variable E) each root times 2^E (ldexp)."""
    up = (lambda x: f"math.ldexp({x}, {scale})") if scale else (lambda x: x)  # noqa: E731
    return [f"if {disc} >= 0.0:",
            f"    big = 0.5 * ({T} + math.copysign({ra}, {T}))",
            f"    small = {det} / big if big != 0.0 else 0.5 * ({T} - math.copysign({ra}, {T}))",
            f"    lo = {up('min(big, small)')}",
            f"    hi = {up('max(big, small)')}",
            "    OUT[i, 0] = lo",
            "    OUT[i, 1] = hi",
            "    if WITH_OMEGA:",
            "        OM[i, 0] = complex(0.0, -lo * GI)",
            "        OM[i, 1] = complex(0.0, -hi * GI)",
            "else:",
            f"    r = {up(f'0.5 * {ra}')}",
            f"    h = {up(f'0.5 * {T}')}",
            "    OUT[i, 0] = complex(h, -r)",
            "    OUT[i, 1] = complex(h, r)",
            "    if WITH_OMEGA:",
            "        OM[i, 0] = complex(-r * GI, -h * GI)",
            "        OM[i, 1] = complex(r * GI, -h * GI)"]


def _scaled_branch(lattice):
    r"""Per-point code (unindented) of the tiny-q branch, after the plain roots and bound are
    written: where S < ``UNDERFLOW_S`` (q != 0) the products in Disc and Det (~S²) may
    underflow (at :math:`|q| \lesssim 10^{-77}` Disc does), so the roots are rewritten from T,
    Disc and Det of D's entries scaled by a power of two (exact) into [0.5, 1), scaled back by
    :math:`2^E` (``math.ldexp``, exact unless subnormal), and the bound is that of the scaled
    entries times :math:`2^E` where S >= ``SCALED_MIN_S``, else the underflow fallback
    (:func:`bound_numpy`). Elsewhere the plain formula's bits stand, and the common path pays
    one comparison."""
    ent = _entry_code(lattice, _printers()[0])
    scaled = ["b2s = 0.5 * ((_ea - _ed) * (_ea - _ed)) + (_eb * _eb + _ec * _ec)",
              f"etas = {float(EPS8)!r} * math.ldexp(s, -E)", "ads = abs(ds)"]
    return (["if s < TINY and (_qx != 0.0 or _qy != 0.0):"]
            + ["    " + x for x in ent]
            + ["    E = math.frexp(max(abs(_ea), abs(_eb), abs(_ec), abs(_ed)))[1]",
               "    _ea = math.ldexp(_ea, -E)", "    _eb = math.ldexp(_eb, -E)",
               "    _ec = math.ldexp(_ec, -E)", "    _ed = math.ldexp(_ed, -E)",
               # the same operations as tiny_roots (numpy route): the same bits
               "    Ts = _ea + _ed", "    ds = (_ea - _ed) * (_ea - _ed) + 4.0 * (_eb * _ec)",
               "    dts = _ea * _ed - _eb * _ec", "    rs = math.sqrt(abs(ds))"]
            + ["    " + x for x in _roots("Ts", "ds", "dts", "rs", "E")]
            + ["    if WITH_BOUND and s >= SCALED_MIN:"]
            + ["        " + x for x in scaled + _bound_formula("etas", "ads", "b2s", "rs")]
            + ["        bnd = math.ldexp(bnd, E)",
               "        BOUND[i, 0] = bnd",
               "        BOUND[i, 1] = bnd",
               "    elif WITH_BOUND:  # (BOUND holds the plain bound)",
               "        l0, l1 = OUT[i, 0], OUT[i, 1]",
               "        m = max(abs(l0.real) + abs(l0.imag), abs(l1.real) + abs(l1.imag))",
               "        bnd = max(BOUND[i, 0], m + 2.0 * s + 5e-324)",
               "        BOUND[i, 0] = bnd",
               "        BOUND[i, 1] = bnd"])


def _bound_formula(eta, ad, b2, ra):
    """Per-point code (unindented) of the bound ``bnd`` of :func:`bound_numpy` from η, |Disc|,
    :math:`B_2` and ``ra`` = √|Disc| (variables named)."""
    # one square root of |Disc| serves the roots and κ; the square-root term of the bound is
    # evaluated only where it can be the smaller: kg·η < 8|Disc| gives κη = kg·η/√|Disc| <
    # √(8 kg η) ≤ 4√η√(kg + η)/√2, so min() returns κη bit for bit without it (a margin of
    # √2, far beyond rounding; the product kept split: η(kg + η) overflows at |q| ~ 1e300)
    return [f"kg = math.sqrt(0.5 * {ad} + {b2})",
            f"if kg * {eta} < 8.0 * {ad}:",
            f"    bnd = kg / {ra} * {eta}",
            "else:",
            f"    bnd = 4.0 * (math.sqrt({eta}) * math.sqrt(kg + {eta}))",
            f"    if {ad} > 0.0:",
            f"        bnd = min(kg / {ra} * {eta}, bnd)"]


def _bound():
    """Per-point code (unindented) of the plain bound into BOUND, after the roots
    (:func:`kernel_source`; the tiny-q branch :func:`_scaled_branch` may rewrite it)."""
    return (["if WITH_BOUND:", f"    eta = {float(EPS8)!r} * s"]
            + ["    " + x for x in _bound_formula("eta", "ad", "b2", "ra")]
            + ["    BOUND[i, 0] = bnd", "    BOUND[i, 1] = bnd"])


#: Points per block of the compiled 2x2 kernel: the parallel loop runs over blocks (each a
#: contiguous run of outputs, first touched by the thread that computes it)
KERNEL_BLOCK = 1 << 12


def kernel_source(lattice: Lattice, loop="prange", name="kernel", with_block=True):
    """Python source of the fused 2x2 kernel (scalar maths per q-point; compiled by numba).

    Generated from the sympy expressions of :func:`closed_form_exprs` after common
    subexpression elimination. Every symbol is renamed (``_qx``, ``_qy``, ``_p0``…) so
    no user-supplied name reaches the code; only sympy-printed numbers and ``math``.
    Arguments: ``QX, QY, P0, S0, P1, S1, …, G, OUT, OM, WITH_OMEGA, BOUND, WITH_BOUND, QC,
    WITH_COPY`` with each parameter read as ``P[i * S]`` (stride 0 for a scalar), γ = ``G``.
    Blocks of ``KERNEL_BLOCK`` points (the parallel loop's unit) write λ to ``OUT`` (N, 2),
    ω = -iλ/γ (by a multiply with 1/γ) to ``OM``, the error bound of :func:`bound_numpy` to
    ``BOUND`` (N, 2) float and, with ``WITH_COPY``, the wavevectors to ``QC`` (N, 2) (the
    result's own copy). Within a block the common path runs vectorized
    (:func:`oddbands._passes2x2.block_passes`: the sines of :mod:`oddbands._fastsin`, then every
    point branch-free), and the points it flags are redone by the complete scalar code written
    here (libm's sine beyond the fast sine's reach, non-finite q, the tiny-q branch). Returns the
    number of points whose q is not finite (their outputs are those of q = 0: the caller raises).
    The block is the function ``_block2x2`` (written unless ``with_block`` is False: the parallel
    kernel of :func:`source_2x2` calls the serial one's).
    """
    body, (_, _, sargs), npar = _kernel_body(lattice)
    pr = _printers()[0]
    sargs = [pr.doprint(a) for a in sargs]
    pargs = [x for i in range(npar) for x in (f"P{i}", f"S{i}")]
    args = ", ".join(["QX", "QY", *pargs, "G", "OUT", "OM", "WITH_OMEGA", "BOUND", "WITH_BOUND", "QC", "WITH_COPY"])
    lim = repr(_fastsin.LIMIT)
    off = 2 + npar  # rows of the block array W: q_x, q_y, the parameters, the sines
    sines, common, copy = block_passes(body, sargs, npar)
    point = ["i = b0 + k", "_qx = qxb[k]", "_qy = qyb[k]",
             "_fin = math.isfinite(_qx) and math.isfinite(_qy)",
             "if not _fin:",  # counted, then computed as q = 0
             "    BAD += 1", "    _qx = 0.0", "    _qy = 0.0"]
    point += [f"_p{i} = P{i}[i * S{i}]" for i in range(npar)]
    for j, a in enumerate(sargs):  # libm's sine where the first pass's reduction does not reach
        point += [f"_s{j} = W[{off + j}, k]", f"if not (_fin and abs({a}) <= {lim}):",
                  f"    _s{j} = math.sin({a})"]
    point += [x[8:] for x in body] + ["ad = abs(disc)", "ra = math.sqrt(ad)"] + _roots("T", "disc", "det", "ra")
    point += _bound() + _scaled_branch(lattice)
    # the block as a function of its own, called by the serial and the parallel loop: numba
    # compiles the heavy code once, and the parallel kernel's parfor is only the loop of calls
    # (the whole block inside the prange body took ~2.5x longer to compile than serially)
    bargs = ", ".join(["b0", "nb", "QX", "QY", *pargs, "GI", "OUT", "OM", "WITH_OMEGA", "BOUND", "WITH_BOUND", "QC",
                       "WITH_COPY"])
    block = [f"def _block2x2({bargs}):", f"    TINY = {UNDERFLOW_S!r}", f"    SCALED_MIN = {SCALED_MIN_S!r}",
             "    qxb = QX[b0:b0 + nb]", "    qyb = QY[b0:b0 + nb]", "    BAD = 0"]
    block += ["    " + x for x in sines]
    block += ["    for k in range(nb):"] + ["        " + x for x in common]
    block += ["    for k in range(nb):"] + ["        " + x for x in copy]
    block += ["        if FIX[k] != 0 or R[9, k] != 0.0:"] + ["            " + x for x in point]
    block += ["    return BAD", "", ""]
    lines = [f"def {name}({args}):", "    GI = 1.0 / G", "    N = QX.shape[0]", "    NBAD = 0",
             f"    for blk in {loop}((N + {KERNEL_BLOCK - 1}) // {KERNEL_BLOCK}):",
             f"        b0 = blk * {KERNEL_BLOCK}",
             f"        NBAD += _block2x2({bargs.replace('b0, nb', f'b0, min(N, b0 + {KERNEL_BLOCK}) - b0')})",
             "    return NBAD"]
    return "\n".join((block if with_block else []) + lines) + "\n"


def _numpy_source(lattice):
    _, (reps, final, sargs), npar = _kernel_body(lattice)
    pr = _printers()[1]
    args = ", ".join(["_qx", "_qy", *(f"_p{i}" for i in range(npar))])
    lines = [f"def block({args}):"]
    if sargs:  # every sine in one call of the kernels' sine (oddbands._fastsin), elementwise
        names = ", ".join(f"_s{j}" for j in range(len(sargs)))
        lines += [f"    {names}, = _sin(numpy.stack(numpy.broadcast_arrays("
                  f"{', '.join(f'numpy.asarray({pr.doprint(a)}, dtype=float)' for a in sargs)})))"]
    lines += [f"    {pr.doprint(sym)} = {pr.doprint(val)}" for sym, val in reps]
    lines += [f"    return ({', '.join(pr.doprint(e) for e in final)})", "", "",
              f"def entries({args}):"]
    lines += ["    " + x for x in _entry_code(lattice, pr)] + ["    return (_ea, _eb, _ec, _ed)"]
    return "\n".join(lines) + "\n"


def source_2x2(lattice: Lattice):
    """The whole generated module of a one-site lattice: the numpy ``block`` and the serial and
    parallel kernels of :func:`kernel_source` (compiled by :mod:`oddbands.evaluator.bloch`)."""
    return "\n".join([f"# generated by oddbands.fast for lattice {lattice.name!r}; do not edit",
                       "import math", "import numpy", "prange = range  # replaced by numba.prange before compiling",
                       "", _fastsin.NUMPY_SOURCE, _numpy_source(lattice), kernel_source(lattice, "range", "kernel_serial"),
                       kernel_source(lattice, "prange", "kernel_parallel", with_block=False)])



@cached(maxsize=64)
def inversion_permutation(lattice: Lattice):
    """The site permutation P with ``D_site(q)* = P D_site(q) P`` for all q and parameters,
    or None (checked numerically at random q and parameters, to round-off)."""
    from .evaluator.bloch import compiled_matrix

    n = lattice.n_sites
    if n > 6:
        return None
    stored = _stored_real(lattice)
    if stored is not None:  # written by the generator from this very computation (no sympy now)
        return tuple(stored.PERMUTATION)
    f = compiled_matrix(lattice, "site")
    rng = np.random.default_rng(0)
    samples = []
    for _ in range(3):
        q = rng.uniform(-4, 4, (1, 2))
        p = {name: np.array([rng.uniform(0.3, 1.7)]) for name in lattice.parameters}
        samples.append(f(q, p)[0])
    for perm in permutations(range(n)):
        P = np.kron(np.eye(n)[list(perm)], np.eye(2))
        if all(np.allclose(np.conj(D), P @ D @ P, atol=1e-12 * np.abs(D).max()) for D in samples):
            return perm
    return None


def _stored_real(lattice):
    """The fused real-form kernel module of ``lattice`` if it is on disk (its constants
    ``PERMUTATION``, ``SIMILARITY``, ``PARAMETER_COUNT``), else None."""
    if lattice.dim <= 2:
        return None
    from . import _realkernel

    mod = stored_module(_realkernel.source_key(), lattice)
    if mod is None or getattr(mod, "PARAMETER_COUNT", None) != len(lattice.parameters):
        return None
    return mod


@cached(maxsize=64)
def similarity(lattice: Lattice):
    r"""The numeric S (m, m) complex of :func:`real_form` (:math:`D_{\rm site} = S D_r S^{-1}`):
    from the stored kernel module when it is on disk, else from sympy."""
    stored = _stored_real(lattice)
    if stored is not None:
        return np.array(stored.SIMILARITY, dtype=complex)
    return np.array(real_form(lattice)[1].evalf(), dtype=complex)


@cached(maxsize=64)
def real_form(lattice: Lattice):
    r"""Real sympy matrix :math:`D_r = S^{-1}D_{\rm site}S`, :math:`S = (1 + iP)/\sqrt2`, and S.

    Raises ValueError when the lattice has no inversion permutation.
    """
    import sympy as sp

    perm = inversion_permutation(lattice)
    if perm is None:
        raise ValueError(f"lattice {lattice.name!r} has no inversion symmetry: no real form of D(q)")
    n = lattice.n_sites
    P = sp.kronecker_product(sp.Matrix(n, n, lambda i, j: 1 if perm[i] == j else 0), sp.eye(2))
    S = (sp.eye(2 * n) + sp.I * P) / sp.sqrt(2)
    D = dynamical_matrix(lattice, "site")
    # S^{-1} D S = (D + PDP)/2 + i(DP - PD)/2 = Re D - (Im D) P, since PDP = D*: only the
    # real and imaginary parts of each entry are needed (no simplification; it took ~10 s)
    parts = [sp.expand_complex(e) for e in D]
    re = sp.Matrix(D.shape[0], D.shape[1], [sp.re(e) for e in parts])
    im = sp.Matrix(D.shape[0], D.shape[1], [sp.im(e) for e in parts])
    return re - im * P, S


# -- compiled forms: they live in oddbands.evaluator.bloch (the one numeric seam); these
# names are kept for callers and tests that import them from here
def eigenvalues_2x2(lattice: Lattice, q, params, *, use_numba=None, gamma=None):
    """Eigenvalues (..., 2) of a one-site lattice; see :meth:`BlochEvaluator.eigenvalues_2x2`
    (with ``gamma``, also ω = -iλ/γ)."""
    from .evaluator import evaluator

    lam, om, _ = evaluator(lattice).eigenvalues_2x2(q, params, use_numba=use_numba, gamma=gamma)
    return lam if gamma is None else (lam, om)


def real_matrices(lattice: Lattice, q, params):
    """The real form D_r at q (..., 2) as a float array (..., m, m)."""
    from .evaluator import evaluator

    return evaluator(lattice).real_matrices(q, params)


def _kernel(lattice: Lattice, parallel=True):  # noqa: FBT002 (the signature tests call positionally)
    """The compiled λ/ω kernel without the bound (arguments as before the fused bound)."""
    from .evaluator.bloch import numba_kernel

    fused = numba_kernel(lattice, parallel=parallel)
    nobound = np.empty((1, 2))

    def kernel(*args):
        return fused(*args, nobound, False, nobound, False)

    return kernel
