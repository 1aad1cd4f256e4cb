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


def _figure_burning(out, *, fast=False, forked=False, seconds=0.3):
    """A stand-in figure: ``seconds`` of CPU here, or in two workers it forks (each)."""
    if forked:
        used = sum(_figure_output.parallel_calls([(_burn, seconds), (_burn, seconds)]))
    else:
        used = _burn(seconds)
    path = out / f"burn{int(forked)}.txt"
    path.write_text(f"{used}\n")
    return [path]


def _reproduce_cpu(monkeypatch, capsys, out, jobs, seconds):
    """Run ``reproduce`` on the two stand-in figures: ({name: reported cpu}, reported total,
    {name: CPU its busy loops measured})."""
    from functools import partial

    from oddbands import figures

    fake = {"here": partial(_figure_burning, seconds=seconds), "forked": partial(_figure_burning, forked=True,
                                                                                  seconds=seconds)}
    monkeypatch.setattr(figures, "FIGURES", fake)
    out.mkdir()
    assert cli.main(["reproduce", "--jobs", str(jobs), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert [line.split(":")[0] for line in lines] == list(fake)
    cpu = {line.split(":")[0]: float(line.split("cpu ")[1].split(" s")[0]) for line in lines}
    used = {name: float((out / f"burn{i}.txt").read_text()) for i, name in enumerate(fake)}
    return cpu, float(captured.err.split("cpu ")[1].split(" s")[0]), used


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="needs fork")
@pytest.mark.parametrize("jobs", [1, 2])
def test_reproduce_reports_the_cpu_of_each_figure_and_its_workers(jobs, tmp_path, monkeypatch, capsys):
    """Each line's CPU seconds hold what the figure's busy loops measured on their own process
    clocks (its forked workers included), and not more than that plus the same figure's
    overhead measured in a run with empty loops first (it also takes the one-time imports);
    the total line likewise. Busy loops, so the bounds hold on a loaded machine too (CPU time
    is not stretched by waiting for a core); the lower slack is the kernel's accounting tick.
    The upper slack (0.1 s a figure) is below one worker's 0.3 s loop: reporting a worker
    twice, or the process's cumulative CPU instead of the figure's difference (the session
    has used seconds already), fails."""
    base, base_total, _ = _reproduce_cpu(monkeypatch, capsys, tmp_path / "empty", jobs, 0.0)
    cpu, total, used = _reproduce_cpu(monkeypatch, capsys, tmp_path / "busy", jobs, 0.3)
    for name in cpu:
        assert used[name] - 0.02 <= cpu[name] <= used[name] + base[name] + 0.1, (name, cpu, used, base)
    assert sum(used.values()) - 0.04 <= total <= sum(used.values()) + base_total + 0.2, (total, used, base_total)
