"""The compiled right-hand sides (oddbands.evaluator.realspace) and the adaptive run(rtol=...)."""
import numpy as np
import pytest

import oddbands as ob
from oddbands import dynamics as dyn
from oddbands import sample as smp
from oddbands.dynamics._common import setup
from oddbands.dynamics.schemes import DOPRI5_TABLEAU
from oddbands.dynamics.system import kernel_args, numpy_rhs
from oddbands.evaluator import realspace

HONEY, TRI = ob.honeycomb(), ob.triangular()
HP = dict(k1=1.0, k2=0.3, ko1=0.8, ko2=-0.2)


@pytest.mark.parametrize("law", ["linear", "nonlinear"])
@pytest.mark.parametrize("mass", [None, 0.7])
@pytest.mark.parametrize("periodic", [True, False])
def test_compiled_rhs_equals_the_vectorised_reference(law, mass, periodic):
    """Clamps, an external force, drag, inertia and minimum images across the box: the
    compiled CSR product / bond loop agree with scipy.sparse and conventions.bond_force."""
    rng = np.random.default_rng(7)
    s = smp.finite_sample(HONEY, (5, 4), periodic=periodic)
    fext = rng.normal(size=(s.n_particles, 2))
    st = setup(s, HP, law=law, gamma=1.7, mass=mass, force=fext, clamped=[0, 3, 7])
    # displacements of a fifth of a bond: nonlinear and, on the torus, across the box edges
    y = 0.2 * rng.normal(size=s.dim if mass is None else 2 * s.dim)
    a = np.empty_like(y)
    realspace.system(*kernel_args(st), y, a)
    b = numpy_rhs(st)(y)
    np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13 * np.abs(b).max())


@pytest.mark.parametrize("method", ["dop853", "dopri5"])
def test_adaptive_linear_run_meets_its_tolerance_against_the_exact_propagator(method):
    rng = np.random.default_rng(8)
    s = smp.finite_sample(HONEY, (4, 4))
    u0 = 1e-2 * rng.normal(size=(s.n_particles, 2))
    times = np.linspace(0, 3.0, 7)
    exact = dyn.propagate_exact(s, u0, times, gamma=1.3, **HP).u.values
    errs = []
    for rtol in (1e-5, 1e-8, 1e-11):
        ds = dyn.run(s, u0, dt=0.5, t_final=3.0, rtol=rtol, gamma=1.3, method=method, **HP)
        np.testing.assert_allclose(ds.time.values, times, rtol=0, atol=1e-15)
        errs.append(np.abs(ds.u.values - exact).max())
        # rtol bounds a local (per-step, RMS) error; over the run the global error stays
        # within a small multiple of rtol * amplitude (measured ~0.5); 10 allowed
        assert errs[-1] < 10 * rtol * np.abs(u0).max(), (rtol, errs[-1])
        assert ds.attrs["method"] == method and ds.attrs["steps_accepted"] > 0
    # tolerance proportionality: each 3 decades of rtol buy at least 2 decades of error
    assert errs[0] > 100 * errs[1] and errs[1] > 100 * errs[2], errs


def test_adaptive_nonlinear_and_inertial_runs_agree_with_fine_fixed_steps():
    rng = np.random.default_rng(9)
    s = smp.finite_sample(TRI, (6, 6))
    u0 = 0.05 * rng.normal(size=(s.n_particles, 2))
    v0 = 0.05 * rng.normal(size=(s.n_particles, 2))
    for kw in (dict(law="nonlinear"), dict(law="nonlinear", mass=0.5, v0=v0), dict(law="linear", mass=0.5, v0=v0)):
        fine = dyn.run(s, u0, dt=0.005, t_final=2.0, method="rk4", progress=False, k=1.0, ko=0.6, **kw)
        ad = dyn.run(s, u0, t_final=2.0, rtol=1e-10, k=1.0, ko=0.6, **kw)
        # RK4 at dt = 0.005 is accurate to ~1e-11 here (error ∝ dt⁴, |λ| dt ≤ 0.05)
        assert np.abs(ad.u.values[-1] - fine.u.values[-1]).max() < 1e-9, kw
        if "mass" in kw:
            assert np.abs(ad.v.values[-1] - fine.v.values[-1]).max() < 1e-9


def test_adaptive_run_reports_blowup_with_the_predicted_mode():
    s = smp.finite_sample(HONEY, (6, 6))
    p = dict(k1=9.6, k2=0.4, ko1=6.0, ko2=-1.0)
    with pytest.raises(dyn.BlowUp, match="K") as info:
        dyn.run(s, 1e-6 * np.random.default_rng(5).normal(size=(s.n_particles, 2)), t_final=400.0, rtol=1e-6, **p)
    pred = dyn.linear_stability(s, **p)
    assert abs(info.value.growth_rate - float(pred.growth_rate)) < 1e-2 * float(pred.growth_rate)
    assert info.value.partial is not None


def test_adaptive_run_refuses_what_only_fixed_steps_do():
    s = smp.finite_sample(TRI, (3, 3))
    u0 = np.zeros((s.n_particles, 2))
    with pytest.raises(ValueError, match="observe"):
        dyn.run(s, u0, t_final=1.0, rtol=1e-6, observe={"a": np.ones((s.n_particles, 2))}, k=1.0, ko=0.1)
    with pytest.raises(ValueError, match="n_steps"):
        dyn.run(s, u0, n_steps=10, rtol=1e-6, k=1.0, ko=0.1)
    with pytest.raises(ValueError, match="needs rtol"):
        dyn.run(s, u0, t_final=1.0, method="dopri5", k=1.0, ko=0.1)
    # the defaults: the exact exponential for the (affine) linear law; for the nonlinear one DOP853
    # unless ETDRK4's pilot predicts it cheaper (not from rest: tests/test_exponential.py)
    assert dyn.run(s, u0, t_final=1.0, rtol=1e-6, k=1.0, ko=0.1).attrs["method"] == "krylov"
    assert dyn.run(s, u0, t_final=1.0, rtol=1e-6, law="nonlinear", k=1.0, ko=0.1).attrs["method"] == "dop853"
    with pytest.raises(ValueError, match="krylov.*linear"):
        dyn.run(s, u0, t_final=1.0, rtol=1e-6, law="nonlinear", method="krylov", k=1.0, ko=0.1)
    with pytest.raises(ValueError, match="fixed dt"):
        dyn.run(s, u0, t_final=1.0, rtol=1e-6, method="rk2", k=1.0, ko=0.1)
    with pytest.raises(ValueError, match="give dt"):
        dyn.run(s, u0, t_final=1.0, k=1.0, ko=0.1)
    with pytest.raises(ValueError, match="rtol"):
        dyn.run(s, u0, t_final=1.0, rtol=-1.0, k=1.0, ko=0.1)


def test_dormand_prince_tableau_satisfies_its_order_conditions():
    """Row sums give the nodes; the 5th-order weights meet the conditions up to order 5 (the
    bushy and tall trees checked), the embedded ones up to order 4; e = b - b* sums to 0."""
    T = DOPRI5_TABLEAU
    c = np.array(T["c"])
    A = np.zeros((7, 7))
    for i, row in enumerate(T["a"]):
        A[i, :len(row)] = row
    b, e = np.array(T["b"]), np.array(T["e"])
    bs = b - e
    np.testing.assert_allclose(A.sum(axis=1), c, atol=1e-15)
    for w, order in ((b, 5), (bs, 4)):
        for p in range(1, order + 1):
            assert abs(w @ c ** (p - 1) - 1 / p) < 1e-14, (order, p)
        assert abs(w @ (A @ c) - 1 / 6) < 1e-14
        if order >= 4:
            assert abs(w @ (A @ A @ c) - 1 / 24) < 1e-14
            assert abs(w @ (c * (A @ c)) - 1 / 8) < 1e-14
    assert abs(e.sum()) < 1e-15 and abs(b[6]) == 0  # FSAL: the last stage is the next first
    np.testing.assert_allclose(A[6, :6], b[:6], atol=0)


def test_dop853_tableau_satisfies_its_order_conditions():
    """The coefficients the compiled DOP853 takes: row sums are the nodes, the weights meet
    the quadrature conditions up to order 8 and the first trees of orders 3-4, both error
    weights annihilate constants (sum to 0), as an error estimate must."""
    from oddbands.dynamics.schemes import tableau

    T = tableau("dop853")
    A, b, c = T["A"], T["b"], T["c"]
    np.testing.assert_allclose(A.sum(axis=1), c, atol=1e-14)
    for p in range(1, 9):
        assert abs(b @ c ** (p - 1) - 1 / p) < 1e-13, p
    assert abs(b @ (A @ c) - 1 / 6) < 1e-13 and abs(b @ (A @ A @ c) - 1 / 24) < 1e-13
    assert abs(b @ (c * (A @ c)) - 1 / 8) < 1e-13
    assert abs(T["e5"].sum()) < 1e-13 and abs(T["e3"].sum()) < 1e-13


def test_the_old_stepper_module_warns_and_still_points_at_the_kernels():
    import importlib
    import sys

    sys.modules.pop("oddbands.stepper", None)
    with pytest.warns(DeprecationWarning, match="oddbands.evaluator.realspace"):
        old = importlib.import_module("oddbands.stepper")
    assert old.integrate_dopri5 is not None and old.DOPRI5_TABLEAU is DOPRI5_TABLEAU


def test_blowup_diagnosis_is_a_hook_the_caller_can_replace():
    """The stepper does no stability analysis itself: the message quotes whatever the hook
    returns (the linear spectrum by default), and diagnose=None leaves it out."""
    import xarray as xr

    s = smp.finite_sample(HONEY, (6, 6))
    p = dict(k1=9.6, k2=0.4, ko1=6.0, ko2=-1.0)  # bulk-unstable at K
    u0 = 1e-6 * np.random.default_rng(5).normal(size=(s.n_particles, 2))
    seen = []

    def hook(st, **where):
        seen.append((st.sample is s, st.values["ko1"]))
        return xr.Dataset(attrs={"summary": "CUSTOM DIAGNOSIS"})

    with pytest.raises(dyn.BlowUp, match="CUSTOM DIAGNOSIS") as info:
        dyn.run(s, u0, t_final=400.0, rtol=1e-6, diagnose=hook, **p)
    assert seen == [(True, 6.0)] and info.value.predicted.attrs["summary"] == "CUSTOM DIAGNOSIS"
    with pytest.raises(dyn.BlowUp) as info:
        dyn.run(s, u0, t_final=400.0, rtol=1e-6, diagnose=None, **p)
    assert info.value.predicted is None and "Linear spectrum" not in str(info.value)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_krylov_error_follows_the_tolerance_against_the_exact_propagator():
    """The Krylov route's rtol targets the global RMS error (its docstring; the summed local
    estimates are a bound only for a contraction, so the check is against the Bloch-block
    exact propagator, not the estimate): the RMS error at every snapshot stays below
    atol + rtol rms(u0) (damped sample: rms(y) only decays), the reported estimate is not an
    underestimate by more than 10x where the error is above round-off, and looser
    tolerances give larger errors."""
    rng = np.random.default_rng(21)
    s = smp.finite_sample(TRI, (12, 12))
    p = dict(k=0.2, ko=1.0)
    u0 = 0.05 * rng.normal(size=(s.n_particles, 2))
    times = np.linspace(0.0, 20.0, 5)
    exact = dyn.propagate_exact(s, u0, times, **p).u.values
    errs = []
    for rtol in (1e-4, 1e-7, 1e-10):
        ds = dyn.run(s, u0, dt=5.0, t_final=20.0, rtol=rtol, **p)
        assert ds.attrs["method"] == "krylov" and ds.attrs["error_estimate"] <= ds.attrs["atol"] + rtol * _rms(u0)
        err = max(_rms(ds.u.values[i] - exact[i]) for i in range(len(times)))
        assert err <= ds.attrs["atol"] + rtol * _rms(u0), (rtol, err)
        if err > 1e-13 * _rms(u0):
            assert err < 10 * ds.attrs["error_estimate"], (rtol, err, ds.attrs["error_estimate"])
        errs.append(err)
    assert errs[0] > 10 * errs[1] > 10 * errs[2] or errs[2] < 1e-13 * _rms(u0), errs


def test_krylov_closes_on_a_plane_wave():
    """Movie 2's start is a pair of eigenvectors of M: the Krylov space is invariant after two
    dimensions, so t_f = 100 takes a handful of matrix-vector products (an explicit pair
    needs ~10^3, bound by |lambda|max t_f = 450) and is exact to round-off."""
    s = smp.finite_sample(TRI, (30, 30))
    p = dict(k=0.0, ko=1.0)
    u0 = dyn.plane_wave(s, (0, -1), 1, 0.2, **p).u.values
    ref = dyn.propagate_exact(s, u0, [100.0], **p).u.values[-1]
    ds = dyn.run(s, u0, t_final=100.0, dt=100.0, rtol=1e-10, **p)
    assert ds.attrs["rhs_evaluations"] <= 20 and ds.attrs["krylov_dim_max"] <= 20
    # the rtol bound in RMS, with a round-off floor: |λ|max t_f ε |u| accumulated by the expm
    assert _rms(ds.u.values[-1] - ref) <= 1e-10 * _rms(u0) + 450 * 1e-16 * 0.2


@pytest.mark.parametrize("start", [0.01, 0.0, 1e-9])
@pytest.mark.parametrize("mass", [None, 0.7])
def test_krylov_forced_clamped_open_sample_equals_a_dense_matrix_exponential(mass, start):
    """No inversion symmetry (staggered next-nearest constants), open edges, clamps, an
    external force, drag and inertia: the Krylov run against scipy.linalg.expm of the dense
    augmented matrix [[M, c], [0, 0]] built from forces.force_matrix (no kernel, no Krylov).
    Also from rest and from a start far smaller than the force's response (start = RMS scale
    of u0), where the tolerance and the augmented column's scale cannot come from |u0|."""
    import scipy.linalg as sla

    base = ob.honeycomb()
    bonds = [b if b.k == "k1" else ob.Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}") for b in base.bonds]
    lat = ob.Lattice(base.vectors, base.sites, bonds, name="staggered")
    p = dict(k1=1.0, ko1=0.2, k2A=0.3, ko2A=0.25, k2B=0.3, ko2B=-0.1)
    s = smp.finite_sample(lat, (4, 3), periodic=False)
    rng = np.random.default_rng(22)
    N, gam = s.n_particles, 1.2
    u0, f, clamped = start * rng.normal(size=(N, 2)), 0.02 * rng.normal(size=(N, 2)), [0, 5]
    free = np.ones(2 * N)
    free[[0, 1, 10, 11]] = 0.0
    D = smp.force_matrix(s, **p).toarray()
    if mass is None:
        M, c, y0 = -(free / gam)[:, None] * D, free / gam * f.ravel(), u0.ravel()
    else:
        Z = np.zeros((2 * N, 2 * N))
        M = np.block([[Z, np.diag(free)], [-(free / mass)[:, None] * D, -gam * np.diag(free / mass)]])
        c, y0 = np.concatenate([np.zeros(2 * N), free / mass * f.ravel()]), np.concatenate([u0.ravel(), np.zeros(2 * N)])
    n = len(y0)
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = M, c
    ref = np.array([(sla.expm(aug * t) @ np.append(y0, 1.0))[:2 * N] for t in (1.0, 2.0)])
    for rtol in (1e-6, 1e-9):
        ds = dyn.run(s, u0, dt=1.0, t_final=2.0, rtol=rtol, atol=1e-3 * rtol * _rms(ref), gamma=gam, mass=mass,
                     force=f, clamped=clamped, **p)
        assert ds.attrs["method"] == "krylov"
        err = _rms(ds.u.values[1:].reshape(2, -1) - ref)
        assert err <= ds.attrs["atol"] + rtol * _rms(ref), (mass, rtol, err)
        np.testing.assert_array_equal(ds.u.values[:, clamped], np.broadcast_to(u0[clamped], (3, 2, 2)))


@pytest.mark.parametrize("scale, t_final", [(0.0, 10.0), (1e-6, 10.0), (1e-12, 0.1)])
def test_krylov_forced_run_from_rest_or_a_tiny_start_equals_a_dense_matrix_exponential(scale, t_final):
    """A constant force on a damped (stable) triangular sample, from rest or from a start far
    below the force's response: the Krylov run against scipy.linalg.expm of the dense
    augmented matrix [[-D, f], [0, 0]] (overdamped, gamma = 1: u' = -D u + f). The RMS error
    stays below atol + rtol rms(u(T)) (a damped non-normal M: the summed local estimates
    are not a proof, so the check is against the dense exponential; the round-off floor
    |lambda|max T eps rms(u) ~ 1e-15 is far below it)."""
    import scipy.linalg as sla

    s = smp.finite_sample(TRI, (6, 6))
    N, n = s.n_particles, 2 * s.n_particles
    p = dict(k=1.0, ko=0.3)
    f = 0.02 * np.random.default_rng(24).normal(size=(N, 2))
    u0 = scale * np.ones((N, 2))
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = -smp.force_matrix(s, **p).toarray(), f.ravel()
    ref = (sla.expm(aug * t_final) @ np.append(u0.ravel(), 1.0))[:n]
    # stable (the two translations are zero modes, driven linearly by the mean force): no blow-up
    assert np.linalg.eigvals(aug[:n, :n]).real.max() < 1e-12
    rtol, atol = 1e-8, 1e-12
    ds = dyn.run(s, u0, dt=t_final, t_final=t_final, rtol=rtol, atol=atol, force=f, **p)
    err = _rms(ds.u.values[-1].ravel() - ref)
    assert err <= atol + rtol * _rms(ref), (err, _rms(ref), ds.attrs["error_estimate"])
    assert ds.attrs["error_estimate"] <= atol + rtol * _rms(ref)


def test_krylov_run_that_overflows_to_nan_reports_a_blowup():
    """A state whose squared norm overflows (|u| ~ 1e155, below the default threshold
    100 max|u0|) makes the Krylov basis NaN: the run must stop with BlowUp ("non-finite"),
    not return NaN displacements (max(amp, nan) silently drops a NaN)."""
    s = smp.finite_sample(TRI, (3, 3))
    u0 = 1e155 * np.random.default_rng(25).normal(size=(s.n_particles, 2))
    # errstate: the BlowUp history's np.linalg.norm of the 1e155 start overflows too
    with pytest.raises(dyn.BlowUp, match="non-finite"), np.errstate(over="ignore"):
        dyn.run(s, u0, t_final=1.0, dt=1.0, rtol=1e-6, k=1.0, ko=0.1)


def test_coinciding_particles_stop_the_nonlinear_run_with_a_non_finite_blowup():
    """Two particles on one spot: the pair force divides by r = 0 (IEEE in the SIMD
    kernel: a non-finite force, no ZeroDivisionError). Both the fixed-step and the adaptive
    run must stop with BlowUp ("non-finite"), not shrink the step forever."""
    s = smp.finite_sample(TRI, (3, 3), periodic=False)
    u0 = np.zeros((s.n_particles, 2))
    t, h = int(s.tail[0]), int(s.head[0])
    u0[h] = s.positions[t] - s.positions[h]  # the head sits on the tail
    with pytest.raises(dyn.BlowUp, match="non-finite"), np.errstate(invalid="ignore", over="ignore"):
        dyn.run(s, u0, t_final=1.0, dt=1.0, rtol=1e-6, law="nonlinear", k=1.0, ko=0.1)
    with pytest.raises(dyn.BlowUp, match="non-finite"), np.errstate(invalid="ignore", over="ignore"):
        dyn.run(s, u0, dt=0.01, t_final=0.1, law="nonlinear", k=1.0, ko=0.1, diagnose=None)


def test_small_matrix_exponential_of_the_krylov_route_equals_scipy():
    """The compiled Padé (6, 6) with scaling and squaring on the Hessenberg-sized matrices the
    Krylov steps exponentiate: rotations of up to 500 radians (the squaring multiplies the
    rounding by ~2^10) and a damped non-normal block, against scipy.linalg.expm."""
    import scipy.linalg as sla

    from oddbands.dynamics.krylov import _expm

    rng = np.random.default_rng(23)
    for scale in (0.1, 3.0, 50.0, 500.0):
        X = rng.normal(size=(12, 12))
        X = scale * (X - X.T) / np.abs(X - X.T).sum(axis=1).max() - 0.05 * np.eye(12) + 0.1 * np.triu(X, 1)
        ref = sla.expm(X)
        np.testing.assert_allclose(_expm(X), ref, rtol=0, atol=1e-16 * 2 ** 10 * scale * np.abs(ref).max() + 1e-15)


@pytest.mark.parametrize("mass, observe", [(None, False), (0.7, False), (None, True)])
def test_result_dataset_built_directly_is_identical_to_the_public_constructor(mass, observe):
    """run()'s Dataset skips xarray's merge for the sample's coordinates (built once per sample):
    it must be what xarray's public constructor builds from the same data (values, dims, coords,
    indexes, attrs), and two results must not share their coordinates' attrs."""
    from oddbands.dynamics.stepper import _direct, _public

    s = smp.finite_sample(HONEY, (3, 3))
    T = 4
    rec = np.random.default_rng(3).normal(size=(T, s.dim * (2 if mass else 1)))
    data = {"u": (("time", "site", "xy"), rec[:, :s.dim].reshape(T, -1, 2), {"long_name": "u"})}
    if mass:
        data["v"] = (("time", "site", "xy"), rec[:, s.dim:].reshape(T, -1, 2), {"long_name": "v"})
    extra = {"time": np.linspace(0, 1, T)}
    if observe:
        extra["obs_time"] = np.linspace(0, 1, 7)
        data["w"] = ("obs_time", np.arange(7.0), {"long_name": "observable"})
    a, b = _direct(s, data, extra, {"x": 1}), _public(s, data, extra, {"x": 1})
    assert a.identical(b) and list(a.variables) == list(b.variables) and dict(a.sizes) == dict(b.sizes)
    assert set(a.xindexes) == set(b.xindexes) == set(b.indexes)
    a.x0.attrs["note"] = "mine"
    assert "note" not in _direct(s, data, extra, {"x": 1}).x0.attrs
    ds = dyn.run(s, np.zeros((s.n_particles, 2)), t_final=0.5, dt=0.25, rtol=1e-6, mass=mass, **HP)
    assert list(ds.time.values) == [0.0, 0.25, 0.5] and ds.indexes["site"].equals(b.indexes["site"])
    # the coordinates' buffers are shared with the per-sample cache: a write into one result's
    # must raise, and leave a later result and the cache as the public constructor builds them
    names = np.array([site.name for site in s.lattice.sites])[s.basis]
    for name in ("basis", "x0", "y0", "site", "xy"):
        with pytest.raises(ValueError, match="read-only"):
            ds[name].values[0] = ds[name].values[-1]
        with pytest.raises((ValueError, TypeError)):  # numpy's read-only / view error, or an index's
            a[name][0] = a[name].values[-1]
    later = dyn.run(s, np.zeros((s.n_particles, 2)), t_final=0.5, dt=0.25, rtol=1e-6, mass=mass, **HP)
    assert list(later.basis.values) == list(names) and not np.shares_memory(later.u.values, ds.u.values)
    np.testing.assert_array_equal(later.x0.values, s.positions[:, 0])
    assert _direct(s, data, extra, {"x": 1}).identical(_public(s, data, extra, {"x": 1}))


@pytest.mark.parametrize("name", ["u", "v", "time", "obs_time", "site", "xy", "x0", "y0", "basis"])
def test_an_observable_named_like_a_variable_or_coordinate_of_the_result_is_refused(name):
    """Such an observable would replace the variable or vanish behind the coordinate (xarray's
    public constructor raised); "v" is taken only with inertia. Other names stay accepted."""
    from oddbands.dynamics.stepper import _direct

    s = smp.finite_sample(TRI, (3, 3))
    u0, W = 1e-2 * np.ones((s.n_particles, 2)), np.ones((s.n_particles, 2))
    for mass in (None, 0.7):
        if name == "v" and mass is None:
            ds = dyn.run(s, u0, dt=0.05, n_steps=4, k=1.0, ko=0.1, observe={"v": W})
            assert ds.v.dims == ("obs_time",)
            continue
        with pytest.raises(ValueError, match=f"observable name '{name}' is taken"):
            dyn.run(s, u0, dt=0.05, n_steps=4, mass=mass, k=1.0, ko=0.1, observe={"mine": W, name: W})
    # the direct build itself refuses the clash, as the public constructor does
    if name not in ("u", "v"):
        data = {name: ("obs_time", np.arange(3.0), {})}
        extra = {"time": np.linspace(0, 1, 2), "obs_time": np.linspace(0, 1, 3)}
        with pytest.raises(ValueError, match="both data_vars and coords"):
            _direct(s, data, extra, {})
    ds = dyn.run(s, u0, dt=0.05, n_steps=4, k=1.0, ko=0.1, observe={"mine": W})
    # the observable is sum W u with W = 1 on every component: the sum of u
    np.testing.assert_allclose(ds.mine.real, ds.u.sum(("site", "xy")).values, rtol=1e-13)


@pytest.mark.parametrize("law", ["linear", "nonlinear"])
@pytest.mark.parametrize("mass", [None, 0.7])
def test_direct_overdamped_kernel_is_the_system_call_bit_for_bit(law, mass):
    """The ETD loops and the public g call the law's kernel directly (one numba dispatch less);
    it must be the branch system() takes, the same bits (and system itself when inertial)."""
    rng = np.random.default_rng(5)
    s = smp.finite_sample(HONEY, (4, 4))
    st = setup(s, HP, law=law, gamma=1.3, mass=mass, force=rng.normal(size=(s.n_particles, 2)), clamped=[2])
    args = kernel_args(st)
    y = 0.1 * rng.normal(size=s.dim if mass is None else 2 * s.dim)
    a, b = np.empty_like(y), np.empty_like(y)
    kernel, kargs = realspace.overdamped_kernel(args)
    kernel(*kargs, y, a)
    realspace.system(*args, y, b)
    assert (kernel is realspace.system) == (mass is not None)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(realspace.evaluator(args)(y), b)


def test_every_benchmark_script_parses():
    """No test imports benchmarks/ (they are run by hand), so a script that does not parse
    (an unclosed docstring) would go unnoticed: parse each one (milliseconds, nothing runs)."""
    import ast
    from pathlib import Path

    scripts = sorted((Path(__file__).resolve().parents[1] / "benchmarks").glob("*.py"))
    assert scripts
    for path in scripts:
        ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
