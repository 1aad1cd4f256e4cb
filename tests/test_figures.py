"""Figure functions run in fast mode under Agg, and their *data* is the physics."""
import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from oddbands import figures, storage  # noqa: E402


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("figs")


def test_fig4b_data(out):
    png, nc = figures.fig4b(out, fast=True)
    assert png.stat().st_size > 10_000
    ds = storage.load(nc)
    rc, s = ds.critical_ratio.values, ds.s.values
    ticks = ds.attrs["ticks"]
    on_gm = s <= ticks[1]
    np.testing.assert_allclose(rc[on_gm], 1 / np.sqrt(3), rtol=1e-12)  # 1/√3 on Γ-M
    assert rc[np.argmin(np.abs(s - ticks[2]))] < 1e-6  # 0 at K
    assert set(np.unique(ds.waves.values)) == {0, 1}  # the map has both regions


def test_bands_figure_data(out):
    png, nc = figures.bands_triangular(out, fast=True)
    ds = storage.load(nc)
    # ω = -iλ with λ the eigenvalues of D: at M, λ = 3 and 5 for k = 1, k^o = 0.5
    # (tr D = tr A = 8, det D = (1 + 1/4) det A = 15)
    i = int(np.argmin(np.abs(ds.s.values - ds.attrs["ticks"][1])))
    np.testing.assert_allclose(np.sort(ds.eigenvalue.values[i].real), [3.0, 5.0], atol=1e-9)


def test_fig4a_data_on_the_analytic_lines(out):
    from oddbands.continuum import exceptional_line

    png, nc = figures.fig4a(out, fast=True)
    ds = storage.load(nc)
    # the triangular lattice's line: A = 2K^o and B = 2μ (SI), so Ã = 2 K̃^o
    np.testing.assert_allclose(ds.triangular_A.values, 2 * ds.triangular_Ko.values, rtol=1e-12)
    np.testing.assert_allclose(ds.triangular_Ko.values, ds.r.values, rtol=1e-12)  # K̃^o = k^o/k
    # the region map switches from overdamped to waves across Ã = 1/K̃ - K̃
    for Kt in (0.4, 0.9, 1.6):
        At = exceptional_line(Kt)
        j = int(np.argmin(np.abs(ds.Ko.values - Kt)))
        Kgrid = ds.Ko.values[j]
        edge = exceptional_line(Kgrid)
        above = ds.region.sel(Ko=Kgrid, A=edge + 0.3, method="nearest")
        below = ds.region.sel(Ko=Kgrid, A=edge - 0.3, method="nearest")
        assert (int(above), int(below)) == (1, 0), (Kt, At)


def test_fig4c_orthogonal_colinear_spiral(out):
    png, nc = figures.fig4c(out, fast=True)
    ds = storage.load(nc)
    d0, d1 = ds.below_mode0.values[0], ds.below_mode1.values[0]
    assert abs(np.dot(d0, d1)) < 1e-12 * np.linalg.norm(d0) * np.linalg.norm(d1)  # orthogonal at k^o = 0
    a0, a1 = ds.at_mode0.values[0], ds.at_mode1.values[0]
    assert abs(a0[0] * a1[1] - a0[1] * a1[0]) < 1e-6 * np.linalg.norm(a0) * np.linalg.norm(a1)  # colinear at the EP
    s = ds.above_mode0.values
    angle = np.unwrap(np.arctan2(s[:, 1], s[:, 0]))
    assert abs(angle[-1] - angle[0]) > np.pi  # the spiral turns
    # times in γ/k: η = nγ/V with one site per cell of area √3/2
    assert ds.attrs["time_unit"] == "gamma/k" and ds.attrs["eta"] == pytest.approx(2 / np.sqrt(3), rel=1e-14)
    # the panels that say "coincide" are those whose two trajectories are one: a conjugate pair above the EP
    np.testing.assert_allclose(ds.above_mode0.values, ds.above_mode1.values, atol=1e-12)
    assert np.abs(ds.below_mode0.values - ds.below_mode1.values).max() > 0.5


def test_fig3_strain_circle_and_quarter_period_lag(out):
    from oddbands.continuum import continuum_eigenvalues

    png, nc = figures.fig3(out, fast=True)
    ds = storage.load(nc)
    lam = complex(ds.attrs["eigenvalue_re"], ds.attrs["eigenvalue_im"])
    q2 = (2 * np.pi) ** 2
    assert min(abs(lam - e) for e in continuum_eigenvalues(0.02, 0.02, 0.0, 1.0, 2 * np.pi)) < 1e-12 * q2
    S = ds.strain_tau.values[:, 0, 2:]
    T = ds.stress_tau.values[:, 0, 2:]
    r = np.linalg.norm(S, axis=1)
    # a decaying, nearly circular orbit: the polarisation (1 + s̃, -K̃) with K̃ = 2K^o/B = 100 and
    # s̃ = sqrt(1 - K̃²) ≈ 100i is circular to O(1/K̃), so the radius wobbles by ~1%
    envelope = r / (r[0] * np.exp(-lam.real * ds.time.values))
    assert np.all(np.abs(envelope - 1) < 0.03)
    cos = np.einsum("ti,ti->t", S, T) / (np.linalg.norm(S, axis=1) * np.linalg.norm(T, axis=1))
    assert np.all(np.abs(cos) < 0.05)  # stress 90° out of phase with strain (K^o >> B, μ)
    gif = figures.fig3_animation(out, fast=True)[0]
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")


def test_fig2c_continuum_curves_and_sample_points(out):
    from oddbands.continuum import poisson_ratios

    png, nc = figures.fig2c(out, fast=True)
    ds = storage.load(nc)
    k1, k2 = 9.6, 0.4
    x = ds.x.values  # k1^o; k2^o = -k1^o/6 makes A = 0
    B = (k1 + 6 * k2) / (2 * np.sqrt(3))  # SI Eqs. HexB-HexK (checked by oddbands check)
    mu = np.sqrt(3) * k2 / 2
    Ko = np.sqrt(3) * (-x / 6) / 2
    closed = poisson_ratios(B, mu, Ko)
    np.testing.assert_allclose(ds.curve_nu.values, closed["nu"], rtol=1e-12)
    np.testing.assert_allclose(ds.curve_nu_odd.values, closed["nu_odd"], rtol=1e-12)
    stable = ds.stable.values
    ko1 = ds.ko1.values
    assert stable[ko1 <= 3].all() and not stable[ko1 >= 5.75].any()  # bulk unstable beyond 5.7131
    # the 15 x 8 points sit within the O(1/L) finite-size deviation of the continuum
    Kp = np.sqrt(3) * (-ko1 / 6) / 2
    pts = poisson_ratios(B, mu, Kp)
    assert np.all(np.abs(ds.nu.values[stable] - pts["nu"][stable]) < 0.15)
    assert np.all(np.abs(ds.nu_odd.values[stable] - pts["nu_odd"][stable]) < 0.15)
    assert np.all(np.isnan(ds.nu.values[~stable]))
    # the shaded ranges: K-point bulk threshold 4√51/5 (oddbands check fig2_stability); the
    # zigzag edge threshold of the strips (tests/test_strips.py ties it to a periodic sample)
    assert abs(ds.attrs["bulk_threshold"] - 4 * np.sqrt(51) / 5) < 1e-6
    assert 3.85 < ds.attrs["edge_threshold"] < 3.95 and ds.attrs["edge_threshold_error"] < 1e-3


def test_inertial_phases_data(out):
    png, nc = figures.inertial_phases(out, fast=True)
    assert png.stat().st_size > 10_000
    ds = storage.load(nc)
    tri = ds.sel(lattice="triangular")
    # k^o = 0: every mode is overdamped below m k/γ² = 1/(4 λ_max), λ_max = 6k at M
    assert float(tri.overdamped_limit.sel(activity=0.0)) == pytest.approx(1 / 24, rel=1e-12)
    assert np.all(tri.phase.sel(activity=0.0).values[tri.inertia.values < 1 / 24] == 0)
    # growth above m_c = γ² a/b² minimised over the zone; the minimum is at K, where
    # (sympy) λ = 9/2 (k ± i k^o), so m_c k/γ² = 2/(9 r²) (inertial_stability's
    # Nelder-Mead over the whole zone finds the same, tests/test_inertia.py)
    import sympy as sp
    import oddbands as ob

    K = ob.high_symmetry_points(ob.triangular())["K"]
    from oddbands.symbolic import parameter_symbol

    k, ko = parameter_symbol("k"), parameter_symbol("ko")
    DK = ob.dynamical_matrix(ob.triangular()).subs({ob.qx: sp.nsimplify(K[0] / np.pi) * sp.pi, ob.qy: 0})
    lam = [sp.simplify(v) for v in DK.eigenvals()]
    assert {sp.simplify(v - sp.Rational(9, 2) * (k + sp.I * ko)) == 0 for v in lam} == {True, False}
    r = tri.activity.values[1:]
    np.testing.assert_allclose(tri.critical_inertia.values[1:], 2 / (9 * r**2), rtol=1e-12)
    for a in (0.2, 0.5):
        row = tri.phase.sel(activity=a, method="nearest")
        np.testing.assert_array_equal(row.values == 2, tri.inertia.values > 2 / (9 * float(row.activity) ** 2))
    # the Fig. 2 honeycomb is overdamped-unstable at K beyond k1^o = 5.7131427 (k1 = 9.6):
    # there every inertia number grows
    hc = ds.sel(lattice="honeycomb")
    beyond = hc.activity.values > 5.7131427 / 9.6
    assert np.all(hc.phase.values[beyond] == 2) and np.all(hc.phase.values[~beyond][:, 0] != 2)


def test_bands_inertial_data(out):
    png, nc = figures.bands_inertial(out, fast=True)
    ds = storage.load(nc)
    # at M, λ = 3 and 5 (test_bands_figure_data); 0.5 s² + s + λ = 0 gives s = -1 ± i√(2λ-1)
    i = int(np.argmin(np.abs(ds.path.values - ds.attrs["ticks"][1])))
    want = np.concatenate([-1 + 1j * np.sqrt([5, 9]), -1 - 1j * np.sqrt([5, 9])])
    np.testing.assert_allclose(np.sort_complex(ds.s.values[i]), np.sort_complex(want), atol=1e-9)


@pytest.mark.slow
def test_ep_generic_figure_data(out):
    png, nc = figures.ep_generic(out, fast=True)
    assert png.stat().st_size > 10_000
    ds = storage.load(nc)
    # 12: the count of test_exceptional.test_the_zone_search_misses_no_ep (independent solve)
    assert ds.sizes["ep"] == 12 and int(ds.charge.sum()) == 0  # a periodic zone holds zero net charge
    assert np.all(np.abs(ds.splitting_exponent.values - 0.5) <= 0.05)
    assert not ds.attrs["real_characteristic_polynomial"]


def test_parallel_map_is_the_plain_loop():
    """Forked workers return what the loop returns, in order; a worker's error reaches the caller."""
    import math

    from oddbands._figure_output import parallel_map

    items = [(3.0, 4.0), (5.0, 12.0), (1e-300, 1e-300), (8.0, 15.0)]
    assert parallel_map(math.hypot, items, jobs=2) == [math.hypot(*a) for a in items]
    assert parallel_map(math.hypot, items, jobs=1) == [math.hypot(*a) for a in items]
    with pytest.raises(ValueError):
        parallel_map(math.sqrt, [(1.0,), (-1.0,)], jobs=2)


def _hypot_in_a_daemon(items, queue):
    import math

    from oddbands._figure_output import parallel_map

    queue.put(parallel_map(math.hypot, items, jobs=2))


def test_parallel_map_in_a_daemon_process_runs_the_loop():
    """A daemonic process (a multiprocessing.Pool worker) may not have children: the loop runs."""
    import math
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    items = [(3.0, 4.0), (5.0, 12.0)]
    queue = ctx.Queue()
    p = ctx.Process(target=_hypot_in_a_daemon, args=(items, queue), daemon=True)
    p.start()
    got = queue.get(timeout=60)
    p.join(timeout=60)
    assert got == [math.hypot(*a) for a in items] and p.exitcode == 0
