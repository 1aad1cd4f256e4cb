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


# -- deferred library lattices: the same value as the eager build, in every attribute -------------
from fractions import Fraction  # noqa: E402
import pickle  # noqa: E402

from oddbands import library  # noqa: E402
from oddbands.library import trusted_bond  # noqa: E402
from helpers import pretend_edited  # noqa: E402

# 23 and the random rationals: float(23*sqrt(3)/2) at 53 bits is 1 ulp off the correctly
# rounded value (~3% of rationals are); the eager build must round as the deferred one does
_RNG = np.random.default_rng(2026)
CONSTANTS = (1, 2, -3, 23, Fraction(3, 7), Fraction(-5, 11), 10**40, Fraction(1, 10**40), np.int64(5)) + tuple(
    Fraction(int(_RNG.integers(1, 10**6)), int(_RNG.integers(1, 10**6))) for _ in range(12))
FACTORIES = {"triangular": library.triangular, "honeycomb": library.honeycomb,
             "honeycomb-nn": lambda a: library.honeycomb(a, nnn=False), "square": library.square,
             "square-diagonals": lambda a: library.square(a, diagonals=True), "kagome": library.kagome}


def _is_deferred(lat):
    return "sites" not in vars(lat)


@pytest.mark.parametrize("name", sorted(FACTORIES))
@pytest.mark.parametrize("a", CONSTANTS, ids=str)
def test_a_deferred_lattice_is_the_eager_one_in_every_attribute(name, a):
    lazy, eager = FACTORIES[name](a), library._EXACT[name](a)  # _EXACT: the sympy build itself
    assert _is_deferred(lazy) and not _is_deferred(eager)
    # float geometry first, bit for bit, before the exact geometry exists
    np.testing.assert_array_equal(lazy.float_vectors(), eager.float_vectors())
    np.testing.assert_array_equal(lazy.float_positions(), eager.float_positions())
    assert (lazy.name, lazy.bonds, lazy.site_names, lazy.n_sites, lazy.dim, lazy.parameters, lazy.families) == \
        (eager.name, eager.bonds, eager.site_names, eager.n_sites, eager.dim, eager.parameters, eager.families)
    assert hash(lazy) == hash(eager) and _is_deferred(lazy)  # the hash needs no geometry
    assert lazy == eager and eager == lazy and not _is_deferred(lazy)  # equality against a hand-built one builds it
    assert repr(lazy) == repr(eager) and lazy.vectors == eager.vectors and lazy.sites == eager.sites
    assert all(lazy.bond_vector(b) == eager.bond_vector(b) for b in eager.bonds)
    assert lazy.area == eager.area and [lazy.site_index(s) for s in lazy.site_names] == list(range(lazy.n_sites))
    assert ob.dynamical_matrix(lazy) == ob.dynamical_matrix(eager)


def test_deferred_float_geometry_is_correctly_rounded():
    # the reference rounds an mpmath value at 200 bits (independent of the integer-root method)
    import mpmath

    rng = np.random.default_rng(7)
    with mpmath.workprec(200):
        for _ in range(300):
            a = Fraction(int(rng.integers(-10**12, 10**12)) or 1, int(rng.integers(1, 10**12)))
            for c, r in ((Fraction(1, 2), 3), (Fraction(1, 6), 3), (Fraction(-1, 4), 3), (Fraction(3, 2), 1)):
                exact = mpmath.mpf(c.numerator) / c.denominator * mpmath.sqrt(r) * a.numerator / a.denominator
                assert library._surd(c, r, a) == float(exact), (a, c, r)


@pytest.mark.parametrize("a", [1, Fraction(3, 7)], ids=str)
def test_the_kernel_key_of_a_deferred_lattice_is_the_eager_ones(a):
    from oddbands import fast

    lazy = ob.honeycomb(a)
    key = fast.lattice_key(lazy)
    eager = ob.honeycomb(sp.Rational(a.numerator, a.denominator) if isinstance(a, Fraction) else sp.Integer(a))
    assert not _is_deferred(eager) and fast.lattice_key(eager) == key  # the factory call, however a is given
    lazy.vectors  # building the exact geometry does not change the key
    assert fast.lattice_key(lazy) == key and fast.cache_key("bloch", lazy) == fast.cache_key("bloch", eager)
    assert fast.lattice_key(ob.honeycomb(2 * a)) != key and fast.lattice_key(ob.honeycomb(a, nnn=False)) != key
    assert fast.lattice_key(ob.honeycomb(float(a))) != key  # a float constant is another exact lattice
    # a lattice built by hand keys on its exact geometry (srepr), as before
    hand = Lattice(eager.vectors, eager.sites, eager.bonds, name=eager.name)
    assert hand == lazy and fast.lattice_key(hand).startswith(sp.srepr(tuple(eager.vectors)))


def test_deferred_lattices_compare_pickle_and_stay_frozen():
    a, b = ob.triangular(), ob.triangular(Fraction(1))
    assert a == b and _is_deferred(a) and _is_deferred(b)  # one factory call: no geometry built
    assert ob.triangular() != ob.square() and ob.honeycomb(1) != ob.honeycomb(2)
    back = pickle.loads(pickle.dumps(ob.kagome()))
    assert _is_deferred(back) and back == library._EXACT["kagome"](1) and back.sites == ob.kagome().sites
    with pytest.raises(AttributeError):
        ob.honeycomb().vectors = ((1, 0), (0, 1))
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        ob.honeycomb().nonsense
    assert {ob.honeycomb(): 1}[library._EXACT["honeycomb"](1)] == 1


def test_the_library_bonds_pass_the_bond_checks():
    # deferred lattices build their bonds without the checks (which read sympy's namespace)
    for specs in library._BONDS.values():
        for spec in specs:
            assert trusted_bond(*spec) == Bond(*spec)


@pytest.mark.parametrize("bad, error", [(0, LatticeError), ("1", TypeError), (True, TypeError),
                                        (float("nan"), LatticeError), (None, TypeError)])
def test_factories_refuse_bad_constants_as_before(bad, error):
    for factory in (ob.triangular, ob.honeycomb, ob.square, ob.kagome):
        with pytest.raises(error):
            factory(bad)


def test_constants_outside_the_deferred_range_build_eagerly():
    for a in (2.5, sp.sqrt(2), 2**500, Fraction(1, 2**500)):
        lat = ob.honeycomb(a)
        assert not _is_deferred(lat) and lat.float_vectors()[0, 1] == float(a)


def test_the_lazy_build_hands_every_thread_the_same_geometry():
    # a thread whose lookup failed before another finished the build must still get the geometry
    # (deterministic form of the race: the build done, then the fallback reached anyway)
    lat = ob.honeycomb(3)
    vectors = lat.vectors
    assert Lattice.__getattr__(lat, "sites") is lat.sites and Lattice.__getattr__(lat, "vectors") is vectors
    from concurrent.futures import ThreadPoolExecutor

    fresh = ob.kagome(Fraction(5, 3))
    assert _is_deferred(fresh)
    with ThreadPoolExecutor(8) as pool:
        got = list(pool.map(lambda _: (fresh.sites, fresh.vectors), range(32)))
    assert all(s is got[0][0] and v is got[0][1] for s, v in got)


def test_lattices_of_one_topology_hash_apart_and_equal_ones_alike():
    # the hash holds the correctly rounded float geometry: consistent with ==, and it separates
    # lattice constants (it was name, bonds and site names only: every triangular(a) collided)
    import subprocess
    import sys

    lats = [ob.triangular(a) for a in (1, 2, 3, Fraction(1, 3), 23)] + [library._EXACT["triangular"](a) for a in (2, 23)]
    assert len({hash(x) for x in lats[:5]}) == 5
    assert hash(lats[5]) == hash(lats[1]) and hash(lats[6]) == hash(lats[4])  # eager == deferred
    hand = Lattice(lats[5].vectors, lats[5].sites, lats[5].bonds, name=lats[5].name)
    assert hand == lats[1] and hash(hand) == hash(lats[1])
    # a pickle does not carry this process's hash to another (string hashes are salted)
    lat = ob.honeycomb(Fraction(3, 5))
    hash(lat)
    code = ("import pickle, sys; from fractions import Fraction; import oddbands as ob; "
            "lat = pickle.loads(sys.stdin.buffer.read()); print(hash(lat) == hash(ob.honeycomb(Fraction(3, 5))))")
    out = subprocess.run([sys.executable, "-c", code], input=pickle.dumps(lat), capture_output=True, check=True)
    assert out.stdout.strip() == b"True"


BOND_FACTORIES = {"triangular": ob.triangular, "honeycomb": ob.honeycomb,
                  "honeycomb-nn": lambda a: ob.honeycomb(a, nnn=False), "square": ob.square,
                  "square-diagonals": lambda a: ob.square(a, diagonals=True), "kagome": ob.kagome}


@pytest.mark.parametrize("a", [1, 3, Fraction(7, 5), 23, Fraction(1, 3)])
@pytest.mark.parametrize("name", sorted(BOND_FACTORIES))
def test_library_float_bond_vectors_are_the_exact_ones_correctly_rounded(name, a):
    """A deferred library lattice gives its rest bond vectors as floats from its factory's table
    (no sympy): each the exact head - tail + cell vector, correctly rounded (at a = 23 plain
    float() of the sympy value is 1 ulp off for some)."""
    from oddbands.lattice import correctly_rounded

    lat = BOND_FACTORIES[name](a)
    assert lat._recipe.float_bonds is not None  # the sympy-free route is the one tested
    exact = np.array([[correctly_rounded(c) for c in lat.bond_vector(b)] for b in lat.bonds])
    assert lat.float_bond_vectors().tobytes() == exact.tobytes()
    assert lat._recipe.build().float_bond_vectors().tobytes() == exact.tobytes()


def test_the_exact_number_helpers_are_reexported_from_lattice_their_home():
    # lattice.py was split (its size): _exact holds the number helpers; every name is still
    # importable from lattice as the same object, and LatticeError reprs and pickles as lattice's
    import pickle

    from oddbands import _exact, lattice

    for name in ("LatticeError", "correctly_rounded", "_number", "_vector"):
        assert getattr(lattice, name) is getattr(_exact, name), name
    assert lattice.__all__ == ["Site", "Bond", "Lattice", "LatticeError", "mirrored", "rotated"]
    err = pickle.loads(pickle.dumps(LatticeError("bad cell")))
    assert type(err) is LatticeError and str(err) == "bad cell"
    assert f"{LatticeError.__module__}.{LatticeError.__qualname__}" == "oddbands.lattice.LatticeError"
    with pytest.raises(LatticeError, match=r"position of site 'A'\[1\] must be finite"):
        Site("A", (0, math.inf))


@pytest.mark.parametrize("name", ["lattice.py", "_exact.py", "library.py"])
def test_library_recipe_fingerprint_changes_with_every_source_of_the_geometry(monkeypatch, name):
    # a library lattice's kernel key holds this digest: an edit to any file that turns a
    # factory call into geometry (the number helpers split into _exact included) must change it
    from oddbands import library

    library.source_fingerprint.cache_clear()
    before = library.source_fingerprint()
    pretend_edited(monkeypatch, name)
    try:
        library.source_fingerprint.cache_clear()
        assert library.source_fingerprint() != before
    finally:
        monkeypatch.undo()
        library.source_fingerprint.cache_clear()
    assert library.source_fingerprint() == before
