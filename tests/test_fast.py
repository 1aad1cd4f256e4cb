"""Fast paths against the general solver and a 50-digit reference."""
import mpmath
import numpy as np
import pytest
import sympy as sp
from helpers import LIBRARY, assert_same_spectrum, random_params

import oddbands as ob
from oddbands.numeric import numeric_dynamical_matrix
from oddbands.symbolic import parameter_symbol
from oddbands import conventions, fast
from oddbands.evaluator import evaluator
from pathlib import Path


def _mp_eigs(lattice, q, params, dps=40):
    D = ob.dynamical_matrix(lattice)
    subs = {ob.qx: sp.Float(q[0], dps), ob.qy: sp.Float(q[1], dps),
            **{parameter_symbol(p): sp.Float(v, dps) for p, v in params.items()}}
    with mpmath.workdps(dps):
        M = mpmath.matrix(D.evalf(dps, subs=subs).tolist())
        return np.array([complex(e) for e in mpmath.eig(M, left=False, right=False)])


@pytest.mark.parametrize("use_numba", [False, pytest.param(True, marks=pytest.mark.skipif(
    not fast.HAVE_NUMBA, reason="numba not installed"))])
def test_closed_form_2x2_against_50_digits_and_the_general_solver(use_numba):
    lat = ob.triangular()
    rng = np.random.default_rng(51)
    q = rng.uniform(-6, 6, size=(400, 2))
    for ko in (0.0, 0.3, 1 / np.sqrt(3), 2.0, 1e6):
        p = {"k": 1.0, "ko": ko}
        lam = fast.eigenvalues_2x2(lat, q, {k: np.float64(v) for k, v in p.items()}, use_numba=use_numba)
        general = ob.spectrum(lat, q, fast=False, **p).eigenvalue.values
        # same band order (conventions item 5) and values to round-off of |λ|
        np.testing.assert_allclose(lam, general, atol=1e-13 * np.abs(general).max())
        for i in range(0, 400, 100):
            assert_same_spectrum(lam[i], _mp_eigs(lat, q[i], p), atol=1e-14 * max(1.0, np.abs(lam[i]).max()))


def test_closed_form_keeps_small_q_accuracy():
    lat = ob.triangular()
    q = 1e-8 * np.array([[0.6, 0.8]])
    lam = fast.eigenvalues_2x2(lat, q, {"k": np.float64(1.0), "ko": np.float64(0.3)})
    ref = _mp_eigs(lat, q[0], {"k": 1.0, "ko": 0.3})
    assert_same_spectrum(lam[0], ref, atol=1e-12 * np.abs(ref).max())


def test_kernel_source_contains_no_user_names():
    lat = ob.Lattice(((1, 0), (0, 1)), (ob.Site("A", (0, 0)),),
                     (ob.Bond("A", "A", (1, 0), "math", "out"), ob.Bond("A", "A", (0, 1), "math", "out")))
    src = fast.kernel_source(lat)
    assert "math.sin" in src and " out" not in src.replace("OUT", "")
    if fast.HAVE_NUMBA:
        lam = fast.eigenvalues_2x2(lat, np.array([[0.3, 1.2]]), {"math": np.float64(1.0), "out": np.float64(0.4)})
        ref = ob.spectrum(lat, [0.3, 1.2], fast=False, math=1.0, out=0.4).eigenvalue.values
        np.testing.assert_allclose(lam[0], ref, atol=1e-14)


@pytest.mark.parametrize("name", ["honeycomb", "honeycomb-nn", "kagome"])
def test_real_form_of_inversion_symmetric_lattices(name):
    lat = LIBRARY[name]
    assert fast.inversion_permutation(lat) is not None
    Dr, S = fast.real_form(lat)
    assert all(e.is_real is not False and sp.im(e) == 0 for e in Dr)
    rng = np.random.default_rng(52)
    params = random_params(lat, rng)
    q = rng.uniform(-5, 5, size=(60, 2))
    f = numeric_dynamical_matrix(lat, "site")
    Snum = np.array(S.evalf(), dtype=complex)
    Dreal = fast.real_matrices(lat, q, {k: np.float64(v) for k, v in params.items()})
    np.testing.assert_allclose(Snum @ Dreal @ np.linalg.inv(Snum), f(q, **params), atol=1e-13)
    a = ob.spectrum(lat, q, vectors=True, **params)
    b = ob.spectrum(lat, q, vectors=True, fast=False, **params)
    for i in range(len(q)):
        assert_same_spectrum(a.eigenvalue.values[i], b.eigenvalue.values[i], atol=1e-12)
    D = numeric_dynamical_matrix(lat)(q, **params)
    np.testing.assert_allclose(D @ a.right.values, a.right.values * a.eigenvalue.values[:, None, :], atol=1e-11)


def test_no_real_form_without_inversion():
    base = ob.honeycomb()
    bonds = [b if b.k == "k1" else ob.Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}") for b in base.bonds]
    lat = ob.Lattice(base.vectors, base.sites, bonds, name="staggered")
    assert fast.inversion_permutation(lat) is None
    with pytest.raises(ValueError, match="no inversion"):
        fast.real_form(lat)
    # and the spectrum falls back to the general solver
    p = dict(k1=1.0, ko1=0.2, k2A=0.3, ko2A=0.25, k2B=0.3, ko2B=-0.1)
    a = ob.spectrum(lat, [[0.4, 1.1]], **p).eigenvalue.values
    b = ob.spectrum(lat, [[0.4, 1.1]], fast=False, **p).eigenvalue.values
    np.testing.assert_array_equal(a, b)


def test_threaded_chunks_equal_one_chunk(monkeypatch):
    import sys

    mod = sys.modules["oddbands.spectra"]
    lat = ob.honeycomb()
    p = dict(k1=1.0, k2=0.3, ko1=0.3, ko2=0.09)
    q = np.random.default_rng(53).uniform(-5, 5, size=(3000, 2))
    ref = ob.spectrum(lat, q, **p).eigenvalue.values
    monkeypatch.setattr(mod, "CHUNK", 256)
    monkeypatch.setattr(mod, "THREADS", 2)
    np.testing.assert_array_equal(ob.spectrum(lat, q, **p).eigenvalue.values, ref)


def _routes(lat, q, p, gamma):
    """λ, ω, bound of the closed form by each route: numpy blocks, the kernel's Python source
    (a few points at a time), and the compiled kernel (if numba is installed)."""
    ev = evaluator(lat)
    routes = {"numpy": ev.eigenvalues_2x2(q, p, gamma=gamma, bound=True, use_numba=False)}
    parts = [ev.eigenvalues_2x2(q[i:i + 2], p, gamma=gamma, bound=True, use_numba=False) for i in range(0, len(q), 2)]
    routes["python"] = tuple(np.concatenate([x[k] for x in parts]) for k in range(3))
    if fast.HAVE_NUMBA:
        routes["numba"] = ev.eigenvalues_2x2(q, p, gamma=gamma, bound=True, use_numba=True)
    return routes


#: every one-site lattice of the library (the square ones' B2 holds 4th powers, printed as
#: products on every route), with its constants as functions of the activity ko
_ONE_SITE = {
    "triangular": (ob.triangular, lambda ko: {"k": 1.0, "ko": ko}),
    "square": (ob.square, lambda ko: {"k": 1.0, "ko": ko}),
    "square-diagonals": (lambda: ob.square(diagonals=True),
                         lambda ko: {"k1": 1.0, "ko1": ko, "k2": 0.4, "ko2": -0.7 * ko}),
}


@pytest.mark.parametrize("name", sorted(_ONE_SITE))
def test_fused_bound_equals_the_unfused_error_bound_on_every_route(name):
    from oddbands.accuracy import error_bound

    make, constants = _ONE_SITE[name]
    lat = make()
    rng = np.random.default_rng(54)
    q = rng.uniform(-6, 6, size=(2000, 2))
    for ko in (0.0, 0.3, 2.0):
        p = {n: np.float64(v) for n, v in constants(ko).items()}
        routes = _routes(lat, q, p, 1.7)
        lam, om, bnd = routes["numpy"]
        # the unfused bound (accuracy.error_bound: numeric D, condition_2x2, backward_error)
        # evaluates the same formula from D's entries in another order; away from an EP
        # (|Disc| ~ T², checked) the two agree to a few ulps of κ and η
        ref = error_bound(lat, q, constants(ko), lam)
        np.testing.assert_allclose(bnd, ref, rtol=1e-11)
        # ω = -iλ/γ by a multiply with 1/γ: within one rounding of the division
        np.testing.assert_allclose(om, -1j * lam / 1.7, rtol=4 * np.finfo(float).eps, atol=0)
        for name, (l2, o2, b2) in routes.items():  # every route computes the same bits
            np.testing.assert_array_equal(l2, lam, err_msg=name)
            np.testing.assert_array_equal(o2, om, err_msg=name)
            np.testing.assert_array_equal(b2, bnd, err_msg=name)


@pytest.mark.parametrize("name", sorted(_ONE_SITE))
def test_fused_bound_covers_the_underflow_of_disc_and_det_at_tiny_q(name):
    # D ~ q², so Disc, Det ~ q⁴ underflow for |q| <~ 1e-77 (the plain roots lost all digits, λ = 0
    # for an exact 5e-201 at |q| = 1e-100, now recomputed from scaled entries: see
    # test_tiny_q_eigenvalues_from_the_scaled_discriminant_match_60_digits) while η ∝ S ~ q² does
    # not see it: the bound keeps its floor there. Every route must give the
    # same bits and a bound covering the 60-digit error (sympy evalf: adaptive precision); at
    # |q| = 1e-200 (D itself underflows to 0) a positive bound; Γ itself stays exact (bound 0)
    make, constants = _ONE_SITE[name]
    lat = make()
    r = np.array([1e-60, 1e-100, 1e-150, 1e-160, 1e-200, 1e-300])
    q = r[:, None] * np.array([0.8, 0.6]) * np.array([[1.0, 1.0], [1.0, -1.0]])[:, None, :]
    q = np.concatenate([[[0.0, 0.0]], q.reshape(-1, 2)])
    for ko in (0.0, 0.3, 2.0):
        p = {n: np.float64(v) for n, v in constants(ko).items()}
        routes = _routes(lat, q, p, 1.7)
        lam, _, bnd = routes["numpy"]
        for route, (l2, _, b2) in routes.items():
            np.testing.assert_array_equal(l2, lam, err_msg=route)
            np.testing.assert_array_equal(b2, bnd, err_msg=route)
        assert np.all(bnd[0] == 0) and np.all(bnd[1:] > 0), bnd
        for i, qi in enumerate(q):
            ref = _mp_eigs(lat, qi, constants(ko), 60)
            err = np.array([np.min(np.abs(ref - x)) for x in lam[i]])
            assert np.all(err <= bnd[i]), (qi, ko, lam[i], ref, err, bnd[i])
        big = r[:, None].repeat(2, 1).T.reshape(-1) >= 1e-60  # no underflow: the bound stays tight
        assert np.all(bnd[1:][big].max() <= 1e-12 * np.abs(lam[1:][big]).max())


def test_spectrum_bound_is_the_fused_one_and_covers_the_error_at_an_ep():
    from oddbands.accuracy import error_bound

    lat = ob.triangular()
    q0 = np.array([1.0, 0.5])
    A = numeric_dynamical_matrix(lat)(q0, k=1.0, ko=0.0)
    rc = float(np.sqrt(((A[0, 0] - A[1, 1]) ** 2 + 4 * A[0, 1] ** 2) / (4 * np.linalg.det(A))).real)
    for ko in (rc * (1 - 1e-6), rc):  # near and at the EP of Eq. (closed form r_c)
        ds = ob.spectrum(lat, q0, k=1.0, ko=ko)
        lam = ds.eigenvalue.values
        err = np.abs(np.sort_complex(lam) - np.sort_complex(_mp_eigs(lat, q0, {"k": 1.0, "ko": ko}, 60)))
        assert np.all(err <= ds.error_bound.values) and np.all(np.isfinite(ds.error_bound.values))
        unfused = error_bound(lat, q0[None], {"k": 1.0, "ko": ko}, lam[None])[0]
        # at the EP the bound is the square-root regime, a formula of |Disc| ≈ 0: both routes
        # evaluate it from their own rounding of Disc, so only the order of magnitude is shared
        np.testing.assert_allclose(ds.error_bound.values, unfused, rtol=0.5)


def test_evaluator_says_what_it_was_built_from():
    tri = evaluator(ob.triangular())
    text = repr(tri)
    assert "triangular" in text and "sites=1" in text and "bonds=3" in text and "closed-form 2x2" in text
    assert tri.key in text and "ko" in tri.describe() and "bond A->A" in tri.describe()
    assert evaluator(ob.honeycomb()).path == "real form"
    base = ob.honeycomb()
    bonds = [b if b.k == "k1" else ob.Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}") for b in base.bonds]
    assert evaluator(ob.Lattice(base.vectors, base.sites, bonds, name="staggered")).path == "general"
    assert evaluator(ob.triangular()) is tri  # one per (lattice, gauge)


def test_validation_is_the_ground_floor():
    import subprocess
    import sys

    code = ("import sys, oddbands.validation; "
            "print(sorted(m for m in sys.modules if m.startswith('oddbands') or m == 'sympy'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert set(eval(out)) <= {"oddbands", "oddbands.conventions", "oddbands.validation", "oddbands._cache"}  # noqa: S307


@pytest.mark.parametrize("name", sorted(_ONE_SITE))
def test_the_disk_cache_serves_the_source_the_generator_writes_now(name):
    # the key hashes the generator (this module's printers) and sympy's version: a file
    # generated by an older printer (x**4 rounded by pow) is never loaded for a newer one
    lat = _ONE_SITE[name][0]()
    source = fast.source_2x2(lat)
    mod, on_disk = fast.generated_module("2x2", lat, lambda: source)
    if not on_disk:
        pytest.skip("cache directory not writable")
    from pathlib import Path

    head, _, body = Path(mod.__file__).read_text().partition("\n")
    assert body == source and head.startswith("# oddbands sha256 ")  # its digest line, then the text
    assert "**" not in source  # every power a chain of products (or a sqrt call)


@pytest.mark.parametrize("damage", ["edited", "emptied", "unstamped"])
def test_a_damaged_cache_file_is_regenerated_not_executed(damage, tmp_path, monkeypatch):
    """A stored file that is not the generator's text (a body returning zeros, an empty file, a
    file without its digest line) is never run: a fresh load warns, regenerates it and serves
    the generated numbers; the file is then the generator's again."""
    import sys

    monkeypatch.setenv("ODDBANDS_CACHE_DIR", str(tmp_path))
    lat = ob.triangular()
    source = "def value():\n    return 1.5\n"
    kind = f"digest-test-{damage}"  # a module name of its own (sys.modules is per process)
    mod, on_disk = fast.generated_module(kind, lat, lambda: source)
    assert on_disk and mod.value() == 1.5
    path = Path(mod.__file__)
    text = path.read_text()
    bad = {"edited": text.replace("1.5", "0.0"), "emptied": "", "unstamped": source.replace("1.5", "0.0")}[damage]
    path.write_text(bad)
    monkeypatch.delitem(sys.modules, mod.__name__)  # a fresh process's load
    assert fast.stored_module(kind, lat) is None  # the read-only lookup refuses it too
    with pytest.warns(RuntimeWarning, match="does not match its digest"):
        again, on_disk = fast.generated_module(kind, lat, lambda: source)
    assert on_disk and again.value() == 1.5 and path.read_text() == text
    monkeypatch.delitem(sys.modules, again.__name__)
    assert fast.stored_module(kind, lat).value() == 1.5  # a good file loads silently


def test_a_tampered_stored_matrix_is_regenerated_with_the_right_numbers(tmp_path, monkeypatch):
    """review 5: replacing the stored honeycomb D(q) by a function returning zeros made a later
    process return 0j. Now the digest fails and D(q) is regenerated: a fresh lambdify's bits."""
    import sys

    from oddbands import _matrixcode

    monkeypatch.setenv("ODDBANDS_CACHE_DIR", str(tmp_path))
    lat = ob.honeycomb()
    M = ob.dynamical_matrix(lat, "site")
    _matrixcode.stored_matrix("site", lat, lambda: M)
    (path,) = tmp_path.glob("oddbands_matrix-site-*.py")
    head, _, body = path.read_text().partition("\n")
    path.write_text(head + "\n" + body.replace("def func(", "def func(*a):\n    return [0j] * 16\n\n\ndef _old("))
    monkeypatch.delitem(sys.modules, path.stem)
    with pytest.warns(RuntimeWarning, match="does not match its digest"):
        f = _matrixcode.stored_matrix("site", lat, lambda: M)
    rng = np.random.default_rng(3)
    q = rng.uniform(-4, 4, (6, 2))
    p = random_params(lat, rng)
    fresh = sp.lambdify(f.args, list(M), modules="numpy", cse=True)
    want = np.array([np.broadcast_to(e, (6,)) for e in fresh(q[:, 0], q[:, 1], *(p[n] for n in f.names))])
    got = f(q, p)
    assert got.reshape(6, 16).T.tobytes() == want.astype(complex).tobytes()
    assert np.abs(got).max() > 0.1


def test_a_shared_evaluator_cannot_be_changed():
    lat = ob.triangular()
    ev = evaluator(lat)
    # one object however the gauge is given (the default is the cell gauge)
    assert ev is evaluator(lat, "cell") is evaluator(lat, gauge="cell") is evaluator(lat, gauge=conventions.DEFAULT_GAUGE)
    assert evaluator(lat, "site") is not ev and evaluator(lat, "site").gauge == "site"
    with pytest.raises(ValueError, match="gauge"):
        evaluator(lat, "Cell")
    for name, value in [("names", ("ko", "k")), ("path", "general"), ("gauge", "site"), ("_compiled", {})]:
        with pytest.raises(AttributeError, match="immutable"):
            setattr(ev, name, value)
    with pytest.raises(AttributeError, match="immutable"):
        del ev.names
    assert ev.names == ("k", "ko")
    # and later results are right: at M with k = 1, k^o = 1/2, tr D = 8k and
    # det D = 12(k² + k^o²), so λ = 3 and 5 exactly
    lam = ob.bands(lat, "GM", 5, k=1.0, ko=0.5).eigenvalue.values[-1]
    np.testing.assert_allclose(lam, [3, 5], rtol=1e-14, atol=1e-14)


def test_one_bands_call_lambdifies_each_matrix_once(monkeypatch):
    from oddbands.evaluator import bloch

    calls = []
    lambdify = bloch._lambdify

    def counting(lattice, kind, build, dtype=complex):
        calls.append((lattice, kind, dtype))
        return lambdify(lattice, kind, build, dtype)

    monkeypatch.setattr(bloch, "_lambdify", counting)
    # geometries no other test builds (fresh cache entries): kagome (real form) and a
    # honeycomb with staggered second springs (no inversion: the general route, which asks
    # for D both as compiled_matrix(lat) and compiled_matrix(lat, gauge))
    base = ob.honeycomb(1.2345)
    bonds = [b if b.k == "k1" else ob.Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}") for b in base.bonds]
    stag = ob.Lattice(base.vectors, base.sites, bonds, name="staggered")
    assert evaluator(stag).path == "general"
    for lat in (ob.kagome(1.2345), stag):
        ob.bands(lat, "GMKG", 12, **random_params(lat, np.random.default_rng(3)))
    assert calls and len(calls) == len(set(calls)), [(c[0].name, c[2]) for c in calls]


TWIN_SCRIPT = r"""
import numpy as np, oddbands as ob
from oddbands import accuracy, _realkernel
from oddbands.evaluator import bloch
lat = ob.{name}()
ev = bloch.evaluator(lat)
rng = np.random.default_rng(5)
N = 300
q = rng.uniform(-4, 4, (N, 2))
q[:60] *= 10.0 ** rng.uniform(-8, -2, (60, 1))  # near Gamma: the SLOW flag and tiny eigenvalues
p = {{n: rng.uniform(0.2, 1.5, N) for n in lat.parameters}}
qb, pargs = ev._kernel_args(q, p, (N,))
mod = bloch._module_real(lat)[0]
twin = _realkernel.make_twin(mod)  # before numba compiles the callees: pure Python throughout
res = []
for kern in (twin, bloch.real_kernel(lat, parallel=False)):
    L, B, O, F = np.empty((N, lat.dim), complex), np.empty((N, lat.dim)), np.empty((N, lat.dim), complex), np.zeros(N, np.uint8)
    kern(qb, *pargs, accuracy.SLOW_RTOL, accuracy.KAPPA_CHEAP, L, B, True, O, 1 / 1.3, True, F)
    res.append(b"".join(a.tobytes() for a in (L, B, O, F)))
print(res[0] == res[1], len(res[0]))
"""


@pytest.mark.parametrize("name", ["honeycomb", pytest.param("kagome", marks=pytest.mark.slow)])
def test_python_twin_of_the_real_kernel_gives_the_compiled_bits(name):
    """A fresh process's first small calls run the generated kernel in Python (no numba
    start-up); every output (λ, bound, ω, flags) must be bitwise the compiled kernel's, so
    results do not depend on which route ran."""
    import os
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-c", TWIN_SCRIPT.format(name=name)], capture_output=True, text=True,
                         timeout=600, env=dict(os.environ),  # the session's kernel cache: warm or cold, the same bits
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split()[0] == "True"


@pytest.mark.parametrize("name", ["honeycomb", "kagome"])
def test_stored_real_form_constants_are_the_derived_ones(name):
    """The permutation and S written into the kernel module (read by a warm process instead of
    sympy) satisfy D* = P D P at random q and equal S of the sympy real form bit for bit."""
    from oddbands.evaluator import bloch

    lat = getattr(ob, name)()
    bloch.real_kernel(lat, parallel=False)  # the module is generated (or on disk)
    from oddbands import _realkernel

    mod = fast.stored_module(_realkernel.source_key(), lat)
    assert mod is not None
    P = np.kron(np.eye(lat.n_sites)[list(mod.PERMUTATION)], np.eye(2))
    rng = np.random.default_rng(11)
    p = {n: rng.uniform(0.3, 1.7) for n in lat.parameters}
    D = numeric_dynamical_matrix(lat, gauge="site")(rng.uniform(-4, 4, (5, 2)), **p)
    np.testing.assert_allclose(np.conj(D), P @ D @ P, atol=1e-13 * np.abs(D).max())
    S = np.array(fast.real_form(lat)[1].evalf(), dtype=complex)
    assert np.array(mod.SIMILARITY, dtype=complex).tobytes() == S.tobytes()
    assert fast.similarity(lat).tobytes() == S.tobytes()


@pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed")
def test_numba_cache_files_are_named_by_every_callee_file():
    """numba's cache=True checks only the stamp of a function's own file, but stores machine
    code with its callees from other files compiled in: the near-Γ kernel and the small
    eigensolver name their cache files (numba: by the qualname) with a digest of all of them,
    so an edit of conventions.sort_row or _smalleig._adjugate_norm cannot load stale code."""
    from oddbands import _nearkernel, _realkernel, _smalleig

    batch = _nearkernel._compiled()
    tag = _realkernel.source_key().removeprefix("real-")
    assert batch.py_func.__qualname__ == f"_batch__{tag}"
    assert all(getattr(_nearkernel, n).py_func.__qualname__ == f"{n}__{tag}" for n in _nearkernel._HELPERS)
    assert batch.py_func.__code__ is _nearkernel._batch.py_func.__code__ if hasattr(_nearkernel._batch, "py_func") \
        else batch.py_func.__code__ is _nearkernel._batch.__code__
    # the key of the near-Γ kernel covers the files of its callees (a sha of their bytes)
    import hashlib

    here = Path(_realkernel.__file__).parent
    files = ["_realkernel.py", "_francis.py", "_francis4.py", "_smalleig.py", "accuracy.py", "conventions.py"]
    assert tag == hashlib.sha256(b"".join((here / f).read_bytes() for f in files)).hexdigest()[:16]
    small = _smalleig.callee_tag(("_francis.py", "_francis4.py", "_smalleig.py"))
    assert _smalleig._compiled()["eig_serial"].py_func.__qualname__ == f"_batch_serial__{small}"
    from oddbands import _francis

    assert all(getattr(_francis, n).py_func.__qualname__ == f"{n}__{small}" for n in _francis.SCALAR)


@pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("name", sorted(_ONE_SITE))
def test_fused_sweep_equals_the_checked_route_bitwise(name):
    # spectrum's large plain sweeps check and copy q inside the compiled pass (_sweep2x2);
    # the result must be the general route's (grid, then eigenvalues_2x2), bit for bit and
    # Dataset for Dataset, at block boundaries and for every thread count
    import numba

    from oddbands import _layout, spectra

    make, params = _ONE_SITE[name]
    lat, p = make(), params(0.6)
    rng = np.random.default_rng(11)
    n = 3 * fast.KERNEL_BLOCK + 17  # a partial last block
    q = rng.uniform(-6, 6, (n, 2))
    q[:5] = [[0.0, 0.0], [1e-9, 0.0], [1e-200, -1e-200], [40.0, 7.0], [-3.0, 1e-12]]
    g = _layout.grid(lat, q, p)
    raw = spectra._compute(lat, g, vectors=False, gamma=2.5, gauge="cell", accurate_gamma=True, omega=True,
                           use_fast=True, bound=True)
    ref = spectra._assemble(lat, g, raw, "cell", 2.5)
    before = numba.get_num_threads()
    try:
        for threads in sorted({1, before}):
            numba.set_num_threads(threads)
            got = ob.spectrum(lat, q, gamma=2.5, **p)
            assert got.identical(ref)
            for v in ("eigenvalue", "omega", "error_bound", "qx", "qy"):
                np.testing.assert_array_equal(got[v].values, ref[v].values)
    finally:
        numba.set_num_threads(before)
    # the sweep owns its wavevectors: writing the caller's array afterwards changes nothing
    got = ob.spectrum(lat, q, **p)
    q[7] = 0.0
    assert not np.shares_memory(got.qx.values, q) and got.qx.values[7] != 0.0
    ro = q.copy()
    ro.flags.writeable = False  # read-only down to its owner: used in place
    assert np.shares_memory(ob.spectrum(lat, ro, **p).qx.values, ro)
    # without omega and bound, the same eigenvalues
    np.testing.assert_array_equal(ob.spectrum(lat, q, omega=False, error_bound=False, **p).eigenvalue.values,
                                  ob.spectrum(lat, q, **p).eigenvalue.values)


@pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_fused_sweep_refuses_non_finite_wavevectors(bad):
    # the finiteness check moved into the kernel: a non-finite entry anywhere (first, last,
    # mid-block, either component) still raises the general route's error
    lat = ob.triangular()
    q = np.random.default_rng(12).uniform(-5, 5, (2 * fast.KERNEL_BLOCK + 3, 2))
    for i, j in [(0, 0), (len(q) - 1, 1), (fast.KERNEL_BLOCK + 5, 1)]:
        qq = q.copy()
        qq[i, j] = bad
        with pytest.raises(ValueError, match="wavevectors contain non-finite values"):
            ob.spectrum(lat, qq, k=1.0, ko=0.5)


@pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed")
def test_parallel_fused_sweep_refuses_non_finite_wavevectors(monkeypatch):
    # the parallel kernel sums each block's count (NBAD += BAD over prange blocks): a NaN or
    # inf in the first, a middle or the last block must still reach the caller, at 2 threads
    # where there are 2 (the test above is below PARALLEL_MIN: serial kernel only)
    import numba

    if fast._FORKED:
        pytest.skip("a forked process never runs the parallel kernel")
    lat = ob.triangular()
    n = fast.PARALLEL_MIN + 3
    q = np.random.default_rng(13).uniform(-5, 5, (n, 2))
    chosen = []
    real = fast.use_parallel
    monkeypatch.setattr(fast, "use_parallel", lambda m: chosen.append(real(m)) or chosen[-1])
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        mid = (n // fast.KERNEL_BLOCK // 2) * fast.KERNEL_BLOCK + 17
        for bad in (np.nan, np.inf, -np.inf):
            for i, j in [(0, 0), (mid, 1), (n - 1, 0), (n - 1, 1)]:
                qq = q.copy()
                qq[i, j] = bad
                with pytest.raises(ValueError, match="wavevectors contain non-finite values"):
                    ob.spectrum(lat, qq, k=1.0, ko=0.5)
        ob.spectrum(lat, q, k=1.0, ko=0.5)  # and a finite sweep of the same length passes
    finally:
        numba.set_num_threads(before)
    # every call above took the prange kernel, compiled parallel
    assert chosen and all(chosen)
    assert evaluator(lat)._kernel(True).targetoptions["parallel"]


@pytest.mark.parametrize("name", sorted(_ONE_SITE))
def test_tiny_q_eigenvalues_from_the_scaled_discriminant_match_60_digits(name):
    # below |q| ~ 1e-77 Disc and Det (~q⁴) underflow: the plain formula returned λ = 0 for an
    # exact ~1e-200. D's entries (~q²) scaled by a power of two into [0.5, 1) give T, Disc,
    # Det without underflow, the roots scaled back exactly: full relative accuracy while q² is
    # a normal float (|q| >~ 1e-154), and λ = 0 below 1e-162 where the exact value (~q²) is
    # below the smallest subnormal itself. Every route the same bits.
    # The bound: while S >= SCALED_MIN_S (|q| >~ 1e-144 here) the plain bound of the scaled
    # entries times 2^E (exact scalings, entries from normal floats), so it claims ~15 digits
    # like at ordinary q (it must hold against 60 digits); below, the underflow fallback
    # (>= max|λ|: no digit claimed, and still a bound)
    make, constants = _ONE_SITE[name]
    lat = make()
    r = np.array([1e-80, 1e-100, 1e-140, 1e-150, 1e-300])
    dirs = np.array([[0.8, 0.6], [0.8, -0.6], [-0.28, 0.96]])
    q = (r[:, None, None] * dirs[None]).reshape(-1, 2)
    for ko in (0.0, 0.3, 2.0):
        p = {n: np.float64(v) for n, v in constants(ko).items()}
        routes = _routes(lat, q, p, 1.7)
        lam, _, bnd = routes["numpy"]
        for route, (l2, o2, b2) in routes.items():
            np.testing.assert_array_equal(l2, lam, err_msg=route)
            np.testing.assert_array_equal(o2, routes["numpy"][1], err_msg=route)
            np.testing.assert_array_equal(b2, bnd, err_msg=route)
        s = evaluator(lat).module.block(q[:, 0], q[:, 1], *(p[n] for n in lat.parameters))[4]
        for i, qi in enumerate(q):
            ref = _mp_eigs(lat, qi, constants(ko), 60)
            err = np.array([np.min(np.abs(ref - x)) for x in lam[i]])
            assert np.all(err <= bnd[i]), (qi, ko, err, bnd[i])
            if np.hypot(*qi) >= 1e-150:
                # κ of the direction's A (D ≈ q² A) is modest for these ko: 1e-11 of max |λ|
                assert err.max() <= 1e-11 * np.abs(ref).max(), (qi, ko, lam[i], ref)
            else:  # the exact λ (~1e-600) rounds to 0
                assert np.all(ref == 0) and np.all(lam[i] == 0), (qi, lam[i], ref)
            if s[i] >= fast.SCALED_MIN_S:  # measured ~1e-14 (κ modest, η = 8εS ~ 2e-15 |λ|)
                assert 0 < bnd[i, 0] <= 1e-10 * np.abs(ref).max(), (qi, ko, bnd[i], ref)
            else:
                assert bnd[i, 0] >= np.abs(lam[i]).max(), (qi, ko, bnd[i], lam[i])
        assert np.sum(s >= fast.SCALED_MIN_S) == 9  # 1e-80, 1e-100, 1e-140: the scaled bound ran


@pytest.mark.parametrize("name", sorted(_ONE_SITE))
def test_tiny_q_branch_leaves_ordinary_q_bitwise(name):
    # the scaled branch runs only where S < UNDERFLOW_S: everywhere else λ is the plain stable
    # formula of the symbolic T, Disc, Det (fast._roots_numpy of the generated block), bit for
    # bit, on every route; |q| log-uniform down to 1e-60 and random points of the zone
    make, constants = _ONE_SITE[name]
    lat = make()
    rng = np.random.default_rng(57)
    u = rng.normal(size=(600, 2))
    q = np.concatenate([rng.uniform(-6, 6, (600, 2)), u / np.hypot(*u.T)[:, None] * 10 ** rng.uniform(-60, 0, (600, 1))])
    for ko in (0.0, 0.7):
        p = {n: np.float64(v) for n, v in constants(ko).items()}
        mod = evaluator(lat).module
        T, disc, det, _, s = (np.broadcast_to(np.asarray(x, float), (len(q),))
                              for x in mod.block(q[:, 0], q[:, 1], *(p[n] for n in lat.parameters)))
        assert np.all(s >= fast.UNDERFLOW_S)
        plain = fast._roots_numpy(T, disc, det)
        for route, (lam, _, _) in _routes(lat, q, p, 1.0).items():
            np.testing.assert_array_equal(lam, plain, err_msg=route)
