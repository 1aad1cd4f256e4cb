"""Seeds of the 2-D EP search: grid cells the discriminant's phase winds around, grid
minima of |Disc|, and subdivided cells where |Disc| is small against its change.

A zero winding does not mean no zero: an opposite-charge pair in one cell cancels, and a
zero on a real line has winding 0. So besides the winding cells, the cells where |F| is
small against :math:`|\nabla F| h` (the linear model's zero is in or next to the cell)
are subdivided ``SUBDIVIDE`` levels deep, keeping the children that wind or are again
near zero. Coordinates are those of the unit box of the search.
"""
from __future__ import annotations

import numpy as np

#: A grid cell is searched further when the linear model's zero lies within this many
#: cells of it (:func:`_near_zero`).
NEAR_ZERO = 0.25
#: ... or when min|F| at its corners is below this fraction of the largest change of F
#: along one of its edges (~|grad F| h), which catches the cells a linear model misreads
#: (two close zeros of opposite charge).
NEAR_ZERO_RATIO = 0.3
#: Levels of 2x2 subdivision of such cells (cell size / 8: separates the close pairs that
#: cancel in one cell's winding).
SUBDIVIDE = 3


def _near_zero(c, ratio=True):
    """Whether the cell with corner values c (F at its corners (0,0), (1,0), (1,1), (0,1))
    may hold a zero: min|F| <= NEAR_ZERO_RATIO |ΔF|, or from some corner the Newton step of the linear model fitted to its
    two edges, |δ| = |J⁻¹F| (of order min|F| / (|∇F| h) in cells), lands within NEAR_ZERO
    cells of the cell. A simple zero inside a cell small enough for F to be linear across
    it is the target from every corner; grid doubling checks that the cells are small
    enough."""
    c = [complex(v) for v in c]
    if ratio and min(map(abs, c)) <= NEAR_ZERO_RATIO * max(abs(c[(k + 1) % 4] - c[k]) for k in range(4)):
        return True  # |F| small against |grad F| h: e.g. two close zeros (F not linear)
    pts = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))
    nb = ((1, 3), (0, 2), (3, 1), (2, 0))  # corner -> (its x-neighbour, its y-neighbour)
    for k in range(4):
        kx, ky = nb[k]
        dx = (c[kx] - c[k]) / (pts[kx][0] - pts[k][0])
        dy = (c[ky] - c[k]) / (pts[ky][1] - pts[k][1])
        # the Newton step of the 2x2 real system J δ = -(Re F, Im F), J = [[Re dx, Re dy], [Im dx, Im dy]],
        # by Cramer's rule (scalars: this runs for every grid cell)
        det = dx.real * dy.imag - dy.real * dx.imag
        if abs(det) <= 1e-300:
            return True
        r0, r1 = -c[k].real, -c[k].imag
        tx = pts[k][0] + (r0 * dy.imag - dy.real * r1) / det
        ty = pts[k][1] + (dx.real * r1 - dx.imag * r0) / det
        if -NEAR_ZERO <= tx <= 1 + NEAR_ZERO and -NEAR_ZERO <= ty <= 1 + NEAR_ZERO:
            return True
    return False


def _subdivide(F, cell_turn, u0, h, c, depth):
    """Seeds (unit-box points) inside the cell [u0, u0 + h]²: its centre if ``depth`` is 0,
    else the seeds of those of its four children that wind (``cell_turn(corners, values)``,
    the phase change around a cell) or are near zero."""
    x, y = u0
    if depth == 0:
        return [(x + h / 2, y + h / 2, h, 12)]
    f = {(0, 0): c[0], (2, 0): c[1], (2, 2): c[2], (0, 2): c[3]}
    keys = ((1, 0), (0, 1), (1, 1), (2, 1), (1, 2))
    f.update(zip(keys, F([(x + k[0] * h / 2, y + k[1] * h / 2) for k in keys])))
    out = []
    for a in (0, 1):
        for b in (0, 1):
            ks = [(a, b), (a + 1, b), (a + 1, b + 1), (a, b + 1)]
            cc = tuple(f[k] for k in ks)
            pts = [(x + k[0] * h / 2, y + k[1] * h / 2) for k in ks]
            w = cell_turn(np.array(pts), np.array(cc))
            if abs(w) > np.pi or _near_zero(cc, ratio=False):
                out.extend(_subdivide(F, cell_turn, pts[0], h / 2, cc, depth - 1))
    return out


def edge_turns(F, u0, u1, f0, f1, max_depth=12):
    """Phase change of F along each segment u0[e] -> u1[e] (arrays (E, 2), values f0, f1
    (E,) at the ends), halving a segment until each piece turns by at most π/4 (at most
    ``max_depth`` halvings). All segments are refined together: one batched evaluation of
    F (U (k, 2) -> (k,)) per level of halving. Returns (E,) turns."""
    u0, u1 = np.asarray(u0, float).reshape(-1, 2), np.asarray(u1, float).reshape(-1, 2)
    fa, fb = np.asarray(f0, complex).ravel(), np.asarray(f1, complex).ravel()
    total = np.zeros(len(u0))
    idx = np.arange(len(u0))
    for depth in range(max_depth + 2):
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where((fa != 0) & (fb != 0), np.angle(fb / np.where(fa != 0, fa, 1)), np.pi)
        done = (np.abs(d) <= np.pi / 4) | (depth > max_depth)
        np.add.at(total, idx[done], d[done])
        if done.all():
            break
        keep = ~done
        mid = 0.5 * (u0[keep] + u1[keep])
        fm = np.asarray(F(mid), complex).ravel()
        idx = np.concatenate([idx[keep], idx[keep]])
        u0, u1 = np.concatenate([u0[keep], mid]), np.concatenate([mid, u1[keep]])
        fa, fb = np.concatenate([fa[keep], fm]), np.concatenate([fm, fb[keep]])
    return total


def grid_seeds(F, n):
    """Seeds ``(x, y, size, newton_iterations)`` from an n x n grid of the unit box, for
    the batched discriminant ``F`` (U (k, 2) -> (k,)): the centres of winding cells, grid
    minima of |F| below 1e-3 of its largest value, and the leaves of subdivided near-zero
    cells (which converge in a few Newton steps, hence 12 iterations, not 60)."""
    grid = np.linspace(0.0, 1.0, n + 1)
    G1, G2 = np.meshgrid(grid, grid, indexing="ij")
    V = F(np.stack([G1, G2], -1)).reshape(n + 1, n + 1)

    def cell_turn(pts, vals):  # the phase change around a cell's boundary (corners in order)
        return edge_turns(F, pts, np.roll(pts, -1, axis=0), vals, np.roll(vals, -1)).sum()

    G = np.stack([G1, G2], -1)
    hturn = edge_turns(F, G[:-1, :], G[1:, :], V[:-1, :], V[1:, :]).reshape(n, n + 1)
    vturn = edge_turns(F, G[:, :-1], G[:, 1:], V[:, :-1], V[:, 1:]).reshape(n + 1, n)
    seeds = []
    for i in range(n):
        for j in range(n):
            w = hturn[i, j] + vturn[i + 1, j] - hturn[i, j + 1] - vturn[i, j]
            if abs(w) > np.pi:  # a non-zero winding: a zero inside
                seeds.append(((grid[i] + grid[i + 1]) / 2, (grid[j] + grid[j + 1]) / 2, 1.0 / n, 60))
    A, top = np.abs(V), np.abs(V).max()
    for i in range(1, n):
        for j in range(1, n):
            if A[i, j] <= 1e-3 * top and A[i, j] == A[i - 1:i + 2, j - 1:j + 2].min():
                seeds.append((grid[i], grid[j], 1.0 / n, 60))
    for i in range(n):
        for j in range(n):
            c = (V[i, j], V[i + 1, j], V[i + 1, j + 1], V[i, j + 1])
            if _near_zero(c):
                seeds.extend(_subdivide(F, cell_turn, (grid[i], grid[j]), grid[1] - grid[0], c, SUBDIVIDE))
    return seeds
