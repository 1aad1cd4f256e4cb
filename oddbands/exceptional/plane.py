r"""The 2-D EP search: common zeros of Re and Im of the pair discriminant in a plane.

For a complex characteristic polynomial the EPs are isolated points of a plane of two
coordinates (qx, qy, or parameters). The search works in the unit box of the plane
(:class:`_Plane`): seeds from a grid (:func:`oddbands.exceptional.cells.grid_seeds`),
Newton on the stable pair discriminant from each (:func:`_newton`), the EPs on real lines
(:mod:`oddbands.exceptional.real_lines`), certification and charge of each
(:func:`_certify_2d`), and grid doubling until the certified set is the same on n and 2n
(:func:`_find_2d`).
"""
from __future__ import annotations

import json
import warnings
from dataclasses import dataclass

import numpy as np

from ..bz import fold, reciprocal_vectors
from ..numeric import ParameterError, as_wavevectors, bracket_numbers, check_parameters
from .cells import grid_seeds
from .charge import circle, discriminant_winding
from .polynomial import _disc2, compiled_matrices, pair_discriminant
from .judge import _certify
from .real_lines import _line_roots, _real_lines, _snap_to_real_line
from .results import ConvergenceWarning, _ep_dataset

#: Grid doubling stops (with a ConvergenceWarning) at this multiple of the requested n_grid.
STABLE_MAX_FACTOR = 8


@dataclass(frozen=True)
class _Plane:
    """The unit box ``origin + u0 axes[0] + u1 axes[1]`` of a search plane, and D on it.

    ``names`` are the two coordinates; ``q_fixed`` the wavevector (or its other
    component) and ``params`` the parameters that stay fixed; ``zone`` whether the box is
    the periodic reciprocal cell."""

    lattice: object
    names: tuple
    origin: np.ndarray
    axes: np.ndarray
    q_fixed: np.ndarray
    params: dict
    zone: bool

    def coords(self, u):
        """Unit-box point(s) u (..., 2) -> the plane's coordinates."""
        u = np.asarray(u, float)
        return self.origin + u[..., :1] * self.axes[0] + u[..., 1:] * self.axes[1]

    def matrices(self, xy):
        """D at plane points xy (..., 2), batched."""
        xy = np.asarray(xy, float)
        vals = dict(zip(self.names, np.moveaxis(xy, -1, 0)))
        shape = xy.shape[:-1]
        qq = np.stack([vals.get("qx", np.full(shape, self.q_fixed[0])),
                       vals.get("qy", np.full(shape, self.q_fixed[1]))], -1)
        pp = {**self.params, **{k: v for k, v in vals.items() if k not in ("qx", "qy")}}
        return compiled_matrices(self.lattice, qq, pp)  # validated once, in _plane

    def pair_disc(self, u):
        """The stable factor of the coalescing pair at one unit-box point."""
        return pair_discriminant(self.matrices(self.coords(u)))["disc"]

    def disc_full(self, u):
        """The whole discriminant, stably, at one unit-box point."""
        return pair_discriminant(self.matrices(self.coords(u)))["full"]

    def disc_many(self, U):
        """The whole discriminant at unit-box points U (k, 2), batched: the product of
        (λa - λb)² from eigvals (a grid value: its relative error near an EP, ~sqrt(ε),
        does not change a phase or a sign; Newton and Brent use the stable form)."""
        D = self.matrices(self.coords(np.asarray(U, float).reshape(-1, 2)))
        m = D.shape[-1]
        if m == 2:
            return _disc2(D)
        lam = np.linalg.eigvals(D)
        a, b = np.triu_indices(m, 1)
        return np.prod((lam[:, a] - lam[:, b]) ** 2, axis=-1)


def _plane(lattice, names, q, region, params):
    """Validate a 2-D search and return its :class:`_Plane` (the zone for ("qx", "qy")
    without a region, else the box ``region``)."""
    allowed = {"qx", "qy", *lattice.parameters}
    if len(set(names)) != 2 or not set(names) <= allowed:
        raise ValueError(f"over must be two different names among {sorted(allowed)}, got {names!r}")
    zone = set(names) == {"qx", "qy"} and region is None
    if len([c for c in names if c in ("qx", "qy")]) < 2:
        if q is None:
            raise ValueError(f"give q, the wavevector (or its other component) fixed while {names} vary")
        q_fixed = as_wavevectors(q)
    else:
        q_fixed = np.zeros(2)
    values = check_parameters(lattice, {**params, **{c: 0.0 for c in names if c not in ("qx", "qy")}})
    if zone:
        b = reciprocal_vectors(lattice)
        origin = -0.5 * (b[0] + b[1])
        flip = names != ("qx", "qy")
        axes = np.array([b[0][::-1], b[1][::-1]]) if flip else np.array([b[0], b[1]])
        origin = origin[::-1] if flip else origin
    else:
        if region is None:
            raise ValueError(f"give a box region ((x0, x1), (y0, y1)) for {names}")
        try:
            rx, ry = region
        except (TypeError, ValueError):
            raise ParameterError(f"region must be a box ((x0, x1), (y0, y1)) for {names}, got {region!r}") from None
        x0, x1 = bracket_numbers(rx, f"region for {names[0]!r}")
        y0, y1 = bracket_numbers(ry, f"region for {names[1]!r}")
        origin = np.array([x0, y0], float)
        axes = np.array([[x1 - x0, 0.0], [0.0, y1 - y0]])
    return _Plane(lattice, tuple(names), origin, axes, q_fixed, {p: values[p] for p in params}, zone)


def _newton(P, seed, size, iters, h=1e-7):
    """Newton on (Re, Im) of the stable pair discriminant from a unit-box ``seed``, steps
    capped at 2 ``size`` (stay near the seed's cell), central differences of step h.

    Returns ``(u, ok, floor)``: the end point, whether it converged (a step <= 1e-14 or
    |disc| at its round-off floor 64 ε ‖D‖²), and that floor."""
    u = np.array(seed, float)
    ok, floor = False, 0.0
    for _ in range(iters):
        M = P.matrices(P.coords(u))
        d0 = pair_discriminant(M)["disc"]
        floor = 64 * np.finfo(float).eps * np.linalg.norm(M) ** 2  # the pair factor's round-off
        J = np.empty((2, 2))
        for k in range(2):
            e = np.zeros(2)
            e[k] = h
            dd = (P.pair_disc(u + e) - P.pair_disc(u - e)) / (2 * h)
            J[:, k] = dd.real, dd.imag
        try:
            step = np.linalg.solve(J, [-d0.real, -d0.imag])
        except np.linalg.LinAlgError:
            break
        if np.linalg.norm(step) > 2.0 * size:
            step *= (2.0 * size) / np.linalg.norm(step)
        u = u + step
        if np.linalg.norm(step) <= 1e-14 or abs(d0) <= floor:
            ok = True
            if abs(d0) <= floor:
                break  # at the round-off floor: one last step, then stop (more only adds noise)
    return u, ok, floor


def _known(P, u, found):
    """Whether unit-box point u is within 1e-7 of one in ``found`` (periodically in a zone)."""
    return any(np.linalg.norm(((u - v + 0.5) % 1.0) - 0.5 if P.zone else u - v) < 1e-7 for v in found)


def _search(P, lines, n):
    """Candidate EPs (unit-box points) from an n x n grid: Newton from every seed of
    :func:`grid_seeds`, plus the 1-D scans of the real lines. Returns (found, rejected,
    number of seeds)."""
    seeds = grid_seeds(P.disc_many, n)
    found, rejected, ends = [], [], []
    for *seed, size, iters in seeds:
        # a leaf seed is within a leaf of its zero: Newton converges in a few steps, and
        # one that does not is near Γ's multiple zero (D = 0), not an EP
        if iters < 60 and any(np.max(np.abs(np.asarray(seed) - v)) <= 3 * size for v in ends):
            continue  # a leaf next to a zero already solved for: the same zero
        u, ok, floor = _newton(P, seed, size, iters)
        ends.append(np.mod(u, 1.0) if P.zone else u.copy())
        if not ok and abs(P.pair_disc(u)) > 1e4 * floor:
            rejected.append({"seed": list(map(float, P.coords(np.array(seed)))), "reason": "Newton did not converge"})
            continue
        u = _snap_to_real_line(u, P.pair_disc, floor)
        if P.zone:
            u = np.mod(u, 1.0)  # the reciprocal cell is periodic: every EP once
        elif not (-1e-9 <= u[0] <= 1 + 1e-9 and -1e-9 <= u[1] <= 1 + 1e-9):
            continue
        if not _known(P, u, found):
            found.append(u)
    # on a line where the polynomial is real the EPs are sign changes of the real F
    for u in _line_roots(P.disc_many, P.disc_full, lines, 8 * n):
        u = np.mod(u, 1.0) if P.zone else u
        if not _known(P, u, found):
            found.append(u)
    return found, rejected, len(seeds)


def _certify_2d(P, found, rejected):
    """Certified records (coordinates, charge, signatures) of the candidates ``found``;
    failures appended to ``rejected``. The splitting is measured along the first axis;
    the charge is the winding on a circle of radius min(1e-3 box, a quarter of the
    distance to the nearest other candidate)."""
    records = []
    xy_scale = np.abs(P.axes).max()
    direction = P.axes[0] / np.linalg.norm(P.axes[0])
    for k, u in enumerate(found):
        xy = P.coords(u)

        def along(t, xy=xy):
            return P.matrices(xy + np.multiply.outer(t, direction))

        sig, why = _certify(along, 0.0, xy_scale, 0.0)
        if sig is None:
            rejected.append({**dict(zip(P.names, map(float, xy))), "reason": why})
            continue
        others = [np.linalg.norm(P.coords(v) - xy) for j, v in enumerate(found) if j != k]
        radius = min([1e-3 * xy_scale] + [0.25 * d for d in others])
        wind = discriminant_winding(lambda x, y: P.matrices(np.array([x, y])), circle(xy, radius, 32))
        if P.zone:
            flip = P.names != ("qx", "qy")
            xy = fold(P.lattice, xy[::-1] if flip else xy)
            xy = xy[::-1] if flip else xy
        records.append({"coords": tuple(map(float, xy)), "charge": int(wind["winding"]), **sig})
    return records, rejected


def _same_points(r1, r2, axes):
    """Whether two lists of certified records hold the same EPs (same count, each within
    1e-8 of the box size of one in the other, with the same charge)."""
    if len(r1) != len(r2):
        return False
    scale = np.abs(axes).max()
    p2 = np.array([r["coords"] for r in r2]).reshape(-1, 2)
    for r in r1:
        d = np.linalg.norm(p2 - np.array(r["coords"]), axis=1)
        k = int(np.argmin(d))
        if d[k] > 1e-8 * scale or r2[k]["charge"] != r["charge"]:
            return False
    return True


def _find_2d(lattice, names, q, region, n_grid, params):
    """:func:`find_exceptional_points` over a plane: search and certify on n and 2n grids,
    doubling n until both give the same EPs (a ConvergenceWarning past STABLE_MAX_FACTOR)."""
    n = int(n_grid)
    if n < 2:
        raise ValueError(f"n_grid must be an integer >= 2, got {n_grid!r}")
    P = _plane(lattice, names, q, region, params)
    lines = _real_lines(P.disc_many)

    def certified(n):
        found, rejected, n_seeds = _search(P, lines, n)
        return _certify_2d(P, found, rejected), n_seeds

    (records, rejected), n_seeds = certified(n)
    stable, message = False, ""
    while True:
        (finer, rej2), seeds2 = certified(2 * n)
        if _same_points(records, finer, P.axes):
            stable = True
            break
        n, records, rejected, n_seeds = 2 * n, finer, rej2, seeds2
        if n >= STABLE_MAX_FACTOR * int(n_grid):
            message = (f"the EP count did not settle under grid doubling up to n_grid={n}: some EPs may be "
                       f"missed or doubled; pass a larger n_grid")
            warnings.warn(message, ConvergenceWarning, stacklevel=3)
            break
    attrs = {"region": "zone" if P.zone else json.dumps([list(map(float, r)) for r in region]),
             "n_grid": n, "n_grid_checked": 2 * n, "stable": int(stable), "real_lines": len(lines),
             "seeds": n_seeds, "rejected": json.dumps(rejected), "message": message,
             "fixed": json.dumps({k: float(v) for k, v in params.items()})}
    if q is not None and len([c for c in names if c in ("qx", "qy")]) < 2:
        attrs["q"] = list(map(float, P.q_fixed))
    return _ep_dataset(lattice, names, records, attrs)
