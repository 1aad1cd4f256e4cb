"""The ``oddbands`` console command's first step: re-run ``reproduce`` with single-threaded BLAS.

It runs before :mod:`oddbands.cli` is imported: a re-run here costs one interpreter start and
numpy (``import oddbands``), not xarray, pandas and the library, which the command's parent
process would otherwise import only to replace itself (≈ 0.5 s of a ≈ 25 s command).
:func:`oddbands.cli.main` makes the same decision for ``python -c "... main()"`` callers, so
the rule lives here once: :func:`blas_environment`.
"""
from __future__ import annotations

import argparse
import os
import sys

#: The BLAS/OpenMP pool sizes a forked ``reproduce`` sets when the caller set none of them.
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

#: What the re-run executes: the full command line parser, in a process whose pools are set.
RERUN_CODE = "import sys; from oddbands.cli import main; sys.exit(main())"


def blas_environment(jobs, environ):
    """The environment to re-run ``reproduce`` in, or None to run it as it is.

    With ``jobs`` > 1 forked workers on as many cores, each worker's multi-threaded OpenBLAS
    oversubscribes the cores (its threads spin on the other worker's core): on 2 cores the
    full ``reproduce`` took 55 s wall and 103 s CPU with the default pools against 33 s and
    61 s single-threaded. The pool size is read when numpy loads, before any option is
    parsed, so the command re-runs itself once with the variables set. A variable the caller
    set (any of :data:`BLAS_THREAD_VARS`) is their choice and is kept: then None.
    """
    if jobs <= 1 or any(v in environ for v in BLAS_THREAD_VARS):
        return None
    return {**environ, **{v: "1" for v in BLAS_THREAD_VARS}}


def rerun_if_forking(jobs, argv):
    """Replace this process by ``reproduce`` with single-threaded BLAS when it will fork.

    ``jobs`` is ``--jobs`` as given (None: the default), ``argv`` the command's arguments
    (``sys.argv[1:]``). Returns only when no re-run is needed.
    """
    from . import _figure_output

    jobs = _figure_output.default_jobs() if jobs is None else jobs
    env = blas_environment(jobs, os.environ)
    if env is not None:
        os.execve(sys.executable, [sys.executable, "-c", RERUN_CODE, *argv], env)


def _jobs_given(argv):
    """``--jobs`` of a ``reproduce`` command line, None if absent; raises SystemExit if malformed."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--jobs", type=int, default=None)
    return pre.parse_known_args(argv)[0].jobs


def main():
    """The console entry point: ``reproduce`` decides its BLAS pools first, then the full CLI."""
    argv = sys.argv[1:]
    if argv[:1] == ["reproduce"] and not any(a in ("-h", "--help") for a in argv):
        try:
            jobs = _jobs_given(argv[1:])
        except SystemExit:  # a malformed --jobs: the full parser words the error
            jobs = 1
        rerun_if_forking(jobs, argv)
    from .cli import main as cli_main

    return cli_main()
