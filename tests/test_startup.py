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
    import oddbands.spectrum  # noqa: F401  (binding the submodule must not shadow the function)
    import oddbands.cauchy_born  # noqa: F401
    assert callable(ob.spectrum) and not isinstance(ob.spectrum, types.ModuleType)
    assert callable(ob.cauchy_born) and not isinstance(ob.cauchy_born, types.ModuleType)
    assert "spectrum" in dir(ob)
