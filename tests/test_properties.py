"""Property tests over random lattices (hypothesis): the identities hold for any geometry."""
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from helpers import assert_same_spectrum, translations

import oddbands as ob
from oddbands.lattice import LatticeError, mirrored
from oddbands.numeric import numeric_dynamical_matrix, reference_dynamical_matrix
from oddbands import conventions

coord = st.floats(-1.5, 1.5, allow_nan=False, allow_infinity=False)


@st.composite
def lattices(draw):
    a1 = (draw(st.floats(0.5, 2.0)), draw(st.floats(-0.5, 0.5)))
    a2 = (draw(st.floats(-1.0, 1.0)), draw(st.floats(0.5, 2.0)))
    n = draw(st.integers(1, 3))
    sites = [ob.Site(f"s{i}", (0, 0) if i == 0 else (draw(coord) * 0.5, draw(coord) * 0.5)) for i in range(n)]
    nb = draw(st.integers(n, 2 * n + 2))
    fam = draw(st.integers(1, 2))
    bonds, keys = [], set()
    for _ in range(nb):
        t, h = draw(st.integers(0, n - 1)), draw(st.integers(0, n - 1))
        cell = (draw(st.integers(-1, 1)), draw(st.integers(-1, 1)))
        f = draw(st.integers(1, fam))
        b = ob.Bond(f"s{t}", f"s{h}", cell, f"k{f}", f"ko{f}")
        if b.key() in keys:
            continue
        keys.add(b.key())
        bonds.append(b)
    try:
        lat = ob.Lattice((a1, a2), sites, bonds, name="random")
    except LatticeError:
        assume(False)
    # keep geometry well separated (no near-coincident sites or hair-thin bonds)
    d = [np.hypot(*map(float, lat.bond_vector(b))) for b in lat.bonds]
    assume(min(d) > 0.05)
    return lat


def params_for(lat, rng, odd=True):
    return {p: (rng.uniform(-2, 2) if odd else 0.0) if p.startswith("ko") else rng.uniform(0.1, 2)
            for p in lat.parameters}


SETTINGS = settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(lattices(), st.integers(0, 2**32 - 1))
def test_random_lattice_identities(lat, seed):
    rng = np.random.default_rng(seed)
    f = numeric_dynamical_matrix(lat)
    p = params_for(lat, rng)
    q = rng.uniform(-6, 6, size=(6, 2))
    D = f(q, **p)
    # D(0) kills translations; D(-q) = D(q)*
    np.testing.assert_allclose(f(np.zeros(2), **p) @ translations(lat), 0, atol=1e-12)
    np.testing.assert_allclose(f(-q, **p), np.conj(D), atol=1e-12)
    # tr D does not see ko
    p0 = {k: (0.0 if k.startswith("ko") else v) for k, v in p.items()}
    np.testing.assert_allclose(np.trace(D, axis1=-2, axis2=-1), np.trace(f(q, **p0), axis1=-2, axis2=-1), atol=1e-12)
    # Hermitian PSD without odd springs
    D0 = f(q, **p0)
    np.testing.assert_allclose(D0, np.conj(np.swapaxes(D0, -1, -2)), atol=1e-12)
    assert np.linalg.eigvalsh(D0).min() > -1e-10
    # linear in the constants
    p2 = params_for(lat, rng)
    psum = {k: p[k] + p2[k] for k in p}
    np.testing.assert_allclose(f(q, **psum), D + f(q, **p2), atol=1e-12)
    # fast = reference loop, both gauges
    for gauge in conventions.GAUGES:
        fg = numeric_dynamical_matrix(lat, gauge)
        for qq in q[:3]:
            np.testing.assert_allclose(fg(qq, **p), reference_dynamical_matrix(lat, qq, gauge, **p), atol=1e-12)


@pytest.mark.slow  # 25 random lattices, each a cold kernel generation (~45 s); the sibling below runs 6
@SETTINGS
@given(lattices(), st.integers(0, 2**32 - 1))
def test_random_lattice_mirror_and_spectrum(lat, seed):
    _check_mirror_and_spectrum(lat, seed)


@settings(SETTINGS, max_examples=6)
@given(lattices(), st.integers(0, 2**32 - 1))
def test_random_lattice_mirror_and_spectrum_few(lat, seed):
    """The same property on 6 derandomized random lattices (the slow test above runs 25)."""
    _check_mirror_and_spectrum(lat, seed)


def _check_mirror_and_spectrum(lat, seed):
    """D of the mirrored lattice at the mirrored q is P D(q; ko -> -ko) P, and so are the spectra."""
    rng = np.random.default_rng(seed)
    p = params_for(lat, rng)
    flipped = {k: (-v if k.startswith("ko") else v) for k, v in p.items()}
    P = np.kron(np.eye(lat.n_sites), np.diag([-1.0, 1.0]))
    q = rng.uniform(-6, 6, size=2)
    Dm = numeric_dynamical_matrix(mirrored(lat))(q * [-1, 1], **p)
    np.testing.assert_allclose(Dm, P @ numeric_dynamical_matrix(lat)(q, **flipped) @ P, atol=1e-12)
    # mirrored spectra are identical with ko -> -ko
    a = ob.spectrum(mirrored(lat), q * [-1, 1], **p).eigenvalue.values
    b = ob.spectrum(lat, q, **flipped).eigenvalue.values
    assert_same_spectrum(a, b, atol=1e-10 * max(1, np.abs(b).max()))
