"""Worker processes of the figures: the default count, platforms without fork, failing calls."""
import multiprocessing as mp
import sys
import time

import pytest

from oddbands import _figure_output, cli


def test_default_jobs_forks_only_on_linux(monkeypatch):
    # macOS lists 'fork' but forking a threaded process is unsafe there: 1 by default
    for platform in ("darwin", "win32", "cygwin"):
        monkeypatch.setattr(sys, "platform", platform)
        assert _figure_output.default_jobs() == 1
    monkeypatch.setattr(sys, "platform", "linux")
    assert _figure_output.default_jobs() in (1, 2)


def test_more_than_one_job_without_fork_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(mp, "get_all_start_methods", lambda: ["spawn"])  # as on Windows
    with pytest.raises(ValueError, match="jobs 2 needs forked worker processes.*use jobs 1"):
        _figure_output.parallel_calls([(abs, -1), (abs, -2)], jobs=2)
    assert _figure_output.parallel_calls([(abs, -1), (abs, -2)], jobs=1) == [1, 2]
    with pytest.raises(SystemExit, match="oddbands: --jobs 2 needs forked worker processes.*no 'fork'"):
        cli.main(["reproduce", "--only", "fig1", "--jobs", "2", "--out", str(tmp_path / "f")])
    assert not (tmp_path / "f").exists()  # refused before any work


def _fail():
    raise ArithmeticError("fails at once")


def _mark_and_sleep(folder, i, seconds):
    (folder / f"started{i}").touch()
    time.sleep(seconds)
    return i


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="needs fork")
def test_a_failing_call_cancels_the_calls_not_started(tmp_path):
    # the failure reaches the caller while the calls behind it are still queued (each takes
    # 0.5 s after marking its start): they are cancelled, so most never start; a with-block
    # waited for all ten before raising
    calls = [(_fail,)] + [(_mark_and_sleep, tmp_path, i, 0.5) for i in range(10)]
    with pytest.raises(ArithmeticError, match="fails at once"):
        _figure_output.parallel_calls(calls, jobs=2)
    started = len(list(tmp_path.glob("started*")))
    assert started < 10
