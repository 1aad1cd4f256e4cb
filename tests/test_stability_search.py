"""The sparse stability search of large open samples (oddbands.dynamics.stability): its
shortcut for symmetric D, and its factorisation, against the dense spectrum of the same D."""
import numpy as np
import scipy.linalg as sla

import oddbands as ob
from oddbands import dynamics as dyn
from oddbands import sample as smp
from oddbands.dynamics import stability as stab

HONEY = ob.honeycomb()


def fig2(ko1, k2=0.4):
    return dict(k1=9.6, k2=k2, ko1=ko1, ko2=-ko1 / 6)


def test_symmetric_d_needs_no_search_and_is_stable(monkeypatch):
    """k^o = 0, k >= 0: D = Σ k_b e_b e_b^T is symmetric positive semidefinite, so the
    sparse path declares it stable without a search; the dense spectrum agrees (every
    eigenvalue real and >= 0 to round-off)."""
    s = smp.finite_sample(HONEY, (8, 4), periodic=False, cell="rectangular")
    D = smp.force_matrix(s, **fig2(0.0)).toarray()
    assert np.abs(D - D.T).max() < 1e-14 * np.abs(D).max()  # symmetric to assembly round-off
    lam = sla.eigvalsh(D)
    assert lam.min() > -1e-12 * np.abs(lam).max()
    monkeypatch.setattr(stab, "DENSE_LIMIT", 10)
    monkeypatch.setattr(stab, "_shift_invert", None)  # a search would fail loudly
    st = dyn.linear_stability(s, **fig2(0.0))
    assert bool(st.stable) and "semidefinite" in st.attrs["source"]


def test_a_negative_spring_is_searched(monkeypatch):
    """k2 < 0 breaks semidefiniteness: the search runs, and its verdict is the dense one."""
    s = smp.finite_sample(HONEY, (8, 4), periodic=False, cell="rectangular")
    params = fig2(0.0, k2=-0.5)
    lam = sla.eigvalsh(smp.force_matrix(s, **params).toarray())
    dense = dyn.linear_stability(s, **params)
    monkeypatch.setattr(stab, "DENSE_LIMIT", 10)
    sparse = dyn.linear_stability(s, **params)
    assert "shift-invert" in sparse.attrs["source"]
    assert bool(sparse.stable) == bool(dense.stable) == bool(lam.min() > -1e-10 * np.abs(lam).max())


def test_shift_invert_factorisation_solves_to_round_off():
    """The factorisation options (minimum degree on A + A^T, diagonal pivots) give a
    backward-stable solve of D - σ on the paper's 60 x 30 sample at k1^o = 4."""
    import scipy.sparse as sps
    import scipy.sparse.linalg as spla

    s = smp.finite_sample(HONEY, (60, 30), periodic=False, cell="rectangular")
    A = smp.force_matrix(s, **fig2(4.0)).tocsc()
    sigma = -stab.SHIFT_FRACTIONS[0] * float(np.abs(A.diagonal()).mean())
    M = (A - sigma * sps.identity(A.shape[0], format="csc")).tocsc()
    lu = spla.splu(M, **stab.SPLU_OPTIONS)
    x = np.random.default_rng(0).normal(size=A.shape[0])
    y = lu.solve(x)
    assert np.linalg.norm(M @ y - x) < 1e-12 * np.linalg.norm(x)
