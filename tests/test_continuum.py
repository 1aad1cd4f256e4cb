"""Continuum odd elasticity: normalisation, round trips, spectrum, lines, statics, work."""
import numpy as np
import pytest
import sympy as sp

from oddbands import continuum as c
from oddbands import conventions

B, mu, A, Ko = sp.symbols("B mu A K_o", real=True)
rng = np.random.default_rng(21)


def test_each_modulus_is_the_response_to_the_strain_that_measures_it():
    Bn, mn, An, Kn = 1.7, 0.6, -0.4, 0.9
    K = c.stiffness_tensor(Bn, mn, An, Kn)

    def sig4(u):
        return c.tau_components(np.einsum("ijmn,mn->ij", K, u))

    s = sig4(c.dilation(1e-3))  # u^0 = 1e-3
    assert s[0] / (2e-3) == pytest.approx(Bn) and s[1] / (2e-3) == pytest.approx(An)
    s = sig4(c.shear(s1=1e-3))
    assert s[2] / 2e-3 == pytest.approx(mn) and s[3] / 2e-3 == pytest.approx(-Kn)
    s = sig4(c.shear(s2=1e-3))
    assert s[2] / 2e-3 == pytest.approx(Kn) and s[3] / 2e-3 == pytest.approx(mn)
    np.testing.assert_allclose(sig4(c.rotation(1e-3)), 0, atol=1e-15)  # rotations cost nothing


def test_isotropic_form_and_round_trips():
    K = c.stiffness_tensor(B, mu, A, Ko)
    M = c.tau_matrix(K)
    assert M == sp.Matrix([[B, 0, 0, 0], [A, 0, 0, 0], [0, 0, mu, Ko], [0, 0, -Ko, mu]])
    assert c.from_tau_matrix(M) == K
    m = c.isotropic_moduli(K)
    assert (m["B"], m["mu"], m["A"], m["Ko"], m["anisotropy"]) == (B, mu, A, Ko, 0)
    # any tensor, numerically: K -> M -> K is the identity
    Kr = rng.normal(size=(2, 2, 2, 2))
    np.testing.assert_allclose(c.from_tau_matrix(c.tau_matrix(Kr)), Kr, atol=1e-14)


def test_anisotropy_is_reported_not_dropped():
    Kr = rng.normal(size=(2, 2, 2, 2))
    m = c.isotropic_moduli(Kr)
    iso = c.tau_matrix(c.stiffness_tensor(m["B"], m["mu"], m["A"], m["Ko"]))
    np.testing.assert_allclose(m["remainder"], c.tau_matrix(Kr) - iso, atol=1e-14)
    assert m["anisotropy"] == pytest.approx(np.linalg.norm(c.tau_matrix(Kr) - iso))
    assert m["anisotropy"] > 0.1


def test_even_and_odd_parts():
    K = c.stiffness_tensor(B, mu, A, Ko)
    even, odd = c.even_part(K), c.odd_part(K)
    # B and μ are even; K^o is odd; the A coupling (M^10 = A, M^01 = 0) is half of each
    assert c.tau_matrix(even) == sp.Matrix([[B, A / 2, 0, 0], [A / 2, 0, 0, 0], [0, 0, mu, 0], [0, 0, 0, mu]])
    assert c.tau_matrix(odd) == sp.Matrix([[0, -A / 2, 0, 0], [A / 2, 0, 0, 0], [0, 0, 0, Ko], [0, 0, -Ko, 0]])
    for i, j, m, n in np.ndindex(2, 2, 2, 2):
        assert sp.simplify(odd[i, j, m, n] + odd[m, n, i, j]) == 0


def test_closed_form_eigenvalues_equal_eig_of_q_q_K():
    for _ in range(20):
        Bn, mn, An, Kn = rng.uniform(0.1, 2), rng.uniform(0, 2), rng.uniform(-2, 2), rng.uniform(-2, 2)
        q = rng.normal(size=2)
        Q = c.continuum_matrix(c.stiffness_tensor(Bn, mn, An, Kn), q)
        lam = c.continuum_eigenvalues(Bn, mn, An, Kn, np.linalg.norm(q))
        ev = np.linalg.eigvals(Q)
        assert min(np.abs(lam - ev).max(), np.abs(lam[::-1] - ev).max()) < 1e-12


def test_exceptional_line_is_a_non_diagonalisable_degeneracy():
    for Kt in (0.3, 0.8, 1.5):
        At = c.exceptional_line(Kt)
        # B = 2 so moduli are already normalised; μ does not enter the EP condition
        Q = c.continuum_matrix(c.stiffness_tensor(2.0, 0.4, At, Kt), [1.0, 0.0])
        lam = np.trace(Q) / 2
        assert np.linalg.norm(Q - lam * np.eye(2)) > 0.1  # not a multiple of 1: a Jordan block
        assert abs(np.linalg.det(Q - lam * np.eye(2))) < 1e-12
        for dA, kind in ((+1e-3, "waves"), (-1e-3, "overdamped")):
            ev = c.continuum_eigenvalues(2.0, 0.4, At + dA, Kt)
            assert (abs(ev.imag).max() > 0) == (kind == "waves")


def test_instability_line_is_where_the_slow_rate_changes_sign():
    for Kt, mt in ((0.5, 0.2), (1.2, 1.0)):
        At = c.instability_line(Kt, mt)
        assert c.continuum_eigenvalues(2.0, mt, At, Kt)[0].real == pytest.approx(0, abs=1e-12)
        assert c.continuum_eigenvalues(2.0, mt, At + 1e-4, Kt)[0].real > 0
        assert c.continuum_eigenvalues(2.0, mt, At - 1e-4, Kt)[0].real < 0


def test_phase_diagram_regions_match_direct_eigenvalues():
    Kt = np.linspace(-3, 3, 41)
    At = np.linspace(-4, 4, 37)
    pd = c.phase_diagram(Kt, At, mu_t=0.5)
    assert pd.region.dims == ("A", "Ko")
    for i in range(0, len(At), 6):
        for j in range(0, len(Kt), 5):
            Q = c.continuum_matrix(c.stiffness_tensor(2.0, 0.5, At[i], Kt[j]), [0.0, 1.0])
            ev = np.linalg.eigvals(Q)
            expect = 2 if ev.real.min() < 0 else (1 if abs(ev.imag).max() > 1e-12 else 0)
            assert int(pd.region[i, j]) == expect


def test_poisson_odd_ratio_and_young_against_the_solved_strain():
    for _ in range(10):
        Bn, mn, Kn = rng.uniform(0.5, 3), rng.uniform(0.1, 2), rng.uniform(-2, 2)
        K = c.stiffness_tensor(Bn, mn, 0.0, Kn)
        res = c.uniaxial_response(K, p=0.7)
        u = np.array(res["u"], dtype=float)
        sigma = np.einsum("ijmn,mn->ij", K, u)
        np.testing.assert_allclose(sigma, [[0, 0], [0, 0.7]], atol=1e-12)  # the stated stress, really
        closed = c.poisson_ratios(Bn, mn, Kn)
        for key in ("nu", "nu_odd", "E"):
            assert res[key] == pytest.approx(closed[key], rel=1e-12)
    assert c.poisson_ratios(1.0, 0.5, 1e3)["nu"] == pytest.approx(-1, abs=1e-5)  # the auxetic limit


def test_no_uniaxial_state_with_torque_coupling():
    with pytest.raises(c.NoUniaxialState, match="A ≠ 0"):
        c.uniaxial_response(c.stiffness_tensor(1.0, 0.5, 0.3, 0.2))
    with pytest.raises(c.NoUniaxialState):
        c.uniaxial_response(c.stiffness_tensor(B, mu, A, Ko))


def test_work_polygon_exact_closed_form_and_reversal():
    Bn, mn, An, Kn = 1.1, 0.4, 0.7, -0.3
    K = c.stiffness_tensor(Bn, mn, An, Kn)
    for _ in range(5):
        path = rng.normal(size=(6, 2, 2)) * 1e-2
        w = c.work(K, path)
        assert w == pytest.approx(c.work_closed_form(An, Kn, path), rel=1e-12, abs=1e-18)
        assert c.work(K, path[::-1]) == pytest.approx(-w, rel=1e-12, abs=1e-18)
        assert abs(c.work(c.stiffness_tensor(Bn, mn, 0, 0), path)) < 1e-18  # even part: no net work


def test_work_on_a_sampled_circle_converges_at_second_order():
    Kn, r = 0.8, 1e-2
    K = c.stiffness_tensor(1.0, 0.3, 0.0, Kn)
    exact = -2 * Kn * np.pi * r**2  # counter-clockwise circle of radius r in (u^2, u^3)
    errs = []
    for n in (16, 32, 64):
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        path = np.array([c.shear(r * np.cos(x), r * np.sin(x)) for x in t])
        errs.append(abs(c.work(K, path) - exact))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    np.testing.assert_allclose(orders, 2, atol=0.05)


def test_paper_cycles_fig1c_and_fig1d():
    An, Kn, ev, th, s = 0.6, 0.9, 1e-3, 2e-3, 1e-3
    K = c.stiffness_tensor(1.0, 0.5, An, Kn)
    fig1c = c.cycle(c.rotation(th), c.dilation(ev), c.rotation(-th), c.dilation(-ev))
    assert c.work(K, fig1c) == pytest.approx(2 * An * ev * th, rel=1e-12)
    # Fig. 1d: S1, then S2, then back: a square of side s in (u^2, u^3), counter-clockwise
    fig1d = c.cycle(c.shear(s1=s), c.shear(s2=s), c.shear(s1=-s), c.shear(s2=-s))
    assert c.work(K, fig1d) == pytest.approx(-2 * Kn * s * s, rel=1e-12)


def test_normalisation_constants_in_conventions():
    assert conventions.MODULI_FACTOR == sp.Rational(1, 4)
    assert conventions.eta_from_gamma(2.0, 2, 0.5) == 8.0


def test_deformation_gradient_maps_rest_positions():
    # u_mn = ∂_m u_n: a small ccw rotation moves (1, 0) to (1, θ) and (0, 1) to (-θ, 1)
    th = 1e-3
    F = c.deformation_gradient(c.rotation(th))
    np.testing.assert_allclose(F @ [1.0, 0.0], [1.0, th], rtol=0, atol=1e-18)
    np.testing.assert_allclose(F @ [0.0, 1.0], [-th, 1.0], rtol=0, atol=1e-18)
    # a dilation with area strain ε_V scales lengths by 1 + ε_V/2; stacks broadcast
    Fs = c.deformation_gradient(np.stack([c.dilation(0.2), c.shear(0.1, 0.0)]))
    np.testing.assert_allclose(Fs[0], 1.1 * np.eye(2), rtol=1e-15)
    np.testing.assert_allclose(Fs[1] @ [1.0, 0.0], [1.05, 0.0], rtol=1e-15)
