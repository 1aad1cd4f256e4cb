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


def _drawn(ax, n):
    lines = [ln for ln in ax.lines if len(ln.get_xdata()) == n]
    return np.array([ln.get_xdata() for ln in lines]).T, np.array([ln.get_ydata() for ln in lines]).T


def test_plot_bands_takes_a_spectrum_on_a_path_with_its_ticks():
    lat = ob.triangular()
    ds = ob.spectrum(lat, ob.bz_path(lat, "GMKG", 30), k=1.0, ko=0.5)
    ax = ob.plot_bands(ds, part="imag")
    xs, ys = _drawn(ax, 30)
    np.testing.assert_array_equal(xs[:, 0], ds.s.values)
    np.testing.assert_array_equal(ys, ds.omega.values.imag)
    assert [t.get_text() for t in ax.get_xticklabels()] == [r"$\Gamma$", "M", "K", r"$\Gamma$"]
    plt.close(ax.figure)


def test_plot_bands_takes_a_scalar_coordinate():
    lat = ob.triangular()
    # one q over a swept k^o: a line in ko (the size-1 q dim is dropped)
    ds = ob.spectrum(lat, [[1.0, 0.5]], k=1.0, ko=np.linspace(0, 1, 7))
    ax = ob.plot_bands(ds)
    xs, ys = _drawn(ax, 7)
    np.testing.assert_array_equal(xs[:, 0], np.linspace(0, 1, 7))
    np.testing.assert_array_equal(ys, ds.omega.values[:, 0, :].real)
    assert ax.get_xlabel() == "ko"
    plt.close(ax.figure)
    # a strip's spectrum along q_par
    st = ob.spectrum(ob.strip(lat, "zigzag", 3), np.linspace(0.1, 3, 5), k=1.0, ko=0.5)
    ax = ob.plot_bands(st)
    xs, ys = _drawn(ax, 5)
    np.testing.assert_array_equal(xs[:, 0], st.q_par.values)
    np.testing.assert_array_equal(ys, st.omega.values.real)
    plt.close(ax.figure)
    # points without a path coordinate: the error says what is needed, x= picks one
    pts = ob.spectrum(lat, [[0.1, 0.2], [0.3, 0.1], [0.5, 0.0]], k=1.0, ko=0.5)
    with pytest.raises(ValueError, match="path coordinate 's'.*coord=<name>"):
        ob.plot_bands(pts)
    ax = ob.plot_bands(pts, coord="qx")
    np.testing.assert_array_equal(_drawn(ax, 3)[0][:, 0], [0.1, 0.3, 0.5])
    with pytest.raises(ValueError, match="coord='nope' is not a numeric coordinate"):
        ob.plot_bands(pts, coord="nope")
    plt.close("all")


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
