"""Caches are bounded and hand out immutable values (issue 12, item 3).

Mutating anything a public function returns must not change a later result. Each test
mutates a returned object in place, calls again, and compares with an expectation that
does not come from the cache: an exact value or a copy taken before the mutation.
"""
import functools
import importlib
import pkgutil
import warnings

import numpy as np
import pytest
import sympy as sp

import oddbands as ob

#: Modules allowed to hold an unbounded cache: none. (Kept as a set so that a module added
#: here must still hold one: a converted module left in it fails with "remove it".)
_NOT_YET: set = set()


def _modules():
    """Every module of the package, imported (deprecated aliases such as io warn: ignored)."""
    names = ["oddbands"] + [m.name for m in pkgutil.walk_packages(ob.__path__, prefix="oddbands.")]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return [importlib.import_module(n) for n in names]


def _lru_caches(module):
    """(qualified name, wrapper) of every functools lru_cache wrapper defined in ``module``."""
    found = []
    for name, obj in vars(module).items():
        members = [(name, obj)]
        if isinstance(obj, type) and obj.__module__ == module.__name__:
            members += [(f"{name}.{k}", getattr(v, "__func__", v)) for k, v in vars(obj).items()]
        for qual, f in members:
            if isinstance(f, property):
                f = f.fget
            if callable(getattr(f, "cache_info", None)) and getattr(f, "__module__", None) == module.__name__:
                found.append((qual, f))
    return found


def test_every_cache_in_the_package_is_bounded():
    unbounded, stale = [], []
    for mod in _modules():
        caches = _lru_caches(mod)
        bad = [f"{mod.__name__}.{q}" for q, f in caches if f.cache_info().maxsize is None]
        if mod.__name__ in _NOT_YET:
            if not bad:
                stale.append(mod.__name__)
        else:
            unbounded += bad
    assert not unbounded, f"unbounded caches (use oddbands._cache.cached(maxsize=...)): {unbounded}"
    assert not stale, f"these modules' caches are all bounded now: remove them from _NOT_YET: {stale}"


def test_the_walk_finds_the_caches():
    # the bounded test above would pass vacuously if the walk found nothing
    from oddbands import moduli
    assert ("_cauchy_born", moduli._cauchy_born) in _lru_caches(moduli)
    assert len(_modules()) >= 25


def _frozen_case(module, check):
    """Run ``check`` (it mutates and compares) for a converted module; for one in _NOT_YET,
    require that it is still mutable so that converting it forces the set to shrink."""
    if module in _NOT_YET:
        try:
            check()
        except AssertionError:
            return  # still mutable, as listed
        raise AssertionError(f"{module} hands out frozen values now: remove it from _NOT_YET")
    check()


def test_dynamical_matrix_is_immutable():
    lat = ob.triangular()
    exact = sp.Matrix(ob.dynamical_matrix(lat))  # a mutable copy, taken before any mutation

    def check():
        D = ob.dynamical_matrix(lat)
        try:
            D[0, 0] = 0
        except TypeError:
            pass  # ImmutableMatrix: assignment raises
        else:
            raise AssertionError("dynamical_matrix handed out a mutable matrix")
        assert ob.dynamical_matrix(lat) == exact and ob.dynamical_matrix(lat)[0, 0] != 0

    _frozen_case("oddbands.symbolic", check)


def test_cauchy_born_result_is_immutable():
    lat = ob.triangular()
    cb = ob.cauchy_born(lat)
    k, ko = sp.Symbol("k", real=True), sp.Symbol("ko", real=True)
    exact = {"B": sp.sqrt(3) * k / 2, "mu": sp.sqrt(3) * k / 4, "A": sp.sqrt(3) * ko / 2, "Ko": sp.sqrt(3) * ko / 4}
    with pytest.raises(TypeError):
        cb.moduli["B"] = 0
    with pytest.raises(TypeError):
        cb.relaxation["A"] = (1, 1)
    with pytest.raises(TypeError):
        cb.K[0, 0, 0, 0] = 0  # an ImmutableDenseNDimArray
    with pytest.raises(AttributeError):
        cb.moduli = {}  # a frozen dataclass
    again = ob.cauchy_born(lat)
    assert {n: sp.simplify(again.moduli[n] - exact[n]) for n in exact} == dict.fromkeys(exact, 0)
    hc = ob.cauchy_born(ob.honeycomb())
    with pytest.raises((TypeError, AttributeError)):
        hc.zero_modes.append({})  # a tuple


def test_high_symmetry_points_cannot_be_changed():
    lat = ob.triangular()
    # exact positions of Γ, M, K for the unit triangular lattice
    expected = {"G": (0.0, 0.0), "M": (np.pi, np.pi / np.sqrt(3)), "K": (4 * np.pi / 3, 0.0)}

    def check():
        for mutate in (lambda p: p.__setitem__("M", (0.0, 0.0)), lambda p: p.pop("K"),
                       lambda p: p["K"].__setitem__(0, 99.0)):
            try:
                mutate(ob.high_symmetry_points(lat))
            except (TypeError, AttributeError, ValueError):
                pass  # a read-only mapping, a tuple or a read-only array: fine too
        again = ob.high_symmetry_points(lat)
        for name, q in expected.items():
            np.testing.assert_allclose(np.asarray(again[name], float), q, rtol=1e-15, atol=1e-15)

    check()


def test_bz_path_and_grid_arrays_cannot_change_later_results():
    lat = ob.triangular()
    path, grid = ob.bz_path(lat, "GMKG", 12), ob.bz_grid(lat, 4)
    before = {"q": path.values.copy(), "s": path.s.values.copy(), "grid": grid.values.copy()}
    for arr in (path.values, path.s.values, grid.values):
        try:
            arr[...] = 99.0
        except ValueError:
            pass  # read-only: fine too
    again_path, again_grid = ob.bz_path(lat, "GMKG", 12), ob.bz_grid(lat, 4)
    np.testing.assert_array_equal(again_path.values, before["q"])
    np.testing.assert_array_equal(again_path.s.values, before["s"])
    np.testing.assert_array_equal(again_grid.values, before["grid"])
    # and the copy itself is right: Γ at both ends, length |ΓM| + |MK| + |KΓ| = 2π/√3 + 2π/3 + 4π/3
    assert np.all(before["q"][[0, -1]] == 0)
    assert np.isclose(before["s"][-1], 2 * np.pi / np.sqrt(3) + 2 * np.pi, rtol=1e-14)


@pytest.mark.parametrize("call", ["spectrum", "bands"])
def test_spectrum_and_bands_values_cannot_change_later_results(call):
    lat = ob.triangular()
    # at M with k = 1, k^o = 1/2: tr D = 8k, det D = 12(k² + k^o²), so λ = 3 and 5 exactly
    M = ob.high_symmetry_points(lat)["M"]

    def run():
        if call == "spectrum":
            return ob.spectrum(lat, [M], k=1.0, ko=0.5, vectors=True)
        return ob.bands(lat, "GM", 8, k=1.0, ko=0.5, vectors=True)

    ds = run()
    before = {n: ds[n].values.copy() for n in list(ds.data_vars) + list(ds.coords)}
    for n in before:
        try:
            ds[n].values[...] = 0
        except (ValueError, TypeError):
            pass
    again = run()
    for n, v in before.items():
        np.testing.assert_array_equal(again[n].values, v, err_msg=n)
    lam_M = again.eigenvalue.values.reshape(-1, 2)[-1]
    np.testing.assert_allclose(lam_M, [3, 5], rtol=1e-14, atol=1e-14)


def test_frozen_values_from_the_cache_helper():
    from oddbands._cache import cached

    calls = []

    @cached(maxsize=2)
    def make(n):
        calls.append(n)
        return {"m": sp.Matrix([[n]]), "a": np.arange(n), "l": [n, [n]]}

    v = make(3)
    with pytest.raises(TypeError):
        v["m"][0, 0] = 0
    with pytest.raises(ValueError):
        v["a"][0] = 9
    with pytest.raises(AttributeError):
        v["l"][1].append(0)  # lists become tuples, recursively
    assert make(3)["m"][0, 0] == 3 and calls == [3]
    make(4), make(5), make(3)  # maxsize 2: 3 was evicted and is rebuilt
    assert calls == [3, 4, 5, 3] and make.cache_info().maxsize == 2
    with pytest.raises(ValueError, match="bounded"):
        cached(maxsize=None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert isinstance(make, functools._lru_cache_wrapper)


def _q_inputs(lat):
    """Wavevectors a caller holds and may write again: a plain (N, 2) array, a bz_path and a
    bz_grid DataArray (each a fresh, writeable object)."""
    return {"array": np.array([[0.5, 0.0], [1.0, 0.25]]), "path": ob.bz_path(lat, "GM", 4),
            "grid": ob.bz_grid(lat, 2)}


@pytest.mark.parametrize("kind", ["array", "path", "grid"])
@pytest.mark.parametrize("ko", [0.5, np.array([0.25, 0.5])], ids=["scalar", "swept"])
def test_a_result_does_not_change_when_the_caller_reuses_its_wavevectors(kind, ko):
    lat = ob.triangular()
    q = _q_inputs(lat)[kind]
    ds = ob.spectrum(lat, q, k=1.0, ko=ko)
    qv = np.asarray(q.values if hasattr(q, "values") else q)
    want = {"qx": qv[..., 0].copy(), "qy": qv[..., 1].copy()}
    want.update({c: q[c].values.copy() for c in getattr(q, "coords", {}) if c != "xy"})
    qv[...] = 99.0  # the caller reuses its buffer ...
    for c in getattr(q, "coords", {}):
        if c != "xy":
            q[c].values[...] = 99.0
    for name, v in want.items():  # ... the result keeps the wavevectors it was computed at
        np.testing.assert_array_equal(np.broadcast_to(v, ds[name].shape), ds[name].values, err_msg=name)
    for name in want:  # and writing the result's coordinates does not write the caller's
        if ds[name].values.flags.writeable:  # (a swept result's qx is a read-only broadcast view)
            ds[name].values[...] = -1.0
    assert np.all(qv == 99.0)


def test_a_reused_buffer_gives_each_result_its_own_wavevector():
    # the review's reproducer: one (1, 2) buffer refilled between calls
    lat, buf, res = ob.triangular(), np.zeros((1, 2)), []
    for x in (0.5, 1.0, 1.5):
        buf[0] = [x, 0.0]
        res.append(ob.spectrum(lat, buf, k=1.0, ko=0.5))
    assert [float(r.qx[0]) for r in res] == [0.5, 1.0, 1.5]
    # and each eigenvalue belongs to its own q: D = Σ_b 2(1 - cos q·d_b) K_b over the three
    # bond directions, tr K_b = k (the odd part is traceless), so Σλ = tr D = 2k Σ_b (1 - cos q·d_b)
    d = np.array([[1.0, 0.0], [0.5, np.sqrt(3) / 2], [-0.5, np.sqrt(3) / 2]])
    for x, r in zip((0.5, 1.0, 1.5), res):
        tr = 2.0 * np.sum(1.0 - np.cos(d @ [x, 0.0]))
        np.testing.assert_allclose(r.eigenvalue.values.sum().real, tr, rtol=1e-13)


def test_package_owned_read_only_wavevectors_are_not_copied():
    from oddbands._layout import grid

    lat = ob.triangular()
    q = np.array([[0.5, 0.0], [1.0, 0.25]])
    q.flags.writeable = False  # read-only down to its owner: nothing can write it
    g = grid(lat, q, {"k": 1.0, "ko": 0.5})
    assert np.shares_memory(g.variables["qx"].data, q)
    view = np.array([[0.5, 0.0]])[:, :]  # read-only view of a writeable owner: copied
    view.flags.writeable = False
    assert not np.shares_memory(grid(lat, view, {"k": 1.0, "ko": 0.5}).variables["qx"].data, view)


_TRI, _SQ = ob.triangular(), ob.square()
#: results whose index coordinate (the value's dim) has cached, shared data
_INDEX_OWNERS = {
    "bands-band": (lambda: ob.bands(_TRI, "GMKG", 10, k=1.0, ko=0.5), "band"),
    "bands-band-square": (lambda: ob.bands(_SQ, "GXMG", 7, k=2.0, ko=0.1), "band"),
    "spectrum-component": (lambda: ob.spectrum(ob.honeycomb(), [[0.3, 0.1]], vectors=True, k1=1.0, k2=0.3,
                                               ko1=0.3, ko2=0.1), "component"),
    "bz_path-xy": (lambda: ob.bz_path(_TRI, "GM", 4), "xy"),
    "bz_path-xy-square": (lambda: ob.bz_path(_SQ, "GX", 5), "xy"),
    # one q: a 1-parameter ko scan finds the EP of the closed form there
    "eps-ep": (lambda: ob.find_exceptional_points(_TRI, "ko", [[1.0, 0.5]], (0.0, 3.0), k=1.0), "ep"),
}


@pytest.mark.parametrize("case", sorted(_INDEX_OWNERS))
def test_index_coordinates_do_not_share_attrs_or_encoding_between_results(case):
    make, dim = _INDEX_OWNERS[case]
    old = make()
    old[dim].attrs["long_name"] = "changed"
    old[dim].encoding["dtype"] = "int8"
    new = make()
    assert new[dim].attrs == {} and new[dim].encoding == {}
    np.testing.assert_array_equal(new[dim].values, old[dim].values)  # the same index values
    assert old[dim].attrs["long_name"] == "changed"  # the change stays where it was made


class _Key:
    def __init__(self, i):
        self.i = i

    def __hash__(self):
        return self.i

    def __eq__(self, other):
        return self.i == other.i


def test_identity_cache_eviction_is_thread_safe():
    # eviction iterates the memo dict; unlocked, another thread inserting then raised
    # "dictionary changed size during iteration" (seen within 1e5 calls at this switch interval)
    import sys
    import threading

    from oddbands._cache import cached_by_identity

    @cached_by_identity(maxsize=4)
    def f(x):
        return x.i

    errors, wrong = [], []

    def work(t):
        try:
            for j in range(20000):
                key = _Key(j % 50 + 50 * t)
                if f(key) != key.i:
                    wrong.append(key.i)
        except Exception as e:  # noqa: BLE001  collected for the assertion below
            errors.append(repr(e))

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=work, args=(t,)) for t in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(old)
    assert not errors and not wrong


def test_identity_cache_with_a_row_and_by_identity_only():
    """cached_by_identity with further hashable arguments (a parameter row: the near-Γ
    constants, _flagged._row_arguments, and slow bases, _slow._basis) keys them by value; with
    by_value=False (a tuple of arrays, _slow._basis_norm) by identity only. Both bounded,
    both hand out frozen values."""
    from oddbands import _flagged, _slow
    from oddbands._cache import cached_by_identity

    calls = []

    @cached_by_identity(maxsize=2)
    def f(x, row):
        calls.append((x.i, row))
        return [x.i, np.array(row, float)]

    a, b = _Key(1), _Key(1)
    first = f(a, (0.5, 1.0))
    assert f(a, (0.5, 1.0)) is first and f(b, (0.5, 1.0)) is first  # equal objects share the value
    assert f(a, (0.5, 2.0))[1][1] == 2.0 and calls == [(1, (0.5, 1.0)), (1, (0.5, 2.0))]
    assert isinstance(first, tuple) and not first[1].flags.writeable

    @cached_by_identity(maxsize=2, by_value=False)
    def g(arrays):
        calls.append("g")
        return float(arrays[0].sum())

    t = (np.ones(3),)  # not hashable by value
    assert g(t) == g(t) == 3.0 and calls.count("g") == 1
    assert g((np.ones(3),)) == 3.0 and calls.count("g") == 2  # another object: computed again
    for k in range(5):
        g((np.ones(k),))
    assert g.cache_info().maxsize == 2 and g.cache_info().currsize <= 2
    for fn in (_flagged._row_arguments, _slow._basis, _slow._basis_norm):
        assert fn.cache_info().maxsize == 4096
