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
caches (numba's, beside the package's sources or under ``$NUMBA_CACHE_DIR``, and this directory;
with ``$NUMBA_CACHE_DIR`` each worker's numba folder for its link is linked to the directory's,
:func:`_share_numba_cache_dir`): it asserts nothing, its
failure fails no test, and with warm caches it only loads (a few seconds).
``ODDBANDS_TEST_WARMUP=0`` skips it, ``=1`` runs it for any run.

It hides nothing: its subprocesses import the copy of the package the workers import (the
workers' ``sys.path``) under the suite's warning filters (``filterwarnings`` and ``-W``, warnings
as errors). Numba warns only when it compiles, so a kernel whose compile warns or fails is not
cached: the test that meets it compiles it and fails as it would without the warm-up, and the
failed group is named in the terminal summary.
"""
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

#: the controller's session cache directory, inherited by the xdist workers it starts
_SHARED = "ODDBANDS_TEST_SESSION_CACHE"
#: one deadline for all groups together (a cold warm-up takes ~100 s wall on a loaded 2-core
#: host); the groups still running then are stopped and their kernels compiled by the tests
WARMUP_TIMEOUT = 300
#: a warm-up subprocess's exit status when the package cannot be imported from the workers' path
_NOT_IMPORTABLE = 3
_REPORT = pytest.StashKey[list]()
_CACHE = pytest.StashKey[Path]()

# The warm-up subprocess, before it runs tests/warmup.py: the workers' sys.path (so it imports
# the copy they import), a check that the package is there at all (find_spec imports nothing),
# then pytest's warning filters in pytest's order (_pytest.warnings.catch_warnings_for_item:
# deprecations shown, then filterwarnings, then -W). argv: script, group; paths and filters
# come as JSON in the environment.
_BOOT = """\
import importlib.util, json, os, runpy, sys, warnings
sys.path[:] = json.loads(os.environ["ODDBANDS_WARMUP_SYS_PATH"])
spec = importlib.util.find_spec("oddbands")
if spec is None:
    print("oddbands is not importable from the workers' sys.path")
    sys.exit(%d)
print("oddbands:", os.path.dirname(spec.origin), flush=True)
from _pytest.config import apply_warning_filters
if not sys.warnoptions:
    warnings.filterwarnings("always", category=DeprecationWarning)
    warnings.filterwarnings("always", category=PendingDeprecationWarning)
apply_warning_filters(*json.loads(os.environ["ODDBANDS_WARMUP_FILTERS"]))
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name="__main__")
""" % _NOT_IMPORTABLE


def _workers(config):
    """Number of xdist workers of this run (0 without xdist)."""
    if not config.pluginmanager.has_plugin("dsession"):
        return 0
    n = getattr(config.option, "numprocesses", 0)
    return n if isinstance(n, int) else 0


def _default_markexpr(config):
    """The ``-m`` expression of the ini ``addopts`` (the suite's default selection), else ''."""
    args = config.getini("addopts")
    found = [args[i + 1] for i, a in enumerate(args[:-1]) if a == "-m"]
    return found[-1] if found else ""


def _want_warmup(config):
    """Whether to warm up: the whole default suite (no paths, node ids or selection) on >= 2 workers.

    A run of a few files or tests, ``-k``, another ``-m``, ``--lf``, ``--sw`` and ``--co``
    compile only what they meet (warming everything would cost up to ~100 s for a handful
    of tests). ``ODDBANDS_TEST_WARMUP=0``/``1`` overrides the rule.
    """
    flag = os.environ.get("ODDBANDS_TEST_WARMUP")
    if flag in ("0", "1"):
        return flag == "1"
    option = config.option
    # pytest < 7.3 has no ArgsSource: it cannot tell testpaths from given paths, so no warm-up
    testpaths = getattr(getattr(pytest.Config, "ArgsSource", None), "TESTPATHS", None)
    whole = testpaths is not None and getattr(config, "args_source", None) == testpaths
    selected = (getattr(option, "keyword", "") or getattr(option, "lf", False)
                or getattr(option, "stepwise", False) or getattr(option, "collectonly", False)
                or getattr(option, "markexpr", "") != _default_markexpr(config))
    return _workers(config) >= 2 and whole and not selected


def _worker_sys_path():
    """The ``sys.path`` an xdist popen worker imports the package with.

    xdist (3.9 here) gives each local worker the controller's ``sys.path`` as it was when
    xdist loaded (``xdist.plugin._sys_path``; pytest's conftest insertions come later and are
    repeated by each worker); releases without it put the worker's cwd (the controller's) first.
    """
    try:
        from xdist.plugin import _sys_path
    except ImportError:
        return [os.getcwd(), *sys.path]
    return list(_sys_path)


def _warmup_env(config, cache):
    """Environment of a warm-up subprocess: the session cache, the workers' path, pytest's filters."""
    filters = [list(config.getini("filterwarnings")),
               list(config.known_args_namespace.pythonwarnings or [])]
    return {**os.environ, "ODDBANDS_CACHE_DIR": str(cache),
            "ODDBANDS_WARMUP_SYS_PATH": json.dumps(_worker_sys_path()),
            "ODDBANDS_WARMUP_FILTERS": json.dumps(filters)}


def _run_groups(groups, env, timeout, script=None):
    """Run each group of ``script`` (tests/warmup.py) in a subprocess, side by side, in one deadline.

    Returns ``{group: (exit status or None when stopped at the deadline, output)}``. The
    output goes to files, not pipes, so a chatty group cannot block on a full pipe.
    """
    script = script or str(Path(__file__).with_name("warmup.py"))
    procs = {}
    for g in groups:
        out = tempfile.TemporaryFile("w+")
        # cwd: the workers' (they run in the controller's); sys.path comes from env
        procs[g] = (subprocess.Popen([sys.executable, "-c", _BOOT, script, g], env=env,
                                     stdout=out, stderr=subprocess.STDOUT, text=True), out)
    deadline = time.monotonic() + timeout
    results = {}
    for g, (p, out) in procs.items():
        try:
            status = p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:  # numba and _atomic write by tmp + replace: safe to kill
            p.kill()
            p.wait()
            status = None
        out.seek(0)
        results[g] = (status, out.read())
        out.close()
    return results


def _summarize(results, seconds):
    """One status line for the session start and the failures' details for the terminal summary."""
    if all(status == _NOT_IMPORTABLE for status, _ in results.values()):
        return "kernel warm-up: skipped, oddbands is not importable from the workers' sys.path", []
    copy = next((out.splitlines()[0].partition(": ")[2] for status, out in results.values()
                 if out.startswith("oddbands: ")), "?")
    failed = [(g, status, out) for g, (status, out) in results.items() if status != 0]
    line = f"kernel warm-up: {len(results)} groups in {seconds:.1f} s, package {copy}"
    if failed:
        line += f"; FAILED: {', '.join(g for g, _, _ in failed)} (their tests compile; see the summary)"
    details = [f"kernel warm-up group {g!r} "
               + (f"stopped at the {WARMUP_TIMEOUT} s deadline" if status is None else f"failed (exit {status})")
               + "; the tests compile its kernels and report the same error or warning:\n" + out[-3000:]
               for g, status, out in failed]
    return line, details


def _warmup(config, cache):
    """Run tests/warmup.py's groups side by side, as the workers will import and warn."""
    script = str(Path(__file__).with_name("warmup.py"))
    spec = importlib.util.spec_from_file_location("oddbands_test_warmup", script)  # any import mode
    warmup = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(warmup)
    t0 = time.perf_counter()
    results = _run_groups(warmup.GROUPS, _warmup_env(config, cache), WARMUP_TIMEOUT)
    line, details = _summarize(results, time.perf_counter() - t0)
    config.get_terminal_writer().line(line)
    config.stash[_REPORT] = [line, *details] if details else []


def pytest_sessionstart(session):
    """The controller (or a run without xdist): the session's cache directory."""
    config = session.config
    if hasattr(config, "workerinput"):  # an xdist worker: the controller did this
        return
    path = config._tmp_path_factory.mktemp("oddbands-cache")
    os.environ[_SHARED] = str(path)  # the workers, started after this hook, inherit it
    config.stash[_CACHE] = path
    if _workers(config) == 0 and _want_warmup(config):  # ODDBANDS_TEST_WARMUP=1 without xdist
        _warmup(config, path)


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_setupnodes(config, specs):
    """The warm-up, just before xdist starts its workers.

    Here rather than in :func:`pytest_sessionstart`, which runs before pytest starts the clock
    of its "passed in ... s" line: the warm-up is part of the run's time.
    """
    if _want_warmup(config):
        _warmup(config, config.stash[_CACHE])


def pytest_terminal_summary(terminalreporter, config):
    """A failed or stopped warm-up group, again at the end, where a CI log is read."""
    report = config.stash.get(_REPORT, [])
    if report:
        terminalreporter.section("kernel warm-up")
        for line in report:
            terminalreporter.write_line(line)


def _share_numba_cache_dir(link, target):
    """With ``$NUMBA_CACHE_DIR`` set, make numba file ``link``'s kernels where it files ``target``'s.

    numba's user-provided cache locator files machine code under a folder named after the
    source's directory *path* (not the directory itself), so the worker's link and the
    controller's directory would get two folders: the warm-up's machine code would never be
    found (each worker compiled again, ~40 s of CPU a run). The link's folder is made a link to
    the directory's; without ``$NUMBA_CACHE_DIR`` numba files it in ``__pycache__`` beside the
    kernel, which the link already shares.
    """
    if not os.environ.get("NUMBA_CACHE_DIR"):
        return
    from numba.core import caching, config

    def folder(directory):  # numba's own name for the folder of a file in `directory`
        return Path(config.CACHE_DIR) / caching._CacheLocator.get_suitable_cache_subpath(str(directory / "k.py"))

    try:
        real, mine = folder(target), folder(link)
        real.mkdir(parents=True, exist_ok=True)
        mine.symlink_to(real, target_is_directory=True)
    except (OSError, AttributeError):  # no links, or another numba: this worker compiles again
        pass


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
                _share_numba_cache_dir(path, Path(shared))
            except OSError:  # no links here: a directory of this worker's own (compiles more)
                path = None
        path = path or tmp_path_factory.mktemp("oddbands-cache")
    patch = pytest.MonkeyPatch()
    patch.setenv("ODDBANDS_CACHE_DIR", str(path))
    yield path
    patch.undo()
