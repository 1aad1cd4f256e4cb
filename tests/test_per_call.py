"""The per-call fast paths of the public entry points, each against the general route it skips.

A one-point call is all overhead (issue 11, floor 4), so the entry takes shortcuts: the
scale-free wrapper reads the common call shapes without ``inspect.Signature.bind``,
per-lattice facts are looked up by identity instead of hashing the sympy geometry, scalar
parameters are validated without numpy, and result Variables are filled slot by slot.
Each shortcut must give exactly what the general route gives.
"""
import inspect
import os
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

import oddbands as ob
from oddbands import _cache, _layout, _scale, spectra
from oddbands.exceptional import locate
from oddbands.validation import ParameterError

TRI = ob.triangular()

_SHAPES = [
    ((TRI, [[0.1, 0.2]]), {"k": 1.0, "ko": 0.5}),
    ((TRI,), {"q": [[0.1, 0.2]], "k": 1.0, "ko": 0.5}),
    ((), {"lattice": TRI, "q": [[0.1, 0.2]], "k": 1.0, "ko": 0.5, "vectors": True}),
    ((TRI, [[0.1, 0.2]]), {"gamma": 2.0, "omega": False, "k": 1e300, "ko": 0.5}),
    ((TRI, [[0.1, 0.2]]), {"q": [[0.3, 0.1]], "k": 1.0}),  # q twice: bind's TypeError
    ((TRI, [[0.1, 0.2]], True), {"k": 1.0}),  # too many positional arguments
    ((), {"k": 1.0}),  # no lattice
]


@pytest.mark.parametrize("args, kwargs", _SHAPES)
def test_quick_binder_reads_what_bind_reads(args, kwargs):
    func = spectra.spectrum.__wrapped__
    sig = inspect.signature(func)
    quick = _scale._QuickBinder(sig)(args, kwargs)
    try:
        bound = sig.bind(*args, **kwargs).arguments
    except TypeError:
        # a shape bind refuses: the quick reader either declines it or reads a lattice
        # whose call then fails inside the function exactly as without the wrapper
        with pytest.raises(TypeError):
            func(*args, **kwargs)
        return
    assert quick is not None
    lattice, params, mass, over = quick
    assert lattice is bound.get("lattice") and params == dict(bound.get("params", {}))
    assert mass is bound.get("mass") and over is bound.get("over")


def test_quick_binder_on_the_search_signature():
    sig = inspect.signature(locate.find_exceptional_points.__wrapped__)
    quick = _scale._QuickBinder(sig)
    for args, kwargs in [((TRI, "ko", [1.0, 0.5], (0.3, 1.0)), {"k": 1.0}),
                         ((TRI, "ko"), {"q": [1.0, 0.5], "region": (0.3, 1.0), "k": 1.0, "mass": 2.0}),
                         ((TRI,), {"over": "mass", "q": [1.0, 0.5], "k": 1.0, "ko": 0.3})]:
        bound = sig.bind(*args, **kwargs).arguments
        lattice, params, mass, over = quick(args, kwargs)
        assert (lattice, params, mass, over) == (bound["lattice"], dict(bound["params"]), bound.get("mass"),
                                                 bound["over"])


@pytest.mark.parametrize("k", [1.0, 1e-300, 3e250])
def test_wrapped_spectrum_is_the_bound_route(k):
    # the quick route (k in [1, 2)) and the scaled route both equal a call through bind
    q = np.random.default_rng(3).uniform(-3, 3, (5, 2))
    got = ob.spectrum(TRI, q, k=k, ko=0.3 * k)
    ref = ob.spectrum(lattice=TRI, q=q, k=k, ko=0.3 * k)
    xr.testing.assert_identical(got, ref)
    np.testing.assert_allclose(got.eigenvalue.values / k, ob.spectrum(TRI, q, k=1.0, ko=0.3).eigenvalue.values,
                               rtol=1e-15, atol=0)


def test_direct_variables_are_the_constructors():
    for dims, data, attrs in [(("q", "band"), np.arange(6.0).reshape(3, 2), {"a": 1}), ((), np.float64(2.5), None),
                              (("q",), np.array([1 + 2j]), {})]:
        got, want = _layout.variable(dims, data, attrs), xr.Variable(dims, data, attrs, fastpath=True)
        assert type(got) is type(want) and got._data is want._data
        assert got.identical(want) and got.encoding == want.encoding
        got.attrs["x"] = 1  # its own attrs
        assert "x" not in (attrs or {})
    idx, var = _layout.range_coordinate("band", 4)
    want = xr.IndexVariable(var.dims, var._data, fastpath=True)
    assert type(var) is xr.IndexVariable and var.identical(want) and var._data is want._data
    var.attrs["units"] = "1"
    assert "units" not in _layout.range_coordinate("band", 4)[1].attrs


def test_identity_cache_shares_values_between_equal_lattices():
    calls = []

    @_cache.cached_by_identity(maxsize=2)
    def names(lattice):
        calls.append(lattice)
        return list(lattice.parameters)

    a, b = ob.triangular(), ob.triangular()
    assert a == b and a is not b
    assert names(a) == ("k", "ko") and names(a) is names(a)
    assert names(b) is names(a) and len(calls) == 1  # equal lattice: the value-keyed level
    for lat in (ob.honeycomb(), ob.square(), a):  # bounded: a was dropped from both levels
        names(lat)
    assert len(calls) == 4 and names.cache_info().maxsize == 2
    names.cache_clear()
    names(a)
    assert len(calls) == 5


@pytest.mark.parametrize("value", [1.5, 2, np.float64(0.5), np.array(0.5), [0.5][0]])
def test_scalar_parameter_route_is_the_validated_one(value):
    q = np.array([[0.3, 0.2], [1.0, -0.4]])
    fast = _layout.grid(TRI, q, {"k": 1.0, "ko": value})
    slow = _layout.grid(TRI, q, {"k": np.array(1.0), "ko": np.asarray(value, float)})  # the check_parameters route
    assert fast.scalars == slow.scalars and list(fast.scalars) == list(slow.scalars)
    assert all(type(v) is float for v in fast.scalars.values())
    for n in fast.flat_p:
        assert np.array_equal(fast.flat_p[n], slow.flat_p[n])
    for n in fast.variables:
        assert fast.variables[n].identical(slow.variables[n])


@pytest.mark.parametrize("params, words", [({"k": 1.0}, "needs values"), ({"k": 1.0, "ko": 0.1, "x": 1.0}, "no parameter"),
                                           ({"k": 1.0, "ko": float("nan")}, "non-finite"),
                                           ({"k": 1.0, "ko": "0.5"}, "string"), ({"k": 2**60, "ko": 0.5}, None),
                                           ({"k": True, "ko": 0.5}, "parameter k must be a real number, got the bool")])
def test_parameters_off_the_scalar_route_keep_their_messages(params, words):
    if words is None:  # exact-int limit: the general route, the same numbers
        assert _layout.scalar_values(TRI, params) is None
        _layout.grid(TRI, [[0.1, 0.2]], params)
        return
    with pytest.raises(ParameterError, match=words):
        ob.spectrum(TRI, [[0.1, 0.2]], **params)


@pytest.mark.parametrize("gamma", [0.0, -1.0, float("inf"), float("nan"), np.float64(-2.0)])
def test_gamma_checks_on_both_routes(gamma):
    with pytest.raises(ValueError, match="gamma must be a positive finite number"):
        ob.spectrum(TRI, [[0.1, 0.2]], gamma=gamma, k=1.0, ko=0.5)


def test_first_result_in_a_fresh_process_does_not_import_dask():
    # xarray imports dask when it casts a numpy array to an index; the package's indexes
    # come from pandas Indexes so that a first spectrum or band path does not pay for it
    code = ("import sys, oddbands as ob; ob.bands(ob.triangular(), 'GMKG', 5, k=1.0, ko=0.5); "
            "print('dask.base' in sys.modules)")
    env = {**os.environ, "PYTHONPATH": os.path.dirname(os.path.dirname(os.path.abspath(ob.__file__)))}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("attrs, encoding", [(None, None), ({}, {}), ({"units": "1/m", "ticks": np.arange(3.0)},
                                                                     {"dtype": "f4"}), ({"nested": [1, [2]]}, None)])
def test_owned_coordinate_is_a_deep_copy(attrs, encoding):
    # the field-by-field copy of a wavevector DataArray's coordinate (the path's ``s``) is
    # what Variable.copy(deep=True) returns, down to the pickled state
    import pickle
    v = xr.Variable(("q",), np.linspace(0, 1, 5), attrs, fastpath=True)
    if encoding is not None:
        v.encoding = encoding
    got, want = _layout._own_coordinate(v), v.copy(deep=True)
    assert got.identical(want) and pickle.dumps(got) == pickle.dumps(want)
    assert not np.shares_memory(got.values, v.values)
    if attrs:
        copied = _layout._copy_attrs(attrs)
        assert list(copied) == list(attrs)
        for k, val in attrs.items():
            if isinstance(val, (list, np.ndarray)):
                assert copied[k] is not val


@pytest.mark.parametrize("scalars", [
    {"k": 1.0, "ko": 0.5}, {"k1": -0.0, "k2": 5e-324, "ko1": 1e300, "ko2": 0.1 + 0.2}, {},
    {"k": float("nan")}, {"k é": 1.0}, {'k"': 2.0}, {"k": 1}])
def test_parameters_attr_is_the_json_text(scalars):
    """The parameters attr of a result is ``json.dumps`` of the scalar parameters: the shortcut
    writes the same text (and hands what it does not handle to json)."""
    import json

    assert _layout.params_json(scalars) == json.dumps(scalars)


def test_scalar_parameter_columns_are_read_only_stride_0_views():
    """Each scalar parameter reaches the kernels as a read-only stride-0 column of the sweep's
    length (no copy per point) holding exactly the value, and its 0-d coordinate is that float."""
    q = np.random.default_rng(2).uniform(-3, 3, (7, 2))
    p = {"k1": 1.0, "k2": 0.3, "ko1": -0.25, "ko2": 0.09}
    g = _layout.grid(ob.honeycomb(), q, p)
    for n, v in p.items():
        col = g.flat_p[n]
        assert col.shape == (7,) and col.strides == (0,) and not col.flags.writeable and _layout._read_only(col)
        assert np.all(col == v) and g.variables[n].values == v and g.variables[n].dims == ()
