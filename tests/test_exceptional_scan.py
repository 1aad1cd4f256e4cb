"""The fast 1-D EP search: each fast path against its slow reference or an exact closed form.

The constant scan at one q runs on D(x) = D0 + x D1 (D is linear in every constant), its
root by a bracketed Newton step on the stable discriminant, its certificate in closed
form (:class:`oddbands.exceptional.affine.AffinePair`), its result built without the
public Dataset constructor. Each is checked here against the general route it replaces.
"""
import json

import numpy as np
import pytest
import xarray as xr

import oddbands as ob
from oddbands import exceptional as ex
from oddbands.exceptional import affine, judge, results, scan
from oddbands.numeric import ParameterError, numeric_dynamical_matrix

TRI = ob.triangular()
S3 = np.sqrt(3)
rng = np.random.default_rng(11)


def tri_rc(q):
    """Exact r_c of the triangular lattice (test_exceptional.tri_rc): D = (k + ko ε) A, so
    tr² - 4 det = k²[(Axx - Ayy)² + 4Axy²] - 4 ko² det A vanishes at r_c."""
    c = np.cos(q[0] / 2) * np.cos(S3 * q[1] / 2)
    Axx, Ayy = 3 - 2 * np.cos(q[0]) - c, 3 - 3 * c
    Axy = S3 * np.sin(q[0] / 2) * np.sin(S3 * q[1] / 2)
    return np.sqrt(((Axx - Ayy) ** 2 + 4 * Axy**2) / (4 * (Axx * Ayy - Axy**2)))


def random_q(n):
    """Generic wavevectors inside the zone, away from Γ (where r_c is a limit)."""
    r = rng.uniform(0.4, 2.5, n)
    t = rng.uniform(0, 2 * np.pi, n)
    return np.stack([r * np.cos(t), r * np.sin(t)], -1)


@pytest.mark.parametrize("q", random_q(6))
def test_constant_scan_root_matches_the_closed_form_to_round_off(q):
    rc = tri_rc(q)
    eps = ob.find_exceptional_points(TRI, "ko", q, (0.5 * rc, 2.0 * rc), k=1.0)
    assert eps.sizes["ep"] == 1  # one threshold per sign of ko in the bracket
    # the floor of issue 11 is 1e-13; the root is bracketed to 2 ulps, the closed form and
    # the stable discriminant each carry a few ulps of rounding
    assert abs(float(eps.ko[0]) - rc) <= 1e-13 * rc
    assert float(eps.eigenvalue[0].imag) == 0.0 and abs(float(eps.splitting_exponent[0]) - 0.5) < 0.05


def test_constant_family_is_d_itself():
    # D0 + x D1 against D evaluated directly at random constants: linearity in ko (and k)
    q = np.array([1.0, 0.5])
    fam = scan._constant_family(TRI, "ko", q, (0.0, 2.0), {"k": 1.3})
    f = numeric_dynamical_matrix(TRI)
    for x in rng.uniform(-3, 3, 5):
        D = f(q, k=1.3, ko=x)
        np.testing.assert_allclose(fam.matrices(x), D, rtol=0, atol=16 * np.finfo(float).eps * np.abs(D).max())
    ks, kos = rng.uniform(0.5, 2, 3), rng.uniform(-2, 2, 3)
    qs = random_q(3)
    for e, qq, k, ko in zip(affine.compiled_entries(TRI, qs, {"k": ks, "ko": kos}), qs, ks, kos):
        np.testing.assert_array_equal(np.array(e).reshape(2, 2), f(qq, k=k, ko=ko))


def _general_certificate(M_of, x0, scale, ref):
    """The general route: _classify_matrix (fresh eig, its error bounds) and ep_signatures."""
    return judge._certify(M_of, x0, scale, ref)


@pytest.mark.parametrize("q", random_q(4))
def test_closed_form_certificate_matches_the_general_one(q):
    rc = tri_rc(q)
    fam = scan._constant_family(TRI, "ko", q, (0.5 * rc, 2.0 * rc), {"k": 1.0})
    pair = affine.AffinePair(*fam.affine)
    ref = float(fam.ref(rc))
    fast, why = pair.certify(rc, rc)
    slow, why_slow = _general_certificate(fam.matrices, rc, rc, ref)
    batched = judge._certify_many(fam.matrices, [rc], [rc], [ref])[0][0]
    assert why is None and why_slow is None
    for got in (fast, batched):
        assert abs(got["splitting_exponent"] - slow["splitting_exponent"]) < 1e-6
        # κ from eig at 1e-10 of the EP carries an error ~ ε κ² ~ 1e-6 relative; the closed
        # form uses the stable discriminant
        for k in ("petermann", "phase_rigidity", "condition"):
            assert got[k] == pytest.approx(slow[k], rel=1e-5)
        assert abs(got["eigenvalue"] - slow["eigenvalue"]) <= 1e-14 * abs(slow["eigenvalue"])


@pytest.mark.parametrize("where", ["ep", "diabolic", "generic", "gamma"])
def test_closed_form_judge_matches_classify_matrix(where):
    q = np.array([1.0, 0.5])
    K = ob.high_symmetry_points(TRI)["K"]
    f = numeric_dynamical_matrix(TRI)
    M = {"ep": f(q, k=1.0, ko=tri_rc(q)), "diabolic": f(K, k=1.0, ko=0.0),
         "generic": f(q, k=1.0, ko=0.3), "gamma": f(np.zeros(2), k=1.0, ko=0.4)}[where]
    _, flags, _ = ex._classify_matrix(M, 1.0)
    exc, dia = judge._judge_2x2(M[None], 1.0)
    assert (bool(exc[0]), bool(dia[0])) == (flags["exceptional"], flags["diabolic"])
    assert {"ep": (True, False), "diabolic": (False, True), "generic": (False, False),
            "gamma": (False, True)}[where] == (flags["exceptional"], flags["diabolic"])
    e, g = tuple(complex(v) for v in M.ravel()), (1.0 + 0j, 0j, 0j, 0j)
    zero = (0j,) * 4
    assert affine.AffinePair(e, zero, g, zero).verdict(0.0) == (flags["exceptional"], flags["diabolic"])


def test_path_scan_certifies_like_the_general_route():
    # the batched 2x2 certificate on a path family (not affine) against the general one
    eps = ob.find_exceptional_points(TRI, "s", "GMKG", k=1.0, ko=0.5)
    assert eps.sizes["ep"] >= 1
    path = ob.bz_path(TRI, "GMKG", 2000)
    f = numeric_dynamical_matrix(TRI)
    for s in eps.s.values:
        slow, _ = judge._certify(lambda x: f(ex._path_point(path, x), k=1.0, ko=0.5), s,
                                 max(abs(s), float(path.s[-1])), ex._reference_scale(TRI, {"k": 1.0, "ko": 0.5}))
        row = eps.sel(ep=eps.s.values.tolist().index(s))
        assert float(row.petermann) == pytest.approx(slow["petermann"], rel=1e-5)
        assert abs(float(row.splitting_exponent) - slow["splitting_exponent"]) < 1e-6


def test_direct_dataset_is_the_public_constructors():
    data = {"a": np.array([1.0, 2.0]), "b": np.array([1j, 2.0]), "kind": np.array(["x", "y"], dtype="<U11")}
    attrs = {"lattice": "t", "n": 1}
    got = results._direct_dataset("ep", 2, data, attrs)
    want = xr.Dataset({k: ("ep", v) for k, v in data.items()}, coords={"ep": np.arange(2)}, attrs=attrs)
    xr.testing.assert_identical(got, want)
    assert list(got.data_vars) == list(want.data_vars)
    # an empty result too, and the shared index cannot be changed through a result
    xr.testing.assert_identical(results._direct_dataset("ep", 0, {"a": np.zeros(0)}, {}),
                                xr.Dataset({"a": ("ep", np.zeros(0))}, coords={"ep": np.arange(0)}))
    with pytest.raises((ValueError, TypeError)):
        got["ep"].values[0] = 5
    assert results._direct_dataset("ep", 2, data, attrs)["ep"].values[0] == 0


@pytest.mark.parametrize("lat, fixed", [(TRI, {"k": 1.0}), (ob.honeycomb(), {"k1": 1.0, "k2": 0.3})])
def test_threshold_scan_on_d0_plus_r_d1_matches_the_one_point_reference(lat, fixed):
    # critical_ratio's batched scan runs on D0 + r D1 (two evaluations of D per q); the
    # reference evaluates D afresh at every r, one q at a time (scan + brentq)
    path = ob.bz_path(lat, "GMKG", 24)
    fast = ob.critical_ratio(lat, path, **fixed).values
    from oddbands.exceptional.thresholds import threshold_points
    _, _, flat = threshold_points(lat, path)
    slow = np.array([ex._critical_at(lat, q, fixed, 1e7) for q in flat])
    assert np.array_equal(np.isfinite(fast), np.isfinite(slow)) and np.array_equal(fast == 0, slow == 0)
    ok = np.isfinite(slow) & (slow > 0)
    near = np.hypot(*flat.T) < 1e-3  # Γ, moved 1e-5 |b| along the path
    # both refine to 4 ulps of r; the indicator's rounding differs by a few ulps of ‖D‖²
    np.testing.assert_allclose(fast[ok & ~near], slow[ok & ~near], rtol=1e-12)
    # next to Γ the eigenvalue indicator (m > 2) resolves the acoustic pair, λ ~ 1e-10 ‖D‖,
    # only to ε‖D‖/λ ~ 1e-6 relative, in either route
    np.testing.assert_allclose(fast[ok & near], slow[ok & near], rtol=1e-5)
    if lat is TRI:
        # the closed form itself cancels near Γ (A = O(q²) from 3 - 2cos - ...): compare away from it
        far = ok & (np.hypot(*flat.T) > 1e-2)
        np.testing.assert_allclose(fast[far], tri_rc(flat.T)[far], rtol=1e-12)


def test_mutating_a_result_cannot_change_a_later_one():
    # the result shares only immutable parts (the cached index of "ep"); its data are fresh
    q = np.array([1.0, 0.5])
    first = ob.find_exceptional_points(TRI, "ko", q, (0.3, 1.0), k=1.0)
    want = first.copy(deep=True)
    for name in ("ko", "value", "petermann", "eigenvalue"):
        first[name].values[...] = 0
    first.attrs["bracket"].append(99.0)
    xr.testing.assert_identical(ob.find_exceptional_points(TRI, "ko", q, (0.3, 1.0), k=1.0), want)
    assert ex.real_characteristic_polynomial(TRI) is True


def _complex_route(pair):
    """The same AffinePair with its float route switched off (the complex arithmetic)."""
    slow = affine.AffinePair(*(tuple(complex(u) for u in e) for e in (pair.e0, pair.e1, pair.g0, pair.g1)))
    object.__setattr__(slow, "_real", None)
    return slow


@pytest.mark.parametrize("q", random_q(5))
def test_real_entry_certificate_is_the_complex_one_bit_for_bit(q):
    # a one-site lattice has real D: the certificate runs in floats, and every number it
    # returns must be the complex arithmetic's, exactly (the real parts are the same
    # operations; only moduli are used)
    rc = tri_rc(q)
    fam = scan._constant_family(TRI, "ko", q, (0.5 * rc, 2.0 * rc), {"k": 1.3})
    pair = affine.AffinePair(*fam.affine)
    assert pair._real is not None
    slow = _complex_route(pair)
    xs = scan.scan_points(fam.lo, fam.hi, 401)
    assert np.array_equal(pair.discriminant(xs), slow.discriminant(xs).real)
    for x in (rc, rc * (1 + 1e-9), 0.7 * rc, 1.9 * rc):
        assert pair.verdict(x) == slow.verdict(x)
        assert pair.signatures(x, rc) == slow.signatures(x, rc)
        assert pair.certify(x, rc) == slow.certify(x, rc)


def test_lattice_facts_are_the_value_keyed_ones():
    from oddbands.exceptional.polynomial import real_characteristic_polynomial
    for lat in (TRI, ob.honeycomb(), ob.triangular()):  # a second, equal triangular object too
        facts = affine.lattice_facts(lat)
        assert facts.names == lat.parameters and facts.dim == lat.dim
        assert facts.real == real_characteristic_polynomial(lat)
        assert np.array_equal(facts.generic_q, judge.generic_wavevector(lat))
    assert affine.lattice_facts(ob.triangular()) == affine.lattice_facts(TRI)


def test_compiled_entries_are_compiled_matrices():
    # entries without the (k, m, m) array: the same numbers as the array route
    from oddbands.exceptional.polynomial import compiled_matrices
    for lat, names in ((TRI, ("k", "ko")), (ob.honeycomb(), ("k1", "k2", "ko1", "ko2"))):
        qs = random_q(5)
        values = {n: rng.uniform(-2, 2, 5) for n in names}
        want = compiled_matrices(lat, qs, values).reshape(5, -1).tolist()
        assert affine.compiled_entries(lat, qs, values) == [tuple(r) for r in want]


def test_point_entries_are_compiled_entries_to_a_few_ulps():
    # the float route of a one-point search (math-module D of a one-site lattice) against the
    # numpy route: the same expressions, each sin and product rounded by another library
    # (a few ulps of ‖D‖); a multi-site lattice takes the numpy route itself, bit for bit
    from oddbands.exceptional.polynomial import compiled_matrices
    for lat in (TRI, ob.square(), ob.honeycomb()):
        names = lat.parameters
        qs = np.concatenate([random_q(6), [[0.0, 0.0], [1e-7, -3e-8], [40.0, -25.0]]])
        vals = rng.uniform(-2, 2, (len(qs), len(names)))
        want = compiled_matrices(lat, qs, {n: vals[:, i] for i, n in enumerate(names)}).reshape(len(qs), -1)
        got = np.array(affine.point_entries(lat, [tuple(q) for q in qs], [tuple(v) for v in vals]), complex)
        if lat.dim == 2:
            assert affine.lattice_facts(lat).scalar is not None
            scale = np.abs(vals).max(axis=1, keepdims=True) * 16  # ‖D‖ <= 4 Σ_b ‖K_b‖
            assert np.all(np.abs(got - want) <= 8 * np.finfo(float).eps * scale)
            # near Γ each entry is second order in q: relative accuracy kept there too
            small = np.abs(got[-2]) > 0
            assert np.all(np.abs(got[-2] - want[-2])[small] <= 1e-14 * np.abs(want[-2])[small])
        else:
            assert affine.lattice_facts(lat).scalar is None and np.array_equal(got, want)


# -- the one-point route (a one-site lattice, plain arguments): D0, D1 from one call of the
# coefficient function, no general validators; each against the general route it skips ----
SQUARE = ob.square()


def _general_route(monkeypatch, *args, **kwargs):
    """find_exceptional_points with the one-point route switched off (D evaluated by
    point_entries at five points, the midpoint check, the general validators)."""
    with monkeypatch.context() as m:
        m.setattr(scan, "_point_pair", lambda *a: None)
        return ob.find_exceptional_points(*args, **kwargs)


def tri_rc_mp(q, dps=50):
    """tri_rc in 50-digit mpmath: no cancellation near Γ (A = O(q²) there)."""
    import mpmath as mp
    with mp.workdps(dps):
        qx, qy = mp.mpf(float(q[0])), mp.mpf(float(q[1]))
        s3 = mp.sqrt(3)
        c = mp.cos(qx / 2) * mp.cos(s3 * qy / 2)
        Axx, Ayy = 3 - 2 * mp.cos(qx) - c, 3 - 3 * c
        Axy = s3 * mp.sin(qx / 2) * mp.sin(s3 * qy / 2)
        return float(mp.sqrt(((Axx - Ayy) ** 2 + 4 * Axy**2) / (4 * (Axx * Ayy - Axy**2))))


def square_kc(q, k):
    """Exact threshold of the square lattice: D = [[4k sx², 4ko sy²], [-4ko sx², 4k sy²]]
    (s = sin(q/2)), so (D00 - D11)² + 4 D01 D10 = 16k²(sx² - sy²)² - 64 ko² sx² sy² vanishes at
    |ko| = |k| |sx² - sy²| / (2 |sx sy|)."""
    sx, sy = np.sin(q[0] / 2) ** 2, np.sin(q[1] / 2) ** 2
    return abs(k) * abs(sx - sy) / (2 * np.sqrt(sx * sy))


@pytest.mark.parametrize("lat", [TRI, SQUARE])
def test_one_point_route_is_the_general_route_to_round_off(lat, monkeypatch):
    # the coefficient function and the five point evaluations print the same sin² entries
    # (as Σ_p p C_p instead of D at x = 0 and x = 1): roots agree to a few ulps (a simple zero
    # of the discriminant), κ-derived fields to ε κ² relative (κ² ~ 1e10 at 1e-10 of the EP)
    # the thresholds in closed form: 50-digit mpmath for the triangular lattice (its
    # cos form cancels near Γ in floats), the sin² form of the square one in floats
    exact = (lambda q: 1.3 * tri_rc_mp(q)) if lat is TRI else (lambda q: square_kc(q, 1.3))
    for q in np.concatenate([random_q(6), [[1e-4, 3e-5], [40.0, -25.0]]]):
        rc = exact(q)
        for bracket in ((0.5 * rc, 2 * rc), (-2 * rc, 2 * rc), (1.1 * rc, 3 * rc)):
            assert scan._point_pair(lat, "ko", q, bracket, {"k": 1.3}) is not None  # the route tested
            fast = ob.find_exceptional_points(lat, "ko", q, bracket, k=1.3)
            slow = _general_route(monkeypatch, lat, "ko", q, bracket, k=1.3)
            assert fast.sizes == slow.sizes and fast.attrs == slow.attrs
            assert list(fast.data_vars) == list(slow.data_vars)
            np.testing.assert_allclose(fast.ko, slow.ko, rtol=8 * np.finfo(float).eps)
            np.testing.assert_allclose(np.abs(fast.ko), rc, rtol=1e-13)  # the floor of issue 11
            np.testing.assert_allclose(fast.eigenvalue, slow.eigenvalue, rtol=1e-14)
            np.testing.assert_allclose(fast.splitting_exponent, slow.splitting_exponent, atol=1e-6)
            np.testing.assert_allclose(fast.petermann, slow.petermann, rtol=1e-4)
            assert np.array_equal(fast.kind, slow.kind) and np.array_equal(fast.charge, slow.charge)


def test_one_point_route_scans_any_constant_with_the_others_fixed(monkeypatch):
    # k scanned at fixed ko: D1 = C_k, D0 = ko C_ko; the threshold is ko / r_c
    q = np.array([0.9, -0.4])
    rc = tri_rc(q)
    fast = ob.find_exceptional_points(TRI, "k", q, (0.1, 5.0), ko=0.7)
    slow = _general_route(monkeypatch, TRI, "k", q, (0.1, 5.0), ko=0.7)
    assert fast.sizes["ep"] == 1 and abs(float(fast.k[0]) - 0.7 / rc) <= 1e-13 * 0.7 / rc
    np.testing.assert_allclose(fast.k, slow.k, rtol=8 * np.finfo(float).eps)
    assert fast.attrs == slow.attrs


def test_point_coefficients_sum_to_d():
    # Σ_p p C_p(q) against D by the numpy route, at random q and constants (a few ulps of ‖D‖)
    from oddbands.exceptional.polynomial import compiled_matrices
    for lat in (TRI, SQUARE):
        pc = affine.lattice_facts(lat).coefficients
        names = lat.parameters
        qs = np.concatenate([random_q(5), [[1e-7, -3e-8], [40.0, -25.0]]])
        vals = rng.uniform(-2, 2, (len(qs), len(names)))
        want = compiled_matrices(lat, qs, {n: vals[:, i] for i, n in enumerate(names)}).reshape(len(qs), 4)
        for q, v, w in zip(qs, vals, want):
            C = np.array(pc.at(*q)).reshape(len(names), 4)
            assert np.all(np.abs(v @ C - w) <= 8 * np.finfo(float).eps * 16 * np.abs(v).max())
        g = np.array(pc.at(*judge.generic_wavevector(lat)))
        assert np.array_equal(g, pc.generic)
    assert affine.lattice_facts(ob.honeycomb()).coefficients is None  # 4x4: the general route


@pytest.mark.parametrize("lat, over, q, region, params", [
    (TRI, "ko", [1.0, 0.5], (0.3, 1.0), {"k": 1.0}),  # the one-point route
    (ob.honeycomb(), "ko1", [1.0, 0.5], (0.05, 2.0), {"k1": 1.0, "k2": 0.3, "ko2": 0.09}),  # 4x4: general
])
def test_a_new_q_array_and_a_reused_one_give_the_same_result(lat, over, q, region, params):
    # per-call caches must not make a result depend on whether q is a new object: a new
    # array each call, one array reused, a list, a tuple, a (1, 2) array, after other calls
    q0 = np.array(q)
    first = ob.find_exceptional_points(lat, over, q0, region, **params)
    ob.find_exceptional_points(lat, over, np.array([0.3, 0.2]), region, **params)
    for qq in (q0, np.array(q), list(q), tuple(q), np.array([q]), q0.copy()):
        xr.testing.assert_identical(ob.find_exceptional_points(lat, over, qq, region, **params), first)
    q0[...] = [0.3, 0.2]  # the same array object, changed in place: the new values count
    xr.testing.assert_identical(ob.find_exceptional_points(lat, over, q0, region, **params),
                                ob.find_exceptional_points(lat, over, np.array([0.3, 0.2]), region, **params))


def test_a_new_q_on_a_lattice_without_inversion_symmetry_gives_the_same_result():
    # complex characteristic polynomial: the scan runs only where it is real (a mirror line)
    from test_accuracy import RECT, RECT_P
    fixed = {k: v for k, v in RECT_P.items() if k != "kd1"}
    q0 = np.array([0.74122, 0.0])
    first = ob.find_exceptional_points(RECT, "kd1", q0, (0.5, 1.5), **fixed)
    assert first.sizes["ep"] == 1
    for qq in (q0, np.array([0.74122, 0.0]), [0.74122, 0.0]):
        xr.testing.assert_identical(ob.find_exceptional_points(RECT, "kd1", qq, (0.5, 1.5), **fixed), first)


@pytest.mark.parametrize("q, region, params, error, match", [
    ([np.nan, 0.5], (0.3, 1.0), {"k": 1.0}, ValueError, "non-finite"),
    ([1.0, 0.5, 0.2], (0.3, 1.0), {"k": 1.0}, ValueError, "length 2"),
    ("ab", (0.3, 1.0), {"k": 1.0}, ParameterError, "numeric"),
    ([1.0, 0.5], (1.0, 0.3), {"k": 1.0}, ParameterError, "lo < hi"),
    ([1.0, 0.5], (0.3, np.inf), {"k": 1.0}, ParameterError, "finite"),
    ([1.0, 0.5], None, {"k": 1.0}, ValueError, "bracket"),
    ([1.0, 0.5], (0.3, 1.0), {"k": np.nan}, ParameterError, "non-finite"),
    ([1.0, 0.5], (0.3, 1.0), {"k": True}, ParameterError, "bool"),
    ([1.0, 0.5], (0.3, 1.0), {}, ParameterError, "needs values"),
    ([1.0, 0.5], (0.3, 1.0), {"k": 1.0, "kx": 2.0}, ParameterError, "no parameter"),
])
def test_bad_input_to_a_one_point_search_is_refused_naming_it(q, region, params, error, match):
    with pytest.raises(error, match=match):
        ob.find_exceptional_points(TRI, "ko", q, region, **params)
    with pytest.raises(ValueError, match="vary must be"):
        ob.find_exceptional_points(TRI, "kq", [1.0, 0.5], (0.3, 1.0), k=1.0)


def test_an_integer_q_takes_the_general_route_to_the_same_answer():
    # an int array or huge ints are not "plain": the general validators take them
    assert scan._point_pair(SQUARE, "ko", np.array([1, 2]), (0.01, 5.0), {"k": 1.0}) is None
    a = ob.find_exceptional_points(SQUARE, "ko", np.array([1, 2]), (0.01, 5.0), k=1.0)
    b = ob.find_exceptional_points(SQUARE, "ko", np.array([1.0, 2.0]), (0.01, 5.0), k=1.0)
    assert a.sizes["ep"] == 1
    np.testing.assert_allclose(a.ko, b.ko, rtol=8 * np.finfo(float).eps)
    np.testing.assert_allclose(a.ko, square_kc([1.0, 2.0], 1.0), rtol=1e-13)


def test_scan_roots_from_a_few_values_are_the_full_scans_bit_for_bit():
    # AffinePair.scan_roots evaluates only the scan points around each root of the quadratic
    # and shows the rest keep their sign; where it answers it must be the full scan's answer,
    # exactly. Lattice pairs at random q (near Γ to the far zone) and constants, and
    # small-integer pairs: exact zeros on scan points, double roots, D1 = 0, a linear g
    r = np.random.default_rng(5)
    answered = 0
    cases = []
    for lat in (TRI, SQUARE):
        for _ in range(150):
            q = r.uniform(-4, 4, 2) * 10.0 ** r.integers(-5, 2)
            cases.append((scan._point_pair(lat, "ko", q, (-1.0, 1.0), {"k": r.uniform(-2, 2)})[0],
                          *sorted(r.uniform(-3, 3, 2)), 400))
    for _ in range(1500):
        e = [tuple(float(v) for v in r.integers(-2, 3, 4)) for _ in range(4)]
        lo, hi = sorted(r.choice(np.arange(-4.0, 5.0), 2, replace=False))
        cases.append((affine.AffinePair.of_floats(*e), lo, hi, int(r.choice([4, 8, 40, 400]))))
    for pair, lo, hi, n in cases:
        xs = scan.scan_points(lo, hi, n + 1)
        want = scan._roots_from_scan(xs, pair.discriminant(xs).real, pair.root)
        got = pair.scan_roots(xs)
        assert got == pair.scan_roots(affine.linspace_points(lo, hi, n + 1))  # the array's points
        if got is not None:
            answered += 1
            assert [float(x) for x in got] == [float(x) for x in want], (pair, lo, hi, n)
    assert answered >= 0.95 * len(cases)  # it answers nearly always (not a vacuous check)
    # complex entries, too few points, D = 0: the full scan
    zero = (0.0,) * 4
    assert affine.AffinePair.of_floats(zero, zero, zero, zero).scan_roots(scan.scan_points(0.0, 1.0, 401)) is None
    assert affine.AffinePair(*((1j, 0j, 0j, 0j),) * 4).scan_roots(scan.scan_points(0.0, 1.0, 401)) is None


def test_one_signed_range_check_of_a_quadratic():
    # G = x² - x + c on [0, 1]: its minimum c - 1/4 is at the vertex 0.5, inside (the ends
    # alone would say G >= c); an overflow in G's evaluation is never a sign
    one = affine._one_signed
    assert one((1.0, 0.0, 1.0), 0.0, 1.0, 1e-15, 0.0) == 1.0
    assert one((-1.0, 0.0, -1.0), 0.0, 1.0, 1e-15, 0.0) == -1.0
    assert one((1.0, -1.0, 0.25 + 1e-3), 0.0, 1.0, 1e-15, 0.0) == 1.0
    assert one((1.0, -1.0, 0.25 - 1e-3), 0.0, 1.0, 1e-15, 0.0) == 0
    assert one((1.0, -1.0, 0.25), 0.0, 1.0, 1e-15, 0.0) == 0  # within T of zero: not shown
    assert one((1.0, 0.0, 0.1), 2.0, 3.0, 1e-15, 0.0) == 1.0
    assert one((1e300, 0.0, 1.0), 1e10, 2e10, 1e-15, 0.0) == 0  # A p overflows


def test_linspace_points_are_linspaces():
    # the scan's points one at a time must be numpy.linspace's, bit for bit
    r = np.random.default_rng(8)
    for _ in range(300):
        lo, hi = sorted(r.uniform(-1, 1, 2) * 10.0 ** r.integers(-12, 12, 2))
        n = int(r.integers(2, 900))
        grid = affine.linspace_points(lo, hi, n)
        assert len(grid) == n and [grid.item(k) for k in range(n)] == np.linspace(lo, hi, n).tolist()
    assert affine.linspace_points(0.0, 1.0, 1) is None and affine.linspace_points(0.0, 5e-324, 3) is None


@pytest.mark.parametrize("params", [{"k": 1.0}, {"k": 1}, {"k": 1.999}, {"k": -1.5}, {"k": np.float64(1.25)},
                                    {"k": 0.0}, {"k": 2.0}, {"k": 0.75}, {"k": 3e-200}, {"k": True}, {"k": 2**60}])
def test_the_front_door_shortcut_is_exactly_when_scale_free_passes_the_call_through(params):
    # find_exceptional_points skips scale_free's binding only where the wrapper would call
    # the search unchanged (constants' scale c = 1, lengths' L = 1); the two agree there
    from oddbands._scale import constant_scale, unit_lattice
    from oddbands.exceptional import locate
    try:
        through = constant_scale(TRI, params) == 1 and unit_lattice(TRI)[1] == 1
    except ParameterError:  # (a bool: the search refuses it in its own words)
        through = False
    assert locate._unit_scale(TRI, params) == (through and type(params["k"]) is not bool)
    q, region = np.array([1.0, 0.5]), (0.3, 1.0)
    if type(params["k"]) is bool:  # (not `in (0.0, True)`: 1.0 == True, which skipped the hot call itself)
        for find in (ob.find_exceptional_points, locate._search):  # the same refusal either way
            with pytest.raises(ParameterError, match="^parameter k must be a real number, got the bool True$"):
                find(TRI, "ko", q, region, **params)
        return
    if params["k"] != 0:  # ko's bracket in k's units: the same EP at every scale
        region = tuple(abs(params["k"]) * r for r in region)
    # where the front door takes the shortcut, the shortcut answers (the comparison below is of it)
    assert scan.one_point(TRI, "ko", q, region, 400, params) is not None or not locate._unit_scale(TRI, params)
    xr.testing.assert_identical(ob.find_exceptional_points(TRI, "ko", q, region, **params),
                                locate._search(TRI, "ko", q, region, **params))


@pytest.mark.parametrize("args", [{"region": (0.3, True)}, {"region": (False, 1.0)}, {"n_scan": True},
                                  {"q": [True, 0.5]}, {"q": [1, 0.5]}, {"region": (0, 1)}, {"n_scan": np.int64(400)}])
def test_bools_are_not_plain_numbers_to_the_shortcut(args):
    # True == 1 and hash(True) == hash(1), but a bool is not a number the user meant: the
    # shortcut refuses it (exact type checks), so the wrapped search decides; exact ints it takes
    from oddbands.exceptional import locate
    a = {"q": np.array([1.0, 0.5]), "region": (0.3, 1.0), "n_scan": 400} | args
    takes = all(type(v) is not bool and type(v) is not np.int64 for v in (*a["q"], *a["region"], a["n_scan"]))
    assert (scan.one_point(TRI, "ko", a["q"], a["region"], a["n_scan"], {"k": 1.0}) is not None) == takes
    xr.testing.assert_identical(ob.find_exceptional_points(TRI, "ko", a["q"], a["region"], n_scan=a["n_scan"], k=1.0),
                                locate._search(TRI, "ko", a["q"], a["region"], n_scan=a["n_scan"], k=1.0))


def test_a_hot_call_that_the_shortcut_refuses_goes_the_whole_way():
    # a value for the scanned constant, gamma, mass, a pair of names: the wrapped search decides
    q = np.array([1.0, 0.5])
    with pytest.raises(ParameterError, match="is scanned"):
        ob.find_exceptional_points(TRI, "ko", q, (0.3, 1.0), k=1.0, ko=0.5)
    with pytest.warns(ex.CodimensionWarning):
        assert ob.find_exceptional_points(TRI, ("ko", "k"), q, ((0.3, 1.0), (0.5, 1.5))).sizes["ep"] == 0
    assert ob.find_exceptional_points(TRI, "ko", q, (0.3, 1.0), k=1.0, n_scan=np.int64(400)).sizes["ep"] == 1


@pytest.mark.parametrize("names, n", [(("ko",), 0), (("ko",), 1), (("ko",), 3), (("qx", "qy"), 1), (("qx", "qy"), 2)])
def test_result_from_columns_is_the_public_constructors(names, n):
    # _ep_table fills the Dataset's slots itself: the same object as xr.Dataset(...) from the rows
    r = np.random.default_rng(n)
    floats = [tuple(r.normal(size=len(names) + 4)) for _ in range(n)]
    eigenvalues = [complex(*r.normal(size=2)) for _ in range(n)]
    got = results._ep_table(TRI, names, floats, eigenvalues, [1] * n, {"message": "m"})
    data = {name: ("ep", np.array([f[j] for f in floats], float)) for j, name in enumerate(names)}
    if len(names) == 1:
        data["value"] = data[names[0]]
    data["eigenvalue"] = ("ep", np.array(eigenvalues, complex))
    data["kind"] = ("ep", np.array(["exceptional"] * n, dtype="<U11"))
    for j, name in enumerate(results._FLOAT_FIELDS, len(names)):
        data[name] = ("ep", np.array([f[j] for f in floats], float))
    data["charge"] = ("ep", np.ones(n, int))
    want = xr.Dataset(data, coords={"ep": np.arange(n)},
                      attrs={"lattice": "triangular", "over": " ".join(names), "real_characteristic_polynomial": 1,
                             "conventions": ob.conventions.CONVENTIONS_VERSION, "message": "m"})
    xr.testing.assert_identical(got, want)
    assert list(got.data_vars) == list(want.data_vars) and results._DIRECT_DATASET
    for name in got.data_vars:  # each variable's data is its own
        assert not any(np.shares_memory(got[name].values, got[o].values) for o in got.data_vars if o != name)


def test_a_bracket_far_beyond_the_constants_scale_has_no_ep_and_no_overflow():
    # k = 1e-300 with ko in (0.1, 5): scale_free makes k = 1 and the bracket ~1e300, where
    # the discriminant (~ko²) overflows. D = (k + ko ε) A, so tr² - 4 det vanishes only at
    # |ko| = r_c k (tri_rc), ~1e-300 here: no EP in the bracket, and nothing to reject
    # (the sign of k² X - 4 ko² det A is negative all along it). Warnings are errors here.
    q = np.array([1.0, 0.5])
    assert 0.1 > tri_rc(q) * 1e-300
    for k in (1e-300, 2.0**-996, 1e-200, 1e-150):
        got = ob.find_exceptional_points(TRI, "ko", q, (0.1, 5), k=k)
        assert got.sizes["ep"] == 0 and got.attrs["rejected"] == "[]" and got.attrs["bracket"] == [0.1, 5.0]


@pytest.mark.parametrize("k", [1e-20, 1e-100, 1e-120, 1e-300])
def test_a_wide_bracket_finds_both_roots_at_any_scale(k):
    # ko in (-5, 5) at k: the roots of tr² - 4 det are ±r_c k (closed form), each in a scan
    # interval 400 times narrower than the bracket, which is 1e20…1e300 times r_c k: the
    # splitting over offsets of the bracket's scale is linear, so each is rejected (as at
    # k = 1e-20, no overflow). (Before: 200 Newton halvings left a 1e298-wide interval's root
    # at 1e238; the secant overflowed at 1e-120.) Each root to round-off (a few ulps of r_c)
    q = np.array([1.0, 0.5])
    got = ob.find_exceptional_points(TRI, "ko", q, (-5, 5), k=k)
    rejected = json.loads(got.attrs["rejected"])
    assert got.sizes["ep"] == 0 and [r["reason"] for r in rejected] == ["splitting exponent 1"] * 2
    np.testing.assert_allclose([r["ko"] / k for r in rejected], [-tri_rc(q), tri_rc(q)], rtol=1e-14)


def test_an_ep_at_1e300_is_certified_as_the_same_ep_at_1():
    # D(x) = [[x, x], [x - x0, x]]: tr² - 4 det = 4x(x - x0), a Jordan block at x0 with λ = x0.
    # D is homogeneous, D(x; x0) = x0 D(x/x0; 1), so at x0 = 1e300 (scan values ~1e600:
    # the rescaled scan) the EP is the one at x0 = 1 times x0 and its signatures are the same
    def found(x0):
        e0, e1 = (0.0, 0.0, -x0, 0.0), (1.0, 1.0, 1.0, 1.0)
        pair = affine.AffinePair.of_floats(e0, e1, e0, e1)
        return scan._pair_result(TRI, "ko", pair, 0.5 * x0, 2 * x0, 401, False, {"k": 1.0})
    big, one = found(1e300), found(1.0)
    assert big.sizes["ep"] == one.sizes["ep"] == 1
    np.testing.assert_allclose([big.ko.item() / 1e300, big.eigenvalue.item() / 1e300], [1.0, 1.0], rtol=4e-16)
    # κ is read at x0 + 1e-10 x0: the offset is rounded to ε/1e-10 ~ 2e-6 of itself, κ² ~ 1/offset
    for name in ("splitting_exponent", "petermann", "phase_rigidity", "condition"):
        np.testing.assert_allclose(big[name].item(), one[name].item(), rtol=1e-5, err_msg=name)
    assert abs(big.splitting_exponent.item() - 0.5) < 0.05


def test_sign_changes_of_values_whose_products_overflow():
    # the scan's sign changes come from its signs: values of 1e200 (products 1e400) give
    # those of the same values times 2^-700 (products of normal numbers), with no warning
    xs = np.arange(6.0)
    vals = np.array([1e200, -1e200, -3e250, 0.0, 2e300, np.nan])
    seen = []
    def refine(a, b, ga, gb):
        seen.append((a, b, ga, gb))
        return 0.5 * (a + b)
    assert scan._roots_from_scan(xs, vals, refine) == [0.5, 3.0]
    assert scan._roots_from_scan(xs, vals * 2.0**-700, lambda *a: 0.5 * (a[0] + a[1])) == [0.5, 3.0]
    assert seen == [(0.0, 1.0, 1e200, -1e200)]
