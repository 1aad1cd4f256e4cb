"""Brillouin zone: reciprocal vectors, named points, paths and grids."""
import numpy as np
import pytest
from helpers import LIBRARY

import oddbands as ob
from oddbands.bz import brillouin_zone, fold, reciprocal_vectors


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_reciprocal_vectors(name):
    lat = LIBRARY[name]
    np.testing.assert_allclose(lat.float_vectors() @ reciprocal_vectors(lat).T, 2 * np.pi * np.eye(2), atol=1e-13)


def test_triangular_points_follow_its_orientation():
    pts = ob.high_symmetry_points(ob.triangular())
    np.testing.assert_allclose(pts["K"], (4 * np.pi / 3, 0), atol=1e-14)
    np.testing.assert_allclose(pts["M"], (np.pi, np.pi / np.sqrt(3)), atol=1e-14)
    assert pts["G"] == (0.0, 0.0)


def test_square_points():
    pts = ob.high_symmetry_points(ob.square(a=2))
    np.testing.assert_allclose(pts["X"], (np.pi / 2, 0), atol=1e-14)
    np.testing.assert_allclose(pts["M"], (np.pi / 2, np.pi / 2), atol=1e-14)


@pytest.mark.parametrize("name", ["triangular", "honeycomb", "kagome"])
def test_hexagonal_points_are_zone_corners_and_edge_midpoints(name):
    lat = LIBRARY[name]
    b = reciprocal_vectors(lat)
    G = np.array([i * b[0] + j * b[1] for i in range(-2, 3) for j in range(-2, 3) if (i, j) != (0, 0)])
    pts = {k: np.array(v) for k, v in ob.high_symmetry_points(lat).items()}
    dist = lambda p: np.sort(np.linalg.norm(p - G, axis=1))  # noqa: E731
    # K is equidistant from Γ and two other reciprocal points (a corner), M from one (an edge)
    np.testing.assert_allclose(dist(pts["K"])[:2], np.linalg.norm(pts["K"]), rtol=1e-12)
    np.testing.assert_allclose(dist(pts["M"])[0], np.linalg.norm(pts["M"]), rtol=1e-12)
    assert dist(pts["M"])[1] > np.linalg.norm(pts["M"]) * 1.01
    # |K| = 4π/(3a) and |M| = 2π/(√3 a) with a = |a1|
    a = np.linalg.norm(lat.float_vectors()[0])
    np.testing.assert_allclose(np.linalg.norm(pts["K"]), 4 * np.pi / (3 * a), rtol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(pts["M"]), 2 * np.pi / (np.sqrt(3) * a), rtol=1e-13)
    # M lies on an edge that ends at K
    assert np.linalg.norm(pts["K"] - pts["M"]) == pytest.approx(np.linalg.norm(pts["K"]) / 2, rel=1e-12)
    assert len(brillouin_zone(lat)) == 6


def test_path_coordinates_and_ticks():
    lat = ob.triangular()
    p = ob.bz_path(lat, "GMKG", 100)
    s = p.s.values
    assert np.all(np.diff(s) > 0) and p.dims == ("q", "xy")
    pts = ob.high_symmetry_points(lat)
    ticks = p.attrs["ticks"]
    assert p.attrs["tick_labels"] == "G M K G"
    for t, lab in zip(ticks, "GMKG"):
        i = int(np.argmin(np.abs(s - t)))
        np.testing.assert_allclose(p.values[i], pts[lab], atol=1e-12)
        assert abs(s[i] - t) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(np.diff(p.values, axis=0), axis=1), np.diff(s), rtol=1e-12)
    assert len(s) == 100
    q2 = ob.bz_path(lat, ["G", "K'", "M"], 20)
    assert q2.attrs["tick_labels"] == "G K' M"
    assert ob.bz_path(lat, "ΓK'M", 20).attrs["path"] == "GK'M"


def test_bad_paths_raise_clear_errors():
    with pytest.raises(ValueError, match=r"unknown path label\(s\) \['X'\]"):
        ob.bz_path(ob.triangular(), "GXM")
    with pytest.raises(ValueError, match="at least two"):
        ob.bz_path(ob.triangular(), "G")
    with pytest.raises(ValueError, match="repeats"):
        ob.bz_path(ob.triangular(), "GGM")
    with pytest.raises(ValueError, match="oblique"):
        oblique = ob.Lattice(((1, 0), (0.3, 0.9)), (ob.Site("A", (0, 0)),), (ob.Bond("A", "A", (1, 0)),))
        ob.high_symmetry_points(oblique)


@pytest.mark.parametrize("name", ["triangular", "honeycomb", "square"])
def test_grid_is_in_the_first_zone_and_uniform(name):
    lat = LIBRARY[name]
    n = 12
    g = ob.bz_grid(lat, n)
    q = g.values.reshape(-1, 2)
    b = reciprocal_vectors(lat)
    G = np.array([i * b[0] + j * b[1] for i in range(-2, 3) for j in range(-2, 3)])
    d = np.linalg.norm(q[:, None, :] - G[None], axis=-1)
    assert np.all(np.linalg.norm(q, axis=1) <= d.min(axis=1) + 1e-9)  # closest to Γ
    # uniform sampling: Σ_q e^{iq·R} = 0 for every lattice vector R that is not a
    # multiple of n cells, and the folding (q -> q - G) does not change e^{iq·R}
    A = lat.float_vectors()
    for cell in [(1, 0), (0, 1), (2, -3), (5, 5)]:
        R = np.array(cell) @ A
        assert abs(np.exp(1j * q @ R).sum()) < 1e-10
    assert abs(np.exp(1j * q @ (n * A[0])).sum() - n * n) < 1e-9


def test_fold_maps_equivalent_points_together():
    lat = ob.triangular()
    b = reciprocal_vectors(lat)
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(fold(lat, q + 2 * b[0] - b[1]), q, atol=1e-12)


@pytest.mark.parametrize("name", ["triangular", "honeycomb", "square"])
def test_fold_is_complete_far_from_the_first_zone(name):
    # q = m b1 + n b2 + δ with |m|, |n| up to 1e6: the fold must return δ (the point of the first
    # zone), whatever the multiple, up to the rounding of G (a few ulps of |G|: accuracy.FOLD_C);
    # the exact G here is m b1 + n b2 of the float b, so the reference is independent of fold
    lat = LIBRARY[name]
    b = reciprocal_vectors(lat)
    d = np.array([0.013, -0.021]) * np.abs(b).max()
    for m, n in [(7, 0), (0, -9), (100, 3), (-12345, 678), (10**6, -10**6 + 1), (10**7, 0)]:
        G = m * b[0] + n * b[1]
        got = fold(lat, G + d)
        assert np.all(np.abs(got - d) <= 16 * np.finfo(float).eps * np.abs(G).sum()), (m, n, got, d)


def test_an_array_of_points_is_a_path():
    lat = ob.triangular()
    pts = ob.high_symmetry_points(lat)
    verts = np.array([pts["G"], pts["M"], pts["K"], pts["G"]])
    a = ob.bz_path(lat, verts, 40)
    b = ob.bz_path(lat, "GMKG", 40)
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.s.values, b.s.values)
    assert a.attrs["tick_labels"] == "G M K G"  # vertices that are named points take the name
    other = ob.bz_path(lat, [[0.0, 0.0], [1.0, 0.5]], 5)
    assert other.attrs["tick_labels"] == "G q1"
    np.testing.assert_allclose(other.values[-1], [1.0, 0.5])
    # and bands takes it: the spectrum along the path is the labelled one
    ba = ob.bands(lat, verts, 40, k=1.0, ko=0.5)
    np.testing.assert_array_equal(ba.eigenvalue.values, ob.bands(lat, "GMKG", 40, k=1.0, ko=0.5).eigenvalue.values)
    with pytest.raises(ValueError, match="shape"):
        ob.bz_path(lat, np.zeros((3, 3)), 10)
