r"""Strips (ribbons): a lattice periodic along one lattice vector, finite across it.

A strip along the primitive lattice vector :math:`\mathbf T = n_1\mathbf a_1 + n_2\mathbf a_2`
(``gcd(n1, n2) = 1``) is ``width`` copies of the primitive cell stacked along a
complementary vector :math:`\mathbf S = m_1\mathbf a_1 + m_2\mathbf a_2` with
:math:`n_1 m_2 - n_2 m_1 = 1` (so :math:`\mathbf T, \mathbf S` span the same lattice).

**The same assembly as the bulk.** The strip is itself a :class:`~oddbands.Lattice`: its
supercell has the vectors :math:`(\mathbf T, W\mathbf S)`, its sites are the basis sites
of the ``width`` cells (``"A[j]"`` is site A of transverse cell ``j``) and its bonds are
the lattice's bonds between them, each with a cell offset :math:`(\alpha, 0)` along
:math:`\mathbf T` only. Its D is :func:`oddbands.dynamical_matrix` of that lattice, so no
force law is written here; the cell-gauge Bloch phases are :math:`e^{i\alpha q_\parallel
|\mathbf T|}`, so D depends on :math:`\mathbf q = q_\parallel\hat{\mathbf T}` only.

**Termination.** Each basis site is moved by a whole :math:`\mathbf S` so that its
transverse coordinate (along the unit normal :math:`\hat{\mathbf n}\perp\mathbf T` with
:math:`\mathbf S\cdot\hat{\mathbf n} > 0`) lies in ``[h0, h0 + w)``, ``h0`` the lowest
site and :math:`w = \mathbf S\cdot\hat{\mathbf n}` the width of one cell: the same rule as
:func:`oddbands.sample.finite_sample` (edges are rows of particles). For the honeycomb
this gives zigzag edges along ``"zigzag"`` (lower edge A sites, upper edge B sites, each
with one NN bond cut) and rows of dimers along ``"armchair"``. ``edges="free"``: every
bond that crosses the cut is removed. ``edges="clamped"``: the cells beyond the cut are
present but held fixed (u = 0), so a cut bond still pulls on its inner end: D is the
principal block of the wider supercell on the free sites.

:mod:`oddbands.strips` re-exports :class:`Strip` and :func:`strip` and computes on them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._cache import cached
from .lattice import Bond, Lattice, LatticeError, Site

__all__ = ["Strip", "strip", "EDGES"]

#: Edge conditions of :func:`strip`.
EDGES = ("free", "clamped")


@dataclass(frozen=True, eq=False)
class Strip:
    """A ribbon of a lattice, built by :func:`strip`.

    Attributes
    ----------
    lattice : Lattice
        The bulk lattice.
    direction : tuple of int
        ``(n1, n2)``: :math:`\\mathbf T = n_1\\mathbf a_1 + n_2\\mathbf a_2`, the period.
    complement : tuple of int
        ``(m1, m2)``: :math:`\\mathbf S`, one transverse cell.
    width : int
        Number of cells across.
    edges : tuple of str
        Condition at the lower (``h`` small) and upper edge.
    supercell : Lattice
        The strip as a lattice (bonds along T only); with clamped edges it also holds the
        fixed cells beyond the cut.
    free : numpy.ndarray of int
        Indices of the supercell's sites that move (all of them for free edges).
    cell : numpy.ndarray of int, shape (n_free,)
        Transverse cell index ``j`` (0 .. width-1) of each moving site.
    h : numpy.ndarray, shape (n_free,)
        Transverse coordinate of each moving site (along the normal n̂).
    x : numpy.ndarray, shape (n_free,)
        Longitudinal coordinate (along T̂).
    period : float
        :math:`|\\mathbf T|`; the zone is :math:`q_\\parallel \\in [-\\pi/|T|, \\pi/|T|)`.
    tangent, normal : numpy.ndarray, shape (2,)
        :math:`\\hat{\\mathbf T}` and :math:`\\hat{\\mathbf n}`.
    cell_width : float
        :math:`w = \\mathbf S\\cdot\\hat{\\mathbf n}`.
    termination : str
        The rule that chose the edge rows, in words.
    """

    lattice: Lattice
    direction: tuple
    complement: tuple
    width: int
    edges: tuple
    supercell: Lattice = field(repr=False)
    free: np.ndarray = field(repr=False)
    cell: np.ndarray = field(repr=False)
    h: np.ndarray = field(repr=False)
    x: np.ndarray = field(repr=False)
    period: float
    tangent: np.ndarray = field(repr=False)
    normal: np.ndarray = field(repr=False)
    cell_width: float
    termination: str = field(repr=False)

    def __repr__(self):
        return (f"Strip({self.lattice.name!r}, direction={self.direction}, width={self.width}, "
                f"edges={self.edges}, sites={self.n_sites})")

    @property
    def name(self):
        return f"{self.lattice.name} strip {self.direction[0]},{self.direction[1]} x {self.width}"

    @property
    def n_sites(self):
        return len(self.free)

    @property
    def dim(self):
        """Size of D(q∥), ``2 * n_sites``."""
        return 2 * len(self.free)

    @property
    def parameters(self):
        return self.lattice.parameters

    def describe(self):
        """JSON-able summary (recorded in result attrs)."""
        return {"lattice": self.lattice.name, "direction": list(self.direction),
                "complement": list(self.complement), "width": self.width, "edges": list(self.edges),
                "period": self.period, "cell_width": self.cell_width, "termination": self.termination}


def _hexagonal(lattice):
    a = lattice.float_vectors()
    n1, n2 = np.linalg.norm(a, axis=1)
    cos = a[0] @ a[1] / (n1 * n2)
    return abs(n1 - n2) <= 1e-12 * n1 and abs(abs(cos) - 0.5) <= 1e-12


def _direction(lattice, direction):
    if isinstance(direction, str):
        if direction not in ("zigzag", "armchair"):
            raise LatticeError(f"unknown strip direction {direction!r}; use 'zigzag', 'armchair' "
                               "or an integer pair (n1, n2)")
        if not _hexagonal(lattice):
            raise LatticeError(f"'{direction}' is defined for hexagonal lattices (|a1| = |a2| at 60 or 120 "
                               f"degrees); {lattice.name!r} is not one: give an integer pair (n1, n2)")
        if direction == "zigzag":
            return (1, 0)
        a = lattice.float_vectors()
        # armchair: the shortest lattice vector perpendicular to a1, n a1 + 2 a2
        return (int(round(-2 * (a[0] @ a[1]) / (a[0] @ a[0]))), 2)
    try:
        items = tuple(direction)
    except TypeError:
        raise LatticeError(f"direction must be 'zigzag', 'armchair' or an integer pair, got {direction!r}") from None
    if len(items) != 2 or not all(isinstance(c, (int, np.integer)) and not isinstance(c, bool) for c in items):
        raise LatticeError(f"direction must be an integer pair (n1, n2), got {direction!r}")
    n1, n2 = (int(c) for c in items)
    g = math.gcd(n1, n2)
    if g == 0:
        raise LatticeError("direction (0, 0) is not a lattice vector")
    if g != 1:
        raise LatticeError(f"direction {(n1, n2)} is not primitive (gcd {g}); use {(n1 // g, n2 // g)}")
    return (n1, n2)


def _complement(n1, n2):
    """(m1, m2) with n1 m2 - n2 m1 = 1 (extended Euclid)."""
    def egcd(a, b):
        if b == 0:
            return (a, 1, 0)
        g, x, y = egcd(b, a % b)
        return (g, y, x - (a // b) * y)

    g, x, y = egcd(n1, n2)  # n1 x + n2 y = g = ±1
    # no check of the result: n1 m2 - n2 m1 = (n1 x + n2 y) g = g² = 1, since the only caller
    # passes a direction that _direction has made primitive (gcd 1, so Euclid ends at g = ±1)
    m2, m1 = x * g, -y * g
    return (m1, m2)


def _edges(edges):
    pair = (edges, edges) if isinstance(edges, str) else tuple(edges)
    if len(pair) != 2 or any(e not in EDGES for e in pair):
        raise LatticeError(f"edges must be one of {EDGES} or a pair of them (lower, upper), got {edges!r}")
    return pair


def strip(lattice: Lattice, direction, width: int, edges="free") -> Strip:
    r"""A strip of ``lattice`` periodic along ``direction``, ``width`` cells across.

    Parameters
    ----------
    lattice : Lattice
    direction : {"zigzag", "armchair"} or pair of int
        The period :math:`\mathbf T`: ``(n1, n2)`` means :math:`n_1\mathbf a_1 + n_2\mathbf a_2`
        (primitive, gcd 1). ``"zigzag"`` is ``a1`` and ``"armchair"`` the shortest lattice
        vector perpendicular to it, for hexagonal lattices (for the honeycomb, ``(1, 0)``
        and ``(1, 2)``: T = (0, 1) and (√3, 0)).
    width : int
        Number of cells across (each holds every basis site once).
    edges : {"free", "clamped"} or pair
        Lower and upper edge condition (see the module docstring for the termination).

    Returns
    -------
    Strip
        Accepted by :func:`oddbands.spectrum` and :func:`oddbands.bands` with a 1-D
        wavevector ``q_par`` (along T̂).

    Examples
    --------
    >>> import oddbands as ob
    >>> ob.strip(ob.honeycomb(), "zigzag", 4)
    Strip('honeycomb', direction=(1, 0), width=4, edges=('free', 'free'), sites=8)
    """
    if not isinstance(lattice, Lattice):
        raise TypeError(f"lattice must be a Lattice, got {type(lattice).__name__}")
    if not isinstance(width, (int, np.integer)) or isinstance(width, bool) or width < 1:
        raise LatticeError(f"width must be a positive integer, got {width!r}")
    width = int(width)
    n1, n2 = _direction(lattice, direction)
    m1, m2 = _complement(n1, n2)
    edges = _edges(edges)
    return _build(lattice, (n1, n2), (m1, m2), width, edges)


def _frame(T, S):
    """Period |T|, unit tangent T̂, unit normal n̂ (with S·n̂ > 0) and cell width w = S·n̂."""
    Tf = np.array([float(c) for c in T])
    Sf = np.array([float(c) for c in S])
    period = float(np.linalg.norm(Tf))
    tangent = Tf / period
    normal = np.array([-tangent[1], tangent[0]])
    if normal @ Sf < 0:
        normal = -normal
    return period, tangent, normal, float(normal @ Sf)


def _hops(lattice, shift, direction, complement):
    """Each bond as (bond, alpha, beta): its cell offset alpha T + beta S after the sites'
    shifts by whole S (integer coordinates in the (T, S) basis, which has determinant 1)."""
    (n1, n2), (m1, m2) = direction, complement
    hops = []
    for b in lattice.bonds:
        it, ih = lattice.site_index(b.tail), lattice.site_index(b.head)
        c1 = b.cell[0] + (shift[ih] - shift[it]) * m1
        c2 = b.cell[1] + (shift[ih] - shift[it]) * m2
        hops.append((b, c1 * m2 - c2 * m1, -c1 * n2 + c2 * n1))
    return hops


def _cells_and_bonds(lattice, pos, S, hops, width, edges):
    """Transverse cells present (with clamped edges also the fixed ones beyond the cut), the
    strip's sites (``"A[j]"``) and its bonds, all along T only."""
    reach = max(abs(beta) for _, _, beta in hops)
    lo = -reach if edges[0] == "clamped" else 0
    hi = width + reach if edges[1] == "clamped" else width
    cells = range(lo, hi)
    sites = [Site(f"{s.name}[{j}]", (p[0] + j * S[0], p[1] + j * S[1]))
             for j in cells for s, p in zip(lattice.sites, pos)]
    bonds = []
    for j in cells:
        for b, alpha, beta in hops:
            j2 = j + beta
            if j2 not in cells or not (0 <= j < width or 0 <= j2 < width):
                continue  # crosses a free cut, or joins two fixed sites (no force on a moving one)
            bonds.append(Bond(f"{b.tail}[{j}]", f"{b.head}[{j2}]", (alpha, 0), b.k, b.ko))
    return cells, sites, bonds


def _termination(sites, free, hh, complement, w, edges):
    """The termination rule and the outermost rows it left, in words."""
    rows = [sorted({sites[i].name.split("[")[0] for i, v in zip(free, hh) if abs(v - ref) < 1e-9})
            for ref in (hh.min(), hh.max())]
    return (f"sites moved by whole S = {complement[0]} a1 + {complement[1]} a2 into one cell width w = {w:.6g} "
            f"above the lowest site; outermost rows: lower {rows[0]}, upper {rows[1]}; edges {edges[0]}/{edges[1]}")


@cached(maxsize=64)
def _build(lattice, direction, complement, width, edges):
    T = lattice.cell_vector(direction)
    S = lattice.cell_vector(complement)
    period, tangent, normal, w = _frame(T, S)
    # termination: every site moved by whole S into [h0, h0 + w)
    f = lattice.float_positions() @ normal / w
    shift = np.floor(f - f.min() + 1e-9).astype(int)
    pos = [(s.position[0] - k * S[0], s.position[1] - k * S[1]) for s, k in zip(lattice.sites, shift)]
    cells, sites, bonds = _cells_and_bonds(lattice, pos, S, _hops(lattice, shift, direction, complement), width, edges)
    if not bonds:
        raise LatticeError(f"a strip of width {width} along {direction} of {lattice.name!r} has no bonds")
    n = lattice.n_sites
    super_ = Lattice(vectors=(T, (len(cells) * S[0], len(cells) * S[1])), sites=tuple(sites), bonds=tuple(bonds),
                     name=f"{lattice.name}-strip-{direction[0]},{direction[1]}-x{width}-{edges[0]}-{edges[1]}")
    free = np.arange((0 - cells.start) * n, (width - cells.start) * n)
    P = np.array([[float(c) for c in s.position] for s in sites])[free]
    for a in (tangent, normal):
        a.setflags(write=False)
    out = Strip(lattice=lattice, direction=direction, complement=complement, width=width, edges=edges,
                supercell=super_, free=free, cell=np.repeat(np.arange(width), n), h=P @ normal, x=P @ tangent,
                period=period, tangent=tangent, normal=normal, cell_width=w,
                termination=_termination(sites, free, P @ normal, complement, w, edges))
    for arr in (out.free, out.cell, out.h, out.x):
        arr.setflags(write=False)
    return out
