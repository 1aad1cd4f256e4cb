"""The batched stable discriminant (``pair_discriminants``, the route of
``discriminant_values`` for n x n) against 50-digit eigenvalues and the per-matrix route."""
import mpmath
import numpy as np

from oddbands.exceptional import discriminant_values, pair_discriminant
from oddbands.exceptional.polynomial import pair_discriminants
from oddbands.figures_lattice import GENERIC_PARAMS, generic_two_site
from oddbands.numeric import numeric_dynamical_matrix

LAT = generic_two_site()
# charged EPs of the generic two-site lattice (find_exceptional_points, to ~1e-12): only
# seeds for hard points; that they are EPs is checked below from the 50-digit eigenvalues
EPS = [(-1.2064768469888825, 2.576331583868533), (-1.1218733531045362, -0.028023336039360913)]


def _points():
    rng = np.random.default_rng(11)
    pts = [rng.uniform(-np.pi, np.pi, 2) for _ in range(6)] + [np.zeros(2)]  # random, and Γ
    for ep in EPS:
        for d in (1e-3, 1e-6, 1e-9, 0.0):
            t = rng.uniform(0, 2 * np.pi)
            pts.append(np.array(ep) + d * np.array([np.cos(t), np.sin(t)]))
    return np.array(pts)


def _exact(M):
    """Π (λi - λj)² of the float matrix M from 50-digit eigenvalues, and the product of
    every factor but the closest pair's (the well-conditioned ones)."""
    with mpmath.workdps(50):
        ev = mpmath.eig(mpmath.matrix(M.tolist()), left=False, right=False)
        f = {(i, j): (ev[i] - ev[j]) ** 2 for i in range(len(ev)) for j in range(i + 1, len(ev))}
        full = mpmath.fprod(f.values())
        close = min(f, key=lambda ij: abs(f[ij]))
        rest = mpmath.fprod(v for ij, v in f.items() if ij != close)
    return complex(full), abs(complex(rest)), abs(complex(f[close]))


def test_batched_discriminant_is_round_off_from_50_digits_and_the_per_matrix_route():
    D = numeric_dynamical_matrix(LAT)(_points(), **GENERIC_PARAMS)
    new = pair_discriminants(D)
    old = np.array([pair_discriminant(M)["full"] for M in D])
    for M, a, b, k in zip(D, new, old, range(len(D))):
        exact, rest, close = _exact(M)
        # the pair's factor has absolute error O(ε‖D‖²) (the docstring's argument), the
        # others multiply it; the constant: products and the SVD/Schur of a 4x4, and the
        # per-matrix Schur route itself is measured at ≤ 30 here
        tol = 100 * np.finfo(float).eps * np.linalg.norm(M, 2) ** 2 * rest
        assert abs(a - exact) <= tol, (k, a, exact)
        assert abs(a - b) <= 2 * tol, (k, a, b)
    # the hard points are hard: at the seeds the pair's factor is ~1e-14 of ‖D‖², far
    # below where the eigenvalues themselves (errors ~ sqrt(ε)‖D‖) could give it
    for M in D[10::4]:
        assert _exact(M)[2] < 1e-12 * np.linalg.norm(M, 2) ** 2


def test_discriminant_values_keeps_the_grid_shape_and_matches_per_point():
    rng = np.random.default_rng(3)
    q = rng.uniform(-3, 3, (5, 7, 2))
    d = discriminant_values(LAT, q, **GENERIC_PARAMS)
    assert d.dims == ("q1", "q2") and d.shape == (5, 7)
    D = numeric_dynamical_matrix(LAT)(q, **GENERIC_PARAMS)
    per = np.array([[pair_discriminant(D[i, j])["full"] for j in range(7)] for i in range(5)])
    scale = np.finfo(float).eps * np.linalg.norm(D, 2, axis=(-2, -1)) ** 2 * np.abs(per)
    gap = np.array([[np.min(np.abs(np.subtract.outer(lam, lam)) + np.diag([np.inf] * 4)) for lam in row]
                    for row in np.linalg.eigvals(D)])
    # relative to the closest pair's factor: the others are exact in both routes
    assert np.all(np.abs(d.values - per) <= 200 * scale / gap ** 2)


def test_an_unseparated_pair_goes_through_the_per_matrix_route(monkeypatch):
    # a triple eigenvalue (no pair separated from the rest) falls back to pair_discriminant;
    # a diagonalisable double pair beside another (separated) does not; both agree with it
    import oddbands.exceptional.polynomial as poly

    J = np.diag([1.0, 1.0, 1.0, 2.0]) + np.diag([1e-3, 1e-3, 0.0], 1)
    E = np.diag([0.0, 0.0, 3.0, 3.0])
    D = np.array([J, E], complex)
    expected = [pair_discriminant(M)["full"] for M in D]
    calls = []
    monkeypatch.setattr(poly, "pair_discriminant", lambda M: calls.append(M) or pair_discriminant(M))
    assert np.array_equal(pair_discriminants(D), expected)
    assert len(calls) == 1 and np.array_equal(calls[0], J)


def test_the_sorted_schur_is_scipys_bitwise():
    from scipy import linalg

    from oddbands.exceptional.polynomial import _sorted_schur

    rng = np.random.default_rng(5)
    D = numeric_dynamical_matrix(LAT)(_points(), **GENERIC_PARAMS)
    mats = list(D) + [rng.normal(size=(m, m)) + 1j * rng.normal(size=(m, m)) for m in (3, 4, 6)]
    for a in mats:
        c = np.linalg.eigvals(a)[0]
        sel = lambda z: abs(z - c) <= 0.5  # noqa: E731
        T, Z, sdim = linalg.schur(a.astype(complex), output="complex", sort=sel)
        t, z, s = _sorted_schur(a.astype(complex), sel)
        assert s == sdim and np.array_equal(t, T) and np.array_equal(z, Z)


def test_one_point_matrices_are_the_array_routes_bitwise():
    # compiled_matrices at one q (numpy scalars) against the same compiled entries on 0-d
    # and length-1 arrays, the route it short-cuts
    from oddbands import library
    from oddbands.exceptional.polynomial import compiled_matrices

    rng = np.random.default_rng(9)
    cases = [(LAT, GENERIC_PARAMS), (library.honeycomb(), dict(k1=9.6, k2=0.4, ko1=2.0, ko2=-1 / 3)),
             (library.triangular(), dict(k=1.0, ko=0.4))]
    for lat, params in cases:
        raw, m = numeric_dynamical_matrix(lat)._func, lat.dim
        for q in rng.uniform(-4, 4, (200, 2)) * rng.choice([1e-8, 1.0, 1e3], (200, 1)):
            one = compiled_matrices(lat, q, params)
            zero_d = raw(np.asarray(q[0]), np.asarray(q[1]), *(np.asarray(params[p]) for p in lat.parameters))
            ref = np.empty((m, m), complex)
            for k, e in enumerate(zero_d):
                ref[k // m, k % m] = e
            assert one.shape == (m, m) and np.array_equal(one, ref)
            assert np.array_equal(one, compiled_matrices(lat, q[None], params)[0])
