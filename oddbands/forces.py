r"""The forces on the particles of a finite sample: the pair law and its linearisation.

Forces (``conventions`` item 2, never restated here). With displacements
:math:`\mathbf u_p` of the particles of a :class:`~oddbands.geometry.Sample` and positions
:math:`\mathbf x_p = \mathbf r_p + \mathbf u_p`, a spring from particle :math:`t` to
:math:`h` has separation :math:`\Delta\mathbf x = \mathbf x_h - \mathbf x_t` wrapped to its
minimum image along the periodic directions, and

* the **nonlinear** law puts :math:`\mathbf F(\Delta\mathbf x)` =
  ``conventions.bond_force(Δx, k, ko, ℓ)`` on :math:`h` and :math:`-\mathbf F` on
  :math:`t` (:func:`nonlinear_forces`, :func:`force_law`);
* the **linear** law is its Jacobian at rest, :math:`\mathbf F = -D\mathbf u` with the
  sparse :math:`2N\times 2N` matrix :math:`D` assembled from ``conventions.bond_stiffness``
  (:func:`force_matrix`). Index :math:`2p + i`, as in D(q).

These are the vectorised numpy references; the compiled kernels that steppers call are in
:mod:`oddbands.evaluator.realspace` and are tested against them.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sps

from . import conventions
from .geometry import Sample, check_displacement
from .numeric import ParameterError, check_parameters

__all__ = ["LAWS", "scalar_parameters", "spring_constants", "bond_constants", "force_matrix", "stiffness_matrix",
           "nonlinear_forces", "force_law", "law_of", "check_law"]

#: Laws of :func:`force_law`.
LAWS = ("linear", "nonlinear")


def scalar_parameters(sample: Sample, params: dict) -> dict:
    """Validated scalar spring constants ``{name: float}`` of the sample's lattice.

    The one validation of a finite-sample computation; everything after it takes the
    returned dict (or :func:`spring_constants` of it) and does not check again.

    Raises
    ------
    ParameterError
        Unknown, missing or non-finite parameters, or non-scalar values.
    """
    values = check_parameters(sample.lattice, params)
    for p, v in values.items():
        if v.ndim:
            raise ParameterError(f"parameter {p} must be a scalar for a finite sample, got shape {v.shape}")
    return {p: float(v) for p, v in values.items()}


def spring_constants(sample: Sample, values: dict):
    """Per-spring ``(k, ko)`` float arrays of shape (B,) from validated :func:`scalar_parameters`."""
    fam = sample.lattice.families
    k = np.array([values[name] for name in fam])
    ko = np.array([values[fam[name]] for name in fam])
    return k[sample.family], ko[sample.family]


def bond_constants(sample: Sample, params: dict):
    """Per-spring ``(k, ko)`` float arrays of shape (B,) from scalar parameters (validated).

    Raises
    ------
    ParameterError
        Unknown, missing or non-finite parameters, or non-scalar values.
    """
    return spring_constants(sample, scalar_parameters(sample, params))


def force_matrix(sample: Sample, **params) -> sps.csr_array:
    r"""Sparse :math:`D` of the linearised law, :math:`\mathbf F = -D\mathbf u` (shape (2N, 2N)).

    Each spring adds its ``conventions.bond_stiffness`` :math:`K` to the blocks
    :math:`D^{hh}` and :math:`D^{tt}` and :math:`-K` to :math:`D^{ht}` and :math:`D^{th}`
    (force on the head :math:`-K(\mathbf u_h - \mathbf u_t)`, on the tail the opposite).
    Not symmetric when any :math:`k^o \neq 0`.
    """
    return stiffness_matrix(sample, *bond_constants(sample, params))


def stiffness_matrix(sample: Sample, k, ko) -> sps.csr_array:
    """:func:`force_matrix` from per-spring constants ``k, ko`` (B,) already validated."""
    K = conventions.bond_stiffness(np.asarray(sample.rest), k, ko)  # (B, 2, 2)
    t, h = np.asarray(sample.tail), np.asarray(sample.head)
    rows, cols, vals = [], [], []
    for a, b, sign in ((h, h, 1.0), (t, t, 1.0), (h, t, -1.0), (t, h, -1.0)):
        for i in range(2):
            for j in range(2):
                rows.append(2 * a + i)
                cols.append(2 * b + j)
                vals.append(sign * K[:, i, j])
    n = sample.dim
    D = sps.coo_array((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    return D.tocsr()


class _NonlinearForce:
    """Vectorised nonlinear forces: gather, wrap, ``conventions.bond_force``, scatter.

    No Python loop over particles or springs: the gather is ``np.take`` on the two
    ends, the minimum image rounds fractional box coordinates, and the scatter is one
    sparse incidence product (``+1`` at the head, ``-1`` at the tail).
    """

    def __init__(self, sample, k, ko):
        self.r0 = np.asarray(sample.positions, float)
        self.tail = np.asarray(sample.tail)
        self.head = np.asarray(sample.head)
        self.k, self.ko = k, ko
        self.rest = np.asarray(sample.rest, float)
        self.length = np.hypot(sample.rest[:, 0], sample.rest[:, 1])
        # frac = Δx @ W (zero columns along open directions), Δx -= round(frac) @ L
        W = sample.reciprocal.T / (2 * np.pi)
        W[:, ~np.array(sample.periodic)] = 0.0
        self.W = W
        self.L = np.asarray(sample.box, float)
        self.wrap = any(sample.periodic)
        B, N = len(self.tail), sample.n_particles
        data = np.concatenate([np.ones(B), -np.ones(B)])
        self.incidence = sps.csr_array(
            (data, (np.concatenate([self.head, self.tail]), np.concatenate([np.arange(B)] * 2))), shape=(N, B))

    def images_ok(self, u, d):
        """Whether every minimum image is the spring itself: wrapped Δx = d + u_h - u_t.

        ``u`` are unwrapped displacements, so ``d + u_h - u_t`` is the separation followed
        continuously from rest; the minimum image picks another copy once a spring spans
        half the box (a sample too small for its displacements).
        """
        if not self.wrap:
            return True
        x = self.r0 + u
        dx = np.take(x, self.head, axis=0) - np.take(x, self.tail, axis=0)
        dx -= np.round(dx @ self.W) @ self.L
        true = d + np.take(u, self.head, axis=0) - np.take(u, self.tail, axis=0)
        return bool(np.abs(dx - true).max() <= 1e-9 * np.abs(self.L).max())

    def __call__(self, u):
        """Forces (N, 2) at displacements ``u`` (N, 2)."""
        x = self.r0 + u
        dx = np.take(x, self.head, axis=0) - np.take(x, self.tail, axis=0)
        if self.wrap:
            dx -= np.round(dx @ self.W) @ self.L
        with np.errstate(divide="ignore", invalid="ignore"):
            # two particles on top of each other give NaN forces, which a run reports as
            # a blow-up, rather than a warning per step
            fb = conventions.bond_force(dx, self.k, self.ko, self.length)
        return self.incidence @ fb


def nonlinear_forces(sample: Sample, u, **params) -> np.ndarray:
    r"""Forces (N, 2) of the nonlinear law (SI Eq. ``Force``) at displacements ``u`` (N, 2).

    :math:`\mathbf F_p = \sum_{b:\,h(b)=p}\mathbf F(\Delta\mathbf x_b) - \sum_{b:\,t(b)=p}
    \mathbf F(\Delta\mathbf x_b)`, :math:`\Delta\mathbf x_b` the minimum-image separation.
    """
    u = check_displacement(sample, u)
    k, ko = bond_constants(sample, params)
    return _NonlinearForce(sample, k, ko)(u)


def force_law(sample: Sample, law: str = "nonlinear", **params):
    r"""A fast force function ``F(u_flat) -> F_flat`` (both shape (2N,)) for a stepper.

    ``law="linear"`` is :math:`-D\mathbf u` with :func:`force_matrix` (attribute
    ``matrix``); ``"nonlinear"`` the full pair law of :func:`nonlinear_forces`, with an
    attribute ``images_ok(u_flat)`` that tells whether every minimum image is still the
    spring itself (false once a spring spans half a periodic box). Parameters are
    validated once, here.
    """
    check_law(law)
    return law_of(sample, law, *bond_constants(sample, params))


def check_law(law):
    """A ValueError naming the choices unless ``law`` is one of ``LAWS``."""
    if law not in LAWS:
        raise ValueError(f"unknown law {law!r}; choose one of {LAWS}")


def law_of(sample: Sample, law: str, k, ko):
    """:func:`force_law` from per-spring constants ``k, ko`` (B,) already validated."""
    if law == "linear":
        D = stiffness_matrix(sample, k, ko)

        def linear(u_flat):
            return -(D @ u_flat)

        linear.matrix = D
        return linear
    f = _NonlinearForce(sample, k, ko)
    N = sample.n_particles

    def nonlinear(u_flat):
        return f(u_flat.reshape(N, 2)).reshape(-1)

    nonlinear.images_ok = lambda u_flat: f.images_ok(u_flat.reshape(N, 2), f.rest)
    nonlinear.springs = f  # arrays of the compiled bond loop (oddbands.evaluator.realspace)
    return nonlinear
