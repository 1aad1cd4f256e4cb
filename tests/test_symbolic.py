"""The symbolic dynamical matrix: exact results, the paper's printed forms, properties."""
import numpy as np
import pytest
import sympy as sp
from helpers import LIBRARY, assert_same_spectrum, is_zero, matrix_is_zero, random_params, translations

import oddbands as ob
from oddbands.lattice import mirrored, rotated
from oddbands.numeric import numeric_dynamical_matrix, reference_dynamical_matrix
from oddbands.symbolic import parameter_symbol

qx, qy = ob.qx, ob.qy
k, ko = parameter_symbol("k"), parameter_symbol("ko")
EPS = sp.Matrix([[0, 1], [-1, 0]])
S3 = sp.sqrt(3)
C = sp.cos(qx / 2) * sp.cos(S3 * qy / 2)


def hand_triangular():
    """By hand: six neighbours at ±e, e in {(1,0), (1/2, √3/2), (-1/2, √3/2)}; each pair
    of opposite bonds gives (k + ko ε) e e^T (2 - 2 cos q·e). Summing:"""
    A = sp.Matrix([
        [3 - 2 * sp.cos(qx) - C, S3 * sp.sin(qx / 2) * sp.sin(S3 * qy / 2)],
        [S3 * sp.sin(qx / 2) * sp.sin(S3 * qy / 2), 3 - 3 * C],
    ])
    return (k * sp.eye(2) + ko * EPS) * A, A


def test_triangular_matrix_equals_independent_hand_derivation():
    hand, _ = hand_triangular()
    assert matrix_is_zero(ob.dynamical_matrix(ob.triangular()) - hand)


def test_paper_printed_triangular_A_matrix_which_entries_are_right():
    """SI Eq. trydyn: D = (k δ + ko ε) A with printed A_xx, A_yy, A_xy."""
    _, A = hand_triangular()
    printed = {
        (0, 0): 3 - 2 * sp.cos(qx) - C,
        (1, 1): 2 - 3 * C,
        (0, 1): S3 * sp.sin(qx / 2) * sp.sin(S3 * qy / 2),
    }
    assert is_zero(printed[0, 0] - A[0, 0])  # A_xx as printed: right
    assert is_zero(printed[0, 1] - A[0, 1])  # A_xy as printed: right
    # A_yy is off by a constant -1: the printed D(0) would not annihilate translations
    assert sp.simplify(printed[1, 1] - A[1, 1]) == -1


def test_paper_closed_form_triangular_spectrum_is_right():
    """Methods "Microscopic spectrum" (k = γ = 1, r = ko/k): printed ω(q) vs eig of D."""
    r = sp.Symbol("r", real=True)
    P = (3 - sp.cos(qx) + sp.cos(2 * qx) - 2 * C - 2 * sp.cos(3 * qx / 2) * sp.cos(S3 * qy / 2)
         - sp.cos(S3 * qy) + 2 * sp.cos(qx) * sp.cos(S3 * qy))
    Q = (-6 + 3 * sp.cos(qx) + 6 * C - 2 * sp.cos(3 * qx / 2) * sp.cos(S3 * qy / 2) - sp.cos(S3 * qy))
    D = ob.dynamical_matrix(ob.triangular()).subs({k: 1, ko: r})
    half_trace = D.trace() / 2
    disc = half_trace**2 - D.det()  # λ = tr/2 ± sqrt(disc), ω = -iλ
    assert is_zero(half_trace - (3 - sp.cos(qx) - 2 * C))  # printed centre: right
    assert is_zero(disc - (P + 3 * r**2 * Q) / 2)  # printed (1/√2){P + 3r²Q}^{1/2}: right
    # and numerically, including the branch of the square root
    f = sp.lambdify((qx, qy, r), [-sp.I * (3 - sp.cos(qx) - 2 * C + s * sp.sqrt(P + 3 * r**2 * Q) / sp.sqrt(2))
                                  for s in (-1, 1)], modules=[{"sqrt": np.emath.sqrt}, "numpy"])
    rng = np.random.default_rng(5)
    for _ in range(20):
        x, y, rr = rng.uniform(-4, 4), rng.uniform(-4, 4), rng.uniform(-2, 2)
        ds = ob.spectrum(ob.triangular(), [x, y], k=1.0, ko=rr)
        assert_same_spectrum(ds.omega.values, np.array(f(x, y, rr), dtype=complex), atol=1e-12)


def test_paper_printed_honeycomb_blocks_which_parts_are_right():
    """SI Eq. hondyn: D = (k1 δ + ko1 ε) B + (k2 δ + ko2 ε) C, printed B and C blocks."""
    lat = ob.honeycomb()
    D = ob.dynamical_matrix(lat)
    k1, ko1, k2, ko2 = (parameter_symbol(n) for n in ("k1", "ko1", "k2", "ko2"))
    # Every entry has the (k δ + ko ε) structure with one geometric factor per family:
    Bg = D.subs({k1: 1, ko1: 0, k2: 0, ko2: 0})
    Cg = D.subs({k1: 0, ko1: 0, k2: 1, ko2: 0})
    M = lambda kk, kko: sp.kronecker_product(sp.eye(2), kk * sp.eye(2) + kko * EPS)  # noqa: E731
    assert matrix_is_zero(D - M(k1, ko1) * Bg - M(k2, ko2) * Cg)
    e = sp.exp(sp.I * qy)
    f = sp.exp(-sp.I * (S3 * qx / 2 - qy / 2))
    B01_printed = sp.Matrix([[-1 - e - 4 * f, S3 * (1 - e)], [S3 * (1 - e), -3 * (1 - e)]]) / 4
    B01 = Bg[0:2, 2:4]
    assert matrix_is_zero(Bg[0:2, 0:2] - sp.Rational(3, 2) * sp.eye(2))  # B^00 = 3/2 δ: right
    assert is_zero(B01[0, 0] - B01_printed[0, 0])  # xx: right
    assert is_zero(B01[0, 1] - B01_printed[0, 1]) and is_zero(B01[1, 0] - B01_printed[1, 0])  # xy: right
    assert is_zero(B01[1, 1] + 3 * (1 + e) / 4)  # yy is -3(1 + e^{iqy})/4 ...
    assert not is_zero(B01[1, 1] - B01_printed[1, 1])  # ... printed -3(1 - e^{iqy})/4: wrong sign
    assert matrix_is_zero(Bg[2:4, 0:2] - B01.H)  # B^10 = (B^01)^†: right
    # C^00 = C^11 is the triangular A of the NNN sublattice, which is rotated: its
    # entries are A with x <-> y swapped in the indices *and* in the arguments.
    _, A = hand_triangular()
    swap = {qx: qy, qy: qx}
    C00 = sp.Matrix([[A[1, 1], A[1, 0]], [A[0, 1], A[0, 0]]]).xreplace(swap)
    assert matrix_is_zero(Cg[0:2, 0:2] - C00) and matrix_is_zero(Cg[2:4, 2:4] - C00)
    printed_C00 = sp.Matrix([[A[1, 1], A[1, 0]], [A[0, 1], A[0, 0]]])  # arguments not swapped
    assert not matrix_is_zero(Cg[0:2, 0:2] - printed_C00)
    assert matrix_is_zero(Cg[0:2, 2:4])  # C^01 = 0: right


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_zero_wavevector_annihilates_rigid_translations(name):
    lat = LIBRARY[name]
    D0 = ob.dynamical_matrix(lat).subs({qx: 0, qy: 0})
    assert matrix_is_zero(D0 * sp.Matrix(translations(lat).astype(int)))


@pytest.mark.parametrize("name", sorted(LIBRARY))
@pytest.mark.parametrize("gauge", ["cell", "site"])
def test_minus_q_is_complex_conjugate(name, gauge):
    D = ob.dynamical_matrix(LIBRARY[name], gauge)
    assert matrix_is_zero(D.xreplace({qx: -qx, qy: -qy}) - D.conjugate())


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_trace_does_not_depend_on_odd_constants(name):
    lat = LIBRARY[name]
    tr = ob.dynamical_matrix(lat).trace()
    for ko_name in lat.families.values():
        assert is_zero(sp.diff(tr, parameter_symbol(ko_name)))


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_linear_in_every_spring_constant(name):
    lat = LIBRARY[name]
    D = ob.dynamical_matrix(lat)
    syms = [parameter_symbol(p) for p in lat.parameters]
    assert matrix_is_zero(D.subs({s: 0 for s in syms}))
    for s in syms:
        for t in syms:
            assert matrix_is_zero(sp.diff(D, s, t))
    rebuilt = sum((s * sp.diff(D, s) for s in syms), sp.zeros(*D.shape))
    assert matrix_is_zero(D - rebuilt)


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_hermitian_positive_semidefinite_without_odd_springs(name):
    lat = LIBRARY[name]
    rng = np.random.default_rng(6)
    f = numeric_dynamical_matrix(lat)
    params = {p: (0.0 if p.startswith("ko") else rng.uniform(0.1, 2)) for p in lat.parameters}
    D = f(rng.uniform(-7, 7, size=(50, 2)), **params)
    np.testing.assert_allclose(D, np.conj(np.swapaxes(D, -1, -2)), atol=1e-14)
    w = np.linalg.eigvalsh(D)  # Hermitian only because every ko = 0 here
    assert w.min() > -1e-13


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_mirror_image_flips_odd_constants(name):
    lat = LIBRARY[name]
    rng = np.random.default_rng(7)
    params = random_params(lat, rng)
    flipped = {p: (-v if p.startswith("ko") else v) for p, v in params.items()}
    P = np.kron(np.eye(lat.n_sites), np.diag([-1.0, 1.0]))
    f, fm = numeric_dynamical_matrix(lat), numeric_dynamical_matrix(mirrored(lat))
    for q in rng.uniform(-6, 6, size=(10, 2)):
        Pq = q * [-1, 1]
        np.testing.assert_allclose(fm(Pq, **params), P @ f(q, **flipped) @ P, atol=1e-13)
    if any(v != 0 for p, v in params.items() if p.startswith("ko")):
        # and the mirror is not a symmetry with the same ko (the lattice is chiral)
        assert not np.allclose(fm(q * [-1, 1], **params), P @ f(q, **params) @ P)


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_rotation_covariance(name):
    lat = LIBRARY[name]
    angle = 0.37
    R = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    Rb = np.kron(np.eye(lat.n_sites), R)
    rng = np.random.default_rng(8)
    params = random_params(lat, rng)
    f, fr = numeric_dynamical_matrix(lat), numeric_dynamical_matrix(rotated(lat, angle))
    for q in rng.uniform(-6, 6, size=(10, 2)):
        np.testing.assert_allclose(fr(R @ q, **params), Rb @ f(q, **params) @ Rb.T, atol=1e-13)


@pytest.mark.parametrize("name", sorted(LIBRARY))
@pytest.mark.parametrize("gauge", ["cell", "site"])
def test_symbolic_lambdified_and_reference_loop_agree(name, gauge):
    lat = LIBRARY[name]
    rng = np.random.default_rng(9)
    D = ob.dynamical_matrix(lat, gauge)
    f = numeric_dynamical_matrix(lat, gauge)
    for _ in range(5):
        q = rng.uniform(-12, 12, size=2)  # beyond the first zone: catches branch slips
        params = random_params(lat, rng, scale=3)
        subs = {qx: q[0], qy: q[1], **{parameter_symbol(p): v for p, v in params.items()}}
        exact = np.array(D.evalf(30, subs=subs).tolist(), dtype=complex)
        np.testing.assert_allclose(f(q, **params), exact, atol=1e-13)
        np.testing.assert_allclose(reference_dynamical_matrix(lat, q, gauge, **params), exact, atol=1e-13)


def test_numeric_broadcasts_over_q_and_parameter_arrays_including_constant_entries():
    lat = ob.honeycomb()
    f = numeric_dynamical_matrix(lat)
    q = np.random.default_rng(10).uniform(-3, 3, size=(4, 3, 2))
    k2 = np.array([0.1, 0.2, 0.3, 0.4, 0.5])[:, None, None]
    D = f(q, k1=1.0, ko1=0.3, k2=k2, ko2=-0.05)
    assert D.shape == (5, 4, 3, 4, 4)
    for i in range(5):
        for j in range(4):
            np.testing.assert_allclose(D[i, j, 2], reference_dynamical_matrix(
                lat, q[j, 2], k1=1.0, ko1=0.3, k2=float(k2[i, 0, 0]), ko2=-0.05), atol=1e-14)
    # constant entries (k1 terms on the diagonal blocks) are broadcast, not scalars
    D1 = f(q, k1=np.ones((5, 1, 1)), ko1=0.0, k2=0.0, ko2=0.0)
    assert D1.shape == (5, 4, 3, 4, 4) and np.all(D1[..., 0, 0] == 1.5)


def test_numeric_object_prints_what_it_was_built_from():
    f = numeric_dynamical_matrix(ob.triangular())
    assert "triangular" in repr(f) and "qx, qy, k, ko" in repr(f)
    assert f.matrix == ob.dynamical_matrix(ob.triangular())
    assert "def " in f.source and "sin" in f.source


@pytest.mark.parametrize("gauge", ["cell", "site", "translations", "real"])
def test_stored_matrix_code_is_lambdify_of_the_symbolic_matrix(gauge, tmp_path, monkeypatch):
    """The code stored on disk (oddbands._matrixcode) is sympy.lambdify's own: the same numbers,
    bit for bit, as a fresh lambdify of the symbolic matrix, whether just written or read back
    by a later lookup; and D(q) itself agrees with the exact matrix evaluated at 30 digits."""
    from oddbands import _matrixcode, fast

    monkeypatch.setenv("ODDBANDS_CACHE_DIR", str(tmp_path))
    lat = ob.kagome()
    if gauge == "real":
        M = fast.real_form(lat)[0]
    elif gauge == "translations":
        from oddbands.symbolic import translation_basis_matrix

        M = translation_basis_matrix(lat)
    else:
        M = ob.dynamical_matrix(lat, gauge)
    dtype = float if gauge == "real" else complex
    written = _matrixcode.stored_matrix(gauge, lat, lambda: M, dtype)
    assert list(tmp_path.glob(f"oddbands_matrix-{gauge}-*.py"))
    built = []
    read = _matrixcode.stored_matrix(gauge, lat, lambda: built.append(1) or M, dtype)
    rng = np.random.default_rng(7)
    q = rng.uniform(-5, 5, (20, 2))
    p = random_params(lat, rng)
    fresh = sp.lambdify(written.args, list(M), modules="numpy", cse=True)
    ref = _matrixcode._fill(fresh(q[:, 0], q[:, 1], *(p[n] for n in written.names)), (20,), M.shape[0], dtype)
    for f in (written, read):
        got = f(q, p)
        assert got.dtype == np.dtype(dtype) and got.tobytes() == ref.tobytes()
    assert not built  # read back: the symbolic matrix was not needed ...
    assert read.matrix == sp.ImmutableMatrix(M) and built  # ... until asked for
    subs = {ob.qx: sp.Rational(7, 10), ob.qy: sp.Rational(-3, 10), **{parameter_symbol(n): sp.Rational(k + 2, 3)
                                                                       for k, n in enumerate(written.names)}}
    exact = np.array(M.evalf(30, subs=subs).tolist(), dtype=complex)
    got = read(np.array([0.7, -0.3]), {n: float(sp.Rational(k + 2, 3)) for k, n in enumerate(written.names)})
    # 1e-14 of the largest entry: a few roundings of O(1) terms, far below any real error
    np.testing.assert_allclose(got, exact, rtol=0, atol=1e-14 * np.abs(exact).max())


def test_stored_matrix_source_imports_only_numpy_functions():
    from oddbands import _matrixcode

    text = _matrixcode.matrix_source(ob.honeycomb(), ob.dynamical_matrix(ob.honeycomb(), "site"), "site")
    imports = [line for line in text.splitlines() if line.startswith(("import", "from"))]
    assert len(imports) == 1 and imports[0].startswith("from numpy import ")
    assert "def func(qx, qy, k1, k2, ko1, ko2):" in text and "SIZE = 4" in text
