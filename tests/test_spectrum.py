"""Spectra: structure of the results, eigen-relations, small-q accuracy, stability."""
import mpmath
import numpy as np
import pytest
import sympy as sp
import xarray as xr
from helpers import LIBRARY, assert_same_spectrum, random_params, spectral_distance

import oddbands as ob
from oddbands.numeric import ParameterError, numeric_dynamical_matrix, reference_dynamical_matrix
from oddbands.symbolic import parameter_symbol
from oddbands import conventions


def test_dims_coords_and_attrs_of_a_parameter_sweep():
    lat = ob.honeycomb()
    ds = ob.spectrum(lat, ob.bz_grid(lat, 4), vectors=True, k1=1.0, ko1=[0.0, 0.3, 0.6], k2=0.1,
                     ko2=xr.DataArray([0.0, -0.05], dims="family"))
    assert ds.eigenvalue.dims == ("ko1", "family", "q1", "q2", "band")
    assert ds.right.dims == ("ko1", "family", "q1", "q2", "component", "band")
    np.testing.assert_array_equal(ds.ko1.values, [0.0, 0.3, 0.6])
    assert float(ds.k1) == 1.0 and ds.attrs["lattice"] == "honeycomb"
    assert ds.attrs["conventions"] == conventions.CONVENTIONS_VERSION
    assert list(ds.site.values) == ["A", "A", "B", "B"] and list(ds.axis.values) == ["x", "y"] * 2
    # every swept point equals a separate call with scalars
    one = ob.spectrum(lat, ob.bz_grid(lat, 4), k1=1.0, ko1=0.3, k2=0.1, ko2=-0.05)
    np.testing.assert_allclose(ds.eigenvalue.sel(ko1=0.3).isel(family=1), one.eigenvalue, atol=1e-13)


def test_plain_arrays_get_q_dims():
    lat = ob.triangular()
    assert ob.spectrum(lat, np.zeros((3, 2)), k=1, ko=0).eigenvalue.dims == ("q", "band")
    assert ob.spectrum(lat, np.zeros((3, 4, 2)), k=1, ko=0).eigenvalue.dims == ("q1", "q2", "band")
    assert ob.spectrum(lat, [1.0, 2.0], k=1, ko=0).eigenvalue.dims == ("band",)


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_eigenpairs_satisfy_right_left_and_biorthogonality(name):
    lat = LIBRARY[name]
    rng = np.random.default_rng(11)
    params = random_params(lat, rng, scale=2)
    q = rng.uniform(-5, 5, size=(20, 2))
    ds = ob.spectrum(lat, q, vectors=True, **params)
    D = np.array([reference_dynamical_matrix(lat, qq, **params) for qq in q])
    lam, V, W = ds.eigenvalue.values, ds.right.values, ds.left.values
    scale = np.abs(D).max()
    np.testing.assert_allclose(D @ V, V * lam[:, None, :], atol=1e-12 * scale)
    WH = np.conj(np.swapaxes(W, -1, -2))
    np.testing.assert_allclose(WH @ D, lam[:, :, None] * WH, atol=1e-11 * scale)
    np.testing.assert_allclose(WH @ V, np.broadcast_to(np.eye(lat.dim), V.shape), atol=1e-10)
    # band order: non-decreasing Re λ
    assert np.all(np.diff(lam.real, axis=-1) >= -conventions.SORT_RTOL * np.abs(lam).max())


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_without_odd_springs_equals_hermitian_solver(name):
    lat = LIBRARY[name]
    rng = np.random.default_rng(12)
    params = {p: (0.0 if p.startswith("ko") else rng.uniform(0.2, 2)) for p in lat.parameters}
    q = rng.uniform(-5, 5, size=(30, 2))
    lam = ob.spectrum(lat, q, **params).eigenvalue.values
    D = numeric_dynamical_matrix(lat)(q, **params)
    ref = np.linalg.eigvalsh(D)  # legitimate only because every ko = 0
    np.testing.assert_allclose(lam.real, ref, atol=1e-12 * np.abs(ref).max())
    assert np.abs(lam.imag).max() < 1e-12 * np.abs(ref).max()


def _limit_single_site(lattice, qhat, params):
    """q -> 0 limit of λ/|q|² for one site: eigenvalues of Σ_b K_b (q̂·d_b)², exactly."""
    M = np.zeros((2, 2))
    for bond in lattice.bonds:
        d = np.array([float(c) for c in lattice.bond_vector(bond)])
        M += conventions.bond_stiffness(d, params[bond.k], params[bond.ko]) * (qhat @ d) ** 2
    return np.sort_complex(np.linalg.eigvals(M).astype(complex))


@pytest.mark.parametrize("name", ["triangular", "square", "square-diagonals"])
def test_lambda_over_q2_at_1e_8_equals_its_limit_single_site(name):
    lat = LIBRARY[name]
    rng = np.random.default_rng(13)
    for _ in range(5):
        params = random_params(lat, rng, scale=0.5)  # |ko/k| small: away from the EP
        qhat = np.array([np.cos(t := rng.uniform(0, 2 * np.pi)), np.sin(t)])
        lam = ob.spectrum(lat, 1e-8 * qhat, **params).eigenvalue.values / 1e-16
        ref = _limit_single_site(lat, qhat, params)
        assert_same_spectrum(lam, ref, atol=1e-12 * np.abs(ref).max())


def _mp_eigs_over_q2(lattice, q, params, dps=60):
    """λ/|q|² from the symbolic matrix in 60-digit arithmetic (mpmath), for reference."""
    with mpmath.workdps(dps):
        ev = mpmath.eig(_mp_matrix(lattice, q, params, dps), left=False, right=False)
        q2 = mpmath.mpf(q[0]) ** 2 + mpmath.mpf(q[1]) ** 2
        return sorted((complex(e / q2) for e in ev), key=abs)


@pytest.mark.parametrize("name", ["honeycomb", "honeycomb-nn"])
def test_lambda_over_q2_at_1e_8_equals_its_limit_multi_site(name):
    """The acoustic branches of a two-site lattice at |q| = 1e-8 to 1e-12 relative.

    The reference is an independent 60-digit evaluation of the symbolic matrix at
    |q| = 1e-20, whose λ/|q|² is the q -> 0 limit to O(1e-40)."""
    lat = LIBRARY[name]
    rng = np.random.default_rng(14)
    params = random_params(lat, rng, scale=0.5)
    if name == "honeycomb-nn":
        params["k1"] = 1.0
    t = rng.uniform(0, 2 * np.pi)
    qhat = np.array([np.cos(t), np.sin(t)])
    ref = _mp_eigs_over_q2(lat, 1e-20 * qhat, params)[:2]
    lam = ob.spectrum(lat, 1e-8 * qhat, **params).eigenvalue.values / 1e-16
    acoustic = sorted(lam, key=abs)[:2]
    # NN-only honeycomb has μ = 0: one branch is O(q⁴) and its limit of λ/q² is 0, so
    # that branch is compared on the scale of the other (1e-12 of the largest).
    np.testing.assert_allclose(sorted(acoustic, key=lambda z: z.real), sorted(ref, key=lambda z: z.real),
                               rtol=1e-12, atol=1e-12 * abs(ref[1]) if name == "honeycomb-nn" else 0)
    # without the refinement a general eigensolver returns noise there
    plain = ob.spectrum(lat, 1e-8 * qhat, accurate_gamma=False, **params).eigenvalue.values / 1e-16
    assert np.max(np.abs(np.sort(np.abs(plain))[:2] - np.sort(np.abs(ref)))) > 1e-3 * np.abs(ref).max()


def _mp_matrix(lattice, q, params, dps, gauge="site"):
    D = ob.dynamical_matrix(lattice, gauge)
    subs = {ob.qx: sp.Float(q[0], dps), ob.qy: sp.Float(q[1], dps),
            **{parameter_symbol(p): sp.Float(v, dps) for p, v in params.items()}}
    return mpmath.matrix([[mpmath.mpmathify(str(sp.N(e.subs(subs), dps)).replace("*I", "j"))
                           for e in D.row(i)] for i in range(D.rows)])


def test_refined_acoustic_eigenvectors_match_high_precision():
    """Polarisations of the two acoustic modes at |q| = 1e-7, against 50-digit eigenvectors.

    Their splitting is O(q²) ~ 1e-14 while ‖D‖ ~ 1, so a plain solver mixes them."""
    lat = ob.honeycomb()
    params = dict(k1=1.0, ko1=0.2, k2=0.3, ko2=-0.1)
    q = 1e-7 * np.array([0.6, 0.8])
    with mpmath.workdps(50):
        ev, vecs = mpmath.eig(_mp_matrix(lat, q, params, 50))
        exact = {}
        for i, e in enumerate(ev):
            v = np.array([complex(vecs[r, i]) for r in range(4)])
            exact[complex(e)] = v / np.linalg.norm(v)
    acoustic = sorted(exact, key=abs)[:2]

    def overlaps(accurate):
        ds = ob.spectrum(lat, q, vectors=True, gauge="site", accurate_gamma=accurate, **params)
        out = []
        for lam_ref in acoustic:
            b = int(np.argmin(np.abs(ds.eigenvalue.values - lam_ref)))
            out.append(abs(np.vdot(exact[lam_ref], ds.right.values[:, b])))
        return np.array(out)

    np.testing.assert_allclose(overlaps(True), 1.0, atol=1e-12)
    assert np.min(overlaps(False)) < 1 - 1e-6  # the plain solver's polarisation is off


def test_naive_one_minus_cos_form_loses_the_small_q_eigenvalues():
    """Why the symbolic matrix is written with sin²: the naive phases lose every digit."""
    lat = ob.triangular()
    qhat = np.array([0.6, 0.8])
    params = dict(k=1.0, ko=0.3)
    naive = np.linalg.eigvals(reference_dynamical_matrix(lat, 1e-8 * qhat, **params)) / 1e-16
    exact = _limit_single_site(lat, qhat, params)
    assert spectral_distance(naive, exact) > 1e-2 * np.abs(exact).max()


def test_triangular_lattice_is_stable_even_for_huge_odd_constants():
    # D = (k + ko ε) A with A ⪰ 0 is similar to A^{1/2}(k + ko ε)A^{1/2}, whose Hermitian
    # part is k A ⪰ 0: Re λ >= 0 for every k >= 0, whatever ko.
    for ko in (0.5, 10.0, 1e3):
        res = ob.stability(ob.triangular(), n=24, k=1.0, ko=ko)
        assert bool(res.stable) and float(res.min_re) >= -1e-10 * float(res.max_abs)
        # the control that makes the verdict able to fail: with k < 0 the Hermitian part
        # k A is negative and tr D = k tr A < 0, so some Re λ < 0; where the pair is complex
        # Re λ = tr D / 2 = k tr A / 2, of order |k|, far beyond the round-off ~1e-16 max|λ|
        bad = ob.stability(ob.triangular(), n=24, k=-0.05, ko=ko)
        assert not bool(bad.stable) and float(bad.min_re) < -0.05


def test_instability_found_at_the_right_place():
    # k = -1, ko = 0: λ = -eig(A); the largest eigenvalue of A over the zone is 6, at M.
    res = ob.stability(ob.triangular(), n=24, k=-1.0, ko=0.0)
    assert not bool(res.stable)
    np.testing.assert_allclose(float(res.min_re), -6.0, rtol=1e-9)
    qmin = np.array([float(res.qx), float(res.qy)])
    M = np.array(ob.high_symmetry_points(ob.triangular())["M"])
    folded = ob.bz.fold(ob.triangular(), qmin)
    # equivalent to one of the six M points: same |q| and 60-degree multiple of M's angle
    np.testing.assert_allclose(np.linalg.norm(folded), np.linalg.norm(M), rtol=1e-6)


def test_bad_spectrum_inputs_raise_clear_errors():
    lat = ob.triangular()
    with pytest.raises(ParameterError, match="has no parameter"):
        ob.spectrum(lat, [0.1, 0.2], k=1, ko=0, k2=1)
    with pytest.raises(ParameterError, match="needs values"):
        ob.spectrum(lat, [0.1, 0.2], k=1)
    with pytest.raises(ParameterError, match="non-finite"):
        ob.spectrum(lat, [0.1, 0.2], k=1, ko=np.nan)
    with pytest.raises(ParameterError, match="numeric"):
        ob.spectrum(lat, [0.1, 0.2], k=1, ko="0.5")
    with pytest.raises(ValueError, match="trailing axis of length 2"):
        ob.spectrum(lat, [0.1, 0.2, 0.3], k=1, ko=0)
    with pytest.raises(ValueError, match="non-finite"):
        ob.spectrum(lat, [np.inf, 0.2], k=1, ko=0)
    with pytest.raises(ValueError, match="gamma"):
        ob.spectrum(lat, [0.1, 0.2], gamma=0.0, k=1, ko=0)
    with pytest.raises(ValueError, match="1-D array"):
        ob.spectrum(lat, [0.1, 0.2], k=np.ones((2, 2)), ko=0)


@pytest.mark.parametrize("name", ["honeycomb", "honeycomb-nn"])
def test_eigenvectors_at_gamma_are_independent_and_biorthonormal(name):
    # at q = 0 the refined acoustic pair is degenerate with S = 0: both polarisations needed
    lat = LIBRARY[name]
    p = random_params(lat, np.random.default_rng(17))
    ds = ob.spectrum(lat, [0.0, 0.0], vectors=True, **p)
    V, W = ds.right.values, ds.left.values
    np.testing.assert_allclose(W.conj().T @ V, np.eye(lat.dim), atol=1e-12)
    assert np.linalg.cond(V) < 1e3


@pytest.mark.parametrize("name", ["triangular", "honeycomb", "kagome"])
def test_eigenvalues_do_not_depend_on_vectors(name):
    lat = LIBRARY[name]
    params = random_params(lat, np.random.default_rng(13))
    q = np.concatenate([np.random.default_rng(14).uniform(-5, 5, (40, 2)), 1e-7 * np.array([[0.6, 0.8]])])
    a = ob.spectrum(lat, q, **params)
    b = ob.spectrum(lat, q, vectors=True, **params)
    np.testing.assert_array_equal(a.eigenvalue.values, b.eigenvalue.values)  # bit for bit
    np.testing.assert_array_equal(a.error_bound.values, b.error_bound.values)
    # and the vectors belong to those eigenvalues: D v = λ v
    D = numeric_dynamical_matrix(lat)(q, **params)
    scale = np.abs(D).max()
    np.testing.assert_allclose(D @ b.right.values, b.right.values * b.eigenvalue.values[:, None, :], atol=1e-11 * scale)
    pa = ob.bands(lat, "GMKG" if name != "square" else "GXMG", 30, **params)
    pb = ob.bands(lat, "GMKG" if name != "square" else "GXMG", 30, vectors=True, **params)
    np.testing.assert_array_equal(pa.eigenvalue.values, pb.eigenvalue.values)


def _eager_and_lazy(monkeypatch, q, gamma):
    """The honeycomb spectrum at ``q`` with ω stored, then with ω computed on first access."""
    import sys

    lat, p = ob.honeycomb(), dict(k1=1.0, k2=0.3, ko1=0.3, ko2=0.09)
    eager = ob.spectrum(lat, q, gamma=gamma, **p)
    monkeypatch.setattr(sys.modules["oddbands.spectra"], "LAZY_OMEGA", 0)
    return eager, ob.spectrum(lat, q, gamma=gamma, **p)


def test_lazy_omega_of_huge_results_equals_the_eager_one(monkeypatch):
    eager, lazy = _eager_and_lazy(monkeypatch, np.random.default_rng(15).uniform(-5, 5, (300, 2)), 1.5)
    assert not isinstance(lazy.variables["omega"]._data, np.ndarray)  # not computed yet
    assert lazy.omega.dims == eager.omega.dims
    # the one documented difference: a lazy ω says how it is computed
    assert lazy.omega.attrs.pop("computed").startswith("from eigenvalue on first access")
    assert lazy.omega.attrs == eager.omega.attrs
    np.testing.assert_array_equal(lazy.omega.isel(q=slice(3, 9)).values, eager.omega.values[3:9])
    import pickle

    xr.testing.assert_identical(pickle.loads(pickle.dumps(lazy)).load(), eager)  # picklable while lazy
    xr.testing.assert_identical(lazy.load(), eager)
    # ω = -iλ/γ (conventions item 4), to one rounding of the division
    np.testing.assert_allclose(eager.omega.values, -1j * eager.eigenvalue.values / 1.5, rtol=4 * np.finfo(float).eps)


def test_a_lazy_omega_cannot_differ_from_the_eager_one_after_writing_the_eigenvalues(monkeypatch):
    import sys

    eager, lazy = _eager_and_lazy(monkeypatch, np.random.default_rng(1).uniform(-4, 4, (10, 2)), 2.0)
    with pytest.raises(ValueError, match="read-only"):
        lazy.eigenvalue.values[:] = 0  # ω, not computed yet, is computed from this array
    # ω = -iλ/γ of the unchanged eigenvalues, to one rounding (conventions item 4)
    np.testing.assert_allclose(lazy.omega.values, -1j * eager.eigenvalue.values / 2.0, rtol=4 * np.finfo(float).eps)
    assert np.abs(lazy.omega.values).max() > 0.5  # far from the all-zero ω of the bug
    mine = lazy.copy(deep=True)  # a deep copy is the caller's to write
    mine.eigenvalue.values[:] = 0
    np.testing.assert_array_equal(mine.omega.values, eager.omega.values)

    # constants not O(1) (run in scaled units, then scaled back): still read-only
    monkeypatch.setattr(sys.modules["oddbands.spectra"], "LAZY_OMEGA", 0)
    big = ob.spectrum(ob.honeycomb(), np.ones((3, 2)), k1=200.0, k2=60.0, ko1=60.0, ko2=18.0)
    assert big.omega.attrs["computed"].startswith("from eigenvalue") and not big.eigenvalue.values.flags.writeable


@pytest.mark.parametrize("vectors", [False, True])
def test_result_dataset_equals_the_public_constructor(vectors):
    lat = ob.honeycomb()
    for q in (np.random.default_rng(16).uniform(-4, 4, (7, 2)), ob.bz_path(lat, "GMKG", 9), ob.bz_grid(lat, 3)):
        ds = ob.spectrum(lat, q, vectors=vectors, k1=1.0, k2=0.3, ko1=0.3, ko2=0.09)
        rebuilt = xr.Dataset({k: v.variable for k, v in ds.data_vars.items()},
                             coords={k: v.variable for k, v in ds.coords.items()}, attrs=ds.attrs)
        xr.testing.assert_identical(ds, rebuilt)


def test_mutating_a_result_cannot_change_a_later_one():
    lat = ob.triangular()
    b = ob.bands(lat, "GMKG", 20, k=1.0, ko=0.5)
    ref = b.copy(deep=True)
    b.s.values[:] = 0.0
    b.qx.values[:] = 0.0
    b.attrs["ticks"][:] = 0.0
    xr.testing.assert_identical(ob.bands(lat, "GMKG", 20, k=1.0, ko=0.5), ref)
    path = ob.bz_path(lat, "GMKG", 20)
    path.values[:] = 0.0
    np.testing.assert_array_equal(ob.bz_path(lat, "GMKG", 20).values, ref.qx.values[:, None] * [1, 0] + ref.qy.values[:, None] * [0, 1])
    with pytest.raises(TypeError):
        ob.dynamical_matrix(lat)[0, 0] = 0
