"""``python -m benchmarks``: speed against error, written to benchmarks/REPORT.md.

Every speed figure is a ratio of times measured in this one run, in this process (the
machine is shared and noisy; absolute times are context only). ``--quick`` uses small
sizes to check the script itself.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import sympy as sp

import oddbands as ob
from oddbands import exceptional as ex
from oddbands import fast
import oddbands.spectra  # noqa: F401  (THREADS is read and set here)
from oddbands.moduli import numeric_stiffness
from oddbands.numeric import numeric_dynamical_matrix, reference_dynamical_matrix
from oddbands.symbolic import parameter_symbol
from oddbands._atomic import savefig, write_text

from .frontdoor import ceiling_2x2, loop_seconds_per_point, per_call, plain_loop, startup, startup_increment

HERE = Path(__file__).resolve().parent


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


# -- baselines --------------------------------------------------------------------------
def loop_baseline(lattice, q, params, vectors):
    """Per-point Python loop as a user would write it without oddbands: numpy assembles D(q)
    from the bond list at each q and calls eigvals/eig (benchmarks/frontdoor.py)."""
    return plain_loop(lattice, params, q, vectors)


def lambdify_baseline(lattice, q, params, vectors):
    """sympy.lambdify of D (nested lists, constants broadcast by hand) + batched eigvals/eig."""
    D = ob.dynamical_matrix(lattice)
    args = (ob.qx, ob.qy, *(parameter_symbol(p) for p in lattice.parameters))
    f = lambdify_baseline.cache.get(lattice)
    if f is None:
        f = lambdify_baseline.cache[lattice] = sp.lambdify(args, D.tolist(), "numpy")
    rows = f(q[:, 0], q[:, 1], *(params[p] for p in lattice.parameters))
    M = np.array([[np.broadcast_to(e, q.shape[:1]) for e in row] for row in rows])
    M = np.moveaxis(M, (0, 1), (-2, -1))
    return (np.linalg.eig if vectors else np.linalg.eigvals)(M)


lambdify_baseline.cache = {}


# -- sections -----------------------------------------------------------------------------
def section_strip(width, n_q):
    """A strip sweep (issue 14): ``spectrum`` of a zigzag honeycomb strip (eigenvalues, right
    and left vectors, edge weights) against a user's route: lambdify the strip's sympy D
    (nested lists, constants broadcast by hand) and batched ``np.linalg.eig``."""
    hc = ob.honeycomb()
    params = dict(k1=9.6, k2=0.4, ko1=3.0, ko2=-0.5)
    s = ob.strip(hc, "zigzag", width)
    q = np.linspace(-np.pi, np.pi, n_q)
    t0 = time.perf_counter()
    D = ob.dynamical_matrix(s.supercell)  # the user's symbolic D of the ribbon
    t_sym = time.perf_counter() - t0
    args = (ob.qx, ob.qy, *(parameter_symbol(p) for p in s.parameters))

    def baseline():
        f = sp.lambdify(args, D.tolist(), "numpy")
        qq = q[:, None] * s.tangent
        rows = f(qq[:, 0], qq[:, 1], *(params[p] for p in s.parameters))
        M = np.array([[np.broadcast_to(e, q.shape) for e in row] for row in rows])
        return np.linalg.eig(np.moveaxis(M, (0, 1), (-2, -1)))

    t_base, (lam_b, _) = best_of(baseline, 1)
    t0 = time.perf_counter()
    ob.spectrum(s, q[:1], **params)  # first call: harmonics (lambdify once, cached)
    t_setup = time.perf_counter() - t0
    t_ob, ds = best_of(lambda: ob.spectrum(s, q, **params), 1)
    err = max(_match_err(a, b) for a, b in zip(ds.eigenvalue.values[::97], lam_b[::97]))
    return {"width": width, "n_q": n_q, "dim": s.dim, "symbolic_s": t_sym, "baseline_s": t_base,
            "oddbands_setup_s": t_setup, "oddbands_s": t_ob, "ratio": t_base / t_ob,
            "max_rel_difference": err / float(np.abs(lam_b).max()),
            "real_form": ob.strips.inversion(s) is not None,
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "unset")}


def _set_threads(n):
    """Threads of the package's parallel parts (numba kernels, chunked LAPACK)."""
    spec = sys.modules["oddbands.spectra"]
    spec.THREADS = n
    if fast.HAVE_NUMBA:
        import numba
        numba.set_num_threads(n)


#: Interleaved samples of the package call and the ceiling per round of the lambdify baseline
#: (eigenvalue sweeps; with vectors, one)
SHORT_ROUNDS = 3


def section_speed(sizes, loop_max, threads=None, lattices=("triangular", "honeycomb"), modes=(False, True)):
    """Sweep timings of ``spectrum`` against the baselines; ``lattices`` and ``modes`` (vectors
    False/True) select a part (the whole section takes minutes on a shared machine)."""
    cases = [("triangular", ob.triangular(), {"k": 1.0, "ko": 0.5}),
             ("honeycomb", ob.honeycomb(), {"k1": 1.0, "k2": 0.3, "ko1": 0.3, "ko2": 0.09})]
    cases = [c for c in cases if c[0] in lattices]
    rows = []
    rng = np.random.default_rng(0)
    all_threads = os.cpu_count() or 1
    for nthreads in (threads or [1, all_threads]):
        _set_threads(nthreads)
        for name, lat, params in cases:
            ob.spectrum(lat, rng.uniform(-5, 5, (fast.PARALLEL_MIN + 1, 2)), **params)  # compile / cache
            ob.spectrum(lat, rng.uniform(-5, 5, (10, 2)), vectors=True, **params)
            lambdify_baseline(lat, rng.uniform(-5, 5, (10, 2)), params, False)
            ceiling = ceiling_2x2(lat, params) if lat.n_sites == 1 and fast.HAVE_NUMBA else None
            if ceiling is not None:
                qc = rng.uniform(-5, 5, (1000, 2))
                out = ceiling(qc[:, 0], qc[:, 1], np.empty((1000, 2), complex))
                ref = ob.spectrum(lat, qc, **params).eigenvalue.values
                assert np.abs(out - ref).max() <= 1e-13 * np.abs(ref).max()  # the same numbers
            for vectors in modes:
                for N in sizes:
                    q = rng.uniform(-5, 5, (N, 2))
                    rep = 3 if N <= 100_000 else 2
                    # the public call with its defaults (omega included); timed interleaved with
                    # the ceiling (the machine's load drifts: the ratio needs the same moments)
                    # and with lambdify + batched eigvals: one kernel call's time swings 2-3x from
                    # moment to moment on this shared host (the same call measured 0.98-2.7 µs/q
                    # at 1e6 within a minute), so each ratio takes the best of interleaved rounds
                    # (the package call and the ceiling, ~0.1 s each, take SHORT_ROUNDS interleaved
                    # samples per round of the lambdify baseline, which takes seconds and so
                    # averages the load over its own run: the best-of rule needs more samples of a
                    # short call to see a quiet moment, and both short calls get the same number)
                    t_odd, t_ceil, t_lam, t_fresh = np.inf, None, np.inf, None
                    buf = np.empty((N, 2), complex) if ceiling is not None and not vectors else None
                    for _ in range(rep + 2):
                        for _ in range(1 if vectors else SHORT_ROUNDS):
                            t_odd = min(t_odd, best_of(lambda: ob.spectrum(lat, q, vectors=vectors, **params), 1)[0])
                            if buf is not None:
                                # into a buffer reused across calls (the floor's ceiling: no page
                                # faults), and into a fresh array per call, as a function returning
                                # its result pays them (first touch of new memory, like spectrum's outputs)
                                tc, _ = best_of(lambda: ceiling(q[:, 0], q[:, 1], buf), 1)
                                t_ceil = tc if t_ceil is None else min(t_ceil, tc)
                                tf, _ = best_of(lambda: ceiling(q[:, 0], q[:, 1], np.empty((N, 2), complex)), 1)
                                t_fresh = tf if t_fresh is None else min(t_fresh, tf)
                        t_lam = min(t_lam, best_of(lambda: lambdify_baseline(lat, q, params, vectors), 1)[0])
                    # the share of a default call that the per-eigenvalue error_bound costs
                    t_nobound, _ = best_of(lambda: ob.spectrum(lat, q, vectors=vectors, error_bound=False, **params), rep)
                    nl = min(N, loop_max)
                    # best of 4 parts of the nl points, as every other time here is a best of repeats
                    t_loop = N * loop_seconds_per_point(lat, params, q[:nl], vectors, 4)
                    rows.append({"lattice": name, "N": N, "mode": "vectors" if vectors else "values",
                                 "threads": nthreads, "oddbands_s": t_odd, "lambdify_s": t_lam, "loop_s": t_loop,
                                 "ceiling_s": t_ceil, "ceiling_fresh_s": t_fresh, "loop_measured_points": nl,
                                 "without_error_bound_s": t_nobound,
                                 "error_bound_share": max(t_odd - t_nobound, 0.0) / t_odd,
                                 "vs_loop": t_loop / t_odd, "vs_lambdify": t_lam / t_odd,
                                 "vs_ceiling": (t_odd / t_ceil) if t_ceil else None,
                                 "vs_ceiling_fresh": (t_odd / t_fresh) if t_fresh else None,
                                 "ns_per_point": 1e9 * t_odd / N})
                    r = rows[-1]
                    extra = (f"  {r['vs_ceiling']:.2f}x ceiling time ({r['vs_ceiling_fresh']:.2f}x with a fresh output)"
                             if t_ceil else "")
                    print(f"  [{nthreads} thr] {name:10s} {r['mode']:7s} N={N:>8d}  {r['ns_per_point']:8.1f} ns/pt  "
                          f"x{r['vs_loop']:7.1f} loop  x{r['vs_lambdify']:5.2f} lambdify{extra}", flush=True)
    _set_threads(all_threads)
    return rows


MEM_SCRIPT = """
import sys, numpy as np, oddbands as ob


def hwm():
    # VmHWM: this process image's peak RSS. (getrusage's ru_maxrss survives fork+exec on
    # Linux and would report the benchmark parent's peak instead.)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])


name, N, omega = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
lat = ob.triangular() if name == "triangular" else ob.honeycomb()
p = {"k": 1.0, "ko": 0.5} if name == "triangular" else {"k1": 1.0, "k2": 0.3, "ko1": 0.3, "ko2": 0.09}
q = np.random.default_rng(0).uniform(-5, 5, (N, 2))
ob.spectrum(lat, q[:10], **p)
base = hwm()
ds = ob.spectrum(lat, q, omega=omega, **p)
print(base, hwm(), ds.eigenvalue.nbytes)
"""


def section_memory(N):
    out = []
    for name, omega in (("triangular", True), ("honeycomb", True), ("honeycomb", False)):
        t = time.perf_counter()
        res = subprocess.run([sys.executable, "-c", MEM_SCRIPT, name, str(N), "1" if omega else "0"],
                             capture_output=True, text=True, check=True)
        base, peak, nbytes = map(int, res.stdout.split())
        out.append({"lattice": name, "N": N, "omega": omega, "peak_MB": peak / 1024, "before_sweep_MB": base / 1024,
                    "result_MB": nbytes / 2**20, "seconds": time.perf_counter() - t})
        print(f"  memory {name} omega={omega}: peak {peak / 1024:.0f} MB", flush=True)
    return out


def section_ep_location():
    lat = ob.triangular()
    q0 = np.array([1.0, 0.5])
    A = numeric_dynamical_matrix(lat)(q0, k=1.0, ko=0.0)  # = A(q0) for k = 1
    exact = np.sqrt(((A[0, 0] - A[1, 1]) ** 2 + 4 * A[0, 1] ** 2) / (4 * np.linalg.det(A))).real
    f = numeric_dynamical_matrix(lat)

    def split(r):
        lam = np.linalg.eigvals(f(q0, k=1.0, ko=r))
        return abs(lam[0] - lam[1])

    from scipy import optimize
    methods = {}
    for M in (100, 10_000):
        def grid(M=M):
            rs = np.linspace(0, 1, M + 1)
            return rs[np.argmin([split(r) for r in rs])]
        methods[f"grid scan of |λ1-λ2| ({M} points)"] = grid
    methods["minimiser of |λ1-λ2| (bounded Brent)"] = lambda: optimize.minimize_scalar(
        split, bounds=(0, 1), method="bounded", options={"xatol": 1e-14}).x
    methods["sign change of the eigenvalue indicator (Brent)"] = lambda: optimize.brentq(
        lambda r: float(ex._wave_indicator_from_eigs(np.linalg.eigvals(f(q0, k=1.0, ko=r)))), 0.3, 1.0,
        xtol=1e-300, rtol=4 * np.finfo(float).eps)
    methods["root of the stable discriminant (find_exceptional_points)"] = lambda: float(
        ex.find_exceptional_points(lat, "ko", q0, (0.3, 1.0), n_scan=8, k=1.0).value[0])
    methods["closed form r_c = sqrt(((Axx-Ayy)^2 + 4Axy^2)/(4 det A))"] = lambda: np.sqrt(
        ((A[0, 0] - A[1, 1]) ** 2 + 4 * A[0, 1] ** 2) / (4 * np.linalg.det(A))).real
    rows = []
    for name, fn in methods.items():
        t, val = best_of(fn, 3)
        rows.append({"method": name, "seconds": t, "rel_error": abs(float(val) - exact) / exact})
    return rows, exact


def _mp_eigs(lattice, q, params, dps=40):
    import mpmath
    D = ob.dynamical_matrix(lattice)
    subs = {ob.qx: sp.Float(q[0], dps), ob.qy: sp.Float(q[1], dps),
            **{parameter_symbol(p): sp.Float(v, dps) for p, v in params.items()}}
    with mpmath.workdps(dps):
        return np.array([complex(e) for e in mpmath.eig(mpmath.matrix(D.evalf(dps, subs=subs).tolist()),
                                                          left=False, right=False)])


def _match_err(a, b):
    from scipy.optimize import linear_sum_assignment
    cost = np.abs(a[:, None] - b[None, :])
    i, j = linear_sum_assignment(cost)
    return cost[i, j].max()


def section_fast_accuracy(npts):
    rng = np.random.default_rng(3)
    rows = []
    tri, hc = ob.triangular(), ob.honeycomb()
    pt, ph = {"k": 1.0, "ko": 0.5}, {"k1": 1.0, "k2": 0.3, "ko1": 0.3, "ko2": 0.09}
    q = rng.uniform(-5, 5, (npts, 2))
    refs_t = [_mp_eigs(tri, qq, pt) for qq in q]
    refs_h = [_mp_eigs(hc, qq, ph) for qq in q]
    paths = {
        "triangular: closed form (numba)": lambda: fast.eigenvalues_2x2(tri, q, pt, use_numba=True) if fast.HAVE_NUMBA else None,
        "triangular: closed form (numpy)": lambda: fast.eigenvalues_2x2(tri, q, pt, use_numba=False),
        "triangular: general eig of D": lambda: ob.spectrum(tri, q, fast=False, **pt).eigenvalue.values,
        "honeycomb: real form, threaded": lambda: ob.spectrum(hc, q, **ph).eigenvalue.values,
        "honeycomb: general complex eig": lambda: ob.spectrum(hc, q, fast=False, **ph).eigenvalue.values,
    }
    for name, fn in paths.items():
        lam = fn()
        if lam is None:
            continue
        refs = refs_t if name.startswith("tri") else refs_h
        err = max(_match_err(l, r) / np.abs(r).max() for l, r in zip(lam, refs))
        rows.append({"path": name, "max_rel_error": err})
    return rows


def charpoly_eigenvalues(M):
    """Eigenvalues via the characteristic polynomial: Newton's identities on traces of
    powers give the coefficients, then the roots as eigenvalues of the companion matrix."""
    n = M.shape[-1]
    P = np.broadcast_to(np.eye(n), M.shape).copy()
    p = []
    for _ in range(n):
        P = P @ M
        p.append(np.trace(P, axis1=-2, axis2=-1))
    c = [np.ones(M.shape[:-2])]
    for k in range(1, n + 1):
        c.append(-sum(c[k - j] * p[j - 1] for j in range(1, k + 1)) / k)
    comp = np.zeros(M.shape, dtype=M.dtype)
    comp[..., 0, :] = -np.stack(c[1:], axis=-1)
    comp[..., np.arange(1, n), np.arange(n - 1)] = 1
    return np.linalg.eigvals(comp)


def section_charpoly(N):
    """Characteristic-polynomial route against the real-form eigen-solve (honeycomb)."""
    hc = ob.honeycomb()
    ph = {"k1": 1.0, "k2": 0.3, "ko1": 0.3, "ko2": 0.09}
    q = np.random.default_rng(5).uniform(-5, 5, (N, 2))
    pa = {k: np.float64(v) for k, v in ph.items()}
    Dr = fast.real_matrices(hc, q, pa)
    t_eig, e1 = best_of(lambda: np.linalg.eigvals(Dr))
    t_cp, e2 = best_of(lambda: charpoly_eigenvalues(Dr))
    refs = [_mp_eigs(hc, qq, ph) for qq in q[:50]]
    err = lambda e: max(_match_err(a, r) / np.abs(r).max() for a, r in zip(e[:50], refs))  # noqa: E731
    return {"N": N, "eig_s": t_eig, "charpoly_s": t_cp, "eig_err": err(e1), "charpoly_err": err(e2)}


def section_small_q():
    rows = []
    tri, hc = ob.triangular(), ob.honeycomb()
    pt, ph = {"k": 1.0, "ko": 0.3}, {"k1": 1.0, "k2": 0.3, "ko1": 0.2, "ko2": -0.05}
    qhat = np.array([0.6, 0.8])
    for qq in 10.0 ** -np.arange(1, 9):
        q = qq * qhat
        ref_t = np.sort(np.abs(_mp_eigs(tri, q, pt, 60)))[:2] / qq**2
        ref_h = np.sort(np.abs(_mp_eigs(hc, q, ph, 60)))[:2] / qq**2
        naive_t = np.sort(np.abs(np.linalg.eigvals(reference_dynamical_matrix(tri, q, **pt))))[:2] / qq**2
        stable_t = np.sort(np.abs(ob.spectrum(tri, q, **pt).eigenvalue.values))[:2] / qq**2
        plain_h = np.sort(np.abs(ob.spectrum(hc, q, accurate_gamma=False, **ph).eigenvalue.values))[:2] / qq**2
        refined_h = np.sort(np.abs(ob.spectrum(hc, q, **ph).eigenvalue.values))[:2] / qq**2
        rel = lambda a, r: float(np.max(np.abs(a - r) / np.abs(r)))  # noqa: E731
        rows.append({"q": qq, "tri_naive_1-cos": rel(naive_t, ref_t), "tri_sin2": rel(stable_t, ref_t),
                     "hc_plain_eig": rel(plain_h, ref_h), "hc_translation_basis": rel(refined_h, ref_h)})
    return rows


def section_cauchy_born():
    rows = []
    lat = ob.honeycomb()
    params = {"k1": 1.0, "k2": 0.3, "ko1": 0.4, "ko2": -0.07}
    t_sym, cb = best_of(lambda: ob.cauchy_born(lat), 1)
    subs = {parameter_symbol(p): v for p, v in params.items()}
    exact = np.array(sp.Array(cb.K).subs(subs).tolist(), dtype=float)
    rows.append({"method": "symbolic Cauchy–Born (exact; first call)", "h": None, "seconds": t_sym, "max_error": 0.0})
    for h in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7):
        t, K = best_of(lambda: numeric_stiffness(lat, h=h, **params), 1)
        rows.append({"method": "nonlinear finite differences", "h": h, "seconds": t,
                     "max_error": float(np.abs(K - exact).max())})
    return rows


def section_distributed(n_ratios, n_grid):
    from oddbands.sweep import wave_fraction_sweep
    lat = ob.triangular()
    ratios = np.linspace(0.0, 1.0, n_ratios)
    wave_fraction_sweep(lat, ratios[:2], 16)
    t = time.perf_counter()
    frac = wave_fraction_sweep(lat, ratios, n_grid, block=1 << 20)
    dt = time.perf_counter() - t
    return {"evaluations": int(frac.attrs["evaluations"]), "seconds": dt,
            "throughput_per_s": frac.attrs["evaluations"] / dt, "grid": f"{n_grid}x{n_grid}",
            "ratios": n_ratios, "ratio_near_0.5": float(ratios[np.argmin(np.abs(ratios - 0.5))]),
            "fraction_near_0.5": float(frac.sel(ratio=ratios[np.argmin(np.abs(ratios - 0.5))]))}


def machine():
    info = {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count(),
            "numpy": np.__version__, "sympy": sp.__version__, "numba": None, "numba_threads": None,
            "spectrum_threads": sys.modules["oddbands.spectra"].THREADS,
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "unset")}
    if fast.HAVE_NUMBA:
        import numba
        info.update(numba=numba.__version__, numba_threads=numba.get_num_threads())
    return info


def plot(ep_rows, small_rows, cb_rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.6))
    ax = axes[0]
    for r in ep_rows:
        ax.loglog(r["seconds"], max(r["rel_error"], 1e-17), "o", label=r["method"] if len(r["method"]) <= 60 else r["method"].split(" = ")[0])
    ax.set_xlabel("time [s]"), ax.set_ylabel("relative error of r_c"), ax.set_title("locating an EP")
    ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.2))  # below the axes: the points fill the frame
    ax = axes[1]
    qs = [r["q"] for r in small_rows]
    for key in ("tri_naive_1-cos", "tri_sin2", "hc_plain_eig", "hc_translation_basis"):
        ax.loglog(qs, [max(r[key], 1e-17) for r in small_rows], "o-", label=key)
    ax.set_xlabel("|q|"), ax.set_ylabel("relative error of λ/|q|²"), ax.set_title("acoustic branches near Γ")
    ax.legend(fontsize=7)
    ax = axes[2]
    fd = [r for r in cb_rows if r["h"]]
    ax.loglog([r["h"] for r in fd], [r["max_error"] for r in fd], "o-")
    ax.set_xlabel("strain step h"), ax.set_ylabel("max |K_FD - K_exact|"), ax.set_title("Cauchy–Born: FD vs symbolic")
    fig.tight_layout()
    savefig(fig, path, dpi=120)
    plt.close(fig)


def _share(row):
    """Fraction of the spectrum call spent on the default per-eigenvalue error_bound."""
    v = row.get("error_bound_share")
    return "not measured" if v is None else f"{100 * v:.0f}%"


def _fmt_t(t):
    return f"{t * 1e6:.0f} µs" if t < 1e-3 else f"{t * 1e3:.2f} ms" if t < 1 else f"{t:.2f} s"


def report(res):
    m = res["machine"]
    L = ["# oddbands benchmark report", "",
         "Reproduce: `python -m benchmarks` from the repository root (about 10 minutes; `--only SECTION` "
         "re-measures one section).", "",
         f"Generated by `python -m benchmarks` on {m['platform']}, {m['cpus']} CPUs, Python {m['python']}, "
         f"numpy {m['numpy']}, numba {m['numba']} ({m['numba_threads']} threads), spectrum threads "
         f"{m['spectrum_threads']}, OPENBLAS_NUM_THREADS={m['OPENBLAS_NUM_THREADS']}. Every speed figure is a "
         "ratio of times measured in this one run; absolute times are context only (the machine is shared).", "",
         "## Spectral sweeps", "",
         "Baselines, run in the same process, none built from the package's parts "
         "(benchmarks/frontdoor.py): (i) a per-point Python loop as a user would write it: numpy assembles D(q) "
         "from the bond list at each q and calls `np.linalg.eigvals`/`eig` (for N = 1e6 timed on a measured subset "
         "and scaled linearly; the best of 4 equal parts of it, as the other times are bests of repeats); (ii) `sympy.lambdify` of D plus batched `np.linalg.eigvals`/`eig`, timed in rounds interleaved with the package call (and the ceiling), each the best of its rounds; (iii) for the "
         "2x2 closed form, a hand-written numba kernel (parallel over q; the sines by a vectorized loop of its own, "
         "as libm's `sin` is a call per value; eigenvalues only, into a buffer reused across calls), the ceiling "
         "(the next column: the same kernel writing a fresh array per call, as a function returning its result "
         "does, paying the first touch of new memory as spectrum's outputs do). oddbands is the public "
         "`spectrum(...)` with its defaults (`omega` included; sorted, gauge-fixed; with vectors also the "
         "biorthonormal left vectors, which the baselines do not compute). Threads: the package's numba kernels "
         "and chunked LAPACK calls (and the ceiling) run on the stated number of threads. The last column is the share "
         "of a default call that its per-eigenvalue `error_bound` costs (a call with `error_bound=False`).", "",
         "| threads | lattice | mode | N | oddbands ns/pt | × per-point loop | × lambdify + batched | oddbands time / ceiling time | / ceiling, fresh output | error_bound share |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["speed"]:
        ceil = f"{r['vs_ceiling']:.2f}" if r.get("vs_ceiling") else "—"
        fresh = f"{r['vs_ceiling_fresh']:.2f}" if r.get("vs_ceiling_fresh") else "—"
        L.append(f"| {r.get('threads', '?')} | {r['lattice']} | {r['mode']} | {r['N']:.0e} | {r['ns_per_point']:.1f} | "
                 f"{r['vs_loop']:.0f} | {r['vs_lambdify']:.2f} | {ceil} | {fresh} | {_share(r)} |")
    if res.get("per_call"):
        L += ["", "## Front door: per call (warm) and start-up", "",
              "Per call: best of several warm calls of the public function, one process.", "",
              "| call | time | target | met |", "|---|---|---|---|"]
        for r in res["per_call"]:
            tgt = r["target_s"]
            L.append(f"| `{r['call']}` | {_fmt_t(r['seconds'])} | {_fmt_t(tgt) if tgt else '—'} | "
                     f"{('yes' if r['seconds'] <= tgt else '**no**') if tgt else '—'} |")
    if res.get("startup"):
        su = res["startup"]
        L += ["", f"Start-up: wall time of a fresh `python -c ...` (best of 3; the interpreter alone takes "
              f"{su[0]['python_start_s']:.2f} s here). Warm: the kernel cache filled by an earlier run; cold: an empty "
              "`ODDBANDS_CACHE_DIR` (first run after install: sympy derivation and numba compilation).", "",
              "| what | warm cache | cold cache | target (warm) |", "|---|---|---|---|"]
        targets = {"import oddbands": 0.3, "first spectrum, triangular (one q)": 0.3,
                   "first spectrum, honeycomb (one q)": 1.0, "oddbands bands honeycomb (CLI)": 1.5}
        for r in su:
            t = targets.get(r["what"])
            L.append(f"| {r['what']} | {r['warm_s']:.2f} s | {r['cold_s']:.2f} s | {f'{t:g} s' if t else '—'} |")
    if res.get("startup_increment"):
        si = res["startup_increment"]
        L += ["", f"Start-up increment (benchmarks/frontdoor.py `startup_increment`): fresh processes, warm caches, "
              f"{si['repeat']} interleaved rounds; *bytecode*: the package's compiled modules cached (as installed), "
              "*source*: `PYTHONDONTWRITEBYTECODE=1` (the package compiled in every process). Best: difference "
              "of the two entries' fastest processes; paired: median [min, max] of the difference within a round.",
              "", "| mode | what | above | best wall (CPU) | paired wall | paired CPU |", "|---|---|---|---|---|---|"]
        for r in si["increments"]:
            w, c = r["wall_s"], r["cpu_s"]
            L.append(f"| {r['mode']} | {r['what']} | `{r['above']}` | {1e3 * r['best_wall_s']:+.0f} ms "
                     f"({1e3 * r['best_cpu_s']:+.0f} ms) | {1e3 * w['median']:+.0f} ms "
                     f"[{1e3 * w['min']:+.0f}, {1e3 * w['max']:+.0f}] | {1e3 * c['median']:+.0f} ms |")
        for r in si["rows"]:
            if "in_process" in r:
                w, c = r["in_process"]["wall_s"], r["in_process"]["cpu_s"]
                L.append(f"| {r['mode']} | {r['what']}, timed inside the process | `import numpy, xarray` done | "
                         f"{1e3 * w['min']:.1f} ms ({1e3 * c['min']:.1f} ms) | {1e3 * w['median']:.1f} ms median | "
                         f"{1e3 * c['median']:.1f} ms median |")
    floors = res["floors"]
    L += ["", "### Floors (issue 11)", "", "| floor | measured | met |", "|---|---|---|"]
    L += [f"| {k} | {v['value']} | {'yes' if v['met'] else '**no**'} |" for k, v in floors.items()]
    L += ["",
          "Where the time goes (cProfile, line timing, instruction counts; sessions 5-7), for the floors "
          "not met or not met in every run:", "",
          "- 4x4 (honeycomb): one generated numba kernel per lattice (oddbands/_realkernel.py) builds D_r, runs "
          "Hessenberg + Francis QR, Smith's bound and the band order in one pass; the points it flags (near "
          "Γ, large κ) go through a second compiled kernel (oddbands/_nearkernel.py). The ratio to lambdify + "
          "batched eigvals moves between ≈ 6x and 25x from run to run on this shared machine (the two "
          "logical CPUs share a core, so even CPU time depends on the neighbour's load); what remains in the "
          "kernel is the QR itself (≈ 2 sweeps per matrix).",
          "- `find_exceptional_points` at one q (a new q array each call): D at q from one generated function "
          "of the parameters' coefficients, the scan evaluated only around its quadratic's roots (bit for bit "
          "the full scan), the common call (one constant, plain numbers, already scale-free) sent straight to "
          "the search, the result built from columns: ≈ 290k instructions a call (valgrind; 400k in session "
          "6, 574k before), all of it Python; a compiled certificate would halve it but bring numba onto the "
          "EP path.",
          "- first triangular `spectrum` in a fresh process: numpy + xarray alone (the reference rows above) "
          "take more than the 0.3 s floor here; the package's own increment is the start-up increment table "
          "(no sympy, numba or dask on a warm cache: the first 256 points run the generated kernel's code in "
          "Python, bit for bit).",
          "- stepper (nonlinear Movie 2): the default ETDRK4 route needs 192 evaluations against DOP853's 761 "
          "(every explicit scheme runs at its stability limit, |λ|max t_f ≈ 450), but each carries an FFT pair "
          "(≈ 11 µs) and the block arithmetic (≈ 5 µs) beside the RHS (≈ 11 µs); the whole loop compiled "
          "with rocket-fft (benchmarks/bench_etdloop.py, bit for bit the route) projects to ≈ 2.45x, and a "
          "faster RHS lowers the ratio (DOP853 uses it 4x as often): 3x needs ≤ ≈ 146 evaluations, an error "
          "constant ≈ 3x below ETDRK4's (benchmarks/stepper_report.md).",
          "- `oddbands reproduce`: ≈ 45-47 s of CPU, of it Fig. 2c ≈ 23 s (13 compressions of a 60 x 30 "
          "honeycomb; the certified shift-invert searches of `linear_stability`, ≈ 2,000 SuperLU solves of "
          "≈ 5 ms); wall time is ≈ CPU / 2 with 2 workers on an idle machine (see "
          "oddbands/dynamics/stability.py for what was tried against the outer search's cost).",
          "- test suite: numba compiling was 140–158 s of its CPU inside the workers; since session 7 the "
          "suite's kernels are compiled once per run before the workers start (tests/warmup.py).", "",
          "## Peak memory of an N = 1e7 sweep", "",
          "Peak resident memory of a fresh process (imports included) running one `spectrum` call on 1e7 random q.", "",
          "| lattice | omega kept | peak MB | before the sweep MB | eigenvalue array MB |", "|---|---|---|---|---|"]
    for r in res["memory"]:
        L.append(f"| {r['lattice']} | {r['omega']} | {r['peak_MB']:.0f} | {r['before_sweep_MB']:.0f} | {r['result_MB']:.0f} |")
    L += ["", "## Speed against error", "", "![speed against error](speed_error.png)", "",
          f"### Locating an EP (triangular, q = (1, 0.5), exact r_c = {res['ep_exact']:.16f})", "",
          "| method | time [s] | relative error |", "|---|---|---|"]
    for r in res["ep"]:
        L.append(f"| {r['method']} | {r['seconds']:.2e} | {r['rel_error']:.1e} |")
    L += ["", "### Band eigenvalues of each path against 40-digit mpmath", "", "| path | max error / max|λ| |", "|---|---|"]
    for r in res["accuracy"]:
        L.append(f"| {r['path']} | {r['max_rel_error']:.1e} |")
    if res.get("charpoly"):
        c = res["charpoly"]
        L += ["", f"### n x n: characteristic polynomial against eigen-solve (honeycomb real form, N = {c['N']:.0e})", "",
              "| route | time [s] | max error / max|λ| (50 points vs mpmath) |", "|---|---|---|",
              f"| batched eigvals of D_r (kept) | {c['eig_s']:.3f} | {c['eig_err']:.1e} |",
              f"| Newton identities + companion eigvals | {c['charpoly_s']:.3f} | {c['charpoly_err']:.1e} |"]
    L += ["", "### λ/|q|² near Γ against 60-digit mpmath (relative error of the two acoustic branches)", "",
          "| |q| | triangular, naive 2-2cos | triangular, sin² form | honeycomb, plain eig | honeycomb, translation basis |",
          "|---|---|---|---|---|"]
    for r in res["small_q"]:
        L.append(f"| {r['q']:.0e} | {r['tri_naive_1-cos']:.1e} | {r['tri_sin2']:.1e} | {r['hc_plain_eig']:.1e} | "
                 f"{r['hc_translation_basis']:.1e} |")
    L += ["", "### Cauchy–Born: symbolic against nonlinear finite differences (honeycomb)", "",
          "| method | h | time [s] | max error |", "|---|---|---|---|"]
    for r in res["cauchy_born"]:
        L.append(f"| {r['method']} | {r['h'] if r['h'] else '—'} | {r['seconds']:.2e} | {r['max_error']:.1e} |")
    if res.get("stepper"):
        L += ["", "### Time-stepper", "", res["stepper"]]
    if res.get("strip"):
        st = res["strip"]
        L += ["", "## Strip sweep (issue 14)", "",
              f"Zigzag honeycomb strip, width {st['width']} ({st['dim']} x {st['dim']} D), {st['n_q']} q_par points, "
              "Fig. 2 constants at k1^o = 3. Baseline: `sympy.lambdify` of the strip's symbolic D plus batched "
              "`np.linalg.eig` (what a user with the sympy matrix would write). oddbands: `spectrum(strip, q_par)` "
              "(harmonics H_α read once off the same symbolic D, then D(q) = Σ H_α e^{iαθ}; eigenvalues sorted, "
              "right vectors gauge-fixed, edge weights and localisation lengths; no left vectors unless asked).", "",
              "| route | time [s] |", "|---|---|",
              f"| symbolic D of the strip (shared input) | {st['symbolic_s']:.2f} |",
              f"| lambdify + batched eig | {st['baseline_s']:.2f} |",
              f"| oddbands one-off set-up (harmonics) | {st['oddbands_setup_s']:.2f} |",
              f"| oddbands spectrum | {st['oddbands_s']:.2f} |", "",
              f"Ratio baseline / oddbands: **{st['ratio']:.2f}×** (both are dominated by the eigen-solve, real here against complex for the baseline; "
              f"largest eigenvalue difference {st['max_rel_difference']:.1e} of max |λ|). oddbands solves this "
              f"strip in its real form (an inversion centre: {st.get('real_form')}); measured with "
              f"OPENBLAS_NUM_THREADS={st.get('OPENBLAS_NUM_THREADS')} (on this shared 2-core machine a "
              "multi-threaded OpenBLAS eigen-solve of 160 x 160 matrices was ~30x slower than a single-threaded one)."]
    d = res["distributed"]
    L += ["", "## Distributed phase-diagram sweep", "",
          f"`wave_fraction_sweep` over {d['ratios']} values of k^o/k × a {d['grid']} zone grid of the triangular "
          f"lattice: {d['evaluations']:.2e} q-point evaluations in {d['seconds']:.1f} s, "
          f"{d['throughput_per_s']:.2e} per second in-process (dask threads over numba-parallel blocks; the same "
          f"tasks run unchanged on a `dask.distributed` cluster, tested on a two-process LocalCluster). Point-count "
          f"wave fraction at k^o/k = {d['ratio_near_0.5']:.4f}: {d['fraction_near_0.5']:.5f}.", ""]
    return "\n".join(L)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks")
    ap.add_argument("--quick", action="store_true", help="small sizes (checks the script)")
    ap.add_argument("--only", choices=["speed", "memory", "error", "distributed", "frontdoor", "strip"],
                    help="re-measure one section, keep the others from results.json")
    args = ap.parse_args(argv)
    quick = args.quick
    stored = HERE / ("results_quick.json" if quick else "results.json")
    res = json.loads(stored.read_text()) if args.only and stored.exists() else {}
    res["machine"] = machine()
    want = (lambda name: args.only in (None, name))  # noqa: E731
    if want("speed"):
        print("speed", flush=True)
        res["speed"] = section_speed([10_000, 20_000] if quick else [10_000, 100_000, 1_000_000],
                                     loop_max=2_000 if quick else 100_000)
    if want("frontdoor"):
        print("front door", flush=True)
        res["per_call"] = per_call()
        res["startup"] = startup(1 if quick else 3)
        res["startup_increment"] = startup_increment(2 if quick else 7)
    if want("memory"):
        print("memory", flush=True)
        res["memory"] = section_memory(200_000 if quick else 10_000_000)
    if want("error"):
        print("speed vs error", flush=True)
        res["ep"], res["ep_exact"] = section_ep_location()
        res["accuracy"] = section_fast_accuracy(10 if quick else 100)
        res["small_q"] = section_small_q()
        res["cauchy_born"] = section_cauchy_born()
        res["charpoly"] = section_charpoly(2_000 if quick else 100_000)
    if want("strip"):
        print("strip", flush=True)
        res["strip"] = section_strip(8 if quick else 40, 50 if quick else 1000)
    stepper = HERE / "stepper_report.md"
    res["stepper"] = stepper.read_text() if stepper.exists() else ""
    if want("distributed"):
        print("distributed", flush=True)
        res["distributed"] = section_distributed(4 if quick else 100, 200 if quick else 1000)
    big = [r for r in res["speed"] if r["N"] == max(x["N"] for x in res["speed"])]
    nmax = max(r.get("threads", 1) for r in big)

    def get(lat, mode, threads=nmax):
        return next(r for r in big if r["lattice"] == lat and r["mode"] == mode and r.get("threads", 1) == threads)

    peak = max(r["peak_MB"] for r in res["memory"] if r["omega"])  # the defaults
    floors = {}
    for th in sorted({r.get("threads", 1) for r in big}):
        t2, h4 = get("triangular", "values", th), get("honeycomb", "values", th)
        floors[f"2x2 spectrum() ≥ 500× per-point loop ({th} thr)"] = {"met": t2["vs_loop"] >= 500,
                                                                      "value": f"{t2['vs_loop']:.0f}×"}
        if t2.get("vs_ceiling"):
            floors[f"2x2 spectrum() within 2× of the numba ceiling ({th} thr)"] = {
                "met": t2["vs_ceiling"] <= 2, "value": f"{t2['vs_ceiling']:.2f}× its time"}
        floors[f"4x4 ≥ 8× lambdify + batched eigvals ({th} thr)"] = {"met": h4["vs_lambdify"] >= 8,
                                                                     "value": f"{h4['vs_lambdify']:.2f}×"}
    floors["1e7 default sweep ≤ 1.5 GB"] = {"met": peak <= 1536, "value": f"{peak:.0f} MB"}
    floors["≥ 1e8 evaluations in the phase-diagram sweep"] = {"met": res["distributed"]["evaluations"] >= 1e8,
                                                              "value": f"{res['distributed']['evaluations']:.1e}"}
    for r in res.get("per_call", []):
        if r["target_s"]:
            floors[f"{r['call']} ≤ {_fmt_t(r['target_s'])}"] = {"met": r["seconds"] <= r["target_s"],
                                                                "value": _fmt_t(r["seconds"])}
    res["floors"] = floors
    plot(res["ep"], res["small_q"], res["cauchy_born"], HERE / "speed_error.png")
    write_text(HERE / ("REPORT_quick.md" if quick else "REPORT.md"), report(res))
    write_text(stored, json.dumps(res, indent=1, default=str))
    print(json.dumps(res["floors"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
