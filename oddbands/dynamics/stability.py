r"""Linear stability of a finite sample: its least-stable mode, and whether a time step amplifies.

A mode :math:`\propto e^{st}` of the linear law has :math:`s = -\lambda/\gamma` overdamped and
:math:`m s^2 + \gamma s + \lambda = 0` inertial (``conventions`` item 10), for λ an eigenvalue
of D (rigid zero modes excluded). Three samples, three methods (:func:`linear_stability`):

* periodic: the spectrum of D(q) at every wavevector the box allows (exact for the sample);
* open, small: the dense spectrum of the sparse D;
* open, large: shift-invert searches of the sparse D near the origin, where the free-edge
  instabilities of the Fig. 2 honeycomb appear, with the infinite lattice for the bulk.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla
import xarray as xr

from .. import conventions
from ..bz import high_symmetry_points
from ..forces import stiffness_matrix
from ..geometry import allowed_wavevectors
from ..numeric import numeric_dynamical_matrix
from ..spectra import eig_sorted, spectrum, stability
from ._common import Setup, attrs, setup
from .schemes import amplification_factor
from .statics import rigid_modes

__all__ = ["linear_stability", "diagnose_blowup", "DENSE_LIMIT", "SHIFT_FRACTIONS"]

#: Open samples up to this many degrees of freedom get a dense eigen-solve in
#: :func:`linear_stability`; larger ones a sparse shift-invert search and the infinite
#: lattice.
DENSE_LIMIT = 2500
#: Shifts of the sparse searches for unstable modes of large open samples, as fractions
#: of the mean diagonal of D (:func:`linear_stability`): σ = -fraction * mean|D_ii|.
SHIFT_FRACTIONS = (5e-3, 3e-2)
#: ARPACK tolerances of the outer (strong instabilities) and inner (weak ones) searches, and
#: how many eigenvalues the outer one returns. What the searches cost on the Fig. 2 60 x 30
#: sample (session 5, measured at k1^o = 1-4.5): the outer disk's rim passes the origin, where
#: the acoustic eigenvalues lie dense along an arc of nearly equal |λ - σ| (the nearest four
#: within 0.4 % of each other), and ARPACK spends its solves ordering that arc: at 1e-3 a
#: stable sample's outer search took 150-320 solves (neither ncv 12-30, k 1-6, a start vector
#: built from the inner search's eigenvectors nor deflating them brought it below ~150), its
#: inner one 180-200 (the inner tolerance does not matter: 1e-5 to 1e-8, 155-197 solves).
#: Ordering that arc is not needed: the arc lies next to the origin, inside the inner disk,
#: which resolves it accurately, so the outer search runs at 3e-2 (session 6: 48-118 solves at
#: k1^o = 1-4, against 144-319) and reports the disk its nearest Ritz value vouches for, less
#: that accuracy (:func:`_outer_radius`). At 1e-3 without that check the disk reported
#: was the rim of what was returned, which could hold an eigenvalue it missed (k1^o = 4.5,
#: ncv 12: a rim of 0.4673 although an eigenvalue lies at 0.4620).
OUTER_TOL, INNER_TOL, OUTER_K = 3e-2, 1e-8, 4  # OUTER_K: the tightened pass (UNSTABLE_TOL)
#: The outer search's tolerance once it has found a candidate unstable mode (to pick the fastest),
#: and how many eigenvalues its first, loose pass asks for: the nearest σ is all the verdict
#: needs there (an unstable mode well inside the disk is nearer than the arc at 0+; the weak ones
#: next to the arc are the inner search's), and it takes 14 % fewer solves than four (k1^o = 1-5.5,
#: same verdicts and modes, the disk 0.1 % smaller: tangent to the arc's nearest member).
UNSTABLE_TOL, LOOSE_K = 1e-3, 1
#: Eigenvalues the inner search converges. The acoustic cluster at 0+ is dense (the 60 x 30
#: Fig. 2 sample at k1^o = 4 has 16 modes with |λ| < 0.012): converging 16 of them with
#: ncv = 40 takes 15-25 % fewer solves than 8 with ncv = 20, and certifies a larger disk.
INNER_K = 16
#: How the shifted D - σ is factorised. D has a symmetric sparsity pattern (each spring
#: couples both its ends both ways), so minimum degree on A + A^T with pivots kept on the
#: diagonal where they are not small (|a_jj| >= 0.1 max|a_ij| in the column; a shifted
#: stiffness matrix is dominated by its diagonal) preserves the ordering: on the Fig. 2
#: 60 x 30 sample it fills 2.3 M entries against 3.2-3.5 M for the default COLAMD with
#: partial pivoting, factorises faster and solves 3x faster (the searches are ~200 solves
#: each). Unrestricted partial pivoting destroyed that ordering (9 M entries at k1^o = 4).
SPLU_OPTIONS = dict(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1, options=dict(SymmetricMode=True))


def point_label(lattice, q):
    """Name of the high-symmetry point that q is (modulo the reciprocal lattice), or ''."""
    try:
        pts = high_symmetry_points(lattice)
    except ValueError:
        pts = {"G": (0.0, 0.0)}
    a = lattice.float_vectors()
    for name, p in pts.items():
        k = a @ (np.asarray(q) - np.asarray(p)) / (2 * np.pi)
        if np.allclose(k, np.round(k), atol=1e-7):
            return name
    return ""


def growth(lam, gamma, mass):
    """Largest Re s of modes ∝ e^{st} for eigenvalues λ of D (overdamped or inertial)."""
    lam = np.asarray(lam, dtype=complex)
    if mass is None:
        return (-lam / gamma).real
    root = np.sqrt(gamma**2 - 4 * mass * lam)
    return np.maximum(((-gamma + root) / (2 * mass)).real, ((-gamma - root) / (2 * mass)).real)


def linear_stability(sample, *, gamma=1.0, mass=None, dt=None, method=None, clamped=None,
                     **params) -> xr.Dataset:
    r"""Least-stable linear mode of a sample, and whether a time step amplifies.

    Periodic samples: the spectrum of D(q) at every wavevector the box allows (exact for
    the sample). Open samples: the dense spectrum of the sparse D (clamped particles
    removed) up to ``DENSE_LIMIT`` degrees of freedom; above, sparse shift-invert
    searches at :math:`\sigma = -f\,\overline{|D_{ii}|}` for :math:`f` in
    ``SHIFT_FRACTIONS`` (complete only inside the disks reported in ``source``, i.e. for
    growth rates up to about :math:`2|\sigma|`; edge modes included) together with the
    infinite lattice (:func:`oddbands.stability`).

    Returns
    -------
    xarray.Dataset
        Scalars ``min_re`` (smallest Re λ, excluding the rigid zero modes),
        ``growth_rate`` (largest Re s of :math:`e^{st}`, overdamped :math:`-\mathrm{Re}\,
        \lambda/\gamma`), ``stable``, ``eigenvalue``; for periodic samples ``qx``, ``qy``,
        ``band``, ``label`` (high-symmetry name or ''); with ``dt``/``method``,
        ``max_amplification`` :math:`\max|G(\lambda h/\gamma)|` (overdamped only). attr
        ``summary`` is a sentence for messages.
    """
    return stability_of(setup(sample, params, gamma=gamma, mass=mass, clamped=clamped), dt=dt, method=method)


def diagnose_blowup(st: Setup, *, dt=None, method=None):
    """The default blow-up hook of :func:`oddbands.dynamics.run`: :func:`linear_stability` of the run's setup."""
    return stability_of(st, dt=dt, method=method)


def stability_of(st: Setup, *, dt=None, method=None, bulk=None) -> xr.Dataset:
    """:func:`linear_stability` of a validated setup (nothing is checked again).

    ``bulk``: :func:`oddbands.stability` of the lattice at the same constants, when the
    caller has it already (large open samples use it for the bulk modes).
    """
    sample = st.sample
    if sample.fully_periodic:
        found = _periodic(st)
    elif sample.dim <= DENSE_LIMIT:
        found = _dense(st)
    else:
        found = _sparse(st, bulk)
    worst, all_lam, scale, source, info = found
    rate = float(growth(worst, st.gamma, st.mass))
    stable = bool(rate <= 1e-10 * max(scale, 1e-300) / st.gamma)
    out = {"min_re": float(np.min(np.asarray(all_lam).real)), "growth_rate": rate, "stable": stable,
           "eigenvalue": complex(worst)}
    out.update(info)
    summary = _summary(st, out, source, scale)
    if dt is not None and method is not None and st.mass is None:
        G = np.abs(amplification_factor(np.asarray(all_lam) * dt / st.gamma, method))
        out["max_amplification"] = float(G.max())
        if stable and G.max() > 1 + 1e-6:
            summary += (f" The {method} step amplifies by up to |G| = {G.max():.6g} per step at dt = {dt}:"
                        " a numerical instability, reduce dt.")
        elif stable:
            summary += " No linear instability: the growth is nonlinear."
    labels = attrs(sample, st.values, source=source, summary=summary, gamma=st.gamma)
    return xr.Dataset({k: ((), v) for k, v in out.items()}, attrs=labels)


def _periodic(st):
    """The Bloch spectrum at the box's wavevectors, the two Γ translations excluded."""
    lat = st.sample.lattice
    m, q = allowed_wavevectors(st.sample)
    lam = spectrum(lat, q, **st.values).eigenvalue.values  # (Nq, bands)
    at_gamma = np.all(m == 0, axis=-1)
    # the two translations at Γ are exact zeros; exclude them, keep the rest of Γ
    lam_g = lam.copy()
    if at_gamma.any():
        kq = np.flatnonzero(at_gamma)[0]
        lam_g[kq, np.argsort(np.abs(lam[kq]))[:2]] = np.inf
    excluded = np.isinf(lam_g.real)
    g = np.where(excluded, -np.inf, growth(np.where(excluded, 0, lam_g), st.gamma, st.mass))
    kq, band = np.unravel_index(int(np.argmax(g)), g.shape)
    info = dict(qx=float(q[kq, 0]), qy=float(q[kq, 1]), band=int(band), label=point_label(lat, q[kq]),
                m1=int(m[kq, 0]), m2=int(m[kq, 1]))
    return (lam[kq, band], lam[np.isfinite(lam_g.real)], float(np.abs(lam).max()),
            "Bloch spectrum of the periodic sample", info)


def _free_block(st):
    """D restricted to the free degrees of freedom (clamped rows and columns removed), CSR."""
    D = stiffness_matrix(st.sample, st.k, st.ko)
    keep = np.flatnonzero(st.free)
    return D[keep][:, keep], len(keep) < st.sample.dim


def _dense(st):
    """Every eigenvalue of the (free block of the) sample's D; the rigid zeros excluded."""
    A, clamped = _free_block(st)
    lam = sla.eigvals(A.toarray())
    n_rigid = 0 if clamped else (2 if any(st.sample.periodic) else 3)
    rest = lam[np.argsort(np.abs(lam))[n_rigid:]]
    worst = rest[int(np.argmax(growth(rest, st.gamma, st.mass)))]
    return (worst, rest, float(np.abs(lam).max()),
            f"dense spectrum of the {'clamped ' if clamped else ''}sample", {})


def _sparse(st, bulk=None):
    """Shift-invert searches of the sample's own sparse D near the origin, and the bulk.

    Too large for a dense solve: at two shifts σ on the negative real axis each search
    returns every eigenvalue in a disk |λ - σ| < r (:func:`search`); the infinite lattice
    covers the bulk. The rigid zero modes R (D R = 0) are
    projected out exactly: in the basis (R, Z), Z orthonormal to R, D is block upper
    triangular with blocks 0 and Z^T D Z, so the non-rigid spectrum is that of
    Z^T D Z and :math:`(Z^TDZ - σ)^{-1} = Z^T(D - σ)^{-1}Z`. Without them on the rim the
    search converges in a fraction of the solves.

    The outer search (the larger shift, ``SHIFT_FRACTIONS``), at a loose tolerance, finds the
    strongly unstable modes (far from the acoustic cluster at 0+, so they converge in a few
    dozen solves); the inner one, accurate, resolves the weak instabilities next to the
    cluster. When the outer search already found an unstable mode the inner one is skipped:
    the verdict is made, and for a given Im λ the modes nearest the outer σ are the
    fastest-growing. Each disk reported is one the search is complete in
    (:func:`_outer_radius`), printed rounded inwards (:func:`_disk_text`).
    """
    if not np.any(st.ko) and np.all(st.k >= 0):
        # D = Σ_b k_b e_b e_b^T (e_b the bond's stretch vector) is symmetric positive
        # semidefinite: every eigenvalue is real and >= 0 (clamping keeps a principal
        # submatrix, also semidefinite), so no mode grows and no search is needed
        return _with_bulk(st, np.zeros(0, dtype=complex), [], bulk,
                          search="the sample's D, symmetric positive semidefinite (k^o = 0, k >= 0)")
    A, clamped = _free_block(st)
    R = np.zeros((A.shape[0], 0)) if clamped else np.linalg.qr(rigid_modes(st.sample))[0]
    found, disks = search(A.tocsc(), R)
    return _with_bulk(st, found, [_disk_text(sigma, rho) for sigma, rho in disks], bulk)


def search(A, R):
    r"""The eigenvalues of A near the origin that the two shift-invert searches find, and the
    disks they are complete in.

    Parameters
    ----------
    A : scipy.sparse.csc_matrix, shape (n, n)
        D of the sample (its free block).
    R : ndarray, shape (n, r)
        Orthonormal rigid modes, A R = 0 (r = 0 for a clamped sample), projected out.

    Returns
    -------
    found : ndarray of complex
        Eigenvalues of A (not the rigid zeros), closed under conjugation (A is real).
    disks : list of (sigma, rho)
        Every eigenvalue of A with :math:`|\lambda - \sigma| < \rho` is in ``found``. The
        outer disk reaches the nearest loose Ritz value less its accuracy, and stops at any
        found eigenvalue the search skipped (:func:`_outer_radius`); completeness itself is
        Krylov's (the search returns the eigenvalues nearest σ), tested against dense
        spectra of small samples.
    """
    diag = float(np.abs(A.diagonal()).mean())
    s_out, s_in = -max(SHIFT_FRACTIONS) * diag, -min(SHIFT_FRACTIONS) * diag
    ritz, lu = _shift_invert(A, R, s_out, k=LOOSE_K, tol=OUTER_TOL)
    ritz = None if ritz is None else _nonzero(ritz, diag)
    tol = OUTER_TOL
    if ritz is not None and np.any(ritz.real < -tol * abs(s_out)):
        # a candidate: unstable, so the fastest mode is wanted, not just the verdict; the
        # loose Ritz values are too rough to pick it (k1^o = 5 on the 60 x 30 sample: the
        # refined mode grew 5 % slower than the fastest), so the search is tightened, same LU
        tight, _ = _shift_invert(A, R, s_out, k=OUTER_K, tol=UNSTABLE_TOL, lu=lu)
        if tight is not None:
            ritz, tol = _nonzero(tight, diag), UNSTABLE_TOL
    if ritz is not None:
        # a Ritz value unstable beyond its accuracy (tol |σ|) is a candidate. A loose Ritz
        # value of a non-normal D may sit in its pseudospectrum, not at an eigenvalue: the
        # fastest candidate is replaced by the eigenvalue nearest it, from a tight
        # shift-invert at the candidate itself (a few solves: it is the only one there)
        cands = ritz[(ritz.real < -tol * abs(s_out)) & (ritz.imag >= 0)]
        cands = cands[np.argsort(cands.real)][:1]
        verified = _conjugates([lam for lam in (_refine(A, R, mu) for mu in cands) if lam is not None and lam.real < 0])
        if verified.size:  # unstable already, and the modes nearest σ here grow fastest
            return verified, [(s_out, _outer_radius(ritz, verified, s_out, tol))]
    inner, _ = _shift_invert(A, R, s_in, k=INNER_K, tol=INNER_TOL)
    found, disks = np.zeros(0, dtype=complex), []
    if inner is not None:
        found = _conjugates(_nonzero(inner, diag))
        disks.append((s_in, float(np.abs(inner - s_in).max()) if inner.size else 0.0))
    if ritz is not None:
        disks.insert(0, (s_out, _outer_radius(ritz, found, s_out, tol)))
    return found, disks


def _nonzero(lam, diag):
    """``lam`` without exact zeros (clamped samples: nothing is projected out)."""
    return lam[np.abs(lam) > 1e-9 * diag]


def _conjugates(lam):
    """``lam`` and the conjugates it lacks (the spectrum of a real A is closed under conjugation)."""
    lam = np.asarray(lam, dtype=complex).ravel()
    extra = [np.conj(x) for x in lam if x.imag != 0 and np.abs(lam - np.conj(x)).min() > 1e-12 * abs(x)]
    return np.concatenate([lam, np.asarray(extra, dtype=complex)])


def _outer_radius(ritz, known, sigma, tol=None):
    r"""ρ such that the loose outer search (Ritz values ``ritz`` at ``OUTER_TOL``, shift σ) is
    complete in :math:`|\lambda - \sigma| < \rho`, given eigenvalues ``known`` accurately
    (``tol``: the search's tolerance, default ``OUTER_TOL``).

    .. math:: \rho = \min\Big(d_{\min}(1 - \mathrm{tol}),\;
              \min_{x \in \mathrm{known},\, |x - \sigma| < d_{\min}(1 - \mathrm{tol})} |x - \sigma|\Big),
              \qquad d_{\min} = \min_t |t - \sigma|.

    Why: a shift-invert Ritz value t at d = |t - σ| lies within tol d of the eigenvalue λ it
    stands for, so :math:`|\lambda - \sigma| \ge d(1 - \mathrm{tol})`; and the search returns
    the eigenvalues nearest σ (Krylov's premise, tested against dense spectra). So no
    eigenvalue lies nearer than the one behind the nearest Ritz value, which is at least
    :math:`d_{\min}(1 - \mathrm{tol})` away. A known eigenvalue nearer than that cannot be behind
    any Ritz value: the search missed it, the premise fails there, and ρ stops at it.

    Matching a Ritz value t to a known x within tol d does not widen ρ to |x - σ|: t may stand
    for another eigenvalue, unknown (outside the inner disk), also within tol d of t and
    nearer σ than x. On the acoustic arc the outer search faces (members within 0.4 % of each
    other, against tol = 3 %) such a match is ambiguous as a rule. Review 6 (finding 4): σ =
    -0.03, an unfound λ = 0.0002 + 0.008i at 0.03124, its Ritz value λ(1 + 1e-3) matched to a
    known 0.001 + 0.0078i gave ρ = 0.03197, a "complete" disk holding λ. Accepting only
    matches with no other known eigenvalue near t does not help either: the eigenvalue at
    stake is the unknown one. The sound radius costs little: on the Fig. 2c 60 x 30 samples
    (k1^o = 0.5-4, stable) the outer disk went from 0.4611-0.4613 to 0.4480-0.4498 (< 3 %,
    tol); the verdicts, the modes and the inner disks are unchanged (the arc at the old rim
    lies inside the inner disk).
    """
    tol = OUTER_TOL if tol is None else tol
    if not ritz.size:  # the search returned nothing: it vouches for no disk
        return 0.0
    rho = float(np.abs(np.asarray(ritz) - sigma).min()) * (1 - tol)
    missed = [abs(x - sigma) for x in np.asarray(known, dtype=complex) if abs(x - sigma) < rho]
    return float(min([rho, *missed]))


def _disk_text(sigma, rho):
    r"""``|λ + c| < r``, c and r to 4 significant digits, r rounded down so that the printed disk
    lies inside the disk :math:`|\lambda - \sigma| < \rho` (a printed 0.4612 for 0.46115 would
    claim eigenvalues the search never saw)."""
    c = float(f"{-sigma:.4g}")
    r = rho - abs(c + sigma)
    if r > 0:
        unit = 10.0 ** (np.floor(np.log10(r)) - 3)
        r = np.floor(r / unit) * unit
    return f"|λ + {c:.4g}| < {max(r, 0.0):.4g}"


def _shift_invert(A, R, sigma, *, k, tol, lu=None):
    """The k eigenvalues of A nearest σ outside span(R) (A R = 0), or None if ARPACK fails; and the LU of A - σ."""
    n = A.shape[0]
    if lu is None:
        try:
            lu = spla.splu((A - sigma * sps.identity(n, format="csc")).tocsc(), **SPLU_OPTIONS)
        except RuntimeError:
            return None, None

    def apply(x):
        x = x - R @ (R.T @ x)
        y = lu.solve(x)
        return y - R @ (R.T @ y)

    dtype = complex if np.iscomplexobj(sigma) else float
    op = spla.LinearOperator((n, n), matvec=apply, dtype=dtype)
    v0 = np.random.default_rng(0).normal(size=n).astype(dtype)  # a fixed start: the same answer every call
    v0 -= R @ (R.T @ v0)
    try:
        theta = spla.eigs(op, k=k, ncv=max(2 * k + 8, 20), which="LM", return_eigenvectors=False, tol=tol,
                          v0=v0)
    except (spla.ArpackNoConvergence, spla.ArpackError, RuntimeError):
        return None, lu
    return sigma + 1.0 / theta[np.abs(theta) > 0], lu


def _refine(A, R, mu):
    """The eigenvalue of A nearest the complex shift μ, converged to ``INNER_TOL``, or None."""
    lam, _ = _shift_invert(A, R, mu, k=1, tol=INNER_TOL)
    return None if lam is None or not lam.size else complex(lam[0])


def _with_bulk(st, nonzero, disks, bulk_st=None, search=None):
    """The worst of the sample's found eigenvalues ``nonzero`` and the infinite lattice's
    (``search``: what was searched, when not the shift-invert ``disks``)."""
    lat, gamma, mass = st.sample.lattice, st.gamma, st.mass
    bulk_st = stability(lat, **st.values) if bulk_st is None else bulk_st
    qv = np.array([float(bulk_st.qx), float(bulk_st.qy)])
    lam_q = eig_sorted(numeric_dynamical_matrix(lat)(qv, **st.values))
    bulk = lam_q[int(np.argmin(lam_q.real))]
    if search is None:
        search = (f"shift-invert search of the sample's D, complete within {' and '.join(disks)}"
                  if disks else "shift-invert search failed")
    cand = nonzero[np.argmax(growth(nonzero, gamma, mass))] if nonzero.size else None
    info = {}
    if cand is not None and growth(cand, gamma, mass) > growth(bulk, gamma, mass) and growth(cand, gamma, mass) > 0:
        worst, source = cand, f"{search} (a mode of the finite sample: edges included)"
    else:
        worst, source = bulk, f"infinite lattice (oddbands.stability) and {search}"
        info = dict(qx=float(qv[0]), qy=float(qv[1]), band=int(bulk_st.band), label=point_label(lat, qv))
    return worst, np.concatenate([nonzero, [bulk]]), float(bulk_st.max_abs), source, info


def _summary(st, out, source, scale):
    """One sentence for messages: stable or the fastest-growing mode, and where."""
    info, worst, rate, mass, gamma = out, out["eigenvalue"], out["growth_rate"], st.mass, st.gamma
    where = ""
    if "qx" in info:
        lab = f" (the {info['label']} point)" if info["label"] else ""
        where = f" at q = ({info['qx']:.6g}, {info['qy']:.6g}){lab}, band {info['band']}"
    if out["stable"]:
        smallest = out["min_re"] if abs(out["min_re"]) > 1e-10 * max(scale, 1e-300) else 0.0
        summary = (f"Linear spectrum ({source}): stable, no mode with Re λ < 0 "
                   f"(smallest Re λ {smallest:.3g}, rigid zero modes excluded).")
    else:
        summary = (f"Linear spectrum ({source}): UNSTABLE, fastest-growing mode{where} λ = {complex(worst):.6g}, "
                   f"predicted growth rate {rate:.4g} per unit time.")
    if mass is None:
        return summary
    # inertial runs: name the exponent of m s² + γ s + λ = 0 (conventions item 10), and
    # the criterion, which is not Re λ < 0 (γ² Re λ < m (Im λ)² grows, oddbands.inertia)
    s = conventions.inertial_exponents(worst, mass, gamma)
    s = complex(s[int(np.argmax(s.real))])
    if out["stable"]:
        return (f"Linear spectrum ({source}), inertial (m = {mass:g}, γ = {gamma:g}): stable, every mode "
                f"has Re s <= 0 (largest Re s {rate:.3g}, rigid zero modes excluded).")
    return summary[:-1] + f": inertial mode e^(st) with s = {s:.6g} (m = {mass:g}, γ = {gamma:g})."
