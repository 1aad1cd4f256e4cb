"""Figure functions: compute through the public API, then plot. No maths here.

Each takes the output folder and ``fast`` and returns the paths it wrote (PNG + netCDF).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import io
from ._atomic import atomic_path, savefig, write_text
from .library import triangular
from .plotting import plot_bands
from .spectrum import bands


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
    ax1.set_title(r"triangular lattice, $k^o/k = 0.5$")
    fig.tight_layout()
    png, nc = out / "bands_triangular.png", out / "bands_triangular.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    io.save(ds, nc)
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
    fig.tight_layout()
    png, nc = out / "fig4b.png", out / "fig4b.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    io.save(xr.Dataset({"critical_ratio": rc.drop_attrs(), "waves": region.astype("int8").drop_attrs()},
                       attrs={"ticks": rc.attrs["ticks"], "tick_labels": rc.attrs["tick_labels"],
                              "ko_over_k_map": 0.5}), nc)
    return [png, nc]


def _triangular_moduli_of_r():
    """Continuum moduli of the triangular lattice as functions of r = k^o/k (k = 1)."""
    import sympy as sp

    from .cauchy_born import cauchy_born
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
    io.save(data, nc)
    return [png, nc]


def fig4c(out: Path, fast=False):
    """Eigenmode trajectories in shear space (S1 = u², S2 = u³) for the triangular lattice's
    continuum moduli below (k^o = 0), at (k^o/k = 1/√3) and above (k^o/k = 3) the
    exceptional point, over three decay times (60 or 400 samples). Above the EP the two
    modes are complex conjugates and trace the same real spiral."""
    import matplotlib.pyplot as plt
    import xarray as xr

    from .continuum import plane_wave, stiffness_tensor

    m = _triangular_moduli_of_r()
    cases = {"below": 0.0, "at": 1 / np.sqrt(3), "above": 3.0}
    fig, axes = plt.subplots(1, 3, figsize=(9, 3.2), sharex=True, sharey=True)
    data = {}
    for ax, (label, r) in zip(axes, cases.items()):
        K = stiffness_tensor(*(float(m[n](r)) for n in ("B", "mu", "A", "Ko")))
        for mode, color in ((0, "C0"), (1, "C1")):
            pw0 = plane_wave(K, [1.0, 0.0], mode=mode)
            decay = 1 / max(float(np.real(pw0.eigenvalue)), 1e-12)
            t = np.linspace(0, 3 * decay, 60 if fast else 400)
            # amplitude -i: the patch at x = 0 starts at its maximal (real) strain
            pw = plane_wave(K, [1.0, 0.0], mode=mode, t=t, amplitude=-1j)
            S = pw.strain_tau.values[:, 0, 2:]
            ax.plot(S[:, 0], S[:, 1], color=color, lw=1.2)
            data[f"{label}_mode{mode}"] = (("t", "shear"), S)
        ax.set_title(f"{label} the EP: $k^o/k$ = {r:.3g}", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlabel("$S_1$")
    axes[0].set_ylabel("$S_2$")
    fig.tight_layout()
    png, nc = out / "fig4c.png", out / "fig4c.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    io.save(xr.Dataset(data, coords={"shear": ["S1", "S2"]}, attrs={"ratios": list(cases.values())}), nc)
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
    return K, q, xs.shape, pts, t, plane_wave(K, q, t=t, x=pts, amplitude=0.06)


def fig3(out: Path, fast=False):
    """An overdamped odd elastic plane wave (K^o = 1 >> B = μ = 0.02, A = 0, q along x):
    (a) the deformed mesh with strain ellipses, (b) the strain and the stress of one
    material patch in shear space over a period, coloured by time. Continuum plane wave
    only (exact per point); mesh 9 (fast) or 17 lines per wavelength."""
    import matplotlib.pyplot as plt

    K, q, shape, pts, t, pw = _fig3_wave(fast)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6), gridspec_kw={"width_ratios": [2, 1]})
    _draw_mesh(a, pts, shape, pw.displacement.values[0], pw.strain.values[0])
    a.set_title("(a) deformed mesh and strain ellipses")
    S = pw.strain_tau.values[:, 0, 2:]
    T = pw.stress_tau.values[:, 0, 2:]
    sc = b.scatter(S[:, 0], S[:, 1], c=t, cmap="viridis", s=18, marker="o", label="strain")
    b.scatter(T[:, 0] / 2, T[:, 1] / 2, c=t, cmap="viridis", s=18, marker="^", label="stress / 2")
    b.set_aspect("equal"), b.set_xlabel("$S_1$"), b.set_ylabel("$S_2$"), b.legend(fontsize=7)
    b.set_title("(b) one patch over a period")
    fig.colorbar(sc, ax=b, label="t")
    fig.tight_layout()
    png, nc = out / "fig3.png", out / "fig3.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    io.save(pw.drop_vars("eigenvalue").assign_attrs(eigenvalue_re=float(np.real(pw.eigenvalue)),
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
        ax.set_title(f"t = {t[i]:.2f}")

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
    (15 x 8 cells, k1^o step 1, fast; 60 x 30, step 0.5). Points where the sample is
    linearly unstable (free zigzag edges from k1^o ≈ 3.9, the bulk at K beyond 5.71) are
    marked instead of given a ratio. The finite-size deviation is O(1/L) (see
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
    fig, (a, b) = plt.subplots(1, 2, figsize=(8, 3.4), sharex=True)
    for ax, cv, pts, name in ((a, curve["nu"], nu, r"$\nu$"), (b, curve["nu_odd"], nuo, r"$\nu^o$")):
        ax.plot(act_curve, cv, "k-", lw=1.2, label="continuum")
        st = np.array(stable)
        ax.plot(act[st], np.array(pts)[st], "o", color="C0", label=f"{cells[0]}x{cells[1]} sample")
        for xv in act[~st]:
            ax.axvline(xv, color="C3", lw=0.8, ls=":")
        ax.set_xlabel(r"$|2K^o/B|$"), ax.set_ylabel(name)
    a.plot([], [], color="C3", ls=":", label="linearly unstable")
    a.legend(fontsize=7)
    fig.tight_layout()
    png, nc = out / "fig2c.png", out / "fig2c.nc"
    savefig(fig, png, dpi=150)
    plt.close(fig)
    io.save(xr.Dataset({"nu": ("ko1", np.array(nu)), "nu_odd": ("ko1", np.array(nuo)),
                        "stable": ("ko1", np.array(stable)), "activity": ("ko1", act),
                        "curve_nu": ("x", curve["nu"]), "curve_nu_odd": ("x", curve["nu_odd"]),
                        "curve_activity": ("x", act_curve)},
                       coords={"ko1": ko1s, "x": x}, attrs={"cells": list(cells), "k1": k1, "k2": k2}), nc)
    return [png, nc]


def _honeycomb_fig2_moduli(k1, k2):
    """(B, μ, K^o) of the honeycomb as functions of k1^o with k2^o = -k1^o/6 (A = 0)."""
    import sympy as sp

    from .cauchy_born import cauchy_born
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


#: Figures by name, in the order ``oddbands reproduce`` makes them.
FIGURES = {"bands_triangular": bands_triangular, "fig2c": fig2c, "fig3": fig3, "fig3_animation": fig3_animation, "fig4a": fig4a,
           "fig4b": fig4b, "fig4c": fig4c, "derivation_checks": derivation_checks}
