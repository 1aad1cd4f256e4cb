"""Symbolic Cauchy–Born against exact tables, the long-wavelength limit and a numeric route."""
import numpy as np
import pytest
import sympy as sp

import oddbands as ob
from oddbands.moduli import CauchyBornError, long_wavelength_matrix
from oddbands.numeric import ParameterError
from oddbands.symbolic import parameter_symbol
from oddbands.moduli import long_wavelength_agrees, numeric_stiffness

S3 = sp.sqrt(3)
P = {n: parameter_symbol(n) for n in ("k", "ko", "k1", "ko1", "k2", "ko2")}


def test_triangular_moduli_exact():
    m = ob.cauchy_born(ob.triangular()).moduli
    k, ko = P["k"], P["ko"]
    expected = {"B": S3 * k / 2, "mu": S3 * k / 4, "A": S3 * ko / 2, "Ko": S3 * ko / 4}
    for name, value in expected.items():
        assert sp.simplify(m[name] - value) == 0
    assert m["anisotropy"] == 0


def test_honeycomb_moduli_exact_and_torque_free_condition():
    m = ob.cauchy_born(ob.honeycomb()).moduli
    k1, ko1, k2, ko2 = P["k1"], P["ko1"], P["k2"], P["ko2"]
    expected = {"B": (k1 + 6 * k2) / (2 * S3), "A": (ko1 + 6 * ko2) / (2 * S3), "mu": S3 * k2 / 2, "Ko": S3 * ko2 / 2}
    for name, value in expected.items():
        assert sp.simplify(m[name] - value) == 0
    assert sp.simplify(m["A"].subs(ko1, -6 * ko2)) == 0
    # scale-free: the same moduli with a unit NN distance
    m3 = ob.cauchy_born(ob.honeycomb(a=S3)).moduli
    assert all(sp.simplify(m3[n] - m[n]) == 0 for n in ("B", "mu", "A", "Ko"))


@pytest.mark.parametrize("lattice", [ob.triangular(), ob.honeycomb(), ob.honeycomb(nnn=False),
                                     ob.square(diagonals=True)], ids=lambda lat: lat.name)
def test_long_wavelength_limit_of_D_equals_V_over_n_q_q_K(lattice):
    assert long_wavelength_agrees(lattice)


def _numeric_K(lattice, params):
    """The slow reference route (nonlinear forces, numeric relaxation, finite differences)."""
    return numeric_stiffness(lattice, **params)


@pytest.mark.parametrize("lattice, fixed", [(ob.triangular(), {}), (ob.honeycomb(), {}),
                                            (ob.square(diagonals=True), {}), (ob.kagome(), {})],
                         ids=["triangular", "honeycomb", "square-diagonals", "kagome"])
def test_cauchy_born_equals_nonlinear_numeric_route(lattice, fixed):
    rng = np.random.default_rng(31)
    cb = ob.cauchy_born(lattice)
    for _ in range(2):
        params = {p: (rng.uniform(-1, 1) if p.startswith("ko") else rng.uniform(0.3, 2)) for p in lattice.parameters}
        subs = {parameter_symbol(p): v for p, v in params.items()}
        exact = np.array(sp.Array(cb.K).subs(subs).tolist(), dtype=float)
        np.testing.assert_allclose(_numeric_K(lattice, params), exact, atol=1e-8)


def driven_zero_mode_lattice():
    """Site B sits between A and its x-neighbour on two collinear bonds (its y-motion stretches
    nothing). With different odd constants on the two bonds, a strain pushes B sideways."""
    half = sp.Rational(1, 2)
    return ob.Lattice(((1, 0), (0, 1)), (ob.Site("A", (0, 0)), ob.Site("B", (half, 0))),
                      (ob.Bond("A", "A", (0, 1)), ob.Bond("A", "A", (1, 1), "k2", "ko2"),
                       ob.Bond("A", "A", (-1, 1), "k2", "ko2"),
                       ob.Bond("A", "B", (0, 0), "ka", "koa"), ob.Bond("B", "A", (1, 0), "kb", "kob")),
                      name="driven")


def test_driven_zero_mode_raises_an_error_naming_the_mode():
    with pytest.raises(CauchyBornError, match=r"zero mode \[A: \(0, 0\), B: \(0, -?1\)\]"):
        ob.cauchy_born(driven_zero_mode_lattice())


def test_undriven_zero_mode_still_gives_a_unique_stress():
    # equal odd constants: B's sideways force cancels; the zero mode stays but stresses nothing
    lat = driven_zero_mode_lattice()
    cb = ob.cauchy_born(lat, ka=1, kb=1, koa=sp.Rational(3, 10), kob=sp.Rational(3, 10))
    assert len(cb.zero_modes) == 1
    bx, by = cb.zero_modes[0]["B"]
    assert abs(bx) < 1e-12 and abs(abs(by) - 1) < 1e-12 and cb.zero_modes[0]["A"] == (0.0, 0.0)
    params = {"k": 1.3, "ko": 0.2, "k2": 0.7, "ko2": -0.4, "ka": 1.0, "kb": 1.0, "koa": 0.3, "kob": 0.3}
    subs = {parameter_symbol(p): v for p, v in params.items()}
    exact = np.array(sp.Array(cb.K).subs(subs).tolist(), dtype=float)
    np.testing.assert_allclose(_numeric_K(lat, params), exact, atol=1e-8)


def test_kagome_twist_is_reported_and_blocks_the_dynamic_limit():
    cb = ob.cauchy_born(ob.kagome())
    assert len(cb.zero_modes) == 1  # the twist: statics unique (checked numerically above)
    with pytest.raises(CauchyBornError, match="slow near Γ"):
        long_wavelength_matrix(ob.kagome())


def test_fixed_parameters_and_bad_names():
    cb = ob.cauchy_born(ob.honeycomb(), ko1=-6 * P["ko2"])
    assert cb.moduli["A"] == 0
    with pytest.raises(ParameterError, match="no parameter"):
        ob.cauchy_born(ob.triangular(), k3=1)
    with pytest.raises(ParameterError, match="string"):
        ob.cauchy_born(ob.triangular(), k="1")


def test_latex_of_the_moduli():
    cb = ob.cauchy_born(ob.honeycomb())
    tex = cb.latex()
    assert tex.startswith("\\begin{aligned}") and tex.endswith("\\end{aligned}")
    assert "\\mu &= \\frac{\\sqrt{3} k_{2}}{2}" in tex and "K^o &= \\frac{\\sqrt{3} k^o_{2}}{2}" in tex
    assert "k^o_{1} + 6 k^o_{2}" in tex  # A ∝ k1^o + 6 k2^o


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf"), np.nan, sp.nan, sp.oo])
def test_non_finite_parameters_raise_parameter_error(bad):
    # nan/inf used to nsimplify to sympy nan/oo and come back as all-zero moduli
    with pytest.raises(ParameterError, match="finite"):
        ob.cauchy_born(ob.triangular(), ko=bad)


def test_moduli_function_is_the_exact_moduli_along_a_parameter_line():
    from fractions import Fraction

    from oddbands.moduli import moduli_function

    # the Fig. 2 family k1^o = x, k2^o = -x/6 at k1 = 9.6, k2 = 0.4 (SI Eqs. HexB-HexK)
    f = moduli_function(ob.honeycomb(), ("B", "mu", "A", "Ko"), {"ko1": 1, "ko2": Fraction(-1, 6)}, k1=9.6, k2=0.4)
    x = np.linspace(-3, 6, 7)
    B, mu, A, Ko = f(x)
    s3 = np.sqrt(3)
    np.testing.assert_allclose(B, s3 * (9.6 + 6 * 0.4) / 6 * np.ones_like(x), rtol=1e-14)
    np.testing.assert_allclose(mu, s3 * 0.4 / 2 * np.ones_like(x), rtol=1e-14)
    np.testing.assert_allclose(A, 0 * x, atol=1e-14)  # A = √3(k1^o + 6k2^o)/6 vanishes on this line
    np.testing.assert_allclose(Ko, s3 / 2 * (-x / 6), rtol=1e-14, atol=1e-15)
    assert all(v.shape == x.shape for v in (B, mu, A, Ko))
    with pytest.raises(ParameterError, match=r"still depend on \['k2'\]"):
        moduli_function(ob.honeycomb(), ("B",), {"ko1": 1}, k1=1.0)
    with pytest.raises(ParameterError, match="both on the line"):
        moduli_function(ob.triangular(), ("B",), {"k": 1}, k=1.0)
    with pytest.raises(ValueError, match="unknown moduli"):
        moduli_function(ob.triangular(), ("nu",), {"k": 1})
