"""Figure functions: compute through the public API, then plot. No maths here.

Each takes the output folder and ``fast`` and returns the paths it wrote (PNG + netCDF).
This module holds the registry :data:`FIGURES` (what ``oddbands reproduce`` makes, in order)
and the two simplest figures; the others live by what they compute on in
:mod:`oddbands.figures_continuum` and :mod:`oddbands.figures_lattice` and are re-exported here
(a ``figures/`` package would clash with the top-level ``figures/`` folder of PNGs).
"""
from __future__ import annotations

from pathlib import Path

from ._atomic import write_text
from ._figure_output import finish
from .figures_continuum import fig3, fig3_animation, fig4a, fig4c
from .figures_lattice import (GENERIC_PARAMS, bands_inertial, ep_generic, fig2c, fig4b, generic_two_site,  # noqa: F401
                              inertial_phases, skin_effect, strip_bands_fig2)
from .library import triangular
from .plotting import plot_bands
from .spectra import bands


def bands_triangular(out: Path, *, fast=False):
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
    return finish(fig, out, "bands_triangular", ds)


def derivation_checks(out: Path, *, fast=False):
    """The derivation-check report of the paper's printed claims (Markdown + JSON)."""
    from . import checks

    results = checks.check()
    md, js = out / "derivation_checks.md", out / "derivation_checks.json"
    write_text(md, checks.report_markdown(results))
    write_text(js, checks.to_json(results))
    return [md, js]


#: Figures by name, in the order ``oddbands reproduce`` makes them.
FIGURES = {"bands_triangular": bands_triangular, "fig2c": fig2c, "fig3": fig3, "fig3_animation": fig3_animation,
           "fig4a": fig4a, "fig4b": fig4b, "fig4c": fig4c, "derivation_checks": derivation_checks,
           "inertial_phases": inertial_phases, "bands_inertial": bands_inertial,
           "strip_bands_fig2": strip_bands_fig2, "skin_effect": skin_effect, "ep_generic": ep_generic}
