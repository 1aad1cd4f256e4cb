"""Per-eigenvalue error bounds and the slow-subspace refinement, against mpmath."""
import functools
import math

import mpmath
import numpy as np
import pytest
import sympy as sp
from helpers import LIBRARY, random_params

import oddbands as ob
from oddbands.numeric import reference_dynamical_matrix
from oddbands.symbolic import parameter_symbol
from oddbands import _slow, accuracy


def rectangular_two_site():
    """The issue's user lattice: a1 = (2, 0), a2 = (0, 1), sites (0, 0) and (1, 0.5), four
    bond families with their own constants. No inversion: a complex characteristic polynomial."""
    sites = [ob.Site("A", (0, 0)), ob.Site("B", (1, sp.Rational(1, 2)))]
    bonds = [ob.Bond("A", "B", (0, 0), "kd1", "kod1"), ob.Bond("A", "B", (-1, 0), "kd2", "kod2"),
             ob.Bond("A", "B", (0, -1), "kd3", "kod3"), ob.Bond("A", "A", (0, 1), "ka", "koa")]
    return ob.Lattice(((2, 0), (0, 1)), sites, bonds, name="rect-two-site")


RECT = rectangular_two_site()
RECT_P = dict(kd1=1.0, kod1=0.3, kd2=0.5, kod2=-0.2, kd3=0.7, kod3=0.1, ka=0.4, koa=0.6)


@functools.lru_cache(maxsize=None)
def _mp_function(lattice):
    D = ob.dynamical_matrix(lattice, "site")
    args = (ob.qx, ob.qy, *(parameter_symbol(p) for p in lattice.parameters))
    return sp.lambdify(args, D, modules="mpmath")


def mp_eigenvalues(lattice, q, params, dps=40):
    """Eigenvalues of the symbolic D(q) evaluated and solved in ``dps``-digit mpmath
    arithmetic (independent of the numpy route)."""
    with mpmath.workdps(dps):
        vals = [mpmath.mpf(float(q[0])), mpmath.mpf(float(q[1]))] + [mpmath.mpf(float(params[p]))
                                                                       for p in lattice.parameters]
        M = mpmath.matrix(_mp_function(lattice)(*vals).tolist())
        return np.array([complex(e) for e in mpmath.eig(M, left=False, right=False)])


def true_errors(lam, ref):
    return np.array([np.min(np.abs(ref - x)) for x in lam])


def test_error_bound_covers_the_true_error_on_random_and_hard_cases():
    # random lattices (the user lattice without inversion and the library), random q, |q| -> 0
    # and |k^o/k| = 1e6. The bound must cover the 40-digit error everywhere; it may exceed it
    # (it is an estimate with safety factors), but stays at round-off scale for these
    # well-conditioned cases (<= 1e-12 of max|λ|), so it is not vacuous.
    rng = np.random.default_rng(5)
    cases = []
    for lat in (RECT, LIBRARY["kagome"], LIBRARY["honeycomb"], LIBRARY["triangular"], LIBRARY["square-diagonals"]):
        for trial in range(3):
            p = random_params(lat, rng, scale=2.0)
            if trial == 2:
                p = {n: (1e6 * v if n.startswith("ko") else v) for n, v in p.items()}
            q = rng.uniform(-4, 4, 2) * (10.0 ** rng.uniform(-8, -2) if trial == 1 else 1.0)
            cases.append((lat, q, p))
    worst = 0.0
    for lat, q, p in cases:
        ds = ob.spectrum(lat, q, **p)
        ref = mp_eigenvalues(lat, q, p)
        err = true_errors(ds.eigenvalue.values, ref)
        bound = ds.error_bound.values
        assert np.all(err <= bound), (lat.name, q, p, err, bound)
        assert bound.max() <= 1e-12 * np.abs(ref).max()
        worst = max(worst, float(np.max(err / bound)))
    assert worst > 1e-3  # the bound is not wildly loose everywhere


def test_error_bound_grows_like_inverse_sqrt_toward_an_ep_and_stays_finite_at_it():
    lat = LIBRARY["triangular"]
    q = np.array([1.0, 0.5])
    rc = float(ob.exceptional._critical_at(lat, q, {"k": 1.0}, 1e7))
    deltas = np.logspace(-3, -7, 5)
    bounds = []
    for d in deltas:
        p = dict(k=1.0, ko=rc * (1 + d))
        ds = ob.spectrum(lat, q, **p)
        err = true_errors(ds.eigenvalue.values, mp_eigenvalues(lat, q, p))
        assert np.all(err <= ds.error_bound.values)
        bounds.append(ds.error_bound.values.max())
    slope = np.polyfit(np.log(deltas), np.log(bounds), 1)[0]
    assert abs(slope + 0.5) < 0.05  # κ ~ |λ1 - λ2|^-1 ~ δ^(-1/2)
    at = ob.spectrum(lat, q, k=1.0, ko=rc)  # at the EP itself: the square-root regime, finite
    err = true_errors(at.eigenvalue.values, mp_eigenvalues(lat, q, dict(k=1.0, ko=rc)))
    assert np.all(np.isfinite(at.error_bound.values)) and np.all(err <= at.error_bound.values)
    assert at.error_bound.values.max() < 1e-6 * np.abs(at.eigenvalue.values).max()  # ~sqrt(ε)


def test_error_bound_at_an_ep_of_the_generic_lattice():
    eps = ob.find_exceptional_points(RECT, ("qx", "qy"), **RECT_P)
    assert len(eps.ep) > 0
    q = np.array([float(eps.qx[0]), float(eps.qy[0])])
    ds = ob.spectrum(RECT, q, **RECT_P)
    err = true_errors(ds.eigenvalue.values, mp_eigenvalues(RECT, q, RECT_P))
    assert np.all(err <= ds.error_bound.values)


@pytest.mark.parametrize("qmag", [1e-3, 1e-5, 1e-8])
def test_kagome_three_slow_branches_to_1e_10(qmag):
    # D(0) of kagome has a 3-dimensional kernel (two translations and the twist): all three
    # slow branches are refined, not only the acoustic pair
    lat = LIBRARY["kagome"]
    p = dict(k=1.0, ko=0.3)
    q = qmag * np.array([0.6, 0.8])
    lam = ob.spectrum(lat, q, **p).eigenvalue.values
    ref = mp_eigenvalues(lat, q, p, dps=60)
    slow = sorted(lam, key=abs)[:3]
    slow_ref = sorted(ref, key=abs)[:3]
    for x in slow:
        assert min(abs(x - r) for r in slow_ref) <= 1e-10 * abs(x)
    assert all(x.real > 0 for x in slow)  # no fake instability (it used to be noise, even negative)


def test_kagome_slow_eigenvectors_satisfy_the_eigen_relation():
    lat = LIBRARY["kagome"]
    p = dict(k=1.0, ko=0.3)
    q = 1e-6 * np.array([0.6, 0.8])
    ds = ob.spectrum(lat, q, vectors=True, **p)
    D = reference_dynamical_matrix(lat, q, **p)
    lam, V = ds.eigenvalue.values, ds.right.values
    for b in np.argsort(np.abs(lam))[:3]:
        # relative to the eigenvalue itself: the vectors of the O(q²) modes are right to that scale
        assert np.linalg.norm(D @ V[:, b] - lam[b] * V[:, b]) <= 1e-6 * abs(lam[b]) + 1e-14


def test_unrefinable_slow_modes_are_reported_by_their_bound():
    # kagome with k = 0: the zero eigenvalue of D(0) is defective (a Jordan block: two slow
    # branches go like q, not q²), so the slow subspace cannot be refined. The plain values
    # are then inaccurate relative to themselves, and error_bound says so.
    lat = LIBRARY["kagome"]
    p = dict(k=0.0, ko=1.0)
    q = 1e-8 * np.array([0.6, 0.8])
    ds = ob.spectrum(lat, q, **p)
    err = true_errors(ds.eigenvalue.values, mp_eigenvalues(lat, q, p))
    assert np.all(err <= ds.error_bound.values)
    slow = np.argsort(np.abs(ds.eigenvalue.values))[:4]
    assert np.max(ds.error_bound.values[slow] / np.abs(ds.eigenvalue.values[slow])) > 1e-3


def test_condition_number_closed_form_2x2_against_eigenvectors():
    rng = np.random.default_rng(3)
    M = rng.normal(size=(50, 2, 2)) + 1j * rng.normal(size=(50, 2, 2))
    kappa, _ = accuracy.condition_2x2(M)
    lam, V = np.linalg.eig(M)
    W = np.linalg.inv(V)
    direct = np.linalg.norm(V, axis=-2) * np.linalg.norm(W, axis=-1)
    np.testing.assert_allclose(direct, np.stack([kappa, kappa], -1), rtol=1e-10)


def test_error_bound_dims_on_bands_and_sweeps():
    b = ob.bands(LIBRARY["honeycomb"], "GMKG", 20, k1=1.0, k2=0.3, ko1=[0.1, 0.3], ko2=0.0)
    assert b.error_bound.dims == b.eigenvalue.dims
    assert np.all(b.error_bound.values >= 0) and np.all(np.isfinite(b.error_bound.values))
    assert "error_bound" not in ob.spectrum(LIBRARY["triangular"], [0.1, 0.2], error_bound=False, k=1, ko=0)


def _bond_loop_blocks(lattice, q, params, basis):
    """T, C, R, O by the plain loop over bonds of the module docstring, one bond per step (the
    form accuracy._slow_blocks had before its per-bond products were batched)."""
    z, N, X, Xinv = basis
    m = lattice.dim
    tails, heads, d, _, _ = accuracy.bond_arrays(lattice)
    K, _, _ = accuracy._stiffness(lattice, params, q.shape[0])
    half = 0.5 * (q[:, 0, None] * d[:, 0] + q[:, 1, None] * d[:, 1])
    sin_h, cos_h = _slow._scalar(math.sin, half), _slow._scalar(math.cos, half)
    e_h = cos_h + 1j * sin_h
    e, s = e_h * e_h, 2j * sin_h * e_h
    Lh, Zc, Y = Xinv[:z].conj().T, Xinv[z:].conj().T, X[:, z:]
    T = np.zeros((len(q), z, z), complex)
    C = np.zeros((len(q), z, m - z), complex)
    R = np.zeros((len(q), m - z, z), complex)
    O = np.zeros((len(q), m - z, m - z), complex)
    for b, (t, h) in enumerate(zip(tails, heads)):
        KN = K[:, b] @ N[2 * h:2 * h + 2]
        LhT = Lh[2 * h:2 * h + 2].conj().T
        PY = e[:, b, None, None] * Y[2 * h:2 * h + 2] - Y[2 * t:2 * t + 2]
        PZ = np.conj(np.swapaxes(e[:, b, None, None] * Zc[2 * h:2 * h + 2] - Zc[2 * t:2 * t + 2], -1, -2))
        T += (np.abs(s[:, b]) ** 2)[:, None, None] * (LhT @ KN)
        C += s[:, b].conj()[:, None, None] * (LhT @ (K[:, b] @ PY))
        R += s[:, b][:, None, None] * (PZ @ KN)
        O += PZ @ (K[:, b] @ PY)
    return T, C, R, O


@pytest.mark.parametrize("name", ["honeycomb", "kagome", "honeycomb-nn", "rect"])
def test_batched_slow_blocks_equal_the_bond_loop(name):
    # the per-bond products are the same matmuls, and the sum over bonds runs in the same
    # order from the same zeros, so the batched form must agree bit for bit (not just to
    # round-off: refined eigenvalues must not change when the code is reorganised)
    lat = RECT if name == "rect" else LIBRARY[name]
    p = RECT_P if name == "rect" else random_params(lat, np.random.default_rng(5), scale=2.0)
    basis = _slow._kernel(lat, tuple(float(p[n]) for n in lat.parameters))
    assert basis is not None
    rng = np.random.default_rng(47)
    r = 10.0 ** rng.uniform(-9, -1, 60)
    q = np.concatenate([r[:, None] * rng.standard_normal((60, 2)), [[0.0, 0.0]]])
    pf = {n: np.full(len(q), float(v)) for n, v in p.items()}
    got = _slow._slow_blocks(lat, q, pf, basis)
    for a, b in zip(got, _bond_loop_blocks(lat, q, pf, basis)):
        np.testing.assert_array_equal(a, b)
    for i in (0, 17, 60):  # and each point alone gives its numbers in the batch
        one = _slow._slow_blocks(lat, q[i:i + 1], {n: v[i:i + 1] for n, v in pf.items()}, basis)
        for a, b in zip(one, got):
            np.testing.assert_array_equal(a[0], b[i])


@pytest.mark.parametrize("fast", [True, False])
def test_all_constants_zero_give_zeros_and_a_finite_bound(fast):
    # D = 0: every eigenvalue exactly 0, D normal (κ = 1, not Smith's 0/0), so the bound is
    # finite (0 here: η = 0); pytest turns the former "invalid value" warning into an error
    hc = LIBRARY["honeycomb"]
    q = np.array([[0.3, 0.2], [0.0, 0.0], [-2.0, 1.0]])
    ds = ob.spectrum(hc, q, k1=0, k2=0, ko1=0, ko2=0, fast=fast)
    np.testing.assert_array_equal(ds.eigenvalue.values, 0)
    assert np.all(np.isfinite(ds.error_bound.values))
    assert np.all(ds.error_bound.values >= 0)


@pytest.mark.parametrize("name", ["triangular", "honeycomb"])
@pytest.mark.parametrize("scale", [1e3, 1e5, 1e8])
def test_bound_covers_the_phase_rounding_at_large_q_on_every_route(name, scale):
    # the phase argument q·d is rounded (~eps|q·d| absolute), which dominates the error at
    # large |q|: every route's bound (one-site closed form, fused real form, general numpy)
    # covers the 40-digit error at the same float q
    lat = LIBRARY[name]
    p = {n: 1.0 for n in lat.parameters}
    q = np.array([[scale, 0.3 * scale], [-0.7 * scale, 0.2 * scale]])
    for fast in (True, False):
        ds = ob.spectrum(lat, q, fast=fast, **p)
        for i, qi in enumerate(q):
            err = true_errors(ds.eigenvalue.values[i], mp_eigenvalues(lat, qi, p))
            assert np.all(err <= ds.error_bound.values[i]), (fast, qi, err, ds.error_bound.values[i])


@pytest.mark.parametrize("name", ["triangular", "honeycomb"])
def test_huge_q_routes_agree_within_finite_bounds(name):
    # |q| = 1e300: the phase arguments are known only to ~eps|q·d|, so the bound is huge but
    # finite (no overflow warning: pytest makes it an error), and the fused and general
    # routes (which round q·d differently) agree within the sum of their bounds
    lat = LIBRARY[name]
    p = {n: 1.0 for n in lat.parameters}
    q = np.array([[1e300, 1e300], [-3e299, 7e299]])
    a, b = ob.spectrum(lat, q, **p), ob.spectrum(lat, q, fast=False, **p)
    for ds in (a, b):
        assert np.all(np.isfinite(ds.error_bound.values))
    assert np.all(np.abs(a.eigenvalue.values - b.eigenvalue.values) <= a.error_bound.values + b.error_bound.values)
