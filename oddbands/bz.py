r"""Brillouin zone: reciprocal vectors, high-symmetry points, paths and grids.

Reciprocal vectors obey :math:`\mathbf a_i\cdot\mathbf b_j = 2\pi\delta_{ij}`;
wavevectors are Cartesian and include the :math:`2\pi`. High-symmetry points are found
from the Wigner–Seitz cell of the reciprocal lattice, so they follow each lattice's
orientation rather than a table: corners and edge midpoints of the first zone, the one
with the smallest polar angle in :math:`[0, 2\pi)` taking the label.

* hexagonal: Γ, M (edge midpoint), K (corner), K' = -K;
* square: Γ, X (edge midpoint), M (corner);
* rectangular: Γ, X (along the shorter reciprocal vector), Y, S (corner).
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr

from ._cache import cached
from ._layout import own_index_variable
from .lattice import Lattice

__all__ = ["reciprocal_vectors", "high_symmetry_points", "bz_path", "bz_grid", "brillouin_zone", "fold"]

_ALIASES = {"Γ": "G", "Gamma": "G", "GAMMA": "G"}


def _power_of_two(x):
    """The power of two nearest above ``x`` > 0 (1 for 0): dividing by it is exact."""
    return math.ldexp(1.0, math.frexp(float(x))[1]) if x > 0 and math.isfinite(x) else 1.0


def reciprocal_vectors(lattice: Lattice) -> np.ndarray:
    r"""Rows ``b1, b2`` with :math:`\mathbf a_i\cdot\mathbf b_j = 2\pi\delta_{ij}`; shape (2, 2)."""
    A = lattice.float_vectors()
    L = _power_of_two(np.abs(A).max())  # lengths 1e±200 must not over/underflow the inverse
    return 2 * np.pi * np.linalg.inv(A / L).T / L


def _unit_reciprocal(lattice):
    """Reciprocal vectors in units of a power of two ``s`` near their size, and ``s``.

    Zone geometry works with squared lengths; in these units they stay O(1) for lattice
    lengths from 1e-300 to 1e300, and multiplying back by ``s`` is exact.
    """
    b = reciprocal_vectors(lattice)
    s = _power_of_two(np.abs(b).max())
    return b / s, s


def _reduced(b):
    """Lagrange–Gauss reduced basis of a 2D lattice: shortest, then next shortest."""
    u, v = b[0].copy(), b[1].copy()
    if u @ u > v @ v:
        u, v = v, u
    while True:
        m = round((u @ v) / (u @ u))
        v = v - m * u
        if v @ v >= u @ u - 1e-12 * (u @ u):
            return u, v
        u, v = v, u


def brillouin_zone(lattice: Lattice) -> np.ndarray:
    """Corners of the first Brillouin zone, counter-clockwise from the smallest polar angle.

    Computed once per lattice (a geometric construction, ~10 ms); each call returns a copy.

    Returns
    -------
    numpy.ndarray, shape (m, 2)
        ``m = 6`` for hexagonal, 4 otherwise (generic oblique lattices give 6).
    """
    return _brillouin_zone(lattice).copy()


@cached(maxsize=256)
def _brillouin_zone(lattice):
    b, s = _unit_reciprocal(lattice)  # in units of the reciprocal vectors: any length scale
    return _zone(b) * s


def _zone(b):
    u, v = _reduced(b)
    G = np.array([i * u + j * v for i in range(-2, 3) for j in range(-2, 3) if (i, j) != (0, 0)])
    # Corners: intersections of pairs of bisector lines that satisfy every half-plane.
    corners = []
    scale = math.sqrt(u @ u)
    for i in range(len(G)):
        for j in range(i + 1, len(G)):
            M = np.array([G[i], G[j]])
            if abs(np.linalg.det(M)) < 1e-12 * scale**2:
                continue
            p = np.linalg.solve(M, 0.5 * np.array([G[i] @ G[i], G[j] @ G[j]]))
            if np.all(G @ p <= 0.5 * np.einsum("ij,ij->i", G, G) + 1e-9 * scale**2):
                if not any(np.allclose(p, c, atol=1e-9 * scale) for c in corners):
                    corners.append(p)
    corners = np.array(corners)
    return corners[np.argsort(_polar(corners))]


def _polar(p):
    ang = np.mod(np.arctan2(p[..., 1], p[..., 0]), 2 * np.pi)
    return np.where(ang > 2 * np.pi - 1e-9, 0.0, ang)


def _kind(lattice):
    u, v = _reduced(_unit_reciprocal(lattice)[0])
    nu, nv = math.sqrt(u @ u), math.sqrt(v @ v)
    cos = abs(u @ v) / (nu * nv)
    if abs(nu - nv) < 1e-9 * nu and abs(cos - 0.5) < 1e-9:
        return "hexagonal"
    if abs(cos) < 1e-9:
        return "square" if abs(nu - nv) < 1e-9 * nu else "rectangular"
    return "oblique"


def high_symmetry_points(lattice: Lattice) -> dict:
    """Named high-symmetry wavevectors ``{"G": (qx, qy), ...}`` for this lattice.

    Raises
    ------
    ValueError
        For an oblique lattice, which has no named points beyond Γ.
    """
    return dict(_high_symmetry_points(lattice))  # tuples of floats: the copy is enough


@cached(maxsize=256)
def _high_symmetry_points(lattice):
    kind = _kind(lattice)
    b, scale = _unit_reciprocal(lattice)
    corners = _zone(b)
    mids = 0.5 * (corners + np.roll(corners, -1, axis=0))
    mids = mids[np.argsort(_polar(mids))]
    pts = {"G": (0.0, 0.0)}
    if kind == "hexagonal":
        pts.update(M=mids[0], K=corners[0], **{"K'": -corners[0]})
    elif kind == "square":
        pts.update(X=mids[0], M=corners[0])
    elif kind == "rectangular":
        u, _ = _reduced(b)
        along_u = [m for m in mids if abs(abs(m @ u) / (np.linalg.norm(m) * np.linalg.norm(u)) - 1) < 1e-9]
        along_v = [m for m in mids if abs(m @ u) < 1e-9 * np.linalg.norm(u) ** 2]
        pts.update(X=along_u[0], Y=along_v[0], S=corners[0])
    else:
        raise ValueError(f"lattice {lattice.name!r} is oblique: only 'G' is a named point; pass wavevectors")
    tiny = 1e-12 * np.linalg.norm(corners[0])
    return {k: tuple(0.0 if abs(c) < tiny else float(c) * scale for c in v) for k, v in pts.items()}


def _labels(path):
    if isinstance(path, str):
        out, i = [], 0
        path = path.replace("Γ", "G")
        while i < len(path):
            lab = path[i]
            i += 1
            while i < len(path) and path[i] == "'":
                lab += "'"
                i += 1
            out.append(lab)
        return out
    return [_ALIASES.get(p, p) for p in path]


def _path_key(path):
    """A hashable description of ``path``: ``("labels", labels)`` or ``("points", array bytes)``."""
    if isinstance(path, str) or (isinstance(path, (list, tuple)) and path and all(isinstance(p, str) for p in path)):
        return ("labels", tuple(_labels(path)))
    from .validation import real_array

    pts = real_array(path, "path points")
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"a path is labels (e.g. 'GMKG') or an array of points of shape (m, 2); got shape "
                         f"{pts.shape}")
    return ("points", np.ascontiguousarray(pts).tobytes())


def bz_path(lattice: Lattice, path="GMKG", n=200) -> xr.DataArray:
    """Wavevectors along a path through labelled points or given vertices, spaced evenly in |q|.

    Parameters
    ----------
    lattice : Lattice
    path : str, sequence of str, or array_like (m, 2)
        Labels of :func:`high_symmetry_points`, e.g. ``"GMKG"`` or ``["G", "K'", "M"]``; or
        the Cartesian vertices themselves (each labelled by the high-symmetry point it
        is, else ``q0``, ``q1``, … by position).
    n : int
        Number of points (each segment gets intervals in proportion to its length, at
        least one; exactly ``n`` points unless there are more segments than ``n - 1``).

    Returns
    -------
    xarray.DataArray, dims ("q", "xy")
        Cartesian wavevectors; coords ``s`` (cumulative path length along ``q``), ``xy``.
        attrs ``path``, ``ticks`` (s at each vertex) and ``tick_labels`` (space-separated).
        The construction is cached per (lattice, path, n); each call returns new arrays.
    """
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    q, s, ticks, labels = _path_arrays(lattice, _path_key(path), int(n))
    var = xr.Variable(("q", "xy"), q.copy(), fastpath=True)
    # the xy index is shared (immutable), its variable is this result's own (attrs, encoding)
    coords = {"s": xr.Variable(("q",), s.copy(), fastpath=True), "xy": own_index_variable(_xy_index()[1])}
    out = xr.DataArray(var, coords=coords, name="q", indexes={"xy": _xy_index()[0]}, fastpath=True)
    out.attrs.update(path="".join(labels), ticks=ticks.copy(), tick_labels=" ".join(labels))
    return out


@cached(maxsize=4)
def _xy_index():
    import pandas as pd
    from xarray.core.indexes import PandasIndex

    # a pandas Index: from a numpy array xarray's duck-array checks import dask (_layout._range_index)
    idx = PandasIndex(pd.Index(np.array(["x", "y"])), "xy")
    return idx, idx.create_variables()["xy"]


def _vertices(lattice, key):
    """Vertex labels and coordinates (m, 2) of a path key."""
    kind, value = key
    if kind == "points":
        verts = np.frombuffer(value, dtype=float).reshape(-1, 2)
        try:
            named = high_symmetry_points(lattice)
        except ValueError:
            named = {"G": (0.0, 0.0)}
        scale = max(float(np.abs(reciprocal_vectors(lattice)).max()), np.finfo(float).tiny)
        labels = []
        for i, v in enumerate(verts):
            hit = [k for k, p in named.items() if np.all(np.abs(np.asarray(p) - v) <= 1e-12 * scale)]
            labels.append(hit[0] if hit else f"q{i}")
        return labels, verts
    labels = list(value)
    pts = high_symmetry_points(lattice)
    bad = [lab for lab in labels if lab not in pts]
    if bad:
        raise ValueError(f"unknown path label(s) {bad} for lattice {lattice.name!r}; known: {sorted(pts)}")
    return labels, np.array([pts[lab] for lab in labels], dtype=float).reshape(-1, 2)


@cached(maxsize=256)
def _path_arrays(lattice, key, n):
    """``(q (n, 2), s (n,), ticks, labels)`` of a path (read-only: the cache hands them out)."""
    labels, verts = _vertices(lattice, key)
    if len(labels) < 2:
        raise ValueError(f"a path needs at least two labels, got {labels}")
    unit = _unit_reciprocal(lattice)[1]
    verts = verts / unit  # O(1) numbers for any length scale
    seg = np.linalg.norm(np.diff(verts, axis=0), axis=1)
    if np.any(seg == 0):
        raise ValueError(f"path {labels} repeats a point in consecutive labels")
    # largest-remainder apportionment of the n - 1 intervals, at least one per segment
    share = (n - 1) * seg / seg.sum()
    counts = np.maximum(1, np.floor(share).astype(int))
    for i in np.argsort(-(share - np.floor(share))):
        if counts.sum() >= n - 1:
            break
        counts[i] += 1
    qs, s = [], []
    s0 = 0.0
    for i, m in enumerate(counts):
        t = np.arange(m) / m
        qs.append(verts[i] + t[:, None] * (verts[i + 1] - verts[i]))
        s.append(s0 + t * seg[i])
        s0 += seg[i]
    qs.append(verts[-1:])
    s.append([s0])
    q = np.concatenate(qs) * unit
    s = np.concatenate([np.asarray(x) * unit for x in s])
    ticks = np.concatenate([[0.0], np.cumsum(seg * unit)])
    return q, s, ticks, tuple(labels)


def fold(lattice: Lattice, q):
    """Map wavevectors (..., 2) into the first Brillouin zone (subtracting the nearest G).

    First the integer part of the coordinates in the reduced basis ``u``, ``v``
    (``q = a u + b v``: ``q - rint(a) u - rint(b) v``, any multiple of G), then the nearest of
    the 25 vectors ``i u + j v`` (|i|, |j| <= 2). Both steps round G to a few ulps of
    |G_x| + |G_y| (``accuracy.FOLD_C``). ``_nearkernel._fold`` is the same arithmetic.
    """
    G, scale = _fold_vectors(lattice)
    q = np.asarray(q, dtype=float) / scale
    u0, u1, v0, v1 = G[17, 0], G[17, 1], G[13, 0], G[13, 1]  # u = G[17] (i = 1), v = G[13] (j = 1)
    det = u0 * v1 - u1 * v0
    a = _rint((q[..., 0] * v1 - q[..., 1] * v0) / det)
    b = _rint((u0 * q[..., 1] - u1 * q[..., 0]) / det)
    # inf - inf: a non-finite q folds to NaN; beyond |a| ~ 2^51 (no fractional part left) the
    # remainder may be huge and its squared distances overflow (as q itself did before)
    with np.errstate(invalid="ignore", over="ignore"):
        out = np.stack([q[..., 0] - (a * u0 + b * v0), q[..., 1] - (a * u1 + b * v1)], axis=-1)
        for _ in range(3):  # one step inside the reduced cell; repeat for safety
            d = np.linalg.norm(out[..., None, :] - G, axis=-1)
            out = out - G[np.argmin(d, axis=-1)]
    return out * scale


#: 1.5 * 2**52: x + M - M rounds |x| < 2**51 to an integer in float arithmetic alone (the same
#: bits in numba and numpy, no integer conversion to overflow; inf/NaN pass through)
_RINT_M = 6755399441055744.0


def _rint(x):
    """Round half to even of floats; |x| >= 2**51 is an integer already."""
    with np.errstate(invalid="ignore"):
        return np.where(np.abs(x) < 2.0**51, (x + _RINT_M) - _RINT_M, x)


@cached(maxsize=256)
def _fold_vectors(lattice):
    """The 25 reciprocal vectors ``i u + j v`` (|i|, |j| <= 2, reduced basis) in units of
    ``scale``, and ``scale`` (``G[17] = u``, ``G[13] = v``)."""
    b, scale = _unit_reciprocal(lattice)
    u, v = _reduced(b)
    return np.array([i * u + j * v for i in range(-2, 3) for j in range(-2, 3)]), scale


def bz_grid(lattice: Lattice, n=64, *, folded=True) -> xr.DataArray:
    """A uniform ``n`` x ``n`` grid of one reciprocal cell, Γ included.

    Points are ``q = (i/n) b1 + (j/n) b2``; with ``folded`` each is mapped into the first
    Brillouin zone, which samples the zone uniformly (every point carries weight 1/n²).

    Returns
    -------
    xarray.DataArray, dims ("q1", "q2", "xy")
        Coords ``f1``, ``f2`` (the fractions i/n, j/n) and ``xy``.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    f = np.arange(n) / n
    b = reciprocal_vectors(lattice)
    q = f[:, None, None] * b[0] + f[None, :, None] * b[1]
    if folded:
        q = fold(lattice, q)
    return xr.DataArray(q, dims=("q1", "q2", "xy"), coords={"f1": ("q1", f), "f2": ("q2", f), "xy": ["x", "y"]},
                        name="q", attrs={"grid": f"{n}x{n}", "folded": int(folded)})
