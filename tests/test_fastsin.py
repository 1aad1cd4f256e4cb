"""The 2x2 kernels' sine (oddbands._fastsin) against 50-digit mpmath, and its routes bit for bit.

The compiled kernels, their text run by Python and the numpy twin must give the same bits (the
2x2 routes are tested bitwise against each other), and the sine must stay within an ulp of the
exact value: λ's accuracy (tests/test_fast.py) rests on D's entries 4 K sin²(q·d/2).
"""
import math

import mpmath
import numpy as np
import pytest

from oddbands import _fastsin, fast


def _python_sin():
    """The scalar text of _fastsin run by Python (the kernels' Python twin)."""
    lines = ["def f(x):"] + ["    " + s for s in _fastsin.scalar_lines("x", "out", "_f")] + ["    return out"]
    ns = {"math": math}
    exec("\n".join(lines), ns)  # noqa: S102 (the package's own generated text, no user input)
    return ns["f"]


def _numpy_sin():
    ns = {"numpy": np}
    exec(_fastsin.NUMPY_SOURCE, ns)  # noqa: S102 (as above)
    return ns["_sin"]


def _numba_sin():
    import numba

    lines = (["def f(X, OUT):", "    for k in range(X.shape[0]):"]
             + ["        " + s for s in _fastsin.scalar_lines("X[k]", "OUT[k]", "_f")])
    ns = {"math": math}
    exec("\n".join(lines), ns)  # noqa: S102 (as above)
    return numba.njit(fastmath=False)(ns["f"])  # the kernels' options: no FMA contraction


def _ulps(x, got):
    """|got - sin(x)| in ulps of the exact value (50 digits)."""
    with mpmath.workdps(50):
        out = []
        for a, g in zip(x, got):
            ex = mpmath.sin(mpmath.mpf(float(a)))
            out.append(float(abs(mpmath.mpf(float(g)) - ex) / mpmath.mpf(np.spacing(abs(float(ex))))))
    return np.array(out)


def _arguments():
    rng = np.random.default_rng(71)
    parts = [rng.uniform(-1, 1, 400), rng.uniform(-10, 10, 400), rng.uniform(-1e3, 1e3, 300),
             rng.uniform(-_fastsin.LIMIT, _fastsin.LIMIT, 300),
             10.0 ** rng.uniform(-300, 0, 100) * rng.choice([-1, 1], 100)]
    # next to multiples of π/2 (the reduction's hard cases: the reduced argument is tiny), up to LIMIT
    with mpmath.workdps(40):
        k = rng.integers(1, int(_fastsin.LIMIT / 1.6), 200)
        near = np.array([float(mpmath.mpf(int(n)) * mpmath.pi / 2) for n in k])
    parts.append(near + rng.integers(-2, 3, near.size) * np.spacing(near))
    return np.concatenate(parts)


#: the hardest reductions below LIMIT: doubles x next to n·π/2 (n given), found by enumerating
#: every multiple n·π/2 <= 2^19 in exact integer arithmetic and keeping the neighbouring doubles
#: with the largest n·C3/|x - nπ/2| (the reduction's rounding against the reduced argument)
HARD = [(183107.7278144811, 116570), (366215.4556289622, 233140), (190063.2139495289, 120998),
        (380126.4278990578, 241996), (466517.0842801235, 296994), (490807.8786776798, 312458)]
#: a double just below LIMIT where the fast sine and libm differ in the last bit (libm
#: 0.1676180269337336, the fast sine 0.16761802693373362), and one just above (6 ulps) where
#: the fast sine's formula, were it used, would differ from libm
BELOW, ABOVE = 524287.9999999997, 524288.0000000008


def test_sine_is_within_an_ulp_of_50_digits():
    x = _arguments()
    got = _numpy_sin()(x)
    err = _ulps(x, got)
    # FreeBSD's k_sin / k_cos are < 1 ulp on [-π/4, π/4]; the reduction's rounding is ~2^-53 of
    # n·C3 (~1e-31 absolute; ~2^-100 relative where the reduced argument is of order 1, ~2^-55
    # at the hardest reductions, tested next): measured max 0.77 ulp (libm 0.51). An ulp is what
    # λ's tests assume of D's entries, so 1 ulp is the claim checked here
    assert err.max() < 1.0, (x[np.argmax(err)], err.max())
    assert np.all(np.abs(got) <= 1.0)


def test_sine_is_within_an_ulp_at_the_hardest_reductions():
    # next to a multiple of π/2 the reduced argument is ~1e-15 and the reduction only ~2^-55
    # relative (n·C3 + n·C4 rounded once): measured 0.60 ulp at the first of these, so 1 ulp
    # holds with a margin; the data's n and nearness are checked here too (40 digits)
    x = np.array([v for v, _ in HARD] + [-v for v, _ in HARD])
    with mpmath.workdps(40):
        for v, n in HARD:
            assert abs(mpmath.mpf(v) - n * mpmath.pi / 2) < 1e-12
    err = _ulps(x, _numpy_sin()(x))
    assert err.max() < 1.0, (x[np.argmax(err)], err.max())


@pytest.mark.parametrize("x", [5e-324, -5e-324, 1e-310, -1e-310, np.pi, -np.pi / 2, math.pi / 4,
                               -3.0, _fastsin.LIMIT, -_fastsin.LIMIT, BELOW, -BELOW])
def test_sine_of_special_arguments(x):
    got = _python_sin()(x)
    assert got != 0.0 and math.copysign(1.0, got) == math.copysign(1.0, math.sin(x))
    assert _ulps([x], [got])[0] < 1.0


def test_sine_of_zero_is_plus_zero_whatever_its_sign():
    # y = h + e adds -0.0 and +0.0: the sign of zero is not kept (libm keeps it). Harmless:
    # the kernels use each sine only squared or in abs() (test_kernels_use_the_sines_evenly)
    for x in (0.0, -0.0):
        for got in (_python_sin()(x), _numpy_sin()(np.array([x]))[0]):
            assert got == 0.0 and math.copysign(1.0, got) == 1.0


def test_kernels_use_the_sines_evenly():
    # why the sign of a zero sine cannot show: every expression the kernels compute from the
    # sines (T, Disc, Det, B2, S and their common subexpressions) is even in each sine
    import oddbands as ob
    import sympy as sp

    for lat in (ob.triangular(), ob.square(), ob.square(diagonals=True)):
        _, (reps, final, args), _ = fast._kernel_body(lat)
        for j in range(len(args)):
            s = sp.Symbol(f"_s{j}")
            for e in [v for _, v in reps] + list(final):
                assert e.xreplace({s: -s}) == e, (lat.name, s, e)


def test_the_fast_sine_runs_up_to_the_limit_and_libm_beyond():
    # at LIMIT and its neighbours the two sines agree bit for bit, so those points cannot tell
    # which one ran: BELOW (4 ulps under LIMIT) gets the fast sine's bits, not libm's; ABOVE
    # gets libm's, and the Python text clamps every argument above LIMIT (the caller's cue)
    twin, py = _numpy_sin(), _python_sin()
    x = np.array([BELOW, -BELOW, ABOVE, -ABOVE, np.nextafter(_fastsin.LIMIT, np.inf)])
    got = twin(x)
    assert got[0] != math.sin(BELOW) and got[0] == py(BELOW) and got[1] == -got[0]
    assert _ulps([BELOW], [got[0]])[0] < 1.0
    np.testing.assert_array_equal(got[2:], np.sin(x[2:]))
    assert all(py(float(v)) == 0.0 for v in x[2:])


def test_every_route_gives_the_same_bits():
    x = np.concatenate([_arguments(), [v for v, _ in HARD], [0.0, -0.0, _fastsin.LIMIT, -_fastsin.LIMIT, BELOW]])
    ref = _numpy_sin()(x).view(np.int64)  # bits (assert_array_equal takes -0.0 == 0.0)
    py = _python_sin()
    np.testing.assert_array_equal(np.array([py(float(v)) for v in x]).view(np.int64), ref)
    if fast.HAVE_NUMBA:
        nb = _numba_sin()
        out = np.empty_like(x)
        nb(x, out)
        np.testing.assert_array_equal(out.view(np.int64), ref)
        # vector lanes and the scalar remainder of the compiled loop: every length, every offset
        for n in (1, 3, 7, 8, 9, 17, 33):
            o = np.empty(n)
            for s in (0, 1, 5):
                nb(x[s:s + n], o)
                np.testing.assert_array_equal(o.view(np.int64), ref[s:s + n])


def test_beyond_the_limit_the_numpy_twin_is_libm():
    # the scalar text clamps such arguments to 0 (the kernels then call libm themselves)
    x = np.array([_fastsin.LIMIT * 1.0000001, -1e6, 1e300, -1e17])
    np.testing.assert_array_equal(_numpy_sin()(x), np.sin(x))
    assert all(_python_sin()(float(v)) == 0.0 for v in x)


@pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed")
def test_kernel_paths_give_one_point_the_same_bits_alone_and_in_any_batch():
    # the compiled 2x2 kernel runs the common path vectorized and redoes flagged points (an
    # argument beyond LIMIT: libm's sine; tiny S) by its scalar code: a point's bits must not
    # depend on its neighbours, its place in a block or the route (numpy twin, Python text)
    import oddbands as ob
    from oddbands.evaluator import evaluator

    lat = ob.triangular()
    p = {"k": np.float64(1.0), "ko": np.float64(0.6)}
    rng = np.random.default_rng(72)
    q = rng.uniform(-6, 6, (3 * fast.KERNEL_BLOCK + 5, 2))
    # the first sine argument is q_x/2: 2·BELOW and 2·ABOVE put it either side of LIMIT
    special = [[2.0e6, 1.0], [-3.1e6, 4e5], [1.04e6, 0.0], [1.0e-160, 3e-161], [0.0, 0.0], [1e-9, -1e-9],
               [2 * np.pi, 0.0], [4 * np.pi, 4 * np.pi / np.sqrt(3)], [2 * BELOW, 0.0], [2 * ABOVE, 0.0]]
    where = [0, 1, 17, fast.KERNEL_BLOCK - 1, fast.KERNEL_BLOCK, 2 * fast.KERNEL_BLOCK + 3, len(q) - 2, len(q) - 1,
             40, 41]
    q[where] = special
    ev = evaluator(lat)
    lam, om, bnd = ev.eigenvalues_2x2(q, p, use_numba=True, gamma=1.3, bound=True)
    ref = ev.eigenvalues_2x2(q, p, use_numba=False, gamma=1.3, bound=True)
    for a, b in zip((lam, om, bnd), ref):
        np.testing.assert_array_equal(a, b)
    for i in where + [5, 100]:
        for n in (1, 3, 300):  # alone (Python text), small and larger batches (compiled)
            one = ev.eigenvalues_2x2(q[[i] * n], p, use_numba=True, gamma=1.3, bound=True)
            for a, b in zip((lam, om, bnd), one):
                np.testing.assert_array_equal(a[i], b[0])
                np.testing.assert_array_equal(a[i], b[-1])
    # the far points are right too (libm's sine there): against the general solver
    far = q[where[:3] + where[-2:]]
    gen = ob.spectrum(lat, far, fast=False, k=1.0, ko=0.6).eigenvalue.values
    np.testing.assert_allclose(lam[where[:3] + where[-2:]], gen, rtol=0, atol=1e-13 * np.abs(gen).max())
    # a q not finite gives q = 0's outputs on every route, without a warning (warnings are
    # errors here): alone (Python text, numpy scalars) and in a batch (compiled)
    zero = ev.eigenvalues_2x2(np.zeros((1, 2)), p, use_numba=False, gamma=1.3, bound=True)
    for bad in ([np.inf, 0.0], [0.3, np.nan], [-np.inf, np.inf]):
        for n, use in ((1, True), (1, False), (3, None), (300, True)):
            got = ev.eigenvalues_2x2(np.array([bad] * n), p, use_numba=use, gamma=1.3, bound=True)
            for a, b in zip(got, zero):
                np.testing.assert_array_equal(a[-1], b[0])
