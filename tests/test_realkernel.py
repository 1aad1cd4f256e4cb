"""The fused real-form kernel (oddbands._realkernel) against the route it replaces (lambdified
D_r, the compiled solver, accuracy.error_bound and the near-Γ refinement, run here step by
step), against 40-digit mpmath, and against its own invariants (band order, batch size).

Tolerances: both routes are backward-stable solves of D_r evaluated two ways, so each
eigenvalue is within its error bound of the exact one, and the two routes agree to the sum
of their bounds; the issue's floor is an error <= 1e-14 max|λ| against mpmath away from an
EP, and the bound must cover the true error everywhere (at an EP the error is sqrt-sized).
"""
import numpy as np
import pytest
from helpers import LIBRARY, assert_key_follows_edit, random_params
from test_accuracy import RECT, RECT_P, mp_eigenvalues, true_errors

import oddbands as ob
from oddbands import _flagged, _nearkernel, _realkernel, _slow, _smalleig, accuracy, conventions, fast, spectra
from oddbands.bz import reciprocal_vectors
from oddbands.evaluator import evaluator
from oddbands.numeric import numeric_dynamical_matrix

pytestmark = pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed")

HC = LIBRARY["honeycomb"]
HC_P = {"k1": 1.0, "k2": 0.3, "ko1": 0.3, "ko2": 0.09}
KAG = LIBRARY["kagome"]
KAG_P = random_params(KAG, np.random.default_rng(17), scale=2.0)


def existing_route(lat, q, p):
    """λ (sorted) and bound by the unfused route: lambdified D_r, eigvals_real_batch, refinement
    and accuracy.error_bound (the reference the kernel is tested against)."""
    from oddbands._smalleig import eigvals_real_batch

    pf = {n: np.full(len(q), float(v)) for n, v in p.items()}
    raw = eigvals_real_batch(evaluator(lat).real_matrices(q, pf))
    accuracy.refine_slow(lat, q, pf, raw, None, "cell")
    lam = spectra._finish(raw)
    return lam, accuracy.error_bound(lat, q, pf, lam)


def hard_points(rng, n_random=12, n_gamma=10):
    """Random q, and q near Γ with |q| log-uniform in 1e-8..1e-2 (random directions)."""
    angle = rng.uniform(0, 2 * np.pi, n_gamma)
    r = 10.0 ** rng.uniform(-8, -2, n_gamma)
    near = r[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    return np.concatenate([rng.uniform(-5, 5, (n_random, 2)), near])


@pytest.mark.parametrize("lat, p", [(HC, HC_P), (KAG, KAG_P)], ids=["honeycomb", "kagome"])
def test_fused_against_the_existing_route_and_mpmath(lat, p):
    assert spectra._fused(lat, True)
    q = hard_points(np.random.default_rng(23))
    ds = ob.spectrum(lat, q, **p)
    lam, bnd = ds.eigenvalue.values, ds.error_bound.values
    lam_ref, bnd_ref = existing_route(lat, q, p)
    assert np.all(np.abs(lam - lam_ref) <= bnd + bnd_ref)
    for i, qi in enumerate(q):
        ref = mp_eigenvalues(lat, qi, p)
        err = true_errors(lam[i], ref)
        assert np.all(err <= bnd[i]), (qi, err, bnd[i])
        assert err.max() <= 1e-14 * np.abs(ref).max(), (qi, err)
        # not vacuous (kagome has points where every route bounds a pair at ~1.6e-12 max|λ|)
        assert bnd[i].max() <= 1e-11 * np.abs(ref).max()
        small = np.abs(ref) < 1e-3 * np.abs(ref).max()  # the refined slow branches near Γ
        if small.any() and np.hypot(*qi) < 1e-2:
            rel = np.array([np.min(np.abs(lam[i] - x)) / abs(x) for x in ref[small] if x != 0])
            assert np.all(rel <= 1e-10), (qi, rel)
    # ω from the same pass: exactly the multiplies of conventions.omega_into; γ = 3 as well
    # (γ = 1 cannot tell λ/γ from λγ), and against -iλ/γ written out (one rounding apart)
    np.testing.assert_array_equal(ds.omega.values, conventions.omega_into(lam, 1.0))
    ds3 = ob.spectrum(lat, q, gamma=3.0, **p)
    np.testing.assert_array_equal(ds3.eigenvalue.values, lam)
    np.testing.assert_array_equal(ds3.omega.values, conventions.omega_into(lam, 3.0))
    np.testing.assert_allclose(ds3.omega.values, -1j * lam / 3.0, rtol=4e-16, atol=0)


def _ep_ko1(q, lo=0.0, hi=8.0):
    """ko1 (ko2 = 0.3 ko1) where a real pair of the honeycomb D(q) meets and turns complex:
    bisection on whether LAPACK's eigenvalues of the complex D are all real."""
    D = numeric_dynamical_matrix(HC)

    def complex_pair(x):
        lam = np.linalg.eigvals(D(q, **{**HC_P, "ko1": x, "ko2": 0.3 * x}))
        return bool(np.any(np.abs(lam.imag) > 1e-6))

    assert not complex_pair(lo) and complex_pair(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if complex_pair(mid) else (mid, hi)
    return lo


def test_near_an_exceptional_point_within_the_bound():
    q = np.array([1.3, 0.4])
    x = _ep_ko1(q)
    for ko1 in (x, x * (1 + 1e-8), x * (1 - 1e-6), x * (1 + 1e-3)):
        p = {**HC_P, "ko1": ko1, "ko2": 0.3 * ko1}
        ds = ob.spectrum(HC, q[None], **p)
        lam, bnd = ds.eigenvalue.values[0], ds.error_bound.values[0]
        ref = mp_eigenvalues(HC, q, p, dps=60)
        err = true_errors(lam, ref)
        assert np.all(err <= bnd), (ko1, err, bnd)
        lam_ref, bnd_ref = existing_route(HC, q[None], p)
        assert np.all(np.abs(lam - lam_ref[0]) <= bnd + bnd_ref[0])
        general = ob.spectrum(HC, q[None], fast=False, **p)  # the complex LAPACK route
        assert np.all(true_errors(general.eigenvalue.values[0], ref) <= general.error_bound.values[0])


def test_without_inversion_the_general_route_meets_its_bound():
    # no inversion: D_r is not real, the kernel does not apply (complex characteristic polynomial)
    assert evaluator(RECT).path == "general" and not spectra._fused(RECT, True)
    q = hard_points(np.random.default_rng(29), n_random=6, n_gamma=6)
    ds = ob.spectrum(RECT, q, **RECT_P)
    for i, qi in enumerate(q):
        ref = mp_eigenvalues(RECT, qi, RECT_P)
        err = true_errors(ds.eigenvalue.values[i], ref)
        assert np.all(err <= ds.error_bound.values[i])
        assert err.max() <= 1e-14 * np.abs(ref).max()


def test_flagged_points_take_the_existing_bound_and_the_rest_smiths(monkeypatch):
    monkeypatch.setattr(_flagged, "COMPILED", False)  # the numpy reference of the flagged points
    rng = np.random.default_rng(31)
    q = hard_points(rng, n_random=200, n_gamma=20)
    ev = evaluator(HC)
    lam, bnd, _, flag = ev.eigenvalues_real(q, {n: np.float64(v) for n, v in HC_P.items()},
                                            slow_rtol=accuracy.SLOW_RTOL, kappa_cheap=accuracy.KAPPA_CHEAP)
    assert np.all(flag[-20:] & _realkernel.SLOW)  # every point near Γ is refined
    assert not np.any(flag & (_realkernel.FAILED | _realkernel.NONFINITE))
    ds = ob.spectrum(HC, q, **HC_P)
    pf = {n: np.full(len(q), v) for n, v in HC_P.items()}
    flagged = np.flatnonzero(flag)
    np.testing.assert_array_equal(ds.error_bound.values[flagged],
                                  accuracy.error_bound(HC, q[flagged], {n: v[flagged] for n, v in pf.items()},
                                                       ds.eigenvalue.values[flagged]))
    rest = np.flatnonzero(flag == 0)
    # the same Smith bound from ‖D_r‖_F (S unitary) instead of ‖D‖_F: equal up to rounding
    unfused = accuracy.error_bound(HC, q[rest], {n: v[rest] for n, v in pf.items()}, ds.eigenvalue.values[rest])
    np.testing.assert_allclose(ds.error_bound.values[rest], unfused, rtol=1e-6)
    np.testing.assert_array_equal(ds.eigenvalue.values[rest], lam[rest])


def _two_pass_route(lat, q, p, accurate_gamma=True, bound=True):
    """The flagged-point work as it was before the shared pass: refine_slow on the SLOW|FAILED
    points, then error_bound on the HARD|FAILED|SLOW points, each building its own groups,
    bases and slow blocks (the reference of oddbands._flagged.refine_and_bound)."""
    from oddbands._realkernel import FAILED, HARD, SLOW

    ev = evaluator(lat)
    pf = {n: np.full(len(q), float(v)) for n, v in p.items()}
    lam, bnd, _, flag = ev.eigenvalues_real(q, pf, bound=bound, slow_rtol=accuracy.SLOW_RTOL,
                                            kappa_cheap=accuracy.KAPPA_CHEAP)
    redo = np.flatnonzero(flag & FAILED)
    if redo.size:
        lam[redo] = spectra._finish(np.linalg.eigvals(ev.real_matrices(q[redo], {n: v[redo] for n, v in pf.items()})))
    slow = np.flatnonzero(flag & (SLOW | FAILED))
    if accurate_gamma and slow.size:
        raw = lam[slow]
        accuracy.refine_slow(lat, q[slow], {n: v[slow] for n, v in pf.items()}, raw, None, "cell")
        lam[slow] = spectra._finish(raw)
    rows = np.flatnonzero(flag & (HARD | FAILED | SLOW))
    if bound and rows.size:
        bnd[rows] = accuracy.error_bound(lat, q[rows], {n: v[rows] for n, v in pf.items()}, lam[rows])
    return lam, bnd, flag


@pytest.mark.parametrize("lat, p", [(HC, HC_P), (KAG, KAG_P)], ids=["honeycomb", "kagome"])
@pytest.mark.parametrize("accurate_gamma", [True, False])
def test_shared_slow_blocks_equal_the_two_pass_route_bit_for_bit(monkeypatch, lat, p, accurate_gamma):
    # each point's blocks, fixed point and bound depend on that point only, so computing the
    # blocks once for refinement and bound must not change a single bit (the numpy reference;
    # the compiled near-Γ route is tied to it in test_compiled_near_gamma_route_*)
    monkeypatch.setattr(_flagged, "COMPILED", False)
    rng = np.random.default_rng(43)
    q = np.concatenate([hard_points(rng, n_random=40, n_gamma=30), [[0.0, 0.0]],
                        ob.bz_path(lat, "GMKG", 100).values])
    ds = ob.spectrum(lat, q, accurate_gamma=accurate_gamma, **p)
    lam, bnd, flag = _two_pass_route(lat, q, p, accurate_gamma=accurate_gamma)
    assert np.count_nonzero(flag & _realkernel.SLOW) >= 30 and np.count_nonzero(flag & _realkernel.HARD)
    np.testing.assert_array_equal(ds.eigenvalue.values, lam)
    np.testing.assert_array_equal(ds.error_bound.values, bnd)
    np.testing.assert_array_equal(ds.omega.values, conventions.omega_into(lam, 1.0))
    no_bound = ob.spectrum(lat, q, accurate_gamma=accurate_gamma, error_bound=False, **p)
    np.testing.assert_array_equal(no_bound.eigenvalue.values, lam)


def test_kernel_band_order_is_conventions_sort_order():
    _realkernel.compiled_point()
    compiled = _realkernel._sort_row
    rng = np.random.default_rng(37)
    rows = rng.standard_normal((400, 4)) + 1j * rng.standard_normal((400, 4))
    rows[:100, 1] = rows[:100, 0].conjugate()  # exact conjugate pairs
    rows[100:200, 1] = rows[100:200, 0].conjugate() + 1e-13  # real parts tied within SORT_RTOL
    rows[200:300, 2] = rows[200:300, 0].real + 0.5j  # equal real parts, other imaginary part
    rows[300:, :] = np.round(rows[300:, :], 1)  # many exact ties
    ref = conventions.sort_order(rows)
    order = np.empty(4, dtype=np.int64)
    for row, want in zip(rows, ref):
        compiled(row, order)
        np.testing.assert_array_equal(order, want)
        conventions.sort_row(row, order)  # the plain-Python rule itself
        np.testing.assert_array_equal(order, want)


def test_eigenvalues_independent_of_batch_threads_and_vectors():
    rng = np.random.default_rng(41)
    q = np.concatenate([hard_points(rng), rng.uniform(-5, 5, (fast.PARALLEL_MIN + 10, 2))])
    whole = ob.spectrum(HC, q, **HC_P)  # parallel kernel
    assert fast.use_parallel(len(q))
    part = ob.spectrum(HC, q[:50], **HC_P)  # serial kernel, other neighbours
    for name in ("eigenvalue", "error_bound", "omega"):
        np.testing.assert_array_equal(part[name].values, whole[name].values[:50])
    for i in (0, 13, 21):
        one = ob.spectrum(HC, q[i:i + 1], **HC_P)
        np.testing.assert_array_equal(one.eigenvalue.values[0], whole.eigenvalue.values[i])
    vec = ob.spectrum(HC, q[:50], vectors=True, **HC_P)
    np.testing.assert_array_equal(vec.eigenvalue.values, part.eigenvalue.values)
    lam = vec.eigenvalue.values[:, None, :]
    D = numeric_dynamical_matrix(HC)(q[:50], **HC_P)
    np.testing.assert_allclose(D @ vec.right.values, vec.right.values * lam, atol=1e-11)
    # the inner path (sweeps) gives the same numbers
    np.testing.assert_array_equal(spectra.eigenvalues(HC, q[:50], {n: np.full(50, v) for n, v in HC_P.items()}),
                                  part.eigenvalue.values)


def test_generated_source_names_no_user_symbol():
    lat = ob.Lattice(HC.vectors, HC.sites, [ob.Bond(b.tail, b.head, b.cell, f"zz_{b.k}", f"zz_{b.ko}")
                                            for b in HC.bonds], name="renamed")
    src = _realkernel.source(lat)
    body = src.split("\n", 1)[1]  # the first line is a comment naming the lattice
    assert "zz_" not in body and "renamed" not in body
    p = {f"zz_{n}": v for n, v in HC_P.items()}
    q = np.random.default_rng(43).uniform(-4, 4, (20, 2))
    np.testing.assert_array_equal(ob.spectrum(lat, q, **p).eigenvalue.values, ob.spectrum(HC, q, **HC_P).eigenvalue.values)


@pytest.mark.parametrize("scale", [1e3, 1e5, 1e8])
def test_bound_covers_the_phase_rounding_at_large_q(scale):
    # at large |q| the phase argument q·d is rounded (~eps|q·d| absolute): the bound of both
    # routes must cover the error against mpmath at the same float q, and the two routes
    # (fused kernel, general numpy) agree within the sum of their bounds
    p = {n: 1.0 for n in HC.parameters}
    q = np.array([[scale, 0.3 * scale], [-0.7 * scale, 0.2 * scale]])
    fused = ob.spectrum(HC, q, **p)
    general = ob.spectrum(HC, q, fast=False, **p)
    for ds in (fused, general):
        for i, qi in enumerate(q):
            err = true_errors(ds.eigenvalue.values[i], mp_eigenvalues(HC, qi, p))
            assert np.all(err <= ds.error_bound.values[i]), (qi, err, ds.error_bound.values[i])
    assert np.all(np.abs(fused.eigenvalue.values - general.eigenvalue.values)
                  <= fused.error_bound.values + general.error_bound.values)
    np.testing.assert_allclose(fused.error_bound.values, general.error_bound.values, rtol=1e-6)


def _forced_flags(monkeypatch, lat, bits):
    """Make the fused kernel report ``bits`` at every point (its λ, bound and ω poisoned)."""
    ev = evaluator(lat)
    orig = type(ev).eigenvalues_real

    def fake(self, *a, **k):
        lam, bnd, om, flag = orig(self, *a, **k)
        lam[:] = 0
        flag[:] |= bits
        if bnd is not None:
            bnd[:] = np.inf
        if om is not None:
            om[:] = 0
        return lam, bnd, om, flag

    monkeypatch.setattr(type(ev), "eigenvalues_real", fake)


@pytest.mark.parametrize("accurate_gamma", [True, False])
def test_failed_points_are_redone_by_lapack_like_the_normal_route(monkeypatch, accurate_gamma):
    # every point FAILED: λ from LAPACK (+ refinement), the bound from accuracy.error_bound and
    # ω from λ; against the unpatched route: λ within the sum of the bounds, the bounds alike
    # (the same formulas on eigenvalues a round-off apart), ω = omega_into(λ, γ) exactly
    rng = np.random.default_rng(1)
    q = np.concatenate([rng.uniform(-4, 4, (6, 2)), 1e-6 * rng.normal(size=(4, 2))])
    ref = ob.spectrum(HC, q, gamma=3.0, accurate_gamma=accurate_gamma, **HC_P)
    _forced_flags(monkeypatch, HC, _realkernel.FAILED)
    got = ob.spectrum(HC, q, gamma=3.0, accurate_gamma=accurate_gamma, **HC_P)
    lam, bnd = got.eigenvalue.values, got.error_bound.values
    assert np.all(np.isfinite(bnd))
    assert np.all(np.abs(lam - ref.eigenvalue.values) <= bnd + ref.error_bound.values)
    # the slow branches' bounds hold a fixed-point residual of λ, which LAPACK's and the
    # kernel's solves leave differently: alike only to round-off of max|λ| there
    scale = np.abs(ref.eigenvalue.values).max()
    np.testing.assert_allclose(bnd, ref.error_bound.values, rtol=1e-3, atol=1e-15 * scale)
    np.testing.assert_array_equal(got.omega.values, conventions.omega_into(lam, 3.0))
    for i, qi in enumerate(q):
        assert np.all(true_errors(lam[i], mp_eigenvalues(HC, qi, HC_P)) <= bnd[i])


def test_nonfinite_points_raise_naming_the_problem(monkeypatch):
    _forced_flags(monkeypatch, HC, _realkernel.NONFINITE)
    with pytest.raises(ValueError, match="non-finite"):
        ob.spectrum(HC, np.array([[0.3, 0.1], [1.0, 2.0]]), **HC_P)


#: Every file the generated real-form kernel's text, constants or compiled callees come from
KEY_FILES = ["_realkernel.py", "_francis.py", "_francis4.py", "conventions.py", "accuracy.py", "_smalleig.py",
             "fast.py", "symbolic.py", "lattice.py"]


@pytest.mark.parametrize("name", KEY_FILES)
def test_cache_key_changes_with_every_source_of_the_kernel(monkeypatch, name):
    # the on-disk key of the fused kernel: the bytes of each file changed (the reader
    # patched), the key must change, so an edited callee never loads a stale kernel
    def key():
        fast._generator_fingerprint.cache_clear()
        return fast.cache_key(_realkernel.source_key(), HC)

    assert_key_follows_edit(monkeypatch, name, key)


def _near_points(rng, n=24):
    """Γ, |q| log-uniform in 1e-8..1e-2, the path points next to Γ (Smith κ > KAPPA_CHEAP there,
    not slow enough to refine), points on the mirror axes (with k^o = 0 the slow pair is a
    rounding-level cluster there: an adjugate κ of 0) and near G = b0, 7 b1 and 30 b0 (beyond
    the ±6 G that the nearest-vector pass of the fold reaches alone)."""
    angle = rng.uniform(0, 2 * np.pi, n)
    r = 10.0 ** rng.uniform(-8, -2, n)
    near = r[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    path = ob.bz_path(HC, "GMKG", 100).values
    axes = np.array([[1e-8, 0.0], [3e-5, 0.0], [0.0, 1e-7], [0.0, -2e-3]])
    b = reciprocal_vectors(HC)
    return np.concatenate([[[0.0, 0.0]], near, path[[1, 98]], near[:6] + b[0],  # near another G
                           axes, near[6:9] + 7 * b[1], near[9:12] + 30 * b[0]])


@pytest.mark.parametrize("accurate_gamma, bound, p", [(True, True, HC_P), (False, True, HC_P), (True, False, HC_P),
                                                      (True, True, {**HC_P, "ko1": 0.0, "ko2": 0.0})])
def test_compiled_near_gamma_route_against_the_numpy_reference_and_mpmath(monkeypatch, accurate_gamma, bound, p):
    # the compiled route (_nearkernel) and the numpy reference (_slow + error_bound) do the same
    # steps in different arithmetic (2x2 closed forms vs LAPACK; adjugate vs fresh-eig κ): λ
    # agree within the sum of their bounds, the bounds alike (the fast pair's κ from the adjugate
    # instead of a fresh eig, and no matching distance d_i: within 25 %), and both cover the
    # 40-digit error (near G != 0 too: the rounding of G, accuracy.FOLD_C), with the refined slow
    # branches near Γ at full relative accuracy; with k^o = 0 (a Hermitian D) on the mirror axes too
    q = _near_points(np.random.default_rng(53))
    got = ob.spectrum(HC, q, accurate_gamma=accurate_gamma, error_bound=True if bound else False, **p)
    monkeypatch.setattr(_flagged, "COMPILED", False)
    ref = ob.spectrum(HC, q, accurate_gamma=accurate_gamma, **p)
    lam, lam_ref, bnd_ref = got.eigenvalue.values, ref.eigenvalue.values, ref.error_bound.values
    np.testing.assert_array_equal(got.omega.values, conventions.omega_into(lam, 1.0))
    if not bound:
        assert np.all(np.abs(lam - lam_ref) <= 2 * bnd_ref)
        return
    bnd = got.error_bound.values
    assert np.all(np.abs(lam - lam_ref) <= bnd + bnd_ref)
    if p["ko1"] or p["ko2"]:
        np.testing.assert_allclose(bnd, bnd_ref, rtol=0.25, atol=1e-300)
    else:  # exact degenerate pairs (Γ's optical doublet): the fresh eig's κ = 1 of a Hermitian D,
        # the adjugate's 0/0 (κ = inf) and the cap 4 sqrt(η(κg + η)) >= 4η instead: within 8x
        ratio = bnd[1:] / bnd_ref[1:]
        assert np.all((ratio >= 0.75) & (ratio <= 8)), ratio
    assert np.all(bnd[1:] > 0)  # rounding is never exactly 0 off Γ (an adjugate κ of 0 gave 0)
    for i, qi in enumerate(q):
        mp = mp_eigenvalues(HC, qi, p)
        err = true_errors(lam[i], mp)
        scale = np.abs(mp).max()
        assert np.all(err <= bnd[i] + 1e-30 * scale), (qi, err, bnd[i])  # Γ: bound 0, mpmath 1e-41
        assert err.max() <= 1e-14 * scale, (qi, err)
        small = (np.abs(mp) < 1e-3 * scale) & (np.abs(mp) > 1e-30 * scale)
        # (near G != 0 relative accuracy is limited by the rounding of G: ε|G|/|q - G| ~ 1e-10)
        if accurate_gamma and small.any() and np.hypot(*qi) < 1e-2:
            rel = true_errors(mp[small], lam[i]) / np.abs(mp[small])
            assert np.all(rel <= 1e-12), (qi, rel)


@pytest.mark.parametrize("p", [HC_P, {"k1": 1e-6, "k2": 1.0, "ko1": 0.0, "ko2": 1.0}])
def test_far_from_the_first_zone_both_routes_keep_the_slow_pair_within_the_bound(monkeypatch, p):
    # q = m b1 + δ, |q| up to 1e7: the slow pair near G = m b1 must be found by both routes (an
    # incomplete fold left q_f ≈ b1 + δ, where the refinement converged to a fast eigenvalue: error
    # O(1) under a 1e-13 bound) and the bound (with the fold's rounding ε|G|/|δ|, accuracy.FOLD_C)
    # must cover the 60-digit error. The second row has four small, nearly degenerate λ ~ 1e-6
    # (HARD points), where the compiled route's adjugate κ at an unfolded q_f fell below the error
    b = reciprocal_vectors(HC)
    q = np.array([G + r * np.array(u) for G in (7 * b[1], 10 * b[0], 100 * b[1], 1e4 * b[1], 1e6 * b[1], 2.4e6 * b[1])
                  for r, u in ((1e-2, (0.0, -1.0)), (1e-5, (0.6, 0.8)), (1e-7, (0.0, 1.0)), (1e-9, (0.6, 0.8)),
                               (1e-13, (0.0, 1.0)))])  # |δ| below the rounding of G: a relative error >> 1
    got = ob.spectrum(HC, q, error_bound=True, **p)
    monkeypatch.setattr(_flagged, "COMPILED", False)
    ref = ob.spectrum(HC, q, error_bound=True, **p)
    for ds in (got, ref):
        lam, bnd = ds.eigenvalue.values, ds.error_bound.values
        for i, qi in enumerate(q):
            mp = mp_eigenvalues(HC, qi, p, dps=60)
            err, scale = true_errors(lam[i], mp), np.abs(mp).max()
            assert np.all(err <= bnd[i]), (qi, err, bnd[i])
            # not vacuous: the phases' rounding ε|q·d| ~ 1e-9 of the stiffness is the largest term
            assert bnd[i].max() <= 1e-6 * max(scale, *p.values()), (qi, bnd[i])
    # the same bound up to the κ (adjugate vs fresh eig) of the HARD points' near-degenerate
    # quadruple (where the compiled cap 4 sqrt(η(κg + η)) >= 4η may replace a fresh κ ~ 1: up to
    # 8x above) and the reference's matching distance (below): with the incomplete fold the
    # compiled one was 500x too small
    ratio = got.error_bound.values / ref.error_bound.values
    assert np.all((ratio >= 1 / 3) & (ratio <= 8)), ratio


def test_floppy_honeycomb_near_gamma_within_the_bound_at_full_resolution(monkeypatch):
    # k2 = 0 (nearest springs only): an exact zero band for every q beside the acoustic λ ~ q²,
    # so near Γ the slow pair is {0, ~1e-101} at |q| = 1e-50, still the z = 2 of D(0)'s kernel
    # (D(0) = diag-like {0, 0, 3, 3}). The reference must resolve λ ~ 1e-101 next to 0 at
    # ‖D‖ ~ 3: 250 digits (at 40-90 digits mpmath returns its own 1e-91 noise there, which
    # read as an error of 1.4e-101 against a 4e-115 bound: review 5's F4)
    p = {"k1": 1.0, "k2": 0.0, "ko1": 0.0, "ko2": 0.0}
    q = np.array([[1e-50, 3e-51], [1e-20, -2e-21], [3e-6, 1e-6], [1e-8, 0.0], [0.0, 2e-3]])
    for compiled in (True, False):
        monkeypatch.setattr(_flagged, "COMPILED", compiled)
        ds = ob.spectrum(HC, q, error_bound=True, **p)
        lam, bnd = ds.eigenvalue.values, ds.error_bound.values
        for i, qi in enumerate(q):
            mp = mp_eigenvalues(HC, qi, p, dps=250)
            assert np.sum(np.abs(mp) < 1e-3) == 2  # two slow modes, not three
            err = true_errors(lam[i], mp)
            assert np.all(err <= bnd[i]), (compiled, qi, err, bnd[i])
            acoustic = mp[(np.abs(mp) > 1e-200) & (np.abs(mp) < 1e-3)]  # at full relative accuracy
            assert np.all(true_errors(acoustic, lam[i]) <= 1e-12 * np.abs(acoustic)), (qi, acoustic, lam[i])


def test_compiled_near_gamma_route_is_independent_of_the_batch():
    q = _near_points(np.random.default_rng(59))
    whole = ob.spectrum(HC, q, **HC_P)
    for i in (0, 3, 25):
        one = ob.spectrum(HC, q[i:i + 1], **HC_P)
        np.testing.assert_array_equal(one.eigenvalue.values[0], whole.eigenvalue.values[i])
        np.testing.assert_array_equal(one.error_bound.values[0], whole.error_bound.values[i])
    # a swept parameter: each point's own parameter row (one group per row)
    ko1 = np.full(len(q), HC_P["ko1"])
    ko1[::2] = 0.5
    pf = {n: np.full(len(q), float(v)) for n, v in HC_P.items()}
    pf["ko1"] = ko1
    lam = spectra.eigenvalues(HC, q, pf)
    for i in (0, 1, 4):
        pi = {n: v[i:i + 1] for n, v in pf.items()}
        np.testing.assert_array_equal(spectra.eigenvalues(HC, q[i:i + 1], pi)[0], lam[i])


def test_the_kernel_bond_form_is_the_dynamical_matrix():
    # D(q) of the site gauge from the bond form (the compiled route's κ) and D(0) (the slow basis)
    # against the lambdified symbolic D: the same matrix to round-off
    from oddbands.evaluator.bloch import compiled_matrix

    _nearkernel._compiled()
    tails, heads, d, ks, kos = accuracy.bond_arrays(HC)
    k = np.array([HC_P[n] for n in ks])
    ko = np.array([HC_P[n] for n in kos])
    K = conventions.bond_stiffness(d, k, ko)
    f = compiled_matrix(HC, "site")
    for q in np.random.default_rng(61).uniform(-4, 4, (6, 2)):
        D = np.empty((4, 4), complex)
        _nearkernel._site_matrix(q[0], q[1], tails, heads, d, K, D)
        np.testing.assert_allclose(D, f(q, HC_P), rtol=0, atol=1e-14)
    for lat in (HC, KAG):
        p = HC_P if lat is HC else KAG_P
        row = tuple(float(p[n]) for n in lat.parameters)
        np.testing.assert_allclose(_slow._gamma_matrix(lat, row), f(np.zeros(2), p) if lat is HC
                                   else compiled_matrix(lat, "site")(np.zeros(2), p), rtol=0, atol=1e-14)


def test_the_kernels_inline_bloch_phase_is_the_conventions_one():
    # the compiled kernel writes e^{iq·d} itself (numba); one bond between two sites gives the
    # block D[t, h] = -e K_b: it must be -conventions.bloch_phase(q, d) K_b (item 3's sign)
    _nearkernel._compiled()
    K = np.array([[[1.0, 0.3], [-0.3, 1.0]]])
    d = np.array([[0.4, -1.1]])
    for q in np.random.default_rng(62).uniform(-4, 4, (5, 2)):
        D = np.empty((4, 4), complex)
        _nearkernel._site_matrix(q[0], q[1], np.array([0]), np.array([1]), d, K, D)
        np.testing.assert_allclose(D[0:2, 2:4], -conventions.bloch_phase(q, d[0]) * K[0], rtol=0, atol=4e-16)


@pytest.mark.parametrize("a", [1, 23])
def test_stored_bond_vectors_are_the_exact_ones_rounded(a):
    # correctly rounded (lattice.correctly_rounded, checked there against 50-digit values), not
    # float() of the sympy expression, 1 ulp off in 4 coordinates at a = 23 (23*sqrt(3)/2, ...)
    lat = HC if a == 1 else ob.honeycomb(a)
    ob.spectrum(lat, np.array([[0.3, 0.2]]), **HC_P)  # the kernel module is on disk now
    stored = accuracy._stored_bond_vectors(lat)
    assert stored is not None
    assert stored.tobytes() == lat.float_bond_vectors().tobytes()
    assert accuracy.bond_arrays(lat)[2].tobytes() == stored.tobytes()
    naive = np.array([[float(c) for c in lat.bond_vector(b)] for b in lat.bonds])
    assert np.all(np.abs(naive - stored) <= np.spacing(np.abs(stored)))
    assert (a == 1) == np.array_equal(naive, stored)


def test_warm_honeycomb_bands_through_gamma_imports_no_sympy():
    # the flagged points next to Γ need neither the symbolic D nor the exact bond vectors when
    # the kernel module is on disk: a fresh process gives the same bits without sympy
    import os
    import subprocess
    import sys

    ds = ob.bands(HC, "GMKG", 100, **HC_P)  # fills this session's kernel cache
    code = ("import sys, oddbands as ob\n"
            "ds = ob.bands(ob.honeycomb(), 'GMKG', 100, k1=1.0, k2=0.3, ko1=0.3, ko2=0.09)\n"
            "print(ds.eigenvalue.values.tobytes().hex(), ds.error_bound.values.tobytes().hex(),"
            " 'sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=dict(os.environ), cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__)))).stdout.split()
    assert out == [ds.eigenvalue.values.tobytes().hex(), ds.error_bound.values.tobytes().hex(), "False"]


@pytest.mark.parametrize("refine, bound", [(True, True), (True, False), (False, True)])
def test_python_twin_of_the_near_gamma_route_gives_the_compiled_bits(refine, bound):
    """A fresh process's few flagged points run the near-Γ kernel in Python (no numba start-up,
    oddbands._twin); λ, bound and status must be bitwise the compiled kernel's, so results do
    not depend on which route ran: Γ, |q| 1e-8..1e-2, path points next to Γ, near G != 0, the
    degenerate (large-κ) K point with k^o = 0 and the honeycomb EP, at two parameter rows."""
    K = np.array(ob.high_symmetry_points(HC)["K"], float)
    x = _ep_ko1(np.array([1.3, 0.4]))
    cases = [(_near_points(np.random.default_rng(67)), HC_P),
             (np.array([K, K + [1e-9, 0.0], [0.0, 0.0], [1e-7, 2e-8]]), {"k1": 1.0, "k2": 1.0, "ko1": 0.0, "ko2": 0.0}),
             (np.array([[1.3, 0.4], [1e-5, 0.0]]), {**HC_P, "ko1": x, "ko2": 0.3 * x})]
    for q, p in cases:
        pf = {n: np.full(len(q), float(v)) for n, v in p.items()}
        lam0 = spectra._finish(_smalleig.eigvals_real_batch(evaluator(HC).real_matrices(q, pf)))
        args = _flagged._row_arguments(HC, tuple(sorted((n, float(v)) for n, v in p.items())))
        res = []
        twin = _nearkernel._python_batch()
        assert twin is not None, _nearkernel._KERNELS.get("refused")  # oddbands._twin refused a construct
        for kern in (twin, _nearkernel._compiled()):
            lam, bnd, status = lam0.copy(), np.zeros((len(q), 4)), np.zeros(len(q), np.uint8)
            kern(q, lam, bnd, status, *args, refine, bound)
            res.append((lam, bnd, status))
        assert np.all(res[1][2] == 0)
        for a, b in zip(*res):
            assert a.tobytes() == b.tobytes(), (q, p, a, b)
        if refine:
            assert not np.array_equal(res[1][0], lam0)  # the refinement ran (the twin's too)


def test_compiled_route_at_a_degenerate_k_point_and_near_an_ep(monkeypatch):
    # HARD points without SLOW: the Dirac point K with k^o = 0 (an exact double eigenvalue of a
    # Hermitian D, where the adjugate κ is 0/0 noise and the square-root cap must hold the bound)
    # and the honeycomb EP of test_near_an_exceptional_point_within_the_bound
    K = np.array(ob.high_symmetry_points(HC)["K"], float)
    x = _ep_ko1(np.array([1.3, 0.4]))
    cases = [(np.array([K, K + [1e-9, 0.0]]), {"k1": 1.0, "k2": 1.0, "ko1": 0.0, "ko2": 0.0}),
             (np.array([[1.3, 0.4]]), {**HC_P, "ko1": x, "ko2": 0.3 * x})]
    for q, p in cases:
        flag = evaluator(HC).eigenvalues_real(q, {n: np.float64(v) for n, v in p.items()},
                                              slow_rtol=accuracy.SLOW_RTOL, kappa_cheap=accuracy.KAPPA_CHEAP)[3]
        assert np.all(flag & _realkernel.HARD) and not np.any(flag & _realkernel.SLOW)
        got = ob.spectrum(HC, q, **p)
        with monkeypatch.context() as m:
            m.setattr(_flagged, "COMPILED", False)
            ref = ob.spectrum(HC, q, **p)
        lam, bnd = got.eigenvalue.values, got.error_bound.values
        np.testing.assert_array_equal(lam, ref.eigenvalue.values)  # the kernel's λ, not recomputed
        for i, qi in enumerate(q):
            err = true_errors(lam[i], mp_eigenvalues(HC, qi, p, dps=60))
            assert np.all(err <= bnd[i]), (qi, err, bnd[i])
            # not vacuous: within 8x of the fresh-eig bound (cap 4 sqrt(η(κg + η)) >= 4η at a tie)
            assert np.all(bnd[i] <= 8 * ref.error_bound.values[i] + 1e-15), (bnd[i], ref.error_bound.values[i])
