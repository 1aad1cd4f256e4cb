"""Strips: spectra against finite samples and the bulk, edge thresholds, the time-stepper,
spectral winding and the skin effect against open pieces and mpmath."""
import mpmath
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

import oddbands as ob
from oddbands import edges, skin
from oddbands.dynamics import run
from oddbands.lattice import LatticeError
from oddbands.numeric import ParameterError, numeric_dynamical_matrix
from oddbands.sample import finite_sample, force_matrix
from oddbands.strips import strip_matrix

HC = ob.honeycomb()


def fig2(t):
    """The Fig. 2 family: k1 = 9.6, k2 = 0.4, k2^o = -k1^o/6."""
    return dict(k1=9.6, k2=0.4, ko1=t, ko2=-t / 6)


def staggered_honeycomb():
    """Honeycomb whose NNN sublattices carry their own constants: no inversion centre."""
    bonds = [b if b.k == "k1" else ob.Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}")
             for b in HC.bonds]
    return ob.Lattice(HC.vectors, HC.sites, bonds, name="honeycomb-staggered")


STAG = dict(k1=1.0, ko1=0.2, k2A=0.3, k2B=0.3, ko2A=0.4, ko2B=-0.3)


def matched_distance(a, b):
    d = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    r, c = linear_sum_assignment(d)
    return d[r, c].max()


# -- construction -------------------------------------------------------------------------

def test_directions_and_errors():
    assert ob.strip(HC, "zigzag", 3).direction == (1, 0)
    assert ob.strip(HC, "armchair", 3).direction == (1, 2)  # a1 + 2 a2 = (√3, 0)
    assert ob.strip(ob.triangular(), "armchair", 3).direction == (-1, 2)
    with pytest.raises(LatticeError, match="hexagonal"):
        ob.strip(ob.square(), "zigzag", 3)
    with pytest.raises(LatticeError, match="not primitive"):
        ob.strip(HC, (2, 4), 3)
    with pytest.raises(LatticeError, match="positive integer"):
        ob.strip(HC, "zigzag", 0)
    with pytest.raises(LatticeError, match="edges"):
        ob.strip(HC, "zigzag", 3, edges="sticky")
    with pytest.raises(ValueError, match="1-D wavevector"):
        ob.spectrum(ob.strip(HC, "zigzag", 2), [[0.1, 0.2]], **fig2(1.0))


def test_zigzag_termination_cuts_one_bond_per_edge_site():
    s = ob.strip(HC, "zigzag", 4)
    assert "lower ['A'], upper ['B']" in s.termination
    counts = {}
    for b in s.supercell.bonds:
        if b.k == "k1":
            for end in (b.tail, b.head):
                counts[end] = counts.get(end, 0) + 1
    assert counts["A[0]"] == 2 and counts["B[3]"] == 2  # zigzag: one NN bond cut
    assert all(counts[n] == 3 for n in counts if n not in ("A[0]", "B[3]"))


@pytest.mark.parametrize("lattice,params", [(HC, fig2(2.5)), (staggered_honeycomb(), STAG)])
def test_zigzag_strip_equals_sample_periodic_along_the_edge(lattice, params):
    # independent assembly: the sample's sparse real-space D (oddbands.sample), periodic
    # along y = T with 4 rows (q_par = 2πm/4), open across: the union of D(q_par) spectra
    s = ob.strip(lattice, "zigzag", 6)
    smp = finite_sample(lattice, (3, 4), periodic=(False, True), cell="rectangular")  # 3 rect = 6 cells
    ev = np.linalg.eigvals(force_matrix(smp, **params).toarray())
    q = 2 * np.pi * np.arange(4) / 4
    strip_ev = ob.spectrum(s, q, **params).eigenvalue.values.ravel()
    assert matched_distance(ev, strip_ev) < 1e-11 * np.abs(ev).max()


def test_armchair_strip_equals_sample_periodic_along_the_edge():
    s = ob.strip(HC, "armchair", 6)  # 6 cells of width 1/2 = 3 rectangular cells along y
    smp = finite_sample(HC, (4, 3), periodic=(True, False), cell="rectangular")
    params = fig2(3.0)
    ev = np.linalg.eigvals(force_matrix(smp, **params).toarray())
    q = 2 * np.pi * np.arange(4) / (4 * s.period)
    assert matched_distance(ev, ob.spectrum(s, q, **params).eigenvalue.values.ravel()) < 1e-11 * np.abs(ev).max()


def test_clamped_edges_are_the_inner_block_of_a_wider_free_strip():
    free = ob.strip(HC, "zigzag", 7)
    clamped = ob.strip(HC, "zigzag", 3, edges="clamped")
    reach = 2  # bonds reach one cell across (S = a2); two cells of margin is more than enough
    inner = np.arange(2 * 2 * reach, 2 * 2 * (reach + 3))
    q = np.array([0.3, 2.0])
    Df = strip_matrix(free, q, **fig2(2.0))[:, inner[:, None], inner[None, :]]
    assert np.abs(Df - strip_matrix(clamped, q, **fig2(2.0))).max() < 1e-13
    # clamped: no zero modes at q = 0
    assert np.abs(np.linalg.eigvals(strip_matrix(clamped, [0.0], **fig2(2.0))[0])).min() > 1e-3


def test_harmonics_reproduce_the_symbolic_matrix():
    s = ob.strip(staggered_honeycomb(), "armchair", 3)
    f = numeric_dynamical_matrix(s.supercell)
    q = np.array([0.0, 0.77, -1.3])
    sym = f(q[:, None] * s.tangent, **STAG)
    assert np.abs(strip_matrix(s, q, **STAG) - sym).max() < 1e-13 * np.abs(sym).max()


# -- bulk limit ---------------------------------------------------------------------------

def test_strip_bands_fill_in_the_projected_bulk_bands():
    # each bulk eigenvalue at (q_par, q_perp) is approached by a strip eigenvalue at q_par,
    # more closely as the width grows: q_perp is quantised in steps ~ π/(W w), so the typical
    # distance falls like 1/W (doubling W: ratio ~ 1/2; asserted < 0.7)
    q_par = 1.1
    params = fig2(2.0)
    s0 = ob.strip(HC, "zigzag", 1)
    qperp = np.linspace(-6, 6, 241)
    qq = q_par * s0.tangent + qperp[:, None] * s0.normal
    # eigenvalues only (error_bound=False): the bounds were most of this test's time
    bulk = ob.spectrum(HC, qq, fast=False, error_bound=False, **params).eigenvalue.values.ravel()
    med, p90 = [], []
    for W in (6, 12, 24):
        lam = ob.spectrum(ob.strip(HC, "zigzag", W), [q_par], error_bound=False, **params).eigenvalue.values[0]
        d = np.abs(bulk[:, None] - lam[None, :]).min(axis=1) / np.abs(bulk).max()
        med.append(np.median(d)), p90.append(np.quantile(d, 0.9))
    assert np.all(np.array(med[1:]) / med[:-1] < 0.7)
    assert np.all(np.array(p90[1:]) / p90[:-1] < 0.8)
    assert med[-1] < 2e-3


def test_bulk_like_modes_spread_and_edge_modes_do_not():
    ds = ob.spectrum(ob.strip(HC, "zigzag", 24), [np.pi], **fig2(3.8))
    w = ds.edge_weight.sum("edge").values[0]
    xi = ds.localisation_length.values[0]
    assert w.max() > 0.9  # the zigzag edge modes at the zone edge
    assert np.median(w) < 0.4  # most modes are bulk modes
    loc = w > 0.9
    assert xi[loc].max() < 2 * ds.attrs["edge_depth"] < np.median(xi[~loc])


# -- edge threshold -----------------------------------------------------------------------

def test_zigzag_threshold_agrees_with_the_periodic_sample():
    r = ob.edge_threshold(HC, "zigzag", fig2, (3.0, 6.0), width=8, xtol=1e-9)
    t = float(r.value)
    assert 3.8 < t < 3.95 and abs(abs(float(r.q_par)) - np.pi) < 1e-5
    assert bool(r.edge_localised)
    # the sample (4 rectangular = 8 strip cells, periodic along the edge with 4 rows, so
    # q = π is allowed), dense spectrum: stable just below t*, unstable just above
    smp = finite_sample(HC, (4, 4), periodic=(False, True), cell="rectangular")

    def min_re(x):
        lam = np.linalg.eigvals(force_matrix(smp, **fig2(x)).toarray())
        return np.sort_complex(lam[np.argsort(np.abs(lam))[2:]]).real.min()

    assert min_re(t - 1e-6) > 0 > min_re(t + 1e-6)


def test_threshold_bracket_errors():
    with pytest.raises(ValueError, match="already linearly unstable"):
        ob.edge_threshold(HC, "zigzag", fig2, (4.5, 6.0), width=4)
    with pytest.raises(ValueError, match="stable throughout"):
        ob.edge_threshold(HC, "zigzag", fig2, (0.0, 1.0), width=4)


def test_time_stepper_growth_equals_the_strip_prediction():
    t = 4.6
    s = ob.strip(HC, "zigzag", 8)
    ds = ob.spectrum(s, [np.pi], vectors=True, **fig2(t))
    lam = ds.eigenvalue.values[0]
    band = int(np.argmin(lam.real))
    assert lam[band].real < 0 and abs(lam[band].imag) < 1e-12
    v = ds.right.values[0][:, band]
    v = (v / v[np.argmax(np.abs(v))]).real  # D(π) is real: so is its eigenvector
    smp = finite_sample(HC, (4, 4), periodic=(False, True), cell="rectangular")
    # the strip mode on the sample: same sublattice and transverse coordinate, Bloch phase
    # e^{iπ n} along y
    h = smp.positions @ s.normal
    h = h - h.min() + s.h.min()
    names = [s.supercell.sites[i].name.split("[")[0] for i in s.free]
    u0 = np.zeros((smp.n_particles, 2))
    for p in range(smp.n_particles):
        j = [k for k in range(s.n_sites) if abs(s.h[k] - h[p]) < 1e-9
             and names[k] == HC.sites[smp.basis[p]].name][0]
        n = (smp.positions[p] @ s.tangent - s.x[j]) / s.period
        u0[p] = v[2 * j:2 * j + 2] * np.cos(np.pi * np.rint(n))
    T, dt = 20.0, 0.005
    out = run(smp, u0, dt=dt, t_final=T, law="linear", method="rk4", record_every=4000, progress=False, blowup_threshold=1e6,
                 **fig2(t))
    u = out.u.values
    rate = np.log(np.linalg.norm(u[-1]) / np.linalg.norm(u[0])) / T
    # RK4 at λ dt ~ 1e-3 per step: relative error ~ (λ dt)^4 / 120
    assert abs(rate - (-lam[band].real)) < 1e-6 * abs(lam[band].real)


# -- skin effect --------------------------------------------------------------------------

def test_winding_by_phase_equals_winding_by_roots():
    s = ob.strip(staggered_honeycomb(), "zigzag", 1)
    theta = np.linspace(0, 2 * np.pi, 7, endpoint=False)
    pbc = np.linalg.eigvals(strip_matrix(s, theta, **STAG)).ravel()
    refs = [0.05 + 0.0j, 0.15 + 0.2j, 1.2, 3.0 + 0.1j, -1.0, 10.0] + list(pbc[::5] + 0.01 + 0.01j)
    got = [(ob.spectral_winding(s, z, **STAG), skin.winding_by_roots(s, z, **STAG)) for z in refs]
    assert all(a == b for a, b in got)
    assert {a for a, _ in got} - {0}  # some nonzero windings are tested
    with pytest.raises(ValueError, match="periodic spectrum"):
        ob.spectral_winding(s, np.linalg.eigvals(strip_matrix(s, [0.4], **STAG)[0])[3], **STAG)


def test_real_characteristic_polynomial_means_no_skin_effect():
    # the honeycomb zigzag strip has an inversion centre: det(D(θ) - λ) = det(D(-θ) - λ),
    # so W = 0 at every reference point off the periodic spectrum
    s = ob.strip(HC, "zigzag", 2)
    params = fig2(2.0)
    refs = [0.5 + 0.5j, 5.0 - 1.0j, 20.0 + 0.3j, 30 + 2j, -1.0]
    assert all(ob.spectral_winding(s, z, **params) == 0 for z in refs)
    assert all(skin.winding_by_roots(s, z, **params) == 0 for z in refs)
    op = ob.open_spectrum(s, 16, **params)
    # inversion maps the open piece onto itself: a non-degenerate mode weighs both halves equally
    lam = op.eigenvalue.values
    gap = np.array([np.sort(np.abs(lam - x))[1] for x in lam])
    single = gap > 1e-6 * np.abs(lam).max()
    assert single.sum() > 0.5 * len(lam)
    assert np.abs(op.skin.values[single]).max() < 1e-6


def test_skin_modes_pile_up_on_the_side_the_winding_predicts():
    s = ob.strip(staggered_honeycomb(), "zigzag", 1)
    op = ob.open_spectrum(s, 40, winding=True, **STAG)
    W, skin = op.winding.values, op.skin.values
    wound = np.isfinite(W) & (W != 0)
    assert wound.sum() > 0.8 * len(W)
    assert np.all(np.sign(skin[wound]) == -np.sign(W[wound]))
    # most of them are strongly localised at that end
    assert np.median(np.abs(skin[wound])) > 0.9
    # and the open spectrum is not the periodic one: it lies inside the loops
    assert np.abs(op.condition.values[wound]).max() > 1e6


def test_sparse_shift_invert_matches_dense():
    s = ob.strip(staggered_honeycomb(), "zigzag", 1)
    dense = ob.open_spectrum(s, 30, **STAG)
    target = 1.5 + 0.1j
    sparse = ob.open_spectrum(s, 30, n_modes=6, target=target, **STAG)
    near = dense.eigenvalue.values[np.argsort(np.abs(dense.eigenvalue.values - target))[:6]]
    bound = dense.error_bound.values.max()
    assert matched_distance(sparse.eigenvalue.values, near) < 10 * bound + 1e-12
    assert np.all(sparse.condition.values >= 1)


def test_open_piece_free_ends_against_the_open_sample():
    # an open piece of a zigzag strip is a finite sample open in both directions
    s = ob.strip(HC, "zigzag", 4)
    params = fig2(2.0)
    op = ob.open_spectrum(s, 6, **params)
    smp = finite_sample(HC, (6, 4), periodic=False, cell="primitive")
    ev = np.linalg.eigvals(force_matrix(smp, **params).toarray())
    assert matched_distance(ev, op.eigenvalue.values) < 1e-10 * np.abs(ev).max()


def test_open_spectrum_error_bounds_against_mpmath():
    s = ob.strip(staggered_honeycomb(), "zigzag", 1)
    L = 6
    op = ob.open_spectrum(s, L, **STAG)
    D = skin.open_matrix(s, L, **STAG).toarray()
    with mpmath.workdps(40):
        exact = np.array([complex(z) for z in mpmath.eig(mpmath.matrix(D.tolist()), left=False, right=False)])
    lam = op.eigenvalue.values
    err = np.abs(lam[:, None] - exact[None, :]).min(axis=1)
    bound = op.error_bound.values
    assert np.all(err <= bound + 1e-15)
    # the bound is informative (not a blanket 1): within a few orders of the true error
    assert bound.max() < 1e-9


def test_open_spectrum_rejects_bad_input():
    s = ob.strip(HC, "zigzag", 1)
    with pytest.raises(ValueError, match="length"):
        ob.open_spectrum(s, 0, **fig2(1.0))
    with pytest.raises(ValueError, match="n_modes must be"):
        ob.open_spectrum(s, 5, n_modes=100, **fig2(1.0))
    with pytest.raises(ParameterError):
        ob.open_spectrum(s, 5, k1=1.0)


# -- command line and figures -------------------------------------------------------------

def test_cli_strip_writes_what_the_api_returns(tmp_path):
    from oddbands import cli, storage

    path = tmp_path / "s.nc"
    assert cli.main(["strip", "honeycomb", "--direction", "zigzag", "--width", "3", "--n", "5",
                     "--set", "ko1=0.5", "--out", str(path)]) == 0
    ds = storage.load(path)
    ref = ob.bands(ob.strip(HC, "zigzag", 3), n=5, k1=1.0, k2=1.0, ko1=0.5, ko2=0.0)
    np.testing.assert_array_equal(ds.eigenvalue.values, ref.eigenvalue.values)
    assert ds.edge_weight.dims == ("q_par", "edge", "band")
    with pytest.raises(SystemExit, match="hexagonal"):
        cli.main(["strip", "square", "--width", "3"])
    with pytest.raises(SystemExit, match="n1,n2"):
        cli.main(["strip", "honeycomb", "--direction", "1,x"])


def test_strip_figures_data(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from oddbands import figures, storage

    png, nc = figures.strip_bands_fig2(tmp_path, fast=True)
    ds = storage.load(nc)
    growth = ds.omega.imag.max(["q_par", "band"]).values  # Im ω = -Re λ / γ
    assert growth[0] < 0 < growth[2] and abs(growth[1]) < 1e-6
    png, nc = figures.skin_effect(tmp_path, fast=True)
    ds = storage.load(nc)
    W = ds.winding.values
    wound = np.isfinite(W) & (W != 0)
    assert np.all(np.sign(ds.skin.values[wound]) == -np.sign(W[wound]))


def test_real_form_of_inversion_symmetric_strips_equals_the_complex_solver():
    from oddbands.strips import inversion

    q = np.linspace(-3, 3, 7)
    for d in ("zigzag", "armchair"):
        s = ob.strip(HC, d, 5)
        assert inversion(s) is not None
        a = ob.spectrum(s, q, vectors=True, **fig2(3.0))
        b = ob.spectrum(s, q, vectors=True, fast=False, **fig2(3.0))
        scale = np.abs(b.eigenvalue).max().item()
        assert np.abs(a.eigenvalue - b.eigenvalue).max().item() < 1e-12 * scale
        V, L = a.right.values, a.left.values
        D = strip_matrix(s, q, **fig2(3.0))
        assert np.abs(D @ V - V * a.eigenvalue.values[:, None, :]).max() < 1e-12 * scale
        assert np.abs(np.einsum("nib,nic->nbc", L.conj(), V) - np.eye(s.dim)).max() < 1e-10
    assert inversion(ob.strip(staggered_honeycomb(), "zigzag", 3)) is None


def test_plot_helpers_draw_the_strip_and_refuse_bulk_data():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from oddbands.plotting import plot_strip, plot_strip_bands

    s = ob.strip(HC, "zigzag", 3, edges=("free", "clamped"))
    ax = plot_strip(s, periods=2)
    fixed = [ln for ln in ax.lines if ln.get_marker() == "x"]
    assert fixed and sum(len(ln.get_xdata()) for ln in fixed) == 2 * 1 * 2  # 2 periods x 1 fixed cell (the bonds reach one cell) x 2 sites
    with pytest.raises(ValueError, match="strip spectrum"):
        plot_strip_bands(ob.bands(HC, "GMKG", 5, **fig2(1.0)))
    plt.close("all")


def test_swept_parameters_equal_scalar_calls():
    s = ob.strip(HC, "zigzag", 3)
    q = [0.1, 2.0]
    ds = ob.spectrum(s, q, k1=1.0, k2=[0.5, 0.7], ko1=[0.0, 0.5, 1.0], ko2=0.1)
    assert ds.eigenvalue.dims == ("k2", "ko1", "q_par", "band")
    one = ob.spectrum(s, q, k1=1.0, k2=0.7, ko1=1.0, ko2=0.1)
    np.testing.assert_array_equal(ds.eigenvalue.sel(k2=0.7, ko1=1.0).values, one.eigenvalue.values)
    np.testing.assert_array_equal(ds.edge_weight.sel(k2=0.7, ko1=1.0).values, one.edge_weight.values)


def test_width_extrapolation_error_covers_a_wider_strip():
    # Aitken on widths 4, 6, 8; the 12-cell strip is within ~4e-6 of the semi-infinite value
    # (the zigzag edge mode converges exponentially), so the extrapolation's stated error must
    # cover the difference
    r = ob.edge_threshold(HC, "zigzag", fig2, (3.0, 6.0), widths=(4, 6, 8), n_q=24)
    wide = ob.edge_threshold(HC, "zigzag", fig2, (3.0, 6.0), width=12, n_q=24)
    assert list(r.width.values) == [4, 6, 8] and bool(r.edge_localised)
    assert abs(float(r.value) - float(wide.value)) <= float(r.error) + 1e-5
    assert float(r.error) < 0.02
    assert abs(float(r.value) - r.value_by_width.values[-1]) <= float(r.error)


def test_strip_spectrum_error_bound_covers_the_error_against_mpmath():
    # a strip without inversion (complex characteristic polynomial), small enough for mpmath
    s = ob.strip(staggered_honeycomb(), "zigzag", 2)
    q = 0.83
    ds = ob.spectrum(s, [q], **STAG)
    assert ds.error_bound.dims == ds.eigenvalue.dims
    D = strip_matrix(s, [q], **STAG)[0]
    with mpmath.workdps(40):
        exact = np.array([complex(z) for z in mpmath.eig(mpmath.matrix(D.tolist()), left=False, right=False)])
    lam = ds.eigenvalue.values[0]
    err = np.abs(lam[:, None] - exact[None, :]).min(axis=1)
    bound = ds.error_bound.values[0]
    assert np.all(err <= bound)
    # informative: a few hundred ε‖D‖ at most for these well-separated eigenvalues
    assert bound.max() < 1e3 * np.finfo(float).eps * np.abs(D).sum()
    # the swept route carries it too, and a gauge strips do not have is refused
    sw = ob.spectrum(s, [q], **{**STAG, "ko1": [0.2, 0.3]})
    np.testing.assert_allclose(sw.error_bound.sel(ko1=0.2).values[0], bound, rtol=1e-6)
    with pytest.raises(ValueError, match="gauge"):
        ob.spectrum(s, [q], gauge="site", **STAG)


@pytest.mark.parametrize("edge", ["clamped", ("free", "clamped")])
def test_clamped_strips_keep_every_mode_at_q_par_zero(edge):
    # a clamped edge pins the strip: no translations, so nothing at q_par = 0 is excluded;
    # here (clamped zigzag, k1^o = 2) the least-stable mode of the zone is at q_par = 0 (the
    # zone's minimum of min Re λ over a fine grid is there), and it must be reported there
    from oddbands.strips import strip_eigvals

    s = ob.strip(HC, "zigzag", 3, edge)
    params = fig2(2.0)
    q = np.linspace(-np.pi, np.pi, 401) / s.period
    q[200] = 0.0
    lam = strip_eigvals(s, q, **params)
    assert np.argmin(lam.real.min(axis=1)) == 200
    ev0 = lam[200]
    assert np.abs(ev0).min() > 1e-3 * np.abs(lam).max()  # no zero mode at all
    r = edges.strip_min_re(s, 16, **params)
    assert r["q_par"] == 0.0
    assert abs(r["eigenvalue"] - ev0[np.argmin(ev0.real)]) <= 1e-12 * np.abs(lam).max()
    # with both edges free the two translations are the only modes dropped
    f = ob.strip(HC, "zigzag", 3)
    evf = strip_eigvals(f, [0.0], **params)[0]
    kept = edges._drop_translations(f, evf)
    assert len(kept) == len(evf) - 2 and np.abs(kept).min() > 1e-6 * np.abs(evf).max()
    assert len(edges._drop_translations(s, ev0)) == len(ev0)


def test_skin_side_from_an_open_sample_built_independently():
    # the skin side checked on an open finite sample (oddbands.sample: its own bond
    # assembly, not edges.open_matrix) of the lattice without inversion: each eigenvector's
    # mean position along T, relative to the sample's centre, has the sign -sign W
    # (W > 0: the start, the -T end); W by the companion-pencil roots
    lat = staggered_honeycomb()
    s = ob.strip(lat, "zigzag", 1)
    L = 40
    smp = finite_sample(lat, (L, 1), periodic=False, cell="primitive")
    lam, V = np.linalg.eig(force_matrix(smp, **STAG).toarray())
    x = np.asarray(smp.positions) @ s.tangent
    rho = np.abs(V[0::2]) ** 2 + np.abs(V[1::2]) ** 2
    rho = rho / rho.sum(axis=0)
    shift = (x - 0.5 * (x.min() + x.max())) @ rho / (x.max() - x.min())  # in [-1/2, 1/2]
    W = np.array([skin.winding_by_roots(s, z, **STAG) for z in lam])
    wound = W != 0
    assert wound.sum() > 0.8 * len(W)
    assert np.all(np.sign(shift[wound]) == -np.sign(W[wound]))
    assert np.median(np.abs(shift[wound])) > 0.3  # piled up at that end, not merely off-centre


def test_sparse_conditions_pair_each_left_vector_with_its_own_eigenvalue():
    # an open piece whose eigenvalues near the target have κ ~ 1e14: two separate ARPACK
    # runs (D and D^H) return different sets there and pairing them misassigned κ by up to
    # 1e6; left vectors by inverse iteration at each λ_i give the dense solver's κ (each
    # an estimate to ~κε relative: a factor 2 allowed) and bounds that cover the difference
    s = ob.strip(staggered_honeycomb(), "zigzag", 1)
    dense = ob.open_spectrum(s, 60, **STAG)
    for target, n_modes in ((2.8776082, 5), (2.8176101, 12)):
        sp = ob.open_spectrum(s, 60, n_modes=n_modes, target=target, **STAG)
        d = np.abs(sp.eigenvalue.values[:, None] - dense.eigenvalue.values[None, :])
        k = d.argmin(axis=1)
        assert len(set(k)) == n_modes
        assert dense.condition.values[k].max() > 1e12  # the hard regime
        ratio = sp.condition.values / dense.condition.values[k]
        assert np.all((ratio > 0.5) & (ratio < 2))
        assert np.all(d.min(axis=1) <= sp.error_bound.values + dense.error_bound.values[k])


def test_bad_strip_inputs_are_refused_by_name():
    s = ob.strip(HC, "zigzag", 1)
    with pytest.raises(ValueError, match="widths must be positive integers"):
        ob.edge_threshold(HC, "zigzag", fig2, (3.0, 6.0), widths=(4.5, 8, 16))
    with pytest.raises(ValueError, match="length"):
        ob.open_spectrum(s, True, **fig2(1.0))
    with pytest.raises(ValueError, match="lambda_ref must be a number"):
        ob.spectral_winding(s, "1+2j", **fig2(1.0))
    with pytest.raises(ValueError, match="lambda_ref must be a number"):
        skin.winding_by_roots(s, "1+2j", **fig2(1.0))
    with pytest.raises(ValueError, match="target must be a number"):
        ob.open_spectrum(s, 20, n_modes=3, target="1", **fig2(1.0))
    for bad in [(np.nan, 6.0), (3.0, np.inf), ("3", 6.0), (3.0,)]:
        with pytest.raises(ValueError, match="bracket"):
            ob.edge_threshold(HC, "zigzag", fig2, bad, width=2)
    # numbers of any numeric type still work
    assert ob.spectral_winding(s, np.complex128(-1.0), **fig2(1.0)) == 0


def test_cached_strips_cannot_be_edited_in_place():
    # strip() hands every caller the same cached Strip: none of its arrays may be writable
    # (an edit would silently change every later strip of that lattice), nor its fields
    import dataclasses

    from oddbands.strips import _harmonics, inversion

    s = ob.strip(HC, "zigzag", 3, "clamped")
    assert ob.strip(HC, "zigzag", 3, "clamped") is s
    for name in ("free", "cell", "h", "x", "tangent", "normal"):
        arr = getattr(s, name)
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = arr[0] + 1
    with pytest.raises(ValueError, match="read-only"):
        _harmonics(s)[1][0, 0, 0, 0] = 1.0
    perm = inversion(ob.strip(HC, "zigzag", 3))
    with pytest.raises(ValueError, match="read-only"):
        perm[0] = 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.width = 4


def test_armchair_long_wavelength_limit_against_a_direct_small_q_threshold():
    # the armchair edge's threshold falls toward q_par -> 0; the limit extrapolated from
    # fixed-q_par thresholds (LONG_WAVE_Q) must agree, within its error, with a direct
    # threshold at a much smaller q_par (q = π/(8192 |T|): c q² ~ 6e-8 left there) computed
    # on the same strip. (Not on a much narrower one: there, at q_par ≲ 1e-3/(W w), the
    # strip's own long-wavelength modes shift it, by 3.5e-4 for W = 14 at that q.)
    s, s_mid = ob.strip(HC, "armchair", 28), ob.strip(HC, "armchair", 14)
    bracket = (5.3, 5.6)
    t0, err, qs, ts, last = edges._long_wave_limit(s, s_mid, fig2, bracket, 3, 1e-10)
    assert np.all(np.diff(ts) < 0)  # it falls as q_par -> 0
    assert err < 1e-5
    q = np.pi / s.period / 8192
    direct = edges._edge_threshold_at_q(s, fig2, bracket, q, 3, 1e-10)
    assert abs(direct[0] - t0) <= err
    assert direct[3] < 1.0  # the mode followed is edge-localised (ξ ≈ 0.74 a)


def test_names_moved_to_skin_still_import_from_edges_with_a_warning():
    # one release of grace for code written against oddbands.edges; the object is the same
    for name in ("open_matrix", "winding_by_roots", "DENSE_LIMIT"):
        with pytest.warns(DeprecationWarning, match=f"oddbands.skin.{name}"):
            assert getattr(edges, name) is getattr(skin, name)
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        edges.nonexistent


def test_the_complement_of_every_primitive_direction_has_determinant_one():
    # the (T, S) cell basis must be unimodular for every primitive direction (strip_geometry
    # proves it in a comment instead of asserting it at run time): checked exhaustively here
    from math import gcd

    from oddbands.strip_geometry import _complement

    for n1 in range(-25, 26):
        for n2 in range(-25, 26):
            if gcd(n1, n2) == 1:
                m1, m2 = _complement(n1, n2)
                assert n1 * m2 - n2 * m1 == 1, (n1, n2)
