"""Session-wide test settings.

The disk cache of generated kernels (``$ODDBANDS_CACHE_DIR``, else ``~/.cache/oddbands``) is a
pytest temporary directory for the whole session: no test writes into the user's cache, and
no outcome depends on what an earlier run left there. It is one directory per session, so
the in-process tests and the subprocesses that inherit ``os.environ`` (those not about a
cold cache: a warm second process is the point of several) share what the session
generated; a test about a cold cache sets a ``tmp_path`` of its own.

**One directory and one compile per run under xdist.** The controller makes the directory
(:func:`pytest_sessionstart`, before xdist starts its workers) and every worker links to it, so
a kernel generated or compiled by one worker is loaded by the other. For a whole-suite run
(no paths given) on two or more workers the controller first compiles the suite's numba
kernels in side-by-side subprocesses (``tests/warmup.py``, one per group): without it both
workers compile the same kernels at the same time, one of them in vain. The warm-up only fills
caches (numba's, beside the package's sources, and this directory): it asserts nothing, its
failure fails no test, and with warm caches it only loads (a few seconds).
``ODDBANDS_TEST_WARMUP=0`` skips it, ``=1`` runs it for any run.
"""
import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

#: the controller's session cache directory, inherited by the xdist workers it starts
_SHARED = "ODDBANDS_TEST_SESSION_CACHE"
#: a warm-up group slower than this is stopped (its kernels are then compiled by the tests)
WARMUP_TIMEOUT = 900


def _workers(config):
    """Number of xdist workers of this run (0 without xdist)."""
    if not config.pluginmanager.has_plugin("dsession"):
        return 0
    n = getattr(config.option, "numprocesses", 0)
    return n if isinstance(n, int) else 0


def _want_warmup(config):
    flag = os.environ.get("ODDBANDS_TEST_WARMUP")
    if flag in ("0", "1"):
        return flag == "1"
    # the whole suite (testpaths) on several workers: a run of a few files compiles what it needs
    return _workers(config) >= 2 and config.args_source == pytest.Config.ArgsSource.TESTPATHS


def _warmup(config, cache):
    """Run tests/warmup.py's groups side by side, importing the package the tests import."""
    script = str(Path(__file__).with_name("warmup.py"))
    spec = importlib.util.spec_from_file_location("oddbands_test_warmup", script)  # any import mode
    warmup = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(warmup)
    GROUPS = warmup.GROUPS
    package_root = str(Path(importlib.util.find_spec("oddbands").origin).parent.parent)
    env = {**os.environ, "ODDBANDS_CACHE_DIR": str(cache),
           "PYTHONPATH": os.pathsep.join([package_root, *filter(None, [os.environ.get("PYTHONPATH")])])}
    t0 = time.perf_counter()
    procs = {g: subprocess.Popen([sys.executable, script, g], env=env, cwd=package_root,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for g in GROUPS}
    report = []
    for g, p in procs.items():
        try:
            out, _ = p.communicate(timeout=WARMUP_TIMEOUT)
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate()
        if p.returncode:
            report.append(f"kernel warm-up group {g!r} failed (exit {p.returncode}); its tests compile instead:\n"
                          + out[-2000:])
    report.append(f"kernel warm-up: {len(GROUPS)} groups in {time.perf_counter() - t0:.1f} s")
    writer = config.get_terminal_writer()
    for line in report:
        writer.line(line)


def pytest_sessionstart(session):
    """The controller (or a run without xdist): the session's cache directory, then the warm-up."""
    config = session.config
    if hasattr(config, "workerinput"):  # an xdist worker: the controller did this
        return
    path = config._tmp_path_factory.mktemp("oddbands-cache")
    os.environ[_SHARED] = str(path)  # the workers, started after this hook, inherit it
    if _want_warmup(config):
        _warmup(config, path)


@pytest.fixture(scope="session", autouse=True)
def session_kernel_cache(tmp_path_factory):
    """The session's kernel cache directory, set as ``ODDBANDS_CACHE_DIR`` for every test.

    In an xdist worker it is a link, inside the worker's own temporary directory (a pytest
    temporary directory of this process, as tests/test_startup.py checks), to the controller's: one directory for the run (numba keys its machine code by the
    generated file's content, and finds it in ``__pycache__`` beside the file, through the link).
    """
    shared = os.environ.get(_SHARED)
    base = tmp_path_factory.getbasetemp()
    if shared and Path(shared).is_relative_to(base):  # this process made it
        path = Path(shared)
    else:
        path = None
        if shared and Path(shared).is_dir():
            try:
                path = base / "oddbands-cache"
                path.symlink_to(shared, target_is_directory=True)
            except OSError:  # no links here: a directory of this worker's own (compiles more)
                path = None
        path = path or tmp_path_factory.mktemp("oddbands-cache")
    patch = pytest.MonkeyPatch()
    patch.setenv("ODDBANDS_CACHE_DIR", str(path))
    yield path
    patch.undo()
