"""Finite samples, force laws, time steppers and what they measure (issue #5).

Every number is checked against something independent: the symbolic D(q), a slow
per-bond loop, a finite-difference Jacobian, a dense matrix exponential, the exact
discrete propagator, the spectrum, the continuum moduli, or a convergence order.
"""
import numpy as np
import pytest
import scipy.linalg as sla
import xarray as xr

import oddbands as ob
from oddbands import conventions, storage
from oddbands import dynamics as dyn
from oddbands import sample as smp
from oddbands.numeric import ParameterError

from helpers import LIBRARY, random_params

TRI = ob.triangular()
HONEY = ob.honeycomb()
#: The paper's Fig. 2 constants, k1^o = -6 k2^o.
FIG2 = dict(k1=9.6, k2=0.4)
#: Generic parameters for the honeycomb: no symmetry makes any term vanish.
HP = dict(k1=1.0, k2=0.3, ko1=0.8, ko2=-0.2)


def fig2(ko1):
    return dict(FIG2, ko1=ko1, ko2=-ko1 / 6)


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
        smp.finite_sample(ob.rotated(TRI, 0.1), (3, 3), cell="rectangular")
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
    Dq = ob.numeric_dynamical_matrix(lat)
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


# -------------------------------------------------------------------------- steppers
def _orders(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


@pytest.mark.parametrize("method, order", [("rk2", 2), ("rk4", 4)])
def test_convergence_order_against_the_exact_propagator(method, order):
    rng = np.random.default_rng(0)
    s = smp.finite_sample(HONEY, (4, 4))
    u0 = 1e-2 * rng.normal(size=(s.n_particles, 2))
    exact = dyn.propagate_exact(s, u0, [1.0], **HP).u.values[-1]
    errors = [np.abs(dyn.run(s, u0, dt=dt, t_final=1.0, method=method, **HP).u.values[-1] - exact).max()
              for dt in (0.04, 0.02, 0.01)]
    # the leading error term is C dt^p; the next, O(dt) smaller, shifts the measured order
    # by ~0.1 at dt = 0.04; the smallest error (~1e-9 for RK4) is far above round-off
    assert np.all(np.abs(_orders(errors) - order) < 0.15), errors


@pytest.mark.parametrize("method, order", [("rk2", 2), ("rk4", 4)])
def test_inertial_convergence_order(method, order):
    rng = np.random.default_rng(1)
    s = smp.finite_sample(TRI, (4, 4))
    u0 = 1e-2 * rng.normal(size=(s.n_particles, 2))
    v0 = 1e-2 * rng.normal(size=(s.n_particles, 2))
    kw = dict(mass=0.5, gamma=0.3, k=1.0, ko=0.6)
    exact = dyn.propagate_exact(s, u0, [1.0], v0=v0, **kw)
    errors = [np.abs(dyn.run(s, u0, v0=v0, dt=dt, t_final=1.0, method=method, **kw).u.values[-1]
                     - exact.u.values[-1]).max() for dt in (0.04, 0.02, 0.01)]
    assert np.all(np.abs(_orders(errors) - order) < 0.25), errors  # as above; ω dt up to 0.2


@pytest.mark.parametrize("method", ["rk2", "rk4"])
def test_linear_run_equals_the_exact_propagator_of_the_scheme(method):
    """The RK map on the linear law is, Bloch block by Bloch block, G(λ dt/γ)^n."""
    rng = np.random.default_rng(2)
    s = smp.finite_sample(HONEY, (3, 3), cell="rectangular")
    u0 = rng.normal(size=(s.n_particles, 2))
    run = dyn.run(s, u0, dt=0.05, n_steps=200, method=method, gamma=2.0, record_every=50, **HP)
    exact = dyn.propagate_exact(s, u0, run.time.values, method=method, dt=0.05, gamma=2.0, **HP)
    # 200 steps of O(1) round-off each, relative to |u| ~ 1
    np.testing.assert_allclose(run.u.values, exact.u.values, atol=1e-12)


def test_exact_propagator_equals_a_dense_matrix_exponential():
    rng = np.random.default_rng(4)
    s = smp.finite_sample(HONEY, (3, 3))
    u0 = rng.normal(size=(s.n_particles, 2))
    D = smp.force_matrix(s, **HP).toarray()
    ex = dyn.propagate_exact(s, u0, [0.0, 0.7, 3.0], gamma=1.5, **HP)
    for t, u in zip(ex.time.values, ex.u.values):
        ref = sla.expm(-D * t / 1.5) @ u0.ravel()  # the sparse route, not the Bloch one
        np.testing.assert_allclose(u.ravel(), ref, atol=1e-12)


# --------------------------------------------------------------------------- plane waves
def test_plane_wave_amplitude_is_the_largest_displacement_over_a_period():
    s = smp.finite_sample(HONEY, (6, 6))
    pw = dyn.plane_wave(s, (1, 2), 2, 0.3, **HP)
    # brute force over the phase of the complex mode, site by site
    phi = np.linspace(0, 2 * np.pi, 20001)
    c = float(pw.c)
    proj = pw.projector.values
    u = pw.u.values
    assert abs(np.sum(proj * u) - c) < 1e-12  # the left projection reads the amplitude back
    ds = ob.spectrum(HONEY, [[float(pw.qx), float(pw.qy)]], vectors=True, **HP)
    v = ds.right.values[0, :, 2].reshape(-1, 2)
    largest = max(np.hypot(*(c * vs[:, None] * np.exp(1j * phi)).real).max() for vs in v)
    assert abs(largest - 0.3) < 1e-7  # grid of 2e4 phases: error ~ (2π/2e4)^2
    # the projector is built on the LEFT eigenvector: it reads zero on the other bands'
    # waves at the same q (D is not normal, so a right-vector projection would not)
    for band in (0, 1, 3):
        other = dyn.plane_wave(s, (1, 2), band, 0.3, **HP)
        assert abs(np.sum(proj * other.u.values)) < 1e-12 * c
    assert abs(np.vdot(ds.right.values[0, :, 2], ds.right.values[0, :, 0])) > 1e-3  # non-orthogonal


def test_plane_wave_rejects_modes_a_real_field_cannot_carry():
    s = smp.finite_sample(TRI, (30, 30))
    with pytest.raises(smp.SampleError, match="q ≡ -q"):
        dyn.plane_wave(s, (0, 15), 1, 0.1, k=0.0, ko=1.0)  # 2q = b2
    with pytest.raises(smp.SampleError, match="pair of integers"):
        dyn.plane_wave(s, (0, 0.5), 1, 0.1, k=0.0, ko=1.0)
    with pytest.raises(smp.SampleError, match="fully periodic"):
        dyn.plane_wave(smp.finite_sample(TRI, (3, 3), periodic=False), (0, 1), 1, 0.1, k=0.0, ko=1.0)
    with pytest.raises(ParameterError):
        dyn.plane_wave_frequency(TRI, (6, 6), (0, 1), 1, 0.01, 1.0, 0.1, k=0.0, ko=np.inf)


def test_rk2_frequency_is_the_discrete_prediction_not_the_continuous_one():
    # a damped, oscillating mode at large z = λ dt/γ, where the two predictions differ
    r = dyn.plane_wave_frequency(TRI, (12, 12), (3, 2), 0, 0.05, 5.0, 0.1, "linear", k=1.0, ko=0.5)
    assert abs(complex(r.error_discrete)) < 1e-9  # round-off over 100 steps
    assert abs(complex(r.error_continuous)) > 1e-5  # so the check above can fail
    assert abs(complex(r.predicted_rk2 - r.predicted_continuous)) > 1e-5
    r4 = dyn.plane_wave_frequency(TRI, (12, 12), (3, 2), 0, 0.05, 5.0, 0.1, "linear", method="rk4",
                                 k=1.0, ko=0.5)
    assert abs(complex(r4.error_discrete)) < 1e-9
    # RK4's own error is O(z^4) where RK2's is O(z^2): far smaller
    assert abs(complex(r4.error_continuous)) < 1e-2 * abs(complex(r.error_continuous))


def test_rk2_amplifies_an_undamped_wave():
    """k = 0: λ = ±i k^o sqrt(det A) is imaginary, and |1 - z + z²/2| = (1 + θ⁴/4)^½ > 1."""
    r = dyn.plane_wave_frequency(TRI, (6, 6), (0, -1), 1, 0.2, 20.0, 0.1, "linear", k=0.0, ko=1.0)
    lam = complex(r.eigenvalue)
    assert abs(lam.real) < 1e-14 * abs(lam)
    theta = abs(lam) * 0.2
    assert abs(float(r.rk2_growth_per_step) - np.sqrt(1 + theta**4 / 4)) < 1e-15
    # it grows: Im ω > 0 measured, and it is the predicted θ⁴/(8 dt) to leading order
    assert complex(r.measured).imag > 0
    assert abs(complex(r.measured).imag - theta**4 / (8 * 0.2)) < 0.05 * theta**4 / (8 * 0.2)


def test_movie2_frequency_matches_the_spectrum():
    """Supplementary Movie 2 (30 x 30 torus, k = 0, k^o = 1, amplitude 0.2, dt = 0.005).

    A t_f = 10 run here; the full t_f = 100 is in benchmarks/bench_stepper.py. Whatever the
    measured ω lacks of -iλ/γ must be the RK2 error plus the nonlinear shift, and that
    shift, read off at amplitude 0.05, scales as amplitude² (O(amplitude⁴) correction,
    about 0.5 % at 0.2, see the next test; 10 % allowed).
    """
    args = (TRI, (30, 30), (0, -1), 1, 0.005, 10.0)
    big = dyn.plane_wave_frequency(*args, 0.2, "nonlinear", k=0.0, ko=1.0)
    small = dyn.plane_wave_frequency(*args, 0.05, "nonlinear", k=0.0, ko=1.0)
    omega = complex(big.predicted_continuous)
    assert omega.real > 0 and abs(omega.imag) < 1e-15  # phase moves along q, i.e. -y
    assert float(big.qx) == 0 and float(big.qy) < 0
    shift_big = complex(big.measured - big.predicted_rk2)
    shift_small = complex(small.measured - small.predicted_rk2)
    assert abs(shift_big - 16 * shift_small) < 0.1 * abs(16 * shift_small)
    err = abs(complex(big.error_continuous))
    assert err <= abs(complex(big.predicted_rk2) - omega) + 1.1 * abs(16 * shift_small)
    assert err < 1e-3 * abs(omega)  # and the whole discrepancy is small


def test_nonlinear_frequency_shift_scales_as_amplitude_squared():
    args = (TRI, (12, 12), (0, -1), 1, 0.01, 20.0)
    lin = complex(dyn.plane_wave_frequency(*args, 0.05, "linear", k=0.0, ko=1.0).measured)
    shift = {A: complex(dyn.plane_wave_frequency(*args, A, "nonlinear", k=0.0, ko=1.0).measured) - lin
             for A in (0.025, 0.05, 0.1)}
    r1 = shift[0.05] / shift[0.025]
    r2 = shift[0.1] / shift[0.05]
    # shift = c2 A² (1 + c4/c2 A² + ...): each ratio is 4 (1 + 3/4 c4/c2 A²), so the
    # deviation from 4 itself grows 4x when A doubles
    assert abs(r1 - 4) < 0.02
    assert 3.0 < abs(r2 - 4) / abs(r1 - 4) < 5.0


# ---------------------------------------------------------------------- blow-up detection
def test_unstable_periodic_lattice_blows_up_at_the_predicted_rate():
    rng = np.random.default_rng(5)
    s = smp.finite_sample(HONEY, (6, 6))  # 6 cells allow the zone corner K
    pred = dyn.linear_stability(s, **fig2(6.0))
    assert not bool(pred.stable) and pred.label.item() in ("K", "K'")
    with pytest.raises(dyn.BlowUp, match=r"growth rate .* K") as info:
        dyn.run(s, 1e-6 * rng.normal(size=(s.n_particles, 2)), dt=0.02, t_final=400.0, **fig2(6.0))
    e = info.value
    # RK2 at z = λ dt ~ 4e-3 changes the rate by O(z²); the fit window is e^6 of pure growth
    assert abs(e.growth_rate - float(pred.growth_rate)) < 1e-3 * float(pred.growth_rate)
    assert e.partial is not None and e.partial.time.values[-1] < e.time
    # The full pair law does not blow up: the K-point instability saturates into a static
    # distortion (amplitude ~0.05). Check that the end state is force-free, not a number.
    out = dyn.run(s, 1e-6 * rng.normal(size=(s.n_particles, 2)), dt=0.02, t_final=400.0,
                  law="nonlinear", **fig2(6.0))
    end = out.u.values[-1]
    assert np.abs(end).max() > 1e3 * 1e-6 * 4  # it did grow far beyond the seed
    assert np.abs(smp.nonlinear_forces(s, end, **fig2(6.0))).max() < 1e-8 * np.abs(end).max()


def test_open_sample_edge_instability_blows_up_where_the_bulk_is_stable():
    s = smp.finite_sample(HONEY, (8, 4), periodic=False, cell="rectangular")
    assert bool(ob.stability(HONEY, **fig2(5.5)).stable)  # the bulk is stable below 5.7131
    pred = dyn.linear_stability(s, **fig2(5.5))
    assert not bool(pred.stable) and "dense spectrum" in pred.attrs["source"]
    rng = np.random.default_rng(6)
    with pytest.raises(dyn.BlowUp) as info:
        dyn.run(s, 1e-12 * rng.normal(size=(s.n_particles, 2)), dt=0.02, t_final=1000.0, **fig2(5.5))
    # The next unstable pair grows at 0.117 (vs 0.134) and oscillates (Im λ = 0.12):
    # after ~30 e-folds it is left at ~e^(-0.017 t) ~ 2 % and modulates the fitted rate
    # by about that much; 5 % allowed.
    assert abs(info.value.growth_rate - float(pred.growth_rate)) < 0.05 * float(pred.growth_rate)
    assert "UNSTABLE" in str(info.value)


def test_a_sample_too_small_for_its_displacements_is_an_error():
    s = smp.finite_sample(TRI, (3, 3))
    u0 = np.zeros((9, 2))
    u0[4] = [0.9, 0.1]  # stretches a spring of length 1 to 1.9 in a box 3 wide: past half
    with pytest.raises(smp.SampleError, match="spans half the periodic box"):
        dyn.run(s, u0, dt=0.01, n_steps=20, law="nonlinear", k=1.0, ko=0.0)


def test_too_large_a_step_is_reported_as_a_numerical_instability():
    s = smp.finite_sample(TRI, (6, 6))
    rng = np.random.default_rng(8)
    with pytest.raises(dyn.BlowUp, match="stable.*amplifies.*reduce dt"):
        dyn.run(s, 1e-3 * rng.normal(size=(s.n_particles, 2)), dt=0.6, t_final=600.0, k=1.0, ko=0.2)


# --------------------------------------------------------------------------- statics
@pytest.mark.parametrize("clamp", [False, True])
def test_rk2_relaxation_reaches_the_static_solution(clamp):
    s = smp.finite_sample(HONEY, (6, 3), periodic=False, cell="rectangular")
    params = fig2(3.0)
    f = dyn.uniaxial_load(s, -0.05)
    clamped = smp.edge_sites(s, "bottom") if clamp else None
    if clamp:
        f[clamped] = 0.0
    static = dyn.static_response(s, f, clamped=clamped, **params)
    st = dyn.linear_stability(s, dt=0.05, method="rk2", clamped=clamped, **params)
    assert bool(st.stable) and float(st.max_amplification) < 1
    T = 0.05 * np.ceil(25 / float(st.min_re) / 0.05)  # e^-25 of the slowest mode left
    out = dyn.run(s, np.zeros((s.n_particles, 2)), dt=0.05, t_final=T, force=f, clamped=clamped,
                 record_every=100, **params)
    u = out.u.values[-1].ravel()
    if clamp:
        assert np.all(out.u.values[:, clamped] == 0)
        np.testing.assert_allclose(u, static.u.values.ravel(), atol=1e-10)
        return
    # free sample: u(t) -> u_s + R c t: remove the rigid part, and compare the drift
    R = dyn._rigid_modes(s)
    coef = lambda x: np.linalg.solve(R.T @ R, R.T @ x)  # noqa: E731
    np.testing.assert_allclose(u - R @ coef(u), static.u.values.ravel(), atol=1e-10)
    rate = (coef(u) - coef(out.u.values[-2].ravel())) / (out.time.values[-1] - out.time.values[-2])
    assert abs(rate[2] - float(static.angular_velocity)) < 1e-8 * abs(float(static.angular_velocity))
    assert abs(float(static.angular_velocity)) > 1e-6  # odd springs: the free sample rotates


@pytest.mark.parametrize("ko1", [0.0, 3.0])
def test_compression_ratios_agree_with_the_continuum(ko1):
    """Fig. 2c: ν and ν^o of the honeycomb, against the Cauchy–Born continuum.

    The finite-size study (benchmarks/bench_stepper.py; 15x8 ... 120x60) finds the
    deviation ∝ 1/L: it halves at each doubling (ratios 1.9-2.1), about 0.016 for ν and
    0.015 for ν^o at 60x30 and k1^o = 3, and a Richardson extrapolation of 30x15 and
    60x30 lands within 2e-3 of the continuum (the O(1/L²) remainder). Those are the
    tolerances below. K^o = √3 k2^o/2 < 0 here, so ν^o < 0.
    """
    res = [dyn.uniaxial_compression(HONEY, cells, check_sample=False, **fig2(ko1))
           for cells in ((30, 15), (60, 30))]
    pred = np.array([float(res[0].predicted_nu), float(res[0].predicted_nu_odd)])
    B, mu, Ko = 12 / (2 * np.sqrt(3)), np.sqrt(3) * 0.4 / 2, -np.sqrt(3) * ko1 / 12  # paper Eqs. HexB-HexK
    np.testing.assert_allclose([float(res[0].B), float(res[0].mu), float(res[0].Ko), float(res[0].A)],
                               [B, mu, Ko, 0.0], atol=1e-12)
    got = np.array([[float(r.nu), float(r.nu_odd)] for r in res])
    dev = got - pred
    assert np.all(np.abs(dev[1]) < 0.03)
    assert np.all(np.abs(2 * got[1] - got[0] - pred) < 3e-3)
    if ko1 == 0:
        assert np.all(np.abs(got[:, 1]) < 1e-10)  # mirror symmetry: no odd ratio at all
    else:
        assert np.all((dev[0] / dev[1] > 1.7) & (dev[0] / dev[1] < 2.4))  # ∝ 1/L
        assert pred[1] < 0 and np.all(got[:, 1] < 0)


def test_unstable_compression_says_so_instead_of_giving_a_ratio():
    with pytest.raises(dyn.LinearlyUnstable, match=r"linearly unstable.*K point.*no Poisson"):
        dyn.uniaxial_compression(HONEY, (15, 8), **fig2(6.0))
    # bulk-stable, but the free zigzag sides of the open sample are not
    with pytest.raises(dyn.LinearlyUnstable, match="free edges"):
        dyn.uniaxial_compression(HONEY, (15, 8), **fig2(5.0))


def test_static_response_of_a_floppy_sample_is_an_error():
    s = smp.finite_sample(ob.square(), (4, 4), periodic=False)  # square, no diagonals: shear is free
    with pytest.raises(smp.SampleError, match="floppy"):
        dyn.static_response(s, np.ones((s.n_particles, 2)), k=1.0, ko=0.3)


# ------------------------------------------------------------------------- results, io
def test_run_result_is_labelled_and_round_trips_through_netcdf(tmp_path):
    s = smp.finite_sample(TRI, (4, 4))
    rng = np.random.default_rng(9)
    out = dyn.run(s, 1e-2 * rng.normal(size=(16, 2)), dt=0.05, n_steps=20, law="nonlinear",
                 observe={"ux_mean": np.tile([1 / 16, 0.0], (16, 1))}, k=1.0, ko=0.5)
    assert out.u.dims == ("time", "site", "xy")
    assert out.attrs["conventions"] == conventions.CONVENTIONS_VERSION
    assert out.time.values[-1] == pytest.approx(1.0)
    # the mean x displacement is conserved: forces are equal and opposite
    assert np.ptp(out.ux_mean.values.real) < 1e-15
    storage.save(out, tmp_path / "run.nc")
    back = storage.load(tmp_path / "run.nc")
    xr.testing.assert_identical(back.drop_attrs(), out.drop_attrs())
    pw = dyn.plane_wave_frequency(TRI, (6, 6), (0, 1), 0, 0.05, 1.0, 0.1, k=0.0, ko=1.0)
    storage.save(pw, tmp_path / "pw.nc")
    assert complex(storage.load(tmp_path / "pw.nc").measured) == complex(pw.measured)


def test_run_rejects_bad_input():
    s = smp.finite_sample(TRI, (3, 3))
    u0 = np.zeros((9, 2))
    with pytest.raises(ValueError, match="whole number of steps"):
        dyn.run(s, u0, dt=0.3, t_final=1.0, k=1.0, ko=0.0)
    with pytest.raises(ValueError, match="positive finite"):
        dyn.run(s, u0, dt=-0.1, n_steps=3, k=1.0, ko=0.0)
    with pytest.raises(ValueError, match="unknown method"):
        dyn.run(s, u0, dt=0.1, n_steps=3, method="euler", k=1.0, ko=0.0)
    with pytest.raises(ValueError, match="unknown law"):
        dyn.run(s, u0, dt=0.1, n_steps=3, law="cubic", k=1.0, ko=0.0)
    with pytest.raises(smp.SampleError, match="non-finite"):
        dyn.run(s, u0 + np.nan, dt=0.1, n_steps=3, k=1.0, ko=0.0)
    with pytest.raises(smp.SampleError, match="shape"):
        dyn.run(s, np.zeros((8, 2)), dt=0.1, n_steps=3, k=1.0, ko=0.0)
    with pytest.raises(ParameterError, match="non-finite"):
        dyn.run(s, u0, dt=0.1, n_steps=3, k=np.inf, ko=0.0)
    with pytest.raises(ValueError, match="gamma"):
        dyn.run(s, u0, dt=0.1, n_steps=3, gamma=0.0, k=1.0, ko=0.0)


def test_progress_bar_writes_to_stderr(capsys):
    pytest.importorskip("tqdm")
    s = smp.finite_sample(TRI, (3, 3))
    dyn.run(s, np.zeros((9, 2)), dt=0.1, n_steps=50, progress=True, k=1.0, ko=0.0)
    assert "50/50" in capsys.readouterr().err


# ------------------------------------------------------------ long versions (pytest -m slow)
@pytest.mark.slow
def test_movie2_full_length_frequency_matches_the_spectrum():
    """As test_movie2_frequency_matches_the_spectrum, with the paper's t_f = 100 (20000 steps)."""
    args = (TRI, (30, 30), (0, -1), 1, 0.005, 100.0)
    big = dyn.plane_wave_frequency(*args, 0.2, "nonlinear", progress=False, k=0.0, ko=1.0)
    small = dyn.plane_wave_frequency(*args, 0.05, "nonlinear", progress=False, k=0.0, ko=1.0)
    shift_big = complex(big.measured - big.predicted_rk2)
    shift_small = complex(small.measured - small.predicted_rk2)
    assert abs(shift_big - 16 * shift_small) < 0.1 * abs(16 * shift_small)
    assert abs(complex(big.error_continuous)) < 1e-3 * abs(complex(big.predicted_continuous))


@pytest.mark.slow
def test_paper_size_sample_has_a_free_edge_instability():
    """60 x 30 open honeycomb: bulk-stable for k1^o < 5.7131, but its free edges go unstable
    between k1^o = 4.0 and 4.5 (benchmarks/bench_stepper.py has the table)."""
    s = smp.finite_sample(HONEY, (60, 30), periodic=False, cell="rectangular")
    assert bool(dyn.linear_stability(s, **fig2(4.0)).stable)
    unstable = dyn.linear_stability(s, **fig2(4.5))
    assert not bool(unstable.stable) and "finite sample" in unstable.attrs["source"]
    assert bool(ob.stability(HONEY, **fig2(4.5)).stable)
