r"""The sine of the generated 2x2 kernels: the same bits on every route, and a loop numba vectorizes.

The closed-form 2x2 kernel (:mod:`oddbands.fast`) spends most of its time in libm's ``sin``
(~30 ns a call, three a point on the triangular lattice, not vectorized). This module writes
the text of a branch-free sine — FreeBSD msun's ``__rem_pio2`` medium case and its
``__kernel_sin`` / ``__kernel_cos`` polynomials (Bruce Evans' branch-free ``k_cos``), the
reduction carried in double-double — that LLVM vectorizes (~2-4 ns a value here).

Reduction: :math:`x = n\pi/2 + y + t` with :math:`n = \mathrm{rint}(2x/\pi)` and π/2 split in
33 + 33 + 33 + 53 bits (``C1``..``C4``). For :math:`|x| \le` ``LIMIT`` = 2^19, :math:`nC_1`,
:math:`nC_2` and :math:`nC_3` are exact (|n| < 2^19, 33-bit parts), :math:`x - nC_1` is exact
(Sterbenz) and the next step is a TwoSum; :math:`nC_3` and :math:`nC_4` (not exact: C4 is a 53-bit
tail) are subtracted from that TwoSum's tail in ordinary rounding, which makes an absolute error
of about :math:`2^{-53}|nC_3|` (~1e-31). Relative to the reduced argument that is ~2^-100 far
from multiples of π/2, but only ~2^-55 at the hardest reductions below 2^19 (the doubles closest
to a multiple: 183107.7278144811 is 4.5e-16 from 116570·π/2). Measured against 50-digit mpmath
(``tests/test_fastsin.py``): at most 0.77 ulp on 20,000 random arguments in each of [-1, 1],
[-10, 10], [-1e3, 1e3], [-5e5, 5e5]; at most 0.60 ulp on the hardest reductions (the 6,000 worst
of all 333,773 multiples of π/2 below 2^19, both neighbouring doubles; libm 0.50 there). Beyond
``LIMIT`` (and for non-finite arguments) the callers use libm's sine, as before.

The sign of zero is not kept: sin(-0.0) is +0.0 (y = h + e adds -0.0 and +0.0). Harmless here:
the kernels' expressions hold each sine as sin² or \|sin\| (D's entries of a one-site lattice are
:math:`4K_b\sin^2(\mathbf q\cdot\mathbf d_b/2)`, the bound's S holds \|sin\|), where a zero's
sign does not show; a test pins it.

Every operation is a single IEEE double operation in a fixed order (no FMA: numba's kernels are
compiled without ``fastmath``), so the compiled kernel, its text run by Python and the numpy
twin :data:`NUMPY_SOURCE` give the same bits.

Based on FreeBSD msun / fdlibm: Copyright (C) 1993 by Sun Microsystems, Inc. All rights
reserved. Developed at SunPro, a Sun Microsystems, Inc. business. Permission to use, copy,
modify, and distribute this software is freely granted, provided that this notice is
preserved.
"""
from __future__ import annotations

__all__ = ["LIMIT", "scalar_lines", "NUMPY_SOURCE"]

#: |x| up to which the fast sine runs (|n| < 2^19: n·C1, n·C2, n·C3 exact)
LIMIT = 2.0 ** 19
_INVPIO2 = 6.36619772367581382433e-01
_MAGIC = 6755399441055744.0  # 1.5 * 2^52: (v + MAGIC) - MAGIC rounds v to an integer (|v| < 2^51)
# π/2 = C1 + C2 + C3 + C4 (fdlibm's pio2_1, pio2_2, pio2_3, pio2_3t)
_C = (1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624871116645580e-21,
      8.47842766036889956997e-32)
# k_sin.c and k_cos.c (FreeBSD msun) minimax coefficients on [-π/4, π/4]
_S = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
      2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_K = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
      -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


def _body(x, v):
    """Lines computing ``v`` = sin(x) from the already clamped argument ``x`` (names prefixed by
    ``v``); ``int`` and the final selects are written by the caller's dialect."""
    c1, c2, c3, c4 = (repr(c) for c in _C)
    s1, s2, s3, s4, s5, s6 = (repr(c) for c in _S)
    k1, k2, k3, k4, k5, k6 = (repr(c) for c in _K)
    return [f"{v}n = ({x} * {_INVPIO2!r} + {_MAGIC!r}) - {_MAGIC!r}",
            f"{v}r = {x} - {v}n * {c1}",  # exact
            f"{v}w = {v}n * {c2}",  # exact
            f"{v}h = {v}r - {v}w",  # TwoSum: h + e = r - w exactly
            f"{v}b = {v}h - {v}r",
            f"{v}e = ({v}r - ({v}h - {v}b)) - ({v}w + {v}b)",
            f"{v}e = ({v}e - {v}n * {c3}) - {v}n * {c4}",
            f"{v}y = {v}h + {v}e",  # TwoSum: y + t = h + e
            f"{v}b = {v}y - {v}h",
            f"{v}t = ({v}h - ({v}y - {v}b)) + ({v}e - {v}b)",
            f"{v}z = {v}y * {v}y",
            f"{v}q = {v}z * {v}z",
            f"{v}u = {v}z * {v}y",
            f"{v}s = {v}y - (({v}z * (0.5 * {v}t - {v}u * ({s2} + {v}z * ({s3} + {v}z * {s4}) + {v}z * {v}q * "
            f"({s5} + {v}z * {s6}))) - {v}t) - {v}u * {s1})",
            f"{v}a = 0.5 * {v}z",
            f"{v}o = 1.0 - {v}a",
            f"{v}c = {v}o + (((1.0 - {v}o) - {v}a) + ({v}z * ({v}z * ({k1} + {v}z * ({k2} + {v}z * {k3})) + "
            f"{v}q * {v}q * ({k4} + {v}z * ({k5} + {v}z * {k6}))) - {v}y * {v}t))"]


def scalar_lines(arg, out, v):
    """Scalar code (unindented; Python and numba) of ``out = sin(arg)`` for |arg| <= ``LIMIT``;
    beyond it (or not finite) ``out`` is sin(0) = 0 and the caller must use libm's sine.
    ``v`` prefixes the temporaries."""
    return ([f"{v}x = {arg}", f"{v}x = {v}x if abs({v}x) <= {LIMIT!r} else 0.0"] + _body(f"{v}x", v)
            + [f"{v}i = int({v}n)", f"{v}s = {v}s if ({v}i & 1) == 0 else {v}c",
               f"{out} = {v}s if ({v}i & 2) == 0 else -{v}s"])


def _numpy_source():
    lines = ["def _sin(x):", '    """sin(x) elementwise: oddbands._fastsin (the kernels\' bits)."""',
             f"    inside = numpy.abs(x) <= {LIMIT!r}", "    x0 = numpy.where(inside, x, 0.0)"]
    lines += ["    " + s for s in _body("x0", "_")]
    lines += ["    _i = _n.astype(numpy.int64)", "    _s = numpy.where((_i & 1) == 0, _s, _c)",
              "    _s = numpy.where((_i & 2) == 0, _s, -_s)",
              "    return numpy.where(inside, _s, numpy.sin(numpy.where(inside, 0.0, x)))"]
    return "\n".join(lines) + "\n"


#: Text of ``_sin(x)``, the numpy twin (elementwise, the same bits; libm's sine beyond ``LIMIT``)
NUMPY_SOURCE = _numpy_source()
