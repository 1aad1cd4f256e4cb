"""netCDF and JSON round trips of complex results."""
import json

import numpy as np
import xarray as xr

import oddbands as ob
from oddbands import storage


def test_netcdf_round_trips_complex_vectors_bools_and_attrs(tmp_path):
    ds = ob.bands(ob.honeycomb(), "GMKG", 30, vectors=True, k1=1.0, ko1=[0.1, 0.4], k2=0.2, ko2=0.0)
    path = tmp_path / "b.nc"
    storage.save(ds, path)
    back = storage.load(path)
    xr.testing.assert_identical(back.drop_attrs(), ds.drop_attrs())
    assert back.eigenvalue.dtype == complex
    np.testing.assert_array_equal(back.attrs["ticks"], ds.attrs["ticks"])
    assert back.attrs["parameters"] == ds.attrs["parameters"]
    st = ob.stability(ob.triangular(), n=8, k=1.0, ko=0.2)
    storage.save(st, tmp_path / "s.nc")
    assert storage.load(tmp_path / "s.nc").stable.dtype == bool


def test_netcdf_file_is_plain_netcdf3_with_a_reim_dim(tmp_path):
    ds = ob.spectrum(ob.triangular(), [[0.5, 0.5]], k=1.0, ko=2.0)
    storage.save(ds, tmp_path / "x.nc")
    with xr.open_dataset(tmp_path / "x.nc", engine="scipy") as raw:
        assert raw.eigenvalue.dims[-1] == "reim" and raw.eigenvalue.dtype.kind == "f"
        np.testing.assert_array_equal(raw.eigenvalue.values[..., 1], ds.eigenvalue.values.imag)


def test_json_document():
    ds = ob.spectrum(ob.triangular(), [[0.5, 0.5]], k=1.0, ko=2.0)
    doc = json.loads(storage.to_json(ds))
    lam = np.array(doc["data_vars"]["eigenvalue"]["data"])
    np.testing.assert_array_equal(lam[..., 0] + 1j * lam[..., 1], ds.eigenvalue.values)
    assert doc["data_vars"]["eigenvalue"]["dims"] == ["q", "band"]
    assert doc["attrs"]["lattice"] == "triangular"
