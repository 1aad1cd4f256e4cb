"""Figure functions: compute through the public API, then plot. No maths here.

Each takes the output folder and ``fast`` and returns the paths it wrote (PNG + netCDF).
"""
from __future__ import annotations

from pathlib import Path

from . import io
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
    fig.savefig(png, dpi=150)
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
    fig.savefig(png, dpi=150)
    plt.close(fig)
    io.save(xr.Dataset({"critical_ratio": rc.drop_attrs(), "waves": region.astype("int8").drop_attrs()},
                       attrs={"ticks": rc.attrs["ticks"], "tick_labels": rc.attrs["tick_labels"],
                              "ko_over_k_map": 0.5}), nc)
    return [png, nc]


def derivation_checks(out: Path, fast=False):
    """The derivation-check report of the paper's printed claims (Markdown + JSON)."""
    from . import checks

    results = checks.check()
    md, js = out / "derivation_checks.md", out / "derivation_checks.json"
    md.write_text(checks.report_markdown(results))
    js.write_text(checks.to_json(results))
    return [md, js]


#: Figures by name, in the order ``oddbands reproduce`` makes them.
FIGURES = {"bands_triangular": bands_triangular, "fig4b": fig4b, "derivation_checks": derivation_checks}
