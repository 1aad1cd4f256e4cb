r"""Finite samples of a lattice: the particles, the springs and the Bloch waves a box allows.

A :class:`Sample` is :math:`N_1\times N_2` copies of a cell of a :class:`~oddbands.Lattice`
(its primitive cell, or the smallest axis-aligned rectangular supercell), periodic or
open along each of the two cell directions. It is a frozen value: particle reference
positions :math:`\mathbf r_p`, the basis site and primitive cell :math:`\mathbf n_p` of
each particle, and one entry per spring (tail, head, rest vector). Every spring of the
lattice whose two ends are in the sample is in it once; at an open edge the springs that
would leave the sample are cut. The forces on the particles are in :mod:`oddbands.forces`.

On a periodic sample a Bloch wave :math:`\mathbf u_p = \mathbf v_{s(p)}\,e^{i\mathbf q\cdot
\mathbf R_p}` (``conventions`` item 3, cell gauge, :math:`\mathbf R_p = \mathbf n_p\cdot
(\mathbf a_1, \mathbf a_2)`) at a wavevector the box allows, :math:`\mathbf q\cdot\mathbf
L_j \in 2\pi\mathbb Z`, obeys :math:`(D\mathbf u)_p = (D(\mathbf q)\mathbf v)_{s(p)}
e^{i\mathbf q\cdot\mathbf R_p}`: the finite sample is tied to the symbolic D(q).
Allowed wavevectors are labelled by integers :math:`(m_1, m_2)`,
:math:`\mathbf q = m_1\mathbf B_1 + m_2\mathbf B_2` with :math:`\mathbf B_i\cdot\mathbf L_j
= 2\pi\delta_{ij}` the reciprocal vectors of the box (:func:`wavevector`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from . import conventions
from ._cache import cached
from .lattice import Lattice
from .numeric import as_wavevectors

__all__ = [
    "Sample", "SampleError", "finite_sample", "rectangular_supercell", "edge_sites",
    "wavevector", "wavevector_index", "allowed_wavevectors", "bloch_wave", "check_displacement",
]

#: Cell choices of :func:`finite_sample`.
CELLS = ("primitive", "rectangular")

#: Relative tolerance for "same coordinate" when grouping particles into edge layers.
LAYER_RTOL = 1e-9

class SampleError(ValueError):
    """A finite sample that cannot be built or does not allow the requested operation."""


def _readonly(a):
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Sample:
    """A finite piece of a lattice: N1 x N2 cells, periodic or open along each cell vector.

    Build with :func:`finite_sample`. All arrays are read-only.

    Attributes
    ----------
    lattice : Lattice
        The lattice the sample is cut from (its primitive description).
    cells : tuple of int
        ``(N1, N2)``, in units of the sample's cell.
    periodic : tuple of bool
        Periodicity along the first and second cell vector.
    cell : str
        ``"primitive"`` or ``"rectangular"``.
    supercell : numpy.ndarray of int, shape (2, 2)
        Rows: the sample's cell vectors in units of the primitive vectors (identity for
        ``"primitive"``).
    box : numpy.ndarray, shape (2, 2)
        Rows :math:`\\mathbf L_1 = N_1\\mathbf c_1`, :math:`\\mathbf L_2 = N_2\\mathbf c_2`
        (Cartesian); the period along the periodic directions, the extent of the tiling
        along open ones.
    positions : numpy.ndarray, shape (N, 2)
        Rest positions :math:`\\mathbf r_p`.
    basis : numpy.ndarray of int, shape (N,)
        Index of each particle's site in ``lattice.sites``.
    cell_index : numpy.ndarray of int, shape (N, 2)
        Primitive cell :math:`\\mathbf n_p` of each particle
        (:math:`\\mathbf r_p = \\mathbf n_p\\cdot(\\mathbf a_1, \\mathbf a_2) + \\boldsymbol\\tau_{s(p)}`).
        Particles are ordered by primitive cell, sites inner: particle ``c * n_sites + s``
        is site ``s`` of primitive cell ``c`` (modulo box vectors: each particle is moved
        by whole box vectors into the box, so its ``cell_index`` may differ from that of
        the other sites of its cell by a box vector).
    tail, head : numpy.ndarray of int, shape (B,)
        Particles joined by each spring.
    rest : numpy.ndarray, shape (B, 2)
        Rest bond vectors (head minus tail, minimum image).
    family : numpy.ndarray of int, shape (B,)
        Index of each spring's family in ``list(lattice.families)``.
    """

    lattice: Lattice
    cells: tuple
    periodic: tuple
    cell: str
    supercell: np.ndarray
    box: np.ndarray
    positions: np.ndarray
    basis: np.ndarray
    cell_index: np.ndarray
    tail: np.ndarray
    head: np.ndarray
    rest: np.ndarray
    family: np.ndarray

    def __repr__(self):
        per = " x ".join("periodic" if p else "open" for p in self.periodic)
        return (f"Sample({self.lattice.name!r}, cells={self.cells}, {per}, cell={self.cell!r}, "
                f"particles={self.n_particles}, springs={self.n_bonds})")

    @property
    def n_particles(self):
        return len(self.positions)

    @property
    def n_bonds(self):
        return len(self.tail)

    @property
    def dim(self):
        """Number of degrees of freedom, ``2 * n_particles``."""
        return 2 * len(self.positions)

    @property
    def fully_periodic(self):
        return all(self.periodic)

    @property
    def reciprocal(self):
        r"""Rows :math:`\mathbf B_i` with :math:`\mathbf B_i\cdot\mathbf L_j = 2\pi\delta_{ij}`."""
        return 2 * np.pi * np.linalg.inv(self.box).T

    @property
    def n_cells(self):
        """Number of primitive cells in the sample."""
        return self.n_particles // self.lattice.n_sites

    def describe(self):
        """The sample as a small JSON-able dict (recorded in result attrs)."""
        return {"lattice": self.lattice.name, "cells": list(self.cells),
                "periodic": [bool(p) for p in self.periodic], "cell": self.cell,
                "particles": self.n_particles, "springs": self.n_bonds}


def _exact_zero(x):
    return abs(float(x)) < 1e-12 and sp.simplify(x) == 0


@cached(maxsize=64)
def _rectangular_supercell(lattice, max_coefficient):
    rng = range(-max_coefficient, max_coefficient + 1)
    along = {0: [], 1: []}
    for m in ((i, j) for i in rng for j in rng if (i, j) != (0, 0)):
        v = lattice.cell_vector(m)
        for axis in (0, 1):
            other = v[1 - axis]
            if float(v[axis]) > 0 and _exact_zero(other):
                along[axis].append((float(v[axis]), m))
    if not along[0] or not along[1]:
        missing = " and ".join(ax for ax, key in (("x", 0), ("y", 1)) if not along[key])
        raise SampleError(
            f"lattice {lattice.name!r} has no lattice vector along {missing} with coefficients "
            f"|m| <= {max_coefficient}; it has no axis-aligned rectangular supercell "
            "(use cell='primitive')")
    c1 = min(along[0])[1]
    c2 = min(along[1])[1]
    return (c1, c2)


def rectangular_supercell(lattice: Lattice, max_coefficient: int = 6) -> np.ndarray:
    r"""Smallest axis-aligned rectangular cell of ``lattice``.

    Returns
    -------
    numpy.ndarray of int, shape (2, 2)
        Rows :math:`(m_1, m_2)` such that :math:`\mathbf c_1 = m_1\mathbf a_1 + m_2\mathbf
        a_2` is the shortest lattice vector along :math:`+x` and :math:`\mathbf c_2` the
        shortest along :math:`+y` (checked exactly, in sympy). For example
        ``[[1, 0], [-1, 2]]`` for :func:`~oddbands.triangular` (:math:`\mathbf c_2 = (0, \sqrt3)`)
        and ``[[1, 2], [1, 0]]`` for :func:`~oddbands.honeycomb` (:math:`\mathbf c_1 = (\sqrt3, 0)`).

    Raises
    ------
    SampleError
        If no such pair exists with coefficients up to ``max_coefficient``.
    """
    return np.array(_rectangular_supercell(lattice, int(max_coefficient)), dtype=np.int64)


def _adjugate(M):
    """Integer adjugate and |det| of an integer 2x2 matrix, with the sign folded in.

    For row vectors, ``n @ M^{-1} = (n @ adj) / det``; returns ``(adj * sign(det), |det|)``
    so that fractional coordinates are ``(n @ adj_s) / D`` with ``D > 0``.
    """
    (a, b), (c, d) = M.tolist()
    det = a * d - b * c
    if det == 0:
        raise SampleError(f"supercell matrix {M.tolist()} is singular")
    adj = np.array([[d, -b], [-c, a]], dtype=np.int64)
    return adj * (1 if det > 0 else -1), abs(det)


def _representatives(M):
    r"""Integer vectors :math:`\mathbf n` with :math:`\mathbf n M^{-1}\in[0,1)^2`.

    They are one representative of each class of :math:`\mathbb Z^2` modulo the lattice
    spanned by the rows of the integer matrix ``M``; there are :math:`|\det M|` of them.
    Returned sorted by fractional coordinate along the second row, then the first.
    """
    adj, D = _adjugate(M)
    corners = np.array([[0, 0], M[0], M[1], M[0] + M[1]])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    n1, n2 = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
    n = np.stack([n1.ravel(), n2.ravel()], axis=-1)
    g = n @ adj
    keep = np.all((g >= 0) & (g < D), axis=-1)
    n, g = n[keep], g[keep]
    order = np.lexsort((g[:, 0], g[:, 1]))
    out = n[order]
    if len(out) != D:  # a bug, not bad input
        raise RuntimeError(f"{len(out)} representatives for |det M| = {D}")
    return out


def _integer_pair(value, what):
    """``value`` as a tuple of two ints (no bools, no floats), or a SampleError saying ``what`` it must be."""
    items = tuple(value) if np.iterable(value) and not isinstance(value, (str, bytes)) else ()
    if len(items) == 2 and all(isinstance(c, (int, np.integer)) and not isinstance(c, bool) for c in items):
        return tuple(int(c) for c in items)
    raise SampleError(f"{what}, got {value!r}")


def _check_cells(cells):
    items = _integer_pair(cells, "cells must be a pair of positive integers")
    if min(items) < 1:
        raise SampleError(f"cells must be positive, got {cells!r}")
    return items


def _check_periodic(periodic):
    if isinstance(periodic, (bool, np.bool_)):
        return (bool(periodic), bool(periodic))
    try:
        items = tuple(periodic)
    except TypeError:
        raise SampleError(f"periodic must be a bool or a pair of bools, got {periodic!r}") from None
    if len(items) != 2 or not all(isinstance(p, (bool, np.bool_)) for p in items):
        raise SampleError(f"periodic must be a bool or a pair of bools, got {periodic!r}")
    return tuple(bool(p) for p in items)


def finite_sample(lattice: Lattice, cells, *, periodic=True, cell="primitive") -> Sample:
    r"""Cut an N1 x N2 sample out of ``lattice``.

    Parameters
    ----------
    lattice : Lattice
    cells : pair of int
        ``(N1, N2)`` copies of the cell along its two vectors.
    periodic : bool or pair of bool
        Periodic boundary conditions along each cell vector (a torus when both), else
        an open (free) edge there: springs that would cross it are cut.
    cell : {"primitive", "rectangular"}
        Tile the primitive cell (the box is a rhombus for hexagonal lattices) or the
        axis-aligned rectangular cell of :func:`rectangular_supercell` (the box is a
        rectangle, edges along x and y).

    Returns
    -------
    Sample

    Raises
    ------
    SampleError
        Bad ``cells``/``periodic``/``cell``; no rectangular cell; or a periodic box too
        small for the minimum-image convention (a spring longer than half the box
        along a periodic direction: its images could not be told apart).

    Examples
    --------
    >>> import oddbands as ob
    >>> from oddbands.sample import finite_sample
    >>> finite_sample(ob.honeycomb(), (4, 3), periodic=False, cell="rectangular")
    Sample('honeycomb', cells=(4, 3), open x open, cell='rectangular', particles=48, springs=163)
    """
    if not isinstance(lattice, Lattice):
        raise TypeError(f"lattice must be a Lattice, got {type(lattice).__name__}")
    cells = _check_cells(cells)
    periodic = _check_periodic(periodic)
    if cell not in CELLS:
        raise SampleError(f"unknown cell {cell!r}; choose one of {CELLS}")
    M = np.eye(2, dtype=np.int64) if cell == "primitive" else rectangular_supercell(lattice)
    Mbox = np.diag(cells).astype(np.int64) @ M
    box = Mbox @ lattice.float_vectors()
    cell_index, basis, positions = _particles(lattice, M, Mbox, box)
    tail, head, rest, family = _springs(lattice, cells, cell, periodic, Mbox, box, cell_index, basis)
    return Sample(
        lattice=lattice, cells=cells, periodic=periodic, cell=cell,
        supercell=_readonly(M), box=_readonly(box), positions=_readonly(positions),
        basis=_readonly(basis), cell_index=_readonly(cell_index), tail=_readonly(tail),
        head=_readonly(head), rest=_readonly(rest), family=_readonly(family),
    )


def _particles(lattice, M, Mbox, box):
    """(cell_index (N, 2), basis (N,), positions (N, 2)): one particle per (primitive cell in the box, site)."""
    a = lattice.float_vectors()
    tau = lattice.float_positions()
    ns = lattice.n_sites
    ncell = _representatives(Mbox)
    cell_index = np.repeat(ncell, ns, axis=0)
    basis = np.tile(np.arange(ns), len(ncell))
    positions = cell_index @ a + tau[basis]
    # Then each particle is moved by whole box vectors into the half-open box
    # [o, o + L1) x [o, o + L2), o at the lowest particle of the first cell: the sample's
    # edges are then rows of particles (e.g. the honeycomb's armchair dimers), not the
    # ragged outline of whole primitive cells. Periodic images are unaffected.
    frac = positions @ np.linalg.inv(box)
    first = np.all(_representatives(M)[:, None, :] == ncell[None, :, :], axis=-1).any(axis=0)
    origin = frac[np.repeat(first, ns)].min(axis=0) - 1e-9
    shift = np.floor(frac - origin).astype(np.int64)
    return cell_index - shift @ Mbox, basis, positions - shift @ box


def _lookup_keys(Mbox, periodic, ns):
    """A key function (cell coordinate (n, 2), site) -> int, unique per particle.

    Along periodic directions the coordinate is reduced modulo the box, along open ones it
    is kept as it is (offset to stay non-negative).
    """
    adj, D = _adjugate(Mbox)

    def keys(cells, s):
        g = cells @ adj
        for j in range(2):
            g[:, j] = np.mod(g[:, j], D) if periodic[j] else g[:, j] + 2 * D
        return (g[:, 0] * 4 * D + g[:, 1]) * ns + s

    return keys


def _springs(lattice, cells, cell, periodic, Mbox, box, cell_index, basis):
    """(tail, head, rest, family) of every spring with both ends in the sample, bond by bond."""
    keys = _lookup_keys(Mbox, periodic, lattice.n_sites)
    key_p = keys(cell_index, basis)
    order = np.argsort(key_p)
    sorted_keys = key_p[order]
    if len(np.unique(sorted_keys)) != len(sorted_keys):
        raise RuntimeError("two particles of the sample share a lookup key")  # a bug, not bad input
    recip = 2 * np.pi * np.linalg.inv(box).T
    tails, heads, rests, fams = [], [], [], []
    fam_names = list(lattice.families)
    for bond in lattice.bonds:
        s_t, s_h = lattice.site_index(bond.tail), lattice.site_index(bond.head)
        d = np.array([float(c) for c in lattice.bond_vector(bond)])
        frac = recip @ d / (2 * np.pi)
        for j in range(2):
            if periodic[j] and abs(frac[j]) >= 0.5 - 1e-9:
                raise SampleError(
                    f"periodic box {cells} ({cell} cells) is too small for the minimum-image "
                    f"convention: bond {bond} spans {abs(frac[j]):.3g} of box vector L{j + 1} "
                    "(must be < 1/2); use more cells")
        t_idx = np.flatnonzero(basis == s_t)
        key = keys(cell_index[t_idx] + np.array(bond.cell), s_h)
        pos = np.minimum(np.searchsorted(sorted_keys, key), len(sorted_keys) - 1)
        inside = sorted_keys[pos] == key  # all of them on a torus; an open edge cuts the rest
        t_idx, pos = t_idx[inside], pos[inside]
        h_idx = order[pos]
        if np.any(h_idx == t_idx):
            raise SampleError(f"bond {bond} joins a particle to its own image; use more cells")
        tails.append(t_idx)
        heads.append(h_idx)
        rests.append(np.broadcast_to(d, (len(t_idx), 2)))
        fams.append(np.full(len(t_idx), fam_names.index(bond.k)))
    tail = np.concatenate(tails)
    if len(tail) == 0:
        raise SampleError(f"sample {cells} of {lattice.name!r} has no springs")
    return tail, np.concatenate(heads), np.concatenate(rests), np.concatenate(fams)


def edge_sites(sample: Sample, edge: str, layers: int = 1) -> np.ndarray:
    r"""Particles in the outermost ``layers`` rows of particles along an open edge.

    ``"bottom"``/``"top"`` are the two edges parallel to :math:`\mathbf L_1` (the
    extremes of the coordinate along the in-plane normal to :math:`\mathbf L_1`),
    ``"left"``/``"right"`` the two parallel to :math:`\mathbf L_2`. A row is a set of
    particles with the same coordinate (to ``LAYER_RTOL`` of the box size).

    Returns
    -------
    numpy.ndarray of int
        Particle indices, sorted.

    Raises
    ------
    SampleError
        The sample is periodic across that edge, or an unknown edge name.
    """
    names = {"bottom": (0, 0), "top": (0, 1), "left": (1, 0), "right": (1, 1)}
    if edge not in names:
        raise SampleError(f"unknown edge {edge!r}; choose one of {list(names)}")
    if not isinstance(layers, (int, np.integer)) or layers < 1:
        raise SampleError(f"layers must be a positive integer, got {layers!r}")
    along, far = names[edge]
    # edges parallel to L1 are crossed by periodicity along L2, and vice versa
    if sample.periodic[1 - along]:
        raise SampleError(f"sample is periodic along L{2 - along}: it has no {edge!r} edge")
    L = sample.box[along]
    normal = np.array([-L[1], L[0]]) / np.linalg.norm(L)
    other = sample.box[1 - along]
    if normal @ other < 0:
        normal = -normal
    h = sample.positions @ normal
    tol = LAYER_RTOL * np.abs(sample.box).max()
    levels = np.sort(h)
    distinct = levels[np.concatenate([[True], np.diff(levels) > tol])]
    chosen = distinct[-layers:] if far else distinct[:layers]
    lo, hi = chosen.min() - tol, chosen.max() + tol
    return np.flatnonzero((h >= lo) & (h <= hi))


def _as_index(q_index):
    return np.array(_integer_pair(q_index, "q_index must be a pair of integers (m1, m2)"))


def wavevector(sample: Sample, q_index) -> np.ndarray:
    r"""Cartesian :math:`\mathbf q = m_1\mathbf B_1 + m_2\mathbf B_2` for ``q_index = (m1, m2)``.

    Only fully periodic samples have Bloch waves. For a primitive N1 x N2 sample,
    :math:`\mathbf B_j = \mathbf b_j/N_j`.
    """
    if not sample.fully_periodic:
        raise SampleError("only a fully periodic sample has Bloch waves; build it with periodic=True")
    return _as_index(q_index) @ sample.reciprocal


def wavevector_index(sample: Sample, q, atol=1e-9) -> np.ndarray:
    r"""The integers :math:`(m_1, m_2)` of an allowed Cartesian wavevector.

    Raises
    ------
    SampleError
        ``q`` is not allowed by the box: :math:`\mathbf q\cdot\mathbf L_j/2\pi` is not an
        integer (to ``atol``).
    """
    if not sample.fully_periodic:
        raise SampleError("only a fully periodic sample has Bloch waves; build it with periodic=True")
    q = as_wavevectors(q)
    if q.shape != (2,):
        raise SampleError(f"give one wavevector of shape (2,), got shape {q.shape}")
    m = sample.box @ q / (2 * np.pi)
    r = np.round(m)
    if np.max(np.abs(m - r)) > atol:
        raise SampleError(
            f"q = {q.tolist()} is not allowed by the periodic box {sample.cells} ({sample.cell} cells): "
            f"q·L/2π = {m.tolist()} must be integers")
    return r.astype(np.int64)


def allowed_wavevectors(sample: Sample):
    r"""Every Bloch wavevector of a periodic sample, one per class modulo the reciprocal lattice.

    Returns
    -------
    q_index : numpy.ndarray of int, shape (n_cells, 2)
    q : numpy.ndarray, shape (n_cells, 2)
        Cartesian, ``q = q_index @ sample.reciprocal``; as many as primitive cells.
    """
    if not sample.fully_periodic:
        raise SampleError("only a fully periodic sample has Bloch waves; build it with periodic=True")
    Mbox = np.diag(sample.cells).astype(np.int64) @ sample.supercell
    # q·L_j = 2π m_j and q = κ·b give Mbox κ = m: classes of m modulo the columns of Mbox
    m = _representatives(Mbox.T)
    return m, m @ sample.reciprocal


def bloch_wave(sample: Sample, q, vector) -> np.ndarray:
    r"""Complex displacement :math:`\mathbf u_p = \mathbf v_{s(p)} e^{i\mathbf q\cdot\mathbf R_p}`.

    Parameters
    ----------
    q : array_like, shape (2,)
        An allowed wavevector (checked).
    vector : array_like, shape (2 n_sites,)
        Bloch amplitude in the cell gauge, index ``2 s + i`` (a column of ``right`` from
        :func:`oddbands.spectrum` with ``gauge="cell"``).

    Returns
    -------
    numpy.ndarray, complex, shape (N, 2)
    """
    wavevector_index(sample, q)
    v = np.asarray(vector, dtype=complex)
    if v.shape != (sample.lattice.dim,):
        raise SampleError(f"vector must have shape ({sample.lattice.dim},), got {v.shape}")
    R = sample.cell_index @ sample.lattice.float_vectors()
    phase = conventions.bloch_phase(np.asarray(q, float), R)
    return v.reshape(-1, 2)[sample.basis] * phase[:, None]


def check_displacement(sample, u, name="u"):
    """``u`` as a float (N, 2) array of finite values, or a SampleError naming ``name``."""
    try:
        u = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        raise SampleError(f"{name} must be real numbers of shape ({sample.n_particles}, 2)") from None
    if u.shape != (sample.n_particles, 2):
        raise SampleError(f"{name} must have shape ({sample.n_particles}, 2), got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise SampleError(f"{name} has non-finite values")
    return u
