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


def test_sine_is_within_an_ulp_of_50_digits():
    x = _arguments()
    got = _numpy_sin()(x)
    err = _ulps(x, got)
    # FreeBSD's k_sin / k_cos are < 1 ulp on [-π/4, π/4]; the double-double reduction adds
    # ~2^-100 relative: measured max 0.77 ulp (libm 0.51). An ulp is what λ's tests assume
    # of D's entries, so 1 ulp is the claim checked here
    assert err.max() < 1.0, (x[np.argmax(err)], err.max())
    assert np.all(np.abs(got) <= 1.0)


@pytest.mark.parametrize("x", [0.0, -0.0, 5e-324, -5e-324, 1e-310, np.pi, -np.pi / 2, math.pi / 4,
                               _fastsin.LIMIT, -_fastsin.LIMIT])
def test_sine_of_special_arguments(x):
    got = _python_sin()(x)
    assert math.copysign(1.0, got) == math.copysign(1.0, math.sin(x)) or got == 0.0
    assert _ulps([x], [got])[0] < 1.0 if x != 0 else got == 0.0


def test_every_route_gives_the_same_bits():
    x = np.concatenate([_arguments(), [0.0, -0.0, _fastsin.LIMIT, -_fastsin.LIMIT]])
    ref = _numpy_sin()(x)
    py = _python_sin()
    np.testing.assert_array_equal(np.array([py(float(v)) for v in x]), ref)
    if fast.HAVE_NUMBA:
        nb = _numba_sin()
        out = np.empty_like(x)
        nb(x, out)
        np.testing.assert_array_equal(out, ref)
        # vector lanes and the scalar remainder of the compiled loop: every length, every offset
        for n in (1, 3, 7, 8, 9, 17, 33):
            o = np.empty(n)
            for s in (0, 1, 5):
                nb(x[s:s + n], o)
                np.testing.assert_array_equal(o, ref[s:s + n])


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
    special = [[2.0e6, 1.0], [-3.1e6, 4e5], [1.04e6, 0.0], [1.0e-160, 3e-161], [0.0, 0.0], [1e-9, -1e-9],
               [2 * np.pi, 0.0], [4 * np.pi, 4 * np.pi / np.sqrt(3)]]
    where = [0, 1, 17, fast.KERNEL_BLOCK - 1, fast.KERNEL_BLOCK, 2 * fast.KERNEL_BLOCK + 3, len(q) - 2, len(q) - 1]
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
    far = q[where[:3]]
    gen = ob.spectrum(lat, far, fast=False, k=1.0, ko=0.6).eigenvalue.values
    np.testing.assert_allclose(lam[where[:3]], gen, rtol=0, atol=1e-13 * np.abs(gen).max())
