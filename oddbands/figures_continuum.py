"""Figures of the continuum theory: the Fig. 4a phase diagram, the Fig. 4c eigenmode
trajectories and the Fig. 3 plane wave (mesh, shear-space orbit, animation).

As in :mod:`oddbands.figures`: compute through the public API, then plot.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ._atomic import atomic_path
from ._figure_output import finish
from .continuum import deformation_gradient
from .library import triangular
from .moduli import moduli_function


def fig4a(out: Path, *, fast=False):
    """Phase diagram of the overdamped isotropic odd solid in the (K^o, A)/(B/2) plane at
    μ/(B/2) = 1, with the exceptional-point and instability lines and the line the
    triangular lattice traces as k^o/k varies (its moduli from Cauchy–Born).

    Model: the continuum closed form only (exact per grid point); the region map on a
    161 x 121 (fast) or 641 x 481 grid, the lines analytic.
    """
    import matplotlib.pyplot as plt

    from .continuum import exceptional_line, instability_line, phase_diagram

    mu_t = 1.0
    Kt = np.linspace(-2.5, 2.5, 161 if fast else 641)
    At = np.linspace(-4.0, 4.0, 121 if fast else 481)
    pd = phase_diagram(Kt, At, mu_t)
    r = np.linspace(-2.5, 2.5, 201)
    B, A, Ko = moduli_function(triangular(), ("B", "A", "Ko"), {"ko": 1}, k=1)(r)  # k^o = r k, k = 1
    tri_K, tri_A = 2 * Ko / B, 2 * A / B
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
    return finish(fig, out, "fig4a", pd.assign(triangular_Ko=("r", tri_K), triangular_A=("r", tri_A)).assign_coords(r=r))


def fig4c(out: Path, *, fast=False):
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
    moduli = moduli_function(lat, ("B", "mu", "A", "Ko"), {"ko": 1}, k=1)  # k^o = r k, k = 1
    cases = {"below": 0.0, "at": 1 / np.sqrt(3), "above": 3.0}
    Ks = {label: stiffness_tensor(*(float(v) for v in moduli(r))) for label, r in cases.items()}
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
    data = xr.Dataset(data, coords={"shear": ["S1", "S2"], "t": t},
                      attrs={"ratios": list(cases.values()), "time_unit": "gamma/k", "eta": eta})
    return finish(fig, out, "fig4c", data, bbox_inches="tight")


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


def fig3(out: Path, *, fast=False):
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
    data = pw.drop_vars("eigenvalue").assign_attrs(eigenvalue_re=float(np.real(pw.eigenvalue)),
                                                   eigenvalue_im=float(np.imag(pw.eigenvalue)))
    return finish(fig, out, "fig3", data)


def _mesh_segments(pts, shape, disp, grad):
    """Polylines of the reference mesh, the deformed mesh and the strain ellipses (every
    second interior particle, radius 0.03): three lists of (n, 2) arrays."""
    X = (pts + disp).reshape(shape + (2,))
    P = pts.reshape(shape + (2,))
    ref = [P[k] for k in range(shape[0])] + [P[:, k] for k in range(shape[1])]
    deformed = [X[k] for k in range(shape[0])] + [X[:, k] for k in range(shape[1])]
    circle = np.stack([np.cos(np.linspace(0, 2 * np.pi, 40)), np.sin(np.linspace(0, 2 * np.pi, 40))])
    G = grad.reshape(shape + (2, 2))
    ellipses = [X[i, j] + (0.03 * deformation_gradient(G[i, j]) @ circle).T  # the strain ellipse
                for i in range(1, shape[0] - 1, 2) for j in range(1, shape[1] - 1, 2)]
    return ref, deformed, ellipses


#: Line styles of the mesh drawing: reference mesh, deformed mesh, strain ellipses.
_MESH_STYLE = ({"color": "0.85", "lw": 0.6}, {"color": "k", "lw": 1.0}, {"color": "C3", "lw": 0.8})


def _draw_mesh(ax, pts, shape, disp, grad):
    """Draw the mesh on ``ax`` as three line collections (one artist each, not one per
    line: the animation redraws them every frame) and return them."""
    from matplotlib.collections import LineCollection

    cols = [LineCollection(seg, **style) for seg, style in zip(_mesh_segments(pts, shape, disp, grad), _MESH_STYLE)]
    for c in cols:
        ax.add_collection(c)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xticks([]), ax.set_yticks([])
    return cols


def fig3_animation(out: Path, *, fast=False):
    """A GIF of the Fig. 3 wave over one period (8 or 40 frames)."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    K, q, shape, pts, t, pw = _fig3_wave(fast)
    fig, ax = plt.subplots(figsize=(6, 3.2))
    cols = _draw_mesh(ax, pts, shape, pw.displacement.values[0], pw.strain.values[0])
    # fixed limits over the whole period: the frames do not jump as the mesh moves
    every = np.concatenate([np.concatenate(_mesh_segments(pts, shape, pw.displacement.values[i], pw.strain.values[i])[1])
                            for i in range(len(t))])
    pad = 0.05 * (every.max(axis=0) - every.min(axis=0))
    ax.set_xlim(every[:, 0].min() - pad[0], every[:, 0].max() + pad[0])
    ax.set_ylim(every[:, 1].min() - pad[1], every[:, 1].max() + pad[1])

    def frame(i):
        for c, seg in zip(cols, _mesh_segments(pts, shape, pw.displacement.values[i], pw.strain.values[i])):
            c.set_segments(seg)
        ax.set_title(f"$t/T$ = {t[i] / pw.attrs['period']:.3f}")
        return cols

    anim = FuncAnimation(fig, frame, frames=len(t))
    gif = out / "fig3.gif"
    with atomic_path(gif) as tmp:  # Pillow picks GIF from the temporary name's suffix
        anim.save(tmp, writer=PillowWriter(fps=10))
    plt.close(fig)
    return [gif]
