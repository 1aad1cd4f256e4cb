"""work_cycle: the lattice driven around closed strain cycles with the nonlinear force law."""
import numpy as np
import pytest
from scipy.integrate import quad

import oddbands as ob
from oddbands.numeric import ParameterError
from oddbands.work import dilation_rotation_cycle, shear_cycle, work_cycle

HC = dict(k1=1.0, ko1=0.3, k2=0.4, ko2=-0.2)


def staggered_honeycomb():
    """No inversion symmetry: the two NNN sublattices have their own constants."""
    base = ob.honeycomb()
    bonds = [b if b.k == "k1" else ob.Bond(b.tail, b.head, b.cell, f"k2{b.tail}", f"ko2{b.tail}") for b in base.bonds]
    return ob.Lattice(base.vectors, base.sites, bonds, name="honeycomb-staggered")


STAG = dict(k1=1.0, ko1=0.2, k2A=0.3, ko2A=0.25, k2B=0.5, ko2B=-0.1)


def test_conservative_springs_do_no_net_work_even_far_from_linear():
    # k^o = 0: the bonds have an energy and the relaxed cell returns to its start, so w = 0
    # exactly at any amplitude; a wrong Piola contraction or a missed relaxation would not
    rng = np.random.default_rng(0)
    path = np.concatenate([np.eye(2)[None], np.eye(2) + 0.15 * rng.normal(size=(5, 2, 2)), np.eye(2)[None]])
    for lat, p in ((ob.triangular(), dict(k=1.0, ko=0.0)), (ob.honeycomb(), dict(HC, ko1=0.0, ko2=0.0)),
                   (staggered_honeycomb(), dict(STAG, ko1=0.0, ko2A=0.0, ko2B=0.0))):
        ds = work_cycle(lat, path, quadrature=12, panels=4, continuum=False, **p)
        # strains ~0.3 (det F down to 0.57): 4 panels of 12 Gauss points reach ~1e-17 here
        # (1 panel of 12 leaves 1e-10 on the honeycomb, whose relaxation is strongly nonlinear)
        assert abs(float(ds.work)) < 1e-13, lat.name


def _bond_work(path, k, ko):
    """Independent route for the triangular lattice: -Σ_b ∮ f_b·dd_b bond by bond with
    adaptive quadrature (scipy.quad) on each straight segment, V0 = √3/2."""
    d0s = np.array([[1.0, 0.0], [0.5, np.sqrt(3) / 2], [-0.5, np.sqrt(3) / 2]])
    total = 0.0
    for a, b in zip(path[:-1], path[1:]):
        for d0 in d0s:
            def rate(t, a=a, b=b, d0=d0):
                d = (a + t * (b - a)) @ d0
                r = np.hypot(*d)
                f = -(k * d + ko * np.array([d[1], -d[0]])) * (r - 1) / r  # SI Eq. Force, ε_xy = +1
                return -f @ ((b - a) @ d0)
            total += quad(rate, 0, 1, epsabs=1e-17, epsrel=1e-13)[0]
    return total / (np.sqrt(3) / 2)


def test_triangular_work_equals_bond_by_bond_adaptive_quadrature():
    path = dilation_rotation_cycle(0.05, 0.08, n=3)
    w = float(work_cycle(ob.triangular(), path, continuum=False, k=0.7, ko=1.3).work)
    assert w == pytest.approx(_bond_work(path, 0.7, 1.3), rel=1e-11)


def test_callable_path_agrees_with_its_vertices():
    path = shear_cycle(0.02, -0.03)

    def F(s):  # the same square, parametrised by s in [0, 1]
        i = min(int(s * 4), 3)
        t = s * 4 - i
        return path[i] + t * (path[i + 1] - path[i])

    a = float(work_cycle(ob.honeycomb(), path, continuum=False, **HC).work)
    # 4 panels: each panel is one straight leg, so the derivative stencil stays on one leg
    b = float(work_cycle(ob.honeycomb(), F, panels=4, continuum=False, **HC).work)
    assert b == pytest.approx(a, rel=1e-9)  # fourth-order stencil: ~h^4 · 0 + round-off/h


def test_smooth_callable_circle_in_shear_space_matches_continuum():
    r = 1e-3

    def F(s):
        u = ob.continuum.shear(r * np.cos(2 * np.pi * s), r * np.sin(2 * np.pi * s))
        return np.eye(2) + u.T

    ds = work_cycle(ob.triangular(), F, k=1.0, ko=0.8)
    # continuum: -2K^o·πr², K^o = √3 k^o/4
    assert float(ds.work_continuum) == pytest.approx(-2 * np.sqrt(3) / 4 * 0.8 * np.pi * r**2, rel=1e-10)
    assert abs(float(ds.difference)) < 1e-3 * abs(float(ds.work))


def _split(path, t=0.3):
    """The same polygon with every straight segment cut at the fraction t (same path, other nodes)."""
    mid = path[:-1] + t * (path[1:] - path[:-1])
    return np.concatenate([np.stack([path[:-1], mid], axis=1).reshape(-1, 2, 2), path[-1:]])


@pytest.mark.parametrize("cycle", [dilation_rotation_cycle, shear_cycle])
@pytest.mark.parametrize("lat, p", [(ob.triangular(), dict(k=1.0, ko=0.7)), (staggered_honeycomb(), STAG)])
def test_both_directions_and_continuum_limit(cycle, lat, p):
    amps = np.array([8e-3, 4e-3, 2e-3])
    diffs = []
    for a in amps:
        fwd = work_cycle(lat, cycle(a, a), **p)
        # reversed AND resampled: each segment cut at 0.3 of its length, so no Gauss node of the
        # reversed run mirrors one of the forward run (with the same vertices the symmetric Gauss
        # rule would make rev = −fwd term by term). The work is a property of the oriented path
        # alone, so this fails if the relaxation, the Piola contraction or dF depend on the sampling
        rev = work_cycle(lat, _split(cycle(a, a, reverse=True)), **p)
        # 8 Gauss points per panel on an analytic integrand: quadrature error far below 1e-12 of w;
        # the relaxation's residual (1e-13 k) sets the floor
        assert float(rev.work) == pytest.approx(-float(fwd.work), rel=1e-10, abs=1e-18)
        assert float(rev.work_continuum) == pytest.approx(-float(fwd.work_continuum), rel=1e-12)
        diffs.append(abs(float(fwd.difference)))
    slope = np.polyfit(np.log(amps), np.log(diffs), 1)[0]
    # the work is O(a²); the lattice's nonlinearity adds O(a³) — a cubic term the Fig. 1c
    # loop keeps, while the square shear loop's cubic term integrates to zero (then O(a⁴))
    if cycle is dilation_rotation_cycle:
        assert slope == pytest.approx(3.0, abs=0.1)
    else:
        assert slope > 2.9


def test_continuum_prediction_is_the_closed_form():
    a = 3e-3
    for cycle in (dilation_rotation_cycle, shear_cycle):
        path = cycle(a, a)
        ds = work_cycle(ob.triangular(), path, k=1.0, ko=0.9)
        u = np.swapaxes(path, -1, -2) - np.eye(2)
        A, Ko = np.sqrt(3) / 2 * 0.9, np.sqrt(3) / 4 * 0.9
        assert float(ds.work_continuum) == pytest.approx(ob.continuum.work_closed_form(A, Ko, u), rel=1e-9)


def test_bad_input_is_refused_clearly():
    lat = ob.triangular()
    ok = shear_cycle(0.01, 0.01)
    with pytest.raises(ParameterError, match="not closed"):
        work_cycle(lat, ok[:-1], k=1.0, ko=0.1)
    with pytest.raises(ParameterError, match="shape"):
        work_cycle(lat, np.eye(2), k=1.0, ko=0.1)
    with pytest.raises(ParameterError, match="non-finite"):
        work_cycle(lat, np.where(np.arange(4).reshape(1, 2, 2) == 1, np.nan, ok), k=1.0, ko=0.1)
    with pytest.raises(ParameterError, match="det F"):
        work_cycle(lat, np.array([np.eye(2), -np.eye(2), np.eye(2)]), k=1.0, ko=0.1)
    with pytest.raises(ParameterError):
        work_cycle(lat, ok, k=1.0)  # a missing spring constant
    with pytest.raises(ParameterError, match="array"):
        work_cycle(lat, "shear", k=1.0, ko=0.1)
    with pytest.raises(ParameterError, match="callable"):
        work_cycle(lat, lambda s: np.eye(2) * (1 + s), k=1.0, ko=0.1)  # F(0) != F(1)


def test_kagome_twist_zero_mode_is_tolerated():
    # the kagome twist stretches no bond and the strain does not drive it: the relaxation
    # (Levenberg–Marquardt) must still find force balance and the continuum limit
    amps = np.array([4e-3, 2e-3])
    d = [abs(float(work_cycle(ob.kagome(), dilation_rotation_cycle(a, a), k=1.0, ko=0.5).difference)) for a in amps]
    w = float(work_cycle(ob.kagome(), dilation_rotation_cycle(2e-3, 2e-3), k=1.0, ko=0.5).work)
    assert d[1] < 1e-2 * abs(w) and np.log2(d[0] / d[1]) == pytest.approx(3.0, abs=0.15)


def test_resampling_is_not_vacuous():
    # the split path has other nodes: with 1 Gauss point per panel (midpoint rule, error O(h²)) the
    # two samplings give visibly different numbers, so the agreement above is a test of accuracy
    path = dilation_rotation_cycle(0.05, 0.05, n=2)
    a = float(work_cycle(ob.triangular(), path, quadrature=1, continuum=False, k=1.0, ko=0.7).work)
    b = float(work_cycle(ob.triangular(), _split(path), quadrature=1, continuum=False, k=1.0, ko=0.7).work)
    assert abs(a - b) > 1e-6 * abs(a)


def _circle(s, r=1e-3):
    return np.eye(2) + ob.continuum.shear(r * np.cos(2 * np.pi * s), r * np.sin(2 * np.pi * s)).T


@pytest.mark.parametrize("kw, match", [
    (dict(quadrature="a"), "quadrature must be a positive integer"),
    (dict(quadrature=2.5), "quadrature must be a positive integer"),
    (dict(quadrature=0), "quadrature must be a positive integer"),
    (dict(panels=-1), "panels must be a positive integer"),
    (dict(panels=True), "panels must be a positive integer"),
    (dict(ko=np.array([0.1, 0.2])), "one real number per spring constant"),
    (dict(ko=0.1 + 1j), "parameter ko must be real"),
    (dict(k=np.inf), "parameter k has non-finite"),
])
def test_bad_options_and_parameters_name_the_problem(kw, match):
    with pytest.raises(ParameterError, match=match):
        work_cycle(ob.triangular(), shear_cycle(0.01, 0.01), **{"k": 1.0, "ko": 0.1, **kw})


@pytest.mark.parametrize("F, match", [
    (lambda s: _circle(s) * (np.nan if 0.3 < s < 0.4 else 1.0), "non-finite entries at s = 0.3"),
    (lambda s: "F", "must return real numbers"),
    (lambda s: [[1.0, 0.0], [0.0, "x"]], "must return real numbers"),
    (lambda s: np.eye(3), r"\(2, 2\) gradient; at s = 0 it returned shape \(3, 3\)"),
    (lambda s: np.diag([1.0, -1.0]) @ _circle(s) if 0.3 < s < 0.4 else _circle(s), "det F = -1 at s = 0.3"),
    (lambda s: _circle(s) * (0.0 if 0.6 < s < 0.61 else 1.0), "det F = 0 at s = 0.6"),
])
def test_bad_callable_output_is_a_parameter_error_naming_the_node(F, match):
    # before: a NaN gave a RuntimeWarning in det (an error under filterwarnings=error), a string a
    # bare ValueError from numpy; now each names what is wrong and where on the path
    with pytest.raises(ParameterError, match=match):
        work_cycle(ob.triangular(), F, k=1.0, ko=0.1)
