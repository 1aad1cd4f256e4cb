"""Lattice value objects: validation with clear errors, derived geometry, the library."""
import math

import numpy as np
import pytest
import sympy as sp

import oddbands as ob
from oddbands.lattice import LatticeError
from oddbands import Bond, Lattice, Site


def tri(bonds, vectors=((1, 0), (0.5, math.sqrt(3) / 2)), sites=(Site("A", (0, 0)),)):
    return Lattice(vectors=vectors, sites=sites, bonds=bonds)


def test_zero_length_bond():
    with pytest.raises(LatticeError, match="zero length"):
        tri([Bond("A", "A", (0, 0))])
    with pytest.raises(LatticeError, match="zero length"):
        Lattice(((1, 0), (0, 1)), (Site("A", (0, 0)), Site("B", (1, 0))), (Bond("A", "B", (-1, 0)),))


def test_bond_to_unknown_site():
    with pytest.raises(LatticeError, match="unknown site 'B'"):
        tri([Bond("A", "B", (1, 0))])


def test_duplicate_bond_including_the_reversed_spelling():
    with pytest.raises(LatticeError, match="duplicate bond"):
        tri([Bond("A", "A", (1, 0)), Bond("A", "A", (1, 0))])
    with pytest.raises(LatticeError, match="duplicate bond"):
        tri([Bond("A", "A", (1, 0)), Bond("A", "A", (-1, 0))])


@pytest.mark.parametrize("vectors", [((1, 0), (2, 0)), ((0, 0), (0, 1)), ((1, 1e-14), (1, 0))])
def test_degenerate_primitive_vectors(vectors):
    with pytest.raises(LatticeError, match="degenerate"):
        tri([Bond("A", "A", (1, 0))], vectors=vectors)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_geometry(bad):
    with pytest.raises(LatticeError, match="finite"):
        tri([Bond("A", "A", (1, 0))], vectors=((bad, 0), (0, 1)))
    with pytest.raises(LatticeError, match="finite"):
        Site("A", (0, bad))


def test_strings_are_never_parsed_as_numbers():
    with pytest.raises(TypeError, match="real number"):
        Site("A", ("0", 0))
    with pytest.raises(TypeError, match="real number"):
        ob.triangular(a="__import__('os').system('true')")


def test_symbolic_geometry_is_rejected():
    with pytest.raises(LatticeError, match="free symbols"):
        Site("A", (sp.Symbol("a"), 0))


def test_parameter_names_must_be_consistent_per_family():
    with pytest.raises(LatticeError, match="one pair per bond family"):
        tri([Bond("A", "A", (1, 0), "k", "ko"), Bond("A", "A", (0, 1), "k", "kx")])
    with pytest.raises(LatticeError, match="both as k and as ko"):
        tri([Bond("A", "A", (1, 0), "k", "ko"), Bond("A", "A", (0, 1), "ko", "kz")])
    with pytest.raises(LatticeError, match="shared"):
        tri([Bond("A", "A", (1, 0), "k1", "ko"), Bond("A", "A", (0, 1), "k2", "ko")])
    with pytest.raises(LatticeError, match="identifier"):
        Bond("A", "A", (1, 0), "k 1", "ko")
    with pytest.raises(LatticeError, match="reserved"):
        Bond("A", "A", (1, 0), "qx", "ko")
    with pytest.raises(LatticeError, match="different names"):
        Bond("A", "A", (1, 0), "k", "k")
    with pytest.raises(LatticeError, match="integers"):
        Bond("A", "A", (0.5, 0))


def test_duplicate_site_names_and_empty_lattices():
    with pytest.raises(LatticeError, match="duplicate site"):
        Lattice(((1, 0), (0, 1)), (Site("A", (0, 0)), Site("A", (0.5, 0))), (Bond("A", "A", (1, 0)),))
    with pytest.raises(LatticeError, match="at least one bond"):
        tri([])


def test_rest_length_is_geometric_and_exact():
    lat = ob.honeycomb()
    lengths = {b.k: sp.sqrt(sum(c**2 for c in lat.bond_vector(b))) for b in lat.bonds}
    assert sp.simplify(lengths["k1"] - 1 / sp.sqrt(3)) == 0  # NN = a/√3 with a = 1
    assert sp.simplify(lengths["k2"] - 1) == 0  # NNN = a
    lat3 = ob.honeycomb(a=sp.sqrt(3))
    assert all(sp.simplify(sum(c**2 for c in lat3.bond_vector(b)) - 1) == 0 for b in lat3.bonds if b.k == "k1")


def test_library_parameters_and_coordination():
    assert ob.triangular().parameters == ("k", "ko")
    assert ob.honeycomb().parameters == ("k1", "k2", "ko1", "ko2")
    assert ob.honeycomb(nnn=False).parameters == ("k1", "ko1")
    assert ob.square(diagonals=True).parameters == ("k1", "k2", "ko1", "ko2")
    assert ob.kagome().parameters == ("k", "ko")
    # coordination: each site of the triangular lattice has 6 neighbours, kagome 4
    for lat, z in [(ob.triangular(), 6), (ob.kagome(), 4), (ob.honeycomb(nnn=False), 3)]:
        for s in lat.sites:
            ends = sum((b.tail == s.name) + (b.head == s.name) for b in lat.bonds)
            assert ends == z
    # all kagome bonds have length a/2, all triangular bonds length a
    for lat, ell in [(ob.kagome(), sp.Rational(1, 2)), (ob.triangular(), 1)]:
        for b in lat.bonds:
            assert sp.simplify(sum(c**2 for c in lat.bond_vector(b)) - ell**2) == 0


def test_areas():
    assert sp.simplify(ob.triangular().area - sp.sqrt(3) / 2) == 0
    assert ob.square(a=2).area == 4
    np.testing.assert_allclose(float(ob.honeycomb().area), math.sqrt(3) / 2)


def test_lattices_are_hashable_values():
    assert ob.triangular() == ob.triangular() and hash(ob.triangular()) == hash(ob.triangular())
    with pytest.raises(AttributeError):
        ob.triangular().name = "x"
