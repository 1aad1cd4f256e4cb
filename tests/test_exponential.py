"""ETDRK4 over Bloch blocks (oddbands.dynamics.exponential): against independent references.

References: scipy's solve_ivp DOP853 at rtol 1e-13 on the vectorised numpy right-hand side
(oddbands.dynamics.system.numpy_rhs, not the compiled kernels the route calls), the exact
Bloch propagator (propagate_exact) for the linear law, scipy.linalg.expm of the augmented
matrix for the φ-functions, and the full sparse force matrix for the blocks.
"""
import json
import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

import oddbands as ob
from oddbands import dynamics as dyn
from oddbands import sample as smp
from oddbands.dynamics import exponential as ex
from oddbands.dynamics._common import setup
from oddbands.dynamics.system import kernel_args, numpy_rhs
from oddbands.forces import stiffness_matrix

TRI = ob.triangular()
HONEY = ob.honeycomb()
TRI_P = dict(k=1.0, ko=0.7)
# k2 (A-A and B-B) and ko2 != 0: a generic two-site case with both odd constants
HONEY_P = dict(k1=1.0, k2=0.3, ko1=0.8, ko2=-0.2)

def _no_inversion():
    """A honeycomb with next-nearest springs on the A sites only: inversion (A <-> B) is broken."""
    import sympy as sp
    from oddbands.lattice import Bond, Lattice, Site

    half = sp.Rational(1, 2)
    return Lattice(vectors=((0, 1), (sp.sqrt(3) / 2, -half)),
                   sites=(Site("A", (0, 0)), Site("B", (sp.sqrt(3) / 6, -half))),
                   bonds=(Bond("A", "B", (0, 0), "k1", "ko1"), Bond("A", "B", (1, 0), "k1", "ko1"),
                          Bond("A", "B", (0, -1), "k1", "ko1"), Bond("A", "A", (1, 0), "k2", "ko2"),
                          Bond("A", "A", (0, 1), "k2", "ko2"), Bond("A", "A", (-1, 1), "k2", "ko2")),
                   name="honeycomb-A-nnn")


CASES = [(TRI, (6, 6), TRI_P), (HONEY, (4, 4), HONEY_P), (ob.kagome(), (3, 4), dict(k=1.0, ko=0.4)),
         (_no_inversion(), (4, 3), dict(k1=1.0, k2=0.4, ko1=0.6, ko2=0.3))]
IDS = ["triangular", "honeycomb", "kagome", "no-inversion"]


def _reference(s, P, u0, T, times=None, **kw):
    g = numpy_rhs(setup(s, P, law="nonlinear", **kw))
    sol = solve_ivp(lambda t, y: g(y), (0.0, T), u0.ravel(), method="DOP853", rtol=1e-13, atol=1e-15,
                    t_eval=times)
    return sol.y[:, -1] if times is None else sol.y.T


@pytest.mark.parametrize("lat, cells, P", CASES, ids=IDS)
def test_bloch_blocks_reproduce_the_full_sparse_force_matrix(lat, cells, P):
    s = smp.finite_sample(lat, cells)
    st = setup(s, P, law="nonlinear", gamma=1.7)
    op, why = ex.bloch_operator(st)
    assert why is None
    L = -stiffness_matrix(s, st.k, st.ko) / 1.7
    x = np.random.default_rng(1).standard_normal(s.dim)
    got = op.bwd(np.einsum("kab,kb->ka", op.blocks, op.fwd(x)))
    np.testing.assert_allclose(got, L @ x, rtol=0, atol=1e-13 * np.abs(L @ x).max())


def _augmented(A):
    m = len(A)
    Z = np.zeros((4 * m, 4 * m), complex)
    Z[:m, :m] = A
    for j in range(3):
        Z[j * m:(j + 1) * m, (j + 1) * m:(j + 2) * m] = np.eye(m)
    X = sla.expm(Z)
    return [X[:m, j * m:(j + 1) * m] for j in range(4)]


def test_phi_functions_match_the_augmented_exponential_at_zero_at_eps_and_large_norm():
    rng = np.random.default_rng(4)
    blocks = [np.zeros((2, 2)), np.array([[0.0, 1.0], [0.0, 0.0]]),  # λ = 0 and a Jordan block (an EP)
              np.array([[-3.0, 2.0], [0.0, -3.0]]), 6 * (rng.normal(size=(2, 2)) + 1j * rng.normal(size=(2, 2))),
              1e-9 * rng.normal(size=(2, 2)), rng.normal(size=(4, 4)) + 1j * rng.normal(size=(4, 4))]
    for h in (0.3, 2.0):
        for B in blocks:
            P = ex.phi_blocks(np.asarray(B, complex)[None], h)[:, 0]  # 2 x 2: the unrolled kernel
            e2, p12, _, _ = _augmented(h / 2 * B)
            e, p1, p2, p3 = _augmented(h * B)
            want = [e2, h / 2 * p12, e, h * (p1 - 3 * p2 + 4 * p3), h * (2 * p2 - 4 * p3), h * (4 * p3 - p2)]
            for got, ref in zip(P, want):
                # both round at ~1e-16 of the largest entries; expm's own error grows with the norm
                scale = max(1.0, np.abs(ref).max(), np.abs(h * B).max())
                np.testing.assert_allclose(got, ref, rtol=0, atol=2e-14 * scale)


def test_linear_law_is_the_exact_propagator():
    """N ≡ 0: every ETDRK4 step is e^{hL} exactly, so the run matches the Bloch-block propagator to round-off."""
    s = smp.finite_sample(TRI, (6, 6))
    u0 = 0.1 * np.random.default_rng(2).normal(size=(s.n_particles, 2))
    ds = dyn.run(s, u0, t_final=5.0, dt=5.0, rtol=1e-6, law="linear", method="etdrk4", **TRI_P)
    ref = dyn.propagate_exact(s, u0, [5.0], **TRI_P).u.values[-1]
    assert ds.attrs["method"] == "etdrk4"
    np.testing.assert_allclose(ds.u.values[-1], ref, rtol=0, atol=1e-13 * np.abs(u0).max())


@pytest.mark.parametrize("lat, cells, P", [CASES[i] for i in (0, 1, 3)], ids=[IDS[i] for i in (0, 1, 3)])
def test_nonlinear_run_matches_an_independent_reference(lat, cells, P):
    s = smp.finite_sample(lat, cells)
    u0 = 0.05 * np.random.default_rng(3).normal(size=(s.n_particles, 2))
    T = 4.0
    ref = _reference(s, P, u0, T, gamma=1.3)
    ds = dyn.run(s, u0, t_final=T, dt=1.0, rtol=1e-8, law="nonlinear", gamma=1.3, method="etdrk4", **P)
    assert ds.attrs["method"] == "etdrk4" and len(ds.time) == 5
    err = np.sqrt(np.mean((ds.u.values[-1].ravel() - ref) ** 2))
    # the estimate is conservative (the first step's transient error is assumed to persist):
    # measured here err / estimate 0.04 (triangular), 0.19 (honeycomb); it must not be exceeded (any case)
    assert err <= ds.attrs["error_estimate"]
    assert ds.attrs["error_estimate"] <= ds.attrs["atol"] + 1e-8 * np.sqrt(np.mean(u0 ** 2))
    # every snapshot (the route lands on them with whole steps) within the tolerance asked (RMS):
    # the early ones carry the decaying transient's error (measured 0.20-0.25 of it at t = 1)
    every = _reference(s, P, u0, T, times=ds.time.values, gamma=1.3)
    rms = np.sqrt(np.mean((ds.u.values.reshape(len(every), -1) - every) ** 2, axis=1))
    assert np.all(rms <= ds.attrs["atol"] + 1e-8 * np.sqrt(np.mean(u0 ** 2))), rms


def test_fourth_order_convergence():
    """Halving h divides the error by ~16 (a weakly nonlinear torus wave, fixed steps through the stepper)."""
    s = smp.finite_sample(TRI, (6, 6))
    P = dict(k=0.0, ko=1.0)
    u0 = dyn.plane_wave(s, (0, -1), 1, 0.3, **P).u.values
    u0 = u0 + 0.02 * np.random.default_rng(8).normal(size=u0.shape)
    T = 6.0
    ref = _reference(s, P, u0, T)
    st = setup(s, P, law="nonlinear")
    op, _ = ex.bloch_operator(st)
    errs = []
    for n in (12, 24, 48):
        stepper = ex._Stepper(op, kernel_args(st))
        errs.append(np.abs(stepper.advance(u0.ravel().copy(), T / n, n) - ref).max())
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.6 < p < 4.6 for p in orders), (errs, orders)


def test_error_estimate_bounds_the_error_on_a_torus_wave():
    """Movie 2 in small: a plane wave (no transient). Measured true RMS / estimate 0.51, 0.56; ≤ 1 required."""
    s = smp.finite_sample(TRI, (8, 8))
    P = dict(k=0.0, ko=1.0)
    u0 = dyn.plane_wave(s, (0, -1), 1, 0.2, **P).u.values
    T = 20.0
    ref = _reference(s, P, u0, T)
    for rtol in (1e-5, 1e-7):
        ds = dyn.run(s, u0, t_final=T, dt=T, rtol=rtol, law="nonlinear", method="etdrk4", **P)
        err = np.sqrt(np.mean((ds.u.values[-1].ravel() - ref) ** 2))
        assert 1e-3 * ds.attrs["error_estimate"] < err <= ds.attrs["error_estimate"], (rtol, err, ds.attrs)


def test_movie2_defaults_to_an_exponential_route():
    """The Movie-2 torus at the tolerance that meets the Methods RK2's error: ETDRK4 predicted cheaper than
    DOP853, so the default. ETD-AB5/AM5 PECE only when asked (not uniformly stable: tests/test_etdab.py)."""
    s = smp.finite_sample(TRI, (30, 30))
    P = dict(k=0.0, ko=1.0)
    u0 = dyn.plane_wave(s, (0, -1), 1, 0.2, **P).u.values
    ds = dyn.run(s, u0, t_final=100.0, dt=100.0, rtol=1.8e-7, atol=3.6e-8, law="nonlinear", **P)
    assert ds.attrs["method"] == "etdrk4" and ds.attrs["route_choice"].startswith("default")
    assert ds.attrs["rhs_evaluations"] < 250  # DOP853 takes ~730 here (stepper_report.md)
    ds = dyn.run(s, u0, t_final=100.0, dt=100.0, rtol=1.8e-7, atol=3.6e-8, law="nonlinear", method="etdab5", **P)
    assert ds.attrs["method"] == "etdab5" and ds.attrs["rhs_evaluations"] < 250


def test_routes_choice_and_refusals():
    s = smp.finite_sample(TRI, (4, 4))
    u0 = 0.01 * np.random.default_rng(6).normal(size=(s.n_particles, 2))
    kw = dict(t_final=1.0, rtol=1e-6, law="nonlinear", **TRI_P)
    assert dyn.run(s, u0, method="etdrk4", **kw).attrs["route_choice"] == "requested"
    # a decaying random state: the pilot's step is short (the transient), DOP853 predicted cheaper;
    # the default takes it, says why, and counts the pilot's evaluations
    ds = dyn.run(s, u0, **kw)
    assert ds.attrs["method"] == "dop853" and "not etdrk4: the pilot" in ds.attrs["route_choice"]
    assert ds.attrs["rhs_evaluations"] > dyn.run(s, u0, method="dop853", **kw).attrs["rhs_evaluations"]
    assert dyn.run(s, u0, method="dop853", **kw).attrs["method"] == "dop853"
    with pytest.raises(ValueError, match="etdrk4.*inertial"):
        dyn.run(s, u0, mass=1.0, method="etdrk4", **kw)
    with pytest.raises(ValueError, match="etdrk4.*clamped"):
        dyn.run(s, u0, clamped=[0], method="etdrk4", **kw)
    # the default falls back, and says why
    ds = dyn.run(s, u0, mass=1.0, **kw)
    assert ds.attrs["method"] == "dop853" and "inertial" in ds.attrs["route_choice"]
    op = smp.finite_sample(TRI, (4, 4), periodic=False)
    ds = dyn.run(op, u0, **kw)
    assert ds.attrs["method"] == "dop853" and "periodic" in ds.attrs["route_choice"]
    with pytest.raises(ValueError, match="etdrk4.*periodic"):
        dyn.run(op, u0, method="etdrk4", **kw)
    rect = smp.finite_sample(TRI, (3, 2), cell="rectangular")
    ds = dyn.run(rect, 0.01 * np.ones((rect.n_particles, 2)), **kw)
    assert ds.attrs["method"] == "dop853" and "cell-major" in ds.attrs["route_choice"]
    with pytest.raises(ValueError, match="rtol"):
        dyn.run(s, u0, t_final=1.0, method="etdrk4", law="nonlinear", **TRI_P)


def test_blowup_is_reported():
    """A linearly unstable honeycomb (as in test_stepper), linear law: e^{hL} grows and the route stops with BlowUp."""
    s = smp.finite_sample(HONEY, (6, 6))
    p = dict(k1=9.6, k2=0.4, ko1=6.0, ko2=-1.0)
    u0 = 1e-6 * np.random.default_rng(5).normal(size=(s.n_particles, 2))
    with pytest.raises(dyn.BlowUp), np.errstate(over="ignore", invalid="ignore"):
        dyn.run(s, u0, t_final=400.0, rtol=1e-6, law="linear", method="etdrk4", diagnose=None, **p)


def test_unrolled_two_by_two_stage_matches_the_generic_loops():
    """_stage2 (m = 2) is the generic _stage unrolled: equal to round-off on every stage."""
    rng = np.random.default_rng(11)
    K = 7
    P = rng.normal(size=(6, K, 2, 2)) + 1j * rng.normal(size=(6, K, 2, 2))
    Lh = rng.normal(size=(K, 2, 2)) + 1j * rng.normal(size=(K, 2, 2))
    W0 = rng.normal(size=(9, K, 2)) + 1j * rng.normal(size=(9, K, 2))
    for which in range(4):
        a, b = W0.copy(), W0.copy()
        ex._stage(which, a, Lh, P)
        ex._stage2(which, b, Lh, P)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-14 * np.abs(a).max())


def test_image_check_skip_is_sound_and_the_route_still_stops_on_a_spanning_spring():
    """Below the safe amplitude the per-spring minimum-image check must pass (it is skipped there)."""
    from oddbands.dynamics.adaptive import _image_args
    from oddbands.dynamics.system import force_function
    from oddbands.evaluator.realspace import _images_ok

    for lat, cells, P in CASES:
        s = smp.finite_sample(lat, cells)
        st = setup(s, P, law="nonlinear")
        _, img = _image_args(st, force_function(st))
        safe = ex._image_safe_amplitude(img)
        assert safe > 0.1
        rng = np.random.default_rng(12)
        for _ in range(20):  # worst cases: every component at ±safe
            u = 0.999 * safe * rng.choice([-1.0, 1.0], size=s.dim)
            assert _images_ok(img[0], img[1], img[2], img[3], img[4], img[5], u, img[6][0])
    s = smp.finite_sample(TRI, (3, 3))
    u0 = np.zeros((9, 2))
    u0[4] = [0.9, 0.1]  # as in test_dynamics: a spring stretched past half the 3-wide box
    with pytest.raises(smp.SampleError, match="spans half the periodic box"):
        dyn.run(s, u0, t_final=0.2, rtol=1e-6, law="nonlinear", method="etdrk4", k=1.0, ko=0.0)


def test_unrolled_two_by_two_phi_kernel_matches_the_generic_one():
    rng = np.random.default_rng(13)
    blocks = np.concatenate([np.zeros((1, 2, 2)), [[[0.0, 1.0], [0.0, 0.0]]],
                             5 * (rng.normal(size=(6, 2, 2)) + 1j * rng.normal(size=(6, 2, 2)))]).astype(complex)
    for h, sets in ((0.7, 1), (2.3, 2)):
        a = ex.phi_blocks(blocks, h, sets=sets)
        b = ex.phi_blocks(blocks, h, sets=sets, generic=True)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-14 * max(1.0, np.abs(b).max()))


def test_a_shorter_last_snapshot_interval_takes_a_second_step_size():
    """t_final = 2.3 with snapshots every 1.0: the last interval has its own step (a second φ set)."""
    s = smp.finite_sample(TRI, (6, 6))
    u0 = dyn.plane_wave(s, (0, -1), 1, 0.2, k=0.0, ko=1.0).u.values
    ds = dyn.run(s, u0, t_final=2.3, dt=1.0, rtol=1e-9, law="nonlinear", method="etdrk4", k=0.0, ko=1.0)
    np.testing.assert_allclose(ds.time.values, [0.0, 1.0, 2.0, 2.3], rtol=0, atol=1e-15)
    assert len(json.loads(ds.attrs["step_sizes"])) == 2
    ref = _reference(s, dict(k=0.0, ko=1.0), u0, 2.3)
    err = np.sqrt(np.mean((ds.u.values[-1].ravel() - ref) ** 2))
    # rtol is a target for the global error from a model (as any integrator's rtol: the pairs control the
    # local error). Measured err / tol (RMS, tol = atol + rtol rms(u0)): ETDRK4 0.26 (SAFETY = 1/4; 0.47
    # with 1/2 at t_f 2.5), the package's DOP853 0.53, solve_ivp DOP853 0.57 (at rtol 1e-6: 0.19, 0.36,
    # 0.60); held at 1 x tol. The estimate is a model, not a bound: err / estimate = 1.09 (rtol 1e-6:
    # 0.86), hence 1.5
    assert err <= ds.attrs["atol"] + 1e-9 * np.sqrt(np.mean(u0 ** 2))
    assert err <= 1.5 * ds.attrs["error_estimate"]


def test_a_constant_external_force_is_part_of_the_remainder():
    """N = g - Lu carries s f: a forced torus against the reference with the same force."""
    s = smp.finite_sample(HONEY, (4, 4))
    rng = np.random.default_rng(14)
    u0 = 0.03 * rng.normal(size=(s.n_particles, 2))
    f = 0.05 * rng.normal(size=(s.n_particles, 2))
    ds = dyn.run(s, u0, t_final=2.0, dt=2.0, rtol=1e-9, law="nonlinear", method="etdrk4", force=f, **HONEY_P)
    ref = _reference(s, HONEY_P, u0, 2.0, force=f)
    err = np.sqrt(np.mean((ds.u.values[-1].ravel() - ref) ** 2))
    # measured err / tol: ETDRK4 0.53 with SAFETY = 1/4 (1.07 with 1/2: err / estimate is 2.15 here, the
    # model leaves out growth), the package's DOP853 0.013, solve_ivp DOP853 0.013 (at rtol 1e-6: 0.39,
    # 0.0024, 0.0031); held at 1 x tol. The force moves the state by ~1e-1, so a dropped force would fail
    # by nine decades
    assert err <= ds.attrs["atol"] + 1e-9 * np.sqrt(np.mean(u0 ** 2)), err
    assert np.abs(ref - _reference(s, HONEY_P, u0, 2.0)).max() > 1e-2


def test_a_linearly_unstable_sample_is_not_run_on_the_pilots_error_model():
    """Review 6, finding 1: a small random start on an unstable torus (max Re λ(L̂) = +1.21) grows to ~0.05.
    The pilot at y0 sees N ~ u² ~ 1e-16 and would pick a long step (measured: 2.1e-3 relative error at
    rtol 1e-5). The default takes DOP853 and says why; method='etdrk4' is refused, naming the growth (method='etdab5'
    takes the same check, adaptive._growing)."""
    s = smp.finite_sample(HONEY, (6, 6))
    p = dict(k1=1.0, k2=0.3, ko1=2.5, ko2=-1.0)
    u0 = 1e-8 * np.random.default_rng(5).normal(size=(s.n_particles, 2))
    T = 12.8  # ln(0.05 / 1e-8) / 1.2057
    g = numpy_rhs(setup(s, p, law="nonlinear"))
    ref = solve_ivp(lambda t, y: g(y), (0.0, T), u0.ravel(), method="DOP853", rtol=1e-13, atol=1e-17).y[:, -1]
    assert 1e4 * np.abs(u0).max() < np.abs(ref).max() < 0.5  # it grew (by 2.5e5) and stays small
    ds = dyn.run(s, u0, t_final=T, dt=T, rtol=1e-5, law="nonlinear", diagnose=None, **p)
    assert ds.attrs["method"] == "dop853" and "linearly unstable" in ds.attrs["route_choice"]
    err = np.sqrt(np.mean((ds.u.values[-1].ravel() - ref) ** 2)) / np.sqrt(np.mean(ref ** 2))
    assert err <= 1e-5, err  # measured 1.5e-6 relative to the final state
    with pytest.raises(ValueError, match="etdrk4.*linearly unstable.*σ t_f"):
        dyn.run(s, u0, t_final=T, dt=T, rtol=1e-5, law="nonlinear", method="etdrk4", **p)
    # tiny growth (σ t_f below GROWTH_LIMIT) is not refused
    dyn.run(s, u0, t_final=1e-3, rtol=1e-5, law="nonlinear", method="etdrk4", **p)


def test_the_fixed_step_routes_stop_before_running_past_the_step_cap(monkeypatch):
    """Review 6, finding 2: like the pairs' MAX_STEPS, checked before any step (the step is fixed for the run)."""
    from oddbands.dynamics import adaptive

    s = smp.finite_sample(TRI, (6, 6))
    u0 = dyn.plane_wave(s, (0, -1), 1, 0.2, k=0.0, ko=1.0).u.values
    kw = dict(t_final=20.0, dt=5.0, rtol=1e-9, law="nonlinear", k=0.0, ko=1.0)
    for method in ("etdrk4", "etdab5"):
        n = dyn.run(s, u0, method=method, **kw).attrs["steps_accepted"]  # (the ETDRK4 start's steps included)
        monkeypatch.setattr(adaptive, "MAX_STEPS", n - 1)
        with pytest.raises(RuntimeError, match=rf"{method} run would take {n} steps.*dop853.*looser rtol"):
            dyn.run(s, u0, method=method, **kw)
        monkeypatch.setattr(adaptive, "MAX_STEPS", n)
        assert dyn.run(s, u0, method=method, **kw).attrs["steps_accepted"] == n
