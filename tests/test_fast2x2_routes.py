"""The 2x2 kernel's two texts of the same maths, and the small-sweep route after a compile.

The vectorized common path (:mod:`oddbands._passes2x2`) is the branch-free form of the scalar
code that redoes flagged points (``fast._roots``, ``fast._bound``): a point's bits must not
depend on which of the two served it. And the Python route of a few points must stay Python
once the kernels are compiled (no numba specialisation per caller's array layout).
"""
import math

import numpy as np
import pytest

import oddbands as ob
from oddbands import _passes2x2, fast
from oddbands.evaluator import evaluator

from helpers import assert_key_follows_edit


def _function(name, args, lines):
    ns = {"math": math}
    exec("\n".join([f"def {name}({', '.join(args)}):"] + ["    " + x for x in lines]), ns)  # noqa: S102 (own text)
    return ns[name]


def _inputs():
    """(T, disc, det, b2, s) over both branches (disc of either sign and 0; T = 0, so big = 0),
    both regimes of the bound's select (kg·η against 8|disc|) and |disc| from 1e-300 to 10."""
    rng = np.random.default_rng(81)
    n = 3000
    T = rng.uniform(-3, 3, n)
    T[:50] = 0.0
    disc = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-300, 1, n)
    disc[50:100] = 0.0
    det = rng.uniform(-2, 2, n)
    det[100:150] = 0.0
    b2 = 10.0 ** rng.uniform(-30, 1, n)
    s = 10.0 ** rng.uniform(-30, 1, n)
    return [tuple(float(v) for v in row) for row in zip(T, disc, det, b2, s)]


def test_the_branch_free_common_path_gives_the_scalar_codes_bits():
    # the two hand-written texts of λ (stable quadratic formula), ω and the plain bound, run by
    # Python (the same IEEE operations numba compiles): equal bits on every input, which the
    # kernel tests only reach where their q happen to land in each branch and regime
    common = _function("common", ["T", "disc", "det", "b2", "s", "GI", "R", "k", "_qx", "_qy", "TINY"],
                       _passes2x2._common_tail())
    scalar = _function("scalar", ["T", "disc", "det", "b2", "s", "GI", "OUT", "OM", "BOUND", "i",
                                  "WITH_OMEGA", "WITH_BOUND"],
                       ["ad = abs(disc)", "ra = math.sqrt(ad)"] + fast._roots("T", "disc", "det", "ra") + fast._bound())
    inputs = _inputs()
    R = np.empty((10, 1))
    OUT, OM, BOUND = (np.empty((1, 2), complex), np.empty((1, 2), complex), np.empty((1, 2)))
    regimes = set()
    for T, disc, det, b2, s in inputs:
        common(T, disc, det, b2, s, 1 / 1.3, R, 0, 1.0, 0.0, fast.UNDERFLOW_S)
        scalar(T, disc, det, b2, s, 1 / 1.3, OUT, OM, BOUND, 0, True, True)
        got = np.array([R[0, 0], R[1, 0], R[2, 0], R[3, 0], R[4, 0], R[5, 0], R[6, 0], R[7, 0], R[8, 0]])
        ref = np.array([OUT[0, 0].real, OUT[0, 0].imag, OUT[0, 1].real, OUT[0, 1].imag,
                        OM[0, 0].real, OM[0, 0].imag, OM[0, 1].real, OM[0, 1].imag, BOUND[0, 0]])
        np.testing.assert_array_equal(got.view(np.int64), ref.view(np.int64), err_msg=str((T, disc, det, b2, s)))
        kg = math.sqrt(0.5 * abs(disc) + b2)
        regimes.add((disc >= 0.0, kg * float(fast.EPS8) * s < 8.0 * abs(disc)))
    assert regimes == {(True, True), (True, False), (False, True), (False, False)}


@pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed")
def test_small_calls_after_a_compile_add_no_numba_specialisation():
    # the kernels call the compiled block with one argument layout; a 1-4-point call runs the
    # kernel's Python text, and must not call that dispatcher from Python with other layouts
    # (a 1-point column is C-contiguous, read-only q, a parameter array): each new one would
    # compile the block again, seconds on a cold cache
    lat = ob.triangular()
    ev = evaluator(lat)
    p = {"k": np.float64(1.0), "ko": np.float64(0.6)}
    q = np.random.default_rng(82).uniform(-5, 5, (300, 2))
    ref = ev.eigenvalues_2x2(q, p, use_numba=True, gamma=1.3, bound=True)  # compiles (or loads)
    block = ev.module._block2x2
    kernels = [ev._kernel(False), ev._kernel(True)]
    before = [len(block.signatures)] + [len(k.signatures) for k in kernels]
    ro = q[:1].copy()
    ro.flags.writeable = False
    calls = [(q[:1].copy(), p), (ro, p), (q[:3], {"k": p["k"], "ko": np.array([0.6, 0.6, 0.6])}),
             (q[:4], p), (np.asfortranarray(q[:2]), p)]
    for qq, pp in calls:
        for use in (True, None, False):
            got = ev.eigenvalues_2x2(qq, pp, use_numba=use, gamma=1.3, bound=True)
            for a, b in zip(got, ref):  # the Python text gives the compiled kernel's bits
                np.testing.assert_array_equal(a.view(np.int64), b[:len(qq)].view(np.int64))
    # nor do compiled calls whose q or parameters are read-only or broadcast (spectrum's grid
    # hands a swept parameter over read-only): the kernels take read-only views of every input
    qro = q.copy()
    qro.flags.writeable = False
    kro = np.full(len(q), 0.6)
    kro.flags.writeable = False
    for qq, pp in [(qro, p), (q, {"k": p["k"], "ko": kro}), (np.broadcast_to(q[:1], (50, 2)), p),
                   (q[:9], {"k": np.full(9, 1.0), "ko": p["ko"]})]:
        got = ev.eigenvalues_2x2(qq, pp, use_numba=True, gamma=1.3, bound=True)
        one = ev.eigenvalues_2x2(qq[:1].copy(), p, use_numba=False, gamma=1.3, bound=True)
        for a, b in zip(got, one):
            np.testing.assert_array_equal(a[:1].view(np.int64), b.view(np.int64))
    assert [len(block.signatures)] + [len(k.signatures) for k in kernels] == before
    ob.spectrum(lat, q, k=1.0, ko=np.array([0.5, 0.6]))  # a swept parameter: the grid's arrays
    assert [len(block.signatures)] + [len(k.signatures) for k in kernels] == before


@pytest.mark.parametrize("name", ["fast.py", "_roots2x2.py", "_fastsin.py", "_passes2x2.py", "accuracy.py",
                                  "evaluator/bloch.py"])
def test_the_2x2_cache_key_changes_with_every_source_of_its_machine_code(monkeypatch, name):
    # the generated text's sources, and bloch.py whose numba options (error_model, fastmath)
    # shape the machine code numba caches by the text's file alone: a pretend edit of each
    # (Path.read_bytes patched) must change the key, so no stale kernel loads
    lat = ob.triangular()

    def key():
        fast._generator_fingerprint.cache_clear()
        return fast.cache_key("2x2", lat)

    assert_key_follows_edit(monkeypatch, name, key)
