"""Regression probes of issue 16: nothing silently wrong, nothing lost.

Each test replays a probe that used to fail silently (a short file that loaded, a string
that ran as code, a NaN at k = 1e300, a lattice at 1e200 called degenerate, ...). The
references are independent of the code under test: exact linearity of D in the constants,
the unit-length lattice, exact symbolic moduli, the bytes of the file on disk.
"""
import errno
import inspect
import json
import math

import numpy as np
import pytest
import sympy as sp
import xarray as xr

import oddbands as ob
from oddbands.bz import reciprocal_vectors
from oddbands.lattice import LatticeError, rotated
from oddbands.moduli import long_wavelength_matrix
from oddbands.numeric import ParameterError, numeric_dynamical_matrix, reference_dynamical_matrix
from oddbands.sample import finite_sample, force_matrix
from oddbands.symbolic import parameter_symbol
from oddbands import _atomic, cli, continuum, storage
from oddbands.lattice import RESERVED

TRI = ob.triangular()


def staggered_honeycomb():
    """No inversion symmetry (own NNN constants per sublattice): a complex char. polynomial."""
    base = ob.honeycomb()
    bonds = [b if b.k == "k1" else ob.Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}") for b in base.bonds]
    return ob.Lattice(base.vectors, base.sites, bonds, name="honeycomb-staggered")


STAG = staggered_honeycomb()
STAG_P = dict(k1=1.0, ko1=0.3, k2A=0.2, ko2A=-0.1, k2B=0.4, ko2B=0.05)


def listing(folder):
    return sorted(p.name for p in folder.iterdir())


# -- 1. atomic outputs, verified loads ----------------------------------------------------
@pytest.fixture(scope="module")
def small():
    return ob.bands(TRI, "GMKG", 12, vectors=True, k=1.0, ko=[0.2, 0.7])


def _partial_writer(exc):
    """A to_netcdf that writes half a file and then fails like an interruption would."""
    real = xr.Dataset.to_netcdf

    def to_netcdf(self, path, *args, **kwargs):
        real(self, path, *args, **kwargs)
        with open(path, "r+b") as f:
            f.truncate(f.seek(0, 2) // 2)
        raise exc

    return to_netcdf


@pytest.mark.parametrize("exc, raised", [(KeyboardInterrupt(), KeyboardInterrupt),
                                         (OSError(errno.ENOSPC, "No space left on device"), storage.OutputError)])
def test_an_interrupted_save_leaves_the_old_file_or_nothing(tmp_path, small, monkeypatch, exc, raised):
    old = tmp_path / "old.nc"
    storage.save(small.isel(ko=0), old)
    before = old.read_bytes()
    monkeypatch.setattr(xr.Dataset, "to_netcdf", _partial_writer(exc))
    with pytest.raises(raised) as info:
        storage.save(small, old)
    with pytest.raises(raised):
        storage.save(small, tmp_path / "new.nc")
    assert listing(tmp_path) == ["old.nc"]  # no temporary file, no half-written new.nc
    assert old.read_bytes() == before
    if raised is storage.OutputError:
        message = str(info.value)
        assert "\n" not in message and str(old) in message and "No space left" in message


def test_a_truncated_or_altered_file_is_refused_naming_it(tmp_path, small):
    path = tmp_path / "b.nc"
    storage.save(small, path)
    xr.testing.assert_identical(storage.load(path).drop_attrs(), small.drop_attrs())
    data = path.read_bytes()
    bad = tmp_path / "bad.nc"
    for cut in (0.1, 0.5, 0.9, 0.999):
        bad.write_bytes(data[: int(len(data) * cut)])
        with pytest.raises(storage.DamagedFileError, match="bad.nc"):
            storage.load(bad)
    # one flipped byte in every region of the file (header, coordinates, the data arrays)
    for where in np.linspace(0.05, 0.95, 12):
        flipped = bytearray(data)
        flipped[int(len(data) * where)] ^= 0x5A
        bad.write_bytes(bytes(flipped))
        with pytest.raises(storage.DamagedFileError, match="bad.nc"):
            storage.load(bad)
    bad.write_bytes(b"")
    with pytest.raises(storage.DamagedFileError, match="bad.nc"):
        storage.load(bad)
    with pytest.raises(FileNotFoundError, match="missing.nc"):
        storage.load(tmp_path / "missing.nc")


def test_a_foreign_netcdf_is_refused_unless_asked(tmp_path):
    path = tmp_path / "foreign.nc"
    xr.Dataset({"x": ("i", np.arange(3.0))}).to_netcdf(path, engine="scipy")
    with pytest.raises(storage.DamagedFileError, match="not written by oddbands"):
        storage.load(path)
    np.testing.assert_array_equal(storage.load(path, verify=False).x.values, [0.0, 1.0, 2.0])


def test_unwritable_destinations_give_one_line_errors_and_leave_nothing(tmp_path, small, monkeypatch):
    with pytest.raises(storage.OutputError, match="does not exist") as info:
        storage.save(small, tmp_path / "no" / "such" / "dir" / "b.nc")
    assert "\n" not in str(info.value)
    (tmp_path / "file").write_text("x")
    with pytest.raises(storage.OutputError):
        storage.save(small, tmp_path / "file" / "b.nc")  # a file where the folder should be

    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(_atomic.tempfile, "mkstemp", refuse)
    with pytest.raises(storage.OutputError, match="Permission denied"):
        storage.save(small, tmp_path / "b.nc")
    with pytest.raises(storage.OutputError, match="Permission denied"):
        storage.write_json(small, tmp_path / "b.json")
    assert listing(tmp_path) == ["file"]


def test_figures_and_animations_are_written_atomically(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    _atomic.savefig(fig, tmp_path / "a.png", dpi=30)
    png = (tmp_path / "a.png").read_bytes()
    assert png.startswith(b"\x89PNG") and png.endswith(b"IEND\xaeB`\x82")

    def dies(self, *args, **kwargs):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(type(fig), "savefig", dies)
        with pytest.raises(KeyboardInterrupt):
            _atomic.savefig(fig, tmp_path / "a.png", dpi=30)
    assert (tmp_path / "a.png").read_bytes() == png and listing(tmp_path) == ["a.png"]

    anim = FuncAnimation(fig, lambda i: ax.set_title(str(i)), frames=3)
    with _atomic.atomic_path(tmp_path / "a.gif") as tmp:
        anim.save(tmp, writer=PillowWriter(fps=5))
    from PIL import Image

    with Image.open(tmp_path / "a.gif") as im:
        assert im.format == "GIF" and im.n_frames == 3
    plt.close(fig)
    assert listing(tmp_path) == ["a.gif", "a.png"]


def test_an_interrupted_reproduce_keeps_every_finished_file(tmp_path, monkeypatch, capsys):
    from oddbands import figures

    def good(out, fast=False):
        _atomic.write_text(out / "good.md", "complete\n")
        return [out / "good.md"]

    def interrupted(out, fast=False):
        (out / "partial.gif").write_bytes(b"GIF89a")  # a plain, non-atomic writer
        raise KeyboardInterrupt

    monkeypatch.setattr(figures, "FIGURES", {"good": good, "interrupted": interrupted})
    with pytest.raises(KeyboardInterrupt):
        cli.main(["reproduce", "--out", str(tmp_path)])
    assert listing(tmp_path) == ["good.md"]  # no staging folder, no short GIF
    assert (tmp_path / "good.md").read_text() == "complete\n"


@pytest.mark.parametrize("argv", [
    ["bands", "triangular", "--n", "5", "--out", "{tmp}/missing/b.nc"],
    ["bands", "triangular", "--n", "5", "--out", "{tmp}/a_file/b.nc"],
    ["check", "--only", "ep_line", "--report", "{tmp}/a_file/report.md"],
    ["reproduce", "--only", "derivation_checks", "--out", "{tmp}/a_file/figs"],
])
def test_cli_output_errors_are_one_line_messages(tmp_path, argv, capsys):
    (tmp_path / "a_file").write_text("")
    with pytest.raises(SystemExit) as info:
        cli.main([a.format(tmp=tmp_path) for a in argv])
    message = str(info.value.code)
    assert message.startswith("oddbands: ") and "\n" not in message and str(tmp_path) in message
    assert listing(tmp_path) == ["a_file"]


def test_cli_disk_full_is_a_message_and_exit_status_1(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(xr.Dataset, "to_netcdf", _partial_writer(OSError(errno.ENOSPC, "No space left on device")))
    import subprocess
    import sys

    with pytest.raises(SystemExit, match="No space left on device"):
        cli.main(["bands", "triangular", "--n", "5", "--out", str(tmp_path / "b.nc")])
    assert listing(tmp_path) == []
    # and as a process: status 1, the message on stderr, no traceback
    r = subprocess.run([sys.executable, "-m", "oddbands.cli", "bands", "triangular", "--n", "5", "--out",
                        str(tmp_path / "x" / "b.nc")], capture_output=True, text=True, cwd=_root())
    assert r.returncode == 1 and "Traceback" not in r.stderr and r.stderr.strip().count("\n") == 0
    assert "does not exist" in r.stderr


def _root():
    import pathlib

    return str(pathlib.Path(ob.__file__).resolve().parent.parent)


def test_json_is_strict_and_round_trips_non_finite_values(small):
    ds = small.isel(ko=0).assign(r=("q", np.where(np.arange(small.sizes["q"]) % 3 == 0, np.inf, 0.5)))
    ds["r"][1] = np.nan
    ds["r"][2] = -np.inf
    ds.attrs["limit"] = np.inf

    def no_constants(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    text = storage.to_json(ds)
    doc = json.loads(text, parse_constant=no_constants)
    assert doc["data_vars"]["r"]["data"][:3] == ["Infinity", "NaN", "-Infinity"]
    back = storage.from_json(text)
    np.testing.assert_array_equal(back.r.values, ds.r.values)  # NaN == NaN positionally
    np.testing.assert_array_equal(back.eigenvalue.values, ds.eigenvalue.values)
    assert back.attrs["limit"] == np.inf
    with pytest.raises(storage.DamagedFileError, match="not an oddbands JSON"):
        storage.from_json(text[: len(text) // 2])


# -- 3. no code from data -------------------------------------------------------------------
def _payloads(marker):
    code = f"__import__('os').system('touch {marker}')"
    return [code, [code], (code,), [[code, 1.0]], np.array(code), np.array([code]),
            np.array([code], dtype=object), np.array([[code]]), "1.0", ["1.0"], np.array("2")]


_K = ob.cauchy_born(TRI).K
_k = parameter_symbol("k")
ENTRY_POINTS = {
    "cauchy_born": lambda v: ob.cauchy_born(TRI, k=v),
    "cauchy_born_ko": lambda v: ob.cauchy_born(ob.honeycomb(), ko1=v),
    "long_wavelength_matrix": lambda v: long_wavelength_matrix(ob.honeycomb(), k1=v),
    "uniaxial_response_p": lambda v: continuum.uniaxial_response(_K, p=v),
    "uniaxial_response_K": lambda v: continuum.uniaxial_response(v),
    "stiffness_tensor": lambda v: continuum.stiffness_tensor(_k, v, 0, 0),
    "isotropic_moduli": lambda v: continuum.isotropic_moduli(v),
    "continuum_matrix": lambda v: continuum.continuum_matrix(_K, v),
    "continuum_eigenvalues": lambda v: continuum.continuum_eigenvalues(sp.Integer(1), v, 0, 0),
    "discriminant": lambda v: continuum.discriminant(_k, 0, 0, v),
    "poisson_ratios": lambda v: continuum.poisson_ratios(_k, v, 0),
    "spectrum": lambda v: ob.spectrum(TRI, [[0.1, 0.2]], k=v, ko=0.1),
    "spectrum_q": lambda v: ob.spectrum(TRI, v, k=1.0, ko=0.1),
    "bands": lambda v: ob.bands(TRI, "GMKG", 5, k=1.0, ko=v),
    "stability": lambda v: ob.stability(TRI, n=4, k=v, ko=0.1),
    "classify": lambda v: ob.classify(TRI, [[0.1, 0.2]], k=v, ko=0.1),
    "critical_ratio": lambda v: ob.critical_ratio(TRI, [[0.1, 0.2]], k=v),
    "find_exceptional_points": lambda v: ob.find_exceptional_points(TRI, "ko", [1.0, 0.2], (0, 2), n_scan=8, k=v),
    "wave_fraction": lambda v: ob.wave_fraction(TRI, n0=4, n_max=8, k=v, ko=0.1),
    "reference_dynamical_matrix": lambda v: reference_dynamical_matrix(TRI, [0.1, 0.2], k=v, ko=0.1),
    "numeric_dynamical_matrix": lambda v: numeric_dynamical_matrix(TRI)([0.1, 0.2], k=v, ko=0.1),
    "force_matrix": lambda v: force_matrix(finite_sample(TRI, (3, 3)), k=v, ko=0.1),
    "triangular(a=)": lambda v: ob.triangular(a=v),
    "Site": lambda v: ob.Site("A", (v, 0)),
    "rotated": lambda v: rotated(TRI, v),
    "check(printed=)": lambda v: ob.checks.check(["tri_moduli"], printed={"tri_moduli": {"B": v}}),
}


@pytest.mark.parametrize("name", sorted(ENTRY_POINTS))
def test_no_entry_point_evaluates_text(tmp_path, name):
    marker = tmp_path / "PWNED"
    for value in _payloads(marker):
        with pytest.raises((ParameterError, LatticeError, TypeError)) as info:
            ENTRY_POINTS[name](value)
        assert not marker.exists(), f"{name} ran code from {value!r}"
        assert "Traceback" not in str(info.value)


# -- 4. any scale -------------------------------------------------------------------------
SCALES = [1e-300, 1e-200, 1e-154, 1e-20, 3.7, 1e20, 1e154, 1e200, 1e300]


@pytest.mark.parametrize("lattice, params", [(TRI, dict(k=1.0, ko=0.5)), (STAG, STAG_P)], ids=["tri", "stag"])
def test_scaling_every_constant_by_s_scales_every_eigenvalue_by_s(lattice, params):
    # D(q; s k) = s D(q; k) exactly, so λ(s k) = s λ(k); the reference is the s = 1 run of
    # the same method. A power of two s changes no rounding at all: equality is bitwise.
    # Other s change the rounding of D: the method's round-off, measured <= 2.3e-14 (the
    # staggered lattice's eigenvalues are the worse conditioned). Where s λ is subnormal
    # (1e-300 x 1e-12 near Γ) only the subnormal spacing 5e-324 is representable.
    q = [[0.3, 0.2], [1.1, -0.4], [1e-3, 0.0], [1e-6, 0.0]]
    tiny = np.finfo(float).smallest_subnormal
    for fast in (True, False):
        ref = ob.spectrum(lattice, q, fast=fast, **params)
        for s in SCALES + [2.0**-900, 2.0**1000]:
            ds = ob.spectrum(lattice, q, fast=fast, **{p: s * v for p, v in params.items()})
            lam = ds.eigenvalue.values
            assert np.all(np.isfinite(lam)) and np.all(np.abs(lam) > 0)
            if math.frexp(s)[0] == 0.5:
                np.testing.assert_array_equal(lam / s, ref.eigenvalue.values)
            with np.errstate(under="ignore"):
                exact = s * ref.eigenvalue.values
            assert np.all(np.abs(lam - exact) <= 1e-13 * np.abs(exact) + 4 * tiny), (s, fast)
            np.testing.assert_allclose(ds.omega.values, -1j * lam, rtol=0, atol=0)  # γ = 1
            assert json.loads(ds.attrs["parameters"]) == {p: s * v for p, v in params.items()}
            if "error_bound" in ds:  # the per-eigenvalue bound is a rate: it scales with λ
                # (as for λ: where s·bound is subnormal only the subnormal spacing is representable)
                with np.errstate(under="ignore"):
                    np.testing.assert_allclose(ds.error_bound.values, s * ref.error_bound.values,
                                               rtol=1e-6, atol=4 * tiny)


def test_a_swept_parameter_keeps_its_values_at_any_scale():
    ko = np.array([0.0, 2e-300, 5e-300])
    ds = ob.spectrum(TRI, [[0.3, 0.2]], k=1e-300, ko=ko)
    np.testing.assert_array_equal(ds.ko.values, ko)
    assert float(ds.k) == 1e-300
    ref = ob.spectrum(TRI, [[0.3, 0.2]], k=1.0, ko=ko * 1e300)
    np.testing.assert_allclose(ds.eigenvalue.values / 1e-300, ref.eigenvalue.values, rtol=1e-12)


@pytest.mark.parametrize("s", [1e-300, 1e300])
def test_stability_classification_thresholds_and_eps_at_extreme_constants(s):
    M = np.array(ob.high_symmetry_points(TRI)["M"])
    K = np.array(ob.high_symmetry_points(TRI)["K"])
    st, st1 = ob.stability(TRI, n=8, k=s, ko=3 * s), ob.stability(TRI, n=8, k=1.0, ko=3.0)
    assert bool(st.stable) == bool(st1.stable)
    np.testing.assert_allclose(float(st.max_abs) / s, float(st1.max_abs), rtol=1e-12)
    bad = ob.stability(TRI, n=8, k=-s, ko=s)
    assert not bool(bad.stable) and float(bad.min_re) < 0
    cl = ob.classify(TRI, [0.5 * M, K, 0.3 * M], k=s, ko=0.4 * s)
    np.testing.assert_array_equal(cl.kind.values, ob.classify(TRI, [0.5 * M, K, 0.3 * M], k=1.0, ko=0.4).kind.values)
    # r_c of the triangular lattice: closed form sqrt(((Axx-Ayy)² + 4Axy²)/(4 det A)), = 1/√3
    # at M/2 (test_exceptional); the threshold is a ratio, so the same at every scale
    rc = ob.critical_ratio(TRI, [0.5 * M], k=s)
    np.testing.assert_allclose(rc.values, ob.critical_ratio(TRI, [0.5 * M], k=1.0).values, rtol=1e-13)
    assert 0 < float(rc[0]) < np.inf
    ep = ob.find_exceptional_points(TRI, "ko", 0.5 * M, (0, 2 * s), n_scan=40, k=s)
    ep1 = ob.find_exceptional_points(TRI, "ko", 0.5 * M, (0, 2.0), n_scan=40, k=1.0)
    np.testing.assert_allclose(ep.value.values / s, ep1.value.values, rtol=1e-13)
    np.testing.assert_allclose(ep.eigenvalue.values / s, ep1.eigenvalue.values, rtol=1e-13)
    assert list(ep.kind.values) == list(ep1.kind.values) == ["exceptional"]
    np.testing.assert_allclose(float(ep.value[0]) / s, float(rc[0]), rtol=1e-12)  # r_c = EP at k = 1


def test_moduli_at_extreme_constants_are_exact():
    for s in (1e-300, 1e300):
        m = ob.cauchy_born(TRI, k=s, ko=s / 4).moduli
        S = sp.Rational(*(1, 10**300) if s < 1 else (10**300, 1))
        assert sp.simplify(m["B"] - sp.sqrt(3) * S / 2) == 0 and sp.simplify(m["Ko"] - sp.sqrt(3) * S / 16) == 0


@pytest.mark.parametrize("make", [ob.triangular, ob.square, ob.kagome], ids=["tri", "square", "kagome"])
@pytest.mark.parametrize("L", [1e-200, 1e200])
def test_lattices_at_extreme_lengths_are_accepted_and_give_the_same_bands(make, L):
    # D depends on lengths only through bond directions and q·r: the bands of the lattice
    # scaled by L at q/L are those of the unit lattice at q, and the path coordinate is s/L
    lat, unit = make(a=L), make()
    path = "GXMG" if unit.name == "square" else "GMKG"
    p = {n: (1.0 if not n.startswith("ko") else 0.3) for n in unit.parameters}
    b, ref = ob.bands(lat, path, 9, **p), ob.bands(unit, path, 9, **p)
    np.testing.assert_allclose(b.eigenvalue.values, ref.eigenvalue.values, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(b.s.values * L, ref.s.values, rtol=1e-14)
    np.testing.assert_allclose(b.qx.values * L, ref.qx.values, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(np.asarray(b.attrs["ticks"]) * L, ref.attrs["ticks"], rtol=1e-14)


@pytest.mark.parametrize("L", [1e-200, 1e200])
def test_zone_quantities_at_extreme_lengths(L):
    lat = ob.triangular(a=L)
    np.testing.assert_allclose(reciprocal_vectors(lat) * L, reciprocal_vectors(TRI), rtol=1e-15)
    hs, hs1 = ob.high_symmetry_points(lat), ob.high_symmetry_points(TRI)
    for name in hs1:
        np.testing.assert_allclose(np.array(hs[name]) * L, hs1[name], rtol=1e-15, atol=1e-15)
    rc, rc1 = ob.critical_ratio(lat, "GMKG", k=1.0), ob.critical_ratio(TRI, "GMKG", k=1.0)
    np.testing.assert_allclose(rc.values, rc1.values, rtol=1e-12)
    np.testing.assert_allclose(rc.s.values * L, rc1.s.values, rtol=1e-14)
    # EPs along the path where r_c(s) crosses k^o/k = 0.5: path coordinates scale as 1/L
    ep = ob.find_exceptional_points(lat, "s", "GMKG", (0.1 / L, 9.8 / L), n_scan=100, k=1.0, ko=0.5)
    ep1 = ob.find_exceptional_points(TRI, "s", "GMKG", (0.1, 9.8), n_scan=100, k=1.0, ko=0.5)
    assert ep1.sizes["ep"] == 2 and list(ep.kind.values) == list(ep1.kind.values)
    np.testing.assert_allclose(ep.value.values * L, ep1.value.values, rtol=1e-12)
    np.testing.assert_allclose(ep.eigenvalue.values, ep1.eigenvalue.values, rtol=1e-12)
    np.testing.assert_allclose(ep.attrs["bracket"], [0.1 / L, 9.8 / L], rtol=0)
    st, st1 = ob.stability(lat, n=8, k=-1.0, ko=0.0), ob.stability(TRI, n=8, k=-1.0, ko=0.0)
    np.testing.assert_allclose(float(st.min_re), float(st1.min_re), rtol=1e-9)
    np.testing.assert_allclose(np.hypot(float(st.qx), float(st.qy)) * L, np.hypot(float(st1.qx), float(st1.qy)),
                               rtol=1e-6)


# -- 7. smaller items -----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["band", "q", "component", "reim", "sin", "cos", "exp", "sqrt", "pi", "I",
                                  "omega", "lattice", "vectors", "gamma", "t", "lambda", "_x"])
def test_reserved_parameter_names_are_refused_with_the_list(name):
    with pytest.raises(LatticeError, match="reserved") as info:
        ob.Bond("A", "A", (1, 0), name, "kother")
    assert "'band'" in str(info.value) and "'omega'" in str(info.value) and "sympy" in str(info.value)


@pytest.mark.parametrize("name", ["ep", "charge", "petermann", "splitting_exponent", "verdict", "min_re", "stable",
                                  "pair_discriminant", "conventions", "fixed"])
def test_result_names_are_refused_as_constants(name):
    with pytest.raises(LatticeError, match="reserved"):
        ob.Bond("A", "A", (1, 0), name, "kother")


def test_reserved_names_cover_the_names_in_ep_classification_and_stability_results():
    import warnings
    from oddbands.figures import GENERIC_PARAMS, generic_two_site

    tri = TRI
    gen = generic_two_site()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        results = [
            ob.find_exceptional_points(tri, "ko", [1.0, 0.5], (0.1, 5.0), k=1.0),
            ob.find_exceptional_points(gen, ("qx", "qy"), region=((1.1, 1.15), (-0.05, 0.05)), n_grid=4,
                                       **GENERIC_PARAMS),
            ob.find_exceptional_points(gen, "kd1", [0.7, 0.3], (0.5, 1.5),
                                       **{k: v for k, v in GENERIC_PARAMS.items() if k != "kd1"}),
            ob.classify(tri, [[0.3, 0.1]], k=1.0, ko=0.5),
            ob.stability(tri, n=8, k=1.0, ko=0.5),
            ob.exceptional.ep_contour(tri, n=16, k=1.0, ko=2.0),
        ]
    names = set()
    for r in results:
        names |= set(r.dims) | set(r.data_vars) | set(r.coords) | set(r.attrs)
        for v in r.data_vars.values():
            names |= set(v.attrs)
    # the variable named after a swept constant is the constant itself (the contract)
    assert names - RESERVED - set(tri.parameters) - set(gen.parameters) == set()


@pytest.mark.slow  # long (figures / winding at every eigenvalue): run with -m slow (benchmarks/README.md)
def test_reserved_names_cover_the_names_in_strip_and_open_chain_results():
    # a scalar constant becomes a coord of its name in a strip spectrum, a swept one a dim: a
    # constant named "edge" or "edge_weight" would overwrite or collide with the result's own
    hc = ob.honeycomb()
    s = ob.strip(hc, "zigzag", 3)
    p = dict(k1=1.0, k2=1.0, ko1=0.1, ko2=0.0)
    results = [ob.spectrum(s, [0.1, 0.2], vectors=True, **{**p, "ko1": np.array([0.1, 0.2])}),
               ob.bands(s, None, 5, **p), ob.open_spectrum(s, 4, vectors=True, winding=True, **p)]
    names = set()
    for r in results:
        names |= set(r.dims) | set(r.data_vars) | set(r.coords) | set(r.attrs)
        for v in r.data_vars.values():
            names |= set(v.attrs)
    assert names - RESERVED - set(hc.parameters) == set()


def test_a_constant_named_like_a_strip_keyword_is_refused():
    # edge_depth is a keyword of the strip spectrum: as a constant it would be swallowed by it
    for name in ("edge_depth", "edge", "edge_weight"):
        with pytest.raises(LatticeError, match="reserved"):
            ob.Bond("A", "A", (1, 0), name, "kother")


def test_reserved_names_cover_every_keyword_of_the_functions_that_take_parameters():
    # a parameter named like a keyword argument would be swallowed by it (omega=..., n=...);
    # the front door's functions, and every function of the modules that take parameters
    # (a subpackage with all its submodules)
    import importlib
    import pkgutil

    mods = [ob]
    for name in ("dynamics", "sample", "spectra", "exceptional", "sweep", "moduli", "edges", "inertia", "work",
                 "strips", "skin", "strip_geometry"):
        mod = importlib.import_module(f"oddbands.{name}")
        mods.append(mod)
        for info in pkgutil.walk_packages(getattr(mod, "__path__", []), prefix=f"{mod.__name__}."):
            if not info.name.rsplit(".", 1)[-1].startswith("_"):  # a private module's functions are internal
                mods.append(importlib.import_module(info.name))
    front = {n: getattr(ob, n) for n in ob.__all__}
    missing = {}
    def public(mod):
        # a module's public functions: its __all__, else what it defines (not its helper imports)
        if mod is ob:
            return front
        names = getattr(mod, "__all__", None)
        if names is None:
            names = [n for n, f in vars(mod).items() if getattr(f, "__module__", None) == mod.__name__]
        return {n: getattr(mod, n) for n in names}

    for mod in mods:
        for fname, f in public(mod).items():
            if fname.startswith("_") or not inspect.isfunction(f):
                continue
            sig = inspect.signature(f).parameters
            if any(p.kind is p.VAR_KEYWORD for p in sig.values()):
                names = {n for n, p in sig.items() if p.kind is not p.VAR_KEYWORD} - RESERVED
                if names:
                    missing[fname] = sorted(names)
    assert not missing


def test_allowed_names_still_work():
    lat = ob.Lattice(TRI.vectors, TRI.sites, tuple(ob.Bond(b.tail, b.head, b.cell, "alpha", "kappa")
                                                   for b in TRI.bonds))
    lam = ob.spectrum(lat, [[0.3, 0.2]], alpha=1.0, kappa=0.5).eigenvalue.values
    np.testing.assert_array_equal(lam, ob.spectrum(TRI, [[0.3, 0.2]], k=1.0, ko=0.5).eigenvalue.values)
    tex = ob.cauchy_born(lat).latex()
    assert r"\alpha" in tex and r"\kappa" in tex and "lpha" not in tex.replace(r"\alpha", "")


@pytest.mark.parametrize("bad", [np.array([1.0 + 0.5j]), np.complex128(1 + 1e-3j), 1 + 2j, [1.0, 2j]])
def test_complex_inputs_are_refused_not_truncated(bad):
    with pytest.raises(ParameterError, match="complex"):
        ob.spectrum(TRI, [[0.1, 0.2]], k=1.0, ko=bad)
    with pytest.raises(ParameterError, match="complex"):
        ob.stability(TRI, n=4, k=bad, ko=0.0)
    with pytest.raises(ValueError, match="complex"):
        ob.spectrum(TRI, np.array([[0.1 + 1j, 0.2]]), k=1.0, ko=0.0)


@pytest.mark.parametrize("bad, words", [
    (True, "parameter k must be a real number, got the bool True"),
    (np.True_, "parameter k must be a real number, got the bool"),
    (np.array([True, False]), "parameter k must be real numbers, got booleans"),
    (1 + 0j, "parameter k must be real, got the complex value"),  # zero imaginary part: still refused
    (np.array([1.0 + 0j]), "parameter k must be real numbers, got complex values"),
    (10**400, r"parameter k = 1000.*\.\.\. is too large for a float"),
    (None, "parameter k must be a real number, got None"),
    ([1.0, None], "parameter k must be a real number, got None"),
])
def test_non_real_constants_are_refused_naming_the_parameter(bad, words):
    # True is not 1.0, 1+0j is a complex result, 10**400 no float, None no value at all
    for call in (lambda: ob.spectrum(TRI, [[0.1, 0.2]], k=bad, ko=0.5),
                 lambda: ob.stability(TRI, n=4, k=bad, ko=0.0)):
        with pytest.raises(ParameterError, match=words):
            call()
    assert ob.spectrum(TRI, [[0.1, 0.2]], k=1, ko=np.int64(0)).eigenvalue.shape == (1, 2)  # ints still pass


def test_cli_bands_uses_a_default_path_of_the_lattice(capsys):
    for name, path in (("square", "GXMG"), ("triangular", "GMKG"), ("kagome", "GMKG")):
        assert cli.main(["bands", name, "--n", "6"]) == 0
        out = capsys.readouterr().out
        assert out.startswith(f"# {name} {path}")


def test_dask_sweeps_are_scale_free_too():
    pytest.importorskip("dask")
    from oddbands import sweep

    g = ob.bz_grid(TRI, 8)
    ref = sweep.sweep(TRI, g, k=1.0, ko=[0.1, 0.5]).eigenvalue.values
    for s in (1e-300, 1e300):
        for compute in (True, False):
            ds = sweep.sweep(TRI, g, compute=compute, k=s, ko=np.array([0.1, 0.5]) * s)
            np.testing.assert_array_equal(ds.ko.values, np.array([0.1, 0.5]) * s)
            lam = ds.eigenvalue.values
            np.testing.assert_allclose(lam / s, ref, rtol=1e-13, atol=1e-13 * np.abs(ref).max())
