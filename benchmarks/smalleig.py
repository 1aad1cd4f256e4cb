"""``python -m benchmarks.smalleig``: the compiled small eigensolver on the 4x4 honeycomb sweep.

In one run, at N q-points and 1 and all threads (numba.set_num_threads; LAPACK and numpy
stay single-threaded, OPENBLAS_NUM_THREADS=1 is set below):

(i)   sympy.lambdify of the honeycomb D + batched ``np.linalg.eigvals`` (the baseline a
      user would write; the same function as ``python -m benchmarks``),
(ii)  ``np.linalg.eigvals`` (LAPACK dgeev) on the package's real form D_r,
(iii) ``oddbands._smalleig.eigvals_real_batch`` on the same D_r,
(iv)  the pipeline: D_r built by ``oddbands.fast.real_matrices`` + (iii),
(v)   (iv) with the condition numbers (``eig_real_batch_with_bound``).

Every figure is a ratio of times measured in this one run (the machine is shared). The
accuracy table compares (iii) and (ii) against 40-digit mpmath on the same matrices.
Writes benchmarks/smalleig.md; ``--quick`` for N = 1e4 only.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

import oddbands as ob  # noqa: E402
from oddbands import _smalleig as se  # noqa: E402
from oddbands import fast  # noqa: E402
from oddbands._atomic import write_text  # noqa: E402

from .__main__ import best_of, lambdify_baseline  # noqa: E402

PARAMS = {"k1": 1.0, "k2": 0.3, "ko1": 0.3, "ko2": 0.09}  # as the sweep table of REPORT.md


def _timings(lat, N, rng, repeat=3):
    """Best of ``repeat`` rounds; each round times every route once, in turn, so that all
    see the same load of the shared machine."""
    q = rng.uniform(-5, 5, (N, 2))
    pv = {k: np.full(N, v) for k, v in PARAMS.items()}
    A = fast.real_matrices(lat, q, pv)
    routes = {"base": lambda: lambdify_baseline(lat, q, PARAMS, False),
              "build": lambda: fast.real_matrices(lat, q, pv),
              "lapack": lambda: np.linalg.eigvals(A),
              "kernel": lambda: se.eigvals_real_batch(A, return_fallbacks=True)[1],
              "pipe": lambda: se.eigvals_real_batch(fast.real_matrices(lat, q, pv)),
              "bound": lambda: se.eig_real_batch_with_bound(fast.real_matrices(lat, q, pv))}
    best = dict.fromkeys(routes, np.inf)
    cpu = dict.fromkeys(routes, np.inf)
    for _ in range(repeat):
        for name, fn in routes.items():
            c0 = time.process_time()
            t, out = best_of(fn, 1)
            cpu[name] = min(cpu[name], time.process_time() - c0)  # all threads' CPU time
            best[name] = min(best[name], t)
            if name == "kernel":
                fallbacks = out
    return dict(N=N, fallbacks=fallbacks, load=os.getloadavg()[0],
                cpu_ratio=cpu["base"] / cpu["pipe"], **best)


def _accuracy(lat, rng):
    """max |error| / max|λ| (and for the near-Γ set, / ||D_r||_2) of kernel and LAPACK."""
    from tests.test_smalleig import _exceptional_ko1, matched_error, mp_eigvals  # one definition

    sets = {"random q": (rng.uniform(-6, 6, (40, 2)), {})}
    ang = rng.uniform(0, 2 * np.pi, 30)
    small = np.logspace(-6, -8, 30)[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
    sets["|q| = 1e-6..1e-8"] = (small, {})
    rows = []
    for name, (q, extra) in sets.items():
        p = {k: np.full(len(q), v) for k, v in {**PARAMS, **extra}.items()}
        A = fast.real_matrices(lat, q, p)
        rows.append((name, *_errors(A, se.eigvals_real_batch(A), np.linalg.eigvals(A), mp_eigvals, matched_error)))
    q = np.array([[1.3, 0.4]])
    x = _exceptional_ko1(q)
    A = fast.real_matrices(lat, q, {k: np.array([v]) for k, v in {**PARAMS, "ko1": x, "ko2": 0.3 * x}.items()})
    rows.append((f"at an EP (ko1 = {x:.15f})", *_errors(A, se.eigvals_real_batch(A), np.linalg.eigvals(A),
                                                         mp_eigvals, matched_error)))
    return rows


def _errors(A, lam, lap, mp_eigvals, matched_error):
    out = np.zeros((2, 2))
    for a, l1, l2 in zip(A, lam, lap):
        ref = mp_eigvals(a)
        for r, l in enumerate((l1, l2)):
            e = matched_error(l, ref).max()
            out[r] = np.maximum(out[r], [e / np.abs(ref).max(), e / np.linalg.norm(a, 2)])
    return out[0, 0], out[1, 0], out[0, 1], out[1, 1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    sizes = [10_000] if args.quick else [100_000, 1_000_000]
    lat = ob.honeycomb()
    rng = np.random.default_rng(0)
    warm = rng.uniform(-5, 5, (fast.PARALLEL_MIN + 1, 2))
    pw = {k: np.full(len(warm), v) for k, v in PARAMS.items()}
    se.eig_real_batch_with_bound(fast.real_matrices(lat, warm, pw))  # compile / load the cache
    se.eig_real_batch_with_bound(fast.real_matrices(lat, warm[:10], {k: v[:10] for k, v in pw.items()}))
    lambdify_baseline(lat, warm[:10], PARAMS, False)
    rows = []
    for threads in sorted({1, numba.config.NUMBA_NUM_THREADS}):
        numba.set_num_threads(threads)
        for N in sizes:
            rows.append(dict(threads=threads, **_timings(lat, N, rng)))
            print(rows[-1], flush=True)
    acc = _accuracy(lat, rng)
    text = _report(rows, acc)
    print(text)
    if not args.quick:
        write_text(Path(__file__).resolve().parent / "smalleig.md", text)
    return 0


def _report(rows, acc):
    ns = lambda r, k: f"{r[k] / r['N'] * 1e9:.0f}"  # noqa: E731
    lines = ["# 4x4 honeycomb sweep: compiled small eigensolver (`python -m benchmarks.smalleig`)", "",
             f"{platform.platform()}, {os.cpu_count()} CPUs, numpy {np.__version__}, numba {numba.__version__}, "
             f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}. Ratios of times measured in this "
             "one run (best of 3 interleaved rounds); ns/q are context only (shared machine; load average "
             "on 2 cores in its column; the CPU-time ratio, less sensitive to that load, is the ratio of "
             "process CPU seconds, all threads summed, so at 2 threads it does not show the threads' gain). Threads: numba threads of the kernel; the "
             "baseline, LAPACK and the numpy real-form build are single-threaded.", "",
             "| threads | N | load avg | (i) lambdify + eigvals ns/q | D_r build ns/q | (ii) LAPACK on D_r | (iii) kernel on D_r "
             "| (iv) build + kernel | (v) + κ | (i)/(iv) | (i)/(iv) CPU time | (i)/(v) | (ii)/(iii) | build share of (iv) | fallbacks |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['threads']} | {r['N']:.0e} | {r['load']:.1f} | {ns(r, 'base')} | {ns(r, 'build')} | {ns(r, 'lapack')} | "
                     f"{ns(r, 'kernel')} | {ns(r, 'pipe')} | {ns(r, 'bound')} | **{r['base'] / r['pipe']:.1f}×** | {r['cpu_ratio']:.1f}× | "
                     f"{r['base'] / r['bound']:.1f}× | {r['lapack'] / r['kernel']:.1f}× | "
                     f"{r['build'] / r['pipe']:.0%} | {r['fallbacks']} |")
    big = [r for r in rows if r["N"] == max(x["N"] for x in rows)]
    floor = ", ".join(f"{r['base'] / r['pipe']:.1f}× at {r['threads']} thread(s)" for r in big)
    met = all(r["base"] / r["pipe"] >= 8 for r in big)
    lines += ["", f"Floor of issue 11 item 3, (i)/(iv) ≥ 8× at N = {big[0]['N']:.0e}: **{'met' if met else 'NOT met'}** "
              f"({floor}).",
              "", "Accuracy against 40-digit mpmath on the same real-form matrices (max over each set):", "",
              "| set | kernel err / max|λ| | LAPACK err / max|λ| | kernel err / ‖D_r‖₂ | LAPACK err / ‖D_r‖₂ |",
              "|---|---|---|---|---|"]
    for name, k1, l1, k2, l2 in acc:
        lines.append(f"| {name} | {k1:.1e} | {l1:.1e} | {k2:.1e} | {l2:.1e} |")
    lines += ["", "Near Γ the two acoustic eigenvalues (~|q|²) are determined by D_r only to ~ε‖D_r‖ "
              "(last two columns); the package's near-Γ refinement (kept) recovers their relative accuracy. "
              "At the EP the pair is nearly defective, and both solvers are at the √ε level the "
              "package's error bound allows.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
