"""Time steppers, the exact propagator and what they measure (oddbands.dynamics; issue #5).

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
from oddbands.dynamics.statics import rigid_modes
from oddbands import sample as smp
from oddbands.numeric import ParameterError


TRI = ob.triangular()
HONEY = ob.honeycomb()
#: The paper's Fig. 2 constants, k1^o = -6 k2^o.
FIG2 = dict(k1=9.6, k2=0.4)
#: Generic parameters for the honeycomb: no symmetry makes any term vanish.
HP = dict(k1=1.0, k2=0.3, ko1=0.8, ko2=-0.2)


def fig2(ko1):
    return dict(FIG2, ko1=ko1, ko2=-ko1 / 6)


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
    R = rigid_modes(s)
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
    # K and K' = -K are tied (λ(-q) = conj λ(q): the same Re λ); round-off picks either
    with pytest.raises(dyn.LinearlyUnstable, match=r"linearly unstable.*K'? point.*no Poisson"):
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


@pytest.mark.parametrize("ko1, stable", [(3.0, True), (5.5, False)])
def test_sparse_stability_search_agrees_with_the_dense_spectrum(monkeypatch, ko1, stable):
    """The shift-invert path of large open samples (rigid modes projected out) against the
    dense eigen-solve of the same D: same verdict, and the fastest mode it reports is an
    eigenvalue of D to round-off. 5.5 is bulk-stable with unstable free edges (growth ~0.13,
    inside the searched disks, so the dense worst mode must be the one found)."""
    from oddbands.dynamics import stability as stab

    s = smp.finite_sample(HONEY, (8, 4), periodic=False, cell="rectangular")
    dense = dyn.linear_stability(s, **fig2(ko1))
    assert "dense" in dense.attrs["source"]
    monkeypatch.setattr(stab, "DENSE_LIMIT", 10)
    sparse = dyn.linear_stability(s, **fig2(ko1))
    assert "shift-invert" in sparse.attrs["source"]
    assert bool(sparse.stable) == bool(dense.stable) == stable
    if not stable:
        lam = sla.eigvals(smp.force_matrix(s, **fig2(ko1)).toarray())
        found = complex(sparse.eigenvalue)
        assert np.abs(lam - found).min() < 1e-8 * np.abs(lam).max()
        assert abs(found - complex(dense.eigenvalue)) < 1e-8 or abs(found - np.conj(complex(dense.eigenvalue))) < 1e-8
