r"""Parameter × Brillouin-zone sweeps as dask-backed xarray, in-process or on a cluster.

dask is the standard partner of xarray for arrays larger than memory or spread over
machines; it is an optional dependency (``pip install .[distributed]``). Blocks are
independent: each is solved by the same code as :func:`oddbands.spectrum` (fast paths
included), so a sweep is identical to the in-process result whatever the scheduler.

* :func:`sweep`: eigenvalues on the broadcast of wavevectors and parameters, chunked over
  both; ``client=None`` computes in this process, a ``dask.distributed.Client`` on its
  cluster, ``compute=False`` returns the lazy Dataset.
* :func:`wave_fraction_sweep`: the phase-diagram reduction (fraction of the zone carrying
  waves) over a grid of activities ``k^o/k`` without storing the eigenvalues.
"""
from __future__ import annotations

import json

import numpy as np
import xarray as xr

from . import conventions
from .bz import bz_grid
from .lattice import Lattice
from ._scale import scale_free
from ._layout import parameter_dataarrays, q_dataarray

__all__ = ["sweep", "wave_fraction_sweep"]


def _require_dask():
    try:
        import dask  # noqa: F401
        import dask.array  # noqa: F401
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("sweeps need dask: pip install 'oddbands[distributed]'") from e


def _block_eigenvalues(qx, qy, *params, lattice, names, gauge):
    """One block: flatten, solve with the package's paths, restore the block's shape."""
    from .spectra import eigenvalues

    shape = np.broadcast_shapes(qx.shape, qy.shape, *(p.shape for p in params))
    q = np.stack([np.broadcast_to(qx, shape).ravel(), np.broadcast_to(qy, shape).ravel()], axis=-1)
    p = {n: np.broadcast_to(v, shape).ravel() for n, v in zip(names, params)}
    return eigenvalues(lattice, q, p, gauge=gauge).reshape(shape + (lattice.dim,))


@scale_free({"eigenvalue": 1})
def sweep(lattice: Lattice, q, *, chunks=None, client=None, compute=True,
          gauge=conventions.DEFAULT_GAUGE, **params):
    """Eigenvalues over wavevectors × parameters, as a dask-backed Dataset.

    Parameters
    ----------
    lattice : Lattice
    q : xarray.DataArray with dim ``xy`` (e.g. :func:`oddbands.bz_grid`), or array (..., 2)
    chunks : dict, optional
        Chunk sizes by dim name (q dims and swept parameter dims); default: whole dims.
    client : dask.distributed.Client, optional
        Compute on its cluster; ``None`` computes in-process (threads).
    compute : bool
        Return the computed Dataset (default) or the lazy one.
    **params : float, 1-D array (a dim named after the parameter) or DataArray

    Returns
    -------
    xarray.Dataset
        ``eigenvalue`` on (parameter dims, q dims, ``band``), the same numbers and coords as
        :func:`oddbands.spectrum` (``qx``, ``qy``, every parameter, the wavevectors' own
        coords); attrs ``lattice``, ``gauge``, ``conventions``, ``parameters``.
    """
    _require_dask()
    qda = q_dataarray(q)
    qdims = tuple(d for d in qda.dims if d != "xy")
    pdas = parameter_dataarrays(lattice, params, qdims)  # validated: every name present and finite
    names = list(lattice.parameters)
    chunks = dict(chunks or {})
    qx = qda.sel(xy="x", drop=True)
    qy = qda.sel(xy="y", drop=True)

    def chunked(da):  # every input on dask with the requested chunks (dims not named stay whole)
        return da.chunk({d: chunks.get(d, -1) for d in da.dims}) if da.dims else da

    lam = xr.apply_ufunc(
        _block_eigenvalues, chunked(qx), chunked(qy), *(chunked(pdas[n]) for n in names),
        kwargs={"lattice": lattice, "names": names, "gauge": gauge},
        output_core_dims=[["band"]], dask="parallelized", output_dtypes=[complex],
        dask_gufunc_kwargs={"output_sizes": {"band": lattice.dim}},
    )
    # dims as in spectrum: swept parameters (in the order given), then the q dims, then band
    dims = [d for n in pdas if pdas[n].ndim for d in pdas[n].dims] + list(qdims)
    lam = lam.transpose(*dict.fromkeys([d for d in dims if d in lam.dims] + list(lam.dims)))
    lead = tuple(d for d in lam.dims if d != "band")
    # coords as in spectrum: qx, qy on the result's leading dims, each scalar parameter
    qxb, qyb = (b.transpose(*lead) for b in xr.broadcast(qx, qy, *(pdas[n] for n in pdas if pdas[n].ndim))[:2])
    scalars = {n: float(v) for n, v in pdas.items() if v.ndim == 0}
    coords = {"band": np.arange(lattice.dim), "qx": (lead, qxb.values), "qy": (lead, qyb.values), **scalars}
    ds = xr.Dataset({"eigenvalue": lam}, coords=coords,
                    attrs={"lattice": lattice.name, "gauge": gauge, "conventions": conventions.CONVENTIONS_VERSION,
                           "parameters": json.dumps(scalars)})
    if not compute:
        return ds
    if client is not None:
        return client.compute(ds).result()
    return ds.compute(scheduler="threads")


def _count_waves(ratios, n, lattice, spring, block):
    """Number of zone-grid points with a complex pair, for each ratio (one task)."""
    from .spectra import eigenvalues

    grid = bz_grid(lattice, n).values.reshape(-1, 2)
    fam = lattice.families
    counts = np.zeros(len(ratios), dtype=np.int64)
    lo, hi = block
    q = grid[lo:hi]
    for i, r in enumerate(ratios):
        p = {**{k: np.full(len(q), spring[k]) for k in fam}, **{ko: np.full(len(q), r * spring[k]) for k, ko in fam.items()}}
        lam = eigenvalues(lattice, q, p, accurate_gamma=False)
        scale = np.abs(lam).max(axis=-1, keepdims=True)
        counts[i] = int(np.count_nonzero(np.any(np.abs(lam.imag) > 1e-12 * scale, axis=-1)))
    return counts


def wave_fraction_sweep(lattice: Lattice, ratios, n, *, spring=None, block=1 << 20, client=None):
    r"""Fraction of an n x n zone grid carrying waves, for each activity :math:`r = k^o/k`.

    Every odd constant is r times its spring constant (``spring``: ``{k_name: value}``,
    default 1). ``len(ratios) * n²`` q-point evaluations in tasks of ``block`` points
    (summed, never stored). ``client`` as in :func:`sweep`.

    Returns
    -------
    xarray.DataArray
        On dim ``ratio``; attrs ``evaluations``.
    """
    _require_dask()
    import dask

    ratios = np.asarray(ratios, float)
    spring = {k: 1.0 for k in lattice.families} if spring is None else dict(spring)
    total = n * n
    tasks = [dask.delayed(_count_waves)(ratios, n, lattice, spring, (lo, min(lo + block, total)))
             for lo in range(0, total, block)]
    summed = dask.delayed(sum)(tasks)
    counts = client.compute(summed).result() if client is not None else summed.compute(scheduler="threads")
    return xr.DataArray(counts / total, dims="ratio", coords={"ratio": ratios}, name="wave_fraction",
                        attrs={"lattice": lattice.name, "grid": f"{n}x{n}", "evaluations": int(len(ratios) * total)})
