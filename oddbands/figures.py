"""Figure functions: compute through the public API, then plot. No maths here.

Each takes the output folder and ``fast`` and returns the paths it wrote (PNG + netCDF).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import storage
from ._atomic import atomic_path, savefig, write_text
from .library import triangular
from .plotting import plot_bands
from .spectra import bands


def bands_triangular(out: Path, fast=False):
    """Γ–M–K–Γ bands of the triangular lattice at k^o/k = 0.5 (k = 1, γ = 1).

    Resolution: 120 points (fast) or 600; the closed-form 2x2 eigenvalues are exact to
    round-off at every point, so resolution only sets how smooth the curve looks.
    """
    import matplotlib.pyplot as plt

    ds = bands(triangular(), "GMKG", 120 if fast else 600, k=1.0, ko=0.5)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(5, 5))
    plot_bands(ds, part="real", ax=ax1)
    plot_bands(ds, part="imag", ax=ax2)
    ax1.set_ylabel(r"Re $\omega$ ($k/\gamma$)"), ax2.set_ylabel(r"Im $\omega$ ($k/\gamma$)")
    ax2.set_xlabel(r"wavevector $\mathbf{q}$ (lattice spacing $a = 1$)")
    ax1.set_title(r"triangular lattice, $k^o/k = 0.5$")
    fig.tight_layout()
    png, nc = out / "bands_triangular.png", out / "bands_triangular.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    storage.save(ds, nc)
    return [png, nc]


def fig4b(out: Path, fast=False):
    """Threshold r_c = |k^o/k| for waves along Γ–M–K–Γ of the triangular lattice, with an
    inset map of the zone where waves propagate at k^o/k = 0.5 (dashed line).

    Model: the 2x2 triangular D(q) only; r_c from Brent roots of the stable discriminant
    (round-off accuracy at every point); the map on an n x n zone grid (n = 64 fast, 256),
    exact per point. 100 (fast) or 400 path points.
    """
    import matplotlib.pyplot as plt
    import xarray as xr

    from .bz import brillouin_zone
    from .exceptional import critical_ratio, wave_region
    from .plotting import plot_along_path, plot_zone_map

    lat = triangular()
    rc = critical_ratio(lat, "GMKG", k=1.0)
    if not fast:
        from .bz import bz_path
        rc = critical_ratio(lat, bz_path(lat, "GMKG", 400), k=1.0)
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
    png, nc = out / "fig4b.png", out / "fig4b.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    storage.save(xr.Dataset({"critical_ratio": rc.drop_attrs(), "waves": region.astype("int8").drop_attrs()},
                       attrs={"ticks": rc.attrs["ticks"], "tick_labels": rc.attrs["tick_labels"],
                              "ko_over_k_map": 0.5}), nc)
    return [png, nc]


def _triangular_moduli_of_r():
    """Continuum moduli of the triangular lattice as functions of r = k^o/k (k = 1)."""
    import sympy as sp

    from .moduli import cauchy_born
    from .symbolic import parameter_symbol

    m = cauchy_born(triangular()).moduli
    r = sp.Symbol("r")
    subs = {parameter_symbol("k"): 1, parameter_symbol("ko"): r}
    return {name: sp.lambdify(r, m[name].subs(subs)) for name in ("B", "mu", "A", "Ko")}


def fig4a(out: Path, fast=False):
    """Phase diagram of the overdamped isotropic odd solid in the (K^o, A)/(B/2) plane at
    μ/(B/2) = 1, with the exceptional-point and instability lines and the line the
    triangular lattice traces as k^o/k varies (its moduli from Cauchy–Born).

    Model: the continuum closed form only (exact per grid point); the region map on a
    161 x 121 (fast) or 641 x 481 grid, the lines analytic.
    """
    import matplotlib.pyplot as plt
    import xarray as xr

    from .continuum import exceptional_line, instability_line, phase_diagram

    mu_t = 1.0
    Kt = np.linspace(-2.5, 2.5, 161 if fast else 641)
    At = np.linspace(-4.0, 4.0, 121 if fast else 481)
    pd = phase_diagram(Kt, At, mu_t)
    m = _triangular_moduli_of_r()
    r = np.linspace(-2.5, 2.5, 201)
    B = m["B"](r) * np.ones_like(r)
    tri_K, tri_A = 2 * m["Ko"](r) / B, 2 * m["A"](r) / B
    kk = Kt[Kt != 0]
    fig, ax = plt.subplots(figsize=(5, 4.2))
    ax.pcolormesh(Kt, At, pd.region.values, cmap=plt.matplotlib.colors.ListedColormap(["white", "0.8", "#f4c7c3"]),
                  vmin=-0.5, vmax=2.5, shading="nearest")
    for branch in (kk[kk > 0], kk[kk < 0]):
        ax.plot(branch, exceptional_line(branch), color="C3", lw=1.5)
        ax.plot(branch, instability_line(branch, mu_t), color="k", lw=1.0, ls=":")
    ax.plot(tri_K, tri_A, "k--", lw=1)
    ax.set_xlim(Kt[0], Kt[-1]), ax.set_ylim(At[0], At[-1])
    ax.set_xlabel(r"$K^o/(B/2)$"), ax.set_ylabel(r"$A/(B/2)$")
    ax.set_title(r"white: overdamped, grey: waves, red: unstable ($\mu = B/2$)", fontsize=8)
    fig.tight_layout()
    png, nc = out / "fig4a.png", out / "fig4a.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    data = pd.assign(triangular_Ko=("r", tri_K), triangular_A=("r", tri_A)).assign_coords(r=r)
    storage.save(data, nc)
    return [png, nc]


def fig4c(out: Path, fast=False):
    """Eigenmode trajectories in shear space (S1 = u², S2 = u³) for the triangular lattice's
    continuum moduli below (k^o = 0), at (k^o/k = 1/√3) and above (k^o/k = 3) the
    exceptional point (q = 1/a along x, γ = 1 so η = nγ/V and times are in γ/k), over three
    decay times of the slowest mode of all panels (60 or 400 samples), coloured by time
    with arrowheads in the sense of travel. Where the two modes' trajectories coincide (at
    the EP: one eigenvector; above it: a complex-conjugate pair, one real trajectory) the
    panel draws one curve and says so."""
    import matplotlib.pyplot as plt
    import xarray as xr
    from matplotlib.lines import Line2D

    from .continuum import plane_wave, stiffness_tensor
    from .conventions import eta_from_gamma
    from .plotting import plot_trajectory

    lat = triangular()
    eta = eta_from_gamma(1.0, lat.n_sites, float(lat.area))
    m = _triangular_moduli_of_r()
    cases = {"below": 0.0, "at": 1 / np.sqrt(3), "above": 3.0}
    Ks = {label: stiffness_tensor(*(float(m[n](r)) for n in ("B", "mu", "A", "Ko"))) for label, r in cases.items()}
    lams = {(label, mode): complex(plane_wave(K, [1.0, 0.0], mode=mode, eta=eta).eigenvalue)
            for label, K in Ks.items() for mode in (0, 1)}
    t_max = 3 * eta / min(lam.real for lam in lams.values())  # modes go as exp(-λt/η)
    t = np.linspace(0, t_max, 60 if fast else 400)
    norm = plt.Normalize(0, t_max)
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.6), sharex=True, sharey=True)
    data = {}
    for ax, (label, r) in zip(axes, cases.items()):
        S = []
        for mode in (0, 1):
            # amplitude -i: the patch at x = 0 starts at its maximal (real) strain
            pw = plane_wave(Ks[label], [1.0, 0.0], mode=mode, t=t, amplitude=-1j, eta=eta)
            S.append(pw.strain_tau.values[:, 0, 2:])
            data[f"{label}_mode{mode}"] = (("t", "shear"), S[-1])
        # the EP's eigenvectors agree to ~sqrt(machine ε) only: compare at 1e-6 of the orbit's size
        same = np.allclose(S[0], S[1], rtol=0, atol=1e-6 * np.abs(S[0]).max())
        plot_trajectory(S[0], t, ax=ax, norm=norm)
        if not same:
            plot_trajectory(S[1], t, ax=ax, norm=norm, lw=2.2)
            ax.plot(S[1][:, 0], S[1][:, 1], color="white", lw=1.0, ls=(0, (2, 2)))  # mode 2: dashed
        for s in S[: 1 if same else 2]:
            ax.plot(*s[0], "ko", ms=4)
        if same:
            why = ("one eigenvector (exceptional point)" if abs(lams[(label, 0)].imag) < 1e-6 * abs(lams[(label, 0)])
                   else "complex-conjugate pair:\none real trajectory")
            ax.text(0.97, 0.97, f"modes 1 and 2 coincide:\n{why}", transform=ax.transAxes, fontsize=7,
                    va="top", ha="right")
        ax.set_title(f"{label} the EP: $k^o/k$ = {r:.3g}", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlabel("$S_1$ (strain $u^2$)")
    axes[0].set_ylabel("$S_2$ (strain $u^3$)")
    axes[0].set_ylim(-0.35, 1.5)  # head room for the panels' notes
    fig.legend(handles=[Line2D([], [], color="0.3", label="mode 1 (slower)"),
                            Line2D([], [], color="0.3", lw=2.2, ls=(0, (2, 1)), label="mode 2"),
                            Line2D([], [], color="k", marker="o", ls="", ms=4, label="$t = 0$")],
               fontsize=8, loc="lower center", ncol=3, bbox_to_anchor=(0.45, -0.06))
    fig.colorbar(axes[0].collections[-1], ax=axes, label=r"time $t$ ($\gamma/k$)", shrink=0.85)
    png, nc = out / "fig4c.png", out / "fig4c.nc"
    savefig(fig, png, dpi=150, bbox_inches="tight")
    plt.close(fig)
    storage.save(xr.Dataset(data, coords={"shear": ["S1", "S2"], "t": t},
                       attrs={"ratios": list(cases.values()), "time_unit": "gamma/k", "eta": eta}), nc)
    return [png, nc]


def _fig3_wave(fast):
    from .continuum import plane_wave, stiffness_tensor

    K = stiffness_tensor(0.02, 0.02, 0.0, 1.0)  # K^o >> B, μ, A = 0
    q = np.array([2 * np.pi, 0.0])  # wavelength 1
    n = 9 if fast else 17
    xs, ys = np.meshgrid(np.linspace(0, 2, 2 * n - 1), np.linspace(0, 1, n), indexing="ij")
    pts = np.stack([xs.ravel(), ys.ravel()], axis=-1)
    probe = plane_wave(K, q, amplitude=0.06)
    period = 2 * np.pi / abs(float(np.imag(probe.eigenvalue)))
    t = np.linspace(0, period, 8 if fast else 40, endpoint=False)
    return K, q, xs.shape, pts, t, plane_wave(K, q, t=t, x=pts, amplitude=0.06).assign_attrs(period=period)


def fig3(out: Path, fast=False):
    """An overdamped odd elastic plane wave (K^o = 1 >> B = μ = 0.02, A = 0, q along x,
    wavelength 1, η = 1): (a) the deformed mesh with strain ellipses; (b) the strain and the
    stress of one material patch in shear space over a period (time by colour *and* by the
    marked t = 0 and T/4 points and arrowheads); (c) their S1 components against t/T, where
    the quarter-period lag is read off the peaks. Continuum plane wave only (exact per
    point); mesh 9 (fast) or 17 lines per wavelength."""
    import matplotlib.pyplot as plt

    from .continuum import plane_wave
    from .plotting import plot_trajectory

    K, q, shape, pts, t, pw = _fig3_wave(fast)
    period = pw.attrs["period"]
    patch = plane_wave(K, q, t=np.linspace(0, 1.25 * period, 1001), amplitude=0.06)  # the patch at x = 0
    tau = patch.time.values / period
    S = patch.strain_tau.values[:, 0, 2:]
    T = patch.stress_tau.values[:, 0, 2:] / 2
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(13, 3.8), gridspec_kw={"width_ratios": [2, 1.05, 1.1]})
    _draw_mesh(a, pts, shape, pw.displacement.values[0], pw.strain.values[0])
    a.set_title("(a) deformed mesh and strain ellipses, $t = 0$")
    norm = plt.Normalize(0, 1)
    one = tau <= 1
    plot_trajectory(S[one], tau[one], ax=b, norm=norm, arrows=3)
    plot_trajectory(T[one], tau[one], ax=b, norm=norm, arrows=3, lw=2.4)
    b.plot(T[one, 0], T[one, 1], color="white", lw=1.0, ls=(0, (2, 2)))  # stress: dashed
    quarter = int(np.argmin(np.abs(tau - 0.25)))
    for X, name in ((S, "strain"), (T, "stress")):
        b.plot([0, X[0, 0]], [0, X[0, 1]], color="k", lw=0.8)
        b.plot(*X[0], "ko", ms=4)
        b.plot(*X[quarter], "ks", ms=4, mfc="white")
        b.text(*(0.55 * X[0]), name, fontsize=7, ha="center", va="center", rotation=np.degrees(np.arctan2(*X[0][::-1])),
               bbox={"fc": "white", "ec": "none", "pad": 0.5})
    b.set_aspect("equal"), b.set_xlabel("$S_1$ ($u^2$, $\\sigma^2/2$)"), b.set_ylabel("$S_2$ ($u^3$, $\\sigma^3/2$)")
    b.set_title("(b) one patch: strain —, stress/2 - -", fontsize=9)
    b.plot([], [], "ko", ms=4, label="$t = 0$"), b.plot([], [], "ks", ms=4, mfc="white", label="$t = T/4$")
    b.legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.2, 0.15))
    fig.colorbar(b.collections[-1], ax=b, label="$t/T$", shrink=0.8)
    c.plot(tau, S[:, 0] / np.abs(S[:, 0]).max(), "k-", label="strain $u^2$")
    c.plot(tau, T[:, 0] / np.abs(T[:, 0]).max(), "k--", label="stress $\\sigma^2$")
    t_strain = tau[np.argmax(np.where(one, S[:, 0], -np.inf))]  # the strain's peak, then the stress's next one
    t_stress = tau[np.argmax(np.where(tau > t_strain, T[:, 0], -np.inf))]
    for tv in (t_strain, t_stress):
        c.axvline(tv, color="0.6", lw=0.8)
    c.annotate("", xy=(t_stress, 1.08), xytext=(t_strain, 1.08), arrowprops={"arrowstyle": "<->", "lw": 0.8})
    c.text((t_strain + t_stress) / 2, 1.12, f"stress lags by {t_stress - t_strain:.2f} T", ha="center", fontsize=8)
    c.set_ylim(-1.15, 1.3), c.set_xlim(0, tau[-1])
    c.set_xlabel("$t/T$ (period $T = 2\\pi/\\omega$)"), c.set_ylabel("shear component / its amplitude")
    c.set_title("(c) $S_1$ of strain and stress", fontsize=9)
    c.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    png, nc = out / "fig3.png", out / "fig3.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    storage.save(pw.drop_vars("eigenvalue").assign_attrs(eigenvalue_re=float(np.real(pw.eigenvalue)),
                                                    eigenvalue_im=float(np.imag(pw.eigenvalue))), nc)
    return [png, nc]


def _draw_mesh(ax, pts, shape, disp, grad):
    X = (pts + disp).reshape(shape + (2,))
    P = pts.reshape(shape + (2,))
    for k in range(shape[0]):
        ax.plot(P[k, :, 0], P[k, :, 1], color="0.85", lw=0.6)
        ax.plot(X[k, :, 0], X[k, :, 1], color="k", lw=1.0)
    for k in range(shape[1]):
        ax.plot(P[:, k, 0], P[:, k, 1], color="0.85", lw=0.6)
        ax.plot(X[:, k, 0], X[:, k, 1], color="k", lw=1.0)
    circle = np.stack([np.cos(np.linspace(0, 2 * np.pi, 40)), np.sin(np.linspace(0, 2 * np.pi, 40))])
    G = grad.reshape(shape + (2, 2))
    for i in range(1, shape[0] - 1, 2):
        for j in range(1, shape[1] - 1, 2):
            F = np.eye(2) + G[i, j].T  # a circle mapped by x_n -> x_n + x_m u_mn
            e = 0.03 * F @ circle
            ax.plot(X[i, j, 0] + e[0], X[i, j, 1] + e[1], color="C3", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xticks([]), ax.set_yticks([])


def fig3_animation(out: Path, fast=False):
    """A GIF of the Fig. 3 wave over one period (8 or 40 frames)."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    K, q, shape, pts, t, pw = _fig3_wave(fast)
    fig, ax = plt.subplots(figsize=(6, 3.2))

    def frame(i):
        ax.clear()
        _draw_mesh(ax, pts, shape, pw.displacement.values[i], pw.strain.values[i])
        ax.set_title(f"$t/T$ = {t[i] / pw.attrs['period']:.3f}")

    anim = FuncAnimation(fig, frame, frames=len(t))
    gif = out / "fig3.gif"
    with atomic_path(gif) as tmp:  # Pillow picks GIF from the temporary name's suffix
        anim.save(tmp, writer=PillowWriter(fps=10))
    plt.close(fig)
    return [gif]


def fig2c(out: Path, fast=False):
    """Poisson ratio ν and odd ratio ν^o against the activity |2K^o/B| (Fig. 2c): continuum
    curves (Methods Eqs. Pois, Oddrat with the Cauchy–Born moduli of the Fig. 2 honeycomb,
    k1 = 9.6, k2 = 0.4, k1^o = -6 k2^o) and static uniaxial compressions of open samples
    (15 x 8 cells, k1^o step 1, fast; 60 x 30, step 0.5). Shaded: where the semi-infinite
    free zigzag edge (the samples' sides; :func:`oddbands.edge_threshold`, extrapolated in
    width) and the bulk (:func:`oddbands.bulk_threshold`, at K) are linearly unstable. The
    finite sample's own threshold is bracketed by its sampled points (its finite edges
    cannot host the q_par = π mode exactly, so it holds a little beyond the edge threshold);
    the legend states it. The finite-size deviation is O(1/L) (see
    oddbands.dynamics.uniaxial_compression)."""
    import matplotlib.pyplot as plt
    import xarray as xr

    from .continuum import poisson_ratios
    from .dynamics import LinearlyUnstable, uniaxial_compression
    from .library import honeycomb

    lat = honeycomb()
    k1, k2 = 9.6, 0.4
    mods = _honeycomb_fig2_moduli(k1, k2)
    x = np.linspace(0, 6, 301)
    B, mu, Ko = mods(x)
    curve = poisson_ratios(B, mu, Ko)
    cells = (15, 8) if fast else (60, 30)
    ko1s = np.arange(0, 6.01, 1.0 if fast else 0.5)
    nu, nuo, stable = [], [], []
    for ko1 in ko1s:
        try:
            r = uniaxial_compression(lat, cells, k1=k1, k2=k2, ko1=float(ko1), ko2=-float(ko1) / 6)
            nu.append(float(r.nu)), nuo.append(float(r.nu_odd)), stable.append(True)
        except LinearlyUnstable:
            nu.append(np.nan), nuo.append(np.nan), stable.append(False)
    act = np.abs(2 * mods(ko1s)[2] / mods(ko1s)[0])
    act_curve = np.abs(2 * Ko / B)
    from .edges import bulk_threshold, edge_threshold

    # the unstable ranges from the computed thresholds: the semi-infinite free zigzag edge
    # (the sample's sides) and the bulk (at K)
    edge = edge_threshold(lat, "zigzag", _fig2_family, (3.0, 6.0), n_q=24, xtol=1e-7,
                          widths=(4, 6, 8) if fast else None)
    bulk = bulk_threshold(lat, _fig2_family, (4.0, 7.0), n=24, n_scan=4, xtol=1e-7)
    t_edge, t_bulk = float(edge.value), float(bulk["value"])
    x_edge, x_bulk = (float(np.abs(2 * mods(t)[2] / mods(t)[0])) for t in (t_edge, t_bulk))
    st = np.array(stable)
    last_ok = ko1s[st].max() if st.any() else np.nan
    first_bad = ko1s[~st].min() if (~st).any() else np.nan
    fig, (a, b) = plt.subplots(1, 2, figsize=(8.4, 3.6), sharex=True)
    for ax, cv, pts, name in ((a, curve["nu"], nu, r"$\nu$"), (b, curve["nu_odd"], nuo, r"$\nu^o$")):
        ax.axvspan(x_edge, x_bulk, color="#f4c7c3", lw=0,
                   label=f"free zigzag edge unstable ($k_1^o$ > {t_edge:.3f})")
        ax.axvspan(x_bulk, act_curve.max(), color="#d98880", lw=0, label=f"bulk unstable ($k_1^o$ > {t_bulk:.3f})")
        ax.plot(act_curve, cv, "k-", lw=1.2, label="continuum")
        ax.plot(act[st], np.array(pts)[st], "o", color="C0",
                label=f"{cells[0]}x{cells[1]} sample (stable to $k_1^o$ = {last_ok:g}, unstable from {first_bad:g})")
        ax.set_xlabel(r"activity $|2K^o/B|$"), ax.set_ylabel(name)
        ax.set_xlim(0, act_curve.max())
    a.legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    png, nc = out / "fig2c.png", out / "fig2c.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    storage.save(xr.Dataset({"nu": ("ko1", np.array(nu)), "nu_odd": ("ko1", np.array(nuo)),
                        "stable": ("ko1", np.array(stable)), "activity": ("ko1", act),
                        "curve_nu": ("x", curve["nu"]), "curve_nu_odd": ("x", curve["nu_odd"]),
                        "curve_activity": ("x", act_curve)},
                       coords={"ko1": ko1s, "x": x}, attrs={"cells": list(cells), "k1": k1, "k2": k2,
                                                            "edge_threshold": t_edge,
                                                            "edge_threshold_error": float(edge.error),
                                                            "bulk_threshold": t_bulk}), nc)
    return [png, nc]


def _fig2_family(t):
    """The Fig. 2 honeycomb family: k1 = 9.6, k2 = 0.4, k1^o = t, k2^o = -t/6."""
    return dict(k1=9.6, k2=0.4, ko1=float(t), ko2=-float(t) / 6)


def strip_bands_fig2(out: Path, fast=False):
    """Zigzag strip of the Fig. 2 honeycomb (width 16 cells, 10 fast; free edges): Re ω and Im ω
    against q_par below, at and above its edge threshold k1^o = t* (from
    :func:`oddbands.edge_threshold` at that width), coloured by the edge weight (fraction
    of |u|² within two cell widths of an edge). Im ω > 0 grows. 120 (fast) or 400 q_par
    points; each eigenvalue exact to round-off."""
    import matplotlib.pyplot as plt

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
        ds = bands(s, n=120 if fast else 400, **_fig2_family(t))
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
    png, nc = out / "strip_bands_fig2.png", out / "strip_bands_fig2.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    import xarray as xr

    data = xr.concat(parts, dim="ko1_case", coords="minimal", compat="override").drop_vars(["ko1", "ko2"],
                                                                                           errors="ignore")
    data.attrs = {"threshold": t_star, "threshold_q_par": float(thr.q_par), "width": W}
    storage.save(data, nc)
    return [png, nc]


def _staggered_honeycomb():
    """The honeycomb whose two NNN sublattices carry their own constants (no inversion)."""
    from .lattice import Bond, Lattice
    from .library import honeycomb

    base = honeycomb()
    bonds = [b if b.k == "k1" else Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}") for b in base.bonds]
    return Lattice(base.vectors, base.sites, bonds, name="honeycomb-staggered")


def skin_effect(out: Path, fast=False):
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
    from .strips import strip, strip_matrix

    params = dict(k1=1.0, ko1=0.2, k2A=0.3, k2B=0.3, ko2A=0.4, ko2B=-0.3)
    s = strip(_staggered_honeycomb(), "zigzag", 1)
    theta = np.linspace(0, 2 * np.pi, 200 if fast else 800)
    from .spectra import eig_sorted

    per = eig_sorted(strip_matrix(s, theta / s.period, **params))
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
    png, nc = out / "skin_effect.png", out / "skin_effect.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    storage.save(op.assign_coords(theta=theta).assign(periodic=(("theta", "pband"), per)), nc)
    return [png, nc]


def _honeycomb_fig2_moduli(k1, k2):
    """(B, μ, K^o) of the honeycomb as functions of k1^o with k2^o = -k1^o/6 (A = 0)."""
    import sympy as sp

    from .moduli import cauchy_born
    from .library import honeycomb
    from .symbolic import parameter_symbol

    m = cauchy_born(honeycomb()).moduli
    x = sp.Symbol("x")
    subs = {parameter_symbol("k1"): k1, parameter_symbol("k2"): k2, parameter_symbol("ko1"): x,
            parameter_symbol("ko2"): -x / 6}
    fs = [sp.lambdify(x, m[n].subs(subs)) for n in ("B", "mu", "Ko")]
    return lambda v: tuple(np.broadcast_to(f(v), np.shape(v)).astype(float) for f in fs)


def derivation_checks(out: Path, fast=False):
    """The derivation-check report of the paper's printed claims (Markdown + JSON)."""
    from . import checks

    results = checks.check()
    md, js = out / "derivation_checks.md", out / "derivation_checks.json"
    write_text(md, checks.report_markdown(results))
    write_text(js, checks.to_json(results))
    return [md, js]


def _inertial_cases(fast):
    """The two lattices of the inertial figures: triangular (k = 1) and the Fig. 2 honeycomb
    (k1 = 9.6, k2 = 0.4, k2^o = -k1^o/6), with activity k^o/k resp. k1^o/k1."""
    from .library import honeycomb

    act = np.linspace(0, 0.8, 33 if fast else 81)
    return [("triangular", triangular(), dict(stiffness="k", k=1.0), act,
             r"activity $k^o/k$", r"inertia number $mk/\gamma^2$"),
            ("Fig. 2 honeycomb", honeycomb(), dict(stiffness="k1", k1=9.6, k2=0.4, odd={"ko1": 1.0, "ko2": -1 / 6}),
             act, r"activity $k_1^o/k_1$ ($k_2^o = -k_1^o/6$)", r"inertia number $mk_1/\gamma^2$")]


def inertial_phases(out: Path, fast=False):
    """Inertial phase diagram: overdamped / underdamped / growing over activity and the
    inertia number m k/γ² (both dimensionless), for the triangular lattice and the Fig. 2
    honeycomb (uniform m, γ = 1).

    Model: :func:`oddbands.inertial_phase_diagram`, the closed-form exponents of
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
    png, nc = out / "inertial_phases.png", out / "inertial_phases.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    merged = xr.concat(parts, dim="lattice", combine_attrs="drop")
    storage.save(merged, nc)
    return [png, nc]


def bands_inertial(out: Path, fast=False):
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
    png, nc = out / "bands_inertial.png", out / "bands_inertial.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    storage.save(inert, nc)
    return [png, nc]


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


def ep_generic(out: Path, fast=False):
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
    ax0.scatter(grid.values[..., 0].ravel(), grid.values[..., 1].ravel(), c=np.angle(disc.values).ravel(),
                cmap="twilight", s=2, rasterized=True)
    for c, marker in ((1, "^"), (-1, "v"), (0, "o")):
        sel = eps.charge.values == c
        ax0.scatter(eps.qx.values[sel], eps.qy.values[sel], marker=marker, s=60, facecolor="white",
                    edgecolor="black", label=f"charge {c:+d}" if c else "charge 0", zorder=3)
    # EPs closer than a marker would hide one another: say so next to them
    pts = np.stack([eps.qx.values, eps.qy.values], axis=-1)
    near = 0.15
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
            ax0.annotate(f"{len(group)} EPs ({charges})", pts[group].mean(axis=0),
                         xytext=(0, 9 if labelled % 2 == 0 else -15), textcoords="offset points",
                         ha="center", fontsize=6,
                         bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})
            labelled += 1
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
    png, nc = out / "ep_generic.png", out / "ep_generic.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    storage.save(eps.drop_vars("kind"), nc)
    return [png, nc]




#: Figures by name, in the order ``oddbands reproduce`` makes them.
FIGURES = {"bands_triangular": bands_triangular, "fig2c": fig2c, "fig3": fig3, "fig3_animation": fig3_animation, "fig4a": fig4a,
           "fig4b": fig4b, "fig4c": fig4c, "derivation_checks": derivation_checks}
FIGURES["inertial_phases"] = inertial_phases
FIGURES["bands_inertial"] = bands_inertial
FIGURES.update(strip_bands_fig2=strip_bands_fig2, skin_effect=skin_effect)  # issue 14
FIGURES["ep_generic"] = ep_generic
