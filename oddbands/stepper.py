r"""Compiled right-hand sides and the tolerance-driven integrator of :func:`oddbands.run`.

Two right-hand sides of the same first-order system as :mod:`oddbands.dynamics`
(overdamped :math:`\dot{\mathbf u} = s\,(\mathbf F(\mathbf u) + \mathbf f)`, :math:`s` =
free mask / γ; or inertial :math:`\dot{\mathbf u} = \mathbf v\,s_0`,
:math:`\dot{\mathbf v} = (\mathbf F + \mathbf f - \gamma\mathbf v)\,s_m`):

* linear law: one CSR product :math:`A\mathbf u + \mathbf b` with drag and clamps folded
  into A (one pass over the non-zeros, no temporaries);
* nonlinear law: one loop over springs (gather, pair force, scatter; see :func:`_forces`
  for the minimum image). The
  pair force is ``conventions.bond_force`` written per spring, with the Levi-Civita
  entries *passed in* from ``conventions.EPSILON`` (nothing restated); tests pin it to
  the vectorised reference.

:func:`integrate_dopri5` is the Dormand–Prince 5(4) embedded pair (FSAL, the error of the
4th-order solution controls the step, local extrapolation), the whole loop compiled: per
step it costs six right-hand sides and nothing else. It stops on blow-up (largest
displacement above a threshold, or non-finite) and, for periodic nonlinear samples, when a
spring's minimum image stops being the spring itself.

Every function has ``cache=True``: compiled once per machine, not per process.
"""
from __future__ import annotations

import numpy as np

try:
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "linear_rhs", "nonlinear_rhs", "integrate_dopri5", "DOPRI5_TABLEAU"]

OK, BLOWUP, IMAGE, MAXSTEPS = 0, 1, 2, 3

#: Dormand & Prince (1980), RK5(4)7M: nodes c, matrix a, weights b (5th order) and
#: e = b - b* (b* the embedded 4th order weights).
DOPRI5_TABLEAU = {
    "c": (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0),
    "a": ((), (1 / 5,), (3 / 40, 9 / 40), (44 / 45, -56 / 15, 32 / 9),
          (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
          (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
          (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)),
    "b": (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0),
    "e": (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40),
}


def _jit(fn):
    return numba.njit(cache=True, fastmath=False)(fn) if HAVE_NUMBA else fn


@_jit
def _linear_rhs(indptr, indices, data, b, y, out):
    for i in range(out.shape[0]):
        acc = b[i]
        for j in range(indptr[i], indptr[i + 1]):
            acc += data[j] * y[indices[j]]
        out[i] = acc


@_jit
def _forces(tail, head, k, ko, rest, E, u, f):
    """Pair forces of the nonlinear law summed per particle: f (2N) from u (2N).

    The separation is followed continuously from rest, Δx = d + u_h - u_t: that is the
    minimum image for as long as every spring's minimum image is the spring itself, which
    the integrators check (and stop when it fails), so no wrapping is needed here and no
    absolute positions enter (no cancellation against the box size either).
    """
    for i in range(f.shape[0]):
        f[i] = 0.0
    for s in range(tail.shape[0]):
        t, h = tail[s], head[s]
        dx = rest[s, 0] + (u[2 * h] - u[2 * t])
        dy = rest[s, 1] + (u[2 * h + 1] - u[2 * t + 1])
        r = np.sqrt(dx * dx + dy * dy)
        stretch = (r - rest[s, 2]) / r
        sx = E[0, 0] * dx + E[0, 1] * dy
        sy = E[1, 0] * dx + E[1, 1] * dy
        fx = -(k[s] * dx + ko[s] * sx) * stretch
        fy = -(k[s] * dy + ko[s] * sy) * stretch
        f[2 * h] += fx
        f[2 * h + 1] += fy
        f[2 * t] -= fx
        f[2 * t + 1] -= fy


@_jit
def _nonlinear_rhs(tail, head, k, ko, rest, E, scale, fext, y, out):
    _forces(tail, head, k, ko, rest, E, y, out)
    for i in range(out.shape[0]):
        out[i] = (out[i] + fext[i]) * scale[i]


linear_rhs = _linear_rhs
nonlinear_rhs = _nonlinear_rhs


@_jit
def _images_ok(r0, tail, head, rest, W, L, u, tol):
    for s in range(tail.shape[0]):
        t, h = tail[s], head[s]
        dx = (r0[h, 0] + u[2 * h]) - (r0[t, 0] + u[2 * t])
        dy = (r0[h, 1] + u[2 * h + 1]) - (r0[t, 1] + u[2 * t + 1])
        n0 = np.rint(dx * W[0, 0] + dy * W[1, 0])
        n1 = np.rint(dx * W[0, 1] + dy * W[1, 1])
        dx -= n0 * L[0, 0] + n1 * L[1, 0]
        dy -= n0 * L[0, 1] + n1 * L[1, 1]
        tx = rest[s, 0] + u[2 * h] - u[2 * t]
        ty = rest[s, 1] + u[2 * h + 1] - u[2 * t + 1]
        if abs(dx - tx) > tol or abs(dy - ty) > tol:
            return False
    return True




@_jit
def _system(law, lin, non, inertial, n_u, gamma, scale_v, y, out):
    """Right-hand side of the full state y (u, or u and v) into out."""
    if not inertial:
        if law == 0:
            _linear_rhs(lin[0], lin[1], lin[2], lin[3], y, out)
        else:
            _nonlinear_rhs(non[0], non[1], non[2], non[3], non[4], non[5], non[6], non[7], y, out)
        return
    u = y[:n_u]
    v = y[n_u:]
    a = out[n_u:]
    if law == 0:
        _linear_rhs(lin[0], lin[1], lin[2], lin[3], u, a)  # A = -D, b = f (no drag, no mask)
    else:
        _forces(non[0], non[1], non[2], non[3], non[4], non[5], u, a)
        for i in range(n_u):
            a[i] += non[7][i]
    for i in range(n_u):
        out[i] = v[i] * non[6][i]
        a[i] = (a[i] - gamma * v[i]) * scale_v[i]


@_jit
def _dopri5(law, lin, non, inertial, gamma, scale_v, y0, n_u, t_out, rtol, atol, h0, threshold,
            check_images, img, max_steps, records):
    """Integrate to each time of t_out (t_out[0] = 0), writing records[j]. Returns
    (status, records written, steps accepted, steps rejected, rhs evaluations, t reached)."""
    c2, c3, c4, c5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
    a21 = 1 / 5
    a31, a32 = 3 / 40, 9 / 40
    a41, a42, a43 = 44 / 45, -56 / 15, 32 / 9
    a51, a52, a53, a54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
    a61, a62, a63, a64, a65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
    b1, b3, b4, b5, b6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
    e1, e3, e4, e5, e6, e7 = 71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40
    n = y0.shape[0]
    y = y0.copy()
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    k5 = np.empty(n)
    k6 = np.empty(n)
    k7 = np.empty(n)
    ys = np.empty(n)
    yn = np.empty(n)
    for i in range(n):
        records[0, i] = y[i]
    _system(law, lin, non, inertial, n_u, gamma, scale_v, y, k1)
    nfev = 1
    t = 0.0
    h = h0
    acc = 0
    rej = 0
    j = 1
    failed = False
    while j < t_out.shape[0]:
        if acc + rej >= max_steps:
            return MAXSTEPS, j, acc, rej, nfev, t
        target = t_out[j]
        last = False
        if t + h >= target * (1 - 1e-14) or t + 1.1 * h >= target:
            # land on the output time (a slightly longer step is fine; a sliver is not)
            hh = target - t
            last = True
        else:
            hh = h
        for i in range(n):
            ys[i] = y[i] + hh * a21 * k1[i]
        _system(law, lin, non, inertial, n_u, gamma, scale_v, ys, k2)
        for i in range(n):
            ys[i] = y[i] + hh * (a31 * k1[i] + a32 * k2[i])
        _system(law, lin, non, inertial, n_u, gamma, scale_v, ys, k3)
        for i in range(n):
            ys[i] = y[i] + hh * (a41 * k1[i] + a42 * k2[i] + a43 * k3[i])
        _system(law, lin, non, inertial, n_u, gamma, scale_v, ys, k4)
        for i in range(n):
            ys[i] = y[i] + hh * (a51 * k1[i] + a52 * k2[i] + a53 * k3[i] + a54 * k4[i])
        _system(law, lin, non, inertial, n_u, gamma, scale_v, ys, k5)
        for i in range(n):
            ys[i] = y[i] + hh * (a61 * k1[i] + a62 * k2[i] + a63 * k3[i] + a64 * k4[i] + a65 * k5[i])
        _system(law, lin, non, inertial, n_u, gamma, scale_v, ys, k6)
        for i in range(n):
            yn[i] = y[i] + hh * (b1 * k1[i] + b3 * k3[i] + b4 * k4[i] + b5 * k5[i] + b6 * k6[i])
        _system(law, lin, non, inertial, n_u, gamma, scale_v, yn, k7)
        nfev += 6
        err = 0.0
        for i in range(n):
            sc = atol + rtol * max(abs(y[i]), abs(yn[i]))
            d = hh * (e1 * k1[i] + e3 * k3[i] + e4 * k4[i] + e5 * k5[i] + e6 * k6[i] + e7 * k7[i]) / sc
            err += d * d
        err = np.sqrt(err / n)
        if not np.isfinite(err):
            err = 1e300
        if err <= 1.0:
            t = target if last else t + hh
            acc += 1
            amp = 0.0
            for i in range(n):
                y[i] = yn[i]
                k1[i] = k7[i]
            for i in range(n_u):
                amp = max(amp, abs(y[i]))
            fac = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** -0.2)
            if failed:
                fac = min(fac, 1.0)
            failed = False
            if not last:
                h = hh * fac
            else:
                h = max(h, hh) if fac >= 1.0 else min(h, hh * fac)
            if not amp <= threshold:
                for i in range(n):
                    records[j, i] = y[i]
                return BLOWUP, j + 1, acc, rej, nfev, t
            if check_images and not _images_ok(img[0], img[1], img[2], img[3], img[4], img[5], y, img[6][0]):
                return IMAGE, j, acc, rej, nfev, t
            if last:
                for i in range(n):
                    records[j, i] = y[i]
                j += 1
        else:
            rej += 1
            failed = True
            h = hh * max(0.2, 0.9 * err ** -0.2)
    return OK, j, acc, rej, nfev, t


integrate_dopri5 = _dopri5
