"""Fast paths against the general solver and a 50-digit reference."""
import mpmath
import numpy as np
import pytest
import sympy as sp
from helpers import LIBRARY, assert_same_spectrum, random_params

import oddbands as ob
from oddbands import fast


def _mp_eigs(lattice, q, params, dps=40):
    D = ob.dynamical_matrix(lattice)
    subs = {ob.qx: sp.Float(q[0], dps), ob.qy: sp.Float(q[1], dps),
            **{ob.parameter_symbol(p): sp.Float(v, dps) for p, v in params.items()}}
    with mpmath.workdps(dps):
        M = mpmath.matrix(D.evalf(dps, subs=subs).tolist())
        return np.array([complex(e) for e in mpmath.eig(M, left=False, right=False)])


@pytest.mark.parametrize("use_numba", [False, pytest.param(True, marks=pytest.mark.skipif(
    not fast.HAVE_NUMBA, reason="numba not installed"))])
def test_closed_form_2x2_against_50_digits_and_the_general_solver(use_numba):
    lat = ob.triangular()
    rng = np.random.default_rng(51)
    q = rng.uniform(-6, 6, size=(400, 2))
    for ko in (0.0, 0.3, 1 / np.sqrt(3), 2.0, 1e6):
        p = {"k": 1.0, "ko": ko}
        lam = fast.eigenvalues_2x2(lat, q, {k: np.float64(v) for k, v in p.items()}, use_numba=use_numba)
        general = ob.spectrum(lat, q, fast=False, **p).eigenvalue.values
        # same band order (conventions item 5) and values to round-off of |λ|
        np.testing.assert_allclose(lam, general, atol=1e-13 * np.abs(general).max())
        for i in range(0, 400, 100):
            assert_same_spectrum(lam[i], _mp_eigs(lat, q[i], p), atol=1e-14 * max(1.0, np.abs(lam[i]).max()))


def test_closed_form_keeps_small_q_accuracy():
    lat = ob.triangular()
    q = 1e-8 * np.array([[0.6, 0.8]])
    lam = fast.eigenvalues_2x2(lat, q, {"k": np.float64(1.0), "ko": np.float64(0.3)})
    ref = _mp_eigs(lat, q[0], {"k": 1.0, "ko": 0.3})
    assert_same_spectrum(lam[0], ref, atol=1e-12 * np.abs(ref).max())


def test_kernel_source_contains_no_user_names():
    lat = ob.Lattice(((1, 0), (0, 1)), (ob.Site("A", (0, 0)),),
                     (ob.Bond("A", "A", (1, 0), "math", "out"), ob.Bond("A", "A", (0, 1), "math", "out")))
    src = fast.kernel_source(lat)
    assert "math.sin" in src and " out" not in src.replace("OUT", "")
    if fast.HAVE_NUMBA:
        lam = fast.eigenvalues_2x2(lat, np.array([[0.3, 1.2]]), {"math": np.float64(1.0), "out": np.float64(0.4)})
        ref = ob.spectrum(lat, [0.3, 1.2], fast=False, math=1.0, out=0.4).eigenvalue.values
        np.testing.assert_allclose(lam[0], ref, atol=1e-14)


@pytest.mark.parametrize("name", ["honeycomb", "honeycomb-nn", "kagome"])
def test_real_form_of_inversion_symmetric_lattices(name):
    lat = LIBRARY[name]
    assert fast.inversion_permutation(lat) is not None
    Dr, S = fast.real_form(lat)
    assert all(e.is_real is not False and sp.im(e) == 0 for e in Dr)
    rng = np.random.default_rng(52)
    params = random_params(lat, rng)
    q = rng.uniform(-5, 5, size=(60, 2))
    f = ob.numeric_dynamical_matrix(lat, "site")
    Snum = np.array(S.evalf(), dtype=complex)
    Dreal = fast.real_matrices(lat, q, {k: np.float64(v) for k, v in params.items()})
    np.testing.assert_allclose(Snum @ Dreal @ np.linalg.inv(Snum), f(q, **params), atol=1e-13)
    a = ob.spectrum(lat, q, vectors=True, **params)
    b = ob.spectrum(lat, q, vectors=True, fast=False, **params)
    for i in range(len(q)):
        assert_same_spectrum(a.eigenvalue.values[i], b.eigenvalue.values[i], atol=1e-12)
    D = ob.numeric_dynamical_matrix(lat)(q, **params)
    np.testing.assert_allclose(D @ a.right.values, a.right.values * a.eigenvalue.values[:, None, :], atol=1e-11)


def test_no_real_form_without_inversion():
    base = ob.honeycomb()
    bonds = [b if b.k == "k1" else ob.Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}") for b in base.bonds]
    lat = ob.Lattice(base.vectors, base.sites, bonds, name="staggered")
    assert fast.inversion_permutation(lat) is None
    with pytest.raises(ValueError, match="no inversion"):
        fast.real_form(lat)
    # and the spectrum falls back to the general solver
    p = dict(k1=1.0, ko1=0.2, k2A=0.3, ko2A=0.25, k2B=0.3, ko2B=-0.1)
    a = ob.spectrum(lat, [[0.4, 1.1]], **p).eigenvalue.values
    b = ob.spectrum(lat, [[0.4, 1.1]], fast=False, **p).eigenvalue.values
    np.testing.assert_array_equal(a, b)


def test_threaded_chunks_equal_one_chunk(monkeypatch):
    import sys

    mod = sys.modules["oddbands.spectra"]
    lat = ob.honeycomb()
    p = dict(k1=1.0, k2=0.3, ko1=0.3, ko2=0.09)
    q = np.random.default_rng(53).uniform(-5, 5, size=(3000, 2))
    ref = ob.spectrum(lat, q, **p).eigenvalue.values
    monkeypatch.setattr(mod, "CHUNK", 256)
    monkeypatch.setattr(mod, "THREADS", 2)
    np.testing.assert_array_equal(ob.spectrum(lat, q, **p).eigenvalue.values, ref)
