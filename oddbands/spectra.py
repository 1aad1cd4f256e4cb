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

import numpy as np
import xarray as xr

from . import conventions
from .bz import bz_grid, bz_path
from .lattice import Lattice
from .numeric import as_wavevectors, check_parameters, numeric_dynamical_matrix
from ._scale import scale_free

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


def _refine_acoustic(lattice, q, params, lam, V, gauge):
    r"""Recompute the slow eigenpairs near Γ: every mode of the kernel of D(0) (the two
    translations and any floppy mode, e.g. kagome's twist), from the stable slow-subspace
    blocks of :func:`oddbands.accuracy.refine_slow` (its docstring has the derivation).
    Modifies ``lam`` (N, m) and ``V`` (N, m, m) in place; returns the mask of refined points.
    Points that cannot be refined keep the plain solver's values, and their ``error_bound``
    says how accurate those are.
    """
    if lattice.n_sites == 1:
        return np.zeros(q.shape[0], dtype=bool)  # one site: D(q) itself is stable
    from .accuracy import refine_slow

    return refine_slow(lattice, q, params, lam, V, gauge)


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


@scale_free({"eigenvalue": 1, "omega": 1, "error_bound": 1})
def spectrum(lattice: Lattice, q, *, vectors=False, gamma=1.0, gauge=conventions.DEFAULT_GAUGE,
             accurate_gamma=True, omega=True, fast=True, error_bound=True, **params):
    r"""Eigenvalues of D(q) (optionally eigenvectors) at any set of wavevectors.

    Parameters
    ----------
    lattice : Lattice or Strip
        A :class:`~oddbands.strips.Strip` takes a 1-D ``q`` (``q_par`` along the strip) and
        returns :func:`oddbands.strips.strip_spectrum` (with edge weights).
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
        Near Γ, where the slow eigenvalues (one per mode of the kernel of D(0): the
        translations and any floppy mode) fall below ``oddbands.accuracy.SLOW_RTOL`` of the
        largest, recompute them from the stable slow-subspace blocks
        (:func:`_refine_acoustic`), so that λ/|q|² keeps full relative accuracy down to
        |q| ~ 1e-8 and below for multi-site lattices too (kagome's twist included). A general eigensolver alone has
        absolute error ε‖D‖ there: at |q| = 1e-8 it returns noise, even spurious
        instabilities. Single-site lattices need nothing: their D(q) is itself stable.
    error_bound : bool
        Include ``error_bound`` (default): a first-order a-posteriori estimate of
        \|λ_computed - λ_exact\| per eigenvalue (:mod:`oddbands.accuracy` documents it:
        the backward error times the eigenvalue condition number from left and right
        vectors, with the square-root regime at EPs and the slow-subspace bound near Γ).
        Turning it off saves its cost (``benchmarks/REPORT.md``) on huge sweeps.
    **params : float, 1-D array or xarray.DataArray
        One value per parameter of the lattice. A 1-D array sweeps a dim named after the
        parameter; DataArrays bring their own dims. All broadcast against ``q``.

    Returns
    -------
    xarray.Dataset
        ``eigenvalue`` λ (..., band), ``error_bound`` (..., band) and ``omega`` = -iλ/γ;
        with ``vectors``, ``right`` and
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
    from .strips import Strip, strip_spectrum
    if isinstance(lattice, Strip):  # a ribbon: 1-D q_par, edge weights (oddbands.strips)
        if gauge != "cell":
            # a strip's sites have no bulk positions to phase by across the width: only the
            # cell gauge along T is defined (strip_spectrum documents its vectors)
            raise ValueError(f"gauge={gauge!r} is not available for strips: their eigenvectors are in the "
                             "cell gauge along the strip (gauge='cell')")
        return strip_spectrum(lattice, q, vectors=vectors, gamma=gamma, omega=omega, fast=fast,
                              error_bound=error_bound, **params)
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
    if error_bound:
        data["error_bound"] = (dims + ("band",), _error_bound(lattice, flat_q, flat_p, lam).reshape(shape + (m,)),
                               {"long_name": "error estimate of λ", "definition": "oddbands.accuracy.error_bound"})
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


def _error_bound(lattice, flat_q, flat_p, lam):
    """Per-eigenvalue error estimate (N, m) of the computed ``lam``: kept apart from the
    solver so that any fast path is bounded the same way (:func:`oddbands.accuracy.error_bound`)."""
    from .accuracy import error_bound

    return error_bound(lattice, flat_q, flat_p, lam)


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
    from .strips import Strip, strip_bands
    if isinstance(lattice, Strip):  # path None: the strip's whole zone in q_par
        return strip_bands(lattice, None if path == "GMKG" else path, n, connect=connect, **kwargs)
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


@scale_free({"min_re": 1, "max_abs": 1, "error_bound": 1})
def stability(lattice: Lattice, n=48, *, refine=True, rtol=0.0, **params):
    r"""Least-stable mode over the Brillouin zone: :math:`\min_{\mathbf q,\,n}\mathrm{Re}\,\lambda_n`,
    with a verdict that knows its own error.

    Scans an ``n`` x ``n`` zone grid, then (``refine``) minimises the smallest Re λ over q
    from the best grid point (Nelder–Mead). Each eigenvalue carries its ``error_bound``
    b (:mod:`oddbands.accuracy`), and the verdict is

    * ``"unstable"`` when some mode has :math:`\mathrm{Re}\,\lambda < -b` (certainly
      growing),
    * ``"marginal"`` when none does but some mode away from Γ has
      :math:`\mathrm{Re}\,\lambda \le b` (neutral within the error: floppy families, purely
      odd springs with k = 0, whose exact Re λ is 0),
    * ``"stable"`` otherwise (the translations at Γ itself are always neutral and are not
      counted).

    Parameters
    ----------
    lattice : Lattice
    n : int
        Grid resolution.
    rtol : float
        An extra tolerance, as a fraction of max|λ|, added to every error bound (0: the
        bounds alone decide).
    **params : float
        Scalar parameter values (sweep by calling repeatedly, or use :func:`spectrum`).

    Returns
    -------
    xarray.Dataset
        Scalars ``min_re`` (the minimum Re λ off Γ), ``qx``, ``qy`` (where), ``band``
        (which), ``error_bound`` (of that eigenvalue), ``max_abs`` (the scale), ``verdict``,
        ``marginal`` and ``stable`` (True unless the verdict is "unstable": no mode grows).
    """
    values = check_parameters(lattice, params)
    for p, v in values.items():
        if v.ndim:
            raise ValueError(f"stability takes scalar parameters; {p} has shape {v.shape}")
    grid = bz_grid(lattice, n)
    ds = spectrum(lattice, grid, omega=False, **params)
    re = ds.eigenvalue.real.values
    scale = float(np.abs(ds.eigenvalue).max())
    bound = ds.error_bound.values + rtol * scale
    at_gamma = (np.hypot(ds.qx, ds.qy) == 0).values
    certified_grid = float(np.min(re + bound))  # < 0: some mode certainly grows
    neutral_grid = float(np.min(np.where(at_gamma[..., None], np.inf, re - bound)))
    re_min = np.where(at_gamma, np.inf, re[..., 0])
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
            best_q = res.x
    at = spectrum(lattice, best_q, omega=False, **params)
    lam, b = at.eigenvalue.values, at.error_bound.values + rtol * scale
    band = int(np.argmin(lam.real))
    if float(lam.real[band]) > best:  # the grid point stays the least stable one found
        best_q = np.array([float(ds.qx.values[idx]), float(ds.qy.values[idx])])
        lam, b = ds.eigenvalue.values[idx], bound[idx]
        band = int(np.argmin(lam.real))
    best = float(lam.real[band])  # reported from the bounded spectrum, not the plain search
    certified = min(certified_grid, float(np.min(lam.real + b)))
    neutral = min(neutral_grid, float(np.min(lam.real - b)))
    verdict = "unstable" if certified < 0 else ("marginal" if neutral <= 0 else "stable")
    return xr.Dataset(
        {
            "min_re": best,
            "qx": float(best_q[0]),
            "qy": float(best_q[1]),
            "band": band,
            "error_bound": float(b[band]),
            "max_abs": scale,
            "verdict": verdict,
            "marginal": verdict == "marginal",
            "stable": verdict != "unstable",
        },
        attrs={"lattice": lattice.name, "parameters": json.dumps({p: float(v) for p, v in values.items()}),
               "grid": n, "conventions": conventions.CONVENTIONS_VERSION},
    )
