"""A library of lattices of odd springs: one small factory each.

Geometry is exact (sympy). Each factory states its orientation, because the
high-symmetry points of :func:`oddbands.high_symmetry_points` follow it.
"""
from __future__ import annotations

import sympy as sp

from .lattice import Bond, Lattice, Site, _number

__all__ = ["triangular", "honeycomb", "square", "kagome"]

_S3 = sp.sqrt(3)


def triangular(a=1):
    """Triangular lattice with nearest-neighbour odd springs ``k``, ``ko``.

    ``a1 = a (1, 0)``, ``a2 = a (1/2, √3/2)``; one site; bonds along ``a1``, ``a2`` and
    ``a2 - a1`` (the orientation of the paper's SI matrix A(q)). Lattice spacing ``a``.
    """
    a = _number(a, "lattice spacing a")
    return Lattice(
        vectors=((a, 0), (a / 2, a * _S3 / 2)),
        sites=(Site("A", (0, 0)),),
        bonds=(Bond("A", "A", (1, 0)), Bond("A", "A", (0, 1)), Bond("A", "A", (-1, 1))),
        name="triangular",
    )


def honeycomb(a=1, *, nnn=True):
    """Honeycomb lattice, NN springs ``k1``, ``ko1`` and NNN springs ``k2``, ``ko2``.

    The default ``a = 1`` is the lattice constant, i.e. the *next-nearest-neighbour*
    distance; the NN distance is ``a/√3``. This is the length scale (and the cell, site
    placement and orientation) of the paper's printed honeycomb D(q) (SI Eq. ``hondyn``):
    ``a1 = a (0, 1)``, ``a2 = a (√3/2, -1/2)``, site A at the origin and site B at
    ``a (√3/6, -1/2)``, so one NN bond points along ``-x``. Moduli are scale-free in 2D;
    pass ``a=sqrt(3)`` for a unit NN distance.

    Parameters
    ----------
    a : number
        Lattice constant (NNN distance).
    nnn : bool
        Include the next-nearest-neighbour springs (two triangular sublattices).
    """
    a = _number(a, "lattice constant a")
    nn = (Bond("A", "B", (0, 0), "k1", "ko1"), Bond("A", "B", (1, 0), "k1", "ko1"),
          Bond("A", "B", (0, -1), "k1", "ko1"))
    second = tuple(
        Bond(s, s, cell, "k2", "ko2") for s in ("A", "B") for cell in ((1, 0), (0, 1), (1, 1))
    )
    return Lattice(
        vectors=((0, a), (a * _S3 / 2, -a / 2)),
        sites=(Site("A", (0, 0)), Site("B", (a * _S3 / 6, -a / 2))),
        bonds=nn + (second if nnn else ()),
        name="honeycomb" if nnn else "honeycomb-nn",
    )


def square(a=1, *, diagonals=False):
    """Square lattice, ``a1 = a (1, 0)``, ``a2 = a (0, 1)``.

    Without diagonals the springs are ``k``, ``ko``; with diagonals the edges are ``k1``,
    ``ko1`` and the diagonals ``k2``, ``ko2``.
    """
    a = _number(a, "lattice spacing a")
    if not diagonals:
        bonds = (Bond("A", "A", (1, 0)), Bond("A", "A", (0, 1)))
    else:
        bonds = (Bond("A", "A", (1, 0), "k1", "ko1"), Bond("A", "A", (0, 1), "k1", "ko1"),
                 Bond("A", "A", (1, 1), "k2", "ko2"), Bond("A", "A", (-1, 1), "k2", "ko2"))
    return Lattice(
        vectors=((a, 0), (0, a)),
        sites=(Site("A", (0, 0)),),
        bonds=bonds,
        name="square-diagonals" if diagonals else "square",
    )


def kagome(a=1):
    """Kagome lattice with NN odd springs ``k``, ``ko``; lattice constant ``a``.

    ``a1 = a (1, 0)``, ``a2 = a (1/2, √3/2)``; sites at ``0``, ``a1/2``, ``a2/2``; bond
    length ``a/2``.
    """
    a = _number(a, "lattice constant a")
    a1, a2 = (a, 0), (a / 2, a * _S3 / 2)
    half = lambda v: (v[0] / 2, v[1] / 2)  # noqa: E731
    return Lattice(
        vectors=(a1, a2),
        sites=(Site("A", (0, 0)), Site("B", half(a1)), Site("C", half(a2))),
        bonds=(
            Bond("A", "B"), Bond("A", "C"), Bond("B", "C"),
            Bond("B", "A", (1, 0)), Bond("C", "A", (0, 1)), Bond("C", "B", (-1, 1)),
        ),
        name="kagome",
    )


#: Factories by name, for the command line.
LIBRARY = {
    "triangular": triangular,
    "honeycomb": honeycomb,
    "square": square,
    "square-diagonals": lambda: square(diagonals=True),
    "kagome": kagome,
}
