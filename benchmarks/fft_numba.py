r"""Prototype (session 7, not used by the package): a compiled 2D FFT of a torus's cell grid in numba.

Run ``python -m benchmarks.fft_numba``: accuracy against ``numpy.fft`` on square, non-square and odd
grids, then the time of one forward / inverse transform of Movie 2's 30 x 30 state against scipy's
pocketfft called directly (what the ETDRK4 route uses). Why it exists: numba has no FFT, so the
route's step loop is Python between compiled kernels; a compiled FFT would let the whole loop be one
call. Measured (session 7, load 3-5, thread time, best of 5 x 2000): the transforms are correct to
~5e-16 relative, but slower than pocketfft: forward 13.3 µs against r2c 7.4 µs, inverse 13.7 µs
against c2r 8.2 µs (one 30-point pass batched over 30 rows 3.6 µs, the transposes ~4 µs). LLVM
vectorises the butterflies only when they index slices by the bare loop variable (numba's
negative-index wraparound on ``x[i0 + q]`` kept the first version scalar: 7.3 µs per pass); so a
compiled loop would gain the ~4 µs of Python per evaluation and lose more in the transforms.
See benchmarks/stepper_report.md, session 7.

The transform: the state (N2, N1, n_s, 2) viewed as complex, z = u_x + i u_y, gets one 2D DFT,
and both real fields' half-plane transforms follow, X_x(k) = (Z(k) + conj Z(-k))/2,
X_y(k) = (Z(k) - conj Z(-k))/2i (numpy's rfft2 layout); the inverse packs the pair back, each
wavevector written once by its owner, real parts only at self-conjugate k (a c2r's rule). Each 1D
pass is a self-sorting (Stockham) mixed-radix FFT, radices 4, 2, 3, 5, batched over the contiguous
axis (real and imaginary planes split); the second axis comes to the front by a transpose.
"""
from __future__ import annotations

import numpy as np

from oddbands.evaluator.realspace import jit

__all__ = ["fft_plan", "FFTPlan", "RADICES", "to_fourier", "to_real"]

#: the radices of the compiled passes (4 first: fewest passes)
RADICES = (4, 2, 3, 5)


def _factors(n):
    """n as a product of RADICES (4s first, then 2, 3, 5), or None if another prime divides it."""
    out = []
    for p in RADICES:
        while n % p == 0:
            out.append(p)
            n //= p
    return out if n == 1 else None


def _pass_tables(n):
    """(factors, twiddles) of one Stockham pass of length n: w_L^{j t} per stage (L the stage's length)."""
    fac = _factors(n)
    tw = []
    length = n
    for p in fac:
        m = length // p
        j, t = np.meshgrid(np.arange(m), np.arange(p), indexing="ij")
        tw.append(np.exp(-2j * np.pi * (j * t) / length).ravel())
        length = m
    tw = np.concatenate(tw) if tw else np.zeros(1, np.complex128)
    return np.array(fac, np.int64), np.ascontiguousarray(tw.real), np.ascontiguousarray(tw.imag)


class FFTPlan:
    """Tables of the compiled transforms of an (N2, N1, n_s) complex grid (see the module docstring)."""

    def __init__(self, n2, n1, ns):
        self.shape = (n2, n1, ns)
        self.f2, self.t2r, self.t2i = _pass_tables(n2)
        self.f1, self.t1r, self.t1i = _pass_tables(n1)
        self.work = np.empty((3, 2, n1 * n2 * ns))

    def args(self):
        """The plain tuple the compiled functions take."""
        n2, n1, ns = self.shape
        return (n2, n1, ns, self.f2, self.t2r, self.t2i, self.f1, self.t1r, self.t1i)


def fft_plan(n2, n1, ns):
    """An :class:`FFTPlan` for the grid, or None if a side has a prime factor other than 2, 3, 5."""
    if _factors(n2) is None or _factors(n1) is None:
        return None
    return FFTPlan(n2, n1, ns)


@jit
def _pass(work, ia, ib, n, B, fac, twr, twi, sign):
    """DFT of work[ia] viewed (n, B) along its first axis, rows ia and ib ping-pong buffers (ia is
    overwritten): returns the row holding the result. A row is (2, n B): real and imaginary planes
    (split, so the inner loops are plain float loops LLVM puts in SIMD lanes).

    The inner loops index slices by the bare loop variable (numba's negative-index wraparound on
    ``x[i0 + q]`` keeps LLVM from vectorising; on a slice's ``x[q]`` it is proven away).

    Stockham, decimation in frequency: a stage of radix p over length L = m p reads
    x[s(j + r m) + q], writes y[s(p j + t) + q] = w_L^{jt} sum_r ω_p^{rt} x[.] (q < s B contiguous).
    ``sign`` = -1 forward, +1 inverse (the twiddles conjugated; no scaling).
    """
    isrc, idst = ia, ib
    s = 1
    length = n
    off = 0
    h3 = 0.8660254037844386 * sign  # sin(2π/3), times the sign
    c51, c52 = 0.30901699437494745, -0.8090169943749475  # cos(2π/5), cos(4π/5)
    s51, s52 = 0.9510565162951535 * sign, 0.5877852522924731 * sign  # sin(2π/5), sin(4π/5)
    cs = -sign  # the twiddles are w = exp(-2πi jt/L): conjugated (imaginary part negated) for the inverse
    for p in fac:
        xr, xi, yr, yi = work[isrc, 0], work[isrc, 1], work[idst, 0], work[idst, 1]
        m = length // p
        sb = s * B
        st = sb * m  # distance between a butterfly's inputs
        for j in range(m):
            i0 = sb * j
            o0 = sb * p * j
            tw = off + p * j
            if p == 2:
                w1r, w1i = twr[tw + 1], cs * twi[tw + 1]
                x0r, x0i = xr[i0:i0 + sb], xi[i0:i0 + sb]
                x1r, x1i = xr[i0 + st:i0 + st + sb], xi[i0 + st:i0 + st + sb]
                y0r, y0i = yr[o0:o0 + sb], yi[o0:o0 + sb]
                y1r, y1i = yr[o0 + sb:o0 + sb + sb], yi[o0 + sb:o0 + sb + sb]
                for q in range(sb):
                    a0r, a0i, a1r, a1i = x0r[q], x0i[q], x1r[q], x1i[q]
                    y0r[q] = a0r + a1r
                    y0i[q] = a0i + a1i
                    dr, di = a0r - a1r, a0i - a1i
                    y1r[q] = dr * w1r - di * w1i
                    y1i[q] = dr * w1i + di * w1r
            elif p == 4:
                w1r, w1i = twr[tw + 1], cs * twi[tw + 1]
                w2r, w2i = twr[tw + 2], cs * twi[tw + 2]
                w3r, w3i = twr[tw + 3], cs * twi[tw + 3]
                x0r, x0i = xr[i0:i0 + sb], xi[i0:i0 + sb]
                x1r, x1i = xr[i0 + st:i0 + st + sb], xi[i0 + st:i0 + st + sb]
                x2r, x2i = xr[i0 + 2 * st:i0 + 2 * st + sb], xi[i0 + 2 * st:i0 + 2 * st + sb]
                x3r, x3i = xr[i0 + 3 * st:i0 + 3 * st + sb], xi[i0 + 3 * st:i0 + 3 * st + sb]
                y0r, y0i = yr[o0:o0 + sb], yi[o0:o0 + sb]
                y1r, y1i = yr[o0 + sb:o0 + sb + sb], yi[o0 + sb:o0 + sb + sb]
                y2r, y2i = yr[o0 + 2 * sb:o0 + 2 * sb + sb], yi[o0 + 2 * sb:o0 + 2 * sb + sb]
                y3r, y3i = yr[o0 + 3 * sb:o0 + 3 * sb + sb], yi[o0 + 3 * sb:o0 + 3 * sb + sb]
                for q in range(sb):
                    a0r, a0i, a1r, a1i = x0r[q], x0i[q], x1r[q], x1i[q]
                    a2r, a2i = x2r[q], x2i[q]
                    a3r, a3i = x3r[q], x3i[q]
                    e0r, e0i, e1r, e1i = a0r + a2r, a0i + a2i, a0r - a2r, a0i - a2i
                    f0r, f0i = a1r + a3r, a1i + a3i
                    f1r, f1i = -sign * (a1i - a3i), sign * (a1r - a3r)  # sign i (a1 - a3)
                    y0r[q] = e0r + f0r
                    y0i[q] = e0i + f0i
                    ur, ui = e1r + f1r, e1i + f1i
                    y1r[q] = ur * w1r - ui * w1i
                    y1i[q] = ur * w1i + ui * w1r
                    ur, ui = e0r - f0r, e0i - f0i
                    y2r[q] = ur * w2r - ui * w2i
                    y2i[q] = ur * w2i + ui * w2r
                    ur, ui = e1r - f1r, e1i - f1i
                    y3r[q] = ur * w3r - ui * w3i
                    y3i[q] = ur * w3i + ui * w3r
            elif p == 3:
                w1r, w1i = twr[tw + 1], cs * twi[tw + 1]
                w2r, w2i = twr[tw + 2], cs * twi[tw + 2]
                x0r, x0i = xr[i0:i0 + sb], xi[i0:i0 + sb]
                x1r, x1i = xr[i0 + st:i0 + st + sb], xi[i0 + st:i0 + st + sb]
                x2r, x2i = xr[i0 + 2 * st:i0 + 2 * st + sb], xi[i0 + 2 * st:i0 + 2 * st + sb]
                y0r, y0i = yr[o0:o0 + sb], yi[o0:o0 + sb]
                y1r, y1i = yr[o0 + sb:o0 + sb + sb], yi[o0 + sb:o0 + sb + sb]
                y2r, y2i = yr[o0 + 2 * sb:o0 + 2 * sb + sb], yi[o0 + 2 * sb:o0 + 2 * sb + sb]
                for q in range(sb):
                    a0r, a0i, a1r, a1i = x0r[q], x0i[q], x1r[q], x1i[q]
                    a2r, a2i = x2r[q], x2i[q]
                    t0r, t0i = a1r + a2r, a1i + a2i
                    t1r, t1i = a0r - 0.5 * t0r, a0i - 0.5 * t0i
                    rr, ri = -h3 * (a1i - a2i), h3 * (a1r - a2r)  # sign i sin(2π/3) (a1 - a2)
                    y0r[q] = a0r + t0r
                    y0i[q] = a0i + t0i
                    ur, ui = t1r + rr, t1i + ri
                    y1r[q] = ur * w1r - ui * w1i
                    y1i[q] = ur * w1i + ui * w1r
                    ur, ui = t1r - rr, t1i - ri
                    y2r[q] = ur * w2r - ui * w2i
                    y2i[q] = ur * w2i + ui * w2r
            else:  # p == 5
                w1r, w1i = twr[tw + 1], cs * twi[tw + 1]
                w2r, w2i = twr[tw + 2], cs * twi[tw + 2]
                w3r, w3i = twr[tw + 3], cs * twi[tw + 3]
                w4r, w4i = twr[tw + 4], cs * twi[tw + 4]
                x0r, x0i = xr[i0:i0 + sb], xi[i0:i0 + sb]
                x1r, x1i = xr[i0 + st:i0 + st + sb], xi[i0 + st:i0 + st + sb]
                x2r, x2i = xr[i0 + 2 * st:i0 + 2 * st + sb], xi[i0 + 2 * st:i0 + 2 * st + sb]
                x3r, x3i = xr[i0 + 3 * st:i0 + 3 * st + sb], xi[i0 + 3 * st:i0 + 3 * st + sb]
                x4r, x4i = xr[i0 + 4 * st:i0 + 4 * st + sb], xi[i0 + 4 * st:i0 + 4 * st + sb]
                y0r, y0i = yr[o0:o0 + sb], yi[o0:o0 + sb]
                y1r, y1i = yr[o0 + sb:o0 + sb + sb], yi[o0 + sb:o0 + sb + sb]
                y2r, y2i = yr[o0 + 2 * sb:o0 + 2 * sb + sb], yi[o0 + 2 * sb:o0 + 2 * sb + sb]
                y3r, y3i = yr[o0 + 3 * sb:o0 + 3 * sb + sb], yi[o0 + 3 * sb:o0 + 3 * sb + sb]
                y4r, y4i = yr[o0 + 4 * sb:o0 + 4 * sb + sb], yi[o0 + 4 * sb:o0 + 4 * sb + sb]
                for q in range(sb):
                    a0r, a0i, a1r, a1i = x0r[q], x0i[q], x1r[q], x1i[q]
                    a2r, a2i = x2r[q], x2i[q]
                    a3r, a3i = x3r[q], x3i[q]
                    a4r, a4i = x4r[q], x4i[q]
                    b1r, b1i, b2r, b2i = a1r + a4r, a1i + a4i, a2r + a3r, a2i + a3i
                    d1r, d1i, d2r, d2i = a1r - a4r, a1i - a4i, a2r - a3r, a2i - a3i
                    r1r, r1i = a0r + c51 * b1r + c52 * b2r, a0i + c51 * b1i + c52 * b2i
                    r2r, r2i = a0r + c52 * b1r + c51 * b2r, a0i + c52 * b1i + c51 * b2i
                    g1r, g1i = s51 * d1r + s52 * d2r, s51 * d1i + s52 * d2i  # the sign is in s51, s52
                    g2r, g2i = s52 * d1r - s51 * d2r, s52 * d1i - s51 * d2i
                    y0r[q] = a0r + b1r + b2r
                    y0i[q] = a0i + b1i + b2i
                    ur, ui = r1r - g1i, r1i + g1r  # r1 + i g1
                    y1r[q] = ur * w1r - ui * w1i
                    y1i[q] = ur * w1i + ui * w1r
                    ur, ui = r2r - g2i, r2i + g2r  # r2 + i g2
                    y2r[q] = ur * w2r - ui * w2i
                    y2i[q] = ur * w2i + ui * w2r
                    ur, ui = r2r + g2i, r2i - g2r  # r2 - i g2
                    y3r[q] = ur * w3r - ui * w3i
                    y3i[q] = ur * w3i + ui * w3r
                    ur, ui = r1r + g1i, r1i - g1r  # r1 - i g1
                    y4r[q] = ur * w4r - ui * w4i
                    y4i[q] = ur * w4i + ui * w4r
        off += m * p
        length = m
        s *= p
        isrc, idst = idst, isrc
    return isrc


@jit
def _fft2(work, n2, n1, ns, f2, t2r, t2i, f1, t1r, t1i, sign):
    """2D DFT over the two cell axes of work[0] (overwritten; work (3, 2, n) real/imaginary planes).
    Forward (sign -1): (N2, N1, n_s) -> (N1, N2, n_s); inverse (+1, unscaled): (N1, N2, n_s) ->
    (N2, N1, n_s). Returns the row of ``work`` holding the result."""
    if sign < 0:
        r = work[_pass(work, 0, 1, n2, n1 * ns, f2, t2r, t2i, sign)]
        na, nb = n2, n1
    else:
        r = work[_pass(work, 0, 1, n1, n2 * ns, f1, t1r, t1i, sign)]
        na, nb = n1, n2
    for c in range(2):  # transpose (na, nb, ns) -> (nb, na, ns) into row 2
        work[2, c].reshape((nb, na, ns))[:] = r[c].reshape((na, nb, ns)).transpose((1, 0, 2))
    if sign < 0:
        return _pass(work, 2, 0, n1, n2 * ns, f1, t1r, t1i, sign)
    return _pass(work, 2, 0, n2, n1 * ns, f2, t2r, t2i, sign)


@jit
def to_fourier(x, work, n2, n1, ns, f2, t2r, t2i, f1, t1r, t1i, out):
    """The real fields of x ((N2, N1, n_s, 2) flat, real) on the half plane: out (N2 (N1//2 + 1), 2 n_s).

    out[k2 (N1//2 + 1) + k1, 2 s + c] is the transform of component c of site s (numpy's rfft2 layout).
    """
    n = n2 * n1 * ns
    zr, zi = work[0, 0], work[0, 1]
    for i in range(n):
        zr[i] = x[2 * i]
        zi[i] = x[2 * i + 1]
    Z = work[_fft2(work, n2, n1, ns, f2, t2r, t2i, f1, t1r, t1i, -1)]  # (N1, N2, ns)
    Zr, Zi = Z[0], Z[1]
    h1 = n1 // 2 + 1
    for k2 in range(n2):
        m2 = (n2 - k2) % n2
        for k1 in range(h1):
            m1 = (n1 - k1) % n1
            for s in range(ns):
                p, q = (k1 * n2 + k2) * ns + s, (m1 * n2 + m2) * ns + s
                # X_x = (Z(k) + conj Z(-k)) / 2, X_y = (Z(k) - conj Z(-k)) / 2i
                out[k2 * h1 + k1, 2 * s] = complex(0.5 * (Zr[p] + Zr[q]), 0.5 * (Zi[p] - Zi[q]))
                out[k2 * h1 + k1, 2 * s + 1] = complex(0.5 * (Zi[p] + Zi[q]), -0.5 * (Zr[p] - Zr[q]))


@jit
def to_real(V, work, n2, n1, ns, f2, t2r, t2i, f1, t1r, t1i, x):
    """Inverse of :func:`to_fourier`: the half-plane transforms V (K, 2 n_s) -> the real fields x (flat).

    Each full-plane wavevector is written once from its owner in the half plane (k1 < N1/2, or on the
    self-conjugate columns k2 <= N2/2); at a self-conjugate k only the real parts count (a c2r's rule).
    """
    h1 = n1 // 2 + 1
    Zr, Zi = work[0, 0], work[0, 1]
    for k2 in range(n2):
        m2 = (n2 - k2) % n2
        for k1 in range(h1):
            m1 = (n1 - k1) % n1
            self_col = m1 == k1  # k1 = 0 or N1/2: -k is in the half plane too
            if self_col and k2 > m2:
                continue  # owned by its partner (k2 <-> N2 - k2 on a self-conjugate column)
            for s in range(ns):
                vx, vy = V[k2 * h1 + k1, 2 * s], V[k2 * h1 + k1, 2 * s + 1]
                vxr, vxi, vyr, vyi = vx.real, vx.imag, vy.real, vy.imag
                if self_col and k2 == m2:
                    vxi, vyi = 0.0, 0.0
                p, q = (k1 * n2 + k2) * ns + s, (m1 * n2 + m2) * ns + s
                Zr[p], Zi[p] = vxr - vyi, vxi + vyr  # vx + i vy
                Zr[q], Zi[q] = vxr + vyi, vyr - vxi  # conj(vx) + i conj(vy)
    r = work[_fft2(work, n2, n1, ns, f2, t2r, t2i, f1, t1r, t1i, 1)]
    c = 1.0 / (n1 * n2)
    for i in range(n2 * n1 * ns):
        x[2 * i] = r[0, i] * c
        x[2 * i + 1] = r[1, i] * c


def main():
    """Accuracy against numpy.fft, then timings against pocketfft (single thread)."""
    import time

    from scipy.fft._pocketfft import pypocketfft as pp

    rng = np.random.default_rng(0)
    for (n2, n1, ns) in [(30, 30, 1), (6, 10, 2), (5, 9, 1), (12, 8, 3), (25, 27, 1), (16, 32, 1)]:
        plan = fft_plan(n2, n1, ns)
        x = rng.standard_normal((n2, n1, ns, 2))
        K = n2 * (n1 // 2 + 1)
        out = np.empty((K, 2 * ns), np.complex128)
        to_fourier(x.ravel(), plan.work, *plan.args(), out)
        ref = np.fft.rfft2(x, axes=(0, 1)).reshape(K, 2 * ns)
        y = np.empty(x.size)
        to_real(ref.copy(), plan.work, *plan.args(), y)
        back = np.fft.irfft2(ref.reshape(n2, n1 // 2 + 1, ns, 2), s=(n2, n1), axes=(0, 1)).ravel()
        print(f"grid {(n2, n1, ns)}: forward {np.abs(out - ref).max() / np.abs(ref).max():.1e}, "
              f"inverse {np.abs(y - back).max() / np.abs(back).max():.1e} (relative, max)")
    plan = fft_plan(30, 30, 1)
    a, w = plan.args(), plan.work
    x = rng.standard_normal(1800)
    out, y = np.empty((480, 2), complex), np.empty(1800)
    x3, o1, o2 = x.reshape(30, 30, 2), np.empty((30, 16, 2), complex), np.empty((30, 30, 2))

    def best(fn, n=2000):
        b = np.inf
        for _ in range(5):
            t0 = time.thread_time()
            for _ in range(n):
                fn()
            b = min(b, (time.thread_time() - t0) / n)
        return b * 1e6

    print(f"30 x 30: compiled forward {best(lambda: to_fourier(x, w, *a, out)):.1f} us, "
          f"pocketfft r2c {best(lambda: pp.r2c(x3, (0, 1), True, 0, o1, 1)):.1f} us; "
          f"compiled inverse {best(lambda: to_real(out, w, *a, y)):.1f} us, "
          f"pocketfft c2r {best(lambda: pp.c2r(o1, (0, 1), 30, False, 2, o2, 1)):.1f} us")


if __name__ == "__main__":
    main()
