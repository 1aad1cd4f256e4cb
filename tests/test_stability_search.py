"""The sparse stability search of large open samples (oddbands.dynamics.stability): its
shortcut for symmetric D, and its factorisation, against the dense spectrum of the same D."""
import numpy as np
import pytest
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


def _dense_nonrigid(A):
    """Every eigenvalue of the dense A but the rigid zeros (|λ| at round-off)."""
    lam = sla.eigvals(A.toarray())
    return lam[np.abs(lam) > 1e-9 * np.abs(A.diagonal()).mean()]


@pytest.mark.parametrize("cells, ko1", [((16, 8), 1.0), ((16, 8), 4.0), ((16, 8), 5.0), ((16, 8), 5.5),
                                        ((8, 4), 3.0), ((8, 4), 5.5)])
def test_every_eigenvalue_inside_a_reported_disk_was_found(cells, ko1):
    """The disks the search reports against the dense spectrum of the same D (an independent
    solve): no eigenvalue strictly inside a disk is missing from what the search found, each
    found value is an eigenvalue, and the verdict is the dense one. Stable (1, 4) and unstable
    samples (16 x 8 at 5.0: a weak instability the inner search finds; 5.5: a strong one the
    outer search finds), 1024 and 256 degrees of freedom. Matching tolerance 1e-6 |σ|: the
    inner search converges to 1e-8 relative in 1/(λ - σ), refined modes likewise."""
    from oddbands.dynamics.statics import rigid_modes

    s = smp.finite_sample(HONEY, cells, periodic=False, cell="rectangular")
    A = smp.force_matrix(s, **fig2(ko1)).tocsc()
    R = np.linalg.qr(rigid_modes(s))[0]
    found, disks = stab.search(A, R)
    lam = _dense_nonrigid(A)
    tol = 1e-6 * abs(disks[0][0])
    assert disks and all(rho > 0 for _, rho in disks)
    for x in found:
        assert np.abs(lam - x).min() < tol
    for sigma, rho in disks:
        inside = lam[np.abs(lam - sigma) < rho * (1 - 1e-12)]
        missed = [x for x in inside if np.abs(found - x).min() > tol]
        assert not missed, (sigma, rho, missed)
    assert bool(found.real.min() < 0) == bool(lam.real.min() < -1e-10 * np.abs(lam).max())


def test_outer_radius_trusts_only_what_it_checked():
    """The outer disk from hand-made Ritz values against known eigenvalues. A Ritz value t at
    d = |t - σ| stands for an eigenvalue at least d(1 - tol) from σ, and the search returns the
    nearest ones: the disk reaches the nearest Ritz value less its accuracy, whatever known
    eigenvalue it matches; a known eigenvalue inside that the search skipped stops it there;
    nothing returned vouches for nothing. Review 6's case: a Ritz value matching a known x
    (within 2.6 % of d, tol 3 %) but standing for an unfound eigenvalue nearer σ than x;
    the disk must not contain that eigenvalue."""
    sigma, tol = -1.0, 1e-2
    known = np.array([0.01, 0.02 + 0.01j, 0.02 - 0.01j, 0.05])
    d = np.abs(known - sigma)
    near = known[:3] + 1e-4  # loose Ritz values of the three nearest
    assert stab._outer_radius(near, known, sigma, tol) == pytest.approx(abs(near[0] - sigma) * (1 - tol))
    stray = np.append(near, -0.005 + 0.1j)  # explains nothing known, and nearer σ than the rest
    assert stab._outer_radius(stray, known, sigma, tol) == pytest.approx(abs(-0.005 + 0.1j - sigma) * (1 - tol))
    skipped = known[3:] + 1e-4  # only the farthest returned: the three nearer were skipped
    assert stab._outer_radius(skipped, known, sigma, tol) == pytest.approx(d[0])
    assert stab._outer_radius(np.zeros(0, dtype=complex), known, sigma, tol) == 0.0
    # review 6, finding 4 (tol = OUTER_TOL = 3e-2): the eigenvalue behind t is lam_t, not x
    sigma, lam_t, x = -0.03, 0.0002 + 0.008j, 0.001 + 0.0078j
    t = lam_t * (1 + 1e-3)
    assert abs(x - t) <= stab.OUTER_TOL * abs(t - sigma)  # t does match x within its accuracy
    rho = stab._outer_radius(np.array([t, np.conj(t)]), np.array([x, np.conj(x)]), sigma)
    assert rho <= abs(lam_t - sigma)  # lam_t, never found, is outside the "complete" disk
    assert rho == pytest.approx(abs(t - sigma) * (1 - stab.OUTER_TOL))


@pytest.mark.parametrize("sigma, rho", [(-0.46100333, 0.46124), (-0.46100333, 0.4611599), (-0.0768339, 0.0840999),
                                        (-1.23456789, 1e-3 + 1e-12), (-0.5, 0.5)])
def test_printed_disk_lies_inside_the_searched_one(sigma, rho):
    """The printed ``|λ + c| < r`` (4 significant digits) is inside |λ - σ| < ρ: r + |c + σ| <= ρ,
    and r loses no more than one unit in its 4th digit plus the centre's rounding."""
    import re

    c, r = map(float, re.fullmatch(r"\|λ \+ (\S+)\| < (\S+)", stab._disk_text(sigma, rho)).groups())
    assert r + abs(c + sigma) <= rho
    assert rho - (r + abs(c + sigma)) <= 10 ** (np.floor(np.log10(rho)) - 3) + 2 * abs(c + sigma)
