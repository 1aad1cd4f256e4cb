r"""Work done on a lattice driven quasi-statically around a closed affine strain cycle.

A periodic cell is deformed by a deformation gradient :math:`F(s)` (``x -> F x``,
:math:`F_{ij} = \delta_{ij} + u_{ji}` with :math:`u_{mn} = \partial_m u_n`) along a
closed path, :math:`F(0) = F(1)`. At every point of the path the internal (non-affine)
positions of a multi-site cell are relaxed to *force balance* (odd springs have no energy
to minimise), with the full nonlinear force law (``conventions.bond_force``). The work
done on the lattice per unit reference area is (``conventions``, item 9)

.. math:: w = -\frac1{V_0}\oint\sum_b \mathbf f_b\cdot d\mathbf d_b
          = \oint P_{ij}\,dF_{ij},\qquad P_{ij} = -\frac1{V_0}\sum_b f_{b,i}\,d^0_{b,j},

the sum over the bonds of one cell, :math:`\mathbf f_b` the force on the head of bond
:math:`b`, :math:`\mathbf d^0_b` its reference vector. The non-affine part of
:math:`d\mathbf d_b` does no work because every site is in force balance, which leaves
the first Piola stress :math:`P` contracted with :math:`dF`. To linear order
:math:`P_{ij}\,dF_{ij} = \sigma_{ij}\,du_{ij}` (item 8), so :math:`w` tends to the
continuum prediction :func:`oddbands.continuum.work` with the Cauchy–Born stiffness; the
difference is of third order in the cycle's amplitude.
"""
from __future__ import annotations

import numpy as np
import sympy as sp
import xarray as xr

from . import conventions
from . import continuum as cont
from .lattice import Lattice
from .numeric import ParameterError, check_parameters

__all__ = ["work_cycle", "dilation_rotation_cycle", "shear_cycle", "RelaxationError"]


class RelaxationError(RuntimeError):
    """The internal positions of the cell found no force balance at a point of the path."""


def _bonds(lattice, values):
    tail = np.array([lattice.site_index(b.tail) for b in lattice.bonds])
    head = np.array([lattice.site_index(b.head) for b in lattice.bonds])
    cell = np.array([b.cell for b in lattice.bonds], dtype=float)
    k = np.array([values[b.k] for b in lattice.bonds])
    ko = np.array([values[b.ko] for b in lattice.bonds])
    A0 = lattice.float_vectors()
    tau0 = lattice.float_positions()
    d0 = tau0[head] + cell @ A0 - tau0[tail]
    return tail, head, cell, k, ko, d0, np.linalg.norm(d0, axis=1), A0, tau0


class _Cell:
    """One periodic cell under an affine F: bond forces and the internal relaxation."""

    def __init__(self, lattice, values):
        (self.tail, self.head, self.cell, self.k, self.ko, self.d0, self.rest,
         self.A0, self.tau0) = _bonds(lattice, values)
        self.n = lattice.n_sites
        self.V0 = abs(float(np.linalg.det(self.A0)))
        self.scale = max(float(np.max(np.abs(np.concatenate([self.k, self.ko])))), 1e-300)

    def forces(self, F, w):
        # positions x -> F x (row vectors: x @ F.T), plus internal shifts of sites 1..n-1
        shift = np.vstack([np.zeros(2), w.reshape(self.n - 1, 2)])
        d = self.d0 @ F.T + shift[self.head] - shift[self.tail]
        return conventions.bond_force(d, self.k, self.ko, self.rest)

    def residual(self, F, w):
        f = self.forces(F, w)
        net = np.zeros((self.n, 2))
        np.add.at(net, self.head, f)
        np.add.at(net, self.tail, -f)
        return net[1:].ravel()

    def relax(self, F, w0):
        if self.n == 1:
            return w0
        # Newton from the previous node's state (1-3 steps), with the minimum-norm (lstsq) step
        # so that an internal zero mode (the kagome twist) is left alone; Levenberg–Marquardt
        # as the fallback
        w, tol, h = np.array(w0, float), 1e-13 * self.scale, 1e-7
        for _ in range(30):
            r = self.residual(F, w)
            if np.abs(r).max() <= tol:
                break
            J = np.empty((len(r), len(w)))
            for j in range(len(w)):
                e = np.zeros_like(w)
                e[j] = h
                J[:, j] = (self.residual(F, w + e) - self.residual(F, w - e)) / (2 * h)
            w = w - np.linalg.lstsq(J, r, rcond=1e-10)[0]
        else:
            from scipy.optimize import least_squares

            w = least_squares(lambda v: self.residual(F, v), w, xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm").x
        res = float(np.abs(self.residual(F, w)).max())
        if res > 1e-10 * self.scale:
            raise RelaxationError(f"no force balance of the internal sites at F = {F.tolist()}: "
                                  f"residual force {res:.3g} (a driven internal zero mode, or a collapsed cell)")
        return w

    def piola(self, F, w):
        """First Piola stress P_ij = -(1/V0) Σ_b f_i d0_j, shape (2, 2)."""
        return -np.einsum("bi,bj->ij", self.forces(F, w), self.d0) / self.V0


def _segments(deformation):
    try:
        F = np.asarray(deformation, dtype=float)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"deformation must be an array (n, 2, 2) of numbers or a callable: {e}") from None
    if F.ndim != 3 or F.shape[1:] != (2, 2) or len(F) < 3:
        raise ParameterError(f"deformation must be an array (n >= 3, 2, 2) of deformation gradients, got shape {F.shape}")
    if not np.all(np.isfinite(F)):
        raise ParameterError("deformation has non-finite entries")
    if not np.allclose(F[0], F[-1], rtol=0, atol=1e-12):
        raise ParameterError(f"the path is not closed: F[0] = {F[0].tolist()} but F[-1] = {F[-1].tolist()}")
    return F


def _positive_int(name, value):
    # an int, not a float that happens to be whole: 8.5 Gauss points has no meaning, and a
    # silent int() would hide a caller's mistake
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{name} must be a positive integer, got {value!r}")
    if value < 1:
        raise ParameterError(f"{name} must be a positive integer, got {value}")
    return int(value)


def _scalar_parameters(lattice, params):
    values = check_parameters(lattice, params)
    shaped = {p: v.shape for p, v in values.items() if v.shape != ()}
    if shaped:
        raise ParameterError(f"work_cycle takes one real number per spring constant; got arrays of shape {shaped}")
    return {p: float(v) for p, v in values.items()}


def _call(deformation, s):
    """F(s) from a callable deformation, validated: a finite real (2, 2) array with det F > 0."""
    try:
        F = np.asarray(deformation(s), dtype=float)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"the deformation callable must return real numbers; at s = {s:.6g}: {e}") from None
    if F.shape != (2, 2):
        raise ParameterError(f"the deformation callable must return a (2, 2) gradient; at s = {s:.6g} it "
                             f"returned shape {F.shape}")
    if not np.all(np.isfinite(F)):
        raise ParameterError(f"the deformation callable returned non-finite entries at s = {s:.6g}: {F.tolist()}")
    det = F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]
    if det <= 0:
        raise ParameterError(f"the path inverts or collapses the cell: det F = {det:.3g} at s = {s:.6g}")
    return F


def _derivative(f, s, h):
    # fourth-order central difference; h is chosen so that s ± 2h stays inside [0, 1]
    return (-f(s + 2 * h) + 8 * f(s + h) - 8 * f(s - h) + f(s - 2 * h)) / (12 * h)


def _nodes(deformation, quadrature, panels):
    """Quadrature nodes along the path: F, dF/ds and weights (ds)."""
    x, wt = np.polynomial.legendre.leggauss(quadrature)
    x, wt = (x + 1) / 2, wt / 2
    if callable(deformation):
        F0, F1 = _call(deformation, 0.0), _call(deformation, 1.0)
        if not np.allclose(F0, F1, rtol=0, atol=1e-12):
            raise ParameterError("a callable deformation must return (2, 2) gradients with F(0) = F(1)")
        s = ((np.arange(panels)[:, None] + x[None, :]) / panels).ravel()
        ws = np.tile(wt, panels) / panels
        Fs = np.array([_call(deformation, si) for si in s])
        h = np.minimum(1e-3 / panels, np.minimum(s, 1 - s) / 2.5)
        # the stencil's points are off the nodes: validated too, so a NaN there is named, not propagated
        dF = np.array([_derivative(lambda t: _call(deformation, t), si, hi) for si, hi in zip(s, h)])
        return Fs, dF, ws
    F = _segments(deformation)
    # det of a straight chord a + t(b - a) is a quadratic in t: refuse a chord that collapses the cell
    for a, b in zip(F[:-1], F[1:]):
        c0, c1, c2 = np.linalg.det(a), np.linalg.det((a + b) / 2), np.linalg.det(b)
        qa, qb = 2 * c0 - 4 * c1 + 2 * c2, -3 * c0 + 4 * c1 - c2  # det = qa t² + qb t + c0
        ts = [0.0, 1.0] + ([-qb / (2 * qa)] if qa > 0 and 0 < -qb / (2 * qa) < 1 else [])
        low = min(qa * t * t + qb * t + c0 for t in ts)
        if low <= 0:
            raise ParameterError(f"the path inverts or collapses the cell: det F = {low:.3g} on the chord "
                                 f"from {a.tolist()} to {b.tolist()}")
    Fs, dF, ws = [], [], []
    for a, b in zip(F[:-1], F[1:]):
        for p in range(panels):
            t = (p + x) / panels
            Fs.append(a[None] + t[:, None, None] * (b - a)[None])
            dF.append(np.broadcast_to(b - a, (quadrature, 2, 2)))
            ws.append(wt / panels)
    return np.concatenate(Fs), np.concatenate(dF), np.concatenate(ws)


def _stiffness(lattice, values):
    from .moduli import cauchy_born
    from .symbolic import parameter_symbol

    K = sp.Array(cauchy_born(lattice).K).subs({parameter_symbol(p): v for p, v in values.items()})
    return np.array(K.tolist(), dtype=float)


def work_cycle(lattice: Lattice, deformation, *, quadrature=8, panels=None, continuum=True, **params) -> xr.Dataset:
    r"""Work done on a lattice per unit reference area over a closed affine strain cycle.

    .. math:: w = \oint P_{ij}(F)\,dF_{ij}

    (module docstring; sign: ``conventions`` item 9), with the nonlinear force law and the
    internal sites of a multi-site cell relaxed to force balance at every quadrature node.

    Parameters
    ----------
    lattice : Lattice
    deformation : array_like, shape (n, 2, 2), or callable
        Deformation gradients :math:`F` (``x -> F x``) at the vertices of a closed path,
        ``F[0] == F[-1]``, straight between vertices; or a callable ``s -> F(s)`` on
        [0, 1] with ``F(0) == F(1)``.
    quadrature : int
        Gauss–Legendre points per panel. On a straight segment the integrand is analytic,
        so 8 points reach round-off for strains below ~0.1.
    panels : int, optional
        Panels per segment (array input; default 1) or over [0, 1] (callable; default 64).
        The callable's dF/ds is a fourth-order central difference.
    continuum : bool
        Also return the continuum prediction :math:`\oint\sigma_{ij}du_{ij}` with the
        Cauchy–Born stiffness and :math:`u = F^T - 1`: :func:`oddbands.continuum.work` on
        the vertices (exact for straight segments), or on the same nodes for a callable.
    **params : float
        The lattice's spring constants.

    Returns
    -------
    xarray.Dataset
        ``work`` (float), and with ``continuum`` also ``work_continuum`` and
        ``difference = work - work_continuum``; attrs record the lattice, parameters,
        number of nodes and the sign convention.

    Raises
    ------
    ParameterError
        A malformed or open path, non-finite entries, or det F <= 0 at a node; a callable
        whose value is not a finite real (2, 2) array; ``quadrature`` or ``panels`` not a
        positive integer; a spring constant that is not one finite real number.
    RelaxationError
        No force balance of the internal sites at some node.

    Examples
    --------
    >>> import oddbands as ob
    >>> path = ob.work.dilation_rotation_cycle(1e-3, 1e-3)
    >>> ds = ob.work_cycle(ob.triangular(), path, k=1.0, ko=1.0)
    >>> round(float(ds.work) / (2e-6 * 3**0.5 / 2), 3)  # A · area(u^0, u^1), A = √3 k^o/2
    1.0
    """
    values = _scalar_parameters(lattice, params)
    quadrature = _positive_int("quadrature", quadrature)
    panels = _positive_int("panels", (64 if callable(deformation) else 1) if panels is None else panels)
    Fs, dF, ws = _nodes(deformation, quadrature, panels)
    det = np.linalg.det(Fs)
    if np.any(det <= 0):
        raise ParameterError(f"the path inverts or collapses the cell: det F = {det.min():.3g} at a node")
    total = _lattice_work(lattice, values, Fs, dF, ws)
    data = {"work": total}
    if continuum:
        wc = _continuum_work(_stiffness(lattice, values), deformation, Fs, dF, ws)
        data.update(work_continuum=wc, difference=total - wc)
    return xr.Dataset(data, attrs={
        "lattice": lattice.name, "parameters": str(values), "nodes": len(Fs),
        "definition": "w = -(1/V0) ∮ Σ_b f_b·dd_b = ∮ P_ij dF_ij: work done ON the lattice per unit reference area",
        "conventions": conventions.CONVENTIONS_VERSION})


def _lattice_work(lattice, values, Fs, dF, ws):
    r""":math:`\sum_k w_k P_{ij}(F_k)\,F'_{ij}(s_k)` over the quadrature nodes, the internal
    sites relaxed to force balance at each node (warm-started from the previous one)."""
    cell = _Cell(lattice, values)
    w = np.zeros(2 * (lattice.n_sites - 1))
    integrand = np.empty(len(Fs))
    for i, (F, Fp) in enumerate(zip(Fs, dF)):
        w = cell.relax(F, w)
        integrand[i] = np.sum(cell.piola(F, w) * Fp)
    return float(np.dot(ws, integrand))


def _continuum_work(K, deformation, Fs, dF, ws):
    r"""The continuum :math:`\oint\sigma_{ij}du_{ij}`, :math:`u = F^T - 1`, :math:`\sigma = K u`:
    on the quadrature nodes for a callable path, else :func:`oddbands.continuum.work` on the
    vertices (straight segments in F are straight in u, where it is exact)."""
    if callable(deformation):
        u = np.swapaxes(Fs, -1, -2) - np.eye(2)
        sigma = np.einsum("ijmn,kmn->kij", K, u)
        return float(np.dot(ws, np.einsum("kij,kji->k", sigma, dF)))  # du_ij = dF_ji
    return cont.work(K, np.swapaxes(np.asarray(deformation, float), -1, -2) - np.eye(2))


def _rotation(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def dilation_rotation_cycle(eps_v, eps_theta, *, reverse=False, n=8):
    r"""The Fig. 1c cycle as deformation gradients, shape (4n + 1, 2, 2).

    Counter-clockwise rotation by :math:`\epsilon_\theta`, dilation
    :math:`F \to \sqrt{1+\epsilon_V}\,F` (area strain :math:`\epsilon_V`), clockwise
    rotation back, compression back. Rotation legs are sampled at ``n`` exact rotations
    (straight chords between them), dilation legs are straight. ``reverse`` travels the
    loop the other way. In the :math:`(u^0, u^1)` plane the loop is counter-clockwise
    (:math:`u^1 = -2\theta`, item 6) and encloses :math:`2\epsilon_V\epsilon_\theta` to
    leading order.
    """
    lam = np.sqrt(1 + eps_v)
    t = np.arange(1, n + 1) / n
    pts = [np.eye(2)]
    pts += [_rotation(eps_theta * x) for x in t]
    pts += [(1 + (lam - 1) * x) * _rotation(eps_theta) for x in t]
    pts += [lam * _rotation(eps_theta * (1 - x)) for x in t]
    pts += [(lam + (1 - lam) * x) * np.eye(2) for x in t]
    F = np.array(pts)
    return F[::-1].copy() if reverse else F


def shear_cycle(s1, s2, *, reverse=False, n=1):
    r"""The Fig. 1d cycle: a square in the :math:`(u^2, u^3)` shear plane, shape (4n + 1, 2, 2).

    Shear 1 to :math:`u^2 = s_1`, shear 2 to :math:`u^3 = s_2`, back along shear 1, back
    along shear 2 (counter-clockwise in :math:`(u^2, u^3)` for :math:`s_1 s_2 > 0`; area
    :math:`s_1 s_2`). :math:`F = 1 + u^T` with :math:`u` from
    :func:`oddbands.continuum.shear` (symmetric, so :math:`F = 1 + u`).
    """
    u = cont.cycle(cont.shear(s1, 0), cont.shear(0, s2), cont.shear(-s1, 0), cont.shear(0, -s2), n=n)
    F = cont.deformation_gradient(u)
    return F[::-1].copy() if reverse else F
