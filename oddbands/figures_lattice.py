"""Figures computed on lattices and strips: Fig. 4b (the wave threshold r_c), Fig. 2c
(Poisson and odd ratios with the edge and bulk thresholds), the Fig. 2 strip bands, the skin
effect, the inertial phases and bands, and the EPs of a generic two-site lattice.

As in :mod:`oddbands.figures`: compute through the public API, then plot.
"""
from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np

from ._figure_output import finish
from .moduli import moduli_function
from .library import triangular
from .plotting import plot_bands
from .spectra import bands


def fig4b(out: Path, *, fast=False):
    """Threshold r_c = |k^o/k| for waves along Γ–M–K–Γ of the triangular lattice, with an
    inset map of the zone where waves propagate at k^o/k = 0.5 (dashed line).

    Model: the 2x2 triangular D(q) only; r_c from Brent roots of the stable discriminant
    (round-off accuracy at every point); the map on an n x n zone grid (n = 64 fast, 256),
    exact per point. 100 (fast) or 400 path points.
    """
    import matplotlib.pyplot as plt
    import xarray as xr

    from .bz import brillouin_zone, bz_path
    from .exceptional import critical_ratio, wave_region
    from .plotting import plot_along_path, plot_zone_map

    lat = triangular()
    rc = critical_ratio(lat, "GMKG" if fast else bz_path(lat, "GMKG", 400), k=1.0)
    region = wave_region(lat, 64 if fast else 256, k=1.0, ko=0.5)
    fig, ax = plt.subplots(figsize=(5, 3.6))
    plot_along_path(rc, ax=ax)
    ax.axhline(0.5, color="C3", ls="--", lw=1)
    ax.set_ylabel(r"$r_c = |k^o/k|$")
    ax.set_ylim(0, 0.65)
    inset = ax.inset_axes([0.03, 0.04, 0.36, 0.62])
    plot_zone_map(region, ax=inset, zone=brillouin_zone(lat))
    inset.set_title(r"waves at $k^o/k = 0.5$", fontsize=7, pad=2)
    fig.tight_layout()
    data = xr.Dataset({"critical_ratio": rc.drop_attrs(), "waves": region.astype("int8").drop_attrs()},
                      attrs={"ticks": rc.attrs["ticks"], "tick_labels": rc.attrs["tick_labels"], "ko_over_k_map": 0.5})
    return finish(fig, out, "fig4b", data)


def fig2c(out: Path, *, fast=False):
    """Poisson ratio ν and odd ratio ν^o against the activity |2K^o/B| (Fig. 2c): continuum
    curves (Methods Eqs. Pois, Oddrat with the Cauchy–Born moduli of the Fig. 2 honeycomb,
    k1 = 9.6, k2 = 0.4, k1^o = -6 k2^o) and static uniaxial compressions of open samples
    (15 x 8 cells, k1^o step 1, fast; 60 x 30, step 0.5). Shaded: where the semi-infinite
    free zigzag edge (the samples' sides; :func:`oddbands.edge_threshold`, extrapolated in
    width) and the bulk (:func:`oddbands.edges.bulk_threshold`, at K) are linearly unstable. The
    finite sample's own threshold is bracketed by its sampled points (its finite edges
    cannot host the q_par = π mode exactly, so it holds a little beyond the edge threshold);
    the legend states it. The finite-size deviation is O(1/L) (see
    oddbands.dynamics.uniaxial_compression)."""
    import matplotlib.pyplot as plt
    import xarray as xr

    from .continuum import poisson_ratios
    from .library import honeycomb

    lat = honeycomb()
    k1, k2 = 9.6, 0.4
    # (B, μ, K^o) along the Fig. 2 family k1^o = x, k2^o = -x/6
    mods = moduli_function(lat, ("B", "mu", "Ko"), {"ko1": 1, "ko2": Fraction(-1, 6)}, k1=k1, k2=k2)

    def activity(t):  # the figure's abscissa |2K^o/B|
        B, _, Ko = mods(t)
        return np.abs(2 * Ko / B)

    x = np.linspace(0, 6, 301)
    curve = poisson_ratios(*mods(x))
    act_curve = activity(x)
    cells = (15, 8) if fast else (60, 30)
    ko1s = np.arange(0, 6.01, 1.0 if fast else 0.5)
    (edge, bulk), (nu, nuo, st) = _fig2c_computations(lat, cells, ko1s, fast)
    act = activity(ko1s)
    t_edge, t_bulk = float(edge.value), float(bulk["value"])
    x_edge, x_bulk = (float(activity(t)) for t in (t_edge, t_bulk))
    last_ok = ko1s[st].max() if st.any() else np.nan
    first_bad = ko1s[~st].min() if (~st).any() else np.nan
    fig, (a, b) = plt.subplots(1, 2, figsize=(8.4, 3.6), sharex=True)
    for ax, cv, pts, name in ((a, curve["nu"], nu, r"$\nu$"), (b, curve["nu_odd"], nuo, r"$\nu^o$")):
        ax.axvspan(x_edge, x_bulk, color="#f4c7c3", lw=0,
                   label=f"free zigzag edge unstable ($k_1^o$ > {t_edge:.3f})")
        ax.axvspan(x_bulk, act_curve.max(), color="#d98880", lw=0, label=f"bulk unstable ($k_1^o$ > {t_bulk:.3f})")
        ax.plot(act_curve, cv, "k-", lw=1.2, label="continuum")
        ax.plot(act[st], pts[st], "o", color="C0",
                label=f"{cells[0]}x{cells[1]} sample (stable to $k_1^o$ = {last_ok:g}, unstable from {first_bad:g})")
        ax.set_xlabel(r"activity $|2K^o/B|$"), ax.set_ylabel(name)
        ax.set_xlim(0, act_curve.max())
    a.legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    data = xr.Dataset({"nu": ("ko1", nu), "nu_odd": ("ko1", nuo), "stable": ("ko1", st), "activity": ("ko1", act),
                       "curve_nu": ("x", curve["nu"]), "curve_nu_odd": ("x", curve["nu_odd"]),
                       "curve_activity": ("x", act_curve)},
                      coords={"ko1": ko1s, "x": x},
                      attrs={"cells": list(cells), "k1": k1, "k2": k2, "edge_threshold": t_edge,
                             "edge_threshold_error": float(edge.error), "bulk_threshold": t_bulk})
    return finish(fig, out, "fig2c", data)


def _fig2c_computations(lat, cells, ko1s, fast):
    """The thresholds (:func:`_fig2c_thresholds`) and, for the static uniaxial compressions
    of an open sample along the Fig. 2 family, ν, ν^o (NaN where it is linearly unstable)
    and whether it was stable. All are independent: they run in worker processes
    (:func:`parallel_calls`), the longest (the thresholds) first."""
    from ._figure_output import parallel_calls
    from .spectra import stability

    # the compiled kernels of the honeycomb load here once (~1.3 s CPU), and the forked
    # workers inherit them instead of each loading its own
    stability(lat, **_fig2_family(0.0))
    out = parallel_calls([(_fig2c_thresholds, lat, fast)]
                         + [(_fig2c_sample, lat, tuple(cells), float(ko1)) for ko1 in ko1s])
    nu, nuo, stable = (np.array(c) for c in zip(*out[1:]))
    return out[0], (nu, nuo, stable)


def _fig2c_sample(lat, cells, ko1):
    """(ν, ν^o, True) of one compression of :func:`_fig2c_computations`, or (NaN, NaN, False) if unstable."""
    from .dynamics import LinearlyUnstable, uniaxial_compression

    try:
        r = uniaxial_compression(lat, cells, **_fig2_family(ko1))
    except LinearlyUnstable:
        return np.nan, np.nan, False
    return float(r.nu), float(r.nu_odd), True


def _fig2c_thresholds(lat, fast):
    """The unstable ranges from the computed thresholds: the semi-infinite free zigzag edge
    (the sample's sides) and the bulk (at K)."""
    from .edges import bulk_threshold, edge_threshold

    edge = edge_threshold(lat, "zigzag", _fig2_family, (3.0, 6.0), n_q=24, xtol=1e-7,
                          widths=(4, 6, 8) if fast else None)
    bulk = bulk_threshold(lat, _fig2_family, (4.0, 7.0), n=24, n_scan=4, xtol=1e-7)
    return edge, bulk


def _fig2_family(t):
    """The Fig. 2 honeycomb family: k1 = 9.6, k2 = 0.4, k1^o = t, k2^o = -t/6."""
    return dict(k1=9.6, k2=0.4, ko1=float(t), ko2=-float(t) / 6)


def strip_bands_fig2(out: Path, *, fast=False):
    """Zigzag strip of the Fig. 2 honeycomb (width 16 cells, 10 fast; free edges): Re ω and Im ω
    against q_par below, at and above its edge threshold k1^o = t* (from
    :func:`oddbands.edge_threshold` at that width), coloured by the edge weight (fraction
    of |u|² within two cell widths of an edge). Im ω > 0 grows. 120 (fast) or 400 q_par
    points; each eigenvalue exact to round-off (the per-eigenvalue error bound is not computed:
    nothing here shows it)."""
    import matplotlib.pyplot as plt
    import xarray as xr

    from .edges import edge_threshold
    from .library import honeycomb
    from .plotting import plot_strip_bands
    from .strips import strip

    lat = honeycomb()
    W = 10 if fast else 16
    thr = edge_threshold(lat, "zigzag", _fig2_family, (3.0, 6.0), width=W, n_q=32)
    t_star = float(thr.value)
    s = strip(lat, "zigzag", W)
    cases = {"below": t_star - 1.0, "at": t_star, "above": t_star + 1.0}
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.6), sharex=True, sharey="row")
    parts = []
    for col, (label, t) in enumerate(cases.items()):
        # no error_bound: the figure draws and saves ω and the edge weights only (its bound, from
        # V^-1 and the pairwise gaps of 128 bands at 400 q, was ~30 % of each call)
        ds = bands(s, n=120 if fast else 400, error_bound=False, **_fig2_family(t))
        for row, part in enumerate(("real", "imag")):
            plot_strip_bands(ds, part=part, ax=axes[row, col], colorbar=(col == 2))
        axes[1, col].axhline(0, color="k", lw=0.6)
        axes[0, col].set_title(f"{label} the edge threshold: $k_1^o$ = {t:.3f}", fontsize=9)
        if col:
            axes[0, col].set_ylabel(""), axes[1, col].set_ylabel("")
        parts.append(ds[["omega", "edge_weight"]].expand_dims(ko1_case=[t]))
    axes[1, 0].set_ylim(-0.6, 0.6)
    fig.suptitle(f"honeycomb zigzag strip, width {W}, free edges; edge threshold $k_1^o$ = {t_star:.4f} "
                 f"at $q_\\parallel$ = {abs(float(thr.q_par)):.4f}", fontsize=10)
    fig.tight_layout()
    data = xr.concat(parts, dim="ko1_case", coords="minimal", compat="override").drop_vars(["ko1", "ko2"],
                                                                                           errors="ignore")
    data.attrs = {"threshold": t_star, "threshold_q_par": float(thr.q_par), "width": W}
    return finish(fig, out, "strip_bands_fig2", data)


def _staggered_honeycomb():
    """The honeycomb whose two NNN sublattices carry their own constants (no inversion)."""
    from .lattice import Bond, Lattice
    from .library import honeycomb

    base = honeycomb()
    bonds = [b if b.k == "k1" else Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}") for b in base.bonds]
    return Lattice(base.vectors, base.sites, bonds, name="honeycomb-staggered")


def skin_effect(out: Path, *, fast=False):
    """Non-Hermitian skin effect of a zigzag strip (width 1) of the staggered honeycomb
    (k1 = 1, k1^o = 0.2, k2 = 0.3 on both NNN sublattices, k2^o = 0.4 on A, -0.3 on B: no
    inversion centre). Left: the periodic spectrum D(θ) (lines) and the open-boundary
    spectrum of 40 cells (30 fast; points, free ends). Right: weight per cell of the most localised
    open mode of each spectral winding W present, and the share of modes at the end that
    -sign W predicts. Dense
    eigen-solve (condition numbers up to ~1e10 reported by open_spectrum)."""
    import matplotlib.pyplot as plt

    from .edges import open_spectrum
    from .plotting import plot_complex_spectra
    from .spectra import spectrum
    from .strips import strip

    params = dict(k1=1.0, ko1=0.2, k2A=0.3, k2B=0.3, ko2A=0.4, ko2B=-0.3)
    s = strip(_staggered_honeycomb(), "zigzag", 1)
    theta = np.linspace(0, 2 * np.pi, 200 if fast else 800)  # the Bloch phase q_par |T| once round
    per = spectrum(s, theta / s.period, omega=False, error_bound=False, **params).eigenvalue.values
    op = open_spectrum(s, 30 if fast else 40, winding=True, **params)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    plot_complex_spectra(per, op.eigenvalue.values, ax=a)
    a.legend(fontsize=8, loc="upper center")  # the centre holds the open spectrum on the real axis
    a.set_title(f"periodic vs open ({op.sizes['n']} cells) spectrum", fontsize=9)
    W = op.winding.values
    shown = []
    for w, color in ((-1, "C0"), (1, "C1")):
        idx = np.flatnonzero(W == w)
        if len(idx):
            i = idx[np.argmax(np.abs(op.skin.values[idx]))]
            b.semilogy(op.n.values, op.profile.values[:, i], "o-", ms=3, color=color,
                       label=f"W = {w:+d}: λ = {complex(op.eigenvalue.values[i]):.3f}")
            shown.append(f"W = {w:+d}: {np.mean(np.sign(op.skin.values[idx]) == -w):.0%} of {len(idx)} modes "
                         f"at the {'end' if w < 0 else 'start'}")
    b.set_xlabel("cell n along the strip"), b.set_ylabel(r"weight $|u|^2$ per cell")
    b.legend(fontsize=8)
    b.set_title("; ".join(shown) + " (as -sign W predicts)", fontsize=8)
    fig.tight_layout()
    return finish(fig, out, "skin_effect", op.assign_coords(theta=theta).assign(periodic=(("theta", "pband"), per)))


def _inertial_cases(fast):
    """The two lattices of the inertial figures: triangular (k = 1) and the Fig. 2 honeycomb
    (k1 = 9.6, k2 = 0.4, k2^o = -k1^o/6), with activity k^o/k resp. k1^o/k1."""
    from .library import honeycomb

    act = np.linspace(0, 0.8, 33 if fast else 81)
    return [("triangular", triangular(), dict(stiffness="k", k=1.0), act,
             r"activity $k^o/k$", r"inertia number $mk/\gamma^2$"),
            ("Fig. 2 honeycomb", honeycomb(), dict(stiffness="k1", k1=9.6, k2=0.4, odd={"ko1": 1.0, "ko2": -1 / 6}),
             act, r"activity $k_1^o/k_1$ ($k_2^o = -k_1^o/6$)", r"inertia number $mk_1/\gamma^2$")]


def inertial_phases(out: Path, *, fast=False):
    """Inertial phase diagram: overdamped / underdamped / growing over activity and the
    inertia number m k/γ² (both dimensionless), for the triangular lattice and the Fig. 2
    honeycomb (uniform m, γ = 1).

    Model: :func:`oddbands.inertia.inertial_phase_diagram`, the closed-form exponents of
    m s² + γ s + λ = 0 on an n x n zone grid plus Γ, M, K (n = 16 fast, 24), 33 (81)
    activities x 41 (81) inertia numbers from 1e-3 to 1e3. Colour: share of the zone with
    an oscillating mode; hatched: growing; red line: the closed-form growth threshold
    γ² Re λ = m (Im λ)² minimised over the sampled points; dots: the overdamped limit
    k/(4 max λ) (only at k^o = 0: for any k^o > 0 the K point carries waves).
    """
    import matplotlib.pyplot as plt
    import xarray as xr

    from .inertia import inertial_phase_diagram
    from .plotting import plot_inertial_phases

    inertia = np.geomspace(1e-3, 1e3, 41 if fast else 81)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    parts = []
    for ax, (title, lat, kw, act, xl, yl) in zip(axes, _inertial_cases(fast)):
        ds = inertial_phase_diagram(lat, act, inertia, n=16 if fast else 24, **kw)
        plot_inertial_phases(ds, ax=ax)
        ax.set_title(title), ax.set_xlabel(xl), ax.set_ylabel(yl)
        parts.append(ds.expand_dims(lattice=[lat.name]))
    axes[0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return finish(fig, out, "inertial_phases", xr.concat(parts, dim="lattice", combine_attrs="drop"))


def bands_inertial(out: Path, *, fast=False):
    """Γ–M–K–Γ bands of the triangular lattice at k^o/k = 0.5 (k = 1, γ = 1): overdamped
    (m = 0, ω = -iλ/γ) next to inertial (m = 0.5, ω = is, below the growth threshold
    m_c = 0.889, from oddbands.inertial_stability). Frequencies in units of k/γ. 120 (fast) or 600 path points, exact per
    point (closed-form 2x2 eigenvalues, then the scalar quadratic)."""
    import matplotlib.pyplot as plt

    from .inertia import inertial_bands
    from .plotting import plot_inertial_bands

    n = 120 if fast else 600
    lat = triangular()
    over = bands(lat, "GMKG", n, k=1.0, ko=0.5, gamma=1.0)
    inert = inertial_bands(lat, "GMKG", n, mass=0.5, gamma=1.0, k=1.0, ko=0.5)
    fig, ax = plt.subplots(2, 2, sharex=True, figsize=(8, 5))
    plot_bands(over, part="real", ax=ax[0, 0])
    plot_bands(over, part="imag", ax=ax[1, 0])
    # dots: the mode index follows the sort order, so lines would jump where two modes swap
    plot_inertial_bands(inert, part="real", ax=ax[0, 1], ls="none", marker=".", ms=1.5)
    plot_inertial_bands(inert, part="imag", ax=ax[1, 1], ls="none", marker=".", ms=1.5)
    ax[0, 0].set_title(r"overdamped, $\gamma\dot u = -Du$")
    ax[0, 1].set_title(r"inertial, $m\ddot u + \gamma\dot u = -Du$, $mk/\gamma^2 = 0.5$")
    for a in ax.ravel():
        a.set_ylabel(a.get_ylabel() + r"  [$k/\gamma$]")
        a.axhline(0, color="0.8", lw=0.6, zorder=0)
    fig.suptitle(r"triangular lattice, $k^o/k = 0.5$", fontsize=10)
    fig.tight_layout()
    return finish(fig, out, "bands_inertial", inert)


def generic_two_site():
    """A two-site lattice without inversion symmetry (complex characteristic polynomial):
    rectangular cell a1 = (2, 0), a2 = (0, 1), sites (0, 0) and (1, 1/2), four bond
    families with their own constants (the lattice of issue 10)."""
    from fractions import Fraction

    from .lattice import Bond, Lattice, Site

    sites = [Site("A", (0, 0)), Site("B", (1, Fraction(1, 2)))]
    bonds = [Bond("A", "B", (0, 0), "kd1", "kod1"), Bond("A", "B", (-1, 0), "kd2", "kod2"),
             Bond("A", "B", (0, -1), "kd3", "kod3"), Bond("A", "A", (0, 1), "ka", "koa")]
    return Lattice(((2, 0), (0, 1)), sites, bonds, name="generic-two-site")


#: Constants of the figure's generic lattice.
GENERIC_PARAMS = dict(kd1=1.0, kod1=0.3, kd2=0.5, kod2=-0.2, kd3=0.7, kod3=0.1, ka=0.4, koa=0.6)


def ep_generic(out: Path, *, fast=False):
    """EPs of a generic two-site lattice in the (qx, qy) zone with their charges, and the
    per-eigenvalue error bound on the bands along a line through one of them.

    Left: the phase of the discriminant (colour) on a zone grid (48² fast, 160²) with every
    certified EP of :func:`find_exceptional_points` (charge +1 ▲, -1 ▼, 0 ●). Right: Re λ
    of the two middle bands on a line through a charged EP (top) and their ``error_bound``
    (bottom, log scale), which peaks like δ^(-1/2) toward the EP and stays finite on it.
    """
    import matplotlib.pyplot as plt
    import xarray as xr

    from .bz import bz_grid
    from .exceptional import discriminant_values, find_exceptional_points
    from .spectra import spectrum

    lat, p = generic_two_site(), GENERIC_PARAMS
    eps = find_exceptional_points(lat, ("qx", "qy"), **p)
    grid = bz_grid(lat, 48 if fast else 160)
    disc = discriminant_values(lat, grid.values, **p)
    charged = int(np.flatnonzero(eps.charge.values != 0)[0])
    ep_q = np.array([float(eps.qx[charged]), float(eps.qy[charged])])
    t = np.linspace(-0.25, 0.25, 201 if fast else 801)
    line = xr.DataArray(ep_q + t[:, None] * np.array([1.0, 0.0]), dims=("q", "xy"),
                        coords={"t": ("q", t), "xy": ["x", "y"]})
    ds = spectrum(lat, line, **p)
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(9, 3.8))
    # one cell per grid point, not 25600 scatter markers (~3-5x the drawing time); the grid
    # wraps at the zone edge, so its rows and columns are put in order first (the rectangular
    # cell's reciprocal vectors lie along x and y: axis 0 is qx, axis 1 is qy)
    i, j = np.argsort(grid.values[:, 0, 0]), np.argsort(grid.values[0, :, 1])
    gq, phase = grid.values[i][:, j], np.angle(disc.values)[i][:, j]
    ax0.pcolormesh(gq[..., 0], gq[..., 1], phase, cmap="twilight", shading="nearest", rasterized=True)
    # a mesh pins the axes to its edges: pad them so the labels of EPs near the zone edge
    # stay inside the panel, clear of the tick labels
    lo, hi = gq.reshape(-1, 2).min(axis=0), gq.reshape(-1, 2).max(axis=0)
    pad = 0.1 * (hi - lo)
    ax0.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax0.set_ylim(lo[1] - pad[1], hi[1] + pad[1])
    for c, marker in ((1, "^"), (-1, "v"), (0, "o")):
        sel = eps.charge.values == c
        ax0.scatter(eps.qx.values[sel], eps.qy.values[sel], marker=marker, s=60, facecolor="white",
                    edgecolor="black", label=f"charge {c:+d}" if c else "charge 0", zorder=3)
    _label_close_eps(ax0, eps)
    ax0.set_xlabel("$q_x$")
    ax0.set_ylabel("$q_y$")
    ax0.set_aspect("equal")
    ax0.legend(fontsize=7, loc="upper right")
    ax0.set_title(f"{eps.sizes['ep']} EPs and arg Disc, generic two-site lattice", fontsize=9)
    ax1.remove()
    top = fig.add_subplot(2, 2, 2)
    bottom = fig.add_subplot(2, 2, 4, sharex=top)
    lam = ds.eigenvalue.values
    pair = np.argsort(np.abs(lam - complex(eps.eigenvalue[charged])), axis=-1)[:, :2]
    for b in range(lat.dim):
        top.plot(t, lam[:, b].real, color="0.7", lw=0.8)
    for k in range(2):
        sel_lam = np.take_along_axis(lam, pair[:, k:k + 1], -1)[:, 0]
        sel_err = np.take_along_axis(ds.error_bound.values, pair[:, k:k + 1], -1)[:, 0]
        top.plot(t, sel_lam.real, ".", ms=1.5, color=f"C{k}")
        bottom.semilogy(t, sel_err, color=f"C{k}", lw=0.9)
    top.set_ylabel(r"Re $\lambda$")
    bottom.set_ylabel("error bound")
    bottom.set_xlabel(r"$q_x - q_x^{\rm EP}$ (at $q_y^{\rm EP}$)")
    top.set_title("bands through an EP and their error bound", fontsize=9)
    fig.tight_layout()
    return finish(fig, out, "ep_generic", eps.drop_vars("kind"))


def _label_close_eps(ax, eps, near=0.15):
    """EPs closer than a marker (``near``) would hide one another: say so next to them."""
    pts = np.stack([eps.qx.values, eps.qy.values], axis=-1)
    done = np.zeros(len(pts), bool)
    labelled = 0
    for i in np.argsort(pts[:, 0]):
        if done[i]:
            continue
        group = np.flatnonzero(np.hypot(*(pts - pts[i]).T) < near)
        done[group] = True
        if len(group) > 1:
            charges = ", ".join(f"{int(c):+d}" if c else "0" for c in eps.charge.values[group])
            # neighbouring labels alternate above and below their markers
            ax.annotate(f"{len(group)} EPs ({charges})", pts[group].mean(axis=0),
                        xytext=(0, 9 if labelled % 2 == 0 else -15), textcoords="offset points",
                        ha="center", fontsize=6,
                        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})
            labelled += 1
