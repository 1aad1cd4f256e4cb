"""The numpy route of the one-site (2x2) closed form: band-sorted roots, the tiny-q branch and
the error bound, and the constants the generated kernels of :mod:`oddbands.fast` share with it
(written into their text: this file is part of the generated-code cache key,
``_gencache._generator_fingerprint``). :mod:`oddbands.fast` re-exports every name; the
kernels compute the same operations point by point, so every route gives the same bits.
"""
from __future__ import annotations

import numpy as np

__all__ = ["bound_numpy", "tiny_roots"]

#: Below this S (~ max|D_ij|) the products in Disc and Det (~S²) approach the subnormal range
#: (S² < 2^-960: an absolute 2^-1074 per operation is no longer far below ε S²), see bound_numpy
UNDERFLOW_S = 2.0 ** -480
#: Down to this S the tiny-q branch's bound is the plain one of the scaled entries times 2^E:
#: D's entries (~S, from products such as k sin²(q·d/2)) are computed from normal floats, an
#: absolute 2^-1074 per operation far below η = 8εS (below 2^-62 of it, the margin of
#: UNDERFLOW_S), and the scalings by 2^±E are exact (the bound, >= η, stays normal; a root
#: rounded to a subnormal moves by <= 2^-1075, below 2^-40 of η). Below it, the fallback.
SCALED_MIN_S = 2.0 ** -960


#: 4 m ε for m = 2: the eigensolver backward-error constant of oddbands.accuracy
EPS8 = 8 * np.finfo(float).eps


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


def bound_numpy(disc, b2, s, lam=None, moved=None, scaled=None):
    r"""The 2x2 error bound of :mod:`oddbands.accuracy` from Disc, :math:`B_2` and S (numpy).

    :math:`\eta = 8\epsilon S`, :math:`\kappa g = \sqrt{|\mathrm{Disc}|/2 + B_2}`,
    :math:`\kappa = \kappa g/\sqrt{|\mathrm{Disc}|}`, bound :math:`\min(\kappa\eta,
    4\sqrt{\eta(\kappa g + \eta)})` (the first term infinite at an EP, Disc = 0).
    Where S < ``UNDERFLOW_S`` (and q != 0: ``moved``) the products of D's entries (~S²) in
    Disc and Det may underflow, which η does not model. There λ comes from D's entries scaled
    by :math:`2^{-E}` (:func:`tiny_roots`), and ``scaled`` = ``(rows, bounds)`` gives, at those
    rows, the same bound of the scaled entries times :math:`2^E` where S >= ``SCALED_MIN_S``
    (NaN below). Elsewhere in the branch the bound is at least
    :math:`\max_i(|\mathrm{Re}\,\lambda_i| + |\mathrm{Im}\,\lambda_i|) + 2S + 2^{-1074}`
    (every exact eigenvalue is within :math:`\|D\|_F \le S` of 0), given the roots ``lam``
    (n, 2). The compiled kernel computes the same expression point by point.
    """
    eta = EPS8 * s
    ad = np.abs(disc)
    kg = np.sqrt(0.5 * ad + b2)
    second = 4.0 * (np.sqrt(eta) * np.sqrt(kg + eta))
    with np.errstate(divide="ignore", invalid="ignore"):
        first = np.where(ad > 0, kg / np.sqrt(np.where(ad > 0, ad, 1.0)) * eta, np.inf)
    bnd = np.minimum(first, second)
    if lam is not None:
        m = np.max(np.abs(lam.real) + np.abs(lam.imag), axis=-1)
        bnd = np.where((s < UNDERFLOW_S) & moved, np.maximum(bnd, m + 2.0 * s + 5e-324), bnd)
    if scaled is not None:
        rows, sb = scaled
        bnd[rows] = np.where(np.isnan(sb), bnd[rows], sb)
    return bnd


def tiny_roots(entries, qx, qy, ps, s=None):
    """Band-sorted roots (n, 2) at points of the tiny-q branch (numpy; the kernel's
    :func:`_scaled_branch`, the same operations): T, Disc, Det from D's entries ``entries(qx, qy,
    *ps)`` scaled by :math:`2^{-E}` into [0.5, 1), the roots scaled back by :math:`2^E`. Given
    S (n,) ``s``, also the bound (n,) of :func:`bound_numpy` of the scaled entries times
    :math:`2^E` where S >= ``SCALED_MIN_S``, NaN elsewhere (the kernel's :func:`_bound`)."""
    ea, eb, ec, ed = (np.broadcast_to(np.asarray(x, float), qx.shape) for x in entries(qx, qy, *ps))
    E = np.frexp(np.maximum(np.maximum(np.abs(ea), np.abs(eb)), np.maximum(np.abs(ec), np.abs(ed))))[1]
    ea, eb, ec, ed = (np.ldexp(x, -E) for x in (ea, eb, ec, ed))
    ds = (ea - ed) * (ea - ed) + 4.0 * (eb * ec)
    out = _roots_numpy(ea + ed, ds, ea * ed - eb * ec)
    out.real = np.ldexp(out.real, E[:, None])
    out.imag = np.ldexp(out.imag, E[:, None])
    if s is None:
        return out
    b2s = 0.5 * ((ea - ed) * (ea - ed)) + (eb * eb + ec * ec)
    bnd = np.ldexp(bound_numpy(ds, b2s, np.ldexp(s, -E)), E)
    return out, np.where(s >= SCALED_MIN_S, bnd, np.nan)
