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


@pytest.mark.parametrize("cycle", [dilation_rotation_cycle, shear_cycle])
@pytest.mark.parametrize("lat, p", [(ob.triangular(), dict(k=1.0, ko=0.7)), (staggered_honeycomb(), STAG)])
def test_both_directions_and_continuum_limit(cycle, lat, p):
    amps = np.array([8e-3, 4e-3, 2e-3])
    diffs = []
    for a in amps:
        fwd = work_cycle(lat, cycle(a, a), **p)
        rev = work_cycle(lat, cycle(a, a, reverse=True), **p)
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
