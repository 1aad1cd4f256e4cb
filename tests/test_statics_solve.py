"""The static solve's LU ordering (``statics.SPLU_OPTIONS``) against scipy's default route."""
import numpy as np
import pytest

import oddbands.dynamics as dyn
import oddbands.sample as smp
from oddbands.dynamics._common import setup
from oddbands.dynamics.statics import SPLU_OPTIONS, _pinned, _solve_static, rigid_modes
from oddbands.forces import stiffness_matrix
from oddbands.library import honeycomb

EPS = np.finfo(float).eps


def _problem(cells, ko1, clamp):
    s = smp.finite_sample(honeycomb(), cells, periodic=False, cell="rectangular")
    f = dyn.uniaxial_load(s, -0.05)
    clamped = smp.edge_sites(s, "bottom") if clamp else None
    if clamp:
        f[clamped] = 0.0
    st = setup(s, dict(k1=9.6, k2=0.4, ko1=ko1, ko2=-ko1 / 6), force=f, clamped=clamped)
    D = stiffness_matrix(s, st.k, st.ko)
    R = np.zeros((s.dim, 0)) if st.clamped.size else rigid_modes(s)
    pinned, keep = _pinned(s, st, R)
    return D, st.fext, R, pinned, keep


@pytest.mark.parametrize("ko1, clamp", [(0.0, False), (3.0, False), (5.0, False), (3.0, True)])
def test_ordered_lu_solves_the_static_problem_as_the_default_lu(ko1, clamp):
    D, f, R, pinned, keep = _problem((15, 8), ko1, clamp)
    fast = _solve_static(D, f, R, pinned, keep)
    ref = _solve_static(D, f, R, pinned, keep, splu_options={})
    A = D[keep][:, keep].toarray()
    sv = np.linalg.svd(A, compute_uv=False)
    normA, inv = sv[0], 1 / sv[-1]
    for u, c, r in (fast, ref):
        # a backward-stable solve: residual ~ ε ‖D‖ ‖u‖ (constant: the LU's growth and the
        # pinned-row correction, both O(1) here; 1e3 leaves room, ≤ 3 observed)
        assert np.linalg.norm(r) <= 1e3 * EPS * (normA * np.linalg.norm(u) + np.linalg.norm(f))
        assert np.all(np.abs(R.T @ u) <= 1e3 * EPS * np.abs(R).sum(0) * np.abs(u).max())  # no rigid part
    # two solutions of the same regular system differ by at most ‖A⁻¹‖ (‖r1‖ + ‖r2‖) on the
    # free dofs (the drift c and the rigid projection are well-conditioned functions of those)
    bound = inv * (np.linalg.norm(fast[2]) + np.linalg.norm(ref[2]))
    assert np.linalg.norm(fast[0] - ref[0]) <= 10 * bound + 1e3 * EPS * np.linalg.norm(ref[0])
    # the drift: the rotation rate to cond(A) ε (cond ~ 1e5 here: 1e-8 leaves room); the
    # translations of a balanced load are round-off (~1e-17) in both, hence the atol
    np.testing.assert_allclose(fast[1], ref[1], rtol=1e-8, atol=1e-14)


def test_the_static_solve_uses_the_ordering():
    # the fill is what the ordering buys: fewer LU entries than the default on the Fig. 2c sample
    import scipy.sparse.linalg as spla

    D, f, R, pinned, keep = _problem((30, 15), 3.0, False)
    A = D[keep][:, keep].tocsc()
    fill = lambda lu: lu.L.nnz + lu.U.nnz  # noqa: E731
    assert fill(spla.splu(A, **SPLU_OPTIONS)) < 0.85 * fill(spla.splu(A))
