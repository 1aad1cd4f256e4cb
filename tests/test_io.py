"""netCDF and JSON round trips of complex results."""
import json

import numpy as np
import pytest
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


def _specials():
    """Floats whose bits a round trip must keep: signed zeros, infinities, NaN payloads."""
    payload = np.array([0x7FF8000000000123, 0xFFF0000000000001], dtype=np.uint64).view(float)  # quiet, signalling
    return np.concatenate([[0.0, -0.0, 1.5, -2.5e-300, np.inf, -np.inf, np.nan, -np.nan], payload])


def _bits(a):
    a = np.ascontiguousarray(a)
    return a.view(np.uint64) if a.dtype == float else a.view(np.uint64).reshape(a.shape + (2,))


def test_netcdf_round_trip_is_bit_identical_with_signed_zeros_and_nan_payloads(tmp_path):
    x = _specials()
    re, im = np.meshgrid(x, x, indexing="ij")  # every (re, im) pair, -0.0 in each part
    c = np.empty(re.shape, complex)
    c.real, c.imag = re, im
    ds = xr.Dataset({"c": (("i", "j"), c), "r": ("i", x)}, coords={"s": ("i", x)}, attrs={"zero": -0.0})
    storage.save(ds, tmp_path / "z.nc")
    back = storage.load(tmp_path / "z.nc")
    for name in ("c", "r", "s"):
        assert back[name].dtype == ds[name].dtype
        np.testing.assert_array_equal(_bits(back[name].values), _bits(ds[name].values), err_msg=name)
    assert np.signbit(back.c.values.real).sum() == np.signbit(re).sum() > 0
    assert np.array_equal(np.signbit(back.c.values.imag), np.signbit(im))
    assert np.signbit(back.attrs["zero"])


def test_netcdf_round_trip_of_a_spectrum_keeps_its_signed_zeros(tmp_path):
    # at Γ the eigenvalues are exactly 0 and omega = -iλ/γ has signed-zero parts
    ds = ob.bands(ob.triangular(), "GMKG", 12, k=1.0, ko=0.5)
    assert np.signbit(ds.omega.values.imag).any() or np.signbit(ds.omega.values.real).any()
    storage.save(ds, tmp_path / "b.nc")
    back = storage.load(tmp_path / "b.nc")
    for name in ds.variables:
        if ds[name].dtype.kind in "fc":
            np.testing.assert_array_equal(_bits(back[name].values), _bits(ds[name].values), err_msg=name)


def test_json_round_trip_keeps_signed_zeros():
    x = np.array([0.0, -0.0, 1.0, -np.inf])
    c = np.empty(4, complex)
    c.real, c.imag = x, x[::-1]
    back = storage.from_json(storage.to_json(xr.Dataset({"c": ("i", c), "r": ("i", x)})))
    np.testing.assert_array_equal(_bits(back.c.values), _bits(c))
    np.testing.assert_array_equal(_bits(back.r.values), _bits(x))


def test_netcdf_round_trip_keeps_dtypes(tmp_path):
    # netCDF-3 has no int64, no unicode arrays and no boolean attributes: each comes back as
    # what it was saved as (int64 coords, <U text, bool attrs), and integers it cannot hold
    # exactly are refused by name instead of failing inside the writer
    ds = xr.Dataset({"a": ("x", np.array([1, 2**40], np.int64)), "s": ("x", np.array(["ab", "c"])),
                     "u": ("x", np.array([3, 4], np.uint8))},
                    coords={"x": np.array([0, 1], np.int64)}, attrs={"flag": True, "off": False})
    storage.save(ds, tmp_path / "d.nc")
    back = storage.load(tmp_path / "d.nc")
    for name in ds.variables:
        assert back[name].dtype == ds[name].dtype, name
        np.testing.assert_array_equal(back[name].values, ds[name].values)
    assert back.attrs["flag"] is True and back.attrs["off"] is False
    b = ob.bands(ob.triangular(), "GMKG", 10, k=1.0, ko=0.5)
    storage.save(b, tmp_path / "b.nc")
    bb = storage.load(tmp_path / "b.nc")
    assert {v: bb[v].dtype for v in b.variables} == {v: b[v].dtype for v in b.variables}
    with pytest.raises(ValueError, match="'big' holds integers beyond"):
        storage.save(xr.Dataset({"big": ("x", np.array([2**60]))}), tmp_path / "e.nc")
