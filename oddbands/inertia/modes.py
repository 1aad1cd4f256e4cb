r"""Inertial modes at any wavevectors: :func:`inertial_spectrum` and :func:`inertial_bands`."""
from __future__ import annotations

import json

import numpy as np
import xarray as xr

from .. import conventions
from ..bz import bz_path
from ..lattice import Lattice
from ..numeric import numeric_dynamical_matrix
from ..spectra import spectrum
from .companion import MODE_KINDS, _diagonals, _flat_points, _kinds, _solve_general, _solve_uniform

__all__ = ["inertial_spectrum", "inertial_bands"]


def inertial_spectrum(lattice: Lattice, q, *, mass, gamma=1.0, vectors=False, fast=True,
                      gauge=conventions.DEFAULT_GAUGE, **params):
    r"""Exponents s of the inertial modes :math:`\mathbf v e^{st}` at any set of wavevectors.

    Solves :math:`(s^2M + s\Gamma + D(\mathbf q))\mathbf v = 0` (``conventions`` item 10).

    Parameters
    ----------
    lattice : Lattice
    q : array_like (..., 2) or xarray.DataArray with a dim ``xy``
        As for :func:`oddbands.spectrum`.
    mass : float or dict
        Mass m > 0 of every site, or a dict site name -> mass.
    gamma : float or dict
        Drag γ >= 0 (γ = 0: undamped), likewise.
    vectors : bool
        Also return right vectors ``right`` (unit norm, gauge of ``conventions`` item 5)
        and left vectors ``left`` with :math:`\mathbf w^\dagger(2sM+\Gamma)\mathbf v = 1`.
    fast : bool
        Uniform mass and drag: the scalar quadratic per eigenvalue of D. ``False`` (or
        site-dependent values) uses the companion form.
    gauge : {"cell", "site"}
    **params
        Lattice parameters, scalars, 1-D sweeps or DataArrays as for :func:`oddbands.spectrum`.

    Returns
    -------
    xarray.Dataset
        ``s`` (..., mode) with 2m modes per q in the order ``conventions.inertial_sort_order``;
        ``omega`` = i s; ``frequency`` = Re ω = -Im s; ``decay_rate`` = -Re s;
        ``error_bound`` (first-order bound on |δs|, see the module docstring); ``kind``
        (codes of ``MODE_KINDS``); with ``vectors``, ``right`` and ``left``
        (..., component, mode). Dims and coords as :func:`oddbands.spectrum`, ``band``
        replaced by ``mode``.

    Examples
    --------
    >>> import oddbands as ob
    >>> ds = ob.inertial_spectrum(ob.triangular(), [[0.3, 0.1]], mass=1.0, gamma=0.5, k=1.0, ko=0.4)
    >>> ds.s.dims, ds.sizes["mode"]
    (('q', 'mode'), 4)
    """
    m_diag, g_diag, uniform = _diagonals(lattice, mass, gamma)
    use_fast = fast and uniform
    # fast=False: the real form of oddbands.fast only speeds up huge sweeps, and building it
    # symbolically costs far more than the companion solves here
    ds = spectrum(lattice, q, vectors=use_fast, gauge=gauge, omega=False, fast=False, **params)
    flat_q, flat_p, dims, shape = _flat_points(ds, lattice)
    m = lattice.dim
    Dflat = numeric_dynamical_matrix(lattice, gauge)(flat_q, **flat_p).reshape(-1, m, m)
    if use_fast:
        lam = ds.eigenvalue.transpose(*dims, "band").values.reshape(-1, m)
        Vd = ds.right.transpose(*dims, "component", "band").values.reshape(-1, m, m)
        Wd = ds.left.transpose(*dims, "component", "band").values.reshape(-1, m, m)
        s, bound, V, W = _solve_uniform(lam, Vd, Wd, Dflat, m_diag[0], g_diag[0], vectors)
    else:
        s, bound, V, W = _solve_general(Dflat, m_diag, g_diag, vectors)
    order = conventions.inertial_sort_order(s)
    s = np.take_along_axis(s, order, -1)
    bound = np.take_along_axis(bound, order, -1)
    if vectors:
        V = np.take_along_axis(V, order[:, None, :], -1)
        W = np.take_along_axis(W, order[:, None, :], -1)
    attrs = {k: v for k, v in ds.attrs.items() if k not in ("gamma", "band_order")}
    attrs.update(mass=json.dumps(dict(zip([st.name for st in lattice.sites], m_diag[::2].tolist()))),
                 gamma=json.dumps(dict(zip([st.name for st in lattice.sites], g_diag[::2].tolist()))),
                 solver="scalar quadratic per eigenvalue of D" if use_fast else "scaled companion form",
                 mode_order="conventions.inertial_sort_order: ascending Re(-s), ties by Im(-s)",
                 equation="(s² M + s Γ + D(q)) v = 0, modes v e^{st}, ω = i s")
    return _mode_dataset(lattice, ds, dims, shape, s, bound, V if vectors else None, W, attrs)


def _mode_dataset(lattice, ds, dims, shape, s, bound, V, W, attrs):
    """The Dataset of :func:`inertial_spectrum` from sorted exponents s (N, 2m), bounds and
    (if V is not None) right and left vectors (N, m, 2m), on the q dims of ``ds``."""
    m = lattice.dim
    mdims = tuple(dims) + ("mode",)
    full = tuple(shape) + (2 * m,)
    # plain tuples: a DataArray would bring back the path coordinate "s", the exponent's name here
    coords = {("path" if c == "s" else c): (v.dims, v.values, v.attrs) for c, v in ds.coords.items()
              if "band" not in v.dims and "component" not in v.dims}
    coords["mode"] = np.arange(2 * m)
    omega = conventions.omega_from_exponent(s)
    data = {
        "s": (mdims, s.reshape(full), {"long_name": "exponent s of the mode v e^{st}",
                                       "definition": "(s² M + s Γ + D) v = 0", "units": "1/time"}),
        "omega": (mdims, omega.reshape(full), {"long_name": "complex frequency ω", "definition": "ω = i s"}),
        "frequency": (mdims, omega.real.reshape(full), {"long_name": "frequency Re ω = -Im s"}),
        "decay_rate": (mdims, -s.real.reshape(full), {"long_name": "decay rate -Re s"}),
        "error_bound": (mdims, bound.reshape(full), {"long_name": "first-order bound on |δs|"}),
        "kind": (mdims, _kinds(s, bound).reshape(full), {"flag_values": np.arange(3, dtype=np.int8),
                                                         "flag_meanings": " ".join(MODE_KINDS.values())}),
    }
    if V is not None:
        comp = tuple(dims) + ("component", "mode")
        data["right"] = (comp, V.reshape(tuple(shape) + (m, 2 * m)), {"long_name": "right vectors v (columns)"})
        data["left"] = (comp, W.reshape(tuple(shape) + (m, 2 * m)),
                        {"long_name": "left vectors w (columns), w^H (2sM + Γ) v = 1"})
        coords["component"] = np.arange(m)
        coords["site"] = ("component", [st.name for st in lattice.sites for _ in range(2)])
        coords["axis"] = ("component", ["x", "y"] * lattice.n_sites)
    return xr.Dataset(data, coords=coords, attrs=attrs)


def inertial_bands(lattice: Lattice, path="GMKG", n=200, *, mass, gamma=1.0, **kwargs):
    """:func:`inertial_spectrum` along a labelled zone path (:func:`oddbands.bz_path`).

    The path coordinate is ``path`` (``s`` is the exponent); attrs ``ticks``, ``tick_labels``.
    """
    return inertial_spectrum(lattice, bz_path(lattice, path, n), mass=mass, gamma=gamma, **kwargs)
