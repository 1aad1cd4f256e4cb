"""``python -m benchmarks.bench_stepper``: the time stepper against scipy, and the long checks.

Not collected by pytest. Every speed figure is a ratio of wall times measured in this one
run, in this process (the machine is shared and noisy; absolute times are context only).
Writes a Markdown report to stdout and to ``benchmarks/stepper_report.md``.

Sections (``--only`` picks some):

* ``stepper``: 30 x 30 triangular torus, the Supplementary Movie 2 wave (k = 0, k^o = 1,
  amplitude 0.2), 20000 RK2 steps of the nonlinear law, against
  ``scipy.integrate.solve_ivp`` (RK23, RK45) on the same right-hand side at matched final
  error; the error of each is its largest displacement difference at t = 100 from RK4
  with dt/4. Also a stiff case (an open honeycomb under load).
* ``stepper_nonlinear``: only the first table of ``stepper`` (Movie 2, nonlinear law).
* ``movie2``: the full Movie 2 run (t_f = 100): measured and predicted complex frequency,
  and the amplitude² scaling of the nonlinear shift.
* ``exponential``: ETDRK4 over the Bloch blocks of the Movie-2 torus (linear part exact):
  evaluations and wall time at the RK2 error (``benchmarks/bench_exponential.py``).
* ``compression``: Fig. 2c, the 60 x 30 honeycomb sweep k1^o = 0 ... 6 with bulk and
  sample stability, the finite-size study, the free-edge instability threshold and the
  paper's own protocol (RK2 from the predicted affine strain for t_f = 1).

``--quick`` shrinks everything to check the script itself.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import scipy
import scipy.linalg as sla
from scipy.integrate import solve_ivp

import oddbands as ob
from oddbands import dynamics as dyn
from oddbands import sample as smp
from oddbands.dynamics._common import setup
from oddbands.dynamics.compression import _moduli
from oddbands.dynamics.system import rhs as system_rhs

HERE = Path(__file__).resolve().parent
STEPPER_SUMMARY = {}
FIG2 = dict(k1=9.6, k2=0.4)


def fig2(ko1):
    return dict(FIG2, ko1=float(ko1), ko2=-float(ko1) / 6)


def machine():
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        affinity = os.cpu_count()
    threads = {v: os.environ.get(v, "unset") for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                                       "MKL_NUM_THREADS")}
    try:
        from threadpoolctl import threadpool_info

        blas = ", ".join(f"{i['internal_api']}={i['num_threads']}" for i in threadpool_info())
    except ImportError:
        blas = "threadpoolctl not installed"
    return [
        f"- machine: {platform.platform()}, {platform.processor() or platform.machine()}",
        f"- nproc: {os.cpu_count()} (usable: {affinity}); thread env: "
        + ", ".join(f"{k}={v}" for k, v in threads.items()) + f"; BLAS pools: {blas}",
        f"- python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}",
        "- every integrator runs single-threaded; solve_ivp gets either the package's compiled right-hand "
        "side or a plain numpy one written as a user would",
    ]


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return lines


# -------------------------------------------------------------------------- stepper
def _final(sample, u0, dt, T, method, force=None, law="nonlinear", **params):
    return dyn.run(sample, u0, dt=dt, t_final=T, method=method, law=law, force=force,
                   record_every=10**9, progress=False, **params).u.values[-1]


def user_rhs(sample, params, force=None):
    """The nonlinear right-hand side as a user would write it with plain numpy (no package
    parts): gather the two ends, minimum image through the box, the pair force, np.add.at."""
    r0 = np.array(sample.positions, float)
    tail, head = np.array(sample.tail), np.array(sample.head)
    rest = np.hypot(*np.array(sample.rest, float).T)
    fam = sample.lattice.families
    k = np.array([params[name] for name in fam])[sample.family]
    ko = np.array([params[fam[name]] for name in fam])[sample.family]
    L = np.array(sample.box, float)
    periodic = np.array(sample.periodic)
    Winv = np.linalg.inv(L)
    fe = np.zeros(r0.shape) if force is None else force

    def rhs(t, y):
        x = r0 + y.reshape(-1, 2)
        dx = x[head] - x[tail]
        frac = dx @ Winv
        frac[:, ~periodic] = 0.0
        dx -= np.round(frac) @ L
        r = np.linalg.norm(dx, axis=1)
        stretch = (r - rest) / r
        star = np.stack([dx[:, 1], -dx[:, 0]], axis=1)  # ε Δx with ε_xy = +1
        f = -(k[:, None] * dx + ko[:, None] * star) * stretch[:, None]
        F = fe.copy()
        np.add.at(F, head, f)
        np.add.at(F, tail, -f)
        return F.ravel()

    return rhs


#: timing rounds: every matched setting is run once per round, all settings interleaved,
#: and each keeps its fastest round (the machine is shared: load changes over seconds, so
#: timing one integrator after the other would compare different loads)
ROUNDS = 7


def _loosest(run, ref, target, ks=range(3, 15)):
    """(rtol, error, evaluations) of the loosest rtol whose error <= target, or None.

    Decades 10^-k first, then quarter decades between the first matching decade and the one
    before it, so that every integrator lands within a factor 10^(1/4) of the tolerance it
    needs (a matched-error comparison, not one integrator 10x more accurate than another).
    Errors and counts are deterministic; the timing is done afterwards (:func:`_interleaved`).
    """
    def attempt(rtol):
        y, nfev = run(rtol)
        return float(np.abs(y - ref).max()), nfev

    for k in ks:
        err, nfev = attempt(10.0**-k)
        if err <= target:
            break
    else:
        return None
    best = (10.0**-k, err, nfev)
    for j in (1, 2, 3):  # 10^-(k-1+j/4), loosest first
        rtol = 10.0 ** -(k - 1 + j / 4)
        err, nfev = attempt(rtol)
        if err <= target:
            best = (rtol, err, nfev)
            break
    return best


def _interleaved(calls, rounds=ROUNDS):
    """Fastest of ``rounds`` wall times of each callable, the callables interleaved per round.

    Also the fastest thread CPU time of each (``time.thread_time``; everything here runs in
    this one thread): on a loaded machine the wall time of a 20 ms call includes the time it
    waited for a core, which the fastest of 7 rounds removes only partly.
    """
    best = [np.inf] * len(calls)
    cpu = [np.inf] * len(calls)
    for _ in range(rounds):
        for i, fn in enumerate(calls):
            c0 = time.thread_time()
            best[i] = min(best[i], timed(fn)[1])
            cpu[i] = min(cpu[i], time.thread_time() - c0)
    _interleaved.cpu = cpu
    return best


def _versus_scipy(title, sample, u0, dt, T, params, force=None, rk4_dts=(), scale=1.0, law="nonlinear"):
    """RK2 at dt, then at its final error: oddbands' adaptive run against solve_ivp.

    The reference is the exact propagator (oddbands.dynamics.propagate_exact, Bloch block
    by Bloch block) for the linear law on a periodic sample, else solve_ivp DOP853 at
    rtol = 1e-13.
    """
    fe = np.zeros(sample.dim) if force is None else force.ravel()
    g = system_rhs(setup(sample, params, law=law, force=fe.reshape(-1, 2)))  # the package's RHS
    if law == "nonlinear":
        plain = user_rhs(sample, params, None if force is None else force)
    else:  # what a user would write for the linear law: a scipy.sparse CSR product
        Dcsr = -smp.force_matrix(sample, **params).tocsr()
        plain = lambda t, yy: Dcsr @ yy + fe  # noqa: E731
    y = u0.ravel().copy()
    # positions of order the box size cancel in the plain version: agreement to ~L ε, not ε
    np.testing.assert_allclose(plain(0.0, y), g(y), rtol=0, atol=1e-10 * np.abs(g(y)).max())
    pkg = lambda t, yy: g(yy)  # noqa: E731
    if law == "linear" and sample.fully_periodic and force is None:
        ref_sol, t_ref = timed(lambda: dyn.propagate_exact(sample, u0, [T], **params))
        ref = ref_sol.u.values[-1]
        ref_name = "the exact propagator (Bloch blocks)"
    else:
        ref_sol, t_ref = timed(lambda: solve_ivp(pkg, (0.0, T), y, method="DOP853", rtol=1e-13,
                                                 atol=1e-13 * scale, t_eval=[T]))
        ref = ref_sol.y[:, -1].reshape(-1, 2)
        ref_name = "solve_ivp DOP853 at rtol = 1e-13 on the package's RHS"
    u2, t2 = timed(lambda: _final(sample, u0, dt, T, "rk2", force, law=law, **params))
    e2 = float(np.abs(u2 - ref).max())
    n2 = int(round(T / dt))
    n_eval = 300
    _, t_eval = timed(lambda: [g(y) for _ in range(n_eval)])
    _, t_plain = timed(lambda: [plain(0.0, y) for _ in range(n_eval)])
    dyn.run(sample, u0, t_final=T, rtol=1e-6, law=law, force=force, **params)  # compile/cache
    rows = [["oddbands RK2 (Methods midpoint), fixed dt", f"dt = {dt:g}, {n2} steps", 2 * n2,
             f"{t2:.3f}", f"{e2:.2e}", "—"]]

    def ours_with(method):
        def ours(rtol):
            ds = dyn.run(sample, u0, t_final=T, dt=T, rtol=rtol, atol=rtol * scale, law=law, force=force,
                         method=method, **params)
            return ds.u.values[-1], ds.attrs["rhs_evaluations"]
        return ours

    periodic = sample.fully_periodic
    one_site = sample.lattice.n_sites == 1
    default = "krylov" if law == "linear" else ("etdrk4" if periodic else "dop853")  # etdab5: opt-in only
    names = {"krylov": "Krylov exponential, the linear-law default; evaluations = matvecs",
             "etdab5": "ETD-AB5/AM5 PECE over Bloch blocks, opt-in (method='etdab5': not uniformly stable); "
                       "evaluations include the trial's 18",
             "etdrk4": "ETDRK4 over Bloch blocks" + (", the periodic nonlinear default where its pilot predicts it "
                                                     "cheaper than DOP853" if default == "etdrk4" else "")
                       + "; evaluations include the pilot's 12",
             "dop853": "compiled DOP853" + (", the nonlinear-law default otherwise" if law == "nonlinear" else "")}
    entries = []  # (row label, key, rtol or dt, evaluations, error, callable)
    extra = ["etdab5"] if default == "etdrk4" and one_site else []
    for method in ([default] + extra + (["dop853"] if default != "dop853" else [])):
        run = ours_with(method)
        got = _loosest(run, ref, e2)
        if got:
            key = "oddbands" if method == default else f"oddbands {method}"
            entries.append((f"oddbands run(rtol=…) ({names[method]}), loosest matching rtol (quarter decades)", key,
                            got, (lambda r=got[0], run=run: run(r))))
    plain_label = "plain numpy RHS" if law == "nonlinear" else "scipy.sparse RHS"
    for label, fn in (("package RHS", pkg), (plain_label, plain)):
        for method in ("RK23", "RK45", "DOP853"):
            def theirs(rtol, fn=fn, method=method):
                sol = solve_ivp(fn, (0.0, T), y, method=method, rtol=rtol, atol=rtol * scale, t_eval=[T])
                return sol.y[:, -1].reshape(-1, 2), sol.nfev
            got = _loosest(theirs, ref, e2)
            if got is None:
                rows.append([f"solve_ivp {method}, {label}", "no rtol down to 1e-14 matched", "", "", "", "", ""])
                continue
            entries.append((f"solve_ivp {method}, {label}, loosest matching rtol (quarter decades)", (label, method),
                            got, (lambda r=got[0], th=theirs: th(r))))
    for dt4 in rk4_dts:  # coarsest fixed RK4 step that matches the RK2 error
        fixed = (lambda dt4=dt4: _final(sample, u0, dt4, T, "rk4", force, law=law, **params))
        e4 = float(np.abs(fixed() - ref).max())
        if e4 <= e2:
            entries.append((f"oddbands RK4, coarsest fixed dt in {list(rk4_dts)} matching", "RK4",
                            (dt4, e4, 4 * int(round(T / dt4))), fixed))
            break
    times = _interleaved([e[3] for e in entries])
    cpus = _interleaved.cpu
    summary = {"RK2": t2}
    summary.update({e[1]: tt for e, tt in zip(entries, times)})
    summary["cpu"] = {e[1]: cc for e, cc in zip(entries, cpus)}
    rows[0].insert(4, "")
    for (label, key, (setting, err, nfev), _), tt, cc in zip(entries, times, cpus):
        rel = f"{tt / summary['oddbands']:.3g}" if "oddbands" in summary else "—"
        rel_cpu = f"{cc / summary['cpu']['oddbands']:.3g}" if "oddbands" in summary else "—"
        what = f"dt = {setting:g}" if key == "RK4" else f"rtol = {setting:.2g}, atol = {setting * scale:.2g}"
        rows.append([label, what, nfev, f"{tt:.4f}", f"{cc:.4f}", f"{err:.2e}", f"{rel} (CPU {rel_cpu})"])
    lines = [f"### {title}", ""]
    lines += table(["integrator", "setting", "RHS evaluations", "wall time (s)", "CPU time (s)", "final error",
                    "time / oddbands adaptive time"], rows)
    lines += ["", f"Times: the fastest of {ROUNDS} rounds, all rows interleaved in each round (wall, and this "
              "thread's CPU time). "
              f"Reference: {ref_name} ({t_ref:.1f} s). Error: largest "
              "displacement difference at t_f from the reference. One RHS evaluation costs "
              f"{t_eval / n_eval * 1e6:.1f} µs with the package's compiled bond loop and {t_plain / n_eval * 1e6:.0f} µs "
              f"with the plain numpy one ({sample.n_particles} particles, {sample.n_bonds} springs). Single thread."]
    return lines, summary


def _verdict(summ, dt):
    if "oddbands" not in summ:
        return ["**oddbands adaptive run did not reach the RK2 error.**", ""]
    o = summ["oddbands"]
    cpu = summ["cpu"]
    cpu_pkg = min((v for k, v in cpu.items() if isinstance(k, tuple) and k[0] == "package RHS"), default=np.nan)
    best_pkg = min((v for k, v in summ.items() if isinstance(k, tuple) and k[0] == "package RHS"), default=np.nan)
    best_plain = min((v for k, v in summ.items() if isinstance(k, tuple) and k[0] != "package RHS"), default=np.nan)
    return [f"**At the final error of RK2 (dt = {dt:g}): oddbands `run(rtol=…)` is {best_pkg / o:.3g}x faster than the "
            f"best solve_ivp on the package's RHS (target ≥ 3: {'met' if best_pkg / o >= 3 else 'NOT met'}), "
            f"{best_plain / o:.3g}x faster than the best solve_ivp on a plain numpy (or scipy.sparse) RHS (target ≥ 10: "
            f"{'met' if best_plain / o >= 10 else 'NOT met'}), and {summ['RK2'] / o:.3g}x faster than the "
            f"paper's RK2 itself.** In CPU time: {cpu_pkg / cpu['oddbands']:.3g}x the best solve_ivp on the "
            "package's RHS.", ""]


def _movie2_nonlinear(quick):
    """The Movie-2 nonlinear table and its verdict; returns (lines, sample, u0, params, t_f, n)."""
    n = 12 if quick else 30
    T = 10.0 if quick else 100.0
    s = smp.finite_sample(ob.triangular(), (n, n))
    P = dict(k=0.0, ko=1.0)
    u0 = dyn.plane_wave(s, (0, -1), 1, 0.2, **P).u.values
    part, summ = _versus_scipy(f"Movie 2: {n} x {n} triangular torus, nonlinear law, t_f = {T:g}",
                               s, u0, 0.005, T, P, rk4_dts=(0.5, 0.4, 0.25, 0.2, 0.1, 0.05), scale=0.2)
    STEPPER_SUMMARY.update({"movie2": {str(k): v for k, v in summ.items() if k != "cpu"}})
    return part + [""] + _verdict(summ, 0.005), s, u0, P, T, n


def section_stepper_nonlinear(quick):
    """Only the Movie-2 nonlinear table (the floor of issue 11 item 6)."""
    return ["## Stepper against scipy.integrate.solve_ivp (Movie 2, nonlinear law only)", ""] + _movie2_nonlinear(quick)[0]


def section_stepper(quick):
    lines = ["## Stepper against scipy.integrate.solve_ivp", ""]
    part, s, u0, P, T, n = _movie2_nonlinear(quick)
    lines += part
    part, summ_lin = _versus_scipy(f"Movie 2, linear law: {n} x {n} triangular torus, t_f = {T:g}, error against the "
                                   "exact propagator", s, u0, 0.005, T, P, rk4_dts=(0.5, 0.4, 0.25, 0.2, 0.1, 0.05),
                                   scale=0.2, law="linear")
    lines += part + [""] + _verdict(summ_lin, 0.005)
    STEPPER_SUMMARY.update({"movie2_linear": {str(k): v for k, v in summ_lin.items() if k != "cpu"}})
    # not an eigenvector: a Gaussian pulse (width 3 bonds) carries a band of the spectrum, so
    # the Krylov space does not close after two dimensions
    x = s.positions - s.positions.mean(axis=0)
    g = 0.2 * np.exp(-(x ** 2).sum(axis=1) / (2 * 3.0 ** 2))
    pulse = np.stack([g, 0.5 * g], axis=1)
    part, summ_pulse = _versus_scipy(f"Linear law, a Gaussian pulse (width 3 bonds): {n} x {n} triangular torus, "
                                     f"k = 0, k^o = 1, t_f = {T:g}, error against the exact propagator", s, pulse, 0.005,
                                     T, P, rk4_dts=(0.5, 0.4, 0.25, 0.2, 0.1, 0.05), scale=0.2, law="linear")
    lines += part + [""] + _verdict(summ_pulse, 0.005)
    STEPPER_SUMMARY.update({"pulse_linear": {str(k): v for k, v in summ_pulse.items() if k != "cpu"}})
    hc = ob.honeycomb()
    cells = (10, 5) if quick else (30, 15)
    s2 = smp.finite_sample(hc, cells, periodic=False, cell="rectangular")
    P2 = fig2(3.0)
    f = dyn.uniaxial_load(s2, -0.01 * 2.8264)
    part, summ2 = _versus_scipy(f"Stiff: open {cells[0]} x {cells[1]} honeycomb under uniaxial load, k1^o = 3, "
                                "nonlinear law, t_f = 20 (λ_max ≈ 31, dt near the RK2 stability limit)",
                                s2, np.zeros((s2.n_particles, 2)), 0.04, 20.0, P2, force=f, scale=1e-2)
    lines += part
    lines += ["", "Here every explicit scheme is held to its stability limit (λ_max dt ≲ 2-3), so the "
              "fixed RK2 step and the adaptive ones need similar numbers of evaluations."] + _verdict(summ2, 0.04)
    return lines


# -------------------------------------------------------------------------- movie 2
def section_movie2(quick):
    n, T = (12, 10.0) if quick else (30, 100.0)
    tri = ob.triangular()
    args = (tri, (n, n), (0, -1), 1, 0.005, T)
    nl, t_nl = timed(lambda: dyn.plane_wave_frequency(*args, 0.2, "nonlinear", progress=False, k=0.0, ko=1.0))
    lin = dyn.plane_wave_frequency(*args, 0.2, "linear", progress=False, k=0.0, ko=1.0)
    w = complex(nl.predicted_continuous)
    rows = [
        ["spectrum, ω = -iλ/γ", f"{w.real:.12f}", f"{w.imag:+.3e}"],
        ["RK2 prediction, i ln(1 - z + z²/2)/dt", f"{complex(nl.predicted_rk2).real:.12f}",
         f"{complex(nl.predicted_rk2).imag:+.3e}"],
        ["measured, linear law", f"{complex(lin.measured).real:.12f}", f"{complex(lin.measured).imag:+.3e}"],
        ["measured, nonlinear law (the movie)", f"{complex(nl.measured).real:.12f}",
         f"{complex(nl.measured).imag:+.3e}"],
    ]
    lines = [f"## Supplementary Movie 2: {n} x {n} triangular torus, k = 0, k^o = 1, amplitude 0.2, "
             f"dt = 0.005, t_f = {T:g}", ""]
    lines += [f"q = ({float(nl.qx):g}, {float(nl.qy):.6f}) = -b2/{n} (along -y), band 1; period "
              f"2π/Re ω = {2 * np.pi / w.real:.1f}. Amplitude 0.2 = the largest displacement of any "
              "particle (semi-axes 0.2 along x, 0.115 along y). Nonlinear run: "
              f"{t_nl:.1f} s.", ""]
    lines += table(["ω", "Re ω", "Im ω"], rows)
    lines += ["", f"Linear law: measured − RK2 prediction = {complex(lin.error_discrete):.2e}; RK2 "
              f"amplifies the undamped wave by |G| − 1 = {float(lin.rk2_growth_per_step) - 1:.2e} per step. "
              f"Nonlinear law: measured − spectrum = {complex(nl.error_continuous):.3e} "
              f"(relative {float(nl.relative_error_continuous):.2e}).", ""]
    rows = []
    base = complex(lin.measured)
    prev = None
    for A in (0.025, 0.05, 0.1, 0.2):
        r = nl if A == 0.2 else dyn.plane_wave_frequency(*args, A, "nonlinear", progress=False, k=0.0, ko=1.0)
        d = complex(r.measured) - base
        rows.append([A, f"{d.real:.4e}", f"{d.imag:.4e}", f"{(d / A**2).real:.6f}",
                     "" if prev is None else f"{abs(d / prev):.4f}"])
        prev = d
    lines += ["Nonlinear shift δω = ω(nonlinear) − ω(linear), same dt, same window:", ""]
    lines += table(["amplitude", "Re δω", "Im δω", "Re δω / A²", "|δω(A)/δω(A/2)|"], rows)
    lines += ["", "δω ∝ A² (ratio 4 per doubling, the O(A⁴) correction ∝ A² on top).", ""]
    return lines


# ---------------------------------------------------------------------- compression
def _minre(sample, params):
    D = smp.force_matrix(sample, **params).toarray()
    lam = sla.eigvals(D)
    n_rigid = 2 if any(sample.periodic) else 3
    return lam[np.argsort(np.abs(lam))[n_rigid:]].real.min()


def section_compression(quick):
    hc = ob.honeycomb()
    lines = ["## Uniaxial compression (Fig. 2c): honeycomb, k1 = 9.6, k2 = 0.4, k1^o = −6 k2^o", ""]
    big = (20, 10) if quick else (60, 30)
    rows = []
    for ko1 in np.arange(0.0, 6.01, 0.5):
        P = fig2(ko1)
        bulk = ob.stability(hc, **P)
        mod = _moduli(hc, P)
        from oddbands.continuum import poisson_ratios

        pr = poisson_ratios(mod["B"], mod["mu"], mod["Ko"])
        cont = f"{pr['nu']:.4f}, {pr['nu_odd']:.4f}"
        if not bool(bulk.stable):
            rows.append([f"{ko1:.1f}", f"{mod['Ko']:.4f}", cont, "bulk UNSTABLE (min Re λ = "
                         f"{float(bulk.min_re):.3g} at K)", "—", "—"])
            continue
        try:
            r = dyn.uniaxial_compression(hc, big, **P)
        except dyn.LinearlyUnstable as exc:
            st = exc.stability
            rows.append([f"{ko1:.1f}", f"{mod['Ko']:.4f}", cont, "bulk stable; sample UNSTABLE (free-edge mode, "
                         f"λ = {complex(st.eigenvalue):.3g})", "—", "—"])
            continue
        rows.append([f"{ko1:.1f}", f"{mod['Ko']:.4f}", cont, "stable", f"{float(r.nu):.4f}",
                     f"{float(r.nu_odd):.4f}"])
    lines += [f"Open {big[0]} x {big[1]} rectangular cells ({big[0] * big[1] * 4} particles), loaded "
              "through the top and bottom rows, exact linear static state (sparse solve), strain "
              "fitted on the central half. Continuum: Cauchy–Born B = (k1 + 6k2)/(2√3), μ = √3k2/2, "
              "K^o = √3k2^o/2 ≤ 0, A = 0.", ""]
    lines += table(["k1^o", "K^o", "continuum ν, ν^o", "linear stability", "ν (sample)", "ν^o (sample)"], rows)
    lines += [""]

    # finite-size study
    sizes = [(8, 4), (15, 8), (30, 15)] if quick else [(15, 8), (30, 15), (60, 30), (120, 60)]
    rows = []
    for ko1 in (0.0, 1.0, 2.0, 3.0, 4.0):
        vals = []
        for cells in sizes:
            r = dyn.uniaxial_compression(hc, cells, check_sample=False, **fig2(ko1))
            vals.append([float(r.nu), float(r.nu_odd)])
        vals = np.array(vals)
        pred = np.array([float(r.predicted_nu), float(r.predicted_nu_odd)])
        dev = vals - pred
        rich = 2 * vals[-1] - vals[-2] - pred
        for name, j in (("ν", 0), ("ν^o", 1)):
            ratios = ["—"] + [f"{dev[i - 1, j] / dev[i, j]:.2f}" if abs(dev[i, j]) > 1e-12 else "—"
                              for i in range(1, len(sizes))]
            rows.append([f"{ko1:.0f}", name, f"{pred[j]:.4f}"]
                        + [f"{d:+.4f} ({q})" for d, q in zip(dev[:, j], ratios)] + [f"{rich[j]:+.1e}"])
    lines += ["Finite-size study (static, linear law): deviation sample − continuum, and in brackets "
              "its ratio to the next smaller size (2 means ∝ 1/L). Last column: Richardson "
              "extrapolation 2x(L) − x(L/2) of the two largest sizes, minus the continuum.", ""]
    lines += table(["k1^o", "ratio", "continuum"] + [f"{a} x {b}" for a, b in sizes] + ["Richardson − continuum"], rows)
    lines += [""]

    # the free-edge instability: long zigzag sides (periodic along y, open along x)
    rows = []
    for n2 in ((4, 5) if quick else (3, 4, 5, 6, 8, 11, 12)):
        s = smp.finite_sample(hc, (8 if quick else 10, n2), periodic=(False, True), cell="rectangular")
        lo, hi = 3.0, 5.7
        for _ in range(20 if quick else 30):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if _minre(s, fig2(mid)) < -1e-12 else (mid, hi)
        rows.append([n2, f"{0.5 * (lo + hi):.4f}"])
    lines += ["Free-edge instability: a strip periodic along y (N2 rows) with open zigzag sides; the "
              "k1^o above which it has a growing mode (bulk threshold 5.7131). Even N2 admits the edge "
              "wavevector π, the most unstable.", ""]
    lines += table(["N2 (edge period)", "threshold k1^o"], rows)
    lines += [""]
    rows = []
    for cells in ([(8, 4), (15, 8)] if quick else [(15, 8), (30, 15), (60, 30)]):
        s = smp.finite_sample(hc, cells, periodic=False, cell="rectangular")
        states = []
        for ko1 in (3.5, 4.0, 4.5, 5.0):
            st = dyn.linear_stability(s, **fig2(ko1))
            states.append("stable" if bool(st.stable) else f"unstable ({complex(st.eigenvalue):.2g})")
        rows.append([f"{cells[0]} x {cells[1]}"] + states)
    lines += table(["open sample", "k1^o = 3.5", "4.0", "4.5", "5.0"], rows)
    lines += [""]

    # the paper's protocol: RK2 from the predicted affine strain for t_f = 1
    P = fig2(3.0)
    static = dyn.uniaxial_compression(hc, big, **P)
    paper, t_p = timed(lambda: dyn.uniaxial_compression(hc, big, relax="rk2", law="nonlinear", dt=0.001,
                                                        t_final=1.0, check_sample=False, progress=False, **P))
    lines += ["The paper's protocol (Methods): start from the continuum affine strain, relax with RK2 "
              f"(dt = 0.001, t_f = 1, nonlinear law, ε = 0.01), k1^o = 3, {big[0]} x {big[1]}:", ""]
    lines += table(["", "ν", "ν^o"], [
        ["continuum (what the start puts in)", f"{float(static.predicted_nu):.4f}", f"{float(static.predicted_nu_odd):.4f}"],
        ["RK2, t_f = 1 (paper)", f"{float(paper.nu):.4f}", f"{float(paper.nu_odd):.4f}"],
        ["static state of the same sample", f"{float(static.nu):.4f}", f"{float(static.nu_odd):.4f}"]])
    lines += ["", f"({t_p:.1f} s.) The slowest relaxation time of the sample is ~1/min Re λ ≫ 1, so after "
              "t_f = 1 the bulk still carries mostly the strain it started with.", ""]
    return lines


def section_exponential(quick):
    """ETDRK4 over the Bloch blocks of the torus: see benchmarks/bench_exponential.py."""
    from .bench_exponential import section_exponential as run

    return run(quick)


SECTIONS = {"stepper": section_stepper, "stepper_nonlinear": section_stepper_nonlinear, "movie2": section_movie2, "compression": section_compression,
            "exponential": section_exponential}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, to check the script")
    ap.add_argument("--only", default=",".join(SECTIONS), help="comma-separated sections: " + ", ".join(SECTIONS))
    ap.add_argument("--out", default=str(HERE / "stepper_report.md"))
    a = ap.parse_args(argv)
    chosen = [s.strip() for s in a.only.split(",") if s.strip()]
    unknown = [s for s in chosen if s not in SECTIONS]
    if unknown:
        ap.error(f"unknown sections {unknown}")
    lines = ["# oddbands.dynamics: stepper benchmark and long checks", "",
             f"`python -m benchmarks.bench_stepper{' --quick' if a.quick else ''}` "
             f"({time.strftime('%Y-%m-%d %H:%M')}). Ratios are of times measured in this one run.", ""]
    lines += machine() + [""]
    for name in chosen:
        t0 = time.perf_counter()
        lines += SECTIONS[name](a.quick)
        lines += [f"_(section {name}: {time.perf_counter() - t0:.0f} s)_", ""]
        print(f"[{name} done]", file=sys.stderr)
    text = "\n".join(lines) + "\n"
    print(text)
    from oddbands._atomic import write_text

    write_text(a.out, text)


if __name__ == "__main__":
    main()
