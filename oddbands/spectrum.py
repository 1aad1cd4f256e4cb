r"""Complex spectra of D(q) as xarray objects.

For a Bloch wave :math:`\gamma\dot{\mathbf u} = -D(\mathbf q)\mathbf u`, each eigenvalue
:math:`\lambda` of :math:`D` is a mode :math:`\propto e^{-\lambda t/\gamma}`,
:math:`\omega = -i\lambda/\gamma` (``conventions`` item 4). D is non-Hermitian: eigenpairs
come from the general solver ``numpy.linalg.eig`` (real arithmetic where D(q) is real),
never from ``eigh``, and are sorted and gauge-fixed by ``conventions`` item 5.
"""
from __future__ import annotations

import json
import os
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

import numpy as np
import xarray as xr

from . import conventions
from .bz import bz_grid, bz_path
from .lattice import Lattice
from .numeric import (as_wavevectors, check_parameters, numeric_dynamical_matrix,
                      numeric_translation_basis_matrix)
from .symbolic import translation_basis

__all__ = ["spectrum", "bands", "stability", "eig_sorted"]

#: Matrices per batched eigen-solve: bounds temporary memory (~30 MB for 6x6).
CHUNK = 1 << 14
#: Threads for independent chunks of the general solver.
THREADS = os.cpu_count() or 1


def _finish(lam, V=None):
    """Sort (and gauge-fix, and add left vectors to) raw eigenpairs, conventions item 5."""
    order = conventions.sort_order(lam)
    lam = np.take_along_axis(lam, order, axis=-1).astype(complex)
    if V is None:
        return lam
    V = conventions.fix_gauge(np.take_along_axis(V, order[..., None, :], axis=-1))
    try:
        Vinv = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        # Exactly defective (an exceptional point to machine precision): no biorthogonal
        # basis exists; the pseudo-inverse keeps the result finite and flags itself by
        # its huge norm.
        Vinv = np.linalg.pinv(V)
    W = np.conj(np.swapaxes(Vinv, -1, -2))
    return lam, V, W


def _eig_raw(D, vectors):
    D = np.asarray(D)
    if np.iscomplexobj(D) and not np.any(D.imag):
        D = D.real  # real arithmetic returns exact conjugate pairs
    if vectors:
        lam, V = np.linalg.eig(D)
        return lam.astype(complex), V.astype(complex)
    return np.linalg.eigvals(D).astype(complex), None


def eig_sorted(D, vectors=False):
    """Eigenvalues (and right/left eigenvectors) of a stack of matrices, in band order.

    Parameters
    ----------
    D : numpy.ndarray, shape (..., m, m)
    vectors : bool

    Returns
    -------
    lam : numpy.ndarray, complex, shape (..., m)
    right, left : numpy.ndarray, complex, shape (..., m, m), only if ``vectors``
        Columns ``right[..., :, n]`` and ``left[..., :, n]`` with
        ``left[..., :, n].conj() @ right[..., :, m] = δ_nm``.
    """
    lam, V = _eig_raw(D, vectors)
    return _finish(lam, V)


#: Refine the two acoustic eigenvalues when both are below this fraction of max |λ|:
#: there a general eigensolver's absolute error ε‖D‖ is no longer small relative to them.
ACOUSTIC_RTOL = 1e-3


def _eig2(M):
    """Eigenvalues of a stack of 2x2 matrices, each root without cancellation."""
    a, b, c, d = M[..., 0, 0], M[..., 0, 1], M[..., 1, 0], M[..., 1, 1]
    half = 0.5 * (a + d)
    root = np.sqrt(0.25 * (a - d) ** 2 + b * c)  # = sqrt(tr²/4 - det) without its cancellation
    root = np.where((np.conj(half) * root).real >= 0, root, -root)
    big = half + root
    det = a * d - b * c
    small = np.divide(det, big, out=np.zeros_like(big), where=big != 0)
    return np.stack([big, small], axis=-1)


def _null2(M, mu):
    """A null vector of the 2x2 matrices ``M - mu`` (the larger-norm of two candidates)."""
    a, b, c, d = M[..., 0, 0] - mu, M[..., 0, 1], M[..., 1, 0], M[..., 1, 1] - mu
    v1 = np.stack([b, -a], axis=-1)
    v2 = np.stack([-d, c], axis=-1)
    pick = (np.linalg.norm(v1, axis=-1) >= np.linalg.norm(v2, axis=-1))[..., None]
    v = np.where(pick, v1, v2)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 0, v / np.where(n > 0, n, 1), np.array([1.0, 0.0]))


@lru_cache(maxsize=None)
def _extra_zero_modes(lattice):
    """Number of zero modes of D(q=0) beyond the two translations (e.g. 1 for kagome).

    These are the displacements that stretch no bond, the kernel of the compatibility
    matrix; they do not depend on k or k^o. With any, the slow subspace near Γ is larger
    than the translations and the acoustic refinement does not apply.
    """
    rows = []
    for bond in lattice.bonds:
        d = np.array([float(c) for c in lattice.bond_vector(bond)])
        row = np.zeros(lattice.dim)
        a, b = lattice.site_index(bond.tail), lattice.site_index(bond.head)
        row[2 * b:2 * b + 2] += d / np.linalg.norm(d)
        row[2 * a:2 * a + 2] -= d / np.linalg.norm(d)
        rows.append(row)
    sv = np.linalg.svd(np.array(rows), compute_uv=False)
    rank = int(np.sum(sv > 1e-9 * sv.max()))
    return lattice.dim - rank - 2


def _refine_acoustic(lattice, q, params, lam, V, gauge):
    r"""Recompute the two acoustic eigenpairs near Γ from the stable translation basis.

    In the basis of :func:`oddbands.symbolic.translation_basis_matrix`,
    :math:`D' = \begin{pmatrix}T & C\\ R & O\end{pmatrix}` with :math:`T = O(q^2)`,
    :math:`C, R = O(q)` entry by entry. An acoustic eigenvalue solves the 2x2 problem
    :math:`\lambda \in \mathrm{spec}\,[T - C(O-\lambda)^{-1}R]`, iterated to a fixed point
    per branch; the contraction factor is :math:`O(|\lambda|/\mathrm{gap})`. Modifies
    ``lam`` (N, m) and ``V`` (N, m, m) in place; returns the mask of refined points.
    """
    n = lattice.n_sites
    mag = np.abs(lam)
    scale = mag.max(axis=-1)
    idx = np.argsort(mag, axis=-1)[:, :2]
    sel = np.take_along_axis(mag, idx, axis=-1).max(axis=-1) <= ACOUSTIC_RTOL * scale
    if n == 1 or not sel.any() or _extra_zero_modes(lattice):
        return np.zeros_like(sel)
    f = numeric_translation_basis_matrix(lattice)
    Dp = f(q[sel], **{k: np.broadcast_to(v, sel.shape)[sel] for k, v in params.items()})
    T, C, R, O = Dp[:, :2, :2], Dp[:, :2, 2:], Dp[:, 2:, :2], Dp[:, 2:, 2:]
    eye = np.eye(2 * n - 2)

    def schur(mu):
        return T - C @ np.linalg.solve(O - mu[:, None, None] * eye, R)

    mu = _eig2(schur(np.zeros(len(T), dtype=complex)))
    ok = np.ones(len(T), dtype=bool)
    for b in range(2):
        m = mu[:, b].copy()
        for _ in range(60):
            ev = _eig2(schur(m))
            new = np.take_along_axis(ev, np.argmin(np.abs(ev - m[:, None]), axis=-1)[:, None], -1)[:, 0]
            done = np.abs(new - m) <= 4 * np.finfo(float).eps * np.abs(new)
            m = new
            if done.all():
                break
        ok &= done
        mu[:, b] = m
    rows = np.flatnonzero(sel)[ok]
    lam[rows[:, None], idx[rows]] = mu[ok]
    if V is not None:
        U = np.kron(np.array(translation_basis(n).evalf(), dtype=float), np.eye(2))
        tau = lattice.float_positions()
        first = None
        for b in range(2):
            mb = mu[ok, b]
            Mb = schur(mu[:, b])[ok]
            s2 = _null2(Mb, mb)
            if b == 1:
                # a degenerate pair with a diagonalisable block (Γ itself: S = 0) gives the same
                # null vector twice; the second branch then takes the orthogonal polarisation
                same = np.abs(np.einsum("ni,ni->n", first.conj(), s2)) > 1 - 1e-12
                s2[same] = np.stack([-first[same, 1].conj(), first[same, 0].conj()], axis=-1)
            first = s2
            rest = -np.linalg.solve(O[ok] - mb[:, None, None] * eye, R[ok] @ s2[..., None])[..., 0]
            v = np.concatenate([s2, rest], axis=-1) @ U.T  # back to site order, site gauge
            if gauge == "cell":
                phase = conventions.bloch_phase(q[rows][:, None, :], tau[None, :, :])
                v = v * np.repeat(phase, 2, axis=-1)
            V[rows, :, idx[rows, b]] = v
    refined = np.zeros_like(sel)
    refined[rows] = True
    return refined


def _q_dataarray(q):
    """Wavevectors as a DataArray with a trailing 'xy' dim and named q dims."""
    if isinstance(q, xr.DataArray):
        if "xy" not in q.dims or q.sizes["xy"] != 2:
            raise ValueError(f"a wavevector DataArray needs a dim 'xy' of length 2; has dims {q.dims}")
        q = q.transpose(..., "xy")
        as_wavevectors(q.values)
        return q
    arr = as_wavevectors(q)
    lead = arr.shape[:-1]
    dims = () if not lead else ("q",) if len(lead) == 1 else tuple(f"q{i + 1}" for i in range(len(lead)))
    return xr.DataArray(arr, dims=dims + ("xy",), coords={"xy": ["x", "y"]})


def _parameter_dataarrays(lattice, params, qdims):
    check_parameters(lattice, {k: (v.values if isinstance(v, xr.DataArray) else v) for k, v in params.items()})
    out = {}
    for name, v in params.items():
        if isinstance(v, xr.DataArray):
            da = v.astype(float)
        else:
            arr = np.asarray(v, dtype=float)
            if arr.ndim == 0:
                da = xr.DataArray(arr)
            elif arr.ndim == 1:
                da = xr.DataArray(arr, dims=(name,), coords={name: arr})
            else:
                raise ValueError(
                    f"parameter {name}: give a scalar, a 1-D array (a swept dim named {name!r}) "
                    f"or an xarray.DataArray, not an array of shape {arr.shape}"
                )
        clash = set(da.dims) & set(qdims)
        if clash:
            raise ValueError(f"parameter {name} uses dims {sorted(clash)} that the wavevectors use")
        out[name] = da
    return out


def spectrum(lattice: Lattice, q, *, vectors=False, gamma=1.0, gauge=conventions.DEFAULT_GAUGE,
             accurate_gamma=True, omega=True, fast=True, **params):
    r"""Eigenvalues of D(q) (optionally eigenvectors) at any set of wavevectors.

    Parameters
    ----------
    lattice : Lattice
    q : array_like (..., 2) or xarray.DataArray with a dim ``xy``
        Cartesian wavevectors. A plain array of shape (N, 2) gives a dim ``q``; (N1, N2, 2)
        dims ``q1, q2``; a DataArray (e.g. from :func:`bz_path`, :func:`bz_grid`) keeps
        its dims and coords.
    vectors : bool
        Also return right and biorthonormal left eigenvectors.
    gamma : float
        Drag coefficient γ, only used for ``omega``.
    gauge : {"cell", "site"}
        Bloch gauge of the eigenvectors (eigenvalues do not depend on it).
    omega : bool
        Include ``omega`` (a second array as large as ``eigenvalue``; drop it for huge sweeps).
    fast : bool
        Use the fast paths of :mod:`oddbands.fast` (closed-form 2x2 eigenvalues; the real
        form of inversion-symmetric lattices, solved on all cores). ``False`` runs the
        general solver on D(q) itself (the reference the fast paths are tested against).
    accurate_gamma : bool
        Near Γ, where the two acoustic eigenvalues fall below ``ACOUSTIC_RTOL`` of the
        largest, recompute them from the stable translation-basis matrix
        (:func:`_refine_acoustic`), so that λ/|q|² keeps full relative accuracy down to
        |q| ~ 1e-8 and below for multi-site lattices too. A general eigensolver alone has
        absolute error ε‖D‖ there: at |q| = 1e-8 it returns noise, even spurious
        instabilities. Single-site lattices need nothing: their D(q) is itself stable.
    **params : float, 1-D array or xarray.DataArray
        One value per parameter of the lattice. A 1-D array sweeps a dim named after the
        parameter; DataArrays bring their own dims. All broadcast against ``q``.

    Returns
    -------
    xarray.Dataset
        ``eigenvalue`` λ (..., band) and ``omega`` = -iλ/γ; with ``vectors``, ``right`` and
        ``left`` (..., component, band). Dims: parameter dims, then q dims, then matrix
        dims. Coords ``qx``, ``qy`` and every parameter. attrs record the lattice,
        parameters, gauge, γ and the conventions version.

    Examples
    --------
    >>> import oddbands as ob
    >>> ds = ob.spectrum(ob.triangular(), [[0.1, 0.0]], k=1.0, ko=[0.0, 0.5])
    >>> ds.eigenvalue.dims
    ('ko', 'q', 'band')
    """
    if not np.isfinite(gamma) or gamma <= 0:
        raise ValueError(f"gamma must be a positive finite number, got {gamma!r}")
    qda = _q_dataarray(q)
    qdims = tuple(d for d in qda.dims if d != "xy")
    pdas = _parameter_dataarrays(lattice, params, qdims)
    qx_da, qy_da = qda.sel(xy="x", drop=True), qda.sel(xy="y", drop=True)
    names = list(pdas)
    *pb, qxb, qyb = xr.broadcast(*(pdas[n] for n in names), qx_da, qy_da)
    dims = qxb.dims
    shape = qxb.shape
    m = lattice.dim
    if all(pdas[n].ndim == 0 for n in names):
        flat_q = qda.values.reshape(-1, 2)  # a view: huge sweeps must not copy their wavevectors
    else:
        flat_q = np.stack([qxb.values.ravel(), qyb.values.ravel()], axis=-1)
    N = flat_q.shape[0]
    # scalars as stride-0 views: no parameter array as long as the sweep is built
    flat_p = {n: (b.values.ravel() if pdas[n].ndim else np.broadcast_to(pdas[n].values, (N,)))
              for n, b in zip(names, pb)}
    om = None
    if fast and m == 2 and not vectors:
        from . import fast as _fast

        # one compiled pass writes λ and ω; scalar constants are read in place, not copied
        p2 = {n: (pdas[n].values if pdas[n].ndim == 0 else flat_p[n]) for n in names}
        res = _fast.eigenvalues_2x2(lattice, flat_q, p2, gamma=gamma if omega else None)
        lam, om = res if omega else (res, None)
    elif vectors:
        lam, right, left = _solve(lattice, flat_q, flat_p, True, gauge, accurate_gamma, fast)
    else:
        lam = _solve(lattice, flat_q, flat_p, False, gauge, accurate_gamma, fast)
    coords = {n: c for n, c in qxb.coords.items()}
    coords["qx"] = (dims, qxb.values)
    coords["qy"] = (dims, qyb.values)
    for n in names:
        if pdas[n].ndim == 0:
            coords[n] = float(pdas[n])
    coords["band"] = np.arange(m)
    data = {
        "eigenvalue": (dims + ("band",), lam.reshape(shape + (m,)),
                       {"long_name": "eigenvalue λ of D(q)", "definition": "D u = λ u; u ∝ exp(-λ t/γ)"}),
    }
    if omega:
        if om is None:
            # ω = -iλ/γ (conventions.omega_from_eigenvalue) component by component, written in
            # place: (Im λ/γ, -Re λ/γ) with no full-size temporaries (a 1e7 sweep's peak)
            om = np.empty_like(lam)
            np.divide(lam.imag, gamma, out=om.real)
            np.divide(lam.real, -gamma, out=om.imag)
        data["omega"] = (dims + ("band",), om.reshape(shape + (m,)),
                         {"long_name": "complex frequency ω", "definition": "ω = -i λ / γ"})
    if vectors:
        comp = dims + ("component", "band")
        data["right"] = (comp, right.reshape(shape + (m, m)), {"long_name": "right eigenvectors (columns)"})
        data["left"] = (comp, left.reshape(shape + (m, m)),
                        {"long_name": "left eigenvectors (columns), left^H right = 1"})
        coords["component"] = np.arange(m)
        coords["site"] = ("component", [s.name for s in lattice.sites for _ in range(2)])
        coords["axis"] = ("component", ["x", "y"] * lattice.n_sites)
    scalars = {n: float(pdas[n]) for n in names if pdas[n].ndim == 0}
    attrs = {
        "lattice": lattice.name,
        "parameters": json.dumps(scalars),
        "swept": " ".join(n for n in names if pdas[n].ndim > 0),
        "gauge": gauge,
        "gamma": float(gamma),
        "conventions": conventions.CONVENTIONS_VERSION,
        "band_order": "ascending Re λ, ties by Im λ",
    }
    attrs.update({k: v for k, v in qda.attrs.items()})
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _solve(lattice, flat_q, flat_p, vectors, gauge, accurate_gamma, use_fast):
    """Eigenpairs at flattened points: fast paths where they apply, else the general solver."""
    from . import fast

    N, m = flat_q.shape[0], lattice.dim
    if use_fast and m == 2 and not vectors:
        return fast.eigenvalues_2x2(lattice, flat_q, flat_p)
    real = use_fast and m > 2 and fast.inversion_permutation(lattice) is not None
    f = numeric_dynamical_matrix(lattice, gauge)
    lam = np.empty((N, m), dtype=complex)
    if vectors:
        right = np.empty((N, m, m), dtype=complex)
        left = np.empty((N, m, m), dtype=complex)

    def chunk(start):
        sl = slice(start, start + CHUNK)
        pchunk = {n: v[sl] for n, v in flat_p.items()}
        if real:
            raw, V = _eig_raw(fast.real_matrices(lattice, flat_q[sl], pchunk), vectors)
            if V is not None:
                V = fast.numeric_real_form(lattice)[1] @ V  # site gauge
                if gauge == "cell":
                    ph = conventions.bloch_phase(flat_q[sl][:, None, :], lattice.float_positions()[None])
                    V = np.repeat(ph, 2, axis=-1)[..., None] * V
        else:
            raw, V = _eig_raw(f(flat_q[sl], **pchunk), vectors)
        if accurate_gamma:
            _refine_acoustic(lattice, flat_q[sl], pchunk, raw, V, gauge)
        if vectors:
            lam[sl], right[sl], left[sl] = _finish(raw, V)
        else:
            lam[sl] = _finish(raw)

    starts = range(0, N, CHUNK)
    if len(starts) > 1 and THREADS > 1:
        # LAPACK releases the GIL: independent chunks run on all cores
        with ThreadPoolExecutor(THREADS) as pool:
            list(pool.map(chunk, starts))
    else:
        for start in starts:
            chunk(start)
    return (lam, right, left) if vectors else lam


def bands(lattice: Lattice, path="GMKG", n=200, *, connect=False, **kwargs):
    """:func:`spectrum` along a labelled Brillouin-zone path (:func:`bz_path`).

    The result carries the path coordinate ``s`` and attrs ``ticks``, ``tick_labels``.
    With ``connect=True`` bands follow their eigenvectors along the path instead of the
    sort order (:func:`oddbands.connection.connect`, which documents the rule at
    exceptional points and crossings); eigenvectors are computed for that and kept only if
    ``vectors=True``. Swept parameters are connected one value at a time.

    Examples
    --------
    >>> import oddbands as ob
    >>> b = ob.bands(ob.triangular(), "GMKG", 50, k=1.0, ko=0.5)
    >>> b.attrs["tick_labels"]
    'G M K G'
    """
    if not connect:
        return spectrum(lattice, bz_path(lattice, path, n), **kwargs)
    from .connection import connect as _connect

    keep = kwargs.pop("vectors", False)
    ds = spectrum(lattice, bz_path(lattice, path, n), vectors=True, **kwargs)
    swept = [d for d in ds.eigenvalue.dims if d not in ("q", "band")]
    if swept:
        stacked = ds.stack(_sweep=swept)
        parts = [_connect(stacked.isel(_sweep=i).drop_vars(["_sweep", *swept], errors="ignore"))
                 for i in range(stacked.sizes["_sweep"])]
        ds = xr.concat(parts, dim="_sweep").assign_coords(_sweep=stacked._sweep).unstack("_sweep")
        ds = ds.transpose(*swept, "q", ...)
    else:
        ds = _connect(ds)
    if not keep:
        ds = ds.drop_vars(["right", "left", "component", "site", "axis"], errors="ignore")
    return ds


def stability(lattice: Lattice, n=48, *, refine=True, rtol=1e-10, **params):
    r"""Least-stable mode over the Brillouin zone: :math:`\min_{\mathbf q,\,n}\mathrm{Re}\,\lambda_n`.

    Scans an ``n`` x ``n`` zone grid, then (``refine``) minimises the smallest Re λ over q
    from the best grid point (Nelder–Mead). A lattice is linearly stable when this minimum
    is ``>= -rtol * max|λ|``: the translation modes at Γ are zero up to round-off. Even with
    every k > 0 an odd lattice can be unstable when k^o is large.

    Parameters
    ----------
    lattice : Lattice
    n : int
        Grid resolution.
    **params : float
        Scalar parameter values (sweep by calling repeatedly, or use :func:`spectrum`).

    Returns
    -------
    xarray.Dataset
        Scalars ``min_re`` (the minimum Re λ), ``qx``, ``qy`` (where), ``band`` (which),
        ``max_abs`` (the scale), and ``stable`` (bool).
    """
    values = check_parameters(lattice, params)
    for p, v in values.items():
        if v.ndim:
            raise ValueError(f"stability takes scalar parameters; {p} has shape {v.shape}")
    grid = bz_grid(lattice, n)
    ds = spectrum(lattice, grid, **params)
    re = ds.eigenvalue.real
    scale = float(np.abs(ds.eigenvalue).max())
    # exclude Γ, where the translations sit at λ = 0 exactly
    at_gamma = (np.hypot(ds.qx, ds.qy) == 0)
    re_min = np.where(at_gamma.values, np.inf, re.isel(band=0).values)
    idx = np.unravel_index(int(np.argmin(re_min)), re_min.shape)
    best_q = np.array([float(ds.qx.values[idx]), float(ds.qy.values[idx])])
    best = float(re_min[idx])
    f = numeric_dynamical_matrix(lattice)
    if refine:
        from scipy import optimize  # here, not at import: scipy.optimize costs ~0.5 s to load

        def objective(qv):
            return float(eig_sorted(f(qv, **params))[0].real)

        res = optimize.minimize(objective, best_q, method="Nelder-Mead",
                                options={"xatol": 1e-10, "fatol": 1e-14 * max(scale, 1.0)})
        if res.fun < best and np.hypot(*res.x) > 0:
            best, best_q = float(res.fun), res.x
    lam = eig_sorted(f(best_q, **params))
    band = int(np.argmin(lam.real))
    return xr.Dataset(
        {
            "min_re": best,
            "qx": float(best_q[0]),
            "qy": float(best_q[1]),
            "band": band,
            "max_abs": scale,
            "stable": bool(best >= -rtol * scale),
        },
        attrs={"lattice": lattice.name, "parameters": json.dumps({p: float(v) for p, v in values.items()}),
               "grid": n, "conventions": conventions.CONVENTIONS_VERSION},
    )
