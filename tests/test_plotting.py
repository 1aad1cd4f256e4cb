"""Plot helpers draw the data they are given, with path ticks."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import oddbands as ob  # noqa: E402


def test_plot_bands_draws_re_and_im_omega_with_ticks():
    b = ob.bands(ob.triangular(), "GMKG", 50, k=1.0, ko=0.5)
    fig, (a1, a2) = plt.subplots(2)
    assert ob.plot_bands(b, part="real", ax=a1) is a1
    ob.plot_bands(b, part="imag", ax=a2)
    for ax, part in ((a1, "real"), (a2, "imag")):
        ys = np.array([ln.get_ydata() for ln in ax.lines if len(ln.get_xdata()) == b.sizes["q"]]).T
        np.testing.assert_array_equal(ys, getattr(b.omega.values, part))
        assert [t.get_text() for t in ax.get_xticklabels()] == [r"$\Gamma$", "M", "K", r"$\Gamma$"]
    plt.close(fig)


def test_plot_bands_refuses_unselected_sweeps():
    b = ob.bands(ob.triangular(), "GMKG", 20, k=1.0, ko=[0.1, 0.5])
    with pytest.raises(ValueError, match="select a single value"):
        ob.plot_bands(b)
    ax = ob.plot_bands(b.sel(ko=0.5))
    plt.close(ax.figure)


def test_plot_trajectory_draws_the_given_points_coloured_by_time():
    t = np.linspace(0, 2, 30)
    xy = np.stack([np.cos(t), np.sin(t)], axis=-1)
    fig, ax = plt.subplots()
    assert ob.plotting.plot_trajectory(xy, t, ax=ax, arrows=3) is ax
    line = ax.collections[-1]
    segs = np.array(line.get_segments())
    np.testing.assert_array_equal(segs[:, 0], xy[:-1])
    np.testing.assert_array_equal(segs[:, 1], xy[1:])
    np.testing.assert_allclose(line.get_array(), (t[:-1] + t[1:]) / 2)
    assert len(ax.texts) == 3  # the arrowheads are annotations
    with pytest.raises(ValueError, match="needs xy"):
        ob.plotting.plot_trajectory(xy[:, :1], t, ax=ax)
    plt.close(fig)
