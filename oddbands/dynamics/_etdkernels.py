r"""Compiled kernels of the ETDRK4 route (:mod:`oddbands.dynamics.exponential`): φ-functions and stage glue.

* :func:`phi_blocks`: the coefficient blocks of an ETDRK4 step for every Bloch block,
  φ_0..φ_3 by a Taylor series of the scaled block and exact doublings (never a division
  by an eigenvalue: exact at λ = 0 and at exceptional points);
* :func:`_stage` (any m) and :func:`_stage2` (m = 2, unrolled): one stage's block products
  in Fourier space, between the transforms the Python step loop calls.
"""
from __future__ import annotations

import math

import numpy as np

from ..evaluator.realspace import jit

__all__ = ["phi_blocks", "TAYLOR_DEGREE", "SCALED_NORM"]

#: Taylor degree of the φ-functions of a block scaled to 1-norm <= SCALED_NORM
TAYLOR_DEGREE = 16
SCALED_NORM = 0.5

@jit
def _mm(A, B, C):
    """C = A @ B for small square complex blocks (no BLAS call per 2 x 2)."""
    m = A.shape[0]
    for i in range(m):
        for j in range(m):
            s = 0j
            for p in range(m):
                s += A[i, p] * B[p, j]
            C[i, j] = s


@jit
def _double(src, dst, W):
    """φ_0..φ_3 of 2z into dst (4, m, m) from those of z in src (may be dst itself).

    φ_k(2z) = 2^-k [φ0 φk + sum_{j=1..k} φj / (k - j)!]; highest k first, since it reads the lower ones.
    """
    m = src.shape[1]
    for k in range(3, -1, -1):
        _mm(src[0], src[k], W)
        c = 0.5 ** k
        for i in range(m):
            for q in range(m):
                acc = W[i, q]
                for j in range(1, k + 1):
                    acc += src[j, i, q] / _FACT[k - j]
                dst[k, i, q] = acc * c


@jit
def _phi_block(A, inv_fact, scaled, phi, pw, W):
    """φ_0..φ_3 of 2^l A into phi[l] (phi: (levels, 4, m, m)): Taylor of A/2^s, then doublings.

    ``inv_fact[j] = 1/j!`` for j <= degree + 3; pw (degree + 1, m, m) and W (m, m) are work.
    """
    m = A.shape[0]
    deg = pw.shape[0] - 1
    nrm = 0.0
    for j in range(m):
        c = 0.0
        for i in range(m):
            c += abs(A[i, j])
        nrm = max(nrm, c)
    s = 0
    while nrm > scaled:
        nrm *= 0.5
        s += 1
    f = 0.5 ** s
    pw[0, :, :] = 0.0
    for i in range(m):
        pw[0, i, i] = 1.0
    for i in range(m):
        for j in range(m):
            pw[1, i, j] = A[i, j] * f
    for j in range(2, deg + 1):
        _mm(pw[1], pw[j - 1], pw[j])
    P = phi[0]
    for p in range(4):  # φ_p(B) = sum_j B^j / (j + p)!, smallest terms first
        for i in range(m):
            for k in range(m):
                acc = 0j
                for j in range(deg, -1, -1):
                    acc += pw[j, i, k] * inv_fact[j + p]
                P[p, i, k] = acc
    for _ in range(s):
        _double(P, P, W)
    for lev in range(1, phi.shape[0]):
        _double(phi[lev - 1], phi[lev], W)


@jit
def _phi_all(blocks, h, inv_fact, deg, scaled, out):
    """The coefficient blocks of ETDRK4 steps h 2^i (i < len(out)) into out (sets, 6, K, m, m).

    Set i: e^{h_i L/2}, (h_i/2) φ1(h_i L/2), e^{h_i L}, h_i(φ1 - 3φ2 + 4φ3), h_i(2φ2 - 4φ3),
    h_i(4φ3 - φ2), the last four at h_i L; all from one chain of doublings from (h/2) L.
    """
    K, m = blocks.shape[0], blocks.shape[1]
    n_sets = out.shape[0]
    phi = np.empty((n_sets + 1, 4, m, m), np.complex128)
    pw = np.empty((deg + 1, m, m), np.complex128)
    W = np.empty((m, m), np.complex128)
    A = np.empty((m, m), np.complex128)
    for k in range(K):
        for i in range(m):
            for j in range(m):
                A[i, j] = blocks[k, i, j] * (0.5 * h)
        _phi_block(A, inv_fact, scaled, phi, pw, W)
        for l in range(n_sets):
            hl = h * 2.0 ** l
            lo, hi, o = phi[l], phi[l + 1], out[l]
            for i in range(m):
                for j in range(m):
                    o[0, k, i, j] = lo[0, i, j]
                    o[1, k, i, j] = (0.5 * hl) * lo[1, i, j]
                    o[2, k, i, j] = hi[0, i, j]
                    o[3, k, i, j] = hl * (hi[1, i, j] - 3.0 * hi[2, i, j] + 4.0 * hi[3, i, j])
                    o[4, k, i, j] = hl * (2.0 * hi[2, i, j] - 4.0 * hi[3, i, j])
                    o[5, k, i, j] = hl * (4.0 * hi[3, i, j] - hi[2, i, j])


_INV_FACT = np.array([1.0 / math.factorial(j) for j in range(TAYLOR_DEGREE + 4)])
_FACT = np.array([float(math.factorial(j)) for j in range(4)])


@jit
def _mm2(a, b):
    """2 x 2 product of row-major 4-tuples."""
    return (a[0] * b[0] + a[1] * b[2], a[0] * b[1] + a[1] * b[3],
            a[2] * b[0] + a[3] * b[2], a[2] * b[1] + a[3] * b[3])


@jit
def _phi_all2(blocks, h, inv_fact, deg, scaled, out):
    """:func:`_phi_all` for 2 x 2 blocks, the matrices as 4-tuples in registers (the generic
    loops over runtime m cost ~3x here); the same series, doublings and combinations."""
    K, n_sets = blocks.shape[0], out.shape[0]
    phi = np.empty((n_sets + 1, 4, 4), np.complex128)  # [level, φ_p, entry]
    pw = np.empty((deg + 1, 4), np.complex128)
    for k in range(K):
        c = 0.5 * h
        a = (blocks[k, 0, 0] * c, blocks[k, 0, 1] * c, blocks[k, 1, 0] * c, blocks[k, 1, 1] * c)
        nrm = max(abs(a[0]) + abs(a[2]), abs(a[1]) + abs(a[3]))
        s = 0
        while nrm > scaled:
            nrm *= 0.5
            s += 1
        f = 0.5 ** s
        b = (a[0] * f, a[1] * f, a[2] * f, a[3] * f)
        p = (1.0 + 0j, 0j, 0j, 1.0 + 0j)
        for j in range(deg + 1):
            for e in range(4):
                pw[j, e] = p[e]
            p = _mm2(b, p)
        for q in range(4):  # φ_q(B) = sum_j B^j / (j + q)!, smallest terms first
            for e in range(4):
                acc = 0j
                for j in range(deg, -1, -1):
                    acc += pw[j, e] * inv_fact[j + q]
                phi[0, q, e] = acc
        for d in range(s + n_sets):
            src = 0 if d < s else d - s
            dst = 0 if d < s else d - s + 1
            t0 = (phi[src, 0, 0], phi[src, 0, 1], phi[src, 0, 2], phi[src, 0, 3])
            for kk in range(3, -1, -1):  # highest first: it reads the lower ones (when src is dst)
                w = _mm2(t0, (phi[src, kk, 0], phi[src, kk, 1], phi[src, kk, 2], phi[src, kk, 3]))
                cc = 0.5 ** kk
                for e in range(4):
                    acc = w[e]
                    for j in range(1, kk + 1):
                        acc += phi[src, j, e] / _FACT[kk - j]
                    phi[dst, kk, e] = acc * cc
        for l in range(n_sets):
            hl = h * 2.0 ** l
            for e in range(4):
                i, j = e // 2, e % 2
                lo1, hi0 = phi[l, 1, e], phi[l + 1, 0, e]
                hi1, hi2, hi3 = phi[l + 1, 1, e], phi[l + 1, 2, e], phi[l + 1, 3, e]
                out[l, 0, k, i, j] = phi[l, 0, e]
                out[l, 1, k, i, j] = (0.5 * hl) * lo1
                out[l, 2, k, i, j] = hi0
                out[l, 3, k, i, j] = hl * (hi1 - 3.0 * hi2 + 4.0 * hi3)
                out[l, 4, k, i, j] = hl * (2.0 * hi2 - 4.0 * hi3)
                out[l, 5, k, i, j] = hl * (4.0 * hi3 - hi2)


def phi_blocks(blocks, h, sets=1, generic=False):
    """The six coefficient blocks of ETDRK4 steps h, 2h, ... (``sets`` of them), shape (sets, 6, K, m, m).

    With ``sets=1`` the single set, shape (6, K, m, m). 2 x 2 blocks take the unrolled kernel
    unless ``generic`` (the tests compare the two).
    """
    out = np.empty((sets, 6) + blocks.shape, np.complex128)
    kernel = _phi_all2 if blocks.shape[1] == 2 and not generic else _phi_all
    kernel(blocks, float(h), _INV_FACT, TAYLOR_DEGREE, SCALED_NORM, out)
    return out[0] if sets == 1 else out


#: rows of the stepper's work array W (K, m) each
_NU, _NA, _NB, _EU, _A, _B, _C, _U, _G = range(9)


@jit
def _nonlinear_part(W, Lh, X, n, k):
    """n = G[k] - L̂[k] X[k]: the remainder N at one block (G = W[_G])."""
    m = n.shape[0]
    for a in range(m):
        s = W[_G, k, a]
        for b in range(m):
            s -= Lh[k, a, b] * X[k, b]
        n[a] = s


@jit
def _stage(which, W, Lh, P):
    """One stage's Fourier-space glue, block by block: N = G - L̂X, then the next stage's state.

    ``W`` holds (Nu, Na, Nb, EU, A, B, C, U, G), G the transform of g at the stage's state X;
    ``P`` the six coefficient blocks (E2, Q, E, F1, F2, F3) of :func:`phi_blocks`.

    which = 0: X = U, Nu = N, EU = E2 U, A = EU + Q Nu
            1: X = A, Na = N, B = EU + Q Na
            2: X = B, Nb = N, C = E2 A + Q (2 Nb - Nu)
            3: X = C, U = E U + F1 Nu + F2 (Na + Nb) + F3 N   (the step's result, over U)

    One loop per stage (the branch outside the block loop), each block's sums finished
    before it is written (stage 3 writes over the U it reads).
    """
    K, m = W.shape[1], W.shape[2]
    n = np.empty(m, np.complex128)
    r = np.empty(m, np.complex128)
    X = W[_U] if which == 0 else W[_A + which - 1]
    if which == 0:
        for k in range(K):
            _nonlinear_part(W, Lh, X, n, k)
            for a in range(m):
                e = 0j
                s = 0j
                for b in range(m):
                    e += P[0, k, a, b] * X[k, b]
                    s += P[1, k, a, b] * n[b]
                W[_EU, k, a] = e
                W[_A, k, a] = e + s
                W[_NU, k, a] = n[a]
    elif which == 1:
        for k in range(K):
            _nonlinear_part(W, Lh, X, n, k)
            for a in range(m):
                s = W[_EU, k, a]
                for b in range(m):
                    s += P[1, k, a, b] * n[b]
                W[_B, k, a] = s
                W[_NA, k, a] = n[a]
    elif which == 2:
        for k in range(K):
            _nonlinear_part(W, Lh, X, n, k)
            for a in range(m):
                s = 0j
                for b in range(m):
                    s += P[0, k, a, b] * W[_A, k, b] + P[1, k, a, b] * (2.0 * n[b] - W[_NU, k, b])
                W[_C, k, a] = s
                W[_NB, k, a] = n[a]
    else:
        for k in range(K):
            _nonlinear_part(W, Lh, X, n, k)
            for a in range(m):
                s = 0j
                for b in range(m):
                    s += (P[2, k, a, b] * W[_U, k, b] + P[3, k, a, b] * W[_NU, k, b]
                          + P[4, k, a, b] * (W[_NA, k, b] + W[_NB, k, b]) + P[5, k, a, b] * n[b])
                r[a] = s
            for a in range(m):
                W[_U, k, a] = r[a]


@jit
def _mv2(P, j, k, x0, x1):
    """(P[j, k] @ (x0, x1)) for a 2 x 2 block: its two components."""
    return P[j, k, 0, 0] * x0 + P[j, k, 0, 1] * x1, P[j, k, 1, 0] * x0 + P[j, k, 1, 1] * x1


@jit
def _stage2(which, W, Lh, P):
    """:func:`_stage` for m = 2 (one site per cell), unrolled: the same sums in the same order.

    The generic loops keep N and the sums in memory (W aliases every operand), 3x slower here.
    """
    K = W.shape[1]
    X = W[_U] if which == 0 else W[_A + which - 1]
    for k in range(K):
        x0, x1 = X[k, 0], X[k, 1]
        n0 = W[_G, k, 0] - Lh[k, 0, 0] * x0 - Lh[k, 0, 1] * x1
        n1 = W[_G, k, 1] - Lh[k, 1, 0] * x0 - Lh[k, 1, 1] * x1
        if which == 0:
            e0, e1 = _mv2(P, 0, k, x0, x1)
            q0, q1 = _mv2(P, 1, k, n0, n1)
            W[_EU, k, 0], W[_EU, k, 1] = e0, e1
            W[_A, k, 0], W[_A, k, 1] = e0 + q0, e1 + q1
            W[_NU, k, 0], W[_NU, k, 1] = n0, n1
        elif which == 1:
            q0, q1 = _mv2(P, 1, k, n0, n1)
            W[_B, k, 0], W[_B, k, 1] = W[_EU, k, 0] + q0, W[_EU, k, 1] + q1
            W[_NA, k, 0], W[_NA, k, 1] = n0, n1
        elif which == 2:
            e0, e1 = _mv2(P, 0, k, W[_A, k, 0], W[_A, k, 1])
            q0, q1 = _mv2(P, 1, k, 2.0 * n0 - W[_NU, k, 0], 2.0 * n1 - W[_NU, k, 1])
            W[_C, k, 0], W[_C, k, 1] = e0 + q0, e1 + q1
            W[_NB, k, 0], W[_NB, k, 1] = n0, n1
        else:
            e0, e1 = _mv2(P, 2, k, W[_U, k, 0], W[_U, k, 1])
            f0, f1 = _mv2(P, 3, k, W[_NU, k, 0], W[_NU, k, 1])
            g0, g1 = _mv2(P, 4, k, W[_NA, k, 0] + W[_NB, k, 0], W[_NA, k, 1] + W[_NB, k, 1])
            h0, h1 = _mv2(P, 5, k, n0, n1)
            W[_U, k, 0], W[_U, k, 1] = e0 + f0 + g0 + h0, e1 + f1 + g1 + h1
