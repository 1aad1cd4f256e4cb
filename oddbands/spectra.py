r"""Complex spectra of D(q) as xarray objects.

For a Bloch wave :math:`\gamma\dot{\mathbf u} = -D(\mathbf q)\mathbf u`, each eigenvalue
:math:`\lambda` of :math:`D` is a mode :math:`\propto e^{-\lambda t/\gamma}`,
:math:`\omega = -i\lambda/\gamma` (``conventions`` item 4). D is non-Hermitian: eigenpairs
come from the general solver (real arithmetic where D(q) is real), never from ``eigh``,
and are sorted and gauge-fixed by ``conventions`` item 5.

Layers of :func:`spectrum`: inputs validated and flattened once (:func:`oddbands._layout.grid`),
raw arrays computed by the lattice's :class:`~oddbands.evaluator.BlochEvaluator`
(:func:`_compute`; :func:`eigenvalues` is that inner path for callers that validated
already), then one Dataset built around them (:func:`oddbands._layout.dataset`).
"""
from __future__ import annotations

import functools
import os

import numpy as np
import xarray as xr

from . import conventions
from . import fast as _fast  # (``fast`` is also a keyword of spectrum)
from .lattice import Lattice
from . import _layout
from ._cache import cached_by_identity
from .conventions import omega_into
from ._sweep2x2 import sweep_2x2
from ._eigsort import _eig_raw, _finish, eig_sorted  # noqa: F401 (spectra._finish, spectra.eig_sorted)
from .evaluator.bloch import evaluator
from ._scale import scale_free

__all__ = ["spectrum", "bands", "stability", "eig_sorted", "eigenvalues"]


def __getattr__(name):  # stability (_least_stable, bz) loads on first use: a first spectrum needs neither
    if name != "stability":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from ._least_stable import stability
    return globals().setdefault("stability", stability)


#: Matrices per batched eigen-solve: bounds temporary memory (~30 MB for 6x6).
CHUNK = 1 << 14
#: Threads for independent chunks of the general solver.
THREADS = os.cpu_count() or 1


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


#: Results with more entries than this get ``omega`` computed on first access (a 1e7-point
#: 4-band sweep would otherwise hold a second 640 MB array that most callers never read).
LAZY_OMEGA = 1 << 22

#: attrs note of a lazily computed ω
_LAZY_NOTE = "from eigenvalue on first access; eigenvalue is read-only so the two cannot differ"

_ATTRS = {
    "eigenvalue": {"long_name": "eigenvalue λ of D(q)", "definition": "D u = λ u; u ∝ exp(-λ t/γ)"},
    "error_bound": {"long_name": "error estimate of λ", "definition": "oddbands.accuracy.error_bound"},
    "omega": {"long_name": "complex frequency ω", "definition": "ω = -i λ / γ"},
    "right": {"long_name": "right eigenvectors (columns)"},
    "left": {"long_name": "left eigenvectors (columns), left^H right = 1"},
}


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
        its dims and coords. The result keeps its own copy of the wavevectors (coords
        ``qx``, ``qy``), so reusing the array later does not change it; a read-only array
        (``q.setflags(write=False)``) is used in place, which saves that copy (16 bytes
        per point) in huge sweeps.
    vectors : bool
        Also return right and biorthonormal left eigenvectors. The eigenvalues are the
        same numbers (bit for bit) as without vectors.
    gamma : float
        Drag coefficient γ, only used for ``omega``.
    gauge : {"cell", "site"}
        Bloch gauge of the eigenvectors (eigenvalues do not depend on it).
    omega : bool
        Include ``omega``. For results of more than ``LAZY_OMEGA`` entries (n x n
        lattices) it is computed from ``eigenvalue`` on first access, not stored upfront;
        the ``eigenvalue`` array of such a result is then read-only (so ω cannot disagree
        with it; ``ds.copy(deep=True)`` to modify), and ``omega.attrs["computed"]`` says so.
    fast : bool
        Use the fast routes of the lattice's :class:`~oddbands.evaluator.BlochEvaluator`
        (closed-form 2x2 eigenvalues, error bounds and ω in one compiled pass; the real
        form of inversion-symmetric lattices, solved on all cores). ``False`` runs the
        general solver on D(q) itself (the reference the fast paths are tested against).
    accurate_gamma : bool
        Near Γ, where the slow eigenvalues (one per mode of the kernel of D(0): the
        translations and any floppy mode) fall below ``oddbands.accuracy.SLOW_RTOL`` of the
        largest, recompute them from the stable slow-subspace blocks
        (:func:`oddbands.accuracy.refine_slow`), so that λ/|q|² keeps full relative
        accuracy down to |q| ~ 1e-8 and below for multi-site lattices too (kagome's twist
        included). A general eigensolver alone has absolute error ε‖D‖ there: at
        |q| = 1e-8 it returns noise, even spurious instabilities. Single-site lattices
        need nothing: their D(q) is itself stable.
    error_bound : bool
        Include ``error_bound`` (default): a first-order a-posteriori estimate of
        \|λ_computed - λ_exact\| per eigenvalue (:mod:`oddbands.accuracy` documents it:
        the backward error times the eigenvalue condition number from left and right
        vectors, with the square-root regime at EPs and the slow-subspace bound near Γ).
    **params : float, 1-D array or xarray.DataArray
        One value per parameter of the lattice. A 1-D array sweeps a dim named after the
        parameter; DataArrays bring their own dims. All broadcast against ``q``.

    Returns
    -------
    xarray.Dataset
        ``eigenvalue`` λ (..., band), ``error_bound`` (..., band) and ``omega`` = -iλ/γ;
        with ``vectors``, ``right`` and ``left`` (..., component, band). Dims: parameter
        dims, then q dims, then matrix dims. Coords ``qx``, ``qy`` and every parameter.
        attrs record the lattice, parameters, gauge, γ and the conventions version.

    Examples
    --------
    >>> import oddbands as ob
    >>> ds = ob.spectrum(ob.triangular(), [[0.1, 0.0]], k=1.0, ko=[0.0, 0.5])
    >>> ds.eigenvalue.dims
    ('ko', 'q', 'band')
    """
    if not isinstance(lattice, Lattice):  # the strips import only for what is not a Lattice
        from .strips import Strip, strip_spectrum
        if isinstance(lattice, Strip):  # a ribbon: 1-D q_par, edge weights (oddbands.strips)
            if gauge != "cell":
                # a strip's sites have no bulk positions to phase by across the width: only the
                # cell gauge along T is defined (strip_spectrum documents its vectors)
                raise ValueError(f"gauge={gauge!r} is not available for strips: their eigenvectors are in the "
                                 "cell gauge along the strip (gauge='cell')")
            return strip_spectrum(lattice, q, vectors=vectors, gamma=gamma, omega=omega, fast=fast,
                                  error_bound=error_bound, **params)
    # a positive finite float in one comparison (np.isfinite of a Python float costs ~1 µs)
    if not (type(gamma) is float and 0 < gamma < np.inf) and (not np.isfinite(gamma) or gamma <= 0):
        raise ValueError(f"gamma must be a positive finite number, got {gamma!r}")
    # a large plain sweep of a one-site lattice: q checked and copied inside the compiled pass
    swept = sweep_2x2(lattice, q, params, gamma, omega, error_bound) if fast and not vectors else None
    if swept is not None:
        return _assemble(lattice, *swept, gauge, gamma)
    g = _layout.grid(lattice, q, params)
    raw = _compute(lattice, g, vectors=vectors, gamma=gamma, gauge=gauge, accurate_gamma=accurate_gamma,
                   omega=omega, use_fast=fast, bound=error_bound)
    return _assemble(lattice, g, raw, gauge, gamma)


def _compute(lattice, g, *, vectors, gamma, gauge, accurate_gamma, omega, use_fast, bound):
    """Raw result arrays ``{name: (N, ...) array}`` at the flat points of grid ``g``.

    Eigenvalues come from one route whether or not vectors are asked for: the closed form
    for one-site lattices (``use_fast``), else the values-only solve; with ``vectors`` the
    eigenvector solve's columns are matched to those eigenvalues.
    """
    m = _route(lattice)[0]
    out = {}
    if use_fast and m == 2:
        # one compiled pass writes λ, ω and the bound; scalar constants are read in place
        p2 = {n: (np.float64(g.scalars[n]) if n in g.scalars else g.flat_p[n]) for n in lattice.parameters}
        lam, om, bnd = evaluator(lattice).eigenvalues_2x2(g.flat_q, p2, gamma=gamma if omega else None, bound=bound)
        out["eigenvalue"], out["error_bound"] = lam, bnd
        if omega:
            out["omega"] = om
    elif _fused(lattice, use_fast):
        # one compiled pass writes λ (sorted), ω and the plain bound; flagged points are redone.
        # ω of huge results is computed from λ on first access instead (see LAZY_OMEGA)
        eager = omega and g.flat_q.shape[0] * m <= LAZY_OMEGA
        lam, out["error_bound"], om = _fused_real(lattice, g.flat_q, g.flat_p, gauge, accurate_gamma, bound,
                                                  gamma if eager else None)
        out["eigenvalue"] = lam
        if omega:
            out["omega"] = om
    else:
        lam = out["eigenvalue"] = _solve(lattice, g.flat_q, g.flat_p, False, gauge, accurate_gamma, use_fast)
        if bound:
            from .accuracy import error_bound

            out["error_bound"] = error_bound(lattice, g.flat_q, g.flat_p, lam)
        if omega:
            out["omega"] = None  # from λ, at assembly (lazily for huge results)
    if vectors:
        lam_v, right, left = _solve(lattice, g.flat_q, g.flat_p, True, gauge, accurate_gamma, use_fast)
        out["right"], out["left"] = _match_columns(lam, lam_v, right, left)
    return {k: v for k, v in out.items() if v is not None or k == "omega"}


def _match_columns(lam, lam_v, right, left):
    """Reorder eigenvector columns so that column n belongs to ``lam[:, n]`` (the values-only
    route) rather than to ``lam_v[:, n]`` (the vector solve's own eigenvalues): the two agree
    to round-off, but near a tie of the band order they may be sorted differently."""
    d = np.abs(lam[:, :, None] - lam_v[:, None, :])
    perm = np.argmin(d, axis=-1)
    m = lam.shape[-1]
    ok = np.all(np.sort(perm, axis=-1) == np.arange(m), axis=-1) & np.any(perm != np.arange(m), axis=-1)
    if np.any(ok):
        idx = np.flatnonzero(ok)
        right[idx] = np.take_along_axis(right[idx], perm[idx][:, None, :], axis=-1)
        left[idx] = np.take_along_axis(left[idx], perm[idx][:, None, :], axis=-1)
    return right, left


def _assemble(lattice, g, raw, gauge, gamma):
    """The result Dataset from the raw arrays of :func:`_compute` (no re-validation)."""
    lam = raw["eigenvalue"]
    m = lam.shape[-1]
    data = {"eigenvalue": (("band",), lam, _ATTRS["eigenvalue"])}
    if "error_bound" in raw:
        data["error_bound"] = (("band",), raw["error_bound"], _ATTRS["error_bound"])
    if "omega" in raw:
        om, om_attrs = raw["omega"], _ATTRS["omega"]
        if om is None and lam.size > LAZY_OMEGA:
            # ω is computed from this very array on first access: it is made read-only, so
            # that writing the eigenvalues cannot make ω differ from the eager result (a
            # copy instead would cost the memory the lazy ω saves)
            lam.flags.writeable = False
            # a partial of a module function, not a lambda: the result stays picklable
            om = _layout.lazy(functools.partial(omega_into, gamma=gamma), [lam], complex, g.shape + (m,))
            om_attrs = {**om_attrs, "computed": _LAZY_NOTE}
        elif om is None:
            om = omega_into(lam, gamma)
        data["omega"] = (("band",), om, om_attrs)
    extra, matrix_dims = None, ("band",)
    if "right" in raw:
        data["right"] = (("component", "band"), raw["right"], _ATTRS["right"])
        data["left"] = (("component", "band"), raw["left"], _ATTRS["left"])
        matrix_dims = ("band", "component")
        extra = {"site": xr.Variable(("component",), [s.name for s in lattice.sites for _ in range(2)]),
                 "axis": xr.Variable(("component",), ["x", "y"] * lattice.n_sites)}
    attrs = {
        "lattice": lattice.name,
        "parameters": _layout.params_json(g.scalars),
        "swept": " ".join(g.swept),
        "gauge": gauge,
        "gamma": float(gamma),
        "conventions": conventions.CONVENTIONS_VERSION,
        "band_order": "ascending Re λ, ties by Im λ",
        **g.q_attrs,
    }
    return _layout.dataset(g, data, attrs, matrix_dims=matrix_dims, m=m, extra=extra)


def _eig_real_batch(A, *, in_pool=False):
    """Eigenvalues (N, n) complex of real matrices A (N, n, n) float64, unsorted.

    The single call site of the real-form eigensolver: Hessenberg + Francis double-shift QR
    compiled for small n (:func:`oddbands._smalleig.eigvals_real_batch`, ≈ 2.5x LAPACK
    ``dgeev`` on 4x4 and as accurate, tested against mpmath) for n <= 8 when numba is
    installed, else LAPACK; at any batch size, so that a point's eigenvalues do not depend
    on how many points are solved with it (sweep and spectrum agree bit for bit). Both
    return exact conjugate pairs. ``in_pool``: called from the chunk thread pool, so the kernel runs
    serially (it releases the GIL; the pool supplies the parallelism).
    """
    if _fast.HAVE_NUMBA and 2 <= A.shape[-1] <= 8:
        from ._smalleig import eigvals_real_batch

        return eigvals_real_batch(A, parallel=False if in_pool else None)
    return np.linalg.eigvals(A).astype(complex)


def eigenvalues(lattice: Lattice, flat_q, flat_p, *, gauge=conventions.DEFAULT_GAUGE, accurate_gamma=True,
                fast=True):
    """Band-sorted eigenvalues λ (N, m) at flat, already validated points: the raw-array inner
    path of :func:`spectrum` (same routes, same numbers), for callers that validated once.

    Parameters
    ----------
    flat_q : float (N, 2); flat_p : {name: float array broadcastable to (N,)}
    """
    return _solve(lattice, flat_q, flat_p, False, gauge, accurate_gamma, fast)


def _solve(lattice, flat_q, flat_p, vectors, gauge, accurate_gamma, use_fast):
    """Eigenpairs at flattened points: fast paths where they apply, else the general solver.

    ``flat_q`` (N, 2) and ``flat_p`` ``{name: (N,) view}`` validated by the caller. Returns
    λ (N, m) sorted, and with ``vectors`` also right and left vectors (N, m, m).
    """
    N, m = flat_q.shape[0], lattice.dim
    ev = evaluator(lattice, gauge)
    if use_fast and m == 2 and not vectors:
        return ev.eigenvalues_2x2(flat_q, flat_p)[0]
    if not vectors and _fused(lattice, use_fast):
        return _fused_real(lattice, flat_q, flat_p, gauge, accurate_gamma, False, None)[0]
    real = use_fast and m > 2 and ev.path == "real form"
    lam = np.empty((N, m), dtype=complex)
    right = np.empty((N, m, m), dtype=complex) if vectors else None
    left = np.empty((N, m, m), dtype=complex) if vectors else None

    def chunk(start):
        sl = slice(start, start + CHUNK)
        pchunk = {n: v[sl] for n, v in flat_p.items()}
        raw, V = _eig_chunk(lattice, ev, flat_q[sl], pchunk, vectors, real, gauge, in_pool)
        if accurate_gamma:
            _refine_acoustic(lattice, flat_q[sl], pchunk, raw, V, gauge)
        if vectors:
            lam[sl], right[sl], left[sl] = _finish(raw, V)
        else:
            lam[sl] = _finish(raw)

    starts = range(0, N, CHUNK)
    in_pool = len(starts) > 1 and THREADS > 1
    if in_pool:
        # LAPACK releases the GIL: independent chunks run on all cores
        from concurrent.futures import ThreadPoolExecutor  # here: ~5-20 ms of every start-up

        with ThreadPoolExecutor(THREADS) as pool:
            list(pool.map(chunk, starts))
    else:
        for start in starts:
            chunk(start)
    return (lam, right, left) if vectors else lam


def _fused(lattice, use_fast):
    """Whether the eigenvalues come from the fused real-form kernel (:mod:`oddbands._realkernel`):
    a real form, a size the compiled solver takes, numba installed."""
    return use_fast and _fast.HAVE_NUMBA and _route(lattice)[1]


@cached_by_identity(maxsize=128)
def _route(lattice):
    """``(m, real)``: the size of D and whether ``lattice`` has a real form of a size the compiled
    solver takes, looked up by identity (the checks of every call, without hashing the lattice,
    validating a gauge or recounting its sites)."""
    return lattice.dim, 2 < lattice.dim <= 8 and evaluator(lattice).path == "real form"


def _fused_real(lattice, flat_q, flat_p, gauge, accurate_gamma, bound, gamma):
    """Band-sorted λ (N, m), with ``bound`` the error bound (N, m), and with ``gamma`` ω = -iλ/γ
    (N, m) from the fused kernel (None for what was not asked).

    The kernel flags the few points it does not finish (:mod:`oddbands._realkernel`); they
    are redone here by the existing routes, on those points only: LAPACK where the QR did not
    converge, the near-Γ refinement of :func:`oddbands.accuracy.refine_slow` (with
    ``accurate_gamma``) where the smallest |λ| is small, and :func:`oddbands.accuracy.error_bound`
    wherever the plain Smith bound does not stand alone (the fresh-eig bound for large κ,
    the slow-subspace bound near Γ). The near-Γ and large-κ points of two-site lattices go
    through the compiled twin of those two (:func:`oddbands._flagged.near_gamma`). Each point's
    result depends only on that point.
    """
    from . import accuracy
    from ._flagged import near_gamma, refine_and_bound, rows_at
    from ._realkernel import FAILED, HARD, NONFINITE, SLOW

    ev = evaluator(lattice, gauge)
    lam, bnd, om, flag = ev.eigenvalues_real(flat_q, flat_p, bound=bound, gamma=gamma, slow_rtol=accuracy.SLOW_RTOL,
                                             kappa_cheap=accuracy.KAPPA_CHEAP)
    if not flag.any():
        return lam, bnd, om
    N = lam.shape[0]

    def sub(rows):
        return flat_q[rows], {n: np.broadcast_to(np.asarray(v, float), (N,))[rows] for n, v in flat_p.items()}

    bad = np.flatnonzero(flag & NONFINITE)
    if bad.size:
        raise ValueError(f"D_r(q) has non-finite entries at {bad.size} of {N} points (first: index {bad[0]})")
    redo = np.flatnonzero(flag & FAILED)
    if redo.size:
        lam[redo] = _finish(np.linalg.eigvals(ev.real_matrices(*sub(redo))).astype(complex))
    refine = (flag & (SLOW | FAILED) != 0) if accurate_gamma else np.zeros(N, dtype=bool)
    bounded = (flag & (HARD | FAILED | SLOW) != 0) if bound else np.zeros(N, dtype=bool)
    near = np.flatnonzero((flag & (SLOW | HARD) != 0) & (flag & FAILED == 0) & (refine | bounded))
    if near.size:
        # near Γ and large κ: the compiled route where it applies (_flagged.near_gamma), the rest below
        part, pb = lam[near], np.empty((near.size, lam.shape[1]))
        # a scalar parameter stays a stride-0 view: one parameter row, no grouping to find
        pn = {n: rows_at(v, near, N) for n, v in flat_p.items()}
        done = near_gamma(lattice, flat_q[near], pn, part, pb, accurate_gamma, bound)
        lam[near] = part
        if bound:
            bnd[near[done]] = pb[done]
        refine[near[done]] = bounded[near[done]] = False
    rows = np.flatnonzero(refine | bounded)
    if rows.size:
        # refinement and bound on the flagged points only, sharing their slow-subspace blocks
        part = lam[rows]
        b = refine_and_bound(lattice, *sub(rows), part, refine[rows], bounded[rows], _finish)
        lam[rows] = part
        if bound:
            bnd[rows[bounded[rows]]] = b[bounded[rows]]
    slow = np.flatnonzero(flag & (SLOW | FAILED | (HARD if accurate_gamma else 0)))  # λ may have changed
    if om is not None and slow.size:
        om[slow] = omega_into(lam[slow], gamma)
    return lam, bnd, om


def _eig_chunk(lattice, ev, q, p, vectors, real, gauge, in_pool=False):
    """Raw (unsorted) eigenvalues, and right vectors in ``gauge`` if ``vectors``, of one chunk."""
    if not real:
        return _eig_raw(ev.matrix(q, p), vectors)
    Dr = ev.real_matrices(q, p)
    if not vectors:
        return _eig_real_batch(Dr, in_pool=in_pool), None
    lam, V = np.linalg.eig(Dr)
    V = ev.similarity @ V.astype(complex)  # site gauge
    if gauge == "cell":
        ph = conventions.bloch_phase(q[:, None, :], lattice.float_positions()[None])
        V = np.repeat(ph, 2, axis=-1)[..., None] * V
    return lam.astype(complex), V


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
    if not isinstance(lattice, Lattice):  # the strips import only for what is not a Lattice
        from .strips import Strip, strip_bands
        if isinstance(lattice, Strip):  # path None: the strip's whole zone in q_par
            return strip_bands(lattice, None if path == "GMKG" else path, n, connect=connect, **kwargs)
    from .bz import bz_path  # here, not at load: a first spectrum needs no zone path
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
