r"""The fused real-form kernel: D_r(q), its eigenvalues, their error bound and band order in one pass.

For an inversion-symmetric lattice (:func:`oddbands.fast.real_form`) the generated kernel
(:func:`source`) does, per wavevector, with nothing stored but the results:

1. the entries of :math:`D_r(\mathbf q) = S^{-1}D_{\rm site}(\mathbf q)S`, printed from the
   sympy real form after common-subexpression elimination (scalar code, no lambdify), and
   the backward error η of
   :mod:`oddbands.accuracy`;
2. the eigenvalues by the compiled Hessenberg + Francis QR of :mod:`oddbands._francis`
   (the solver of :func:`oddbands._smalleig.eigvals_real_batch`, the same bits on the same
   matrix);
3. Smith's bound of :mod:`oddbands.accuracy` (:func:`_point`): it needs :math:`\|D\|_F`
   and :math:`\sum|\lambda|^2`. :math:`S = (1 + iP)/\sqrt2` with P the site permutation of
   the inversion, an involution (:math:`P = P^T = P^{-1}`, checked by :func:`source`), so
   :math:`SS^\dagger = (1 + P^2)/2 = 1`: S is unitary, :math:`\|D\|_F = \|D_r\|_F`, and the
   eigenvalue condition numbers and the backward error of the solve carry over unchanged;
4. the band order of ``conventions`` item 5 (:func:`oddbands.conventions.sort_row`).

Each point gets flags (:data:`FAILED`, :data:`NONFINITE`, :data:`HARD`, :data:`SLOW`): the
caller (:func:`oddbands.spectra._fused_real`) redoes the few flagged points with the
existing routes (LAPACK where the QR did not converge, the fresh-eig bound where Smith's
bound exceeds ``accuracy.KAPPA_CHEAP``, the near-Γ refinement and slow bound where the
smallest |λ| is below ``accuracy.SLOW_RTOL`` of the largest). Every point is computed
alone, so its results do not depend on the batch.
"""
from __future__ import annotations

import hashlib
import math
import types
from pathlib import Path

import numpy as np

from . import _francis, _twin, conventions, fast
from .lattice import Lattice

__all__ = ["source", "source_key", "FAILED", "NONFINITE", "HARD", "SLOW"]

#: Flag bits of a point: the QR did not converge (redo by LAPACK), D_r not finite, Smith's
#: κ above ``accuracy.KAPPA_CHEAP`` (bound by a fresh eig), candidate of the near-Γ refinement
FAILED, NONFINITE, HARD, SLOW = 1, 2, 4, 8
#: Points per parallel work item (one set of scratch arrays each)
BLOCK = 256
_EPS = np.finfo(float).eps


def _point(A, h, wr, wi, c, one, lam, order, bnd, eta, slow_rtol, kappa_cheap, OUT, BOUND, with_bound, OM, gi,
           with_omega, i):
    r"""Eigenvalues of ``A[0]`` (m, m) into ``OUT[i]`` in band order, the bound into ``BOUND[i]``
    and ω = -iλ/γ (``gi`` = 1/γ; ``conventions.omega_scalar``, the multiplies of ``omega_into``) into ``OM[i]``;
    returns the point's flags.

    The bound is the plain one of :func:`oddbands.accuracy._plain_bound`: Smith's
    :math:`\kappa_k \le (1 + \mathrm{dep}^2/((m-1)g_k^2))^{(m-1)/2}`,
    :math:`\mathrm{dep}^2 = \max(\|D\|_F^2 - \sum|\lambda|^2, 4m\epsilon\|D\|_F^2)`,
    :math:`b_k = \eta\kappa_k`; :data:`HARD` where some :math:`\kappa_k` exceeds
    ``kappa_cheap`` (or is not finite), :data:`SLOW` where :math:`\min|\lambda| \le`
    ``slow_rtol`` :math:`\max|\lambda|` (the necessary condition of
    :func:`oddbands.accuracy._slow_selection`).
    """
    m = h.shape[0]
    status = _francis._solve_one(A, 0, h, wr, wi, c, one)
    if status != 0:
        for k in range(m):
            OUT[i, k] = 0.0
            if with_bound:
                BOUND[i, k] = math.inf
            if with_omega:
                OM[i, k] = 0.0
        return FAILED if status == 1 else NONFINITE
    for k in range(m):
        lam[k] = one[0, k]
    _sort_row(lam, order)
    flag = 0
    big = 0.0  # squared moduli throughout: no square root per eigenvalue or gap
    small = math.inf
    for k in range(m):
        a = lam[k].real * lam[k].real + lam[k].imag * lam[k].imag
        big = max(big, a)
        small = min(small, a)
    if small <= slow_rtol * slow_rtol * big:
        flag |= SLOW
    if with_bound:
        fro2 = 0.0
        for p in range(m):
            for q in range(m):
                fro2 += A[0, p, q] * A[0, p, q]
        s2 = 0.0
        for k in range(m):
            s2 += lam[k].real * lam[k].real + lam[k].imag * lam[k].imag
        dep2 = max(fro2 - s2, 4 * m * _EPS * fro2)
        half = (m - 1) // 2
        for k in range(m):
            gap2 = math.inf
            for j in range(m):
                if j != k:
                    dr = lam[k].real - lam[j].real
                    di = lam[k].imag - lam[j].imag
                    gap2 = min(gap2, dr * dr + di * di)
            # (1 + x)^((m-1)/2) by multiplies and at most one square root
            x = 1.0 + dep2 / ((m - 1) * gap2)
            kappa = 1.0
            for _ in range(half):
                kappa *= x
            if (m - 1) % 2:
                kappa *= math.sqrt(x)
            if not kappa <= kappa_cheap:
                flag |= HARD
            bnd[k] = eta * kappa
    for k in range(m):
        z = lam[order[k]]
        OUT[i, k] = z
        if with_bound:
            BOUND[i, k] = bnd[order[k]]
        if with_omega:
            OM[i, k] = _omega_scalar(z, gi)
    return flag


_sort_row = conventions.sort_row  # replaced by its compiled dispatcher in compiled_point
_omega_scalar = conventions.omega_scalar  # likewise
_COMPILED = {}


def compiled_point():
    """:func:`_point` compiled by numba (with its callees; not cached on disk by itself: the
    generated kernels that call it are, under a key that includes this module's source)."""
    if "point" not in _COMPILED:
        import numba

        from ._smalleig import _compiled

        _compiled()  # the _francis names become compiled dispatchers
        g = globals()
        opts = dict(error_model="numpy", nogil=True)
        # the rule itself, compiled: sort_row and band_swap of conventions, the former
        # rebound to call the compiled latter (numba resolves callees by the globals it sees)
        swap = numba.njit(**opts)(conventions.band_swap)
        row = conventions.sort_row
        g["_sort_row"] = numba.njit(**opts)(types.FunctionType(row.__code__, {**row.__globals__, "band_swap": swap},
                                                               row.__name__))
        g["_omega_scalar"] = numba.njit(inline="always", **opts)(conventions.omega_scalar)
        # inlined into each kernel: a call would pass its dozen arrays per point
        _COMPILED["point"] = numba.njit(inline="always", **opts)(_point)
    return _COMPILED["point"]


#: Points the Python twin (:func:`python_twin`) may run in one process before the compiled
#: kernel takes over (~0.6 ms a point: ~0.15 s in all, below the ~0.5-1 s of loading numba
#: and a cached kernel: rent, then buy), so a fresh process's small calls (a 200-point band
#: path of the CLI included) never start numba, and a long-lived one (a loop of single-q
#: calls) reaches the compiled kernel after at most that time
PYTHON_BUDGET = 256
_SPENT = [0]


def python_twin(module, n):
    """The serial kernel of a generated ``module`` run by Python with the pure-Python
    :func:`_point`, or None when the compiled kernels should run instead: ``n`` points would
    exceed :data:`PYTHON_BUDGET`, or the small eigensolver is compiled in this process already
    (its functions are then numba dispatchers, :func:`oddbands._smalleig._compiled`).

    It does the same floating-point operations in the same order as the compiled kernel
    (``error_model="numpy"``, no fastmath, hypot from the C library), so it gives the same
    bits (tests/test_fast.py checks it on random and near-Γ points).
    """
    if not isinstance(_francis._solve_one, types.FunctionType) or _SPENT[0] + n > PYTHON_BUDGET:
        return None
    _SPENT[0] += n
    if "_python_twin" not in module.__dict__:
        module._python_twin = make_twin(module)
    return module._python_twin


def make_twin(module):
    """``module.kernel_serial`` with Python globals: :func:`_point` uncompiled, ``range`` for
    ``prange`` and ``math.hypot`` from the C library (its callees must still be the Python
    functions: call before numba's real-form kernels load, or see tests/test_fast.py)."""
    shim = types.SimpleNamespace(**{k: getattr(math, k) for k in dir(math) if not k.startswith("_")})
    shim.hypot = _twin._hypot  # the C library's hypot, as numba's (Python's rounds otherwise)
    glob = {**module.__dict__, "math": shim, "point": _point, "prange": range}
    fn = module.kernel_serial
    kernel = types.FunctionType(fn.__code__, glob, fn.__name__)

    def twin(*args):
        # numpy scalars warn where the compiled kernel (error_model="numpy") silently gives
        # inf/NaN, e.g. a zero gap at Γ: the same values, without the warnings
        with np.errstate(all="ignore"):
            return kernel(*args)

    return twin


def source_key():
    """Text that changes whenever a callee of the generated kernel does (its disk-cache key):
    this module, the solver (``_francis``, ``_francis4``, and ``_smalleig`` that compiles them),
    ``conventions`` and ``accuracy`` (η's formula and ``PHASE_C`` are written into the kernel);
    :func:`oddbands.fast.cache_key` adds ``fast``, ``symbolic`` and ``lattice``."""
    here = Path(__file__).parent
    files = [Path(__file__), here / "_francis.py", here / "_francis4.py", here / "_smalleig.py",
             here / "accuracy.py", Path(conventions.__file__)]
    return "real-" + hashlib.sha256(b"".join(f.read_bytes() for f in files)).hexdigest()[:16]


def _entries(lattice):
    """Scalar code (indent 12) of the real form's entries ``_d{i}_{j}`` and of η, and the
    parameter count."""
    import sympy as sp

    from . import accuracy  # a layer above (and importing this module): PHASE_C of backward_error
    from .symbolic import parameter_symbol, qx, qy

    Dr, _ = fast.real_form(lattice)
    names = lattice.parameters
    rename = {qx: sp.Symbol("_qx"), qy: sp.Symbol("_qy"),
              **{parameter_symbol(p): sp.Symbol(f"_p{i}") for i, p in enumerate(names)}}
    m = Dr.shape[0]
    exprs = [Dr[i, j].xreplace(rename) for i in range(m) for j in range(m)]
    reps, final = sp.cse(exprs, symbols=sp.numbered_symbols("_c"))
    pr = fast._printers()[0]
    ind = " " * 12
    lines = [f"{ind}{pr.doprint(s)} = {pr.doprint(v)}" for s, v in reps]
    lines += [f"{ind}A[0, {k // m}, {k % m}] = {pr.doprint(e)}" for k, e in enumerate(final)]
    # η of oddbands.accuracy.backward_error: w_b = 2 between two sites, 4 sin²(q·d/2) to an image
    terms, phase = [], []
    index = {p: i for i, p in enumerate(names)}
    bond_vectors = lattice.float_bond_vectors()  # correctly rounded, as BOND_VECTORS and bond_arrays
    for n, b in enumerate(lattice.bonds):
        dv = [float(x) for x in bond_vectors[n]]
        nk = f"math.hypot(_p{index[b.k]}, _p{index[b.ko]})"
        # the phase-argument rounding term of backward_error (same formula, same order)
        arg = f"(abs(_qx * {dv[0]!r}) + abs(_qy * {dv[1]!r}))"
        if b.tail == b.head:
            lines.append(f"{ind}_w{n} = math.sin(0.5 * (_qx * {dv[0]!r} + _qy * {dv[1]!r}))")
            terms.append(f"{nk} * (4.0 * (_w{n} * _w{n}))")
            phase.append(f"{nk} * (4.0 * abs(_w{n})) * {arg}")
        else:
            terms.append(f"{nk} * 2.0")
            phase.append(f"{nk} * 2.0 * {arg}")
    lines.append(f"{ind}eta = {float(4 * m * _EPS)!r} * ({' + '.join(terms) or '0.0'}) + "
                 f"{float(accuracy.PHASE_C * _EPS)!r} * ({' + '.join(phase) or '0.0'})")
    return lines, len(names), m


def _kernel_text(lattice, loop, name):
    body, npar, m = _entries(lattice)
    pargs = [x for i in range(npar) for x in (f"P{i}", f"S{i}")]
    args = ", ".join(["Q", *pargs, "SLOW_RTOL", "KAPPA_CHEAP", "OUT", "BOUND", "WITH_BOUND", "OM", "GI",
                          "WITH_OMEGA", "FLAG"])
    lines = [f"def {name}({args}):",
             "    N = Q.shape[0]",
             f"    for blk in {loop}((N + {BLOCK - 1}) // {BLOCK}):",
             f"        A = numpy.empty((1, {m}, {m}))",
             f"        h = numpy.empty(({m}, {m}))",
             f"        wr = numpy.empty({m})",
             f"        wi = numpy.empty({m})",
             f"        c = numpy.empty(({m + 1}, {m + 1}))",
             f"        one = numpy.empty((1, {m}), numpy.complex128)",
             f"        lam = numpy.empty({m}, numpy.complex128)",
             f"        order = numpy.empty({m}, numpy.int64)",
             f"        bnd = numpy.empty({m})",
             f"        for i in range(blk * {BLOCK}, min(N, (blk + 1) * {BLOCK})):",
             "            _qx = Q[i, 0]",
             "            _qy = Q[i, 1]"]
    lines += [f"            _p{i} = P{i}[i * S{i}]" for i in range(npar)]
    lines += body
    lines += ["            FLAG[i] = point(A, h, wr, wi, c, one, lam, order, bnd, eta, SLOW_RTOL, KAPPA_CHEAP, "
              "OUT, BOUND, WITH_BOUND, OM, GI, WITH_OMEGA, i)"]
    return "\n".join(lines) + "\n"


def _constants(lattice, perm):
    """Lines of the numeric constants a warm process reads instead of deriving them with sympy:
    ``PERMUTATION`` (:func:`oddbands.fast.inversion_permutation`), ``SIMILARITY`` (S row by row,
    as in :func:`oddbands.fast.similarity`), ``PARAMETER_COUNT`` (checked on load; the names
    are in the cache key, and no user-supplied name is written into code) and ``BOND_VECTORS``
    (the rest vectors d_b, :meth:`Lattice.float_bond_vectors`, the exact values correctly
    rounded: :func:`oddbands.accuracy.bond_arrays`
    reads them here, the same floats, in a warm process without sympy). ``repr`` of a float is exact, so the stored S is bitwise the computed one."""
    S = np.array(fast.real_form(lattice)[1].evalf(), dtype=complex)
    rows = ", ".join("(" + ", ".join(repr(complex(z)) for z in row) + ",)" for row in S)
    bonds = ", ".join("(" + ", ".join(repr(float(c)) for c in d) + ")" for d in lattice.float_bond_vectors())
    return [f"PERMUTATION = {tuple(int(i) for i in perm)!r}",
            f"SIMILARITY = ({rows},)",
            f"PARAMETER_COUNT = {len(lattice.parameters)}",
            f"BOND_VECTORS = ({bonds},)  # as accuracy.bond_arrays rounds them, bond by bond"]


def source(lattice: Lattice):
    """The generated module of the fused real-form kernels (serial and parallel) of ``lattice``.

    Arguments of each kernel: ``Q`` (N, 2), ``P0, S0, …, SLOW_RTOL, KAPPA_CHEAP, OUT, BOUND,
    WITH_BOUND, OM, GI, WITH_OMEGA, FLAG``, parameter i read as ``P[i * S]`` (stride 0 for a
    scalar); writes ``OUT`` (N, m) complex in band order, ``BOUND`` (N, m), ω = -iλ·GI into
    ``OM`` (N, m) and ``FLAG`` (N,) uint8. Every
    symbol is renamed (``_qx``, ``_p0``…): no user-supplied name reaches the code.
    Raises ValueError for an inversion permutation that is not an involution (S would not
    be unitary, and ‖D_r‖_F would not be ‖D‖_F).
    """
    perm = fast.inversion_permutation(lattice)
    if perm is None or any(perm[perm[i]] != i for i in range(len(perm))):
        raise ValueError(f"lattice {lattice.name!r}: no involutive inversion permutation, no fused real-form kernel")
    return "\n".join([f"# generated by oddbands._realkernel for lattice {lattice.name!r}; do not edit",
                      "import math", "import numpy", "prange = range  # replaced by numba.prange before compiling",
                      "point = None  # the compiled oddbands._realkernel._point, bound before compiling", "",
                      *_constants(lattice, perm), "",
                      _kernel_text(lattice, "range", "kernel_serial"),
                      _kernel_text(lattice, "prange", "kernel_parallel")])
