"""Pin every item of oddbands/conventions.py by a check that would fail if it changed."""
import numpy as np
import pytest
from scipy.linalg import expm

import oddbands as ob
from oddbands.bz import reciprocal_vectors
from oddbands.numeric import numeric_dynamical_matrix
from oddbands import conventions as C
from oddbands.spectra import eig_sorted


def test_item1_epsilon_xy_is_plus_one_and_star_turns_clockwise():
    assert C.EPSILON[0, 1] == 1 and C.EPSILON[1, 0] == -1 and C.EPSILON.trace() == 0
    dx = np.array([1.0, 0.0])
    star = C.EPSILON @ dx
    np.testing.assert_array_equal(star, [0.0, -1.0])  # +x turned clockwise is -y


def test_item2_stretched_bond_with_positive_ko_pushes_head_counterclockwise():
    # Main-text Eq. (2): F = (-k r̂ + ko φ̂) (stretch), φ̂ = ẑ × r̂.
    rng = np.random.default_rng(1)
    for _ in range(10):
        theta, stretch, k, ko = rng.uniform(0, 2 * np.pi), rng.uniform(0.01, 0.5), rng.uniform(0, 2), rng.uniform(-2, 2)
        rhat = np.array([np.cos(theta), np.sin(theta)])
        phihat = np.array([-rhat[1], rhat[0]])
        F = C.bond_force((1 + stretch) * rhat, k, ko, 1.0)
        np.testing.assert_allclose(F, (-k * rhat + ko * phihat) * stretch, rtol=1e-13, atol=1e-15)


def test_item2_bond_force_is_odd_in_separation():
    dx = np.array([0.3, 1.1])
    np.testing.assert_allclose(C.bond_force(-dx, 1.0, 0.7, 1.0), -C.bond_force(dx, 1.0, 0.7, 1.0))


def test_item2_linearised_stiffness_is_minus_jacobian_of_the_force_law():
    rng = np.random.default_rng(2)
    d = rng.normal(size=2)
    k, ko = 1.3, -0.4
    rest = np.linalg.norm(d)
    h = 1e-6
    jac = np.empty((2, 2))
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        jac[:, j] = (C.bond_force(d + e, k, ko, rest) - C.bond_force(d - e, k, ko, rest)) / (2 * h)
    # central difference: error O(h^2) ~ 1e-12 relative to entries O(1)
    np.testing.assert_allclose(-jac, C.bond_stiffness(d, k, ko), atol=1e-9)


def test_item3_force_on_a_bloch_wave_is_minus_D_times_it():
    """Sum the real-space forces on a finite periodic patch and compare with -D(q) u."""
    lat = ob.honeycomb()
    params = dict(k1=1.0, ko1=0.3, k2=0.2, ko2=-0.1)
    N = 6  # a q allowed by an N x N periodic supercell
    b = reciprocal_vectors(lat)
    q = (2 * b[0] + 1 * b[1]) / N
    rng = np.random.default_rng(3)
    u0 = rng.normal(size=(2, 2)) + 1j * rng.normal(size=(2, 2))  # u[site, xy]
    A = lat.float_vectors()
    tau = lat.float_positions()
    for gauge in C.GAUGES:
        def disp(cell, s):
            R = cell @ A
            r = R + (tau[s] if gauge == "site" else 0.0)
            return u0[s] * C.bloch_phase(q, r)

        F = np.zeros((2, 2), dtype=complex)  # force on sites of cell (0, 0)
        for bond in lat.bonds:
            a, h = lat.site_index(bond.tail), lat.site_index(bond.head)
            d = np.array([float(c) for c in lat.bond_vector(bond)])
            K = C.bond_stiffness(d, params[bond.k], params[bond.ko])
            cell = np.array(bond.cell)
            # bond tail in cell 0 -> head in cell n, and tail in cell -n -> head in cell 0
            F[a] += -K @ (disp(np.zeros(2), a) - disp(cell, h))
            F[h] += -K @ (disp(np.zeros(2), h) - disp(-cell, a))
        # F_α(R) = -(D u)_α times the same Bloch factor as u_α(R)
        own = np.array([C.bloch_phase(q, tau[s] if gauge == "site" else np.zeros(2)) for s in range(2)])
        F = F / own[:, None]
        D = numeric_dynamical_matrix(lat, gauge)(q, **params)
        np.testing.assert_allclose(F.ravel(), -D @ u0.ravel(), atol=1e-13)


def test_item3_cell_gauge_is_periodic_and_site_gauge_is_a_unitary_transform():
    lat = ob.kagome()
    p = dict(k=1.0, ko=0.4)
    q = np.array([0.7, -1.9])
    G = reciprocal_vectors(lat)[0]
    Dc = numeric_dynamical_matrix(lat, "cell")
    Ds = numeric_dynamical_matrix(lat, "site")
    np.testing.assert_allclose(Dc(q + G, **p), Dc(q, **p), atol=1e-12)
    U = np.diag(np.repeat(C.bloch_phase(q, lat.float_positions()), 2))
    np.testing.assert_allclose(Ds(q, **p), U.conj().T @ Dc(q, **p) @ U, atol=1e-13)


def test_item4_eigenmode_decays_as_exp_minus_lambda_t_over_gamma():
    lat = ob.triangular()
    gamma, t = 2.5, 0.3
    ds = ob.spectrum(lat, [[1.0, 2.0]], vectors=True, gamma=gamma, k=1.0, ko=1.2)
    D = numeric_dynamical_matrix(lat)([1.0, 2.0], k=1.0, ko=1.2)
    for n in range(2):
        v = ds.right.values[0, :, n]
        lam = ds.eigenvalue.values[0, n]
        evolved = expm(-D * t / gamma) @ v  # γ du/dt = -D u
        np.testing.assert_allclose(evolved, np.exp(-lam * t / gamma) * v, atol=1e-13)
        omega = ds.omega.values[0, n]
        np.testing.assert_allclose(np.exp(-1j * omega * t), np.exp(-lam * t / gamma), rtol=1e-13)


@pytest.mark.parametrize("gamma", [1.0, 3.0, 0.7])
def test_item4_omega_scalar_is_omega_into_bit_for_bit(gamma):
    # the scalar form the compiled kernels call, Python and (if numba is there) compiled,
    # against the array form; and both within one rounding of -iλ/γ written out
    rng = np.random.default_rng(4)
    lam = rng.normal(size=40) * 10.0 ** rng.uniform(-8, 8, 40) + 1j * rng.normal(size=40)
    lam[:4] = [0, -0.0, 1e-310 - 2j, -3.0 + 0j]
    ref = C.omega_into(lam, gamma)
    gi = 1.0 / gamma
    fns = [C.omega_scalar]
    try:
        import numba
    except ImportError:
        numba = None
    if numba is not None:
        fns.append(numba.njit(C.omega_scalar))
    for fn in fns:
        got = np.array([fn(z, gi) for z in lam])
        np.testing.assert_array_equal(got.view(np.uint64), ref.view(np.uint64))
    np.testing.assert_allclose(ref, -1j * lam / gamma, rtol=4e-16, atol=0)


def test_item5_sort_by_real_part_then_imaginary_part():
    lam = np.array([3 + 0j, 1 + 2j, 1 - 2j, -1 + 0j])
    np.testing.assert_array_equal(lam[C.sort_order(lam)], [-1, 1 - 2j, 1 + 2j, 3])
    # a conjugate pair whose real parts differ by round-off still sorts by Im λ
    noisy = np.array([1 + 1e-16 + 2j, 1 - 2j])
    np.testing.assert_array_equal(noisy[C.sort_order(noisy)].imag, [-2, 2])


def test_item5_gauge_largest_component_real_positive_and_left_biorthonormal():
    rng = np.random.default_rng(4)
    D = rng.normal(size=(4, 4)) + 1j * rng.normal(size=(4, 4))
    lam, V, W = eig_sorted(D, vectors=True)
    np.testing.assert_allclose(np.linalg.norm(V, axis=0), 1, rtol=1e-14)
    for n in range(4):
        i = np.argmax(np.abs(V[:, n]))
        assert V[i, n].real > 0 and abs(V[i, n].imag) < 1e-15
    np.testing.assert_allclose(W.conj().T @ V, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(D @ V, V * lam, atol=1e-12)
    np.testing.assert_allclose(W.conj().T @ D, lam[:, None] * W.conj().T, atol=1e-12)


def test_item6_tau_basis_and_rotation_component_sign():
    assert C.TAU.shape == (4, 2, 2)
    # the four matrices are orthogonal under tr(a^T b) with norm 2: a basis of 2x2 matrices
    gram = np.einsum("aij,bij->ab", C.TAU, C.TAU)
    np.testing.assert_array_equal(gram, 2 * np.eye(4))
    # u_mn = ∂_m u_n of a counter-clockwise rotation u = θ(-y, x): u_xy = θ, u_yx = -θ
    theta = 0.01
    u = np.array([[0.0, theta], [-theta, 0.0]])
    assert np.einsum("ij,ij", C.TAU[1], u) == pytest.approx(-2 * theta)
    dilation = np.eye(2) * 0.5
    assert np.einsum("ij,ij", C.TAU[0], dilation) == pytest.approx(1.0)


def test_item9_work_on_the_lattice_is_positive_for_the_ccw_dilation_rotation_loop_with_positive_ko():
    """Sign by item 2 alone: on the Fig. 1c loop only the clockwise rotation back (leg 3) is
    done with stretched bonds; a stretched bond with k^o > 0 pushes its head
    counter-clockwise, so on that leg the bonds do negative work and the surroundings
    positive work. Reversing the loop flips the sign; A·area(u^0, u^1) > 0 agrees."""
    from oddbands.work import dilation_rotation_cycle, work_cycle

    lat, eps = ob.triangular(), 2e-3
    path = dilation_rotation_cycle(eps, eps)
    u4 = ob.continuum.tau_components(np.swapaxes(path, -1, -2) - np.eye(2))
    area01 = 0.5 * np.sum(u4[:-1, 0] * u4[1:, 1] - u4[1:, 0] * u4[:-1, 1])
    assert area01 > 0  # the loop is counter-clockwise in (u^0, u^1)
    w = float(work_cycle(lat, path, continuum=False, k=0.0, ko=1.0).work)
    w_rev = float(work_cycle(lat, path[::-1], continuum=False, k=0.0, ko=1.0).work)
    assert w > 0 and w_rev == pytest.approx(-w, rel=1e-12)
    # leading order A·area with A = √3 k^o/2; next order is O(eps) relative
    assert w == pytest.approx(np.sqrt(3) / 2 * area01, rel=10 * eps)
def test_item10_inertial_mode_is_e_to_the_st_with_omega_is_and_reduces_to_item4():
    """A single damped oscillator m ü + γ u̇ = -λ u, integrated exactly as a 2x2 system."""
    m, gamma = 0.3, 0.4
    for lam in (2.0, 0.01, 1.0 + 0.7j):
        s = C.inertial_exponents(lam, m, gamma)
        A = np.array([[0, 1], [-lam / m, -gamma / m]], dtype=complex)
        for sj in s:
            y0 = np.array([1.0, sj])  # a pure mode: u̇ = s u
            t = 1.7
            np.testing.assert_allclose(expm(A * t) @ y0, np.exp(sj * t) * y0, rtol=1e-12)
        np.testing.assert_allclose(C.omega_from_exponent(s), 1j * s)
        # Re s > 0 grows; here every mode decays (γ² Re λ > m Im λ²)
        assert np.all(s.real < 0)
    # m → 0: the slow root → -λ/γ, ω → -iλ/γ (item 4); the fast one → -γ/m
    lam = 1.3 + 0.4j
    for m in (1e-6, 1e-9):
        slow, fast = C.inertial_exponents(lam, m, gamma)
        assert abs(slow + lam / gamma) <= 10 * m * abs(lam) ** 2 / gamma**3
        assert C.omega_from_exponent(slow) == pytest.approx(C.omega_from_eigenvalue(lam, gamma), rel=1e-5)
        assert fast.real == pytest.approx(-gamma / m, rel=1e-5)
    # no cancellation in the slow root: λ tiny against γ²/m
    slow, _ = C.inertial_exponents(1e-20, 1.0, 1.0)
    assert slow == pytest.approx(-1e-20, rel=1e-12)


def test_item10_mode_order_continues_the_band_order_and_rho_per_cell():
    lam = np.array([3.0, 1 - 2j, 1 + 2j, -1.0])  # band order: -1, 1-2j, 1+2j, 3
    s = C.inertial_exponents(lam, 1e-8, 1.0).reshape(-1)
    o = C.inertial_sort_order(s)
    np.testing.assert_allclose(-s[o][:4], lam[C.sort_order(lam)], rtol=1e-6)
    assert np.all(s[o][4:].real < -1e7)  # then the fast modes
    assert C.rho_from_mass(2.0, 2, 0.5) == 8.0


def test_items_are_rst_sections_numbered_in_order():
    """Each numbered item heading is an RST section: a blank line before it and an underline
    at least as long (docutils otherwise folds it into the previous paragraph or warns)."""
    import re

    lines = C.__doc__.split("\n")
    heads = [i for i, ln in enumerate(lines) if re.match(r"\d+\. \S", ln) and i + 1 < len(lines)
             and re.fullmatch(r"-+", lines[i + 1])]
    assert [int(lines[i].split(".")[0]) for i in heads] == list(range(1, len(heads) + 1))
    assert len(heads) >= 10  # item 10 is inertia (oddbands.inertia)
    assert "Inertia" in lines[heads[9]]
    for i in heads:
        assert lines[i - 1] == "", lines[i]
        assert len(lines[i + 1]) >= len(lines[i]), lines[i]
