"""The kernel warm-up of tests/conftest.py: when it runs, which copy it warms, and that it hides nothing.

The warm-up itself is exercised by every whole-suite xdist run; these check its decisions
cheaply, with a stand-in config, and its subprocess with tiny scripts (well under a second each).
"""
import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

_spec = importlib.util.spec_from_file_location("oddbands_test_conftest", Path(__file__).with_name("conftest.py"))
conftest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(conftest)

_ADDOPTS = ["-ra", "-m", "not slow", "--doctest-modules"]


def _config(workers=2, source="TESTPATHS", addopts=_ADDOPTS, **option):
    """A stand-in for pytest.Config with what _want_warmup reads: a default whole-suite run."""
    opts = dict(keyword="", markexpr="not slow", collectonly=False, lf=False, stepwise=False,
                numprocesses=workers)
    opts.update(option)
    return SimpleNamespace(option=SimpleNamespace(**opts),
                           pluginmanager=SimpleNamespace(has_plugin=lambda name: workers is not None),
                           args_source=getattr(pytest.Config.ArgsSource, source),
                           getini=lambda name: {"addopts": addopts}[name])


@pytest.fixture(autouse=True)
def _no_override(monkeypatch):
    monkeypatch.delenv("ODDBANDS_TEST_WARMUP", raising=False)


def test_the_warm_up_runs_only_for_the_whole_default_suite_on_several_workers():
    assert conftest._want_warmup(_config())
    assert not conftest._want_warmup(_config(workers=1))
    assert not conftest._want_warmup(_config(workers=None))  # no xdist
    assert not conftest._want_warmup(_config(source="ARGS"))  # paths or node ids given
    for option in (dict(keyword="stepper"), dict(collectonly=True), dict(lf=True),
                   dict(stepwise=True), dict(markexpr="slow"), dict(markexpr="")):
        assert not conftest._want_warmup(_config(**option)), option
    # the default selection is the ini's, read from addopts, not restated
    assert conftest._want_warmup(_config(addopts=["-m", "fast"], markexpr="fast"))
    assert conftest._want_warmup(_config(addopts=[], markexpr=""))


def test_the_environment_overrides_the_rule(monkeypatch):
    monkeypatch.setenv("ODDBANDS_TEST_WARMUP", "0")
    assert not conftest._want_warmup(_config())
    monkeypatch.setenv("ODDBANDS_TEST_WARMUP", "1")
    assert conftest._want_warmup(_config(workers=1, collectonly=True))


def test_the_warm_up_imports_with_the_workers_sys_path():
    xdist_plugin = pytest.importorskip("xdist.plugin")
    expected = getattr(xdist_plugin, "_sys_path", None)
    if expected is None:
        pytest.skip("this xdist puts the cwd first (the fallback)")
    assert conftest._worker_sys_path() == list(expected)


def _env(pytestconfig, tmp_path, path=None):
    env = conftest._warmup_env(pytestconfig, tmp_path)
    if path is not None:
        env["ODDBANDS_WARMUP_SYS_PATH"] = json.dumps(path)
    return env


def test_a_package_missing_from_the_workers_path_skips_the_warm_up_with_a_note(pytestconfig, tmp_path):
    # -S: no site, so no editable install's finder, which finds the package from any sys.path
    env = _env(pytestconfig, tmp_path, [str(tmp_path)])
    run = subprocess.run([sys.executable, "-S", "-c", conftest._BOOT, "unused.py", "a"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == conftest._NOT_IMPORTABLE, run.stderr
    line, details = conftest._summarize({g: (run.returncode, run.stdout) for g in "ab"}, 0.1)
    assert "skipped" in line and "not importable" in line and details == []


def test_a_warning_fails_its_group_under_the_suites_filters_and_is_reported(pytestconfig, tmp_path):
    """The ini's filters, read from the config: warnings are errors, its ignores still ignore."""
    script = tmp_path / "groups.py"
    script.write_text(
        "import sys, warnings\n"
        "if sys.argv[1] == 'warns':\n"
        "    warnings.warn('a compile-time warning', UserWarning)\n"
        "if sys.argv[1] == 'ignored':  # the ignore filter of pyproject.toml\n"
        "    warnings.warn('mypy_extensions.TypedDict is deprecated', DeprecationWarning)\n")
    env = _env(pytestconfig, tmp_path, [str(Path(conftest.__file__).parent.parent), *sys.path])
    results = conftest._run_groups(["quiet", "ignored", "warns"], env, 60, script=str(script))
    assert {g: status for g, (status, _) in results.items()} == {"quiet": 0, "ignored": 0, "warns": 1}
    line, details = conftest._summarize(results, 0.1)
    assert "FAILED: warns" in line
    assert len(details) == 1 and "UserWarning: a compile-time warning" in details[0]
    assert line.split("package ")[1].startswith(str(Path(importlib.util.find_spec("oddbands").origin).parent))


def test_the_deadline_stops_every_group_without_failing_the_run(pytestconfig, tmp_path):
    script = tmp_path / "hang.py"
    script.write_text("import time\ntime.sleep(60)\n")
    env = _env(pytestconfig, tmp_path, [str(Path(conftest.__file__).parent.parent), *sys.path])
    results = conftest._run_groups(["a", "b"], env, 1.0, script=str(script))
    assert [status for status, _ in results.values()] == [None, None]
    line, details = conftest._summarize(results, 1.0)
    assert "FAILED: a, b" in line and all("deadline" in d for d in details)


def test_with_numba_cache_dir_a_workers_link_files_its_kernels_with_the_directorys(tmp_path, monkeypatch):
    """numba's own locator names the folder after the directory's path: through the worker's link
    it must land in the folder the warm-up (which writes through the real path) filled."""
    caching = pytest.importorskip("numba.core.caching")
    from numba.core import config

    shared, link, numba_dir = tmp_path / "oddbands-cache0", tmp_path / "gw0" / "oddbands-cache", tmp_path / "nb"
    shared.mkdir()
    link.parent.mkdir()
    link.symlink_to(shared, target_is_directory=True)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(numba_dir))
    monkeypatch.setattr(config, "CACHE_DIR", str(numba_dir))

    def folder(directory):
        return Path(caching.UserProvidedCacheLocator(test_the_deadline_stops_every_group_without_failing_the_run,
                                                     str(directory / "k.py")).get_cache_path())

    assert folder(link) != folder(shared)  # why the link is needed
    conftest._share_numba_cache_dir(link, shared)
    assert folder(link).resolve() == folder(shared).resolve() and folder(shared).is_dir()
    conftest._share_numba_cache_dir(tmp_path / "gw1", shared)  # a second worker: its own link
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    conftest._share_numba_cache_dir(tmp_path / "gw2", shared)  # numba's __pycache__ beside: nothing to do
    assert sorted(p.name.split("_")[0] for p in numba_dir.iterdir()) == ["gw1", "oddbands-cache", "oddbands-cache0"]
