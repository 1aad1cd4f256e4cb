"""Distributed sweeps: identical to in-process results, on a real two-process cluster."""
import numpy as np
import pytest

import oddbands as ob

pytest.importorskip("dask")
distributed = pytest.importorskip("distributed")

from oddbands.sweep import sweep, wave_fraction_sweep  # noqa: E402


def test_in_process_sweep_equals_spectrum():
    lat = ob.honeycomb()
    grid = ob.bz_grid(lat, 12)
    ds = sweep(lat, grid, chunks={"q1": 5, "ko1": 2}, k1=1.0, ko1=[0.0, 0.2, 0.4], k2=0.3, ko2=0.05)
    ref = ob.spectrum(lat, grid, k1=1.0, ko1=[0.0, 0.2, 0.4], k2=0.3, ko2=0.05)
    assert ds.eigenvalue.dims == ref.eigenvalue.dims
    np.testing.assert_array_equal(ds.eigenvalue.values, ref.eigenvalue.values)


def test_lazy_sweep_is_dask_backed():
    lat = ob.triangular()
    ds = sweep(lat, ob.bz_grid(lat, 8), chunks={"q1": 4}, compute=False, k=1.0, ko=[0.1, 0.5])
    assert ds.eigenvalue.chunks is not None


def test_local_cluster_with_two_processes_is_identical():
    lat = ob.triangular()
    grid = ob.bz_grid(lat, 16)
    ratios = np.linspace(0.0, 1.0, 5)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote = sweep(lat, grid, chunks={"q1": 4, "ko": 2}, client=client, k=1.0, ko=[0.1, 0.5, 0.9])
        frac_remote = wave_fraction_sweep(lat, ratios, 40, block=600, client=client)
    local = sweep(lat, grid, chunks={"q1": 4, "ko": 2}, k=1.0, ko=[0.1, 0.5, 0.9])
    np.testing.assert_array_equal(remote.eigenvalue.values, local.eigenvalue.values)
    frac_local = wave_fraction_sweep(lat, ratios, 40, block=600)
    np.testing.assert_array_equal(frac_remote.values, frac_local.values)


def test_wave_fraction_sweep_against_the_area_integral():
    lat = ob.triangular()
    frac = wave_fraction_sweep(lat, [0.0, 0.5, 100.0], 256)
    assert float(frac.sel(ratio=0.0)) == 0.0  # k^o = 0: Hermitian, no waves
    assert float(frac.sel(ratio=100.0)) == 1.0 - 1 / 256**2  # all but Γ
    # the point count converges to the triangulated area fraction (O(1/n) for counting)
    area = float(ob.wave_fraction(lat, rtol=1e-6, k=1.0, ko=0.5).value)
    assert abs(float(frac.sel(ratio=0.5)) - area) < 4 / 256


def test_sweep_has_the_coords_of_spectrum():
    lat = ob.honeycomb()
    grid = ob.bz_grid(lat, 6)
    p = dict(k1=1.0, ko1=[0.0, 0.2], k2=0.3, ko2=0.05)
    ds = sweep(lat, grid, chunks={"q1": 3}, **p)
    ref = ob.spectrum(lat, grid, **p)
    assert set(ds.coords) == set(ref.coords)
    for name in ref.coords:
        assert ds[name].dims == ref[name].dims, name
        np.testing.assert_array_equal(ds[name].values, ref[name].values)


def test_a_sweep_keeps_its_wavevectors_when_the_caller_reuses_them():
    lat = ob.triangular()
    q = np.array([[0.5, 0.0], [1.0, 0.25]])
    ds = sweep(lat, q, k=1.0, ko=np.array([0.25, 0.5]))
    q[...] = 99.0  # a reused buffer must not move the result's coordinates
    np.testing.assert_array_equal(ds.qx.values, [[0.5, 1.0]] * 2)
    np.testing.assert_array_equal(ds.qy.values, [[0.0, 0.25]] * 2)
