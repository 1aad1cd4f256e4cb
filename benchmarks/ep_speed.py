"""EP tools per call (issue 11, floor 4): find_exceptional_points at one q, critical_ratio on a
200-point path, wave_fraction at rtol 1e-4, each beside a baseline a user would write, in one run.

    python -m benchmarks.ep_speed [--json out.json]

Timing: best of repeats, per call; on a shared machine the process's CPU time where it is
below the wall time (another process holding the core is not this code's cost). The EP row
also gives the median and best of 200 single calls timed alone (wall time, load included).
Baselines are plain numpy + scipy, never the package's own parts: the triangular D(q) =
(k + k^o ε) A(q) from its closed form (A below), the stable discriminant
(D00 - D11)² + 4 D01 D10 root-found by ``scipy.optimize.brentq`` (what the issue's ~11 µs
measures), and the exact threshold r_c = sqrt(((Axx - Ayy)² + 4Axy²)/(4 det A))
(benchmarks/REPORT.md, "Locating an EP") as the accuracy reference. Times are the best of
repeats (warm caches, one thread: nothing here is threaded).
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from scipy import optimize

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import oddbands as ob  # noqa: E402

S3 = np.sqrt(3.0)
EPS = np.finfo(float).eps


def tri_A(q):
    """A(q) of the triangular lattice (D = (k + k^o ε) A), written out as a user would."""
    q = np.asarray(q, float)
    c = np.cos(q[..., 0] / 2) * np.cos(S3 * q[..., 1] / 2)
    Axx = 3 - 2 * np.cos(q[..., 0]) - c
    Ayy = 3 - 3 * c
    Axy = S3 * np.sin(q[..., 0] / 2) * np.sin(S3 * q[..., 1] / 2)
    return Axx, Ayy, Axy


def exact_rc(q):
    Axx, Ayy, Axy = tri_A(q)
    return np.sqrt(((Axx - Ayy) ** 2 + 4 * Axy**2) / (4 * (Axx * Ayy - Axy**2)))


def user_root(q, lo=0.3, hi=1.0):
    """A user's EP at one q: numpy D(k^o) and brentq on its stable discriminant."""
    Axx, Ayy, Axy = tri_A(q)
    A = np.array([[Axx, Axy], [Axy, Ayy]])
    eps = np.array([[0.0, 1.0], [-1.0, 0.0]])

    def disc(ko):
        D = (np.eye(2) + ko * eps) @ A
        return (D[0, 0] - D[1, 1]) ** 2 + 4 * D[0, 1] * D[1, 0]

    return optimize.brentq(disc, lo, hi, xtol=1e-300, rtol=4 * EPS)


def best(fn, repeat=7, number=None):
    """Best wall time per call over ``repeat`` rounds, and the result. On a shared machine
    the CPU time of this process (``time.process_time``) is the steadier figure: the
    smaller of the two is reported (both count only this process's work when it runs).
    Calls under a millisecond run in rounds of ~5 ms, at least 30 of them (timeit's rule:
    the best of many short rounds is the one the other processes disturbed least)."""
    fn()
    if number is None:
        t0 = time.perf_counter()
        fn()
        t1 = max(time.perf_counter() - t0, 1e-7)
        number = max(1, int(5e-3 / t1))
        if t1 < 1e-3:
            repeat = max(repeat, 30)
    times = []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(number):
            out = fn()
        times.append(min(time.perf_counter() - t0, time.process_time() - c0) / number)
    return min(times), out


def single_calls(fn, n=200):
    """Median and best wall time of ``n`` single calls, each timed alone (what one call of a
    user's loop costs on this host, its load included; the rounds of :func:`best` hide it)."""
    fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    ts.sort()
    return ts[n // 2], ts[0]


def run():
    tri = ob.triangular()
    q0 = np.array([1.0, 0.5])
    rows = []
    rc = float(exact_rc(q0))
    # a new q array each call, as a user calls it (one array object reused would hit
    # per-call identity caches a user's calls never hit)
    t_fep, eps = best(lambda: ob.find_exceptional_points(tri, "ko", np.array([1.0, 0.5]), (0.3, 1.0), k=1.0))
    n_ep = eps.sizes["ep"]
    med, first = single_calls(lambda: ob.find_exceptional_points(tri, "ko", np.array([1.0, 0.5]), (0.3, 1.0), k=1.0))
    t_user, r_user = best(lambda: user_root(q0))
    t_exact, _ = best(lambda: exact_rc(q0))
    rows.append({"what": "find_exceptional_points(triangular, 'ko', one q), certified Dataset",
                 "seconds": t_fep, "per_ep": t_fep / max(n_ep, 1), "floor": 100e-6,
                 "rel_error": abs(float(eps.ko[0]) - rc) / rc, "eps": n_ep,
                 "median_single_call": med, "best_single_call": first})
    rows.append({"what": "baseline: numpy D + brentq on the stable discriminant (no certificate)",
                 "seconds": t_user, "rel_error": abs(r_user - rc) / rc})
    rows.append({"what": "closed form r_c (the reference)", "seconds": t_exact, "rel_error": 0.0})
    # many q: the worst relative error against the closed form
    rng = np.random.default_rng(3)
    qs = rng.uniform(-2.5, 2.5, (50, 2))
    qs = qs[np.hypot(*qs.T) > 0.3]
    err = max(abs(float(ob.find_exceptional_points(tri, "ko", q, (0.5 * exact_rc(q), 2 * exact_rc(q)), k=1.0).ko[0])
                  - exact_rc(q)) / exact_rc(q) for q in qs)
    rows[0]["max_rel_error_random_q"] = err

    path = ob.bz_path(tri, "GMKG", 200)
    t_cr, rcs = best(lambda: ob.critical_ratio(tri, path, k=1.0), repeat=5)
    t_cr_exact, ref = best(lambda: exact_rc(path.values), repeat=5)
    ok = np.isfinite(ref) & (ref > 1e-6)
    rows.append({"what": "critical_ratio(triangular, 200-point GMKG path)", "seconds": t_cr, "floor": 20e-3,
                 "rel_error": float(np.max(np.abs(rcs.values[ok] - ref[ok]) / ref[ok]))})
    rows.append({"what": "baseline: closed form r_c on the same path (numpy)", "seconds": t_cr_exact})

    t_wf, wf = best(lambda: ob.wave_fraction(tri, rtol=1e-4, k=1.0, ko=0.5), repeat=5)
    n = 2048  # reference: the sign of the closed-form discriminant on a fine grid of the cell
    b = np.array(ob.bz.reciprocal_vectors(tri))
    f = (np.arange(n) + 0.5) / n
    Q = f[:, None, None] * b[0] + f[None, :, None] * b[1]
    Axx, Ayy, Axy = tri_A(Q)
    frac = float(np.mean((Axx - Ayy) ** 2 + 4 * Axy**2 - 4 * 0.5**2 * (Axx * Ayy - Axy**2) < 0))
    rows.append({"what": "wave_fraction(triangular, rtol=1e-4)", "seconds": t_wf, "floor": 20e-3,
                 "abs_error_vs_2048_grid": abs(float(wf.value) - frac), "error_estimate": float(wf.error)})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    rows = run()
    base = rows[1]["seconds"]
    print(f"threads: 1 (OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}); load {os.getloadavg()[0]:.2f}")
    for r in rows:
        extra = ", ".join(f"{k}={v:.3g}" for k, v in r.items() if k not in ("what", "seconds") and isinstance(v, float))
        print(f"{r['seconds'] * 1e6:12.1f} us  {r['what']}  ({extra})")
    print(f"find_exceptional_points / user root-find: {rows[0]['seconds'] / base:.1f}x "
          f"(certificate and Dataset included); floor {rows[0]['per_ep'] / 100e-6:.2f} of 100 us per EP")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
