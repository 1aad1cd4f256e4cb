"""Finite samples and their force laws (oddbands.geometry, oddbands.forces; issue #5).

Checked against the symbolic D(q), a slow per-bond loop, a finite-difference Jacobian and
brute-force searches.
"""
import numpy as np
import pytest

import oddbands as ob
from oddbands import conventions
from oddbands import sample as smp
from oddbands.lattice import rotated
from oddbands.numeric import ParameterError, numeric_dynamical_matrix

from helpers import LIBRARY, random_params

TRI, HONEY = ob.triangular(), ob.honeycomb()
#: Generic parameters for the honeycomb: no symmetry makes any term vanish.
HP = dict(k1=1.0, k2=0.3, ko1=0.8, ko2=-0.2)


# ---------------------------------------------------------------------------- samples
@pytest.mark.parametrize("name", ["triangular", "honeycomb", "kagome", "square-diagonals"])
@pytest.mark.parametrize("cell", ["primitive", "rectangular"])
def test_periodic_sample_has_every_spring_once(name, cell):
    lat = LIBRARY[name]
    s = smp.finite_sample(lat, (4, 3), periodic=True, cell=cell)
    per_cell = abs(int(round(np.linalg.det(smp.rectangular_supercell(lat))))) if cell == "rectangular" else 1
    assert s.n_particles == 12 * per_cell * lat.n_sites
    assert s.n_bonds == 12 * per_cell * len(lat.bonds)
    # every rest vector is a bond vector of the lattice, and no spring is repeated
    pairs = {tuple(sorted(p)) + (tuple(np.round(np.sign(r[0]) * r, 9)),) for p, r in zip(zip(s.tail, s.head), s.rest)}
    assert len(pairs) == s.n_bonds


@pytest.mark.parametrize("name", ["triangular", "honeycomb", "kagome"])
def test_rectangular_supercell_is_axis_aligned_and_shortest(name):
    lat = LIBRARY[name]
    M = smp.rectangular_supercell(lat)
    c = M @ lat.float_vectors()
    assert abs(c[0, 1]) < 1e-14 and c[0, 0] > 0 and abs(c[1, 0]) < 1e-14 and c[1, 1] > 0
    # brute force: no shorter lattice vector lies along x or along y
    a = lat.float_vectors()
    for m1 in range(-8, 9):
        for m2 in range(-8, 9):
            v = m1 * a[0] + m2 * a[1]
            if (m1, m2) != (0, 0) and abs(v[1]) < 1e-12:
                assert abs(v[0]) >= c[0, 0] - 1e-12
            if (m1, m2) != (0, 0) and abs(v[0]) < 1e-12:
                assert abs(v[1]) >= c[1, 1] - 1e-12


def test_open_honeycomb_sample_has_straight_rows_and_a_mirror():
    s = smp.finite_sample(HONEY, (6, 3), periodic=False, cell="rectangular")
    P = s.positions
    for edge, pick in (("top", P[:, 1].max()), ("bottom", P[:, 1].min())):
        rows = smp.edge_sites(s, edge)
        assert np.allclose(P[rows, 1], pick) and len(rows) == np.isclose(P[:, 1], pick).sum()
    # the sample maps onto itself under x -> -x (about its centre): the k^o = 0 odd ratio
    # must then vanish exactly, which test_compression_* relies on
    mirrored = P * [-1, 1] + [P[:, 0].min() + P[:, 0].max(), 0]
    d = np.abs(mirrored[:, None, :] - P[None, :, :]).max(axis=-1).min(axis=1)
    assert d.max() < 1e-12


def test_sample_rejects_bad_input():
    with pytest.raises(smp.SampleError, match="too small for the minimum-image"):
        smp.finite_sample(TRI, (2, 5))
    with pytest.raises(smp.SampleError, match="positive integers"):
        smp.finite_sample(TRI, (3.0, 3))
    with pytest.raises(smp.SampleError, match="unknown cell"):
        smp.finite_sample(TRI, (3, 3), cell="hexagonal")
    with pytest.raises(smp.SampleError, match="no lattice vector along"):
        smp.finite_sample(rotated(TRI, 0.1), (3, 3), cell="rectangular")
    with pytest.raises(smp.SampleError, match="periodic along"):
        smp.edge_sites(smp.finite_sample(TRI, (3, 3)), "top")


@pytest.mark.parametrize("name", ["triangular", "honeycomb", "kagome", "square-diagonals"])
@pytest.mark.parametrize("cell", ["primitive", "rectangular"])
def test_sparse_matrix_on_a_bloch_wave_is_symbolic_D_of_q(name, cell):
    """(D u)_p = (D(q) v)_s e^{iq·R_p}: the finite sample is tied to the symbolic D(q)."""
    lat = LIBRARY[name]
    rng = np.random.default_rng(3)
    params = random_params(lat, rng)
    s = smp.finite_sample(lat, (4, 3), cell=cell)
    D = smp.force_matrix(s, **params)
    Dq = numeric_dynamical_matrix(lat)
    _, qs = smp.allowed_wavevectors(s)
    for q in qs:
        v = rng.normal(size=lat.dim) + 1j * rng.normal(size=lat.dim)
        lhs = (D @ smp.bloch_wave(s, q, v).ravel()).reshape(-1, 2)
        rhs = smp.bloch_wave(s, q, Dq(q, **params) @ v)
        # both are O(10) sums of O(1) terms: round-off
        np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_allowed_wavevectors_are_allowed_and_distinct():
    s = smp.finite_sample(HONEY, (3, 3), cell="rectangular")
    m, q = smp.allowed_wavevectors(s)
    assert len(q) == s.n_cells == 18
    for mi, qi in zip(m, q):
        np.testing.assert_array_equal(smp.wavevector_index(s, qi), mi)
    kappa = q @ HONEY.float_vectors().T / (2 * np.pi)  # primitive coordinates, distinct mod 1
    frac = np.round(np.mod(kappa, 1.0), 9) % 1.0
    assert len({tuple(f) for f in frac}) == len(q)
    with pytest.raises(smp.SampleError, match="not allowed"):
        smp.wavevector_index(s, q[1] * 0.5)
    with pytest.raises(smp.SampleError, match="fully periodic"):
        smp.allowed_wavevectors(smp.finite_sample(HONEY, (3, 3), periodic=(True, False)))


# ----------------------------------------------------------------------------- forces
def slow_forces(sample, u, params):
    """Per-bond loop, neighbours found by geometry and the nearest of 3x3 images."""
    lat = sample.lattice
    values = {p: float(v) for p, v in params.items()}
    L = sample.box
    shifts = [i * L[0] + j * L[1] for i in ((-1, 0, 1) if sample.periodic[0] else (0,))
              for j in ((-1, 0, 1) if sample.periodic[1] else (0,))]
    shifts = np.array(shifts)
    x = sample.positions + u
    F = np.zeros_like(x)
    for p in range(sample.n_particles):
        for bond in lat.bonds:
            if lat.site_index(bond.tail) != sample.basis[p]:
                continue
            d = np.array([float(c) for c in lat.bond_vector(bond)])
            target = sample.positions[p] + d
            dist = np.linalg.norm(sample.positions[:, None, :] + shifts[None] - target, axis=-1)
            dist[sample.basis != lat.site_index(bond.head)] = np.inf
            q, _ = np.unravel_index(np.argmin(dist), dist.shape)
            if dist.min() > 1e-9:
                continue  # the spring leaves an open sample
            cand = x[q] + shifts - x[p]
            dx = cand[np.argmin(np.linalg.norm(cand, axis=-1))]
            f = conventions.bond_force(dx, values[bond.k], values[bond.ko], np.linalg.norm(d))
            F[q] += f
            F[p] -= f
    return F


@pytest.mark.parametrize("lat, periodic, cell", [(TRI, True, "primitive"), (HONEY, True, "primitive"),
                                                 (HONEY, False, "rectangular"), (HONEY, (True, False), "rectangular")])
def test_vectorised_nonlinear_forces_equal_a_slow_loop(lat, periodic, cell):
    rng = np.random.default_rng(7)
    # 5 x 4 cells: every stretched spring (|Δx| < 1.5) stays inside half the box, where
    # rounding fractional coordinates and the nearest of 3 x 3 images agree
    s = smp.finite_sample(lat, (5, 4), periodic=periodic, cell=cell)
    params = random_params(lat, rng)
    u = 0.15 * rng.normal(size=(s.n_particles, 2)) + [3.0, -2.0]  # and a rigid shift: wrapping
    fast = smp.nonlinear_forces(s, u, **params)
    # same terms summed in a different order: round-off
    np.testing.assert_allclose(fast, slow_forces(s, u, params), atol=1e-12)
    # Newton's third law: no net force (but a net torque, the springs are odd)
    assert np.abs(fast.sum(axis=0)).max() < 1e-12


def test_sparse_matrix_is_the_jacobian_of_the_nonlinear_forces():
    s = smp.finite_sample(HONEY, (3, 3), periodic=False, cell="rectangular")
    D = smp.force_matrix(s, **HP).toarray()
    h = 1e-5
    J = np.empty_like(D)
    for j in range(s.dim):
        e = np.zeros(s.dim)
        e[j] = h
        J[:, j] = (smp.nonlinear_forces(s, e.reshape(-1, 2), **HP) -
                   smp.nonlinear_forces(s, -e.reshape(-1, 2), **HP)).ravel() / (2 * h)
    # central differences: truncation h^2 |F'''| ~ 1e-10, round-off eps/h ~ 1e-11
    np.testing.assert_allclose(-J, D, atol=1e-8)
    assert np.abs(D - D.T).max() > 0.1  # odd springs: D is not symmetric


def test_parameters_are_validated():
    s = smp.finite_sample(TRI, (3, 3))
    with pytest.raises(ParameterError, match="non-finite"):
        smp.force_matrix(s, k=1.0, ko=np.nan)
    with pytest.raises(ParameterError, match="no parameter"):
        smp.force_matrix(s, k=1.0, ko=0.5, kk=1.0)
    with pytest.raises(ParameterError, match="needs values"):
        smp.nonlinear_forces(s, np.zeros((9, 2)), k=1.0)
    with pytest.raises(ParameterError, match="scalar"):
        smp.force_matrix(s, k=[1.0, 2.0], ko=0.5)
