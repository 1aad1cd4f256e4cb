"""Writing a finished figure and its data: the one place the figure functions save.

A figure module computes through the public API, draws, then calls :func:`finish`; what a
figure writes (a 150 dpi PNG beside a netCDF of the data it plots) is decided here once.
"""
from __future__ import annotations

from pathlib import Path

from . import storage
from ._atomic import savefig


def finish(fig, out: Path, name: str, data, **savefig_kw):
    """Save ``fig`` as ``out/<name>.png`` (150 dpi, ``savefig_kw`` passed on) and ``data`` (an
    xarray Dataset) as ``out/<name>.nc``, close the figure, return ``[png, nc]``."""
    import matplotlib.pyplot as plt

    png, nc = out / f"{name}.png", out / f"{name}.nc"
    savefig(fig, png, dpi=150, **savefig_kw)
    plt.close(fig)
    storage.save(data, nc)
    return [png, nc]
