r"""The near-Γ points of the fused real-form route, compiled: slow-subspace refinement and the
error bound of :mod:`oddbands.accuracy` for two-site lattices (m = 4) with a two-dimensional
slow subspace (z = 2, the translations), one point at a time.

The numpy reference is :mod:`oddbands._slow` with :func:`oddbands.accuracy.error_bound`
(``_flagged.refine_and_bound``); this kernel does the same steps with the same formulas, as
scalar code on 2x2 complex blocks (tests/test_realkernel.py ties the two together and both to
40-digit mpmath). Per point, from the kernel's band-sorted λ (m,):

1. the folded wavevector :math:`q_f = q - G` (nearest of the 25 reciprocal vectors, as
   :func:`oddbands.bz.fold`);
2. the slow selection of ``accuracy._slow_selection`` (the two smallest |λ| both below
   ``SLOW_RTOL`` of the largest); there, the blocks T, C, R, O of the slow basis (bond
   form, ``accuracy`` "Slow subspace") and, if asked, the fixed points
   :math:`\mu\in\mathrm{spec}\,S(\mu)`, :math:`S(\mu) = T - C(O-\mu)^{-1}R` (2x2: Cramer's
   rule and the closed-form eigenvalues);
3. the bound: D(q_f) in the site gauge from the bond form :math:`\sum_b P_b^\dagger K_b P_b`
   (κ is unchanged by the unitary phase between q and q_f), Smith's κ on the (refined) λ,
   and where it exceeds ``KAPPA_CHEAP`` κ_i = ‖adj(λ_i − D)‖_F / ∏|λ_i − λ_j| (the adjugate
   of :func:`oddbands._smalleig.condition_batch`) with the cluster rule of
   ``accuracy._general_bound`` (its d_i is 0: the eigenvalues are the ones bounded); the
   slow branches then take the smaller of that and the slow-subspace bound (fixed-point
   residual plus the 2x2 bound of S, plus the rounding of G away from Γ: ``accuracy.FOLD_C``).

No sympy: the bond data and the slow basis come from float geometry (``_slow._kernel``).
A point whose result is not finite gets status 1 and is left to the numpy route.

A process's first :data:`PYTHON_BUDGET` flagged points run this source as Python instead,
with numba's arithmetic (:mod:`oddbands._twin`; the same bits, tests/test_realkernel.py), so
that a few points near Γ do not load numba. Compiled on first use with ``cache=True`` (as
:mod:`oddbands._smalleig`): numba checks only this file's stamp, so the cache files are
named with a digest of the callees' files too (``_realkernel.source_key``: ``conventions.sort_row``
through ``_realkernel``, ``_smalleig._adjugate_norm``; ``_smalleig.cache_tagged``), and an
edit of a callee compiles afresh.
"""
from __future__ import annotations

import cmath
import math
import sys
import types

import numpy as np

from . import _realkernel, _smalleig

__all__ = ["near_gamma_points", "row_arguments"]

_EPS = np.finfo(float).eps
_KERNELS = {}


def _eig2(a, b, c, d):
    """Eigenvalues of [[a, b], [c, d]] (complex): mean ± sqrt(half-difference² + bc)."""
    m = 0.5 * (a + d)
    s = cmath.sqrt(0.25 * (a - d) * (a - d) + b * c)
    return m + s, m - s


def _cond2(a, b, c, d):
    """κ and κ·gap of a 2x2 (``accuracy.condition_2x2``)."""
    disc = abs((a - d) * (a - d) + 4.0 * b * c)
    nb = 0.5 * abs(a - d) ** 2 + abs(b) ** 2 + abs(c) ** 2
    kg = math.sqrt(0.5 * disc + nb)
    kappa = kg / math.sqrt(disc) if disc > 0.0 else math.inf
    return kappa, kg


def _cap(kappa, kg, eta):
    """``accuracy._cap``: min(κη, 4 sqrt(η(κg + η)))."""
    first = kappa * eta if math.isfinite(kappa) else math.inf
    return min(first, 4.0 * (math.sqrt(eta) * math.sqrt(kg + eta)))


def _schur(B, mu, S):
    """S(μ) = T - C (O - μ)^{-1} R into S (2, 2); B (4, 4) holds [[T, C], [R, O]].
    Returns ‖(O - μ)^{-1}‖₂ (the larger singular value of the 2x2 inverse)."""
    o00, o01, o10, o11 = B[2, 2] - mu, B[2, 3], B[3, 2], B[3, 3] - mu
    det = o00 * o11 - o01 * o10
    i00, i01, i10, i11 = o11 / det, -o01 / det, -o10 / det, o00 / det
    for r in range(2):
        w0 = i00 * B[2, r] + i01 * B[3, r]  # column r of (O - μ)^{-1} R
        w1 = i10 * B[2, r] + i11 * B[3, r]
        for a in range(2):
            S[a, r] = B[a, r] - (B[a, 2] * w0 + B[a, 3] * w1)
    f = abs(i00) ** 2 + abs(i01) ** 2 + abs(i10) ** 2 + abs(i11) ** 2
    dinv = 1.0 / abs(det)
    return math.sqrt(0.5 * (f + math.sqrt(max(f * f - 4.0 * dinv * dinv, 0.0))))


def _blocks(qx, qy, tails, heads, d, K, NK, X, XI, B):
    """The slow-subspace blocks [[T, C], [R, O]] into B (4, 4) at q_f = (qx, qy) (the
    per-bond terms of ``_slow._slow_blocks``, summed in bond order); returns (mag_T, mag_s).
    The phase e = e^{iq·d} (eh = e^{iq·d/2}) is ``conventions.bloch_phase`` written inline."""
    for a in range(4):
        for r in range(4):
            B[a, r] = 0.0
    mag_t = 0.0
    mag_s = 0.0
    PY = np.empty((2, 2), np.complex128)
    KN = np.empty((2, 2), np.complex128)
    KPY = np.empty((2, 2), np.complex128)
    PZ = np.empty((2, 2), np.complex128)
    for b in range(tails.shape[0]):
        t, h = 2 * tails[b], 2 * heads[b]
        half = 0.5 * (qx * d[b, 0] + qy * d[b, 1])
        sh, ch = math.sin(half), math.cos(half)
        eh = complex(ch, sh)
        e = eh * eh
        s = complex(0.0, 2.0 * sh) * eh
        s2 = abs(s) ** 2
        for r in range(2):
            for j in range(2):
                PY[r, j] = e * X[h + r, 2 + j] - X[t + r, 2 + j]
                PZ[j, r] = e.conjugate() * XI[2 + j, h + r] - XI[2 + j, t + r]  # (P_b Z)^†
        for r in range(2):
            for j in range(2):
                KN[r, j] = K[b, r, 0] * X[h, j] + K[b, r, 1] * X[h + 1, j]
                KPY[r, j] = K[b, r, 0] * PY[0, j] + K[b, r, 1] * PY[1, j]
        for a in range(2):
            for j in range(2):
                lk = XI[a, h] * KN[0, j] + XI[a, h + 1] * KN[1, j]  # L_h^T K N_h
                lp = XI[a, h] * KPY[0, j] + XI[a, h + 1] * KPY[1, j]
                zk = PZ[a, 0] * KN[0, j] + PZ[a, 1] * KN[1, j]
                zp = PZ[a, 0] * KPY[0, j] + PZ[a, 1] * KPY[1, j]
                B[a, j] += s2 * lk
                B[a, 2 + j] += s.conjugate() * lp
                B[2 + a, j] += s * zk
                B[2 + a, 2 + j] += zp
        mag_t += NK[b] * s2
        mag_s += NK[b] * abs(s)
    return mag_t, mag_s


def _site_matrix(qx, qy, tails, heads, d, K, D):
    r"""D(q) (4, 4) of the site gauge, :math:`\sum_b P_b^\dagger K_b P_b`, into D. The Bloch
    phase e = e^{iq·d} is ``conventions.bloch_phase`` (BLOCH_SIGN = +1) written inline for numba
    (pinned to it by tests/test_realkernel.py)."""
    for a in range(4):
        for r in range(4):
            D[a, r] = 0.0
    for b in range(tails.shape[0]):
        t, h = 2 * tails[b], 2 * heads[b]
        phase = qx * d[b, 0] + qy * d[b, 1]
        e = complex(math.cos(phase), math.sin(phase))
        for r in range(2):
            for c in range(2):
                k = K[b, r, c]
                if t == h:  # to its own image: (2 - e - ē) K = 4 sin²(q·d/2) K, no cancellation
                    sn = math.sin(0.5 * phase)
                    D[t + r, t + c] += 4.0 * sn * sn * k
                else:
                    D[t + r, t + c] += k
                    D[h + r, h + c] += k
                    D[h + r, t + c] -= e.conjugate() * k
                    D[t + r, h + c] -= e * k


def _eta(qx, qy, tails, heads, d, NK, c_w, c_phase):
    """η of ``accuracy.backward_error`` at q (unfolded: the phase rounding is that of q·d)."""
    w = 0.0
    v = 0.0
    for b in range(tails.shape[0]):
        a = abs(qx * d[b, 0]) + abs(qy * d[b, 1])
        if tails[b] == heads[b]:
            sn = math.sin(0.5 * (qx * d[b, 0] + qy * d[b, 1]))
            w += NK[b] * (4.0 * sn * sn)
            v += NK[b] * (4.0 * abs(sn)) * a
        else:
            w += NK[b] * 2.0
            v += NK[b] * 2.0 * a
    return c_w * w + c_phase * v


def _plain(D, lam, eta, kappa_cheap, M, x, y, out):
    """``accuracy._plain_bound`` of one point: Smith's κη, or where some κ exceeds
    ``kappa_cheap`` the adjugate κ_i with the cluster rule (``_general_bound``, d_i = 0)."""
    m = 4
    fro2 = 0.0
    s2 = 0.0
    for a in range(m):
        s2 += abs(lam[a]) ** 2
        for r in range(m):
            fro2 += abs(D[a, r]) ** 2
    dep2 = max(fro2 - s2, 4 * m * _EPS * fro2)
    hard = False
    for k in range(m):
        gap = math.inf
        for j in range(m):
            if j != k:
                gap = min(gap, abs(lam[k] - lam[j]))
        kappa = 1.0 if dep2 == 0.0 else (1.0 + dep2 / ((m - 1) * gap * gap)) ** (0.5 * (m - 1))
        out[k] = eta * kappa
        if not kappa <= kappa_cheap:
            hard = True
    if not hard:
        return
    kap = np.empty(m)
    kg = np.empty(m)
    for i in range(m):
        den = 1.0
        gap = math.inf
        for j in range(m):
            if j != i:
                den *= abs(lam[i] - lam[j])
                gap = min(gap, abs(lam[i] - lam[j]))
        for a in range(m):
            for r in range(m):
                M[a, r] = (lam[i] if a == r else 0.0) - D[a, r]
        # κ >= 1 (a condition number): an adjugate of exactly 0 (λ_i - D numerically of rank
        # m - 2, a rounding-level cluster) is no κ of 0
        kap[i] = max(_smalleig._adjugate_norm(M, x, y) / den, 1.0) if den > 0.0 else math.inf
        kg[i] = kap[i] * gap if math.isfinite(kap[i]) else 0.0
    for i in range(m):
        kk, gg = 0.0, 0.0
        for j in range(m):
            if abs(lam[i] - lam[j]) <= 4.0 * eta:  # a cluster is bounded by its worst member
                kk = max(kk, kap[j])
                gg = max(gg, kg[j])
        out[i] = _cap(kk, gg, eta)


def _fixed_point(B, mu, S):
    """One slow branch μ -> the eigenvalue of S(μ) nearest μ, to a fixed point (≤ 60 steps,
    ``_slow._fixed_points``); returns (μ, converged)."""
    for _ in range(60):
        _schur(B, mu, S)
        e1, e2 = _eig2(S[0, 0], S[0, 1], S[1, 0], S[1, 1])
        new = e2 if abs(e2 - mu) < abs(e1 - mu) else e1
        done = abs(new - mu) <= 4 * _EPS * abs(new)
        mu = new
        if done:
            return mu, True
    return mu, False


def _slow_pair(lam, slow_rtol):
    """``accuracy._slow_selection`` for z = 2: the indices of the two smallest |λ| and whether
    both are below ``slow_rtol`` of the largest."""
    i0, i1 = -1, -1
    big = 0.0
    for k in range(lam.shape[0]):
        a = abs(lam[k])
        big = max(big, a)
        if i0 < 0 or a < abs(lam[i0]):
            i0, i1 = k, i0
        elif i1 < 0 or a < abs(lam[i1]):
            i1 = k
    return i0, i1, max(abs(lam[i0]), abs(lam[i1])) <= slow_rtol * big


def _fold(qx, qy, G, scale):
    """:func:`oddbands.bz.fold` of one wavevector (``G``, ``scale``: ``bz._fold_vectors``), the
    same arithmetic: the integer part of the reduced-basis coordinates, then the nearest G."""
    fx, fy = qx / scale, qy / scale
    u0, u1, v0, v1 = G[17, 0], G[17, 1], G[13, 0], G[13, 1]
    det = u0 * v1 - u1 * v0
    a = (fx * v1 - fy * v0) / det
    b = (u0 * fy - u1 * fx) / det
    if abs(a) < 2.0**51:  # bz._rint
        a = (a + 6755399441055744.0) - 6755399441055744.0
    if abs(b) < 2.0**51:
        b = (b + 6755399441055744.0) - 6755399441055744.0
    fx, fy = fx - (a * u0 + b * v0), fy - (a * u1 + b * v1)
    for _ in range(3):
        best, arg = math.inf, 0
        for j in range(G.shape[0]):
            dx, dy = fx - G[j, 0], fy - G[j, 1]
            r = dx * dx + dy * dy
            if r < best:
                best, arg = r, j
        fx, fy = fx - G[arg, 0], fy - G[arg, 1]
    return fx * scale, fy * scale


def _one(i, Q, LAM, BND, G, scale, tails, heads, d, K, NK, X, XI, cz, c_w, c_phase, c_fold, slow_rtol,
         kappa_cheap, refine, bound, lam, B, S, D, M, x, y, out):
    """Point ``i``: refined λ into ``lam`` (the kernel's slots), its bound into ``out``; returns
    the status (0 done, 1 not finite: left to the numpy route)."""
    qx, qy = Q[i, 0], Q[i, 1]
    fx, fy = _fold(qx, qy, G, scale)
    for k in range(4):
        lam[k] = LAM[i, k]
    i0, i1, slow = _slow_pair(lam, slow_rtol)
    mag_t, mag_s = 0.0, 0.0
    if slow:
        mag_t, mag_s = _blocks(fx, fy, tails, heads, d, K, NK, X, XI, B)
        if refine:
            _schur(B, 0.0j, S)
            m1, m2 = _eig2(S[0, 0], S[0, 1], S[1, 0], S[1, 1])
            m1, ok1 = _fixed_point(B, m1, S)
            m2, ok2 = _fixed_point(B, m2, S)
            if ok1 and ok2:
                lam[i0], lam[i1] = m1, m2
    status = 0
    for k in range(4):
        if not (math.isfinite(lam[k].real) and math.isfinite(lam[k].imag)):
            status = 1
    if not bound:
        return status
    eta = _eta(qx, qy, tails, heads, d, NK, c_w, c_phase)
    _site_matrix(fx, fy, tails, heads, d, K, D)
    _plain(D, lam, eta, kappa_cheap, M, x, y, out)
    if slow:
        g = abs(qx - fx) + abs(qy - fy)  # G = q - q_f rounded: _slow._fold_term
        r = math.hypot(fx, fy)
        for k in (i0, i1):
            li = lam[k]
            t = c_fold * g / r if g > 0.0 and r > 0.0 else 0.0  # _slow._fold_term: |λ|(t + t²/4)
            fold = abs(li) * (t + 0.25 * t * t)
            oinv = _schur(B, li, S)
            eta_s = cz * (mag_t + mag_s * mag_s * oinv + abs(li))
            e1, e2 = _eig2(S[0, 0], S[0, 1], S[1, 0], S[1, 1])
            kappa, kg = _cond2(S[0, 0], S[0, 1], S[1, 0], S[1, 1])
            slow_b = min(abs(e1 - li), abs(e2 - li)) + _cap(kappa, kg, eta_s) + fold
            if slow_b < out[k] or not math.isfinite(out[k]):
                out[k] = slow_b
    for k in range(4):
        if not out[k] >= 0.0:  # NaN
            status = 1
    return status


def _sorted(i, LAM, BND, bound, lam, out, order):
    """Row ``i`` in the band order (``conventions.sort_row``: bit for bit ``spectra._finish``)."""
    _realkernel._sort_row(lam, order)
    for k in range(4):
        LAM[i, k] = lam[order[k]]
        if bound:
            BND[i, k] = out[order[k]]


def _batch(Q, LAM, BND, STATUS, G, scale, tails, heads, d, K, NK, X, XI, cz, c_w, c_phase, c_fold, slow_rtol,
           kappa_cheap, refine, bound):
    lam = np.empty(4, np.complex128)
    B = np.empty((4, 4), np.complex128)
    S = np.empty((2, 2), np.complex128)
    D = np.empty((4, 4), np.complex128)
    M = np.empty((4, 4), np.complex128)
    x = np.empty(4, np.complex128)
    y = np.empty(4, np.complex128)
    out = np.empty(4)
    order = np.empty(4, np.int64)
    for i in range(Q.shape[0]):
        STATUS[i] = _one(i, Q, LAM, BND, G, scale, tails, heads, d, K, NK, X, XI, cz, c_w, c_phase, c_fold,
                         slow_rtol, kappa_cheap, refine, bound, lam, B, S, D, M, x, y, out)
        if STATUS[i] == 0:
            _sorted(i, LAM, BND, bound, lam, out, order)


_HELPERS = ("_eig2", "_cond2", "_cap", "_schur", "_blocks", "_site_matrix", "_eta", "_plain", "_fixed_point",
            "_slow_pair", "_fold", "_one", "_sorted")


def _compiled():
    """The batch kernel, compiled on first use (``cache=True``: a warm process loads machine
    code); the helpers become compiled dispatchers first (numba resolves callees by the
    globals it sees), and ``_smalleig``'s adjugate with them."""
    if "batch" not in _KERNELS:
        import numba

        _smalleig._compiled()
        _realkernel.compiled_point()  # its _sort_row becomes the compiled band order
        g = globals()
        opts = dict(cache=True, error_model="numpy", nogil=True)
        # cache files named by a digest of every callee's file (_smalleig, conventions,
        # _realkernel... : the real kernel's key), as the generated kernels are keyed
        tag = _realkernel.source_key().removeprefix("real-")
        for name in _HELPERS:
            if not isinstance(g[name], numba.core.dispatcher.Dispatcher):
                g[name] = numba.njit(**opts)(_smalleig.cache_tagged(g[name], tag))
        _KERNELS["batch"] = numba.njit(**opts)(_smalleig.cache_tagged(_batch, tag))
    return _KERNELS["batch"]


#: Flagged points the Python twin (:func:`_python_batch`) may take in one process before the
#: compiled kernel does (a few ms a point, against ~0.5-1 s of loading numba: rent, then buy),
#: so a fresh process's small calls (the CLI's band path through Γ) never start numba
PYTHON_BUDGET = 64
_SPENT = [0]


def _python_batch():
    """:func:`_batch` run by Python with numba's arithmetic (:mod:`oddbands._twin`), its callees
    (``_smalleig._adjugate_norm``, ``conventions.sort_row``) likewise: the compiled bits
    (tests/test_realkernel.py), without numba; None if :mod:`oddbands._twin` refuses a callee."""
    if "python" not in _KERNELS:
        from . import _twin, conventions

        try:
            sort = _twin.python_twins(conventions, ["band_swap", "sort_row"])["sort_row"]
            adj = _twin.python_twins(_smalleig, ["_adjugate_norm"])["_adjugate_norm"]
            batch = _twin.python_twins(sys.modules[__name__], [*_HELPERS, "_batch"],
                                       _smalleig=types.SimpleNamespace(_adjugate_norm=adj),
                                       _realkernel=types.SimpleNamespace(_sort_row=sort))["_batch"]
        except _twin.TwinError as err:  # a construct the twin would not compute with numba's bits
            _KERNELS["python"], _KERNELS["refused"] = None, str(err)
            return None

        def python(*args):
            with np.errstate(all="ignore"):  # numpy scalars warn where numba gives inf/NaN silently
                return batch(*args)

        _KERNELS["python"] = python
    return _KERNELS["python"]


def _kernel(n):
    """The Python twin while the budget lasts and nothing here is compiled yet, else compiled
    (also when the twin refuses the source, :class:`oddbands._twin.TwinError`)."""
    if "batch" not in _KERNELS and _SPENT[0] + n <= PYTHON_BUDGET:
        twin = _python_batch()
        if twin is not None:
            _SPENT[0] += n
            return twin
    return _compiled()


def near_gamma_points(q, lam, args, *, refine, bound):
    """Refine (``refine``) and bound (``bound``) the flagged points ``q`` (n, 2) of one
    parameter row in one compiled pass (module docstring).

    Parameters
    ----------
    lam : numpy.ndarray, complex (n, 4)
        The kernel's eigenvalues; refined and put in band order in place (status 0 rows).
    args : tuple
        The constants of the parameter row, from :func:`row_arguments`.

    Returns
    -------
    bnd : numpy.ndarray, float (n, 4), in band order (unspecified without ``bound``, or where
        status is not 0); status : numpy.ndarray of uint8 (n,)
    """
    n = q.shape[0]
    bnd = np.empty((n, 4))
    status = np.zeros(n, np.uint8)
    _kernel(n)(np.ascontiguousarray(q, float), lam, bnd, status, *args, bool(refine), bool(bound))
    return bnd, status


def row_arguments(bonds, K, NK, basis, cz, fold_vectors, *, c_w, c_phase, c_fold, slow_rtol, kappa_cheap):
    """The kernel's constant arguments for one parameter row (built once per row by the caller).

    Parameters
    ----------
    bonds : (tails (nb,), heads (nb,), d (nb, 2)); K : (nb, 2, 2) K_b; NK : (nb,) ‖K_b‖_F
    basis : (z, N, X, Xinv) of ``_slow._kernel`` with z = 2; cz : 4mε‖X‖₂‖X⁻¹‖₂
    fold_vectors : (G (25, 2), scale) of ``bz._fold_vectors``
    c_w, c_phase : float
        η's constants, 4mε and ``PHASE_C`` ε (``accuracy.backward_error``).
    c_fold : float
        ``FOLD_C`` ε, the rounding of G in the slow bound (``_slow._fold_term``).
    slow_rtol, kappa_cheap : float
        ``accuracy.SLOW_RTOL`` and ``KAPPA_CHEAP``.
    """
    tails, heads, d = bonds
    G, scale = fold_vectors
    args = (np.ascontiguousarray(G, float), float(scale), np.ascontiguousarray(tails, np.int64),
            np.ascontiguousarray(heads, np.int64), np.ascontiguousarray(d, float), np.ascontiguousarray(K, float),
            np.ascontiguousarray(NK, float), np.ascontiguousarray(basis[2], complex),
            np.ascontiguousarray(basis[3], complex), float(cz), float(c_w), float(c_phase), float(c_fold),
            float(slow_rtol), float(kappa_cheap))
    for a in args:
        if isinstance(a, np.ndarray):
            a.flags.writeable = False  # kept by the caller for every later call on the row
    return args
