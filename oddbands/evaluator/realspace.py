r"""Compiled real-space right-hand sides of finite samples: the sparse D product and the bond loop.

The numeric seam for samples (:mod:`oddbands.geometry`, :mod:`oddbands.forces`): every
stepper evaluates the forces of a sample through these kernels. The first-order system is

* overdamped, :math:`\dot{\mathbf u} = s\,(\mathbf F(\mathbf u) + \mathbf f)`, :math:`s` =
  free mask / γ;
* inertial, :math:`\dot{\mathbf u} = \mathbf v\,s_0`, :math:`\dot{\mathbf v} = (\mathbf F +
  \mathbf f - \gamma\mathbf v)\,s_m`, :math:`s_m` = free mask / m;

and :math:`\mathbf F` is

* the linear law: one CSR product :math:`A\mathbf u + \mathbf b` with drag and clamps folded
  into A (one pass over the non-zeros, no temporaries);
* the nonlinear law: three passes over the springs (gather, pair force in SIMD lanes,
  scatter; see :func:`_forces`, also for the minimum image). The pair force is ``conventions.bond_force``
  written per spring, with the Levi-Civita entries *passed in* from
  ``conventions.EPSILON`` (nothing restated); tests pin it to the vectorised reference of
  :mod:`oddbands.forces`.

:func:`system_args` packs a sample's arrays into the plain tuple the kernels take (it prints
what it was built from: :func:`describe`); :func:`system` evaluates it. Every kernel has
``cache=True``: compiled once per machine, not per process.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sps

from .. import conventions

try:
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "LINEAR", "NONLINEAR", "system_args", "system", "describe", "linear_rhs",
           "nonlinear_rhs", "images_ok", "evaluator", "overdamped_kernel"]

#: law codes of the kernels
LINEAR, NONLINEAR = 0, 1


def jit(fn=None, *, error_model="python"):
    """``numba.njit(cache=True)`` when numba is installed, else the Python function itself.

    ``error_model="numpy"`` (IEEE division: x/0 is ±inf or nan, no ZeroDivisionError
    branch) is what lets LLVM put a loop with a division into SIMD lanes; it changes no
    finite result (no fastmath, no reassociation: the lanes round as the scalar loop).
    """
    if fn is None:
        return lambda f: jit(f, error_model=error_model)
    return numba.njit(cache=True, fastmath=False, error_model=error_model)(fn) if HAVE_NUMBA else fn


@jit
def _linear_rhs(indptr, indices, data, b, y, out):
    for i in range(out.shape[0]):
        acc = b[i]
        for j in range(indptr[i], indptr[i + 1]):
            acc += data[j] * y[indices[j]]
        out[i] = acc


@jit(error_model="numpy")
def _forces(tail, head, k, ko, rest, E, u, f):
    """Pair forces of the nonlinear law summed per particle: f (2N) from u (2N).

    The separation is followed continuously from rest, Δx = d + u_h - u_t: that is the
    minimum image for as long as every spring's minimum image is the spring itself, which
    the integrators check (and stop when it fails), so no wrapping is needed here and no
    absolute positions enter (no cancellation against the box size either).

    Three passes, not one loop: the gather of Δx and the scatter of the forces index u and
    f through the spring ends (scalar), but the pair force between them (a square root and
    a division per spring, most of the arithmetic) runs over contiguous arrays in SIMD
    lanes (IEEE division, see :func:`jit`). Same operations in the same order per spring
    and the same scatter order as the one-loop form: bit for bit its result, twice as fast.
    Coinciding ends (r = 0) give a non-finite force, which the integrators report as a
    blow-up.
    """
    n_s = tail.shape[0]
    dx = np.empty(n_s)
    dy = np.empty(n_s)
    for s in range(n_s):
        t, h = tail[s], head[s]
        dx[s] = rest[s, 0] + (u[2 * h] - u[2 * t])
        dy[s] = rest[s, 1] + (u[2 * h + 1] - u[2 * t + 1])
    e00, e01, e10, e11 = E[0, 0], E[0, 1], E[1, 0], E[1, 1]
    for s in range(n_s):
        x, y = dx[s], dy[s]
        r = np.sqrt(x * x + y * y)
        stretch = (r - rest[s, 2]) / r
        dx[s] = -(k[s] * x + ko[s] * (e00 * x + e01 * y)) * stretch
        dy[s] = -(k[s] * y + ko[s] * (e10 * x + e11 * y)) * stretch
    for i in range(f.shape[0]):
        f[i] = 0.0
    for s in range(n_s):
        t, h = tail[s], head[s]
        fx, fy = dx[s], dy[s]
        f[2 * h] += fx
        f[2 * h + 1] += fy
        f[2 * t] -= fx
        f[2 * t + 1] -= fy


@jit(error_model="numpy")
def _nonlinear_rhs(tail, head, k, ko, rest, E, scale, fext, y, out):
    _forces(tail, head, k, ko, rest, E, y, out)
    for i in range(out.shape[0]):
        out[i] = (out[i] + fext[i]) * scale[i]


@jit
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


@jit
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


linear_rhs = _linear_rhs
nonlinear_rhs = _nonlinear_rhs
images_ok = _images_ok
system = _system


def system_args(law, matrix, springs, n, gamma, mass, fext, free):
    """The plain tuple ``(law, lin, non, inertial, n_u, gamma, scale_v)`` that :func:`system` takes.

    Parameters
    ----------
    law : {"linear", "nonlinear"}
    matrix : scipy.sparse array (n, n) or None
        D of the linear law (:func:`oddbands.forces.force_matrix`).
    springs : oddbands.forces.Springs or None
        The spring arrays of the nonlinear law.
    n : int
        Degrees of freedom of u, 2N.
    gamma, mass : float, float or None
    fext, free : numpy.ndarray, shape (n,)
        Constant external force and free mask (0 on clamped degrees of freedom).

    Returns
    -------
    tuple
        Linear: ``lin = (indptr, indices, data, b)`` of A with g = A u + b (drag and clamps
        folded in when overdamped; A = -D, b = f when inertial). Nonlinear: ``non`` holds
        the spring arrays (ends, constants, rest vectors and lengths),
        ``conventions.EPSILON``, the scale and f.
    """
    empty_i, empty_f = np.zeros(1, np.int64), np.zeros(1)
    inertial = mass is not None
    scale = free / gamma if not inertial else free.astype(float)
    scale_v = free / mass if inertial else empty_f
    if law == "linear":
        D = sps.csr_array(matrix)
        # row scaling folded into the data (sps.diags(scale) @ D costs a sparse product)
        data = -D.data if inertial else -D.data * np.repeat(scale, np.diff(D.indptr))
        A = sps.csr_array((data, D.indices.copy(), D.indptr.copy()), shape=D.shape)
        A.sort_indices()
        b = fext.astype(float) if inertial else scale * fext
        lin = (A.indptr.astype(np.int64), A.indices.astype(np.int64), A.data.astype(float), b)
        non = (empty_i, empty_i, empty_f, empty_f, np.zeros((1, 3)), np.zeros((2, 2)), scale, fext.astype(float))
        code = LINEAR
    else:
        f = springs
        lin = (np.zeros(2, np.int64), empty_i, empty_f, empty_f)
        rest = np.column_stack([np.asarray(f.rest, float), f.length])  # d_x, d_y, |d| per spring
        non = (f.tail.astype(np.int64), f.head.astype(np.int64), np.asarray(f.k, float), np.asarray(f.ko, float),
               rest, conventions.EPSILON.astype(float), scale, fext.astype(float))
        code = NONLINEAR
    return code, lin, non, inertial, n, float(gamma), scale_v


def overdamped_kernel(args):
    """(kernel, arguments) with ``kernel(*arguments, y, out)`` = ``system(*args, y, out)`` for an
    overdamped tuple (the branch :func:`system` would take), or (system, args) if inertial.

    For Python loops calling g per stage (the ETD routes): numba's dispatch unboxes every array of
    its arguments, and the law branch's unused tuple costs ~2 µs per call on Movie 2 (measured
    against the direct kernel); the result is the same call, bit for bit.
    """
    code, lin, non, inertial = args[:4]
    if inertial:
        return _system, args
    return (_linear_rhs, lin) if code == LINEAR else (_nonlinear_rhs, non)


def describe(args):
    """What a :func:`system_args` tuple was built from, as a short dict (for messages and attrs)."""
    code, lin, non, inertial, n, gamma, _ = args
    out = {"law": "linear" if code == LINEAR else "nonlinear", "dof": int(n), "gamma": gamma,
           "inertial": bool(inertial), "kernel": "compiled" if HAVE_NUMBA else "python"}
    if code == LINEAR:
        out["nonzeros"] = int(len(lin[2]))
    else:
        out["springs"] = int(len(non[0]))
    return out


def evaluator(args):
    """``g(y) -> dy/dt`` (a new array) over the compiled :func:`system`, for fixed-step loops."""
    kernel, kargs = overdamped_kernel(args)  # the same call as system(*args, ...), one dispatch less

    def g(y):
        out = np.empty_like(y)
        kernel(*kargs, y, out)
        return out

    g.system_args = args
    return g
