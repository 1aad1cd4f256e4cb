"""Inertial spectra: two solvers, a high-precision reference, limits, stability, EPs, phases."""
import mpmath
import numpy as np
import pytest
import sympy as sp

import oddbands as ob
from oddbands import inertia as I
from oddbands.dynamics import BlowUp, run
from oddbands.sample import allowed_wavevectors, bloch_wave, finite_sample, wavevector
from oddbands.numeric import ParameterError, numeric_dynamical_matrix
from oddbands.symbolic import parameter_symbol

from helpers import assert_same_spectrum


def staggered_honeycomb():
    """No inversion symmetry: complex characteristic polynomial (as in test_exceptional)."""
    base = ob.honeycomb()
    bonds = [b if b.k == "k1" else ob.Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}") for b in base.bonds]
    return ob.Lattice(base.vectors, base.sites, bonds, name="honeycomb-staggered")


STAG = dict(k1=1.0, ko1=0.4, k2A=0.3, ko2A=-0.2, k2B=0.15, ko2B=0.25)
HC = dict(k1=1.0, k2=0.3, ko1=0.5, ko2=-0.1)
rng = np.random.default_rng(15)


def _residuals(lat, ds, q, params, mass, gamma):
    """max |P(s)v|, |w^H P(s)| relative to ‖P(s)‖, and max |w^H P'(s) v - 1|."""
    D = numeric_dynamical_matrix(lat)(q, **params)
    md, gd, _ = I._diagonals(lat, mass, gamma)
    s, V, W = ds.s.values, ds.right.values, ds.left.values
    worst = [0.0, 0.0, 0.0]
    for i in range(len(q)):
        for j in range(s.shape[1]):
            P = s[i, j] ** 2 * np.diag(md) + s[i, j] * np.diag(gd) + D[i]
            nP = np.linalg.norm(P) + np.linalg.norm(D[i])
            worst[0] = max(worst[0], np.linalg.norm(P @ V[i, :, j]) / nP)
            worst[1] = max(worst[1], np.linalg.norm(W[i, :, j].conj() @ P) / (nP * np.linalg.norm(W[i, :, j])))
            dP = 2 * s[i, j] * np.diag(md) + np.diag(gd)
            worst[2] = max(worst[2], abs(W[i, :, j].conj() @ dP @ V[i, :, j] - 1))
    return worst


@pytest.mark.parametrize("lat,params", [(ob.triangular(), dict(k=1.0, ko=0.7)), (ob.honeycomb(), HC),
                                        (staggered_honeycomb(), STAG), (ob.kagome(), dict(k=1.0, ko=0.3))])
def test_fast_path_equals_companion_form_and_both_solve_the_qep(lat, params):
    q = rng.uniform(-4, 4, size=(6, 2))
    kw = dict(mass=0.7, gamma=0.4, vectors=True, **params)
    a = I.inertial_spectrum(lat, q, **kw)
    b = I.inertial_spectrum(lat, q, fast=False, **kw)
    assert a.attrs["solver"] != b.attrs["solver"]
    assert a.sizes["mode"] == 2 * lat.dim
    for i in range(len(q)):
        # both are backward stable: agreement to a few ε of the scale sqrt(|D|/m), |γ/m|
        assert_same_spectrum(a.s.values[i], b.s.values[i], atol=1e-12)
    for ds in (a, b):
        r, l_, n = _residuals(lat, ds, q, params, 0.7, 0.4)
        assert r < 1e-13 and l_ < 1e-12 and n < 1e-10


@pytest.mark.parametrize("mass,gamma", [({"A": 0.5, "B": 2.0}, {"A": 0.1, "B": 0.6}),  # companion form
                                        (0.8, 0.3)])  # the fast path
def test_exponents_against_60_digit_reference_within_the_error_bound(mass, gamma):
    lat = staggered_honeycomb()
    q = rng.uniform(-4, 4, size=(4, 2))
    ds = I.inertial_spectrum(lat, q, mass=mass, gamma=gamma, vectors=True, **STAG)
    r, l_, n = _residuals(lat, ds, q, STAG, mass, gamma)
    assert r < 1e-13 and l_ < 1e-12 and n < 1e-10
    D = numeric_dynamical_matrix(lat)(q, **STAG)
    md, gd, _ = I._diagonals(lat, mass, gamma)
    mpmath.mp.dps = 60
    for i in range(len(q)):
        m = lat.dim
        L = mpmath.zeros(2 * m, 2 * m)
        for a in range(m):
            L[a, m + a] = 1
            L[m + a, m + a] = -mpmath.mpf(gd[a]) / mpmath.mpf(md[a])
            for b in range(m):
                L[m + a, b] = -mpmath.mpc(D[i, a, b].real, D[i, a, b].imag) / mpmath.mpf(md[a])
        ref = np.array([complex(z) for z in mpmath.eig(L, left=False, right=False)])
        s, bound = ds.s.values[i], ds.error_bound.values[i]
        for j in range(2 * m):
            err = np.min(np.abs(ref - s[j]))
            assert err <= bound[j], (err, bound[j])  # the bound bounds
            assert bound[j] < 1e-12 * max(1, abs(s[j]))  # and is not vacuous away from EPs
    mpmath.mp.dps = 15


def test_uniform_dict_masses_take_the_fast_path_and_bad_values_are_named():
    lat = ob.honeycomb()
    ds = I.inertial_spectrum(lat, [[0.3, 0.2]], mass={"A": 2.0, "B": 2.0}, gamma=0.5, **HC)
    assert ds.attrs["solver"].startswith("scalar")
    with pytest.raises(ParameterError, match="missing"):
        I.inertial_spectrum(lat, [[0.3, 0.2]], mass={"A": 2.0}, **HC)
    with pytest.raises(ParameterError, match="unknown"):
        I.inertial_spectrum(lat, [[0.3, 0.2]], mass={"A": 2.0, "B": 1.0, "C": 1.0}, **HC)
    with pytest.raises(ParameterError, match="mass of site A must be a positive"):
        I.inertial_spectrum(lat, [[0.3, 0.2]], mass=0.0, **HC)
    with pytest.raises(ParameterError, match="gamma of site B"):
        I.inertial_spectrum(lat, [[0.3, 0.2]], mass=1.0, gamma={"A": 1.0, "B": -1.0}, **HC)
    with pytest.raises(ParameterError, match="real number"):
        I.inertial_spectrum(lat, [[0.3, 0.2]], mass="1", **HC)
    with pytest.raises(ParameterError):
        I.inertial_spectrum(lat, [[0.3, 0.2]], mass=np.nan, **HC)


def test_sweeps_keep_the_spectrum_layout():
    ds = I.inertial_spectrum(ob.triangular(), ob.bz_path(ob.triangular(), "GMKG", 20), mass=1.0, k=1.0,
                             ko=[0.0, 0.5, 1.0])
    assert ds.s.dims == ("ko", "q", "mode") and ds.path.dims == ("q",)  # path coordinate kept, renamed
    b = I.inertial_spectrum(ob.triangular(), ob.bz_path(ob.triangular(), "GMKG", 20), mass=1.0, k=1.0,
                            ko=0.5, fast=False)
    np.testing.assert_allclose(ds.s.sel(ko=0.5).values, b.s.values, atol=1e-12)


def test_undamped_normal_lattice_conserves_energy_and_gives_phonons():
    """k^o = 0, γ = 0: D is real symmetric, so s = ±i sqrt(λ/m) (eigh allowed for this limit)."""
    lat = ob.honeycomb()
    p = dict(k1=1.0, k2=0.3, ko1=0.0, ko2=0.0)
    q = rng.uniform(-3, 3, size=(5, 2))
    ds = I.inertial_spectrum(lat, q, mass={"A": 1.0, "B": 3.0}, gamma=0.0, **p)
    D = numeric_dynamical_matrix(lat)(q, **p)
    Mh = np.diag(np.repeat([1.0, 3.0], 2) ** -0.5)
    for i in range(len(q)):
        w2 = np.linalg.eigvalsh(Mh @ D[i] @ Mh)  # mass-weighted phonon problem
        ref = np.concatenate([1j * np.sqrt(w2), -1j * np.sqrt(w2)])
        assert_same_spectrum(ds.s.values[i], ref, atol=1e-12)
    assert np.all(ds.kind.values == 1)


def test_error_bound_diverges_at_an_exceptional_point():
    lat = ob.triangular()
    M = np.array(ob.high_symmetry_points(lat)["M"])
    # at k^o = 0 the M-point eigenvalues are 2 and 6 (tr 8, det 12); m = γ²/(4·6) is an EP
    near = I.inertial_spectrum(lat, [M], mass=1 / 24 * (1 - 1e-9), gamma=1.0, k=1.0, ko=0.0, fast=False)
    far = I.inertial_spectrum(lat, [M], mass=1 / 48, gamma=1.0, k=1.0, ko=0.0, fast=False)
    assert near.error_bound.max() > 1e3 * far.error_bound.max()


# -- stability ------------------------------------------------------------------------
def test_stability_condition_is_derived_by_routh_hurwitz():
    res = I.stability_condition()
    a, b, m, g = res["symbols"]
    assert sp.expand(res["condition"] - (g**2 * a - m * b**2)) == 0 or \
        sp.expand(res["condition"] + (g**2 * a - m * b**2)) == 0
    d3 = res["hurwitz"][1]
    assert sp.simplify(d3 - 4 * m * g**2 * (g**2 * a - m * b**2)) == 0
    # independently: on the boundary a root sits on the imaginary axis, s = iω
    w = sp.Symbol("omega", real=True)
    p = m * (sp.I * w) ** 2 + g * sp.I * w + a + sp.I * b
    sol = sp.solve([sp.re(sp.expand(p)), sp.im(sp.expand(p))], [a, w], dict=True)
    assert len(sol) == 1 and sp.simplify(sol[0][a] - m * b**2 / g**2) == 0


def test_closed_form_stability_and_growth_rate_against_the_batch_solver():
    lam = rng.normal(size=400) * 2 + 1j * rng.normal(size=400) * 2
    mass, gamma = rng.uniform(0.05, 3, 400), rng.uniform(0.0, 2, 400)
    for lam_, m_, g_ in zip(lam, mass, gamma):
        # a 2x2 normal D with eigenvalues lam_ and 1 (stable), solved in companion form
        D = np.diag([lam_, 1.0])
        s = np.linalg.eigvals(I.companion_matrix(D, np.full(2, m_), np.full(2, g_))[0]) * \
            I.companion_matrix(D, np.full(2, m_), np.full(2, g_))[1]
        s_lam = s[np.argsort(np.abs(m_ * s**2 + g_ * s + lam_))[:2]]
        assert I.growth_rate_closed_form(lam_, m_, g_) == pytest.approx(s_lam.real.max(), abs=1e-9)
        margin = g_**2 * lam_.real - m_ * lam_.imag**2
        if abs(margin) > 1e-6:
            assert I.stable_closed_form(lam_, m_, g_) == (s_lam.real.max() < 0)


def test_inertial_stability_flips_at_the_critical_mass():
    lat = ob.triangular()
    p = dict(k=1.0, ko=0.6)
    st = I.inertial_stability(lat, mass=1.0, gamma=0.3, **p)
    mc = float(st.critical_mass)
    assert not st.stable and not st.stable_closed_form
    assert 0 < mc < 1
    below = I.inertial_stability(lat, mass=mc * 0.97, gamma=0.3, fast=False, **p)
    above = I.inertial_stability(lat, mass=mc * 1.03, gamma=0.3, fast=False, **p)
    assert below.stable and not above.stable
    # the overdamped-unstable lattice is unstable at any mass
    hc = ob.honeycomb()
    pu = dict(k1=9.6, k2=0.4, ko1=6.0, ko2=-1.0)
    K = ob.high_symmetry_points(hc)["K"]
    assert ob.spectrum(hc, [K], fast=False, **pu).eigenvalue.real.min() < 0  # k1^o > 5.71: unstable at K
    for m in (1e-3, 1.0):
        s = I.inertial_stability(hc, mass=m, gamma=1.0, **pu)
        assert not s.stable and float(s.critical_mass) == 0.0



@pytest.mark.parametrize("r", [0.1, 0.3])
def test_fig2_honeycomb_critical_mass_survives_refinement_near_gamma(r):
    """Fig. 2 honeycomb (k1 = 9.6, k2 = 0.4, k2^o = -k1^o/6) at activity r = k1^o/k1.

    At Γ the NNN bonds drop out and the three NN bonds give the optical pair
    λ = 3(k1 ± i k1^o), so m_c = γ²·3k1/(3k1^o)² = 1/(3 r² k1) (γ = 1): by hand, and
    checked here against a dense zone scan of γ²a/b² with plain eigvals. The refinement
    used to drift to |q| ~ 1e-7, where eig's round-off ε‖D‖ exceeds the acoustic λ ~ q²,
    gave Re λ <= 0 and m_c = 0 (stable_closed_form False while stable was True)."""
    lat = ob.honeycomb()
    k1 = 9.6
    p = dict(k1=k1, k2=0.4, ko1=r * k1, ko2=-r * k1 / 6)
    mc_exact = 1 / (3 * r**2 * k1)
    pts = np.concatenate([ob.bz_grid(lat, 96).values.reshape(-1, 2), [[0.0, 0.0]]])
    lam = np.linalg.eigvals(numeric_dynamical_matrix(lat)(pts, **p))
    gam = np.hypot(pts[:, 0], pts[:, 1]) == 0
    lam = lam[~(gam[:, None] & (np.abs(lam) < 1e-9))]  # Γ's translations
    with np.errstate(divide="ignore"):
        mc_scan = np.min(np.where(lam.imag != 0, lam.real / lam.imag**2, np.inf))
    # 10 digits: the scan's and the solver's eigenvalues of the same D differ by ~ε‖D‖/|b|
    assert mc_scan == pytest.approx(mc_exact, rel=1e-10)
    for factor in (0.5, 2.0):
        st = I.inertial_stability(lat, mass=factor * mc_exact, gamma=1.0, **p)
        assert float(st.critical_mass) == pytest.approx(mc_scan, rel=1e-10)
        assert bool(st.stable) == bool(st.stable_closed_form) == (factor < 1)

def test_m_to_zero_reduces_to_the_overdamped_spectrum():
    """Conventions item 10 reduces to item 4: slow exponents → -λ/γ with error O(m)."""
    lat = ob.honeycomb()
    q = rng.uniform(-3, 3, size=(5, 2))
    lam = ob.spectrum(lat, q, fast=False, **HC).eigenvalue.values
    errs = []
    for m in (1e-4, 1e-5):
        ds = I.inertial_spectrum(lat, q, mass=m, gamma=0.5, fast=False, **HC)
        slow = ds.s.values[:, : lat.dim]
        np.testing.assert_allclose(ds.s.values[:, lat.dim:].real, -0.5 / m, rtol=1e-2)
        errs.append(np.abs(-0.5 * slow - lam).max())
    assert errs[1] < errs[0] / 8  # O(m): ratio ~10


# -- classification and EPs -----------------------------------------------------------
def test_mass_ep_at_M_is_gamma_squared_over_four_lambda():
    lat = ob.triangular()
    M = ob.high_symmetry_points(lat)["M"]
    lam = sp.Matrix(ob.dynamical_matrix(lat).subs({ob.qx: sp.pi, ob.qy: sp.pi / sp.sqrt(3)})).subs(
        {parameter_symbol("k"): 1, parameter_symbol("ko"): 0}).eigenvals()
    lmax = max(float(v) for v in lam)
    assert lmax == pytest.approx(6.0)
    for gamma in (1.0, 0.3):
        ep = ob.find_exceptional_points(lat, "mass", M, (0.001, 0.5), gamma=gamma, k=1.0, ko=0.0)
        # two EPs: one per real eigenvalue (λ = 2 and 6) inside the bracket
        want = sorted(gamma**2 / (4 * float(v)) for v in lam if 0.001 < gamma**2 / (4 * float(v)) < 0.5)
        np.testing.assert_allclose(np.sort(ep.value.values), want, rtol=1e-13)
        for v, s in zip(ep.value.values, ep.s.values):
            assert s == pytest.approx(-gamma / (2 * v), rel=1e-7)  # the double root -γ/2m
        np.testing.assert_allclose(ep.splitting_exponent.values, 0.5, atol=0.02)
        assert np.all(ep.kind.values == "exceptional") and np.all(ep.petermann.values > 1e4)


def test_drag_eps_at_M():
    lat = ob.triangular()
    M = ob.high_symmetry_points(lat)["M"]
    ep = ob.find_exceptional_points(lat, "gamma", M, (0.1, 6.0), mass=1.0, k=1.0, ko=0.0)
    np.testing.assert_allclose(ep.value.values, [2 * np.sqrt(2), 2 * np.sqrt(6)], rtol=1e-13)  # γ² = 4mλ


def test_eps_of_D_are_eps_of_the_inertial_problem():
    lat = ob.triangular()
    q = [0.7, 0.2]
    over = ob.find_exceptional_points(lat, "ko", q, (0.0, 1.0), k=1.0)
    inert = ob.find_exceptional_points(lat, "ko", q, (0.0, 1.0), mass=0.02, gamma=1.0, k=1.0)
    np.testing.assert_allclose(inert.value.values, over.value.values, rtol=1e-12)
    np.testing.assert_allclose(inert.splitting_exponent.values, 0.5, atol=0.02)
    # the coalesced exponent is a root of m s² + γ s + λ_EP
    lam = complex(over.eigenvalue.values[0])
    s = complex(inert.s.values[0])
    assert abs(0.02 * s**2 + s + lam) < 1e-6


def test_classify_with_mass_marks_growing_underdamped_and_exceptional():
    lat = ob.triangular()
    M = ob.high_symmetry_points(lat)["M"]
    c = ob.classify(lat, [M, M], mass=1 / 24, gamma=1.0, k=1.0, ko=0.0)
    assert c.kind.values[0] == 2  # the EP m = γ²/24
    c = ob.classify(lat, [M], mass=1.0, gamma=1.0, k=1.0, ko=0.0)
    assert c.kind.values[0] == 1
    c = ob.classify(lat, [M], mass=1e-3, gamma=1.0, k=1.0, ko=0.0)
    assert c.kind.values[0] == 0
    st = I.inertial_stability(lat, mass=1.0, gamma=0.3, k=1.0, ko=0.6)
    c = ob.classify(lat, [[float(st.qx), float(st.qy)]], mass=1.0, gamma=0.3, k=1.0, ko=0.6)
    assert c.kind.values[0] == 3


def test_mode_kinds():
    lat = ob.triangular()
    M = ob.high_symmetry_points(lat)["M"]
    ds = I.inertial_spectrum(lat, [M], mass=0.1, gamma=1.0, k=1.0, ko=0.0)
    # λ = 2: 0.1 s² + s + 2 has real roots; λ = 6: complex (4·0.1·6 > 1)
    assert sorted(ds.kind.values[0].tolist()) == [0, 0, 1, 1]
    st = I.inertial_stability(lat, mass=1.0, gamma=0.3, k=1.0, ko=0.6)
    ds = I.inertial_spectrum(lat, [[float(st.qx), float(st.qy)]], mass=1.0, gamma=0.3, k=1.0, ko=0.6)
    assert 2 in ds.kind.values


# -- phase diagram --------------------------------------------------------------------
def test_phase_diagram_boundaries_in_closed_form():
    lat = ob.triangular()
    act = np.array([0.0, 0.2, 0.6])
    inertia = np.geomspace(1e-3, 1e3, 61)
    pd = I.inertial_phase_diagram(lat, act, inertia, stiffness="k", k=1.0, n=12)
    # k^o = 0: overdamped below 1/(4·6) (λ_max = 6 at M), underdamped above, never growing
    assert float(pd.overdamped_limit.sel(activity=0.0)) == pytest.approx(1 / 24, rel=1e-12)
    row = pd.phase.sel(activity=0.0).values
    np.testing.assert_array_equal(row, np.where(inertia < 1 / 24, 0, 1))
    # k^o > 0: K carries waves at any activity (critical ratio 0 there): never overdamped;
    # growing above the critical inertia number
    for a in (0.2, 0.6):
        r = pd.phase.sel(activity=a).values
        crit = float(pd.critical_inertia.sel(activity=a))
        np.testing.assert_array_equal(r, np.where(inertia > crit, 2, 1))
        # and the critical inertia is where inertial_stability flips (grid points only)
    st = I.inertial_stability(lat, mass=float(pd.critical_inertia.sel(activity=0.6)) * 1.01, gamma=1.0, k=1.0,
                              ko=0.6, refine=False, n=12)
    assert not st.stable
    # and stable just below: the two bracket the threshold
    st = I.inertial_stability(lat, mass=float(pd.critical_inertia.sel(activity=0.6)) * 0.99, gamma=1.0, k=1.0,
                              ko=0.6, refine=False, n=12)
    assert st.stable
    with pytest.raises(ParameterError, match="stiffness"):
        I.inertial_phase_diagram(lat, act, inertia, stiffness="k1", k=1.0)


@pytest.mark.parametrize("kw,match", [(dict(gamma=0.0), "gamma of site A must be a positive"),
                                      (dict(gamma=-1.0), "gamma of site A must be a positive"),
                                      (dict(gamma="1"), "gamma of site A must be a real number"),
                                      (dict(gamma={"Z": 1.0}), "gamma by site"),
                                      (dict(k=0.0), "reference stiffness k must be a positive"),
                                      (dict(k=-1.0), "reference stiffness k must be a positive"),
                                      (dict(k=None), "reference stiffness k must be a positive")])
def test_phase_diagram_rejects_bad_drag_and_stiffness(kw, match):
    kw = {"k": 1.0, **kw}
    with pytest.raises(ParameterError, match=match):
        I.inertial_phase_diagram(ob.triangular(), [0.0, 0.3], [1.0], stiffness="k", n=4, **kw)


@pytest.mark.parametrize("lat,kw", [(ob.triangular(), dict(stiffness="k", k=1.0)),
                                    (ob.honeycomb(), dict(stiffness="k1", k1=9.6, k2=0.4,
                                                          odd={"ko1": 1.0, "ko2": -1 / 6}))])
def test_phase_diagram_against_the_companion_solver_on_its_own_points(lat, kw):
    """The diagram's closed forms against exponents from the general solver, classified here."""
    # inertia numbers off the exact EPs 4mλ = γ² of grid points (there the tie is round-off)
    act, inertia = np.array([0.0, 0.3, 0.7]), np.array([1e-3, 0.047, 0.3, 3.0, 30.0])
    pd = I.inertial_phase_diagram(lat, act, inertia, n=8, **kw)
    pts = np.concatenate([ob.bz_grid(lat, 8).values.reshape(-1, 2),
                          np.array(list(ob.high_symmetry_points(lat).values()), float)])
    k_ref = kw[kw["stiffness"]]
    odd = kw.get("odd") or {"ko": 1.0}
    springs = {k: v for k, v in kw.items() if k not in ("stiffness", "odd")}
    for a in act:
        params = {**springs, **{name: c * a * k_ref for name, c in odd.items()}}
        for x in inertia:
            s = I.inertial_spectrum(lat, pts, mass=x / k_ref, gamma=1.0, fast=False, **params).s.values
            gam = np.hypot(pts[:, 0], pts[:, 1]) == 0
            s = np.where(gam[:, None] & (np.abs(s) < 1e-9), np.nan, s)  # Γ's translations
            tol = 1e-8 * np.nanmax(np.abs(s))
            osc = np.nan_to_num(np.abs(s.imag)) > tol
            want = 2 if np.nanmax(s.real) > tol else 1 if osc.any() else 0
            assert int(pd.phase.sel(activity=a, inertia=x)) == want, (a, x)
            assert float(pd.oscillating_fraction.sel(activity=a, inertia=x)) == pytest.approx(
                osc.any(axis=-1).mean(), abs=1e-12)


# -- continuum limit ------------------------------------------------------------------
def _moduli(lat, params):
    m = ob.cauchy_born(lat).moduli
    subs = {parameter_symbol(k): v for k, v in params.items()}
    return {n: float(m[n].subs(subs)) for n in ("B", "mu", "A", "Ko")}


HC_SMALL = dict(k1=1.0, k2=0.3, ko1=0.3, ko2=-0.05)


@pytest.mark.parametrize("lat,params,mass,gamma,order", [
    (ob.triangular(), dict(k=1.0, ko=0.4), 1.0, 1.0, 2),
    (ob.triangular(), dict(k=1.0, ko=0.4), 2.0, 0.0, 2),
    (ob.honeycomb(), HC_SMALL, 1.5, 0.0, 2),
    (ob.honeycomb(), HC_SMALL, {"A": 1.0, "B": 3.0}, 0.0, 1),
])
def test_long_wavelength_limit_is_the_inertial_continuum(lat, params, mass, gamma, order):
    """rho = Σm/V and eta = Σγ/V (conventions items 10, 8) with the Cauchy–Born moduli.

    Unequal masses on the honeycomb break its inversion symmetry (inversion swaps A and
    B); with odd springs s² may then have a q³ term (for k^o = 0, time reversal keeps
    ω² even in q), so the relative mismatch is O(q), not O(q²)."""
    from oddbands import continuum, conventions

    mods = _moduli(lat, params)
    V = float(lat.area)
    md = I._site_values(lat, mass, "mass", zero_ok=False)
    gd = I._site_values(lat, gamma, "gamma", zero_ok=True)
    rho = conventions.rho_from_mass(md.mean(), lat.n_sites, V)
    eta = conventions.eta_from_gamma(gd.mean(), lat.n_sites, V)
    direction = np.array([np.cos(0.37), np.sin(0.37)])
    errs = []
    for qn in (1e-2, 5e-3):
        ds = I.inertial_spectrum(lat, [qn * direction], mass=mass, gamma=gamma, fast=False, **params)
        s = ds.s.values[0]
        cont = continuum.inertial_exponents(rho, eta, mods["B"], mods["mu"], mods["A"], mods["Ko"], qn)
        if gamma == 0:  # undamped: the four acoustic exponents are the slowest
            lat_ac = s[np.argsort(np.abs(s))[:4]]
        else:  # the two slow ones, and the two relaxing at -γ/m
            lat_ac = np.concatenate([s[np.argsort(np.abs(s))[:2]], s[np.argsort(np.abs(s + eta / rho))[:2]]])
        scale = np.abs(cont)
        from helpers import spectral_distance
        # relative mismatch, each exponent against its own size
        errs.append(max(np.min(np.abs(lat_ac - c)) / abs(c) for c in cont))
        assert spectral_distance(lat_ac / scale.max(), cont / scale.max()) < 1e-3
    # the lattice corrections are O(q^order): halving q divides the mismatch by ~2^order
    assert errs[1] < errs[0] / (0.875 * 2**order) and errs[0] < 1e-2


# -- time stepping --------------------------------------------------------------------
def _inertial_plane_wave(sample, q, ds, j, amplitude):
    """u0, v0 of the pure mode j (u̇ = s u), and the projector of its amplitude.

    With the left vector w (w^H (2sM + Γ) v = 1) the companion-form left eigenvector gives
    the amplitude a = (2/N_c) Σ_p conj(w e^{iq·R})·[(sM + Γ) u_p + M u̇_p]; a(0) = c.
    """
    s, v, w = complex(ds.s.values[0, j]), ds.right.values[0, :, j], ds.left.values[0, :, j]
    bv, bw = bloch_wave(sample, q, v), bloch_wave(sample, q, w)
    c = amplitude / np.abs(bv).max()
    return (c * bv).real, (c * s * bv).real, s, c, bw


def _project(res, bw, s, m, gamma, n_cells):
    u, v = res.u.values, res.v.values
    return (2.0 / n_cells) * np.einsum("pi,tpi->t", np.conj(bw), (s * m + gamma) * u + m * v)


def test_time_stepped_inertial_plane_wave_has_the_spectrums_exponent():
    from oddbands.dynamics import amplification_factor

    lat = ob.triangular()
    p = dict(k=1.0, ko=0.5)
    m, gamma = 0.5, 0.3
    sample = finite_sample(lat, (8, 8))
    q = wavevector(sample, (1, 2))
    ds = I.inertial_spectrum(lat, [q], mass=m, gamma=gamma, vectors=True, **p)
    j = int(np.argmax(np.abs(ds.s.values[0].imag)))  # an underdamped, decaying wave
    assert ds.kind.values[0, j] == 1
    u0, v0, s, c, bw = _inertial_plane_wave(sample, q, ds, j, 1e-3)
    errs = {}
    for method, order in (("rk2", 2), ("rk4", 4)):
        errs[method] = []
        for dt in (0.02, 0.01):
            n = int(round(4.0 / dt))
            res = run(sample, u0, v0=v0, mass=m, gamma=gamma, dt=dt, n_steps=n, method=method,
                         record_every=1, progress=False, **p)
            a = _project(res, bw, s, m, gamma, sample.n_cells)
            assert a[0] == pytest.approx(c, rel=1e-12)
            ratio = a[1:] / a[:-1]
            # a pure mode: every step multiplies it by the same G(s h), the scheme's own
            # exponent, to round-off
            s_meas = np.log(ratio.mean()) / dt
            np.testing.assert_allclose(ratio, ratio.mean(), rtol=1e-9)
            s_h = np.log(amplification_factor(-s * dt, method)) / dt
            assert abs(s_meas - s_h) < 1e-9 * abs(s)
            errs[method].append(abs(s_meas - s))
        # and it converges to the spectrum's s at the integrator's order
        assert errs[method][0] / errs[method][1] == pytest.approx(2**order, rel=0.1)
    assert errs["rk4"][1] < 1e-7 * abs(s)


def test_growing_inertial_wave_blows_up_naming_the_predicted_rate():
    lat = ob.triangular()
    p = dict(k=1.0, ko=0.6)
    m, gamma = 1.0, 0.3
    sample = finite_sample(lat, (6, 6))  # K is allowed by a 6 x 6 box
    mq, qs = allowed_wavevectors(sample)
    ds_all = I.inertial_spectrum(lat, qs, mass=m, gamma=gamma, fast=False, **p)
    re = ds_all.s.values.real
    kq, j = np.unravel_index(int(np.argmax(re)), re.shape)
    predicted = float(re[kq, j])
    assert predicted > 0.1  # γ² Re λ < m (Im λ)² there
    q = qs[kq]
    ds = I.inertial_spectrum(lat, [q], mass=m, gamma=gamma, vectors=True, **p)
    jj = int(np.argmax(ds.s.values[0].real))
    assert ds.kind.values[0, jj] == 2
    u0, v0, s, c, bw = _inertial_plane_wave(sample, q, ds, jj, 1e-3)
    dt = 0.01
    with pytest.raises(BlowUp) as info:
        run(sample, u0, v0=v0, mass=m, gamma=gamma, dt=dt, t_final=100.0, method="rk4", progress=False, **p)
    err = info.value
    from oddbands.dynamics import amplification_factor
    s_h = np.log(amplification_factor(-s * dt, "rk4")) / dt
    # the 2-norm of a single growing plane wave grows exactly as e^{Re s_h t}
    assert err.growth_rate == pytest.approx(s_h.real, rel=1e-6)
    assert s_h.real == pytest.approx(predicted, rel=1e-7)  # RK4 at this dt: O(h⁴)
    msg = str(err)
    assert f"predicted growth rate {predicted:.4g}" in msg and "inertial mode e^(st)" in msg
    assert float(err.predicted.growth_rate) == pytest.approx(predicted, rel=1e-10)


def test_eps_with_site_dependent_masses_are_square_root_branch_points():
    """No closed form here: each EP is certified by its √δ splitting, and the pair is real
    on one side and complex on the other. Kagome: inversion about a site keeps every
    sublattice, so unequal masses keep det P(s) real and EPs generic in one parameter
    (on the honeycomb inversion swaps A and B, and unequal masses make them codimension 2)."""
    lat = ob.kagome()
    kw = dict(mass={"A": 0.2, "B": 0.5, "C": 0.3}, gamma={"A": 1.0, "B": 0.6, "C": 0.8}, k=1.0)
    ep = ob.find_exceptional_points(lat, "ko", [0.9, 0.4], (0.0, 1.5), n_scan=150, **kw)
    assert ep.sizes["ep"] == 2
    np.testing.assert_allclose(ep.splitting_exponent.values, 0.5, atol=0.02)
    md, gd, _ = I._diagonals(lat, kw["mass"], kw["gamma"])
    f = numeric_dynamical_matrix(lat)
    for x in ep.value.values:
        sides = []
        for d in (-1e-6, 1e-6):
            L, sig = I.companion_matrix(f(np.array([0.9, 0.4]), k=1.0, ko=x + d), md, gd)
            s = np.linalg.eigvals(L) * sig
            near = s[np.argsort(np.abs(s - complex(ep.s.values[ep.value.values == x][0])))[:2]]
            sides.append(abs(near[0].imag) > 1e-6 * abs(near[0]))
        assert sides[0] != sides[1]  # real on one side, a complex pair on the other


def test_eps_along_a_path_with_mass():
    lat = ob.triangular()
    # k^o = 0 and m = 0.1: 4mλ = γ² where λ = 2.5 along the path
    ep = ob.find_exceptional_points(lat, "s", "GMKG", (0.0, 3.0), mass=0.1, gamma=1.0, k=1.0, ko=0.0)
    path = ob.bz_path(lat, "GMKG", 2000)
    # Γ (s = 0) is a diabolic double root: the translations, s = 0 twice and -γ/m twice
    assert list(ep.kind.values[ep.value.values == 0]) == ["diabolic"]
    exc = ep.kind.values == "exceptional"
    assert exc.sum() >= 1
    for x, s in zip(ep.value.values[exc], ep.s.values[exc]):
        q = np.array([np.interp(x, path.s.values, path.values[:, j]) for j in range(2)])
        lam = np.linalg.eigvalsh(numeric_dynamical_matrix(lat)(q, k=1.0, ko=0.0).real)  # k^o = 0: symmetric
        assert np.min(np.abs(lam - 2.5)) < 1e-9
        assert s == pytest.approx(-5.0, rel=1e-6)  # -γ/2m


def test_closed_form_stability_on_a_lattice_without_inversion():
    lat = staggered_honeycomb()
    for m in (0.05, 0.5, 5.0):
        st = I.inertial_stability(lat, mass=m, gamma=0.7, n=16, **STAG)
        assert bool(st.stable) == bool(st.stable_closed_form)
    mc = float(I.inertial_stability(lat, mass=1.0, gamma=0.7, n=16, **STAG).critical_mass)
    assert I.inertial_stability(lat, mass=0.98 * mc, gamma=0.7, n=16, fast=False, **STAG).stable
    assert not I.inertial_stability(lat, mass=1.02 * mc, gamma=0.7, n=16, fast=False, **STAG).stable


def test_a_single_wavevector_gives_a_zero_dimensional_q():
    ds = I.inertial_spectrum(ob.triangular(), [0.3, 0.2], mass=1.0, vectors=True, k=1.0, ko=0.2)
    assert ds.s.dims == ("mode",) and ds.right.dims == ("component", "mode")


def test_undamped_gamma_point_is_a_jordan_block_and_stays_finite():
    """γ = 0 at Γ: translations move as u0 + v0 t, a defective s = 0 (no biorthogonal basis)."""
    ds = I.inertial_spectrum(ob.honeycomb(), [[0.0, 0.0]], mass={"A": 1.0, "B": 2.0}, gamma=0.0, vectors=True,
                             k1=1.0, k2=0.3, ko1=0.2, ko2=0.0)
    assert np.all(np.isfinite(ds.right.values)) and np.all(np.isfinite(ds.left.values))
    s, bound = ds.s.values[0], ds.error_bound.values[0]
    zero = np.abs(s) < 1e-6
    assert zero.sum() == 4 and np.all(np.abs(s[zero]) <= bound[zero])  # √ε-sized, and the bound says so


# -- the overdamped EP tools with mass= -------------------------------------------------
def test_critical_ratio_with_mass_between_its_two_limits():
    """Uniform m, γ: a mode oscillates iff its λ is complex or 4mλ > γ². At these q the real
    λ only fall as r grows (checked below), so the inertial threshold is D's while
    4m λ_max(r=0) < γ² and 0 once it is above; λ_max(0) from eigvalsh (k^o = 0: D symmetric)."""
    lat = ob.triangular()
    f = numeric_dynamical_matrix(lat)
    q = np.array([[1.0, 0.3], [2.0, 0.5]])
    od = ob.critical_ratio(lat, q, k=1.0).values
    lmax = np.linalg.eigvalsh(f(q, k=1.0, ko=0.0).real).max(axis=-1)
    for qq, rc, lm in zip(q, od, lmax):
        lam_near = np.linalg.eigvals(f(qq, k=1.0, ko=0.999 * rc))
        assert np.all(lam_near.real < lm) and np.all(lam_near.imag == 0)
        # m → 0 and just below the onset: D's threshold (Brent to round-off on both sides)
        for m in (1e-4, 0.99 / (4 * lm)):
            assert float(ob.critical_ratio(lat, [qq], mass=m, gamma=1.0, k=1.0)[0]) == pytest.approx(rc, rel=1e-10)
        assert float(ob.critical_ratio(lat, [qq], mass=1.01 / (4 * lm), gamma=1.0, k=1.0)[0]) == 0.0
        assert float(ob.critical_ratio(lat, [qq], mass=1e-4, gamma=0.0, k=1.0)[0]) == 0.0  # undamped


@pytest.mark.parametrize("ko", [0.0, 0.3])
def test_ep_contour_with_mass_lies_on_four_m_lambda_equals_gamma_squared(ko):
    """m = 1/12, γ = 1: the inertial EP lines are 4mλ(q) = γ², i.e. a real λ = 3 (λ from eigvals
    here); with m → 0 they become D's own EP lines (zero discriminant of the 2x2 D)."""
    lat = ob.triangular()
    f = numeric_dynamical_matrix(lat)
    c = ob.exceptional.ep_contour(lat, n=32, mass=1 / 12, gamma=1.0, k=1.0, ko=ko)
    q = np.stack([c.qx.values, c.qy.values], axis=-1)
    assert len(q) > 30 and c.attrs["problem"] == "inertial"
    lam = np.linalg.eigvals(f(q, k=1.0, ko=ko))
    dist = np.where(np.abs(lam.imag) < 1e-12, np.abs(lam.real / 3 - 1), np.inf).min(axis=-1)
    assert dist.max() < 1e-10  # Brent along the normal to round-off of the indicator
    c0 = ob.exceptional.ep_contour(lat, n=32, mass=1e-3, gamma=1.0, k=1.0, ko=0.5)
    D = f(np.stack([c0.qx.values, c0.qy.values], axis=-1), k=1.0, ko=0.5)
    tr, det = np.trace(D, axis1=-2, axis2=-1), np.linalg.det(D)
    assert len(D) > 30 and np.max(np.abs(tr**2 - 4 * det) / tr**2) < 1e-10


def test_ep_charge_with_mass_winds_where_four_m_lambda_meets_gamma_squared():
    """No inversion: λ complex, so 4mλ = γ² is an isolated point in (qx, qy). Put it at q*
    where Im λ_0 = 0 by choosing m = γ²/(4 Re λ_0(q*)); the charge is the winding of
    γ² - 4mλ_0 (λ_0 followed around the loop here), while D itself has none there."""
    from scipy.optimize import brentq

    lat = staggered_honeycomb()
    f = numeric_dynamical_matrix(lat)

    def lam0(q):
        lam = np.linalg.eigvals(f(np.asarray(q, float), **STAG))
        return lam[np.argmin(lam.real)]

    q0, e = np.array([1.0, 0.4]), np.array([0.0, 1.0])
    qs = q0 + brentq(lambda t: lam0(q0 + t * e).imag, 1.16, 1.18, xtol=1e-15) * e
    m, R = 1 / (4 * lam0(qs).real), 0.01
    vals, cur = [], lam0(qs)
    for t in 2 * np.pi * np.arange(400) / 400:
        lam = np.linalg.eigvals(f(qs + R * np.array([np.cos(t), np.sin(t)]), **STAG))
        cur = lam[np.argmin(np.abs(lam - cur))]
        vals.append(1 - 4 * m * cur)
    vals = np.array(vals)
    expected = int(np.rint(np.sum(np.angle(np.roll(vals, -1) / vals)) / (2 * np.pi)))
    assert abs(expected) == 1
    ch = ob.exceptional.ep_charge(lat, tuple(qs), R, mass=m, gamma=1.0, **STAG)
    assert ch["winding"] == expected and ch["swapped"] and ch["problem"] == "inertial"
    assert ob.exceptional.ep_charge(lat, tuple(qs), R, **STAG)["winding"] == 0


@pytest.mark.parametrize("call", [
    lambda: ob.classify(ob.triangular(), [[0.3, 0.1]], gamma=0.5, k=1.0, ko=0.3),
    lambda: ob.find_exceptional_points(ob.triangular(), "ko", [0.3, 0.1], (0, 1), gamma=0.5, k=1.0),
    lambda: ob.find_exceptional_points(ob.triangular(), "gamma", [0.3, 0.1], (0.1, 1), k=1.0, ko=0.3),
    lambda: ob.critical_ratio(ob.triangular(), [[0.3, 0.1]], gamma=0.5, k=1.0),
    lambda: ob.exceptional.ep_contour(ob.triangular(), n=8, gamma=0.5, k=1.0, ko=0.3),
    lambda: ob.exceptional.ep_charge(staggered_honeycomb(), (1.0, 1.5), 0.1, gamma=0.5, **STAG),
])
def test_ep_tools_name_gamma_without_mass(call):
    with pytest.raises(ParameterError, match="gamma is the drag of the inertial problem and needs mass="):
        call()


def test_ep_tools_with_mass_name_a_bad_mass():
    for call in (lambda: ob.critical_ratio(ob.triangular(), [[0.3, 0.1]], mass=-1.0, k=1.0),
                 lambda: ob.exceptional.ep_contour(ob.triangular(), n=8, mass=0.0, k=1.0, ko=0.3),
                 lambda: ob.exceptional.ep_charge(staggered_honeycomb(), (1.0, 1.5), 0.1, mass="1", **STAG)):
        with pytest.raises(ParameterError, match="mass of site A must be"):
            call()


def test_floppy_modes_are_marginal_in_the_closed_form_too():
    """Kagome's floppy modes (λ = 0 exactly along lines of the zone) give s = 0 and -γ/m at
    every mass: marginal. The closed form once counted them as a <= 0, m_c = 0 and called the
    lattice unstable while the companion solve found no growing mode. Both verdicts must
    agree on either side of m_c, which the companion solve alone brackets."""
    lat, p = ob.kagome(), dict(k=1.0, ko=0.3)
    mc = float(ob.inertial_stability(lat, mass=0.5, gamma=1.0, **p).critical_mass)
    assert 0 < mc < np.inf
    for m, stable in ((0.5, True), (0.95 * mc, True), (1.05 * mc, False)):
        st = ob.inertial_stability(lat, mass=m, gamma=1.0, **p)
        assert bool(st.stable) is stable and bool(st.stable_closed_form) is stable, (m, mc)
