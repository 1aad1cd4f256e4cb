"""Command line: ``oddbands bands ...``, ``oddbands check`` and ``oddbands reproduce``.

Values given with ``--set name=value`` must be plain decimal numbers (a strict regular
expression, then ``float``): nothing a user types is ever evaluated (no ``eval``, no
``sympify``), and a repeated or malformed ``--set`` is an error naming the parameter. Every file is written atomically
(:mod:`oddbands._atomic`); a file that cannot be written ends the command with a one-line
message and exit status 1, leaving nothing behind. An output file a user names (``bands
--out``, ``strip --out``, ``check --report``) is checked before any work, and its folder must
exist: no folder is created on a user's behalf (a typo would otherwise grow a tree). Only a
default location (``figures/``) and the folder ``reproduce --out`` names are created.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import storage
from ._atomic import replace, write_text
from ._launch import BLAS_THREAD_VARS, blas_environment, rerun_if_forking  # noqa: F401 (cli's names)
from .library import LIBRARY
from .spectra import bands


#: a decimal float as people type it: no underscores, no inf/nan, no hex, no spaces
_FLOAT = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def _parse_sets(items):
    """``--set name=value`` items -> ``{name: float}``.

    A value must match a plain decimal float (``_FLOAT``) and be finite and normal once
    converted: ``1_0``, ``nan``, ``inf``, ``0x1p3``, ``1e999``, a non-zero value that
    underflows to zero or to a subnormal (``1e-400``, ``1e-310``: its digits would be lost
    silently) and empty values are refused, as is a name given twice. Nothing is evaluated.
    """
    params = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"oddbands: --set expects name=value, got {item!r}")
        if not name.isidentifier():
            raise SystemExit(f"oddbands: --set {item!r}: {name!r} is not a parameter name (name=value)")
        if name in params:
            raise SystemExit(f"oddbands: --set {name} is given twice ({params[name]!r} and {value!r}); give it once")
        if not _FLOAT.fullmatch(value):
            raise SystemExit(f"oddbands: --set {name}: {value!r} is not a number (a decimal such as 0.5 or 1e-3)")
        number = float(value)
        if not math.isfinite(number):
            raise SystemExit(f"oddbands: --set {name}: {value!r} is not finite as a float64")
        nonzero = any(c in "123456789" for c in re.split("[eE]", value)[0])
        if nonzero and abs(number) < sys.float_info.min:
            raise SystemExit(f"oddbands: --set {name}: {value!r} underflows as a float64 (to {number!r}; "
                             f"the smallest normal float64 is {sys.float_info.min:.6g})")
        params[name] = number
    return params


def _parameters(lattice, items):
    """The CLI defaults of ``lattice`` overridden by its ``--set`` items, names checked."""
    given = _parse_sets(items)
    unknown = sorted(set(given) - set(lattice.parameters))
    if unknown:
        raise SystemExit(f"oddbands: lattice {lattice.name!r} has no parameter(s) {unknown}; "
                         f"its parameters are {list(lattice.parameters)}")
    return {**default_parameters(lattice), **given}


def _check_writable(out, option="--out"):
    """Refuse an output file that cannot be written, before computing anything: one line
    naming the path. ``None`` (the option not given) passes; its folder must already exist."""
    if out is None:
        return
    if not out.strip():
        raise SystemExit(f"oddbands: {option} {out!r} is empty: give a file name")
    folder = Path(out).resolve().parent
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():  # a file where a folder should be: /etc/passwd/x.nc
        raise SystemExit(f"oddbands: cannot write {out}: {existing} is not a directory")
    if existing != folder:
        raise SystemExit(f"oddbands: cannot write {out}: directory {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise SystemExit(f"oddbands: cannot write {out}: directory {folder} is not writable")
    if Path(out).is_dir():
        raise SystemExit(f"oddbands: cannot write {out}: it is a directory")


def _lattice(name):
    if name not in LIBRARY:
        raise SystemExit(f"oddbands: unknown lattice {name!r}; choose from {sorted(LIBRARY)}")
    return LIBRARY[name]()


def default_parameters(lattice):
    """CLI defaults: every spring constant 1, every odd constant 0."""
    fam = lattice.families
    return {**{k: 1.0 for k in fam}, **{ko: 0.0 for ko in fam.values()}}


#: Where ``oddbands check`` writes its report unless ``--report`` says otherwise.
DEFAULT_REPORT = "figures/derivation_checks.md"

#: The CLI's default path for each Bravais kind (``bz`` names the points).
DEFAULT_PATHS = {"hexagonal": "GMKG", "square": "GXMG", "rectangular": "GXSYG"}


def default_path(lattice):
    """Γ-to-Γ path through the lattice's named points (oblique lattices have none)."""
    from .bz import _kind

    kind = _kind(lattice)
    if kind not in DEFAULT_PATHS:
        raise SystemExit(f"oddbands: lattice {lattice.name!r} is {kind}: give --path")
    return DEFAULT_PATHS[kind]


def cmd_bands(args):
    lattice = _lattice(args.lattice)
    path = args.path or default_path(lattice)
    params = _parameters(lattice, args.set)
    _check_writable(args.out)
    try:
        ds = bands(lattice, path, args.n, vectors=args.vectors, **params)
    except ValueError as e:
        raise SystemExit(f"oddbands: {e}") from None
    def table():
        yield f"# {lattice.name} {ds.attrs['path']} {params}"
        yield "# s  " + "  ".join(f"Re_w{b} Im_w{b}" for b in ds.band.values)
        for s, w in zip(ds.s.values, ds.omega.values):
            yield f"{s:.6f} " + " ".join(f"{x.real:.10g} {x.imag:.10g}" for x in w)

    return _emit(ds, args, table)


def _emit(ds, args, table):
    """Write ``ds`` as netCDF (--out) and/or JSON (--json) or, with neither, print ``table()``."""
    if args.out:
        storage.save(ds, args.out)
        print(f"wrote {args.out}", file=sys.stderr)
    if args.json:
        print(storage.to_json(ds))
    elif not args.out:
        for line in table():
            print(line)
    return 0


def cmd_strip(args):
    """Spectrum of a strip (ribbon) along its 1-D zone, with edge weights."""
    from .lattice import LatticeError
    from .strips import strip

    lattice = _lattice(args.lattice)
    params = _parameters(lattice, args.set)
    _check_writable(args.out)
    direction = args.direction
    if "," in direction:
        try:
            direction = tuple(int(v) for v in direction.split(","))
        except ValueError:
            raise SystemExit(f"oddbands: --direction {args.direction!r}: give zigzag, armchair or n1,n2") from None
    try:
        s = strip(lattice, direction, args.width, edges=args.edges)
        ds = bands(s, None, args.n, vectors=args.vectors, **params)
    except (ValueError, LatticeError) as e:
        raise SystemExit(f"oddbands: {e}") from None
    def table():
        yield f"# {s!r} {params}; columns: q_par, then per band Re_w Im_w edge_weight"
        w = ds.edge_weight.sum("edge").transpose("q_par", "band").values
        for q, om, ew in zip(ds.q_par.values, ds.omega.values, w):
            yield f"{q:.6f} " + " ".join(f"{x.real:.10g} {x.imag:.10g} {e:.4f}" for x, e in zip(om, ew))

    return _emit(ds, args, table)


#: The longest figures (about 3/4 of the total, slowest first): started first when
#: ``reproduce`` runs figures in parallel, so that no long one starts last.
_SLOW_FIRST = ("fig2c", "derivation_checks", "ep_generic", "strip_bands_fig2", "fig3_animation")


def cmd_reproduce(args):
    """Regenerate the figures of :data:`oddbands.figures.FIGURES` (all, or ``--only`` one) into ``--out``.

    With ``--jobs`` > 1 (default: 2 on Linux, or 1 on a single CPU; 1 elsewhere; more than 1
    is refused where processes cannot be forked, as on Windows) the figures run in that many
    forked worker processes, and so do the independent parts of a figure
    (:func:`oddbands._figure_output.parallel_calls`: the compressions of Fig. 2c); they are
    independent (each computes through the public API and writes its own files), so the
    files are the same as from one process. Lines (``name: wall s, cpu s -> files``; the CPU
    seconds, user + system, include the workers a figure forks) are
    printed in the order of ``FIGURES`` whichever finishes first; a figure that fails
    stops the command there, after the earlier lines. The last line (stderr) gives the wall
    and CPU seconds of the whole process tree.
    """
    import matplotlib

    matplotlib.use("Agg")
    from .figures import FIGURES

    if not args.out.strip():
        raise SystemExit(f"oddbands: --out {args.out!r} is empty: give a folder")
    if args.jobs is not None and args.jobs < 1:
        raise SystemExit(f"oddbands: --jobs {args.jobs} must be at least 1")
    from . import _figure_output

    try:  # an explicit --jobs > 1 where workers cannot be forked (Windows) is refused, not lowered
        _figure_output.check_jobs(args.jobs or 1, "--jobs")
    except ValueError as e:
        raise SystemExit(f"oddbands: {e}") from None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = [args.only] if args.only else list(FIGURES)
    for name in names:
        if name not in FIGURES:
            raise SystemExit(f"oddbands: unknown figure {name!r}; choose from {sorted(FIGURES)}")
    jobs = _figure_output.default_jobs() if args.jobs is None else args.jobs
    previous, _figure_output.JOBS = _figure_output.JOBS, jobs  # and a figure's own independent parts
    t0, cpu0 = time.perf_counter(), _cpu_seconds()
    try:
        for name, (written, seconds, cpu) in _reproduced(names, out, args.fast, jobs):
            print(f"{name}: {seconds:.2f} s, cpu {cpu:.2f} s -> {', '.join(str(w) for w in written)}", flush=True)
    finally:
        _figure_output.JOBS = previous
    # every worker has been joined here, so the children's CPU time is complete
    print(f"reproduce: {len(names)} figure(s) in {time.perf_counter() - t0:.2f} s, cpu {_cpu_seconds() - cpu0:.2f} s "
          f"(--jobs {jobs})", file=sys.stderr)
    return 0


def _cpu_seconds():
    """User + system CPU seconds of this process and of its children that have ended and been
    waited for (the worker processes once joined); where ``resource`` is missing (Windows),
    this process only. On a machine shared with other work, this is the figure's cost; wall
    seconds also count the waiting for a core."""
    try:
        import resource
    except ImportError:
        return time.process_time()
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _reproduced(names, out, fast, jobs):
    """Yield ``(name, (written, seconds, cpu_seconds))`` for each figure, in the order of ``names``."""
    if jobs <= 1 or len(names) <= 1:
        for name in names:
            yield name, _stage_named(name, out, fast)
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    import matplotlib.pyplot  # noqa: F401  imported once here, inherited by every worker
    import scipy.sparse.linalg  # noqa: F401
    import xarray  # noqa: F401

    from . import dynamics, spectra  # noqa: F401

    # fork: the workers inherit the figure registry as it is (no re-import, no pickling of
    # figure functions), the Agg backend chosen above and the modules imported here
    order = sorted(names, key=lambda n: _SLOW_FIRST.index(n) if n in _SLOW_FIRST else len(_SLOW_FIRST))
    with ProcessPoolExecutor(max_workers=min(jobs, len(names)), mp_context=mp.get_context("fork")) as pool:
        futures = {name: pool.submit(_stage_named, name, out, fast) for name in order}
        try:
            for name in names:
                yield name, futures[name].result()
        except BaseException:
            for f in futures.values():
                f.cancel()
            raise


def _stage_named(name, out, fast):
    """Run the figure ``FIGURES[name]`` staged (:func:`_staged`): its files, wall seconds and
    CPU seconds (:func:`_cpu_seconds`: this process and the workers the figure forked itself)."""
    from . import figures

    t0, cpu0 = time.perf_counter(), _cpu_seconds()
    written = _staged(figures.FIGURES[name], out, fast)
    return written, time.perf_counter() - t0, _cpu_seconds() - cpu0


def _staged(figure, out, fast):
    """Run one figure function in a hidden staging folder inside ``out``, then move each
    finished file over its target (fsync + rename): an interrupted ``reproduce`` leaves
    every earlier file complete, whatever the figure function writes and however."""
    stage = Path(tempfile.mkdtemp(dir=out, prefix=".reproduce-"))
    try:
        written = figure(stage, fast=fast)
        final = []
        for w in written:
            target = out / Path(w).relative_to(stage)
            target.parent.mkdir(parents=True, exist_ok=True)
            replace(w, target)
            final.append(target)
        return final
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def cmd_check(args):
    """Run the derivation checks of the paper's printed claims."""
    from . import checks

    if args.report is None:  # the default location is created, as reproduce creates figures/
        report = Path(DEFAULT_REPORT)
        report.parent.mkdir(parents=True, exist_ok=True)
    else:  # a path the user named: its folder must exist, checked before the checks run
        _check_writable(args.report, "--report")
        report = Path(args.report)
    try:
        results = checks.check(args.only or None)
    except ValueError as e:
        raise SystemExit(f"oddbands: {e}") from None
    write_text(report, checks.report_markdown(results))
    if args.json:
        print(checks.to_json(results))
        return 0
    width = max(len(r["id"]) for r in results)
    for r in results:
        print(f"{r['id']:<{width}}  {r['verdict']:<9}  {r['difference']:.3g}  {r['reference']}"
              + (f"  [under reading: {r['reading']}]" if r["reading"] else ""))
    n = sum(r["verdict"] == "agrees" for r in results)
    print(f"{n} of {len(results)} agree; details in {report}", file=sys.stderr)
    return 0


def _spectrum_options(p, n_help):
    """The options ``bands`` and ``strip`` share: resolution, constants and outputs."""
    p.add_argument("lattice", help=f"one of {sorted(LIBRARY)}")
    p.add_argument("--n", type=int, default=200, help=n_help)
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a spring constant, each name once (default: every k = 1, every ko = 0)")
    p.add_argument("--vectors", action="store_true", help="also compute eigenvectors")
    p.add_argument("--out", help="write netCDF (complex encoded as a trailing 'reim' dim)")
    p.add_argument("--json", action="store_true", help="print JSON to stdout")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="oddbands", description="Spectra of lattices of odd springs.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("bands", help="eigenvalues along a Brillouin-zone path")
    _spectrum_options(p, "number of points along the path")
    p.add_argument("--path", default=None,
                   help="high-symmetry labels, e.g. GXMG (default: GMKG hexagonal, GXMG square)")
    p.set_defaults(func=cmd_bands)

    st = sub.add_parser("strip", help="spectrum of a strip (ribbon) with edge weights")
    _spectrum_options(st, "q_par points on [-pi/|T|, pi/|T|]")
    st.add_argument("--direction", default="zigzag", help="zigzag, armchair or n1,n2 (default zigzag)")
    st.add_argument("--width", type=int, default=20, help="cells across (default 20)")
    st.add_argument("--edges", default="free", choices=["free", "clamped"])
    st.set_defaults(func=cmd_strip)

    r = sub.add_parser("reproduce", help="regenerate the figures into figures/")
    r.add_argument("--out", default="figures")
    r.add_argument("--fast", action="store_true", help="coarse versions")
    r.add_argument("--only", help="one figure by name")
    r.add_argument("--jobs", type=int, default=None,
                   help="worker processes (default 2 on Linux, or 1 on one CPU; 1 elsewhere; >1 needs fork); "
                        "the figures are independent")
    r.set_defaults(func=cmd_reproduce)

    c = sub.add_parser("check", help="check the paper's printed derivations")
    c.add_argument("--json", action="store_true", help="print a JSON list of {id, reference, verdict, reading, detail}")
    c.add_argument("--report", default=None,
                   help=f"Markdown report path, in an existing folder (default {DEFAULT_REPORT}, folder created)")
    c.add_argument("--only", action="append", metavar="ID", help="run only this claim (repeatable)")
    c.set_defaults(func=cmd_check)

    args = parser.parse_args(argv)
    if argv is None and args.command == "reproduce":  # this process is the command itself
        rerun_if_forking(args.jobs, sys.argv[1:])
    try:
        return args.func(args)
    except OSError as e:  # unwritable folder, full disk, ...: one line, not a traceback
        if isinstance(e, storage.OutputError) or not e.filename:
            message = str(e)
        else:
            message = f"{e.filename}: {e.strerror}"
        raise SystemExit(f"oddbands: {message}") from None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
