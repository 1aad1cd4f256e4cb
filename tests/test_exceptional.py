"""Exceptional points: discriminant, classification, location, thresholds, charge, bands."""
import json

import mpmath
import numpy as np
import pytest
import sympy as sp

import oddbands as ob
from helpers import LIBRARY
from oddbands import exceptional as ex
from oddbands.bz import reciprocal_vectors
from oddbands.numeric import ParameterError, numeric_dynamical_matrix
from oddbands.symbolic import parameter_symbol

TRI = ob.triangular()
S3 = np.sqrt(3)


def tri_A(q):
    c = np.cos(q[..., 0] / 2) * np.cos(S3 * q[..., 1] / 2)
    Axx = 3 - 2 * np.cos(q[..., 0]) - c
    Ayy = 3 - 3 * c
    Axy = S3 * np.sin(q[..., 0] / 2) * np.sin(S3 * q[..., 1] / 2)
    return Axx, Ayy, Axy


def tri_rc(q):
    """Independent closed form. D = (k + ko ε)A: tr D = k tr A, det D = (k² + ko²) det A, so
    tr² - 4 det = k²[(Axx - Ayy)² + 4Axy²] - 4 ko² det A vanishes at
    r_c² = [(Axx - Ayy)² + 4 Axy²] / (4 det A)."""
    Axx, Ayy, Axy = tri_A(np.asarray(q, float))
    return np.sqrt(((Axx - Ayy) ** 2 + 4 * Axy**2) / (4 * (Axx * Ayy - Axy**2)))


def staggered_honeycomb():
    """Honeycomb whose two NNN sublattices have their own constants: no inversion symmetry,
    so the discriminant is complex and EPs are isolated points in a 2-D plane."""
    base = ob.honeycomb()
    bonds = [b if b.k == "k1" else ob.Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}") for b in base.bonds]
    return ob.Lattice(base.vectors, base.sites, bonds, name="honeycomb-staggered")


STAG = dict(k1=1.0, ko1=0.2, k2A=0.3, k2B=0.3)


def test_symbolic_discriminant_2x2_equals_trace_determinant_form():
    d = ex.discriminant(TRI)
    D = ob.dynamical_matrix(TRI)
    assert sp.expand((d - (D.trace() ** 2 - 4 * D.det())).rewrite(sp.exp)) == 0


def test_stable_discriminant_near_an_ep_against_50_digits():
    # near K, D ≈ (9/2)(1 + rε): the pair's mean is large against its splitting, where
    # tr² - 4 det cancels catastrophically and (a - d)² + 4bc does not
    q = np.array(ob.high_symmetry_points(TRI)["K"]) + [0.02, 0.01]
    rc = tri_rc(q)
    k, ko = parameter_symbol("k"), parameter_symbol("ko")
    D = ob.dynamical_matrix(TRI)
    naive_errs, stable_errs = [], []
    for rel in (1e-6, 1e-9, 1e-12):
        r = rc * (1 + rel)
        subs = {ob.qx: sp.Float(q[0], 50), ob.qy: sp.Float(q[1], 50), k: 1, ko: sp.Float(r, 50)}
        exact = complex((D.trace() ** 2 - 4 * D.det()).evalf(50, subs=subs))
        M = numeric_dynamical_matrix(TRI)(q, k=1.0, ko=r)
        stable = complex(ex.discriminant_values(TRI, q, k=1.0, ko=r))
        naive = np.trace(M) ** 2 - 4 * np.linalg.det(M)
        stable_errs.append(abs(stable - exact))
        naive_errs.append(abs(naive - exact))
    M = numeric_dynamical_matrix(TRI)(q, k=1.0, ko=rc)
    split = max(abs(M[0, 0] - M[1, 1]) ** 2, abs(4 * M[0, 1] * M[1, 0]))  # the pair's own scale
    assert max(stable_errs) < 1e-13 * split  # round-off relative to the splitting terms
    assert max(naive_errs) > 100 * max(stable_errs)  # tr² - 4 det: error ~ ε tr²


def test_multi_site_pair_discriminant_against_50_digits():
    lat = staggered_honeycomb()
    q = np.array([0.9, 1.3])
    params = dict(STAG, ko2A=0.25, ko2B=-0.1)
    info = ex.pair_discriminant(numeric_dynamical_matrix(lat)(q, **params))
    syms = {parameter_symbol(p): sp.Float(v, 50) for p, v in params.items()}
    M = mpmath.matrix(ob.dynamical_matrix(lat).evalf(50, subs={ob.qx: sp.Float(q[0], 50), ob.qy: sp.Float(q[1], 50),
                                                              **syms}).tolist())
    with mpmath.workdps(50):
        ev = [complex(e) for e in mpmath.eig(M, left=False, right=False)]
    i, j = info["pair"]
    exact = min(((a - b) ** 2 for a in ev for b in ev if a != b), key=lambda z: abs(z - info["disc"]))
    assert abs(info["disc"] - exact) < 1e-13 * np.abs(ev).max() ** 2


def test_classification_of_the_hard_cases():
    q = np.array([1.0, 0.5])
    rc = tri_rc(q)
    K = np.array(ob.high_symmetry_points(TRI)["K"])
    kinds = lambda qq, **p: [ex.KINDS[int(c)] for c in np.atleast_1d(ex.classify(TRI, qq, **p).kind.values)]  # noqa: E731
    assert kinds(q, k=1.0, ko=rc) == ["exceptional"]  # exactly at the EP: no NaN, right class
    assert kinds(q, k=1.0, ko=rc * (1 + 1e-10)) == ["waves"]
    assert kinds(q, k=1.0, ko=rc * (1 - 1e-10)) == ["overdamped"]
    assert kinds(K, k=1.0, ko=0.0) == ["diabolic"]  # K at k^o = 0: degenerate, diagonalisable
    assert kinds(np.zeros(2), k=1.0, ko=0.3) == ["diabolic"]  # Γ: two translations
    assert kinds(q, k=0.0, ko=1.0) == ["waves"]  # pure odd springs: λ = ±i sqrt(det A)
    assert kinds(q, k=1.0, ko=1e6) == ["waves"]
    assert kinds(q, k=-1.0, ko=0.0) == ["unstable"]
    ds = ob.spectrum(TRI, q, vectors=True, k=1.0, ko=rc)  # vectors at the EP stay finite
    assert np.all(np.isfinite(ds.right.values)) and np.all(np.isfinite(ds.left.values))


def test_jordan_block_analytic():
    # M = [[0, 1], [a, 0]]: λ = ±sqrt(a), Disc = 4a; an EP of order 2 at a = 0, winding 1
    res = ex.pair_discriminant(np.array([[0.0, 1.0], [1e-20, 0.0]]))
    assert res["disc"] == pytest.approx(4e-20, rel=1e-15)
    w = ex.discriminant_winding(lambda x, y: np.array([[0, 1], [x + 1j * y, 0]]),
                                [(np.cos(t), np.sin(t)) for t in np.linspace(0, 2 * np.pi, 16, endpoint=False)])
    assert w["winding"] == 1 and w["swapped"]
    code, flags, _ = ex._classify_matrix(np.array([[2.0, 1.0], [0.0, 2.0]]))
    assert ex.KINDS[code] == "exceptional"


def test_find_ep_in_ko_to_1e_13():
    rng = np.random.default_rng(41)
    for _ in range(5):
        q = rng.uniform(-3, 3, size=2)
        rc = tri_rc(q)
        eps = ex.find_exceptional_points(TRI, "ko", q, (0.0, 3 * rc), k=1.0)
        positive = eps.value.values[eps.value.values > 0]
        assert len(positive) == 1
        assert abs(positive[0] - rc) <= 1e-13 * rc
        assert eps.kind.values[eps.value.values > 0][0] == "exceptional"
        sig = eps.sel(ep=int(np.flatnonzero(eps.value.values > 0)[0]))
        assert abs(float(sig.splitting_exponent) - 0.5) < 0.02  # √δ splitting
        assert float(sig.petermann) > 1e6 and float(sig.phase_rigidity) < 1e-3  # coalescing vectors


def test_find_ep_along_the_path():
    # at k^o/k = 0.5 the GMKG path enters the wave region between M and K and leaves it on K-Γ
    eps = ex.find_exceptional_points(TRI, "s", "GMKG", (0.0, 9.9), k=1.0, ko=0.5)
    path = ob.bz_path(TRI, "GMKG", 2000)
    exc = eps.value.values[eps.kind.values == "exceptional"]
    assert len(exc) == 2
    for s in exc:
        assert abs(tri_rc(ex._path_point(path, s)) - 0.5) < 1e-12
    # the path's ends are Γ, where D = 0: coalescent but diagonalisable
    assert set(eps.kind.values[eps.kind.values != "exceptional"]) <= {"diabolic"}


def test_critical_ratio_along_the_path_against_the_closed_form():
    path = ob.bz_path(TRI, "GMKG", 120)
    rc = ex.critical_ratio(TRI, path, k=1.0)
    q = path.values
    nonzero = np.hypot(q[:, 0], q[:, 1]) > 0
    np.testing.assert_allclose(rc.values[nonzero], tri_rc(q[nonzero]), rtol=1e-12, atol=1e-14)
    assert rc.dims == ("q",) and "s" in rc.coords
    # 1/√3 on Γ-M, 0 at K, and 1/√3 as q -> 0
    s, ticks = path.s.values, path.attrs["ticks"]
    on_gm = (s >= 0) & (s <= ticks[1])
    np.testing.assert_allclose(rc.values[on_gm], 1 / S3, rtol=1e-12)
    assert float(rc.values[np.argmin(np.abs(s - ticks[2]))]) < 1e-7
    for qq in (1e-3, 1e-6):
        assert float(ex.critical_ratio(TRI, [qq * 0.8, qq * 0.6], k=1.0)) == pytest.approx(1 / S3, rel=1e-6)


def test_critical_ratio_input_errors():
    with pytest.raises(ParameterError, match="only spring constants.*'ko'"):
        ex.critical_ratio(TRI, [1.0, 0.0], k=1.0, ko=0.2)
    with pytest.raises(ParameterError, match="needs the spring constants.*'k'"):
        ex.critical_ratio(TRI, [1.0, 0.0])


def test_wave_fraction_converges_within_its_error_estimate():
    coarse = ex.wave_fraction(TRI, rtol=1e-4, k=1.0, ko=0.5)
    fine = ex.wave_fraction(TRI, rtol=1e-6, n_max=2048, k=1.0, ko=0.5)
    assert bool(coarse.attrs["converged"])
    assert abs(float(coarse.value) - float(fine.value)) <= float(coarse.error) + float(fine.error)
    raw = fine.raw.values
    assert np.all(np.abs(np.diff(raw))[1:] < np.abs(np.diff(raw))[:-1])  # monotone convergence
    # limits: no waves below the smallest r_c over the zone? r_c(K) = 0 so waves exist for any
    # ko > 0 near K; far above every r_c the whole zone carries waves
    assert float(ex.wave_fraction(TRI, k=1.0, ko=100.0).value) == pytest.approx(1.0, abs=1e-6)


def test_wave_region_map_matches_the_closed_form():
    m = ex.wave_region(TRI, n=48, k=1.0, ko=0.5)
    q = np.stack([m.qx.values, m.qy.values], axis=-1)
    rc = tri_rc(np.where(np.hypot(q[..., 0], q[..., 1])[..., None] > 0, q, 1e-3))
    close = np.abs(rc - 0.5) < 1e-9
    assert np.array_equal(m.values[~close], (rc < 0.5)[~close])


def test_ep_contour_lies_on_the_threshold():
    c = ex.ep_contour(TRI, n=48, k=1.0, ko=0.5)
    q = np.stack([c.qx.values, c.qy.values], axis=-1)
    assert len(q) > 50
    np.testing.assert_allclose(tri_rc(q), 0.5, rtol=1e-10)


def test_ep_winding_isolated_and_empty_loops():
    lat = staggered_honeycomb()
    q0 = 0.37 * reciprocal_vectors(lat)[0] + 0.21 * reciprocal_vectors(lat)[1]
    # locate an isolated EP in the (ko2A, ko2B) plane: both parts of the discriminant vanish
    from scipy.optimize import least_squares
    f = numeric_dynamical_matrix(lat)

    def resid(x):
        d = ex.pair_discriminant(f(q0, **STAG, ko2A=x[0], ko2B=x[1]))
        return [d["disc"].real, d["disc"].imag]

    sol = least_squares(resid, [-0.6, -0.2], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert np.hypot(*sol.fun) < 1e-12
    around = ex.ep_charge(lat, sol.x, 0.03, plane=("ko2A", "ko2B"), q=q0, **STAG)
    assert abs(around["winding"]) == 1 and around["swapped"]
    empty = ex.ep_charge(lat, (1.2, 1.1), 0.03, plane=("ko2A", "ko2B"), q=q0, **STAG)
    assert empty["winding"] == 0 and not empty["swapped"]


def test_winding_is_refused_where_the_discriminant_is_real():
    with pytest.raises(ValueError, match="real on this loop"):
        ex.ep_charge(TRI, (1.0, 0.5), 0.1, plane=("qx", "qy"), k=1.0, ko=0.5)


def test_connected_bands_are_continuous_where_sorted_ones_jump():
    lat = ob.honeycomb()
    p = dict(k1=1.0, k2=0.3, ko1=0.3, ko2=0.09)
    n = 2000
    sorted_ = ob.bands(lat, "GMKG", n, **p)
    conn = ob.bands(lat, "GMKG", n, connect=True, **p)
    ds = float(np.diff(sorted_.s.values).max())
    scale = float(np.abs(sorted_.eigenvalue).max())
    # near an EP eigenvalues move like sqrt(distance): the bound a continuous band obeys
    bound = 3 * np.sqrt(ds * scale)
    jumps_sorted = np.abs(np.diff(sorted_.eigenvalue.values, axis=0)).max()
    jumps_conn = np.abs(np.diff(conn.eigenvalue.values, axis=0)).max()
    assert jumps_sorted > bound > jumps_conn
    # the same eigenvalues, permuted per point; the eigenvector relation survives
    np.testing.assert_allclose(np.sort_complex(conn.eigenvalue.values), np.sort_complex(sorted_.eigenvalue.values),
                               atol=1e-12)
    conn_v = ob.bands(lat, "GMKG", 50, connect=True, vectors=True, **p)
    D = numeric_dynamical_matrix(lat)(ob.bz_path(lat, "GMKG", 50).values, **p)
    lam, V = conn_v.eigenvalue.values, conn_v.right.values
    np.testing.assert_allclose(D @ V, V * lam[:, None, :], atol=1e-11)


def test_connect_needs_vectors():
    from oddbands.connection import connect
    with pytest.raises(ValueError, match="vectors=True"):
        connect(ob.bands(TRI, "GMKG", 10, k=1.0, ko=0.5))


# -- which case, and EPs of generic lattices in 2-D (issue 10) ------------------------------
from test_accuracy import RECT, RECT_P, mp_eigenvalues  # noqa: E402


def test_real_characteristic_polynomial_decision():
    for name, lat in LIBRARY.items():
        assert ob.real_characteristic_polynomial(lat), name
        # the exact criterion (an inversion of the bond list) agrees with the 50-digit witness
        assert not ex._complex_witness(lat), name
    assert not ob.real_characteristic_polynomial(RECT)
    assert not ob.real_characteristic_polynomial(staggered_honeycomb())
    # the criterion itself: a complex polynomial means the spectrum at -q is the conjugate,
    # not the same; at a generic q of the user lattice the two differ
    q = np.array([0.7, 0.3])
    a = np.sort_complex(ob.spectrum(RECT, q, **RECT_P).eigenvalue.values)
    b = np.sort_complex(ob.spectrum(RECT, -q, **RECT_P).eigenvalue.values)
    assert np.abs(a - b).max() > 1e-3


def test_one_parameter_scan_of_a_generic_lattice_reports_no_ep_and_says_why():
    # the false positive: kod1 near -1.97 at a generic q, a "coalesced" pair 0.449 apart
    fixed = {k: v for k, v in RECT_P.items() if k != "kod1"}
    with pytest.warns(ex.CodimensionWarning, match="codimension 2") as rec:
        eps = ob.find_exceptional_points(RECT, "kod1", [0.7, 0.3], (-20, 20), **fixed)
    assert eps.sizes["ep"] == 0 and "('qx', 'qy')" in str(rec[0].message)
    assert "codimension 2" in eps.attrs["message"]
    # and there is indeed no coalescence on that line: the closest pair stays apart
    kinds = ex.classify(RECT, [0.7, 0.3], **fixed, kod1=-1.97)
    assert not bool(kinds.exceptional) and float(kinds.splitting) > 1e3 * float(kinds.splitting_error)


def test_one_parameter_scan_on_a_real_line_of_a_generic_lattice_finds_its_ep():
    # D(qx, 0) of the generic lattice has a real characteristic polynomial (the mirror line
    # qy = 0): there EPs have codimension 1 and a scan of kd1 crosses one near kd1 = 1
    fixed = {k: v for k, v in RECT_P.items() if k != "kd1"}
    eps = ob.find_exceptional_points(RECT, "kd1", [0.74122, 0.0], (0.5, 1.5), **fixed)
    assert eps.sizes["ep"] == 1 and eps.attrs["real_on_scan"] == 1
    x = float(eps.kd1[0])
    assert abs(eps.splitting_exponent[0] - 0.5) <= 0.05
    # independently (40-digit eigenvalues): the closest pair is a complex-conjugate pair on
    # one side of x and a real pair on the other
    def pair(kd1):
        ev = mp_eigenvalues(RECT, [0.74122, 0.0], {**fixed, "kd1": kd1})
        d = np.abs(ev[:, None] - ev[None, :]) + np.diag(np.full(len(ev), np.inf))
        i, j = np.unravel_index(np.argmin(d), d.shape)
        return ev[i], ev[j]
    sides = [pair(x - 1e-4), pair(x + 1e-4)]
    kinds = sorted(bool(abs(a.imag) > 1e-8 and abs(a - np.conj(b)) < 1e-8) for a, b in sides)
    assert kinds == [False, True]
    real_side = [p for p in sides if abs(p[0].imag) <= 1e-8][0]
    assert abs(real_side[1].imag) <= 1e-8 and abs(real_side[0] - real_side[1]) > 1e-4


def _mp_pair_residual(lat, xy, params):
    """Closest-pair splitting² of the 40-digit spectrum: the discriminant's pair factor."""
    ev = mp_eigenvalues(lat, xy, params)
    d = np.abs(ev[:, None] - ev[None, :]) + np.diag(np.full(len(ev), np.inf))
    return d.min() ** 2, np.abs(ev).max()


def test_eps_of_the_generic_lattice_in_the_zone():
    eps = ob.find_exceptional_points(RECT, ("qx", "qy"), **RECT_P)
    n = eps.sizes["ep"]
    # 12, counted independently by test_the_zone_search_misses_no_ep (least squares from
    # many seeds): 8 charged, 4 of charge 0 on the real line qy = 0
    assert n == 12 and set(eps.data_vars) >= {"qx", "qy", "eigenvalue", "splitting_exponent", "petermann", "charge"}
    assert eps.attrs["stable"] == 1 and eps.attrs["n_grid_checked"] == 2 * eps.attrs["n_grid"]
    assert not eps.attrs["real_characteristic_polynomial"]
    assert np.all(np.abs(eps.splitting_exponent.values - 0.5) <= 0.05)
    assert np.all(eps.petermann.values > 1e6)
    # conservation: the total charge in a periodic zone is zero
    assert int(eps.charge.sum()) == 0 and np.any(eps.charge.values != 0)
    # D(-q) = D(q)*: every EP has a partner at -q (folded) with the opposite charge and the
    # conjugate eigenvalue
    pts = np.stack([eps.qx.values, eps.qy.values], -1)
    for k in range(n):
        partner = ob.bz.fold(RECT, -pts[k])
        j = int(np.argmin(np.linalg.norm(ob.bz.fold(RECT, pts) - partner, axis=-1)))
        assert np.linalg.norm(ob.bz.fold(RECT, pts[j]) - partner) < 1e-10
        assert eps.charge.values[j] == -eps.charge.values[k]
        assert abs(eps.eigenvalue.values[j] - np.conj(eps.eigenvalue.values[k])) < 1e-9
    # location to <= 1e-12 relative, against 40-digit arithmetic: at the reported point the
    # pair factor is at the level a 1e-12 displacement gives (disc is linear in q there), while
    # a displacement of 1e-9 gives a ~1000x larger one
    for k in np.flatnonzero(eps.charge.values != 0)[:2]:
        d0, scale = _mp_pair_residual(RECT, pts[k], RECT_P)
        d1, _ = _mp_pair_residual(RECT, pts[k] + [1e-9, 0.0], RECT_P)
        assert d0 < 1e-3 * d1 and d1 < 1e-6 * scale**2


def _independent_zone_eps(lat, params, n_seeds=150):
    """Zeros of the whole discriminant Π(λa - λb)² (numpy eigvals, not the library's Schur
    pair factor) in the zone, by least squares on (Re, Im) from random seeds, away from Γ
    (where D = 0). Zeros on a real line (charge 0, Im vanishing quadratically) converge only
    linearly, to ~1e-6: duplicates are merged at 1e-4."""
    from scipy.optimize import least_squares
    f = numeric_dynamical_matrix(lat)
    a, b = np.triu_indices(lat.dim, 1)

    def resid(x):
        lam = np.linalg.eigvals(f(x, **params))
        F = np.prod((lam[a] - lam[b]) ** 2)
        return [F.real, F.imag]

    B = np.array([np.pi, 2 * np.pi])  # the reciprocal cell of a1 = (2, 0), a2 = (0, 1)
    sols = []
    for s in np.random.default_rng(7).uniform(-0.5, 0.5, (n_seeds, 2)) * B:
        r = least_squares(resid, s, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        x = (r.x + B / 2) % B - B / 2
        if np.hypot(*r.fun) < 1e-9 and np.hypot(*x) > 0.05 and not any(np.linalg.norm(x - y) < 1e-4 for y in sols):
            sols.append(x)
    return np.array(sols)


def _zone_points(eps):
    return np.stack([eps.qx.values, eps.qy.values], -1)


def test_the_zone_search_misses_no_ep():
    # the reviewer's case: the default grid saw 8 of 12 (an opposite-winding-cancelling
    # close pair at (±1.2313, ±2.5925) and the charge-0 EPs on qy = 0 at ±1.1336)
    eps = ob.find_exceptional_points(RECT, ("qx", "qy"), **RECT_P)
    ref = _independent_zone_eps(RECT, RECT_P)
    assert len(ref) == 12 and eps.sizes["ep"] == len(ref)
    pts = _zone_points(eps)
    d = np.linalg.norm(pts[:, None] - ref[None], axis=-1)
    assert np.all(d.min(axis=1) < 1e-5) and np.all(d.min(axis=0) < 1e-5)  # a bijection
    for x in ([1.2313, -2.5925], [-1.2313, 2.5925], [1.1336, 0.0], [-1.1336, 0.0]):
        assert np.linalg.norm(pts - x, axis=-1).min() < 1e-4
    on_line = np.abs(pts[:, 1]) < 1e-12
    assert on_line.sum() == 4 and np.all(eps.charge.values[on_line] == 0)
    assert np.all(np.abs(eps.charge.values[~on_line]) == 1)


@pytest.mark.slow
@pytest.mark.parametrize("n_grid, c", [(80, 1.0), (40, 2.0 ** 900), (40, 2.0 ** -900), (40, 1e300), (40, 1e-300)])
def test_the_zone_search_is_the_same_on_a_finer_grid_and_at_any_scale(n_grid, c):
    base = ob.find_exceptional_points(RECT, ("qx", "qy"), **RECT_P)
    other = ob.find_exceptional_points(RECT, ("qx", "qy"), n_grid=n_grid, **{k: c * v for k, v in RECT_P.items()})
    assert other.sizes["ep"] == base.sizes["ep"] == 12
    d = np.linalg.norm(_zone_points(other)[:, None] - _zone_points(base)[None], axis=-1)
    k = d.argmin(axis=1)
    assert np.all(d.min(axis=1) < 1e-9) and len(set(k)) == 12
    assert np.array_equal(other.charge.values, base.charge.values[k])
    assert np.allclose(other.eigenvalue.values, c * base.eigenvalue.values[k], rtol=1e-8)


def test_eps_in_a_box_of_two_constants_match_an_independent_solve():
    lat = staggered_honeycomb()
    q0 = 0.37 * reciprocal_vectors(lat)[0] + 0.21 * reciprocal_vectors(lat)[1]
    eps = ob.find_exceptional_points(lat, ("ko2A", "ko2B"), q0, ((-0.9, -0.3), (-0.5, 0.1)), n_grid=24, **STAG)
    from scipy.optimize import least_squares
    f = numeric_dynamical_matrix(lat)

    def resid(x):
        d = ex.pair_discriminant(f(q0, **STAG, ko2A=x[0], ko2B=x[1]))
        return [d["disc"].real, d["disc"].imag]

    sol = least_squares(resid, [-0.6, -0.2], xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    found = np.stack([eps.ko2A.values, eps.ko2B.values], -1)
    k = int(np.argmin(np.linalg.norm(found - sol, axis=-1)))
    assert np.linalg.norm(found[k] - sol) < 1e-10
    assert abs(int(eps.charge[k])) == 1


def test_two_coordinates_on_a_real_polynomial_lattice_are_refused():
    with pytest.warns(ex.CodimensionWarning, match="lines"):
        eps = ob.find_exceptional_points(TRI, ("qx", "qy"), k=1.0, ko=0.5)
    assert eps.sizes["ep"] == 0


def test_path_brackets_are_clipped_to_the_path():
    # (0, 100) on GMKG used to extrapolate past the path's end and report 362 "diabolic" points
    eps = ob.find_exceptional_points(TRI, "s", "GMKG", (0.0, 100.0), k=1.0, ko=0.5)
    path = ob.bz_path(TRI, "GMKG", 2000)
    assert eps.attrs["clipped_to_path"] == 1
    assert np.all((eps.s.values >= 0) & (eps.s.values <= path.s.values[-1]))
    assert eps.sizes["ep"] == 2 and set(eps.kind.values) == {"exceptional"}
    for s in eps.s.values:
        assert abs(tri_rc(ex._path_point(path, s)) - 0.5) < 1e-12


# -- classification and stability that know their error (issues 10 and 16) -----------------
def _mp_kind(lat, q, params):
    """Kind from 60-digit eigenvalues: no coalescence at generic q; waves iff a complex one."""
    ev = mp_eigenvalues(lat, q, params, dps=60)
    scale = np.abs(ev).max()
    if np.any(ev.real < -1e-40 * scale):
        return "unstable"
    return "waves" if np.any(np.abs(ev.imag) > 1e-20 * np.abs(ev)) else "overdamped"


@pytest.mark.parametrize("name,params", [("kagome", dict(k=1.0, ko=0.3)), ("kagome", dict(k=1.0, ko=0.0)),
                                         ("honeycomb", dict(k1=1.0, k2=0.3, ko1=0.02, ko2=0.0)),
                                         ("square", dict(k=1.0, ko=0.3))])
def test_classify_near_gamma_against_mpmath(name, params):
    lat = LIBRARY[name]
    qs = np.array([10.0 ** -e * np.array([0.6, 0.8]) for e in range(1, 9)] + [[1.2e-3, 1.6e-3], [1.8e-3, 2.4e-3]])
    got = [ex.KINDS[int(c)] for c in ex.classify(lat, qs, **params).kind.values]
    assert got == [_mp_kind(lat, q, params) for q in qs]


def test_no_exceptional_point_at_k_for_tiny_odd_constants():
    K = np.array(ob.high_symmetry_points(TRI)["K"])
    for r in (1e-7, 3e-7):
        c = ex.classify(TRI, K, k=1.0, ko=r)
        # D(K) = (9/2)(k + ko ε): a normal matrix, eigenvalues (9/2)(k ± i ko), 9 ko apart
        assert ex.KINDS[int(c.kind)] == "waves" and not bool(c.exceptional)
        assert float(c.splitting) == pytest.approx(9 * r, rel=1e-6)
    assert ex.KINDS[int(ex.classify(TRI, K, k=1.0, ko=0.0).kind)] == "diabolic"


@pytest.mark.parametrize("lat,params", [(ob.kagome(), dict(k=0.0, ko=1.0)), (ob.kagome(), dict(k=1e-6, ko=1.0)),
                                        (ob.honeycomb(nnn=False), dict(k1=0.0, ko1=1.0))])
def test_exact_zero_modes_are_marginal_not_unstable(lat, params):
    res = ob.stability(lat, n=16, **params)
    assert bool(res.stable) and str(res.verdict.values) in ("marginal", "stable")
    q = np.array([float(res.qx), float(res.qy)])
    ev = mp_eigenvalues(lat, q, params, dps=60)
    # 60 digits: no growing mode where the minimum was found (a defective zero pair, as for k1 = 0,
    # splits by sqrt(1e-60) = 1e-30 in that arithmetic)
    assert np.all(ev.real >= -1e-25)
    assert float(res.min_re) >= -float(res.error_bound)  # the computed minimum is within its error
    c = ex.classify(lat, q, **params)
    assert not bool(c.unstable)
    if params.get("k", params.get("k1")) == 0.0:
        assert str(res.verdict.values) == "marginal"


def test_a_real_instability_is_still_unstable():
    res = ob.stability(ob.honeycomb(), n=24, k1=9.6, k2=0.4, ko1=6.0, ko2=-1.0)
    assert str(res.verdict.values) == "unstable" and float(res.min_re) < -1e3 * float(res.error_bound)


# -- wave fraction (issue 16) ---------------------------------------------------------------
def test_wave_fraction_refuses_a_one_point_grid():
    with pytest.raises(ValueError, match="n0"):
        ex.wave_fraction(TRI, n0=1, k=1.0, ko=0.5)


@pytest.mark.parametrize("lat,params,rtols", [
    (TRI, dict(k=1.0, ko=0.5), (1e-2, 1e-3, 1e-4)),
    (ob.square(), dict(k=1.0, ko=0.7), (1e-2, 1e-3, 1e-4)),
    (ob.honeycomb(), dict(k1=1.0, k2=0.3, ko1=0.05, ko2=0.0), (1e-2, 3e-3)),
    (ob.kagome(), dict(k=1.0, ko=0.3), (3e-2, 1e-2)),
])
def test_wave_fraction_error_covers_the_true_error(lat, params, rtols):
    import warnings

    with warnings.catch_warnings():  # the reference runs to its n_max; its error is what it says
        warnings.simplefilter("ignore", ex.ConvergenceWarning)
        ref = ex.wave_fraction(lat, rtol=1e-9, n0=16, n_max=256 if lat.n_sites > 1 else 2048, **params)
    for rtol in rtols:
        r = ex.wave_fraction(lat, rtol=rtol, n0=16, n_max=256, **params)
        assert bool(r.attrs["converged"]) and float(r.error) <= rtol
        # the reference's own error is included: it is far below the tested ones
        assert abs(float(r.value) - float(ref.value)) <= float(r.error) + float(ref.error)
        assert float(ref.error) < 0.3 * float(r.error)


def test_wave_fraction_that_does_not_converge_says_how_far_it_got():
    with pytest.warns(ex.ConvergenceWarning, match="did not reach rtol"):
        r = ex.wave_fraction(TRI, rtol=1e-10, n0=16, n_max=64, k=1.0, ko=0.5)
    assert not r.attrs["converged"] and np.isfinite(float(r.error))
    with pytest.raises(RuntimeError, match="n_max"):
        ex.wave_fraction(TRI, rtol=1e-10, n0=16, n_max=64, strict=True, k=1.0, ko=0.5)


def test_threshold_tools_refuse_a_complex_characteristic_polynomial():
    # r_c and the wave region assume conjugate pairs; the generic lattice's eigenvalues are
    # complex as soon as k^o != 0 (first order: v^H D1 v is complex), so there is no threshold
    lam = ob.spectrum(RECT, [0.7, 0.3], **{**RECT_P, **{k: 1e-3 * v for k, v in RECT_P.items() if k.startswith("ko")}})
    assert np.all(np.abs(lam.eigenvalue.values[1:].imag) > 0)
    k_only = {k: v for k, v in RECT_P.items() if not k.startswith("ko")}
    for call in (lambda: ex.critical_ratio(RECT, [0.7, 0.3], **k_only),
                 lambda: ex.wave_fraction(RECT, **RECT_P), lambda: ex.wave_region(RECT, 8, **RECT_P),
                 lambda: ex.ep_contour(RECT, 8, **RECT_P)):
        with pytest.raises(ValueError, match="complex one"):
            call()


@pytest.mark.parametrize("region", [("a", 5.0), (0.1, "5"), (0.1,), "ab", (5.0, 0.1), (0.1, float("nan"))])
def test_a_bad_bracket_is_a_parameter_error_naming_it(region):
    for k in (1.0, 1e300):  # unscaled and through the scale wrapper
        with pytest.raises(ParameterError, match="region .*'ko'"):
            ob.find_exceptional_points(TRI, "ko", [1.0, 0.5], region, k=k)


@pytest.mark.parametrize("region", [(("a", 1.0), (0.0, 1.0)), ((0.0, 1.0), (0.0, "1")), ((0.0, 1.0),), 3.0])
def test_a_bad_box_is_a_parameter_error_naming_it(region):
    with pytest.raises(ParameterError, match="region"):
        ob.find_exceptional_points(RECT, ("qx", "qy"), region=region, **RECT_P)


# -- scanned values and the units of the result's attrs -------------------------------------
Q_REJECT = [2.142008554284189, -3.6382222214810502]  # a q where the pair's splitting exponent is 0.558


@pytest.mark.parametrize("over, region, given", [
    ("ko", (-1.0, 1.0), {"k": 1.0, "ko": 0.3}),
    ("k", (0.5, 2.0), {"k": 1.0, "ko": 0.3}),
])
def test_a_value_given_for_the_scanned_constant_is_refused_naming_it(over, region, given):
    # the scan replaces it: ko=0.3 used to be ignored without a word
    with pytest.raises(ParameterError, match=rf"{over}={given[over]!r}: '{over}' is scanned"):
        ob.find_exceptional_points(TRI, over, q=Q_REJECT, region=region, **given)
    with pytest.raises(ParameterError, match=r"'ko2A' is scanned"):
        ob.find_exceptional_points(staggered_honeycomb(), ("ko2A", "ko2B"), q=[0.3, 0.2],
                                   region=((-1, 1), (-1, 1)), **{**STAG, "ko2A": 0.1})


@pytest.mark.parametrize("k", [2.0**-10, 1e-3, 3e-7])
def test_rejected_candidates_are_in_the_callers_units(k):
    # D(c k) = c D(k), so the scan at (k, region) is the scan at (k / c, region / c) with every
    # constant-valued output times c. The reference is the unscaled call at k / c (c the power
    # of two the wrapper picks, so both see the same numbers): rejected was left c times too
    # large (1024x at k = 1e-3)
    c = 2.0 ** np.floor(np.log2(k))
    got = ob.find_exceptional_points(TRI, "ko", q=Q_REJECT, region=(-1.0, 1.0), k=k)
    ref = ob.find_exceptional_points(TRI, "ko", q=Q_REJECT, region=(-1.0 / c, 1.0 / c), k=k / c)
    rej, rej_ref = json.loads(got.attrs["rejected"]), json.loads(ref.attrs["rejected"])
    assert rej_ref  # at these k the bracket's candidates fail certification: something to compare
    assert [r["reason"] for r in rej] == [r["reason"] for r in rej_ref]
    assert [r["ko"] for r in rej] == [r["ko"] * c for r in rej_ref]
    assert all(-1.0 <= r["ko"] <= 1.0 for r in rej)  # inside the bracket the caller gave
    assert got.attrs["bracket"] == [-1.0, 1.0]
    np.testing.assert_array_equal(got.ko.values, ref.ko.values * c)


def test_every_search_attr_is_restored_by_its_coordinates_units():
    # a 2-D result's box, seeds and fixed q, in scaled units, back in the caller's: constants
    # times c, wavevector components and the fixed q divided by L
    from oddbands._scale import _restore_search_attrs

    lat = staggered_honeycomb()
    attrs = {"region": json.dumps([[-1.0, 1.0], [0.5, 2.0]]), "q": [0.5, 4.0],
             "rejected": json.dumps([{"seed": [0.25, 1.5], "reason": "Newton did not converge"},
                                     {"qx": 0.5, "ko2A": 3.0, "reason": "diabolic"}])}
    _restore_search_attrs(attrs, ("qx", "ko2A"), lat, 8.0, 4.0)
    assert json.loads(attrs["region"]) == [[-0.25, 0.25], [4.0, 16.0]]
    assert attrs["q"] == [0.125, 1.0]
    assert json.loads(attrs["rejected"]) == [{"seed": [0.0625, 12.0], "reason": "Newton did not converge"},
                                             {"qx": 0.125, "ko2A": 24.0, "reason": "diabolic"}]
