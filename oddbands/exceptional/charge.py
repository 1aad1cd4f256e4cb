r"""The charge of an EP: the winding of the discriminant's phase around it.

Where the characteristic polynomial is complex, EPs are isolated points of a plane and
each carries an integer charge, the winding number of the stable discriminant's phase on
a small loop around it; going round the loop swaps the coalescing pair.
"""
from __future__ import annotations

import numpy as np

from ..lattice import Lattice
from ..numeric import numeric_dynamical_matrix
from .polynomial import pair_discriminant

__all__ = ["discriminant_winding", "ep_charge"]


def discriminant_winding(matrix_of, loop, max_step=np.pi / 8, max_refine=20):
    r"""Winding number of the discriminant's phase around a closed loop, and the eigenvalue swap.

    Parameters
    ----------
    matrix_of : callable (x, y) -> (m, m) array
    loop : array_like (N, 2)
        Points of a closed loop in the (x, y) plane (the last joins the first).

    Returns
    -------
    dict
        ``winding`` (an integer: the phase change / 2π of the stable pair discriminant,
        with the loop refined until no step changes the phase by more than ``max_step``),
        ``swapped`` (whether continuing the eigenvalues around the loop permutes them) and
        ``points`` used.
    """
    from scipy import optimize  # here, not at import: scipy.optimize costs ~0.4 s to load
    pts = [np.asarray(p, float) for p in np.asarray(loop, float)]
    pts.append(pts[0])

    def disc(p):
        return pair_discriminant(matrix_of(*p))["full"]

    values = [disc(p) for p in pts]
    v = np.array(values)
    if np.all(np.abs(v.imag) <= 1e-9 * np.abs(v)):
        raise ValueError(
            "the discriminant is real on this loop (a real characteristic polynomial, e.g. a single-site "
            "or inversion-symmetric lattice in the (qx, qy) plane): its EPs form lines, not points, and "
            "carry no winding. Choose a plane in which the discriminant is complex, e.g. two odd "
            "constants of a lattice without inversion symmetry."
        )
    for _ in range(max_refine):
        phases = np.angle(np.array(values[1:]) / np.array(values[:-1]))
        bad = np.flatnonzero(np.abs(phases) > max_step)
        if len(bad) == 0:
            break
        for k in bad[::-1]:
            mid = 0.5 * (pts[k] + pts[k + 1])
            pts.insert(k + 1, mid)
            values.insert(k + 1, disc(mid))
    phases = np.angle(np.array(values[1:]) / np.array(values[:-1]))
    winding = int(np.rint(phases.sum() / (2 * np.pi)))
    # continuation of the eigenvalues by nearest matching along the (refined) loop
    lam0 = np.linalg.eigvals(matrix_of(*pts[0]))
    cur = lam0.copy()
    for p in pts[1:]:
        new = np.linalg.eigvals(matrix_of(*p))
        cost = np.abs(cur[:, None] - new[None, :])
        r, c = optimize.linear_sum_assignment(cost)
        cur = new[c[np.argsort(r)]]
    perm = np.argmin(np.abs(cur[:, None] - lam0[None, :]), axis=1)
    swapped = bool(np.any(perm != np.arange(len(lam0))))
    return {"winding": winding, "swapped": swapped, "points": len(pts) - 1}


def ep_charge(lattice: Lattice, centre, radius, plane=("qx", "qy"), n=64, *, mass=None, **params):
    """EP charge: :func:`discriminant_winding` on a circle in a plane of (qx, qy, parameters).

    Parameters
    ----------
    centre : (float, float)
        Centre of the circle in the plane's two variables.
    plane : pair of str
        Two of ``"qx"``, ``"qy"`` and the lattice's parameter names; the rest are fixed by
        ``params`` (and ``q=(qx, qy)`` if only one of them is in the plane).
    mass, gamma : optional
        The inertial problem's charge: :func:`oddbands.inertia.inertial_ep_charge`.
    """
    from ..inertia import needs_mass
    needs_mass("ep_charge", mass, params)
    if mass is not None:
        from ..inertia import inertial_ep_charge
        return inertial_ep_charge(lattice, centre, radius, plane, n, mass=mass, **params)
    matrix_of = plane_matrix(lattice, plane, params.pop("q", (0.0, 0.0)), params)
    out = discriminant_winding(matrix_of, circle(centre, radius, n))
    out.update(centre=tuple(map(float, centre)), radius=float(radius), plane=tuple(plane))
    return out


def circle(centre, radius, n):
    """``n`` points (n, 2) of the circle of ``radius`` about ``centre``."""
    t = 2 * np.pi * np.arange(n) / n
    return np.stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)], axis=-1)


def plane_matrix(lattice, plane, q_fixed, params, transform=None):
    """``matrix_of(x, y)``: D (or ``transform(D)``) at the point (x, y) of a plane of
    (qx, qy, parameters), the rest fixed by ``q_fixed`` (2,) and ``params``.

    Raises ``ValueError`` unless ``plane`` is two of "qx", "qy" and the parameter names."""
    names = tuple(plane)
    allowed = {"qx", "qy", *lattice.parameters}
    if len(names) != 2 or not set(names) <= allowed:
        raise ValueError(f"plane must be two of {sorted(allowed)}, got {plane!r}")
    f = numeric_dynamical_matrix(lattice)

    def matrix_of(x, y):
        vals = dict(zip(names, (x, y)))
        qq = np.array([vals.get("qx", q_fixed[0]), vals.get("qy", q_fixed[1])])
        pp = {**params, **{k: v for k, v in vals.items() if k not in ("qx", "qy")}}
        D = f(qq, **pp)
        return D if transform is None else transform(D)

    return matrix_of
