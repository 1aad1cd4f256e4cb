"""Baselines a user would write without oddbands, and the "front door" timings.

* :func:`plain_loop`: numpy builds D(q) at each q from the bond list and calls
  ``np.linalg.eigvals`` (no package code: geometry read off the lattice as floats once, the
  stiffness K = (k 1 + k^o ε) d d^T / d^2 written out here).
* :func:`ceiling_2x2`: the best hand-written numba kernel for the triangular closed form,
  D = Σ_b 4 sin²(q·d_b/2) K_b, eigenvalues by the stable quadratic formula, no branches
  in the common path, parallel over q, the sines by a vectorized loop of its own (libm's
  ``sin`` is a call per value). It is the ceiling the package's kernel is held to. It is
  compiled without ``fastmath`` (IEEE operations, no FMA contraction or reassociation), as the
  package's kernels are: they must give the same bits on every route (compiled, numpy, Python).
  A user free of that constraint could use ``fastmath=True``: the same kernel then took 21.4
  against 27.0 ms, and in a second run 14.6 against 25.6 ms (N = 1e6, one thread, each pair
  from one run on the loaded host, session 8), so a fastmath ceiling would be ~1.3-1.8x lower.
* per-call and start-up figures of the public functions (warm, and fresh processes).
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

EPS = np.array([[0.0, 1.0], [-1.0, 0.0]])  # ε_xy = +1


def plain_bonds(lattice, params):
    """(tail, head, K (2x2 real), phase vector) per bond, as floats: what a user sets up once."""
    pos = {s.name: np.array([float(c) for c in s.position]) for s in lattice.sites}
    idx = {s.name: i for i, s in enumerate(lattice.sites)}
    A = np.array([[float(c) for c in v] for v in lattice.vectors])
    out = []
    for b in lattice.bonds:
        R = np.array(b.cell, float) @ A
        d = pos[b.head] + R - pos[b.tail]
        K = (params[b.k] * np.eye(2) + params[b.ko] * EPS) @ np.outer(d, d) / (d @ d)
        out.append((idx[b.tail], idx[b.head], K, R))
    return out


def plain_loop(lattice, params, q, vectors=False):
    """Eigenvalues at each q: D(q) assembled by numpy from the bond list, then eigvals
    (``eig``, vectors too, with ``vectors``)."""
    bonds = plain_bonds(lattice, params)
    m = 2 * lattice.n_sites
    out = np.empty((len(q), m), complex)
    for n, qq in enumerate(q):
        D = np.zeros((m, m), complex)
        for a, b, K, R in bonds:
            e = np.exp(1j * (qq @ R))
            D[2 * a:2 * a + 2, 2 * a:2 * a + 2] += K
            D[2 * b:2 * b + 2, 2 * b:2 * b + 2] += K
            D[2 * a:2 * a + 2, 2 * b:2 * b + 2] -= K * e
            D[2 * b:2 * b + 2, 2 * a:2 * a + 2] -= K * np.conj(e)
        out[n] = np.linalg.eig(D)[0] if vectors else np.linalg.eigvals(D)
    return out


def loop_seconds_per_point(lattice, params, q, vectors=False, parts=4):
    """Seconds per point of :func:`plain_loop` over ``q``: the best of ``parts`` equal parts,
    each timed alone (the best-of rule every other timing here follows: on a shared machine
    the fastest repeat is the one other processes disturbed least; one long run timed once
    would count every load spike against the baseline only)."""
    best = np.inf
    for part in np.array_split(q, max(1, min(parts, len(q)))):
        t = time.perf_counter()
        plain_loop(lattice, params, part, vectors)
        best = min(best, (time.perf_counter() - t) / len(part))
    return best


_CEILING = {}

#: the ceiling's sine: Cody-Waite reduction by π/2 in three parts (33 + 33 + 53 bits: n·C1 and n·C2
#: exact for |n| < 2^20, n·C3 rounded) and fdlibm's minimax polynomials on [-π/4, π/4]; libm
#: beyond SIN_MAX
SIN_MAX = 2.0 ** 19
_PIO2 = (1.5707963267341256, 6.077100506303966e-11, 2.0222662487959506e-21)
_SINP = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
         2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_COSP = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
         -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


def _vector_sine():
    """The ceiling's sine, compiled: ``vsin(x, y)`` writes y = sin(x) elementwise.

    A loop numba vectorizes (no call, no branch), then libm where |x| > SIN_MAX. libm's ``sin``
    is one call per value (~30 ns here, ~3/4 of a closed-form kernel that calls it 3 times a
    point), so a hand-written kernel writes its own. Compiled without ``fastmath`` (see the
    module docstring).

    Returns
    -------
    vsin : numba dispatcher ``(x, y) -> None``
        ``x`` float (n,) the arguments, ``y`` float (n,) written with sin(x).
    """
    import math

    import numba

    c1, c2, c3 = _PIO2
    s1, s2, s3, s4, s5, s6 = _SINP
    k1, k2, k3, k4, k5, k6 = _COSP

    @numba.njit(fastmath=False)
    def vsin(x, y):
        for k in range(x.shape[0]):
            v = x[k]
            v = v if abs(v) <= SIN_MAX else 0.0
            n = (v * 0.6366197723675814 + 6755399441055744.0) - 6755399441055744.0
            r = ((v - n * c1) - n * c2) - n * c3
            z = r * r
            sn = r + r * z * (s1 + z * (s2 + z * (s3 + z * (s4 + z * (s5 + z * s6)))))
            cs = 1.0 - 0.5 * z + z * z * (k1 + z * (k2 + z * (k3 + z * (k4 + z * (k5 + z * k6)))))
            i = int(n)
            t = sn if (i & 1) == 0 else cs
            y[k] = t if (i & 2) == 0 else -t
        for k in range(x.shape[0]):
            if not abs(x[k]) <= SIN_MAX:
                y[k] = math.sin(x[k])

    return vsin


def ceiling_2x2(lattice, params):
    """A compiled closed-form kernel for a one-site lattice: f(qx, qy, out (N, 2) complex).

    Parallel over blocks of 1024 points; in each block the bond arguments q·d_b/2 are written
    to one array, their sines computed by a vectorized loop (:func:`_vector_sine`), then D's
    entries and the eigenvalues by the stable quadratic formula point by point."""
    import numba

    bonds = plain_bonds(lattice, params)
    d = np.array([R for _, _, _, R in bonds])  # one site: the bond vector is the cell vector
    K = np.array([Kb for _, _, Kb, _ in bonds])
    key = (lattice, tuple(sorted(params.items())))
    if key in _CEILING:
        return _CEILING[key]
    vsin = _vector_sine()

    @numba.njit(parallel=True, fastmath=False)
    def kern(QX, QY, d, K, out):
        nb = d.shape[0]
        N = QX.shape[0]
        for blk in numba.prange((N + 1023) // 1024):
            lo = blk * 1024
            n = min(N, lo + 1024) - lo
            x = np.empty(nb * n)
            y = np.empty(nb * n)
            for j in range(nb):
                dx, dy = 0.5 * d[j, 0], 0.5 * d[j, 1]
                for k in range(n):
                    x[j * n + k] = QX[lo + k] * dx + QY[lo + k] * dy
            vsin(x, y)
            for k in range(n):
                a = b = c = e = 0.0
                for j in range(nb):
                    s = y[j * n + k]
                    w = 4.0 * s * s
                    a += w * K[j, 0, 0]
                    b += w * K[j, 0, 1]
                    c += w * K[j, 1, 0]
                    e += w * K[j, 1, 1]
                T = a + e
                disc = (a - e) * (a - e) + 4.0 * b * c
                det = a * e - b * c
                r = np.sqrt(abs(disc))
                i = lo + k
                if disc >= 0.0:
                    big = 0.5 * (T + np.copysign(r, T))
                    small = det / big if big != 0.0 else 0.0
                    out[i, 0] = min(big, small)
                    out[i, 1] = max(big, small)
                else:
                    out[i, 0] = complex(0.5 * T, -0.5 * r)
                    out[i, 1] = complex(0.5 * T, 0.5 * r)

    def f(QX, QY, out):
        kern(QX, QY, d, K, out)
        return out

    _CEILING[key] = f
    return f


def best_of(fn, repeat=5):
    ts = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return min(ts), out


def per_call():
    """Warm per-call times of the public functions (best of several)."""
    import oddbands as ob

    tri, hc = ob.triangular(), ob.honeycomb()
    pt, ph = {"k": 1.0, "ko": 0.5}, {"k1": 1.0, "k2": 0.3, "ko1": 0.3, "ko2": 0.09}
    q1 = np.array([[0.7, 0.3]])
    path200 = ob.bz_path(tri, "GMKG", 200)
    rows = []
    # warm = the compiled kernels loaded: a process runs its first few hundred points through
    # the kernels' Python twin (no numba start-up for small scripts), then loads them
    warm_q = np.random.default_rng(0).uniform(-4, 4, (1024, 2))
    ob.spectrum(tri, warm_q, **pt)
    ob.spectrum(hc, warm_q, **ph)

    def add(name, target, fn, repeat=20):
        # timeit-style: calls under ~1 ms are timed in batches of ~2 ms (one call is too short
        # to time alone on a shared machine), the best batch's mean per call reported
        fn()
        t1, _ = best_of(fn, 3)
        number = max(1, int(2e-3 / max(t1, 1e-7)))
        t, _ = best_of(lambda: [fn() for _ in range(number)], max(repeat, 20 if number > 1 else repeat))
        t /= number
        rows.append({"call": name, "seconds": t, "target_s": target})
        print(f"  {name}: {t * 1e3:.3f} ms (target {target * 1e3 if target else float('nan'):g} ms)", flush=True)

    add("spectrum(triangular, one q)", 100e-6, lambda: ob.spectrum(tri, q1, **pt))
    add("spectrum(honeycomb, one q)", 100e-6, lambda: ob.spectrum(hc, q1, **ph))
    add('bands(triangular, "GMKG", 100)', 1e-3, lambda: ob.bands(tri, "GMKG", 100, **pt))
    add('bands(honeycomb, "GMKG", 100)', 1e-3, lambda: ob.bands(hc, "GMKG", 100, **ph))
    add('bz_path(triangular, "GMKG", 100)', None, lambda: ob.bz_path(tri, "GMKG", 100))
    verts = np.array([ob.high_symmetry_points(tri)[k] for k in "GMKG"])
    add("bands(triangular, array of 4 points, 100)", 1e-3, lambda: ob.bands(tri, verts, 100, **pt))
    add("critical_ratio(triangular, 200-point GMKG path)", 20e-3, lambda: ob.critical_ratio(tri, path200, k=1.0), 3)
    add("wave_fraction(triangular, rtol=1e-4)", 20e-3, lambda: ob.wave_fraction(tri, rtol=1e-4, k=1.0, ko=0.5), 3)
    add("find_exceptional_points(triangular, 'ko', one q)", 100e-6,
        lambda: ob.find_exceptional_points(tri, "ko", np.array([1.0, 0.5]), (0.3, 1.0), k=1.0), 5)
    return rows


STARTUP = {
    # references: what any first call pays before the package does anything (a result is an
    # xarray object, so "import xarray" is the floor of every first spectrum)
    "python -c pass": "pass",
    "import numpy, pandas (reference)": "import numpy, pandas",  # xarray imports all of pandas
    "import numpy, xarray (reference)": "import numpy, xarray",
    "import numba (reference)": "import numba",
    "import sympy (reference)": "import sympy",
    "import oddbands": "import oddbands",
    "first spectrum, triangular (one q)": "import oddbands as ob; ob.spectrum(ob.triangular(), [[0.7, 0.3]], k=1.0, ko=0.5)",
    "first spectrum, triangular (1e5 q, compiled kernel)": (
        "import numpy as np, oddbands as ob; ob.spectrum(ob.triangular(), "
        "np.random.default_rng(0).uniform(-4, 4, (100000, 2)), k=1.0, ko=0.5)"),
    "first spectrum, honeycomb (one q)": (
        "import oddbands as ob; ob.spectrum(ob.honeycomb(), [[0.7, 0.3]], k1=1.0, k2=0.3, ko1=0.3, ko2=0.09)"),
}

#: what each first call imports, printed by the child (a first call should import only what its route needs)
_IMPORTED = "\nimport sys; print(' '.join(m for m in ('sympy', 'numba', 'scipy', 'dask') if m in sys.modules))"


def _fresh(code, env):
    """Wall and CPU (user + system) seconds of a fresh ``python -c code``, the heavy modules it
    imported, and the ``(wall, cpu)`` a line ``segment <wall> <cpu>`` of its output reports (or None).

    CPU time is reported beside wall time: on a loaded machine the wall time of a short process
    is mostly waiting for a core."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code + _IMPORTED], check=True, env=env, capture_output=True,
                         text=True).stdout
    wall = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    lines = out.split("\n")  # the last line printed is _IMPORTED's (empty when nothing heavy was imported)
    seg = next((tuple(map(float, ln.split()[1:3])) for ln in lines if ln.startswith("segment ")), None)
    return wall, cpu, lines[-2] if len(lines) > 1 else lines[-1], seg


def startup(repeat=3):
    """Fresh processes (interpreter start included): best-of-``repeat`` wall and CPU time with the
    kernel cache warm, best of 2 with a cold (empty) cache, and the heavy modules imported."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rows = []
    env_w = {**os.environ, "PYTHONPATH": here}
    base = _fresh("pass", env_w)[0]
    with tempfile.TemporaryDirectory() as cold_root:
        items = dict(STARTUP)
        items["oddbands bands honeycomb (CLI)"] = ("import sys; sys.argv = ['oddbands', 'bands', 'honeycomb']; "
                                                   "import contextlib, io; from oddbands import cli\n"
                                                   "with contextlib.redirect_stdout(io.StringIO()): cli.main()")
        items["oddbands bands triangular (CLI)"] = items["oddbands bands honeycomb (CLI)"].replace("honeycomb", "triangular")
        for name, code in items.items():
            _fresh(code, env_w)  # fill the user's cache
            warm = [_fresh(code, env_w) for _ in range(repeat)]
            cold = [_fresh(code, {**env_w, "ODDBANDS_CACHE_DIR": os.path.join(cold_root, f"{len(rows)}_{i}")})
                    for i in range(2)]
            row = {"what": name, "warm_s": min(w[0] for w in warm), "warm_cpu_s": min(w[1] for w in warm),
                   "cold_s": min(c[0] for c in cold), "cold_cpu_s": min(c[1] for c in cold),
                   "python_start_s": base, "imports_warm": warm[-1][2]}
            rows.append(row)
            print(f"  {name}: warm {row['warm_s']:.2f} s (cpu {row['warm_cpu_s']:.2f} s), cold {row['cold_s']:.2f} s "
                  f"(cpu {row['cold_cpu_s']:.2f} s); imports {row['imports_warm'] or '-'} "
                  f"(python itself {base:.2f} s)", flush=True)
    return rows


#: the start-up increment: references and the package's first calls, each in a fresh process
def _segment(code):
    """``code`` after ``import numpy, xarray``, its own wall and CPU time printed: the package's
    increment inside one process (interpreter start, numpy and xarray, and exit not in it)."""
    return ("import time, numpy, xarray\n_t, _c = time.perf_counter(), time.process_time()\n" + code
            + "\nprint('segment', time.perf_counter() - _t, time.process_time() - _c)")


INCREMENT = {
    "python -c pass": "pass",
    "import numpy": "import numpy",
    "import numpy, xarray": "import numpy, xarray",
    "import oddbands": "import oddbands",
    "first spectrum, triangular (one q)": _segment(STARTUP["first spectrum, triangular (one q)"]),
    "first spectrum, honeycomb (one q)": _segment(STARTUP["first spectrum, honeycomb (one q)"]),
}

#: (name, reference) of each increment reported: the package's cost above what it cannot avoid
#: (a result is an xarray object; ``import oddbands`` imports numpy, not xarray)
INCREMENTS = (("import oddbands", "import numpy"),
              ("first spectrum, triangular (one q)", "import numpy, xarray"),
              ("first spectrum, honeycomb (one q)", "import numpy, xarray"))


def _bytecode_envs(pycache):
    """The two ways a process finds the package's code, as child environments.

    * ``bytecode``: compiled modules cached (under ``pycache``, a temporary
      ``PYTHONPYCACHEPREFIX``, so nothing is written into the tree): what an installed package
      or a checkout without ``PYTHONDONTWRITEBYTECODE`` runs, and how numpy and xarray run from
      site-packages in either mode.
    * ``source``: ``PYTHONDONTWRITEBYTECODE=1`` and no cache prefix: every process compiles the
      package's modules from source (≈ 25–30 ms of the increment on a quiet machine); numpy's and
      xarray's installed ``.pyc`` files are still read.
    """
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    base = {k: v for k, v in os.environ.items() if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")}
    base["PYTHONPATH"] = here
    return {"bytecode": {**base, "PYTHONPYCACHEPREFIX": pycache},
            "source": {**base, "PYTHONDONTWRITEBYTECODE": "1"}}


def _spread(xs):
    xs = sorted(xs)
    return {"median": float(np.median(xs)), "min": xs[0], "max": xs[-1]}


def startup_increment(repeat=7, modes=("bytecode", "source")):
    """The package's own start-up cost above the imports it cannot avoid, in fresh processes.

    Each round runs every entry of :data:`INCREMENT` once per mode (:func:`_bytecode_envs`),
    in an order rotated from round to round (so a load spike lands on a different entry each
    time); the increment of a round is the difference of two processes of that round, and its
    median and range over ``repeat`` rounds are reported, and beside it the difference of the
    two entries' best times (the best-of rule of every other timing here: the fastest process
    is the one the machine's load disturbed least). The first-spectrum entries also time
    themselves after ``import numpy, xarray`` (:func:`_segment`): the package's increment
    without the interpreter's start and exit, which alone vary by 100 ms and more on a loaded
    machine. The kernel cache and the bytecode cache are warm (one unmeasured round first);
    numba's cache is the caller's ``NUMBA_CACHE_DIR``.

    Returns ``{"rows": [...], "increments": [...], "repeat": repeat}``: per (mode, entry) the
    median, min and max wall and CPU seconds, the heavy modules imported and (``in_process``)
    the self-timed increment; per (mode, increment) the median, min and max of the paired
    difference and the difference of the bests.
    """
    names = list(INCREMENT)
    with tempfile.TemporaryDirectory() as pycache:
        envs = _bytecode_envs(pycache)
        for mode in modes:  # fill the kernel and bytecode caches
            for name in names:
                _fresh(INCREMENT[name], envs[mode])
        runs = {(m, n): [] for m in modes for n in names}
        for r in range(repeat):
            order = names[r % len(names):] + names[:r % len(names)]
            for mode in (modes if r % 2 == 0 else modes[::-1]):
                for name in order:
                    runs[mode, name].append(_fresh(INCREMENT[name], envs[mode]))
    rows = []
    for (mode, name), rs in runs.items():
        rows.append({"mode": mode, "what": name, "wall_s": _spread([x[0] for x in rs]),
                     "cpu_s": _spread([x[1] for x in rs]), "imports": rs[-1][2]})
        if rs[0][3] is not None:  # the same processes' own account of the package's part
            rows[-1]["in_process"] = {"wall_s": _spread([x[3][0] for x in rs]), "cpu_s": _spread([x[3][1] for x in rs])}
    incs = []
    for mode in modes:
        for name, ref in INCREMENTS:
            d = [a[0] - b[0] for a, b in zip(runs[mode, name], runs[mode, ref])]
            dc = [a[1] - b[1] for a, b in zip(runs[mode, name], runs[mode, ref])]
            best = {k: min(x[i] for x in runs[mode, name]) - min(x[i] for x in runs[mode, ref])
                    for i, k in ((0, "wall_s"), (1, "cpu_s"))}
            incs.append({"mode": mode, "what": name, "above": ref, "wall_s": _spread(d), "cpu_s": _spread(dc),
                         "best_wall_s": best["wall_s"], "best_cpu_s": best["cpu_s"]})
    return {"rows": rows, "increments": incs, "repeat": repeat}


def print_increment(res):
    """The table of :func:`startup_increment`, in milliseconds."""
    print(f"start-up, fresh processes, {res['repeat']} interleaved rounds; wall ms median [min, max]; cpu ms median")
    for r in res["rows"]:
        w, c = r["wall_s"], r["cpu_s"]
        print(f"  {r['mode']:8s} {r['what']:36s} {1e3 * w['median']:7.0f} [{1e3 * w['min']:5.0f}, "
              f"{1e3 * w['max']:5.0f}]  cpu {1e3 * c['median']:5.0f}  imports: {r['imports'] or '-'}")
        if "in_process" in r:
            w, c = r["in_process"]["wall_s"], r["in_process"]["cpu_s"]
            print(f"  {r['mode']:8s}   after import numpy, xarray, in the process: {1e3 * w['median']:.1f} ms "
                  f"[{1e3 * w['min']:.1f}, {1e3 * w['max']:.1f}], cpu {1e3 * c['median']:.1f} ms")
    for r in res["increments"]:
        w, c = r["wall_s"], r["cpu_s"]
        print(f"  {r['mode']:8s} {r['what']} - {r['above']}: best {1e3 * r['best_wall_s']:+.0f} ms "
              f"(cpu {1e3 * r['best_cpu_s']:+.0f}); paired median {1e3 * w['median']:+.0f} ms "
              f"[{1e3 * w['min']:+.0f}, {1e3 * w['max']:+.0f}], cpu {1e3 * c['median']:+.0f} ms "
              f"[{1e3 * c['min']:+.0f}, {1e3 * c['max']:+.0f}]")


if __name__ == "__main__":  # python -m benchmarks.frontdoor [repeat]: the start-up increment alone
    print_increment(startup_increment(int(sys.argv[1]) if len(sys.argv) > 1 else 7))
