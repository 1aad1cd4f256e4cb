"""Plot helpers: ``(data, *, ax=None, **style) -> Axes``. No physics here."""
from __future__ import annotations

import numpy as np

__all__ = ["plot_bands", "plot_along_path", "plot_zone_map", "plot_trajectory", "plot_inertial_bands",
           "plot_inertial_phases", "plot_strip_bands", "plot_complex_spectra", "plot_strip"]

_PARTS = {"real": ("real", r"Re $\omega$"), "imag": ("imag", r"Im $\omega$")}


def _path_axes(ax, attrs):
    ticks = np.asarray(attrs["ticks"], dtype=float)
    labels = [r"$\Gamma$" if t == "G" else t for t in str(attrs["tick_labels"]).split()]
    for t in ticks[1:-1]:
        ax.axvline(t, color="0.7", lw=0.8, zorder=0)
    ax.set_xticks(ticks, labels)
    ax.set_xlim(ticks[0], ticks[-1])


def plot_along_path(da, *, ax=None, **style):
    """Draw a quantity on a path (a DataArray with coord ``s`` and path ticks in attrs)."""
    import matplotlib.pyplot as plt

    if "s" not in da.coords or "ticks" not in da.attrs:
        raise ValueError("plot_along_path needs a path result (coord 's', attrs 'ticks')")
    if ax is None:
        _, ax = plt.subplots()
    ax.plot(da["s"].values, np.asarray(da.values, float), **{"color": "k", "lw": 1.2, **style})
    _path_axes(ax, da.attrs)
    return ax


def plot_zone_map(da, *, ax=None, zone=None, **style):
    """Scatter a boolean map over the zone (e.g. :func:`oddbands.exceptional.wave_region`),
    True points shaded; ``zone`` (m, 2) corners to outline."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots()
    qx = np.asarray(da.qx.values).ravel()
    qy = np.asarray(da.qy.values).ravel()
    v = np.asarray(da.values).ravel().astype(bool)
    ax.scatter(qx[v], qy[v], s=style.pop("s", 2), c=style.pop("color", "0.6"), marker="s", lw=0, **style)
    if zone is not None:
        z = np.vstack([zone, zone[:1]])
        ax.plot(z[:, 0], z[:, 1], color="k", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    return ax


def _line_coord(ds, da, coord):
    """The one dim ``da`` varies along besides ``band``, and the 1-D coordinate to plot it against.

    Size-1 dims are dropped first (a spectrum at one q over a swept ``ko`` is a line in
    ``ko``). The coordinate is ``coord`` if given, else the path coordinate ``s``, else the dim's
    own numeric coordinate (``q_par``, a swept parameter).
    """
    da = da.squeeze([d for d in da.dims if d != "band" and da.sizes[d] == 1])
    dims = [d for d in da.dims if d != "band"]
    if len(dims) > 1:
        along = next((d for d in dims if "s" in ds.coords and ds["s"].dims == (d,)), dims[-1])
        extra = [d for d in dims if d != along]
        raise ValueError(f"select a single value of {extra} before plotting, e.g. ds.isel({extra[0]}=0)")
    if not dims:
        raise ValueError("nothing to draw a line along: the spectrum has one point")
    (dim,) = dims
    names = [coord] if coord is not None else ["s", dim]
    for name in names:
        if name in ds.coords and ds[name].dims == (dim,) and np.issubdtype(ds[name].dtype, np.number):
            return da.transpose(dim, ...), name
    if coord is not None:
        raise ValueError(f"coord={coord!r} is not a numeric coordinate along {dim!r}; coordinates: {sorted(ds.coords)}")
    raise ValueError(f"plot_bands needs a path coordinate 's' or a numeric coordinate along {dim!r} "
                     f"(a bands() or spectrum() result on a path, or a sweep); pass coord=<name>")


def plot_bands(ds, *, part="real", coord=None, ax=None, **style):
    """Draw Re ω or Im ω of a spectrum along its path or a scalar coordinate.

    Parameters
    ----------
    ds : xarray.Dataset
        With ``omega`` on ``(..., band)``: a :func:`oddbands.bands` result, a
        :func:`oddbands.spectrum` result on a path (coord ``s``), along a 1-D coordinate
        (``q_par`` of a strip) or over one swept parameter at a single q. Exactly one dim
        besides ``band`` may have more than one entry (select swept parameters first, e.g.
        ``ds.sel(ko=0.5)``).
    part : {"real", "imag"}
    coord : str, optional
        Coordinate for the horizontal axis; default the path coordinate ``s``, else the
        varying dim's own coordinate.
    ax : matplotlib Axes, optional
    **style
        Passed to ``Axes.plot``.

    Returns
    -------
    matplotlib.axes.Axes
        With the path's tick labels when ``coord`` is the path coordinate and ``ds`` has them,
        else the coordinate's name as the x label.
    """
    import matplotlib.pyplot as plt

    if part not in _PARTS:
        raise ValueError(f"part must be one of {sorted(_PARTS)}, got {part!r}")
    if "omega" not in ds:
        raise ValueError("plot_bands draws omega: compute the spectrum with omega=True")
    omega, xname = _line_coord(ds, ds["omega"], coord)
    if ax is None:
        _, ax = plt.subplots()
    attr, label = _PARTS[part]
    style = {"color": "k", "lw": 1.2, **style}
    ax.plot(ds[xname].values, getattr(omega.values, attr), **style)
    if xname == "s" and "ticks" in ds.attrs:
        _path_axes(ax, ds.attrs)
    else:
        ax.set_xlabel(xname)
    ax.set_ylabel(label)
    return ax


def plot_trajectory(xy, t, *, ax=None, norm=None, cmap="viridis", arrows=4, **style):
    """Draw a 2-D trajectory coloured by time, with arrowheads along it showing the sense of travel.

    Parameters
    ----------
    xy : array_like, shape (n, 2)
    t : array_like, shape (n,)
        Time of each point; sets the colour through ``norm`` (default: t's own range).
    ax : matplotlib Axes, optional
    norm : matplotlib.colors.Normalize, optional
        Share one between panels so that a colour means the same time everywhere.
    arrows : int
        Arrowheads, spaced evenly in arc length.
    **style
        Passed to ``LineCollection`` (e.g. ``linestyles="dashed"``, ``lw``).

    Returns
    -------
    matplotlib.axes.Axes
        ``ax.collections[-1]`` is the line, a mappable for a colour bar.
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    xy, t = np.asarray(xy, float), np.asarray(t, float)
    if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] != t.shape[0] or len(t) < 2:
        raise ValueError(f"plot_trajectory needs xy (n >= 2, 2) and t (n,), got {xy.shape} and {t.shape}")
    if ax is None:
        _, ax = plt.subplots()
    norm = norm or plt.Normalize(t.min(), t.max())
    line = LineCollection(np.stack([xy[:-1], xy[1:]], axis=1), cmap=cmap, norm=norm, **{"lw": 1.6, **style})
    line.set_array(0.5 * (t[:-1] + t[1:]))
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    for a in arc[-1] * (np.arange(arrows) + 0.5) / max(arrows, 1):
        i = int(min(np.searchsorted(arc, a), len(xy) - 2))
        if arrows and arc[-1] > 0:
            ax.annotate("", xy=xy[i + 1], xytext=xy[i],
                        arrowprops={"arrowstyle": "-|>", "color": line.cmap(norm(t[i])), "lw": 0,
                                    "mutation_scale": 14, "shrinkA": 0, "shrinkB": 0})
    ax.add_collection(line)
    ax.update_datalim(xy)
    ax.autoscale_view()
    return ax


_INERTIAL_PARTS = {"real": ("frequency", r"Re $\omega = -$Im $s$"), "imag": ("growth", r"Im $\omega$ = Re $s$")}


def plot_inertial_bands(ds, *, part="real", ax=None, **style):
    """Draw Re ω (the frequency) or Im ω = Re s of a :func:`oddbands.inertial_bands` result.

    ``ds`` has dims ``q`` and ``mode`` only, the path coordinate ``path`` and attrs
    ``ticks``. Returns the Axes.
    """
    import matplotlib.pyplot as plt

    if part not in _INERTIAL_PARTS:
        raise ValueError(f"part must be one of {sorted(_INERTIAL_PARTS)}, got {part!r}")
    extra = [d for d in ds["s"].dims if d not in ("q", "mode")]
    if extra:
        raise ValueError(f"select a single value of {extra} before plotting, e.g. ds.isel({extra[0]}=0)")
    if "path" not in ds.coords or "ticks" not in ds.attrs:
        raise ValueError("plot_inertial_bands needs a path result from oddbands.inertial_bands")
    if ax is None:
        _, ax = plt.subplots()
    omega = ds["omega"].values
    y = omega.real if part == "real" else omega.imag
    ax.plot(ds["path"].values, y, **{"color": "k", "lw": 1.2, **style})
    _path_axes(ax, ds.attrs)
    ax.set_ylabel(_INERTIAL_PARTS[part][1])
    return ax


def plot_inertial_phases(ds, *, ax=None, cmap="Blues", **style):
    """Map an :func:`oddbands.inertial_phase_diagram` result: the share of the zone with
    oscillating modes (colour), the growing phase (red hatching) and the closed-form
    boundaries ``critical_inertia`` (red) and ``overdamped_limit`` (black). Returns the Axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots()
    x, y = ds.activity.values, ds.inertia.values
    frac = ds.oscillating_fraction.transpose("inertia", "activity").values
    mesh = ax.pcolormesh(x, y, frac, cmap=cmap, vmin=0, vmax=1, shading="nearest", **style)
    grow = (ds.phase.transpose("inertia", "activity").values == 2).astype(float)
    ax.contourf(x, y, grow, levels=[0.5, 1.5], colors="none", hatches=["////"])
    ax.contour(x, y, grow, levels=[0.5], colors="C3", linewidths=0.6)
    crit = ds.critical_inertia.values
    ok = np.isfinite(crit) & (crit > 0)
    ax.plot(x[ok], crit[ok], color="C3", lw=1.4, label="growth threshold")
    over = ds.overdamped_limit.values
    ok = over > 0
    if ok.any():
        ax.plot(x[ok], over[ok], "k.", ms=6, label="overdamped below")
    ax.set_yscale("log")
    ax.set_ylim(y.min(), y.max())
    ax.figure.colorbar(mesh, ax=ax, label="zone share with oscillating modes")
    return ax


def plot_strip_bands(ds, *, part="real", ax=None, colorbar=True, **style):
    """Scatter Re ω or Im ω of a strip spectrum against q_par, coloured by edge weight.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`oddbands.spectrum` or :func:`oddbands.bands` of a strip (dims
        ``q_par``, ``band``, variable ``edge_weight``).
    part : {"real", "imag"}
    colorbar : bool
        Add a colour bar labelled with the edge weight.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if part not in _PARTS:
        raise ValueError(f"part must be one of {sorted(_PARTS)}, got {part!r}")
    if "q_par" not in ds.dims or "edge_weight" not in ds:
        raise ValueError("plot_strip_bands needs a strip spectrum (dim 'q_par', variable 'edge_weight')")
    extra = [d for d in ds.omega.dims if d not in ("q_par", "band")]
    if extra:
        raise ValueError(f"select a single value of {extra} before plotting")
    if ax is None:
        _, ax = plt.subplots()
    q = np.broadcast_to(ds.q_par.values[:, None], ds.omega.shape)
    w = ds.edge_weight.sum("edge").transpose("q_par", "band").values
    y = getattr(ds.omega.values, _PARTS[part][0])
    order = np.argsort(w.ravel())  # edge modes drawn last, on top
    sc = ax.scatter(q.ravel()[order], y.ravel()[order], c=w.ravel()[order], s=style.pop("s", 3),
                    cmap=style.pop("cmap", "viridis"), vmin=0, vmax=1, lw=0, **style)
    if colorbar:
        ax.figure.colorbar(sc, ax=ax, label="edge weight")
    ax.set_xlabel(r"$q_\parallel$ (1/a)")
    ax.set_ylabel(_PARTS[part][1] + r" ($k/\gamma$)")
    return ax


def plot_complex_spectra(periodic, open_, *, ax=None, **style):
    """Periodic (small grey points) and open-boundary (larger points) eigenvalues in the complex plane.

    ``periodic`` : complex array (n_theta, bands); ``open_`` : complex array (modes,).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots()
    per = np.asarray(periodic).ravel()
    # points, not lines: sorted bands jump where they exchange order
    ax.plot(per.real, per.imag, ".", ms=1.0, color="0.55", label="periodic")
    o = np.asarray(open_)
    ax.plot(o.real, o.imag, "o", ms=style.pop("ms", 2.5), color=style.pop("color", "C3"), label="open", **style)
    ax.set_xlabel(r"Re $\lambda$ ($k$)")
    ax.set_ylabel(r"Im $\lambda$ ($k$)")
    return ax


def plot_strip(strip, *, periods=3, ax=None, **style):
    """Draw a strip: its moving sites and springs over ``periods`` periods along T, the
    fixed sites of clamped edges as crosses, and the two edge rows marked.

    Parameters
    ----------
    strip : oddbands.strips.Strip
    periods : int
        Copies of the strip's cell drawn along T.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots()
    sc = strip.supercell
    pos0 = sc.float_positions()
    T = np.asarray(sc.float_vectors()[0])
    # every site moved by whole periods into one window along T (a drawing choice only)
    wrap = np.floor(pos0 @ T / (T @ T) + 1e-9)
    pos = pos0 - wrap[:, None] * T
    moving = np.zeros(sc.n_sites, dtype=bool)
    moving[np.asarray(strip.free)] = True
    names = sorted(sc.families)
    h = np.asarray(strip.h)
    rows = np.concatenate([np.asarray(strip.free)[np.abs(h - e) < 1e-9] for e in (h.min(), h.max())])
    for n in range(periods):
        shift = n * T
        for b in sc.bonds:
            i, j = sc.site_index(b.tail), sc.site_index(b.head)
            a = pos[i] + shift
            hd = a + pos0[j] + b.cell[0] * T - pos0[i]
            ax.plot([a[0], hd[0]], [a[1], hd[1]], color=f"C{names.index(b.k) % 10}", lw=0.8,
                    alpha=1.0 if moving[i] and moving[j] else 0.4, zorder=1)
        p = pos + shift
        ax.plot(p[moving, 0], p[moving, 1], "o", color=style.get("color", "k"), ms=style.get("ms", 3), zorder=2)
        if (~moving).any():
            ax.plot(p[~moving, 0], p[~moving, 1], "x", color="0.4", ms=style.get("ms", 3) + 1, zorder=2)
        ax.plot(p[rows, 0], p[rows, 1], "o", mfc="none", mec="C3", ms=style.get("ms", 3) + 4, zorder=3)
    for i, k in enumerate(names):
        ax.plot([], [], color=f"C{i % 10}", label=k)
    ax.plot([], [], "o", mfc="none", mec="C3", label="edge row")
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"{strip.lattice.name}: T = {strip.direction}, width {strip.width}, edges {'/'.join(strip.edges)}",
                 fontsize=8)
    return ax
