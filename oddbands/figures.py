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


def derivation_checks(out: Path, fast=False):
    """The derivation-check report of the paper's printed claims (Markdown + JSON)."""
    from . import checks

    results = checks.check()
    md, js = out / "derivation_checks.md", out / "derivation_checks.json"
    md.write_text(checks.report_markdown(results))
    js.write_text(checks.to_json(results))
    return [md, js]


#: Figures by name, in the order ``oddbands reproduce`` makes them.
FIGURES = {"bands_triangular": bands_triangular, "derivation_checks": derivation_checks}
