"""Figure functions run in fast mode under Agg, and their *data* is the physics."""
import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from oddbands import figures, io  # noqa: E402


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("figs")


def test_fig4b_data(out):
    png, nc = figures.fig4b(out, fast=True)
    assert png.stat().st_size > 10_000
    ds = io.load(nc)
    rc, s = ds.critical_ratio.values, ds.s.values
    ticks = ds.attrs["ticks"]
    on_gm = s <= ticks[1]
    np.testing.assert_allclose(rc[on_gm], 1 / np.sqrt(3), rtol=1e-12)  # 1/√3 on Γ-M
    assert rc[np.argmin(np.abs(s - ticks[2]))] < 1e-6  # 0 at K
    assert set(np.unique(ds.waves.values)) == {0, 1}  # the map has both regions


def test_bands_figure_data(out):
    png, nc = figures.bands_triangular(out, fast=True)
    ds = io.load(nc)
    # ω = -iλ with λ the eigenvalues of D: at M, λ = 3 and 5 for k = 1, k^o = 0.5
    # (tr D = tr A = 8, det D = (1 + 1/4) det A = 15)
    i = int(np.argmin(np.abs(ds.s.values - ds.attrs["ticks"][1])))
    np.testing.assert_allclose(np.sort(ds.eigenvalue.values[i].real), [3.0, 5.0], atol=1e-9)
