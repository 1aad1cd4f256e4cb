"""Writing a finished figure and its data: the one place the figure functions save.

A figure module computes through the public API, draws, then calls :func:`finish`; what a
figure writes (a 150 dpi PNG beside a netCDF of the data it plots) is decided here once.
:func:`parallel_map` runs a figure's independent computations (the compressions of Fig. 2c)
in worker processes.
"""
from __future__ import annotations

import os
from pathlib import Path

from ._atomic import savefig


def finish(fig, out: Path, name: str, data, **savefig_kw):
    """Save ``fig`` as ``out/<name>.png`` (150 dpi, ``savefig_kw`` passed on) and ``data`` (an
    xarray Dataset) as ``out/<name>.nc``, close the figure, return ``[png, nc]``."""
    import matplotlib.pyplot as plt

    png, nc = out / f"{name}.png", out / f"{name}.nc"
    savefig(fig, png, dpi=150, **savefig_kw)
    plt.close(fig)
    from . import storage  # xarray: not for the command line's first step (_launch)

    storage.save(data, nc)
    return [png, nc]


#: Worker processes for :func:`parallel_map` (and ``oddbands reproduce``); None: :func:`default_jobs`.
JOBS = None


def default_jobs():
    """2 worker processes on Linux, or 1 where only one CPU is available; 1 elsewhere.

    Workers are forked (:func:`parallel_calls`); ``fork`` is offered on macOS too, but forking
    a process that has started threads (Accelerate, the GUI frameworks) is unsafe there, so only
    an explicit ``jobs`` forks off Linux.
    """
    import sys

    if not sys.platform.startswith("linux") or not fork_available():
        return 1
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return min(2, cpus)


def fork_available():
    """Whether this platform can fork worker processes (not Windows)."""
    import multiprocessing as mp

    return "fork" in mp.get_all_start_methods()


def check_jobs(jobs, what="jobs"):
    """``jobs`` (an int >= 1) if this platform can run it, else a ValueError naming the reason:
    more than one job forks workers, and without ``fork`` (Windows) there is no way to."""
    import sys

    if jobs > 1 and not fork_available():
        raise ValueError(f"{what} {jobs} needs forked worker processes, which {sys.platform} cannot start "
                         f"(no 'fork' start method): use {what} 1")
    return jobs


def parallel_map(fn, items, jobs=None):
    """``[fn(*args) for args in items]``: :func:`parallel_calls` of one function."""
    return parallel_calls([(fn, *a) for a in items], jobs)


def parallel_calls(calls, jobs=None):
    """``[fn(*args) for fn, *args in calls]``, in up to ``jobs`` forked processes (default
    :data:`JOBS`, else :func:`default_jobs`), results in order; list the longest calls
    first (they are started first). Each ``fn`` must be a module-level function of
    picklable arguments with a picklable result. The calls are independent, so the results
    are those of the plain loop, which runs when ``jobs`` is 1. The first call that fails
    raises at once: the calls not yet started are cancelled (those running finish in the
    background). ``jobs`` > 1 where ``fork`` is missing raises ValueError (:func:`check_jobs`)."""
    import multiprocessing as mp

    calls = [tuple(c) for c in calls]
    jobs = check_jobs((JOBS or default_jobs()) if jobs is None else jobs)
    if jobs <= 1 or len(calls) <= 1 or mp.current_process().daemon:  # a daemon may not fork workers
        return [c[0](*c[1:]) for c in calls]
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=min(jobs, len(calls)), mp_context=mp.get_context("fork"))
    try:
        futures = [pool.submit(c[0], *c[1:]) for c in calls]
        results = [f.result() for f in futures]
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)  # a with-block would wait for every call
        raise
    pool.shutdown()
    return results
