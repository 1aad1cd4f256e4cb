"""ETD-AB5/AM5 PECE over Bloch blocks (oddbands.dynamics.etdab): against independent references.

References: scipy's solve_ivp DOP853 at rtol 1e-13 on the vectorised numpy right-hand side
(not the compiled kernels the route calls), the exact Bloch propagator (propagate_exact) for
the linear law, the textbook Adams–Bashforth / Adams–Moulton coefficients (the hL -> 0 limit
of the weights) and scipy's expm of the augmented matrix for φ_0..φ_5.
"""
import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

import oddbands as ob
from oddbands import dynamics as dyn
from oddbands import sample as smp
from oddbands.dynamics import etdab as ea
from oddbands.dynamics._common import setup
from oddbands.dynamics._prepared import prepared
from oddbands.dynamics.system import numpy_rhs

TRI = ob.triangular()
M2 = dict(k=0.0, ko=1.0)  # Movie 2's constants: a purely imaginary linear spectrum


def _reference(s, P, u0, T):
    g = numpy_rhs(setup(s, P, law="nonlinear"))
    return solve_ivp(lambda t, y: g(y), (0.0, T), u0.ravel(), method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]


def _wave(s, amp=0.2, noise=0.0):
    u0 = dyn.plane_wave(s, (0, -1), 1, amp, **M2).u.values
    return u0 + noise * np.random.default_rng(5).standard_normal(u0.shape)


def test_the_weights_tend_to_the_textbook_adams_coefficients():
    # B_j / h -> Σ_k w_jk / (k+1)! as hL -> 0 (φ_{k+1}(0) = 1/(k+1)!): AB5 and the 4-step AM (order 5)
    inv = np.array([1.0 / math.factorial(k + 1) for k in range(5)])
    np.testing.assert_allclose(ea.weights(5, 0) @ inv, np.array([1901, -2774, 2616, -1274, 251]) / 720,
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(ea.weights(5, 1) @ inv, np.array([251, 646, -264, 106, -19]) / 720, rtol=0, atol=1e-14)


def test_phis_match_expm_of_the_augmented_matrix():
    st = setup(smp.finite_sample(TRI, (6, 6)), dict(k=1.0, ko=0.7), law="nonlinear")
    blocks = prepared(st).op.blocks
    for h in (0.3, 2.5):
        ph = ea.phis(blocks, h)
        for k in (0, 1, 7, len(blocks) - 1):
            Z = np.zeros((12, 12), complex)
            Z[:2, :2] = h * blocks[k]
            for j in range(5):
                Z[2 * j:2 * j + 2, 2 * j + 2:2 * j + 4] = np.eye(2)
            X = sla.expm(Z)
            for q in range(6):
                ref = X[:2, 2 * q:2 * q + 2]
                assert np.abs(ph[q, k] - ref).max() <= 1e-13 * max(1.0, np.abs(ref).max())


def test_run_matches_solve_ivp_and_states_its_estimate():
    """A plane wave (Movie 2 on a 6 x 6 torus). Measured: RMS error ERR against the tolerance TOL,
    estimate / true error RATIO (a sum of local estimates: an estimate, not a bound)."""
    s = smp.finite_sample(TRI, (6, 6))
    u0 = _wave(s, amp=0.04)  # Movie 2's strain (0.2 at 30 x 30): weakly nonlinear
    T = 20.0
    ref = _reference(s, M2, u0, T)
    ds = dyn.run(s, u0, t_final=T, dt=T / 4, rtol=1e-7, law="nonlinear", method="etdab5", **M2)
    assert ds.attrs["method"] == "etdab5"
    err = np.abs(ds.u.values[-1].ravel() - ref)
    tol = 1e-7 * 0.04 + 1e-7 * np.sqrt(np.mean(u0 ** 2))  # atol defaults to rtol max|u0|
    assert np.sqrt(np.mean(err ** 2)) <= tol  # the modelled global error is held below tol / 2
    assert 0.1 <= ds.attrs["error_estimate"] / np.sqrt(np.mean(err ** 2)) <= 100


def _fixed(st, u0, h, n):
    prep = prepared(st)
    ms = ea._Multistep(prep.op, prep.args, h, u0.ravel())
    x = ms.state()
    for _ in range(n - (ea.ORDER - 1)):
        ms.step()
        x = ms.state()
    return x.copy()


def test_order_five_as_h_halves():
    s = smp.finite_sample(TRI, (6, 6))
    st = setup(s, M2, law="nonlinear")
    u0 = _wave(s)
    T = 10.0
    ref = _reference(s, M2, u0, T)
    errs = [np.abs(_fixed(st, u0, T / n, n) - ref).max() for n in (20, 40, 80)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 4.3) & (orders < 6.5)), (errs, orders)


def test_linear_law_is_the_exact_propagator():
    # N = g - Lu vanishes for the linear law: every step (the ETDRK4 start too) is e^{hL}
    s = smp.finite_sample(TRI, (6, 6))
    P = dict(k=1.0, ko=0.7)
    u0 = 0.1 * np.random.default_rng(2).standard_normal((s.n_particles, 2))
    ds = dyn.run(s, u0, t_final=6.0, dt=1.0, rtol=1e-3, law="linear", method="etdab5", **P)
    ex = dyn.propagate_exact(s, u0, ds.time.values, **P).u.values
    assert np.abs(ds.u.values - ex).max() <= 1e-12 * np.abs(u0).max()


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_long_run_on_a_purely_imaginary_spectrum_stable_at_h2_and_the_guard_catches_h1():
    """k = 0, a plane wave at Movie 2's strain, t_f = 1000. At h = 2 (|hλ| up to 9; Movie 2's step) 500
    PECE steps stay bounded (measured error 0.046, a phase error: 1.15 of the amplitude after 1000 time
    units at 1.4 steps per period); at h = 1 the same run blows up (the PECE pair's stability in hN' is
    not uniform in |hλ|; bench_etdab.py's scalar table), and Milne's estimate growing past GROWTH times
    the trial's stops it with status UNSTABLE (``run`` then restarts with DOP853)."""
    s = smp.finite_sample(TRI, (6, 6))
    st = setup(s, M2, law="nonlinear")
    u0 = _wave(s, amp=0.04)
    T = 1000.0
    x = _fixed(st, u0, 2.0, 500)
    assert np.all(np.isfinite(x)) and np.abs(x).max() <= 1.5 * np.abs(u0).max()
    assert not np.all(np.isfinite(_fixed(st, u0, 1.0, 1000)))
    prep = prepared(st)
    t_out = np.array([0.0, T])
    trial = ea.Trial(prep, u0.ravel(), t_out, 1e-6, 1e-8)
    trial.h, trial.per = 1.0, 1000  # the unstable step, with the trial's error constant
    records = np.empty((2, s.dim))
    status = ea.etdab5_integrate(st, prep, u0.ravel(), t_out, 1e3, records, trial)[0]
    assert status == ea.UNSTABLE


def test_the_history_stays_the_transform_of_a_real_field():
    s = smp.finite_sample(TRI, (6, 5))  # odd N1 and N2: the projection's other branch
    st = setup(s, M2, law="nonlinear")
    prep = prepared(st)
    ms = ea._Multistep(prep.op, prep.args, 1.0, _wave(s, noise=1e-2).ravel())
    ms.state()
    for _ in range(6):
        ms.step()
        ms.state()
    back = prep.op.fwd(prep.op.bwd(ms.U.copy()))
    assert np.abs(back - ms.U).max() <= 1e-13 * np.abs(ms.U).max()


def test_bad_input_names_the_problem():
    hc = smp.finite_sample(ob.honeycomb(), (4, 4))
    u = np.zeros((hc.n_particles, 2))
    with pytest.raises(ValueError, match="one site per cell"):
        dyn.run(hc, u, t_final=1.0, rtol=1e-6, law="nonlinear", method="etdab5", k1=1.0, k2=0.0, ko1=0.3, ko2=0.0)
    # ETDRK4 takes it
    ds = dyn.run(hc, u + 1e-3, t_final=1.0, rtol=1e-4, law="nonlinear", method="etdrk4", k1=1.0, k2=0.0, ko1=0.3, ko2=0.0)
    assert ds.attrs["method"] == "etdrk4"
    s = smp.finite_sample(TRI, (6, 6))
    u = np.zeros((s.n_particles, 2))
    with pytest.raises(ValueError, match="snapshot intervals differ"):
        dyn.run(s, u, t_final=1.05, dt=0.5, rtol=1e-6, law="nonlinear", method="etdab5", **M2)
    with pytest.raises(ValueError, match="fully periodic"):
        dyn.run(smp.finite_sample(TRI, (6, 6), periodic=False), u, t_final=1.0, rtol=1e-6, law="nonlinear",
                method="etdab5", **M2)
    with pytest.raises(ValueError, match="etdab5"):
        dyn.run(s, u, t_final=1.0, rtol=1e-6, law="nonlinear", method="etdab5", mass=1.0, **M2)


def test_the_default_never_takes_the_multistep_route():
    # opt-in only: its fixed step is not uniformly stable (test above), and its guard cannot rule out a
    # slowly growing parasitic mode
    s = smp.finite_sample(TRI, (6, 6))
    ds = dyn.run(s, _wave(s), t_final=10.0, rtol=1e-6, law="nonlinear", **M2)
    assert ds.attrs["method"] in ("etdrk4", "dop853")
    hc = smp.finite_sample(ob.honeycomb(), (4, 4))
    u = 1e-2 * np.random.default_rng(1).standard_normal((hc.n_particles, 2))
    ds = dyn.run(hc, u, t_final=1.0, rtol=1e-4, law="nonlinear", k1=1.0, k2=0.0, ko1=0.3, ko2=0.0)
    assert ds.attrs["method"] in ("etdrk4", "dop853") and "etdab5" not in ds.attrs["route_choice"]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_an_unstable_step_falls_back_to_dop853_and_stays_accurate():
    """A broad-band state on the k = 0 torus (the wave plus noise 1e-3): h |N'| is not small for the fast
    modes and the PECE step grows at h = 0.5 (measured: 1e46 at t = 100), so the run must not trust it:
    either the trial asks a step DOP853 beats, or Milne's estimate grows and DOP853 restarts."""
    s = smp.finite_sample(TRI, (6, 6))
    u0 = _wave(s, noise=1e-3)
    T = 100.0
    ref = _reference(s, M2, u0, T)
    with np.errstate(all="ignore"):
        ds = dyn.run(s, u0, t_final=T, dt=T / 2, rtol=1e-7, law="nonlinear", method="etdab5", **M2)
    assert np.abs(ds.u.values[-1].ravel() - ref).max() <= 1e-5
    assert ds.attrs["method"] == "dop853" or ds.attrs["error_estimate"] > 0
