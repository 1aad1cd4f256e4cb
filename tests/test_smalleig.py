"""The compiled small real eigensolver against 40-digit mpmath, LAPACK's condition numbers,
exact structure (triangular, zero blocks, Jordan blocks) and exact scaling identities.

Tolerances: a backward-stable solver returns the eigenvalues of A + E with
||E||_F <= c n eps ||A||_F, so |error_i| <= kappa_i ||E|| to first order; c = 4 is the
constant the package's own error bound uses (oddbands.accuracy, eta = 4 m eps ||D||).
At a defective pair the error is O(sqrt(eta ||A||)) instead.
"""
import multiprocessing

import mpmath
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

import oddbands as ob
from oddbands import _smalleig as se
from oddbands import fast
from oddbands.accuracy import error_bound

pytestmark = pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed")

EPS = np.finfo(float).eps
HC_PARAMS = {"k1": 1.0, "k2": 0.3, "ko1": 0.3, "ko2": 0.09}


def mp_eigvals(A, dps=40):
    """Eigenvalues of the float matrix A (exactly as stored) to ``dps`` digits."""
    with mpmath.workdps(dps):
        M = mpmath.matrix([[mpmath.mpf(float(x)) for x in row] for row in A])
        return np.array([complex(e) for e in mpmath.eig(M, left=False, right=False)])


def matched_error(lam, ref):
    """|lam_i - ref_{π(i)}| for the pairing π minimising the total distance."""
    cost = np.abs(lam[:, None] - ref[None, :])
    r, c = linear_sum_assignment(cost)
    out = np.empty(len(lam))
    out[r] = cost[r, c]
    return out


def lapack_kappa(A):
    """κ_i = ||x_i|| ||y_i|| / |y_i^H x_i| from LAPACK's right vectors and their inverse."""
    ev, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    return ev, np.linalg.norm(V, axis=-2) * np.linalg.norm(W, axis=-1)


def honeycomb_real(q, **params):
    """The package's real form D_r(q) of the honeycomb (read-only use of oddbands.fast)."""
    q = np.atleast_2d(np.asarray(q, float))
    p = {**HC_PARAMS, **params}
    return fast.real_matrices(ob.honeycomb(), q, {k: np.full(len(q), float(v)) for k, v in p.items()})


def assert_within_backward_bound(A, lam):
    """Each eigenvalue within kappa_i * 4 n eps ||A||_F of the 40-digit one (kappa: LAPACK)."""
    n = A.shape[-1]
    eta = 4 * n * EPS * np.linalg.norm(A)
    ev, kap = lapack_kappa(A)
    ref = mp_eigvals(A)
    err = matched_error(lam, ref)
    kappa = kap[linear_sum_assignment(np.abs(ref[:, None] - ev[None, :]))[1]]  # κ in ref order
    kappa_of_lam = kappa[linear_sum_assignment(np.abs(lam[:, None] - ref[None, :]))[1]]
    assert np.all(err <= kappa_of_lam * eta), (err, kappa_of_lam * eta)
    return err, ref


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_random_matrices_against_mpmath(n):
    rng = np.random.default_rng(100 + n)
    A = rng.standard_normal((12, n, n)) * np.exp(rng.uniform(-3, 3, (12, 1, 1)))
    lam, fallbacks = se.eigvals_real_batch(A, return_fallbacks=True)
    assert fallbacks == 0 and lam.shape == (12, n) and lam.dtype == np.complex128
    worst = 0.0
    for a, l in zip(A, lam):
        err, ref = assert_within_backward_bound(a, l)
        worst = max(worst, err.max() / np.abs(ref).max())
        lapack_err = matched_error(np.linalg.eigvals(a), ref)
        # as accurate as LAPACK on the same matrix, up to the rounding noise of either
        assert err.max() <= 10 * lapack_err.max() + 8 * n * EPS * np.linalg.norm(a)
    assert worst < 1e-14


def test_honeycomb_real_form_at_random_q():
    rng = np.random.default_rng(7)
    q = rng.uniform(-6, 6, (30, 2))
    A = honeycomb_real(q)
    lam = se.eigvals_real_batch(A)
    for a, l in zip(A, lam):
        err, ref = assert_within_backward_bound(a, l)
        assert err.max() <= 1e-14 * np.abs(ref).max()


@pytest.mark.parametrize("qabs", [1e-6, 1e-7, 1e-8])
def test_near_gamma_tiny_eigenvalues_next_to_order_one(qabs):
    rng = np.random.default_rng(int(-np.log10(qabs)))
    angle = rng.uniform(0, 2 * np.pi, 8)
    q = qabs * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    A = honeycomb_real(q)
    lam = se.eigvals_real_batch(A)
    for a, l in zip(A, lam):
        ref = mp_eigvals(a)
        assert np.sort(np.abs(ref))[1] < 10 * qabs ** 2  # two acoustic eigenvalues ~ |q|²
        # error of every eigenvalue relative to the matrix norm (the small ones are not
        # determined better than that by the stored matrix; the package refines them)
        assert matched_error(l, ref).max() <= 1e-14 * np.linalg.norm(a, 2)


def _exceptional_ko1(q, lo=0.0, hi=8.0):
    """ko1 (ko2 = 0.3 ko1) where a real pair of D_r(q) meets and turns complex: bisection on
    whether LAPACK's eigenvalues are all real (independent of the solver under test)."""
    def complex_pair(x):
        return bool(np.any(np.linalg.eigvals(honeycomb_real(q, ko1=x, ko2=0.3 * x)[0]).imag != 0))
    assert not complex_pair(lo) and complex_pair(hi)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if complex_pair(mid) else (mid, hi)
    return lo


def test_near_an_exceptional_point_within_the_package_bound():
    lat = ob.honeycomb()
    q = np.array([[1.3, 0.4]])
    x = _exceptional_ko1(q)
    p = {**HC_PARAMS, "ko1": x, "ko2": 0.3 * x}
    A = honeycomb_real(q, ko1=x, ko2=0.3 * x)[0]
    lam = se.eigvals_real_batch(A)
    ref = mp_eigvals(A, dps=60)
    err = matched_error(lam, ref)
    bound = error_bound(lat, q, {k: np.array([v]) for k, v in p.items()}, lam[None])[0]
    assert np.all(err <= bound), (err, bound)
    # the pair is nearly defective: its error is sqrt-sized, like LAPACK's on the same matrix
    lapack = matched_error(np.linalg.eigvals(A), ref)
    assert err.max() <= 100 * lapack.max() + 1e-14 * np.abs(ref).max()
    _, kappa = se.eig_real_batch_with_bound(A)
    assert kappa.max() > 1e4  # the coalescing pair is ill-conditioned


@pytest.mark.parametrize("n", [2, 4, 6])
def test_defective_pair_within_the_square_root_bound(n):
    """A = Q (J ⊕ diag) Q^T, J a 2x2 Jordan block: the stored matrix is eps away from
    defective, so the pair splits by up to ~sqrt(eta ||A||), not more."""
    rng = np.random.default_rng(n)
    for _ in range(5):
        J = np.diag(np.concatenate([[0.7, 0.7], rng.uniform(-2, 2, n - 2)]))
        J[0, 1] = 1.0
        Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
        A = Q @ J @ Q.T
        lam = se.eigvals_real_batch(A)
        ref = mp_eigvals(A, dps=60)
        eta = 4 * n * EPS * np.linalg.norm(A)
        err = matched_error(lam, ref)
        assert err.max() <= 4 * np.sqrt(eta * (np.linalg.norm(A) + eta))
        assert np.sort(np.abs(lam - 0.7))[1] <= 4 * np.sqrt(eta * np.linalg.norm(A))


def test_zero_blocks_and_zero_matrices():
    rng = np.random.default_rng(3)
    B, C = rng.standard_normal((2, 2)), rng.standard_normal((3, 3))
    cases = [np.zeros((4, 4)), np.block([[B, np.zeros((2, 3))], [np.zeros((3, 2)), C]]),
             np.block([[np.zeros((2, 2)), B], [np.zeros((2, 2)), np.zeros((2, 2))]]),
             np.diag([1.0, 0.0, 0.0, -2.0]), np.eye(5)[[1, 2, 3, 4, 0]]]  # a cyclic shift
    for a in cases:
        lam = se.eigvals_real_batch(a[None])[0]
        assert np.all(np.isfinite(lam))
        assert matched_error(lam, mp_eigvals(a)).max() <= 8 * EPS * max(np.linalg.norm(a), 1.0)
    assert np.all(se.eigvals_real_batch(np.zeros((3, 4, 4))) == 0)


def test_triangular_matrices_give_their_diagonal_exactly():
    rng = np.random.default_rng(4)
    for n in (2, 3, 5, 8):
        T = np.triu(rng.standard_normal((n, n)))
        lam = se.eigvals_real_batch(T)
        assert np.all(lam.imag == 0) and sorted(lam.real) == sorted(np.diag(T))
    # quasi-triangular: a 2x2 rotation block on the diagonal gives the exact pair 2 ± 3i
    T = np.triu(rng.standard_normal((4, 4)))
    T[1:3, 1:3] = [[2.0, 3.0], [-3.0, 2.0]]
    lam = se.eigvals_real_batch(T)
    assert {2 + 3j, 2 - 3j} <= set(lam.tolist())


def test_scaling_by_powers_of_two_is_exact():
    rng = np.random.default_rng(5)
    A = np.concatenate([rng.standard_normal((50, 4, 4)), honeycomb_real(rng.uniform(-4, 4, (50, 2)))])
    lam = se.eigvals_real_batch(A)
    for k in (-900, -40, -1, 3, 700):
        assert np.array_equal(se.eigvals_real_batch(A * 2.0 ** k), lam * 2.0 ** k)


def test_conjugate_pairs_are_exact_and_parallel_matches_serial():
    rng = np.random.default_rng(6)
    A = np.concatenate([rng.standard_normal((2000, 4, 4)), honeycomb_real(rng.uniform(-6, 6, (2000, 2)))])
    lam = se.eigvals_real_batch(A, parallel=False)
    assert np.array_equal(se.eigvals_real_batch(A, parallel=True), lam)
    s = np.sort_complex(lam)
    assert np.array_equal(s, np.sort_complex(np.conj(lam)))  # the multiset is closed under conj
    assert np.any(lam.imag != 0) and np.all(lam.imag[np.abs(lam.imag) < 1e-300] == 0)


def test_batch_shapes_and_integer_input():
    A = np.arange(2 * 3 * 9, dtype=np.int64).reshape(2, 3, 3, 3) % 7
    lam = se.eigvals_real_batch(A)
    assert lam.shape == (2, 3, 3)
    np.testing.assert_allclose(np.sort_complex(lam[1, 2]), np.sort_complex(np.linalg.eigvals(A[1, 2].astype(float))),
                               atol=1e-13)
    assert se.eigvals_real_batch(np.zeros((0, 4, 4))).shape == (0, 4)


@pytest.mark.parametrize("bad, match", [
    (np.array([[[1.0, np.nan], [0.0, 1.0]]]), "non-finite"),
    (np.array([[[1.0, 0.0], [np.inf, 1.0]]]), "non-finite"),
    (np.zeros((3, 4, 4), complex), "real"),
    (np.zeros((3, 4, 5)), "square"),
    (np.zeros((3, 9, 9)), "outside"),
])
def test_bad_input_is_a_clear_error(bad, match):
    with pytest.raises(ValueError, match=match):
        se.eigvals_real_batch(bad)


def test_fallback_to_lapack_is_counted(monkeypatch):
    """A matrix the iteration gives up on is solved by LAPACK and counted (the kernel is
    stubbed to report failure on every other matrix)."""
    kernels = dict(se._compiled())

    def failing(A, out, status):
        out[:] = np.nan
        status[::2] = 1
        status[1::2] = 0
        out[1::2] = np.linalg.eigvals(A[1::2])

    kernels["eig_serial"] = kernels["eig_parallel"] = failing
    monkeypatch.setattr(se, "_KERNELS", kernels)
    A = np.random.default_rng(8).standard_normal((5, 3, 3))
    before = se.fallback_count()
    lam, fallbacks = se.eigvals_real_batch(A, return_fallbacks=True)
    assert fallbacks == 3 and se.fallback_count() == before + 3
    np.testing.assert_array_equal(lam[::2], np.linalg.eigvals(A[::2]))


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_condition_numbers_against_lapack_vectors(n):
    rng = np.random.default_rng(20 + n)
    A = rng.standard_normal((40, n, n))
    lam, kappa = se.eig_real_batch_with_bound(A)
    for a, l, k in zip(A, lam, kappa):
        ev, kap = lapack_kappa(a)
        gaps = np.where(np.eye(n, dtype=bool), np.inf, np.abs(ev[:, None] - ev[None, :]))
        if gaps.min() < 1e-3:
            continue  # κ of a near-multiple eigenvalue is itself ill-determined
        pair = linear_sum_assignment(np.abs(l[:, None] - ev[None, :]))[1]
        np.testing.assert_allclose(k, kap[pair], rtol=1e-8)
    assert np.all(kappa >= 1 - 1e-12)


def test_condition_numbers_of_the_honeycomb_and_normal_matrices():
    rng = np.random.default_rng(9)
    A = honeycomb_real(rng.uniform(-6, 6, (40, 2)))
    lam, kappa = se.eig_real_batch_with_bound(A)
    for a, l, k in zip(A, lam, kappa):
        ev, kap = lapack_kappa(a)
        np.testing.assert_allclose(k, kap[linear_sum_assignment(np.abs(l[:, None] - ev[None, :]))[1]], rtol=1e-6)
    # normal matrices (symmetric, rotations) have κ = 1
    S = rng.standard_normal((10, 4, 4))
    S = S + np.swapaxes(S, -1, -2)
    R = np.linalg.qr(rng.standard_normal((10, 5, 5)))[0]
    for M in (S, R):
        np.testing.assert_allclose(se.eig_real_batch_with_bound(M)[1], 1.0, rtol=1e-10)


def test_condition_numbers_are_at_least_one_where_the_adjugate_vanishes():
    # λ - A of rank n - 2 (a double eigenvalue 0 of a symmetric A, given as the rounding-level
    # cluster 0, 1e-20): the adjugate is exactly 0 but the gap product is not, so adj/den = 0;
    # a condition number is >= 1 (a normal A: exactly 1), never 0 (an error bound of 0)
    A = np.array([np.diag([0.0, 0.0, 3.0]), np.diag([2.0, 2.0, -1.0])])
    lam = np.array([[0.0, 1e-20, 3.0], [2.0, 2.0 + 4e-16, -1.0]], complex)
    kappa = se.condition_batch(A, lam)
    assert np.all(kappa >= 1.0), kappa
    np.testing.assert_array_equal(kappa[:, 2], 1.0)  # the simple eigenvalue of a normal matrix


def _child_solve(A):
    return se.eigvals_real_batch(A)


def test_runs_in_a_forked_child_after_the_parallel_kernel():
    A = np.random.default_rng(10).standard_normal((fast.PARALLEL_MIN + 10, 4, 4))
    lam = se.eigvals_real_batch(A)  # parallel kernel, threads started
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(1) as pool:
        child = pool.apply_async(_child_solve, (A[:5000],)).get(timeout=120)
    np.testing.assert_array_equal(child, lam[:5000])


def test_concurrent_calls_from_a_thread_pool_agree():
    """The kernels release the GIL (a caller may run chunks in threads); each call has its
    own scratch, so concurrent chunks give the single call's result bit for bit."""
    from concurrent.futures import ThreadPoolExecutor

    A = np.random.default_rng(11).standard_normal((4000, 4, 4))
    whole = se.eigvals_real_batch(A, parallel=False)
    with ThreadPoolExecutor(2) as pool:
        parts = list(pool.map(lambda s: se.eigvals_real_batch(A[s:s + 500], parallel=False), range(0, 4000, 500)))
    np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_written_out_4x4_steps_are_the_loops_bit_for_bit():
    # oddbands._francis4 is generated from _hessenberg's and _sweep's loops: the same operations
    # in the same order, so the same bits (run here as plain Python, independent of numba)
    import importlib

    fr = importlib.import_module("oddbands._francis")
    fr4 = importlib.import_module("oddbands._francis4")
    py = {name: getattr(f, "py_func", f) for name, f in vars(fr).items() if callable(f)}
    hess, sweep, start = py["_hessenberg"], py["_sweep"], py["_start"]
    hess4, sweep4 = (getattr(f, "py_func", f) for f in (fr4._hessenberg4, fr4._sweep4))
    rng = np.random.default_rng(61)
    mats = list(honeycomb_real(rng.uniform(-5, 5, (40, 2)))) + list(rng.standard_normal((40, 4, 4)))
    mats += [np.triu(rng.standard_normal((4, 4)), -1), np.diag([1.0, 2.0, 3.0, 4.0])]
    starts = set()
    for n, a in enumerate(mats):
        h1, h2 = a.copy(), a.copy()
        hess(h1)
        hess4(h2)
        assert np.array_equal(h1, h2)
        if n % 3 == 0:  # a negligible h[1, 0]: the sweep starts at row m = 1
            h1[1, 0] = h2[1, 0] = 1e-20
        shifts = (rng.standard_normal(), 0.0, rng.standard_normal(), 0.0) if rng.random() < 0.5 else \
            (0.3, 0.7, 0.3, -0.7)
        for _ in range(2):  # two sweeps: the second often starts at m = 1
            m, v0, v1, v2 = start(h1, 0, 3, *shifts)
            starts.add(m)
            sweep(h1, 0, 3, m, v0, v1, v2)
            sweep4(h2, m, v0, v1, v2)
            assert np.array_equal(h1, h2)
    assert starts == {0, 1}
