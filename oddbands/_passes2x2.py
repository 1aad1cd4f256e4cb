r"""The vectorized passes of the generated 2x2 kernel's block (:func:`oddbands.fast.kernel_source`).

Text only: lines of the per-block code that numba vectorizes, the common path of every point
whose q is finite, whose sine arguments are within :data:`oddbands._fastsin.LIMIT` and whose S is
not tiny; :func:`oddbands.fast.kernel_source` writes the complete scalar code that redoes the
others.

The common path computes, from T, Disc, Det, :math:`B_2` and S of
:func:`oddbands.fast.closed_form_exprs`, the roots of :math:`\lambda^2 - T\lambda + \det D = 0`
by the stable quadratic formula, :math:`\lambda_{\rm big} = \tfrac12\left(T + \mathrm{sign}(T)
\sqrt{\mathrm{Disc}}\right)`, :math:`\lambda_{\rm small} = \det D/\lambda_{\rm big}` (Disc >= 0), else
:math:`\lambda = \tfrac12\left(T \mp i\sqrt{-\mathrm{Disc}}\right)`; ω and the band order of
``conventions`` (items 4 and 5); and the plain bound of :mod:`oddbands.accuracy`,
:math:`\min\left(\kappa\eta,\ 4\sqrt{\eta}\sqrt{k_g + \eta}\right)` with :math:`\eta = 8\epsilon S`,
:math:`k_g = \sqrt{|\mathrm{Disc}|/2 + B_2}`, :math:`\kappa = k_g/\sqrt{|\mathrm{Disc}|}`.

It is the branch-free form of the scalar code's ``fast._roots`` and ``fast._bound`` (both sides
of each branch computed, one selected): the same operations in the same order, so the same
bits, which ``tests/test_fast2x2_routes.py`` pins on inputs covering both branches and both
regimes of the bound. A change to one must be made to the other.
"""
from __future__ import annotations

from . import _fastsin
from ._roots2x2 import EPS8

__all__ = ["block_passes"]


def block_passes(body, sargs, npar):
    """The three passes of a block, as text.

    Parameters
    ----------
    body : list of str
        The lines of T, disc, det, b2, s at one point (indented 8; :func:`oddbands.fast._kernel_body`).
    sargs : list of str
        The printed sine arguments (``_s{j}`` is the sine of ``sargs[j]``).
    npar : int
        The parameter count.

    Returns
    -------
    sines, common, copy : list of str
        Lines (unindented, inside the block function; ``b0``, ``nb``, ``qxb``, ``qyb`` defined) of
        the first pass (W (2 + npar + len(sargs), nb) filled, the flags FIX (nb,), the sines in
        place), of the common path's loop body (W into R (10, nb)) and of the copy-out loop body
        (R into OUT, OM, BOUND).
    """
    lim = repr(_fastsin.LIMIT)
    J, off = len(sargs), 2 + npar  # rows of W: q_x, q_y, the parameters, the sines
    # a block in three passes: (1) q, the parameters and the sine arguments into W, a flag where
    # the common path cannot serve (q not finite, an argument beyond the vectorized sine's
    # reach), then the sines in place, row by row; (2) every point by the common path,
    # branch-free, from W into R (numba vectorizes both: one array read and one written, indexed
    # by the bare loop variable; with an array per quantity LLVM's alias checks, a strided load or
    # numba's negative-index wraparound on b0 + k each kept the loop scalar, 2-5x slower);
    # (3) R copied out, and the flagged points again by the complete scalar code (libm's sine,
    # the non-finite count, the tiny-q branch), which gives the common path's bits where it applies
    # a q not finite is stored as q = 0 (flagged, and redone as q = 0 by the scalar code): the
    # common path never meets inf or NaN, which the Python twin's numpy scalars would warn about
    ok = " & ".join(["_fin"] + [f"(abs({a}) <= {lim})" for a in sargs])
    sines = [f"W = numpy.empty(({off + J}, nb))", "R = numpy.empty((10, nb))", "FIX = numpy.empty(nb, numpy.uint8)"]
    sines += ["for k in range(nb):", "    _qx = qxb[k]", "    _qy = qyb[k]",
              "    if WITH_COPY:", "        QC[b0 + k, 0] = _qx", "        QC[b0 + k, 1] = _qy",
              "    _fin = math.isfinite(_qx) & math.isfinite(_qy)",
              "    _qx = _qx if _fin else 0.0", "    _qy = _qy if _fin else 0.0", "    W[0, k] = _qx", "    W[1, k] = _qy"]
    sines += [f"    W[{2 + j}, k] = P{j}[(b0 + k) * S{j}]" for j in range(npar)]
    sines += [f"    W[{off + j}, k] = {a}" for j, a in enumerate(sargs)] + [f"    FIX[k] = 0 if {ok} else 1"]
    sines += [f"for j in range({off}, {off + J}):", "    for k in range(nb):"]
    sines += ["        " + x for x in _fastsin.scalar_lines("W[j, k]", "W[j, k]", "_f")]
    common = ["_qx = W[0, k]", "_qy = W[1, k]"]
    common += [f"_p{i} = W[{2 + i}, k]" for i in range(npar)]
    common += [f"_s{j} = W[{off + j}, k]" for j in range(J)]
    common += [x[8:] for x in body] + _common_tail()
    copy = ["i = b0 + k", "OUT[i, 0] = complex(R[0, k], R[1, k])", "OUT[i, 1] = complex(R[2, k], R[3, k])",
            "if WITH_OMEGA:", "    OM[i, 0] = complex(R[4, k], R[5, k])", "    OM[i, 1] = complex(R[6, k], R[7, k])",
            "if WITH_BOUND:", "    BOUND[i, 0] = R[8, k]", "    BOUND[i, 1] = R[8, k]"]
    return sines, common, copy


def _common_tail():
    """Per-point code (unindented) of the common path after T, disc, det, b2, s: the roots, ω and
    the plain bound of ``oddbands.fast._roots`` and ``_bound`` without branches (see the module
    docstring; ω and the order as those write them, ``conventions`` items 4 and 5) into R[0:9, k]
    (λ0, λ1, ω0, ω1 as real and imaginary parts, the bound), and the tiny-S flag into R[9, k]."""
    return ["ad = abs(disc)", "ra = math.sqrt(ad)",
            "big = 0.5 * (T + math.copysign(ra, T))",
            "small = det / big if big != 0.0 else 0.5 * (T - math.copysign(ra, T))",
            "lo = min(big, small)", "hi = max(big, small)", "r = 0.5 * ra", "h = 0.5 * T", "real = disc >= 0.0",
            "R[0, k] = lo if real else h", "R[1, k] = 0.0 if real else -r",
            "R[2, k] = hi if real else h", "R[3, k] = 0.0 if real else r",
            "R[4, k] = 0.0 if real else -r * GI", "R[5, k] = -lo * GI if real else -h * GI",
            "R[6, k] = 0.0 if real else r * GI", "R[7, k] = -hi * GI if real else -h * GI",
            f"eta = {float(EPS8)!r} * s", "kg = math.sqrt(0.5 * ad + b2)",
            "first = kg / (ra if ad > 0.0 else 1.0) * eta", "second = 4.0 * (math.sqrt(eta) * math.sqrt(kg + eta))",
            "R[8, k] = first if kg * eta < 8.0 * ad else (min(first, second) if ad > 0.0 else second)",
            "R[9, k] = 1.0 if (s < TINY) & ((_qx != 0.0) | (_qy != 0.0)) else 0.0"]
