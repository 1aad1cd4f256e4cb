r"""Statics of finite samples under the linear law: the long-time state, strain fits, loads.

The linear law's long-time state under a constant force (:func:`static_response`), the
displacement gradient of its bulk (:func:`fit_strain`), and the uniaxial load of Fig. 2c
(:func:`uniaxial_load`). Index order of gradients and stresses: ``conventions`` item 6.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse.linalg as spla
import xarray as xr

from .. import conventions
from ..forces import stiffness_matrix
from ..geometry import SampleError, check_displacement, edge_sites
from ._common import Setup, attrs, coords, setup

__all__ = ["static_response", "static_of", "fit_strain", "uniaxial_load", "rigid_modes"]

#: How the free block D_FF is factorised: minimum degree on A + A^T with pivots kept on the
#: diagonal where |a_jj| >= 0.1 max|a_ij| (the reasoning of ``stability.SPLU_OPTIONS``; not
#: imported from there, which imports this module). D's pattern is symmetric up to entries
#: that cancel to exact zeros. On the Fig. 2 60 x 30 sample (14397 free dofs) the LU holds
#: 2.4-2.8 M entries against 3.3-3.5 M for the default COLAMD with partial pivoting,
#: factorises in 0.23-0.35 s against 0.49-0.63 s (k1^o = 0, 3, 5.5), the residual no larger.
SPLU_OPTIONS = dict(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1, options=dict(SymmetricMode=True))


def rigid_modes(sample):
    """Columns: translations, and the rotation if no direction is periodic; (2N, 2 or 3)."""
    N = sample.n_particles
    cols = []
    for i in range(2):
        t = np.zeros((N, 2))
        t[:, i] = 1.0
        cols.append(t.ravel())
    if not any(sample.periodic):
        r = sample.positions - sample.positions.mean(axis=0)
        cols.append(np.stack([-r[:, 1], r[:, 0]], axis=-1).ravel())  # counter-clockwise rotation
    return np.stack(cols, axis=-1)


def static_response(sample, force, *, clamped=None, gamma=1.0, **params) -> xr.Dataset:
    r"""Long-time state of the linear law under a constant force: :math:`D\mathbf u = \mathbf f - \gamma\dot{\mathbf u}_{\rm rigid}`.

    With clamped particles (held at zero) this is the sparse direct solve of the free
    block, :math:`D_{ff}\mathbf u_f = \mathbf f_f`. A free sample has rigid modes R
    (translations; rotation too when no direction is periodic) in the kernel of D, but
    odd springs exert torques, so the left kernel of D is *not* R and :math:`\mathbf f`
    need not be balanced: the exact long-time solution of :math:`\gamma\dot{\mathbf u} =
    -D\mathbf u + \mathbf f` (when the sample is linearly stable) is a static deformation
    plus a uniform rigid drift, :math:`\mathbf u(t) \to \mathbf u_s + R\mathbf c\,t/\gamma`,

    .. math:: D\mathbf u_s + R\mathbf c = \mathbf f,\qquad R^T\mathbf u_s = 0

    (no mean translation or rotation). It is solved with one sparse LU of D with as many
    degrees of freedom pinned as there are rigid modes; the pinned rows then fix
    :math:`\mathbf c`. This is the static answer; it says nothing about stability (see
    :func:`linear_stability`).

    Returns
    -------
    xarray.Dataset
        ``u`` (site, xy) the static deformation; ``velocity`` (xy) and
        ``angular_velocity`` (counter-clockwise, about the centroid) of the rigid drift;
        ``residual`` :math:`\|D\mathbf u_s + R\mathbf c - \mathbf f\|/\|\mathbf f\|`.

    Raises
    ------
    SampleError
        The sample has zero modes beyond the rigid ones (a floppy sample): no unique
        static state.
    """
    return static_of(setup(sample, params, gamma=gamma, force=force, clamped=clamped))


def static_of(st: Setup) -> xr.Dataset:
    """:func:`static_response` of a validated setup (its force ``st.fext``; nothing checked again)."""
    sample = st.sample
    D = stiffness_matrix(sample, st.k, st.ko)
    R = np.zeros((sample.dim, 0)) if st.clamped.size else rigid_modes(sample)
    pinned, keep = _pinned(sample, st, R)
    u, coef, resid_vec = _solve_static(D, st.fext, R, pinned, keep)
    c = np.zeros(3)
    c[:len(coef)] = coef
    fn = float(np.linalg.norm(st.fext)) or 1.0
    residual = float(np.linalg.norm(resid_vec)) / fn
    if not np.all(np.isfinite(u)) or residual > 1e-6:
        raise SampleError(f"the static solve is ill-conditioned (relative residual {residual:.3g}): the sample "
                          "is (nearly) floppy")
    cs = coords(sample)
    return xr.Dataset(
        {"u": (("site", "xy"), u.reshape(-1, 2), {"long_name": "static displacement (no mean rigid motion)"}),
         "velocity": ("xy", c[:2] / st.gamma, {"long_name": "rigid drift velocity"}),
         "angular_velocity": ((), c[2] / st.gamma, {"long_name": "rigid drift angular velocity (ccw)"}),
         "residual": ((), residual)},
        coords=cs,
        attrs=attrs(sample, st.values, law="linear", equation="D u_s + R c = f, R^T u_s = 0", gamma=st.gamma),
    )


def _pinned(sample, st, R):
    """Degrees of freedom pinned against the rigid modes, and the rest (both int arrays).

    Pin as many as there are rigid modes, so that the free block D_FF is regular and sparse
    (a dense border would fill the LU in): both components of particle 0 and, against the
    rotation, the component of the particle farthest from it that the rotation moves most.
    """
    if st.clamped.size:
        return np.zeros(0, dtype=np.int64), np.flatnonzero(st.free)
    pinned = [0, 1]
    if R.shape[1] == 3:
        r = sample.positions - sample.positions[0]
        far = int(np.argmax(np.hypot(r[:, 0], r[:, 1])))
        rot = np.array([-r[far, 1], r[far, 0]])
        pinned.append(2 * far + int(np.argmax(np.abs(rot))))
    pinned = np.array(pinned)
    return pinned, np.setdiff1d(np.arange(sample.dim), pinned)


def _solve_static(D, f, R, pinned, keep, splu_options=SPLU_OPTIONS):
    """(u, c, residual vector) of D u + R c = f, R^T u = 0, by one sparse LU of the free block
    (``splu_options``: scipy's ``splu`` keywords; ``{}`` is scipy's default, the reference)."""
    A = D[keep][:, keep].tocsc()
    try:
        lu = spla.splu(A, **splu_options)
        X = lu.solve(np.column_stack([f[keep], R[keep]]))
    except RuntimeError as exc:
        raise SampleError(f"the static problem is singular ({exc}): the sample has zero modes beyond "
                          "the rigid ones (floppy), so no unique static state") from None
    u = np.zeros(D.shape[0])
    if not R.shape[1]:
        u[keep] = X[:, 0]
        return u, np.zeros(0), (D @ u - f)[keep]
    # D u + R c = f on the pinned rows too fixes the drift c (3x3 or 2x2)
    DPF = D[pinned][:, keep]
    coef = np.linalg.solve(R[pinned] - DPF @ X[:, 1:], f[pinned] - DPF @ X[:, 0])
    u[keep] = X[:, 0] - X[:, 1:] @ coef
    u -= R @ np.linalg.solve(R.T @ R, R.T @ u)  # no mean rigid motion (D R = 0)
    return u, coef, D @ u + R @ coef - f


def fit_strain(sample, u, *, bulk=0.25) -> xr.DataArray:
    r"""Displacement gradient :math:`G_{mn} = \partial_m u_n` by least squares on bulk particles.

    Fits :math:`\mathbf u_p = \mathbf w_{s(p)} + \mathbf r_p\cdot G` with one offset
    :math:`\mathbf w_s` per basis site (the sublattice relaxation of Cauchy–Born) over the
    particles whose fractional position along each open direction is within
    ``[bulk, 1 - bulk]`` of the sample's extent (all particles along periodic directions).

    Returns
    -------
    xarray.DataArray, shape (2, 2), dims ("m", "n")
        ``conventions`` item 6 index order: ``G.sel(m="y", n="x")`` is :math:`\partial_y u_x`.
        attrs: ``n_fit`` particles, ``rms_residual``.
    """
    u = check_displacement(sample, u, "u")
    if not (isinstance(bulk, (int, float)) and 0 <= bulk < 0.5):
        raise ValueError(f"bulk must be in [0, 0.5), got {bulk!r}")
    frac = sample.positions @ np.linalg.inv(sample.box)
    sel = np.ones(sample.n_particles, dtype=bool)
    for j in range(2):
        if not sample.periodic[j]:
            lo, hi = frac[:, j].min(), frac[:, j].max()
            s = (frac[:, j] - lo) / (hi - lo)
            sel &= (s >= bulk - 1e-12) & (s <= 1 - bulk + 1e-12)
    ns = sample.lattice.n_sites
    X = np.zeros((int(sel.sum()), ns + 2))
    X[np.arange(len(X)), sample.basis[sel]] = 1.0
    r = sample.positions[sel]
    X[:, ns:] = r - r.mean(axis=0)
    if len(X) < ns + 3:
        raise SampleError(f"only {len(X)} particles in the bulk region: too few to fit a strain")
    beta, *_ = np.linalg.lstsq(X, u[sel], rcond=None)
    G = beta[ns:]  # rows m (gradient direction), columns n (component)
    rms = float(np.sqrt(np.mean((X @ beta - u[sel]) ** 2)))
    return xr.DataArray(G, dims=("m", "n"), coords={"m": ["x", "y"], "n": ["x", "y"]},
                        attrs={"definition": "G_mn = d u_n / d x_m", "n_fit": int(len(X)), "rms_residual": rms,
                               "conventions": conventions.CONVENTIONS_VERSION})



def uniaxial_load(sample, stress) -> np.ndarray:
    r"""Forces (N, 2) for a uniaxial stress :math:`\sigma_{yy} = p` through the top and bottom rows.

    The traction on a boundary of outward normal :math:`\hat n` is :math:`n_i\sigma_{ij}`
    (``conventions`` item 6), so the top row gets :math:`+p\,W` in y in total and the
    bottom row :math:`-p\,W`, shared equally, with :math:`W = |\mathbf L_1|` the width.
    :math:`p < 0` compresses.
    """
    p = float(stress)
    if not math.isfinite(p):
        raise ValueError(f"stress must be finite, got {stress!r}")
    top, bottom = edge_sites(sample, "top"), edge_sites(sample, "bottom")
    W = float(np.linalg.norm(sample.box[0]))
    f = np.zeros((sample.n_particles, 2))
    f[top, 1] = p * W / len(top)
    f[bottom, 1] = -p * W / len(bottom)
    return f
