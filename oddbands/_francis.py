r"""Scalar kernels of :mod:`oddbands._smalleig`: the eigenvalues of one small real matrix.

Plain Python, compiled by numba in :func:`oddbands._smalleig._compiled` (which replaces
each function here by its compiled dispatcher, so that they call one another compiled).
The algorithm, its accuracy and its two shift changes are described in
:mod:`oddbands._smalleig`; the steps follow LAPACK ``dgehd2``, ``dlahqr`` and ``dlanv2``
(0-based indices here). :mod:`oddbands._francis4` holds :func:`_hessenberg` and :func:`_sweep` written out for a
whole 4x4 (bit for bit the same, without their loops).
"""
from __future__ import annotations

import math

from ._francis4 import _hessenberg4, _sweep4

_EPS = 2.0 ** -52  # LAPACK dlamch('P'), the unit in the last place of 1
_SAFMIN = 2.0 ** -1022
#: Shift strategy (oddbands._smalleig docstring, step 3); read when the kernels compile.
POLY_SHIFTS = True
BOTH_REAL = True
BAIRSTOW_ITS = 12


def _load_scaled(A, t, h):
    """h = 2^-e A[t] with max|h| in [1/2, 1). Returns (e, status): status 0 for a zero
    matrix (h not written), 1 done, 2 a non-finite entry."""
    n = h.shape[0]
    amax = 0.0
    bad = False
    for i in range(n):
        for j in range(n):
            x = A[t, i, j]
            bad |= x - x != 0.0  # NaN for inf or NaN, 0 for finite x
            amax = max(amax, abs(x))
    if bad:
        return 0, 2
    if amax == 0.0:
        return 0, 0
    e = math.frexp(amax)[1]
    if -1000 < e < 1000:
        s = math.ldexp(1.0, -e)  # a normal power of two: the products are exact
        for i in range(n):
            for j in range(n):
                h[i, j] = A[t, i, j] * s
    else:
        for i in range(n):
            for j in range(n):
                h[i, j] = math.ldexp(A[t, i, j], -e)
    return e, 1


def _norm2(a, b, c):
    """sqrt(a² + b² + c²) without spurious under/overflow (the fast path is exact-scaling)."""
    s = a * a + b * b + c * c
    if 1e-280 < s < 1e280:
        return math.sqrt(s)
    return math.hypot(a, math.hypot(b, c))


def _hessenberg(h):
    """Reduce h (n, n) in place to upper Hessenberg form by Householder similarities."""
    n = h.shape[0]
    for k in range(n - 2):
        alpha = h[k + 1, k]
        x2 = 0.0
        for i in range(k + 2, n):
            x2 += h[i, k] * h[i, k]
        if x2 == 0.0:
            continue  # column already reduced (or below 1e-154 of the norm: negligible)
        beta = -math.copysign(math.sqrt(alpha * alpha + x2), alpha)
        tau = (beta - alpha) / beta
        scal = 1.0 / (alpha - beta)
        for i in range(k + 2, n):
            h[i, k] *= scal  # v = (1, h[k+2:, k]) stored in place, as dgehd2 does
        # right: h[:, k+1:] -= tau (h[:, k+1:] v) v^T
        for i in range(n):
            s = h[i, k + 1]
            for j in range(k + 2, n):
                s += h[i, j] * h[j, k]
            s *= tau
            h[i, k + 1] -= s
            for j in range(k + 2, n):
                h[i, j] -= s * h[j, k]
        # left: h[k+1:, k+1:] -= tau v (v^T h[k+1:, k+1:])
        for j in range(k + 1, n):
            s = h[k + 1, j]
            for i in range(k + 2, n):
                s += h[i, k] * h[i, j]
            s *= tau
            h[k + 1, j] -= s
            for i in range(k + 2, n):
                h[i, j] -= s * h[i, k]
        h[k + 1, k] = beta
        for i in range(k + 2, n):
            h[i, k] = 0.0


def _deflation_row(h, l, i, smlnum):
    """Largest k in (l, i] with h[k, k-1] negligible (Ahues & Kressner, as dlahqr), else l."""
    n = h.shape[0]
    k = i
    while k > l:
        hk = abs(h[k, k - 1])
        if hk <= smlnum:
            return k
        tst = abs(h[k - 1, k - 1]) + abs(h[k, k])
        if tst == 0.0:
            if k - 2 >= 0:
                tst += abs(h[k - 1, k - 2])
            if k + 1 <= n - 1:
                tst += abs(h[k + 1, k])
        if hk <= _EPS * tst:
            ab = max(hk, abs(h[k - 1, k]))
            ba = min(hk, abs(h[k - 1, k]))
            aa = max(abs(h[k, k]), abs(h[k - 1, k - 1] - h[k, k]))
            bb = min(abs(h[k, k]), abs(h[k - 1, k - 1] - h[k, k]))
            s = aa + ab
            if ba * (ab / s) <= max(smlnum, _EPS * (bb * (aa / s))):
                return k
        k -= 1
    return l


def _shifts(h, l, i, kdefl):
    """The two shifts (rt1r, rt1i, rt2r, rt2i) of a sweep on rows l..i (dlahqr; every 10th
    sweep without deflation an exceptional shift breaks cycles)."""
    if kdefl % 20 == 0:
        s = abs(h[i, i - 1]) + abs(h[i - 1, i - 2])
        h11 = 0.75 * s + h[i, i]
        h12, h21, h22 = -0.4375 * s, s, h11
    elif kdefl % 10 == 0:
        s = abs(h[l + 1, l]) + abs(h[l + 2, l + 1])
        h11 = 0.75 * s + h[l, l]
        h12, h21, h22 = -0.4375 * s, s, h11
    else:
        h11, h12, h21, h22 = h[i - 1, i - 1], h[i - 1, i], h[i, i - 1], h[i, i]
    s = abs(h11) + abs(h12) + abs(h21) + abs(h22)
    if s == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    si = 1.0 / s  # one division: divisions and square roots are most of a sweep's latency
    h11 *= si
    h12 *= si
    h21 *= si
    h22 *= si
    tr = 0.5 * (h11 + h22)
    det = (h11 - tr) * (h22 - tr) - h12 * h21
    rtdisc = math.sqrt(abs(det))
    if det >= 0.0:  # complex conjugate shifts
        return tr * s, rtdisc * s, tr * s, -rtdisc * s
    r1, r2 = tr + rtdisc, tr - rtdisc
    if BOTH_REAL:
        return r1 * s, 0.0, r2 * s, 0.0
    # real shifts: use twice the one nearer h22
    r = r1 * s if abs(r1 - h22) <= abs(r2 - h22) else r2 * s
    return r, 0.0, r, 0.0


def _start(h, l, i, rt1r, rt1i, rt2r, rt2i):
    """Row m where the sweep starts (two consecutive small subdiagonals) and its first
    column v of (H - σ1)(H - σ2) e_m, scaled (dlahqr)."""
    m = i - 2
    while True:
        h21s = h[m + 1, m]
        si = 1.0 / (abs(h[m, m] - rt2r) + abs(rt2i) + abs(h21s))
        h21s = h[m + 1, m] * si
        v0 = h21s * h[m, m + 1] + (h[m, m] - rt1r) * ((h[m, m] - rt2r) * si) - rt1i * (rt2i * si)
        v1 = h21s * (h[m, m] + h[m + 1, m + 1] - rt1r - rt2r)
        v2 = h21s * h[m + 2, m + 1]
        si = 1.0 / (abs(v0) + abs(v1) + abs(v2))
        v0, v1, v2 = v0 * si, v1 * si, v2 * si
        if m == l:
            return m, v0, v1, v2
        h00 = abs(h[m, m - 1]) * (abs(v1) + abs(v2))
        h01 = _EPS * abs(v0) * (abs(h[m - 1, m - 1]) + abs(h[m, m]) + abs(h[m + 1, m + 1]))
        if h00 <= h01:
            return m, v0, v1, v2
        m -= 1


def _sweep(h, l, i, m, v0, v1, v2):
    """One implicit double-shift QR sweep (bulge chase) on rows/columns l..i, from row m."""
    for k in range(m, i):
        nr = min(3, i - k + 1)
        if k > m:
            v0, v1 = h[k, k - 1], h[k + 1, k - 1]
            v2 = h[k + 2, k - 1] if nr == 3 else 0.0
        # Householder reflector I - t1 (1, v1, v2)(1, v1, v2)^T mapping (v0, v1, v2) to (beta, 0, 0)
        x2 = v1 * v1 + v2 * v2
        if x2 == 0.0 and v1 == 0.0 and v2 == 0.0:
            t1 = 0.0
        else:
            beta = -math.copysign(_norm2(v0, v1, v2), v0)
            t1 = (beta - v0) / beta
            sc = 1.0 / (v0 - beta)
            v1 *= sc
            v2 *= sc
            v0 = beta
        if k > m:
            h[k, k - 1] = v0
            h[k + 1, k - 1] = 0.0
            if k < i - 1:
                h[k + 2, k - 1] = 0.0
        elif m > l:
            h[k, k - 1] *= 1.0 - t1  # not -h: keeps it right when v1, v2 underflow (dlahqr)
        t2 = t1 * v1
        if nr == 3:
            t3 = t1 * v2
            for j in range(k, i + 1):
                s = h[k, j] + v1 * h[k + 1, j] + v2 * h[k + 2, j]
                h[k, j] -= s * t1
                h[k + 1, j] -= s * t2
                h[k + 2, j] -= s * t3
            for j in range(l, min(k + 3, i) + 1):
                s = h[j, k] + v1 * h[j, k + 1] + v2 * h[j, k + 2]
                h[j, k] -= s * t1
                h[j, k + 1] -= s * t2
                h[j, k + 2] -= s * t3
        else:
            for j in range(k, i + 1):
                s = h[k, j] + v1 * h[k + 1, j]
                h[k, j] -= s * t1
                h[k + 1, j] -= s * t2
            for j in range(l, i + 1):
                s = h[j, k] + v1 * h[j, k + 1]
                h[j, k] -= s * t1
                h[j, k + 1] -= s * t2


def _lanv2(a, b, c, d):
    r"""Eigenvalues (rt1r, rt1i, rt2r, rt2i) of the real 2x2 block [[a, b], [c, d]] by the
    standardising rotation of LAPACK ``dlanv2``; a complex pair comes out as exact
    conjugates :math:`p \pm i\sqrt{|b|}\sqrt{|c|}`. Entries are O(1) here (scaled input)."""
    if c == 0.0:
        pass
    elif b == 0.0:
        a, d, b, c = d, a, -c, 0.0
    elif a - d == 0.0 and math.copysign(1.0, b) != math.copysign(1.0, c):
        pass
    else:
        temp = a - d
        p = 0.5 * temp
        bcmax = max(abs(b), abs(c))
        bcmis = min(abs(b), abs(c)) * math.copysign(1.0, b) * math.copysign(1.0, c)
        scale = max(abs(p), bcmax)
        z = (p / scale) * p + (bcmax / scale) * bcmis
        if z >= 4.0 * _EPS:  # real eigenvalues
            z = p + math.copysign(math.sqrt(scale) * math.sqrt(z), p)
            a = d + z
            d = d - (bcmax / z) * bcmis
            b, c = b - c, 0.0
        else:  # complex, or real (almost) equal: make the diagonal equal
            sigma = b + c
            tau = math.hypot(sigma, temp)
            cs = math.sqrt(0.5 * (1.0 + abs(sigma) / tau))
            sn = -(p / (tau * cs)) * math.copysign(1.0, sigma)
            aa, bb = a * cs + b * sn, -a * sn + b * cs
            cc, dd = c * cs + d * sn, -c * sn + d * cs
            b = bb * cs + dd * sn
            c = -aa * sn + cc * cs
            temp = 0.5 * ((aa * cs + cc * sn) + (-bb * sn + dd * cs))
            a = d = temp
            if c != 0.0:
                if b == 0.0:
                    b, c = -c, 0.0
                elif math.copysign(1.0, b) == math.copysign(1.0, c):  # real after all
                    p = math.copysign(_sqrt_abs_product(b, c), c)
                    a, d = temp + p, temp - p
                    b, c = b - c, 0.0
    if c == 0.0:
        return a, 0.0, d, 0.0
    im = _sqrt_abs_product(b, c)
    return a, im, a, -im


def _sqrt_abs_product(b, c):
    """sqrt(|b c|): one rounding fewer than dlanv2's sqrt|b| sqrt|c| (exact for |b| = |c|),
    which is kept only where the product would underflow (entries are O(1) here)."""
    bc = abs(b * c)
    if bc > 1e-290:
        return math.sqrt(bc)
    return math.sqrt(abs(b)) * math.sqrt(abs(c))


def _charpoly(h, l, i, c):
    r"""Coefficients of :math:`\det(\lambda - H_{l..i})` of the Hessenberg block rows and
    columns l..i, descending, in c[i - l + 1, :i - l + 2], by the recurrence over its
    leading blocks :math:`p_k = (\lambda - h_{kk})p_{k-1} - \sum_{r<k} h_{rk}
    \prod_{j=r+1}^{k} h_{j,j-1}\, p_{r-1}`. Used only for shifts: its roundoff slows
    convergence at worst, never the accuracy of the eigenvalues."""
    c[0, 0] = 1.0
    for k in range(1, i - l + 2):
        d = l + k - 1
        c[k, 0] = 1.0
        for j in range(1, k):
            c[k, j] = c[k - 1, j] - h[d, d] * c[k - 1, j - 1]
        c[k, k] = -h[d, d] * c[k - 1, k - 1]
        prod = 1.0
        for r in range(k - 1, 0, -1):
            prod *= h[l + r, l + r - 1]
            coef = h[l + r - 1, d] * prod
            for j in range(r):
                c[k, k - r + 1 + j] -= coef * c[r - 1, j]


def _polynomial_shifts(h, l, i, c):
    r"""Shifts (rt1r, rt1i, rt2r, rt2i) of the first sweep on a new active block: a real
    quadratic factor :math:`\lambda^2 - r\lambda - q` of its characteristic polynomial, by
    Bairstow's iteration from the trailing 2x2 (the Francis shifts). On a 4x4 this costs a
    fraction of a sweep and usually deflates a pair after one or two sweeps instead of
    four; non-finite results fall back to the Francis shifts."""
    m = i - l + 1
    _charpoly(h, l, i, c)
    r = h[i - 1, i - 1] + h[i, i]
    q = h[i - 1, i] * h[i, i - 1] - h[i - 1, i - 1] * h[i, i]
    for _ in range(BAIRSTOW_ITS):
        if m == 4:  # the honeycomb case, unrolled
            b1 = c[4, 1] + r
            b2 = c[4, 2] + r * b1 + q
            b3 = c[4, 3] + r * b2 + q * b1
            b4 = c[4, 4] + r * b3 + q * b2
            c1 = b1 + r
            c2 = b2 + r * c1 + q
            c3 = b3 + r * c2 + q * c1
            b1, b2, c1, c2, c3 = b4, b3, c3, c2, c1
        else:
            b1 = b2 = c1 = c2 = c3 = 0.0  # b_{k-1}, b_{k-2}; c_{k-1}, c_{k-2}, c_{k-3}
            for k in range(m + 1):
                b = c[m, k] + r * b1 + q * b2
                if k < m:
                    c1, c2, c3 = b + r * c1 + q * c2, c1, c2
                b1, b2 = b, b1
        # now b1 = b_m, b2 = b_{m-1}; c1 = c_{m-1}, c2 = c_{m-2}, c3 = c_{m-3}
        det = c2 * c2 - c1 * c3
        if det == 0.0:
            break
        inv = 1.0 / det
        dr = (-b2 * c2 + b1 * c3) * inv
        dq = (-b1 * c2 + b2 * c1) * inv
        r += dr
        q += dq
        # Newton: after a step of relative size 1e-8 the factor is good to ~1e-16, which
        # is all a shift needs (iterating on would only chase rounding)
        if abs(dr) + abs(dq) <= 1e-8 * (abs(r) + abs(q)):
            break
    disc = 0.25 * r * r + q
    if not (math.isfinite(r) and math.isfinite(disc)):
        return _shifts(h, l, i, 1)
    if disc < 0.0:
        im = math.sqrt(-disc)
        return 0.5 * r, im, 0.5 * r, -im
    sd = math.sqrt(disc)
    return 0.5 * r + sd, 0.0, 0.5 * r - sd, 0.0


def _hqr(h, wr, wi, c, poly):
    """Eigenvalues of the upper Hessenberg h (destroyed) into wr, wi; 0, or 1 if some
    eigenvalue did not converge in LAPACK's iteration limit. ``poly``: the first sweep on
    each new active block takes :func:`_polynomial_shifts` (False when the caller already
    swept with accurate shifts: the trailing 2x2 then gives better ones for nothing)."""
    n = h.shape[0]
    smlnum = _SAFMIN * (n / _EPS)
    itmax = 30 * max(10, n)
    i = n - 1
    while i >= 0:
        l = 0
        kdefl = 0
        done = False
        for _its in range(itmax + 1):
            l = _deflation_row(h, l, i, smlnum)
            if l > 0:
                h[l, l - 1] = 0.0
            if l >= i - 1:
                done = True
                break
            kdefl += 1
            if kdefl == 1 and i - l >= 2 and POLY_SHIFTS and poly:
                rt1r, rt1i, rt2r, rt2i = _polynomial_shifts(h, l, i, c)
            else:
                rt1r, rt1i, rt2r, rt2i = _shifts(h, l, i, kdefl)
            m, v0, v1, v2 = _start(h, l, i, rt1r, rt1i, rt2r, rt2i)
            if n == 4 and l == 0 and i == 3:
                _sweep4(h, m, v0, v1, v2)  # the same sweep, written out (the common case)
            else:
                _sweep(h, l, i, m, v0, v1, v2)
        if not done:
            return 1
        if l == i:
            wr[i], wi[i] = h[i, i], 0.0
        else:
            wr[i - 1], wi[i - 1], wr[i], wi[i] = _lanv2(h[i - 1, i - 1], h[i - 1, i], h[i, i - 1], h[i, i])
        i = l - 1
    return 0


def _solve_one(A, t, h, wr, wi, c, out):
    """Eigenvalues of A[t] into out[t]; returns 0, 1 when LAPACK must redo this one, or
    2 for a non-finite entry."""
    n = h.shape[0]
    e, status = _load_scaled(A, t, h)
    if status != 1:
        for k in range(n):
            out[t, k] = 0.0
        return status
    if n == 4:
        _hessenberg4(h)  # the same reduction, written out
    else:
        _hessenberg(h)
    if _eig_hessenberg(h, wr, wi, c):
        return 1
    sc = math.ldexp(1.0, e) if -1000 < e < 1000 else 0.0  # exact products, no libm call
    for k in range(n):
        if sc != 0.0:
            re, im = wr[k] * sc, wi[k] * sc
        else:
            re, im = math.ldexp(wr[k], e), math.ldexp(wi[k], e)
        if not (math.isfinite(re) and math.isfinite(im)):
            return 1
        out[t, k] = complex(re, im)
    return 0


def _cubic_max_root(b, c, d):
    """Largest real root of :math:`x^3 + bx^2 + cx + d` (Cardano, or the trigonometric form
    for three real roots), with one Newton step."""
    p = c - b * b / 3.0
    q = 2.0 * b * b * b / 27.0 - b * c / 3.0 + d
    disc = 0.25 * q * q + p * p * p / 27.0
    if disc >= 0.0:
        u = -0.5 * q - math.copysign(math.sqrt(disc), q)  # no cancellation
        cu = math.copysign(abs(u) ** (1.0 / 3.0), u)
        t = cu - p / (3.0 * cu) if cu != 0.0 else 0.0
    else:  # p < 0 here
        r = math.sqrt(-p / 3.0)
        t = 2.0 * r * math.cos(math.acos(min(1.0, max(-1.0, 1.5 * q / (p * r)))) / 3.0)
    x = t - b / 3.0
    fp = (3.0 * x + 2.0 * b) * x + c
    if fp != 0.0:
        x -= (((x + b) * x + c) * x + d) / fp
    return x


def _quartic_shifts(h, c):
    r"""Shifts (rt1r, rt1i, rt2r, rt2i) of the first sweep on a 4x4 Hessenberg h: the roots of a
    real quadratic factor of :math:`\det(\lambda - h)` by Ferrari's method (a positive root m
    of the resolvent cubic splits the depressed quartic :math:`y^4 + py^2 + qy + r` into
    :math:`(y^2 + p/2 + m)^2 - (\sqrt{2m}\,y - q/(2\sqrt{2m}))^2`). On the honeycomb real
    form they match eigenvalues to ~1e-15 (in the units of the scaled h), so one sweep
    nearly deflates the trailing pair and a second (Francis shifts) finishes it: 2.0 sweeps
    per matrix instead of 3.3 with Bairstow's iteration, and no iteration for the factor.
    Non-finite results fall back to the Francis shifts."""
    _charpoly(h, 0, 3, c)
    a4 = 0.25 * c[4, 1]
    b, cc, d = c[4, 2], c[4, 3], c[4, 4]
    p = b - 6.0 * a4 * a4
    q = cc - 2.0 * b * a4 + 8.0 * a4 * a4 * a4
    r = d - cc * a4 + b * a4 * a4 - 3.0 * a4 * a4 * a4 * a4
    # resolvent 8m^3 + 8pm^2 + (2p^2 - 8r)m - q^2 = 0: its largest root is >= 0
    m = max(_cubic_max_root(p, 0.25 * p * p - r, -0.125 * q * q), 0.0)
    sm = math.sqrt(2.0 * m)
    if sm > 0.0:
        c0 = 0.5 * p + m + q / (2.0 * sm)  # factor y^2 - sm y + c0
    else:  # biquadratic y^4 + p y^2 + r
        disc = 0.25 * p * p - r
        c0 = 0.5 * p + math.sqrt(disc) if disc >= 0.0 else 0.5 * p
    # back to x = y - a4: x^2 - rr x - ss
    rr = sm - 2.0 * a4
    ss = -(a4 * a4 - sm * a4 + c0)
    disc = 0.25 * rr * rr + ss
    if not (math.isfinite(rr) and math.isfinite(disc)):
        return _shifts(h, 0, 3, 1)
    if disc < 0.0:
        im = math.sqrt(-disc)
        return 0.5 * rr, im, 0.5 * rr, -im
    sd = math.sqrt(disc)
    return 0.5 * rr + sd, 0.0, 0.5 * rr - sd, 0.0


def _eig_hessenberg(h, wr, wi, c):
    """Eigenvalues of the upper Hessenberg h (destroyed) into wr, wi, as :func:`_hqr`; a 4x4
    first takes one sweep with :func:`_quartic_shifts` (unless it already splits)."""
    n = h.shape[0]
    if n != 4 or not POLY_SHIFTS:
        return _hqr(h, wr, wi, c, True)
    if _deflation_row(h, 0, 3, _SAFMIN * (n / _EPS)) > 0:
        return _hqr(h, wr, wi, c, True)
    rt1r, rt1i, rt2r, rt2i = _quartic_shifts(h, c)
    m, v0, v1, v2 = _start(h, 0, 3, rt1r, rt1i, rt2r, rt2i)
    _sweep4(h, m, v0, v1, v2)
    return _hqr(h, wr, wi, c, False)


SCALAR = ("_load_scaled", "_norm2", "_hessenberg", "_deflation_row", "_shifts", "_charpoly",
          "_polynomial_shifts", "_start", "_sweep", "_sqrt_abs_product", "_lanv2", "_hqr", "_cubic_max_root",
          "_quartic_shifts", "_eig_hessenberg", "_solve_one", "_sweep4", "_hessenberg4")
