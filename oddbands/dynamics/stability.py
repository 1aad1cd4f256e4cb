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
#: ARPACK tolerances of the outer (strong instabilities) and inner (weak ones) searches.
#: What the searches cost on the Fig. 2 60 x 30 sample (session 5, measured at k1^o = 1-4.5):
#: a stable sample's outer search takes 150-320 solves, its inner one 180-200. The outer disk's
#: rim passes the origin, where the acoustic eigenvalues lie dense along an arc of nearly equal
#: |λ - σ| (the nearest four within 0.4 % of each other), and ARPACK spends its solves ordering
#: that arc. Neither ncv 12-30, k 1-6, a tolerance of 1e-2, a start vector built from the inner
#: search's eigenvectors nor deflating them (the arc continues past the inner disk) brought it
#: below ~150; nor does the inner tolerance matter (1e-5 to 1e-8: 155-197 solves). At 1e-3 the
#: four returned need not be the four nearest σ on that arc (k1^o = 4.5, ncv 12: a rim of 0.4673
#: although an eigenvalue lies at 0.4620), so the outer disk in ``source`` is the rim of what
#: was returned; the verdict near the axis rests on the accurate inner search.
OUTER_TOL, INNER_TOL = 1e-3, 1e-8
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

    Too large for a dense solve: at a few shifts σ on the negative real axis each search
    returns every eigenvalue in the disk |λ - σ| < r, r the distance of the farthest one
    returned; the infinite lattice covers the bulk. The rigid zero modes R (D R = 0) are
    projected out exactly: in the basis (R, Z), Z orthonormal to R, D is block upper
    triangular with blocks 0 and Z^T D Z, so the non-rigid spectrum is that of
    Z^T D Z and :math:`(Z^TDZ - σ)^{-1} = Z^T(D - σ)^{-1}Z`. Without them on the rim the
    search converges in a fraction of the solves.

    The searches run from the largest shift down (``SHIFT_FRACTIONS`` reversed): the outer
    one, at a loose tolerance, finds the strongly unstable modes (far from the acoustic
    cluster at 0+, so they converge in a few dozen solves); the inner one, accurate,
    resolves the weak instabilities next to the cluster. When the outer search already
    found an unstable mode the inner one is skipped: the verdict is made, and for a given
    Im λ the modes nearest the outer σ are the fastest-growing.
    """
    if not np.any(st.ko) and np.all(st.k >= 0):
        # D = Σ_b k_b e_b e_b^T (e_b the bond's stretch vector) is symmetric positive
        # semidefinite: every eigenvalue is real and >= 0 (clamping keeps a principal
        # submatrix, also semidefinite), so no mode grows and no search is needed
        return _with_bulk(st, np.zeros(0, dtype=complex), [], bulk,
                          search="the sample's D, symmetric positive semidefinite (k^o = 0, k >= 0)")
    A, clamped = _free_block(st)
    A = A.tocsc()
    diag = float(np.abs(A.diagonal()).mean())
    R = np.zeros((A.shape[0], 0)) if clamped else np.linalg.qr(rigid_modes(st.sample))[0]
    found, disks = [], []
    fracs = sorted(SHIFT_FRACTIONS, reverse=True)
    for i, frac in enumerate(fracs):
        sigma = -frac * diag
        outer = i < len(fracs) - 1
        lam_s, lu = _shift_invert(A, R, sigma, k=4 if outer else INNER_K, tol=OUTER_TOL if outer else INNER_TOL)
        if lam_s is None:
            continue
        lam_s = lam_s[np.abs(lam_s) > 1e-9 * diag]  # clamped samples: no projection, drop exact zeros
        if outer:  # loose: keep only what is unstable beyond its accuracy, tol |σ|
            lam_s = lam_s[lam_s.real < -OUTER_TOL * abs(sigma)]
            # a loose Ritz value of a non-normal D may sit in its pseudospectrum, not at an
            # eigenvalue: replace each candidate by the eigenvalue nearest it, from a tight
            # shift-invert at the candidate itself (a few solves: it is the only one there)
            cands = lam_s[lam_s.imag >= 0]  # one of a conjugate pair: the fastest candidate
            cands = cands[np.argsort(cands.real)][:1]
            lam_s = np.array([lam for lam in (_refine(A, R, mu) for mu in cands) if lam is not None and lam.real < 0],
                             dtype=complex)
        found.append(lam_s)
        disks.append(f"|λ + {-sigma:.3g}| < {float(np.abs(lam_s - sigma).max()) if lam_s.size else -sigma:.3g}")
        if outer and lam_s.size:
            break  # unstable already, and the modes nearest σ here grow fastest
    found = np.concatenate(found) if found else np.zeros(0, dtype=complex)
    return _with_bulk(st, found, disks, bulk)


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
