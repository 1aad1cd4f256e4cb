"""Shared test helpers (no fixtures with hidden state)."""
import numpy as np
import sympy as sp

import oddbands as ob

LIBRARY = {
    "triangular": ob.triangular(),
    "honeycomb": ob.honeycomb(),
    "honeycomb-nn": ob.honeycomb(nnn=False),
    "square": ob.square(),
    "square-diagonals": ob.square(diagonals=True),
    "kagome": ob.kagome(),
}


def is_zero(expr):
    """Exact zero test for trigonometric/exponential polynomials in qx, qy."""
    return sp.expand(sp.sympify(expr).rewrite(sp.exp)) == 0


def matrix_is_zero(M):
    return all(is_zero(e) for e in M)


def random_params(lattice, rng, scale=1.0):
    return {p: float(rng.uniform(-scale, scale) if p.startswith("ko") else rng.uniform(0.1, scale))
            for p in lattice.parameters}


def random_q(rng, n=None, spread=8.0):
    shape = (2,) if n is None else (n, 2)
    return rng.uniform(-spread, spread, size=shape)


def translations(lattice):
    """Rigid translations along x and y as columns, shape (2n, 2)."""
    T = np.zeros((lattice.dim, 2))
    T[0::2, 0] = 1
    T[1::2, 1] = 1
    return T


def spectral_distance(a, b):
    """Largest eigenvalue mismatch after optimal matching (sorting is fragile for conjugate
    pairs whose real parts differ by round-off)."""
    from scipy.optimize import linear_sum_assignment

    a, b = np.asarray(a).ravel(), np.asarray(b).ravel()
    assert a.shape == b.shape
    cost = np.abs(a[:, None] - b[None, :])
    i, j = linear_sum_assignment(cost)
    return cost[i, j].max()


def assert_same_spectrum(a, b, atol):
    worst = spectral_distance(a, b)
    assert worst <= atol, f"spectra differ by {worst:.3g} > {atol:.3g}: {a} vs {b}"


def pretend_edited(monkeypatch, name):
    """Make ``Path.read_bytes`` return ``oddbands/<name>`` (``name`` may hold a subfolder, e.g.
    ``evaluator/bloch.py``) with a line appended (a pretend edit of that source file), for the
    tests that a cache key changes with every file it depends on."""
    from pathlib import Path

    real = Path.read_bytes

    def edited(self):
        data = real(self)
        return data + b"\n# edited\n" if self.as_posix().endswith("oddbands/" + name) else data

    monkeypatch.setattr(Path, "read_bytes", edited)


def assert_key_follows_edit(monkeypatch, name, key):
    """``key()`` changes under a pretend edit of ``oddbands/<name>`` (:func:`pretend_edited`) and
    comes back once it is undone; ``key`` clears whatever caches the fingerprint itself."""
    before = key()
    pretend_edited(monkeypatch, name)
    try:
        assert key() != before
    finally:
        monkeypatch.undo()
    assert key() == before
