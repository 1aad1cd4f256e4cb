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


def _burn(seconds):
    """Spin until this process has used ``seconds`` of CPU (its own clock); return that."""
    t0 = time.process_time()
    while time.process_time() - t0 < seconds:
        pass
    return time.process_time() - t0


def _figure_burning(out, *, fast=False, forked=False):
    """A stand-in figure: 0.3 s of CPU here, or in two workers it forks (0.3 s each)."""
    if forked:
        used = sum(_figure_output.parallel_calls([(_burn, 0.3), (_burn, 0.3)]))
    else:
        used = _burn(0.3)
    path = out / f"burn{int(forked)}.txt"
    path.write_text(f"{used}\n")
    return [path]


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="needs fork")
@pytest.mark.parametrize("jobs", [1, 2])
def test_reproduce_reports_the_cpu_of_each_figure_and_its_workers(jobs, tmp_path, monkeypatch, capsys):
    """Each line's CPU seconds hold what the figure's busy loops measured on their own process
    clocks (its forked workers included); the total line holds their sum. Busy loops, so the
    bounds hold on a loaded machine too (CPU time is not stretched by waiting for a core);
    the slack is the kernel's accounting tick."""
    from functools import partial

    from oddbands import figures

    fake = {"here": _figure_burning, "forked": partial(_figure_burning, forked=True)}
    monkeypatch.setattr(figures, "FIGURES", fake)
    assert cli.main(["reproduce", "--jobs", str(jobs), "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert [line.split(":")[0] for line in lines] == list(fake)
    cpu = {line.split(":")[0]: float(line.split("cpu ")[1].split(" s")[0]) for line in lines}
    used = {name: float((tmp_path / f"burn{i}.txt").read_text()) for i, name in enumerate(fake)}
    for name in fake:
        assert cpu[name] >= used[name] - 0.02, (name, cpu, used)
    total = float(captured.err.split("cpu ")[1].split(" s")[0])
    assert total >= sum(used.values()) - 0.04
