"""Start-up: lazy imports and the on-disk kernel cache (no timings: those are benchmarks)."""
import subprocess
import sys
import types

import oddbands as ob


def _run(code, **env):
    import os
    full = {**os.environ, **env}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          env=full, cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__)))).stdout


def test_import_loads_no_heavy_dependency():
    out = _run("import sys, oddbands; print(' '.join(m for m in ('sympy', 'xarray', 'scipy', 'numba', "
               "'matplotlib') if m in sys.modules))")
    assert out.strip() == ""


def test_every_exported_name_resolves_to_what_its_module_defines():
    for name in ob.__all__:
        value = getattr(ob, name)
        mod = ob._WHERE.get(name)
        if mod is not None:
            assert value is getattr(sys.modules[f"oddbands.{mod}"], name)
        else:
            assert isinstance(value, types.ModuleType)


def test_function_named_like_its_module_survives_the_submodule_import():
    import oddbands.spectra  # noqa: F401  (binding the submodule must not shadow the function)
    import oddbands.moduli  # noqa: F401
    assert callable(ob.spectrum) and not isinstance(ob.spectrum, types.ModuleType)
    assert callable(ob.cauchy_born) and not isinstance(ob.cauchy_born, types.ModuleType)
    assert "spectrum" in dir(ob)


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


def test_fork_pool_after_a_parallel_sweep_returns(tmp_path):
    """A fork Pool after a parallel (OpenMP) sweep: children run the serial kernels and
    reproduce the parent's eigenvalues bit for bit; the timeout makes a hang a failure."""
    import os

    res = subprocess.run([sys.executable, "-c", FORK_SCRIPT], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "ODDBANDS_CACHE_DIR": str(tmp_path)},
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
    assert len(files) == 1 and files[0].startswith("oddbands_2x2_")
    assert any(tmp_path.glob("__pycache__/*.nbi"))  # numba's machine code cached beside it
    second = float(_run(code, **env))
    assert sorted(p.name for p in tmp_path.glob("*.py")) == files
    # general complex eig against the closed form: both within a few ulps of max|λ|
    assert first == second and first < 1e-14
    _run("import oddbands as ob; ob.spectrum(ob.square(), [[0.3, 0.1]] * 300, k=1.0, ko=0.2)", **env)
    assert len(list(tmp_path.glob("*.py"))) == 2  # another lattice, another key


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
