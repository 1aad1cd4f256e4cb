"""Start-up: lazy imports and the on-disk kernel cache (no timings: those are benchmarks)."""
import importlib
import pathlib
import subprocess
import sys
import types
import warnings

import pytest

import oddbands as ob


def _run(code, **env):
    import os
    full = {**os.environ, **env}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          env=full, cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__)))).stdout


FRONT_DOOR = (
    "triangular", "honeycomb", "square", "kagome", "Lattice", "Site", "Bond", "dynamical_matrix", "qx", "qy",
    "high_symmetry_points", "bz_path", "bz_grid", "spectrum", "bands", "stability", "find_exceptional_points",
    "critical_ratio", "wave_fraction", "classify", "real_characteristic_polynomial", "cauchy_born", "check",
    "plot_bands", "plane_wave_frequency", "uniaxial_compression", "work_cycle", "strip", "edge_threshold",
    "spectral_winding", "open_spectrum", "inertial_spectrum", "inertial_stability",
)
PACKAGE = pathlib.Path(ob.__file__).parent


def _submodule_names():
    """Every module and subpackage in the oddbands directory, found on disk."""
    return sorted({p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
                  | {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()})


def test_import_loads_no_heavy_dependency():
    out = _run("import sys, oddbands; print(' '.join(m for m in ('sympy', 'xarray', 'scipy', 'numba', "
               "'matplotlib', 'oddbands.checks') if m in sys.modules))")
    assert out.strip() == ""


def test_the_front_door_is_exactly_the_decided_names():
    assert sorted(ob.__all__) == sorted(("conventions",) + FRONT_DOOR)
    assert dir(ob) == sorted(ob.__all__ + ["__version__"])


def test_every_front_door_name_resolves_to_what_its_module_defines_without_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in FRONT_DOOR:
            value = getattr(ob, name)
            assert not isinstance(value, types.ModuleType), name
            assert value is getattr(importlib.import_module(f"oddbands.{ob._FRONT[name]}"), name)
        assert ob.conventions is importlib.import_module("oddbands.conventions")


@pytest.mark.parametrize("name", sorted(ob._DEPRECATED))
def test_every_deprecated_name_warns_naming_its_home_and_is_the_same_object(name):
    home = ob._DEPRECATED[name]
    with pytest.warns(DeprecationWarning, match=rf"oddbands\.{name} is deprecated; use oddbands\.{home}\.{name}"):
        value = getattr(ob, name)
    assert value is getattr(importlib.import_module(f"oddbands.{home}"), name)
    with pytest.warns(DeprecationWarning):  # every use warns, not only the first
        getattr(ob, name)
    assert name not in dir(ob) and name not in ob.__all__


@pytest.mark.parametrize("name", ["run", "ParameterError", "Strip"])
def test_from_import_of_a_deprecated_name_warns_once(name):
    # `from oddbands import run` looks the name up twice (the import system's hasattr probe,
    # then the statement's own getattr): one statement, one warning, pointing at the statement
    ns = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        exec(compile(f"from oddbands import {name}", "user_code.py", "exec"), ns)
    assert [(w.category, w.filename) for w in caught] == [(DeprecationWarning, "user_code.py")]
    assert ns[name] is getattr(importlib.import_module(f"oddbands.{ob._DEPRECATED[name]}"), name)


def test_every_submodule_is_an_attribute_by_the_generic_rule():
    names = _submodule_names()
    assert {"spectra", "moduli", "storage", "dynamics", "exceptional", "checks", "edges"} <= set(names)
    for name in names:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert getattr(ob, name) is importlib.import_module(f"oddbands.{name}"), name
        # only a deprecated alias (io, and shims other modules leave for one release) may
        # warn, and then only that it is deprecated
        for w in caught:
            assert w.category is DeprecationWarning and str(w.message).startswith(f"oddbands.{name} is deprecated"), \
                (name, str(w.message))
    with pytest.raises(AttributeError, match="no attribute 'not_a_module'"):
        ob.not_a_module


def test_no_public_name_is_also_a_submodule_and_imports_do_not_rebind_them():
    clashes = (set(FRONT_DOOR) | set(ob._DEPRECATED)) & set(_submodule_names())
    assert not clashes, f"a module named like a public name would shadow it: {sorted(clashes)}"
    import oddbands.spectra  # noqa: F401  (binding a submodule must not shadow a function)
    import oddbands.moduli  # noqa: F401
    for name in FRONT_DOOR:
        assert not isinstance(getattr(ob, name), types.ModuleType), name


def test_io_is_a_deprecated_alias_of_storage():
    out = _run("import warnings, sys\n"
               "with warnings.catch_warnings(record=True) as w:\n"
               "    warnings.simplefilter('always')\n"
               "    import oddbands.io as old\n"
               "import oddbands.storage as new\n"
               "print([str(x.message) for x in w if x.category is DeprecationWarning])\n"
               "print(all(getattr(old, n) is getattr(new, n) for n in new.__all__), old.__all__ == new.__all__)\n")
    warned, same = out.strip().splitlines()
    assert warned == "['oddbands.io is deprecated; use oddbands.storage']"
    assert same == "True True"


FORK_SCRIPT = r"""
import multiprocessing as mp, numpy as np, oddbands as ob
from oddbands import fast
tri, hc = ob.triangular(), ob.honeycomb()
q = np.random.default_rng(0).uniform(-4, 4, (fast.PARALLEL_MIN + 10, 2))
# the parent starts numba's threads (GNU OpenMP) and LAPACK's before forking
parent = ob.spectrum(tri, q, k=1.0, ko=0.5).eigenvalue.values
ob.spectrum(hc, q[:2000], k1=1.0, k2=0.3, ko1=0.3, ko2=0.09)


def child(i):
    a = ob.spectrum(tri, q, k=1.0, ko=0.5).eigenvalue.values
    b = ob.spectrum(hc, q[:50], k1=1.0, k2=0.3, ko1=0.3, ko2=0.09).eigenvalue.values
    return float(np.abs(a - parent).max()), b.shape


with mp.get_context("fork").Pool(2) as pool:
    res = pool.map_async(child, range(2)).get(timeout=120)
print(res)
"""


def test_fork_pool_after_a_parallel_sweep_returns():
    """A fork Pool after a parallel (OpenMP) sweep: children run the serial kernels and
    reproduce the parent's eigenvalues bit for bit; the timeout makes a hang a failure.
    The session's kernel cache is shared (not a cold one: the point is the fork, not the cache)."""
    import os

    res = subprocess.run([sys.executable, "-c", FORK_SCRIPT], capture_output=True, text=True, timeout=300,
                         env=dict(os.environ),
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert res.returncode == 0, res.stderr[-2000:]
    assert "[(0.0, (50, 4)), (0.0, (50, 4))]" in res.stdout


def test_kernel_cache_is_written_keyed_and_reloaded(tmp_path):
    """The generated 2x2 source is written once per lattice; a fresh process loads it (no
    new file) and its eigenvalues equal the general solver's on D(q) itself."""
    import os

    code = ("import numpy as np, oddbands as ob\n"
            "q = np.random.default_rng(1).uniform(-4, 4, (3000, 2))\n"
            "a = ob.spectrum(ob.triangular(), q, k=1.0, ko=0.7).eigenvalue.values\n"
            "b = ob.spectrum(ob.triangular(), q, k=1.0, ko=0.7, fast=False).eigenvalue.values\n"
            "print(np.abs(a - b).max() / np.abs(b).max())\n")
    env = {"ODDBANDS_CACHE_DIR": str(tmp_path)}
    first = float(_run(code, **env))
    files = sorted(p.name for p in tmp_path.glob("*.py"))
    # the 2x2 kernel's source, and the stored code of D(q) that fast=False ran (oddbands._matrixcode)
    assert len(files) == 2 and files[0].startswith("oddbands_2x2_") and files[1].startswith("oddbands_matrix-cell-")
    # numba's machine code cached beside it, or under $NUMBA_CACHE_DIR in a folder named after it
    numba_dir = os.environ.get("NUMBA_CACHE_DIR")
    cached = (pathlib.Path(numba_dir).glob(f"{tmp_path.name}_*/oddbands_2x2_*.nbi") if numba_dir
              else tmp_path.glob("__pycache__/oddbands_2x2_*.nbi"))
    assert any(cached)
    second = float(_run(code, **env))
    assert sorted(p.name for p in tmp_path.glob("*.py")) == files
    # general complex eig against the closed form: both within a few ulps of max|λ|
    assert first == second and first < 1e-14
    # one point: the source is written (and run by Python) without compiling it
    _run("import oddbands as ob; ob.spectrum(ob.square(), [[0.3, 0.1]], k=1.0, ko=0.2)", **env)
    assert len(list(tmp_path.glob("oddbands_2x2_*.py"))) == 2  # another lattice, another key


def test_unwritable_cache_directory_falls_back_to_memory(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    out = _run("import numpy as np, oddbands as ob\n"
               "q = np.random.default_rng(2).uniform(-4, 4, (400, 2))\n"
               "a = ob.spectrum(ob.triangular(), q, k=1.0, ko=0.3).eigenvalue.values\n"
               "b = ob.spectrum(ob.triangular(), q, k=1.0, ko=0.3, fast=False).eigenvalue.values\n"
               "print(np.abs(a - b).max() / np.abs(b).max())\n", ODDBANDS_CACHE_DIR=str(blocker / "sub"))
    assert float(out) < 1e-14


def test_serial_parallel_and_numpy_paths_agree():
    import numpy as np

    from oddbands import fast
    lat = ob.triangular()
    q = np.random.default_rng(3).uniform(-5, 5, (5000, 2))
    p = {"k": 1.0, "ko": np.linspace(0, 2, 5000)}
    ref = fast.eigenvalues_2x2(lat, q, p, use_numba=False)
    if fast.HAVE_NUMBA:
        for parallel in (False, True):
            out = np.empty((5000, 2), complex)
            om = np.empty((5000, 2), complex)
            fast._kernel(lat, parallel)(q[:, 0], q[:, 1], np.ones(1), 0, p["ko"], 1, 2.0, out, om, True)
            np.testing.assert_array_equal(out, ref)
            np.testing.assert_array_equal(om, -1j * ref / 2.0)


def test_every_third_party_import_is_a_declared_dependency():
    """Each module the package imports from outside the standard library is named in
    pyproject.toml (required or in an extra): nothing works only by accident of what
    another dependency happens to pull in."""
    import ast
    import re
    import tomllib

    root = pathlib.Path(__file__).resolve().parents[1]
    meta = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    declared = meta["dependencies"] + [d for extra in meta["optional-dependencies"].values() for d in extra]
    import_name = {"pillow": "PIL"}  # distribution name -> import name, where they differ
    names = {import_name.get(n, n) for n in (re.match(r"[A-Za-z0-9_.-]+", d).group(0).lower() for d in declared)}
    imported = {}
    for path in (root / "oddbands").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                mods = [node.module]
            else:
                continue
            for m in mods:
                top = m.split(".")[0]
                if top not in sys.stdlib_module_names and top != "oddbands":
                    imported.setdefault(top, path.name)
    undeclared = {m: f for m, f in imported.items() if m not in names}
    assert not undeclared, f"imported but not declared in pyproject.toml: {undeclared}"
    assert {"numpy", "contourpy", "numba"} <= set(imported)  # the scan sees lazy imports too


LIBRARY_WITHOUT_SYMPY = r"""
import pickle, sys
import oddbands as ob
lats = [ob.triangular(), ob.honeycomb(), ob.honeycomb(nnn=False), ob.square(), ob.square(diagonals=True), ob.kagome()]
info = [(l.name, l.n_sites, l.dim, l.parameters, l.float_vectors().sum(), l.float_positions().sum(), hash(l),
         l.exact_text()) for l in lats]  # the body of fast.lattice_key (fast itself imports sympy)
assert len({*lats}) == 6 and ob.honeycomb() == ob.honeycomb() and ob.honeycomb(1) != ob.honeycomb(2)
pickle.loads(pickle.dumps(lats))
print(' '.join(m for m in ('sympy', 'dask') if m in sys.modules))
"""


def test_library_lattices_their_keys_and_float_geometry_need_no_sympy():
    """A library lattice's name, sizes, parameters, float geometry, hash, equality, pickle and
    kernel key come from the factory call: sympy (~0.3 s) is not imported for them."""
    assert _run(LIBRARY_WITHOUT_SYMPY).strip() == ""


#: what a first triangular spectrum on a warm cache has no use for: the symbolic and compiled
#: routes (the kernel's first points run as Python), scipy, dask, and the package's zone paths,
#: zone scan and error-bound modules (loaded by bands, stability and larger calls)
NOT_FOR_A_FIRST_SPECTRUM = ("sympy", "numba", "scipy", "dask", "oddbands.bz", "oddbands._least_stable",
                            "oddbands.accuracy")

FIRST_CALLS = rf"""
import sys, oddbands as ob
ob.spectrum(ob.triangular(), [[0.7, 0.3]], k=1.0, ko=0.5)
after_spectrum = [m for m in {NOT_FOR_A_FIRST_SPECTRUM!r} if m in sys.modules]
ob.bands(ob.triangular(), "GMKG", 20, k=1.0, ko=0.5)
after_triangular = [m for m in ('sympy', 'dask') if m in sys.modules]
ob.bands(ob.honeycomb(), "GMKG", 20, k1=1.0, k2=0.3, ko1=0.3, ko2=0.09)
print(' '.join(after_triangular) + '|' + ' '.join(m for m in ('dask',) if m in sys.modules)
      + '|' + ' '.join(after_spectrum))
"""


@pytest.fixture(scope="module")
def first_calls_warm():
    """FIRST_CALLS in a fresh process whose kernel cache is warm: run once to fill the
    session's cache (tests/conftest.py: a pytest temporary directory; a no-op when other
    tests filled it), then once more to observe.
    Shared by the tests below: one warm observation serves both."""
    _run(FIRST_CALLS)  # fill the kernel cache (the session's own: warm is the point here)
    triangular, honeycomb, spectrum = _run(FIRST_CALLS).strip().split("|")
    return triangular.split(), honeycomb.split(), spectrum.split()


def test_first_spectrum_and_bands_do_not_import_dask(first_calls_warm):
    """xarray asks dask whether a raw array is a dask collection, importing it (~0.1 s), when an
    index is built from one: the package builds its indexes from pandas ones."""
    triangular, honeycomb, _ = first_calls_warm
    assert "dask" not in triangular and honeycomb == []


def test_first_triangular_spectrum_with_a_warm_cache_does_not_import_sympy(first_calls_warm):
    assert first_calls_warm[0] == []


def test_first_triangular_spectrum_imports_no_module_it_does_not_run(first_calls_warm):
    """Start-up floor (issue 11): above numpy and xarray (a result is a Dataset) the first call
    loads only the modules of its route; benchmarks/frontdoor.py measures what that costs."""
    assert first_calls_warm[2] == []


HC_FIRST = r"""
import sys, numpy as np, oddbands as ob
q = np.array([[0.7312, -1.2345], [2.1, 0.4]])
ds = ob.spectrum(ob.honeycomb(), q, k1=1.0, k2=0.3, ko1=0.3, ko2=0.09, error_bound=True)
print(ds.eigenvalue.values.tobytes().hex(), ds.omega.values.tobytes().hex(), ds.error_bound.values.tobytes().hex())
print(" ".join(m for m in ("sympy", "numba") if m in sys.modules))
"""


def test_warm_first_honeycomb_spectrum_imports_no_sympy_and_matches_a_cold_process(tmp_path):
    """A cold cache derives the real form with sympy and writes the kernel module (with the
    inversion permutation and S as numbers); a warm process reads them back: no sympy, no
    numba (the generated kernel run by Python for a few points), and the same bits."""
    cold = _run(HC_FIRST, ODDBANDS_CACHE_DIR=str(tmp_path)).splitlines()
    assert "sympy" in cold[1].split()  # the cold process really did derive it
    warm = _run(HC_FIRST, ODDBANDS_CACHE_DIR=str(tmp_path)).splitlines()
    assert warm[0] == cold[0]
    assert warm[1].split() == []


def test_the_session_kernel_cache_is_a_pytest_temporary_directory(session_kernel_cache, tmp_path_factory):
    # tests/conftest.py: no test writes into the user's ~/.cache/oddbands (review 5), and a
    # subprocess that inherits os.environ shares the session's directory
    from oddbands import fast

    assert fast.cache_dir() == session_kernel_cache
    assert session_kernel_cache.is_relative_to(tmp_path_factory.getbasetemp())
    assert _run("from oddbands import fast; print(fast.cache_dir())").strip() == str(session_kernel_cache)
