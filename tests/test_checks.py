"""Derivation checks: every id runs, and each verdict follows from the printed data."""
import json

import pytest
import sympy as sp

from oddbands import checks, cli
from oddbands.checks import continuum_claims, dynamics_claims, lattice_claims
from oddbands.checks import A_, B_, Ko_, k1, k2, ko, ko1, ko2, mu_, qx, qy

IDS = ["tri_A_matrix", "tri_closed_form_spectrum", "tri_moduli", "hc_dynamical_matrix", "hc_moduli", "hc_A_zero",
       "coarse_graining_formula", "eta_relation", "stiffness_matrix_definition", "continuum_eom_components",
       "continuum_matrix", "continuum_spectrum", "ep_line", "instability_line", "eigenvectors", "critical_ratio",
       "poisson_odd_young", "work_cycle", "fig1c_caption_work", "fig2_parameters", "fig2_stability",
       "micro_spectrum_equation", "elastodynamics_fourier", "bond_torque_handedness", "fig1b_rotation_sense",
       "isoform_factor", "mateq_strain_vector", "numerics_initial_strain", "nu_odd_definitions",
       "dissipation_balance", "eigvecs_normalisation", "fig2_numbers", "fig3_circle", "fig_panel_references"]


@pytest.fixture(scope="module")
def results():
    return {r["id"]: r for r in checks.check()}


def test_every_claim_of_the_issue_is_checked(results):
    assert list(results) == IDS
    for r in results.values():
        assert r["verdict"] in ("agrees", "disagrees") and r["reference"] and r["detail"]
        # the verdict must follow from the measured difference, not stand on its own: an
        # agreeing claim differs by round-off at most (the one numeric claim: ~4e-14 of
        # O(1) values), a disagreeing one by a finite amount and names its correction
        if r["verdict"] == "agrees":
            assert r["difference"] <= 1e-12, r["id"]
        else:
            assert r["difference"] > 1e-6 and "Corrected:" in r["detail"], r["id"]
    # and which claims fail was derived by hand (DISAGREE below), not read off the code
    assert {i for i, r in results.items() if r["verdict"] == "disagrees"} == DISAGREE


# Verdicts derived by hand in the session notes (and by the test files named): the printed
# A_yy is off by 1 (test_symbolic); B^01_yy has a sign slip and C^00 unswapped arguments
# (test_symbolic); η = nγ/V (two sites: factor 2); the written K^{αβ} definition does not
# give Eq. isoform2; Eq. bulkeqomB flips the sign of A; the SI work formula transposes K;
# the Fig. 1c caption misses the factor 2 of Eq. Kab; k1^o >= 0 with k1^o = -6k2^o gives
# K^o <= 0; the Fig. 2 family goes unstable at K before k1^o = 6.
DISAGREE = {"tri_A_matrix", "hc_dynamical_matrix", "eta_relation", "stiffness_matrix_definition",
            "continuum_eom_components", "work_cycle", "fig1c_caption_work", "fig2_parameters", "fig2_stability",
            # issue 13, each derived by hand first: γu̇ = −Du gives −iγω = −λ; ∂_i∂_m -> −q_iq_m; a stretched
            # bond with k^o > 0 turns counter-clockwise (conventions item 2); S1 strain -> −2K^o S2 stress is a
            # clockwise turn for K^o > 0; σ^0 = 2Bu^0 from Kgeneral; with u_xy = 0, u^1 = u_yx = u^3; the
            # dissipation η|u̇|²T carries η; B = 0 divides Eq. eigvecs by zero; a 30-cell-high
            # sample relaxes on times ~ L²/(Vμ/nγ) ≫ 1; Fig. 2 has panels a–c only
            "micro_spectrum_equation", "elastodynamics_fourier", "bond_torque_handedness", "fig1b_rotation_sense",
            "isoform_factor", "mateq_strain_vector", "dissipation_balance",
            "eigvecs_normalisation", "fig2_numbers", "fig_panel_references"}


def test_verdicts(results):
    assert {i for i, r in results.items() if r["verdict"] == "disagrees"} == DISAGREE


def _perturb(claim_id):
    """A deliberately wrong transcription of an agreeing claim."""
    data = next(c for c in checks.CLAIMS if c.id == claim_id).printed()
    S3 = sp.sqrt(3)
    wrong = {
        "tri_closed_form_spectrum": lambda d: {**d, "discriminant": d["discriminant"] + sp.cos(qx) / 10},
        "tri_moduli": lambda d: {**d, "Ko": S3 * ko / 2},
        "hc_moduli": lambda d: {**d, "mu": S3 * (k2 + k1 / 10) / 2},
        "hc_A_zero": lambda d: sp.Eq(ko1, -3 * ko2),
        "coarse_graining_formula": None,
        "continuum_matrix": lambda d: d.subs(A_, -A_),
        "continuum_spectrum": lambda d: (d[0], d[1] + A_ * Ko_),
        "ep_line": lambda d: (d[0], 1 / d[0] + d[0]),
        "instability_line": lambda d: (d[0], d[1], -(d[1] + d[1] ** 2 + d[0] ** 2) / d[0]),
        "eigenvectors": lambda d: (d[0], d[1], [(a, -b, n) for a, b, n in d[2]]),
        "critical_ratio": lambda d: 1 / sp.sqrt(2),
        "poisson_odd_young": lambda d: {**d, "nu_odd": Ko_ * mu_ / (Ko_**2 + mu_**2 + B_ * mu_)},
        "nu_odd_definitions": lambda d: {**d, "main": -continuum_claims._uyx / continuum_claims._uyy},
        "fig3_circle": lambda d: {**d, "radius": 2 * dynamics_claims._q * dynamics_claims._R},
        "numerics_initial_strain": lambda d: {**d, "uyx_coef": -2},
    }[claim_id]
    return wrong(data) if wrong else None


@pytest.mark.parametrize("claim_id", sorted(set(IDS) - DISAGREE - {"coarse_graining_formula"}))
def test_a_wrong_transcription_of_an_agreeing_claim_is_caught(claim_id):
    (res,) = checks.check([claim_id], printed={claim_id: _perturb(claim_id)})
    assert res["verdict"] == "disagrees" and res["difference"] > 0


def test_the_corrected_forms_of_disagreeing_claims_agree():
    fixes = {
        "tri_A_matrix": {**lattice_claims._printed_tri_A(), "yy": 3 - 3 * sp.cos(qx / 2) * sp.cos(sp.sqrt(3) * qy / 2)},
        "eta_relation": None,  # checked per lattice below
        "continuum_eom_components": {
            c: {v: e.subs(A_, -A_) for v, e in d.items()} for c, d in continuum_claims._printed_eom().items()},
        "work_cycle": {"coef01": A_, "coef23": -2 * Ko_},
        "fig1c_caption_work": {"torque_density": 2 * A_, "work_by_solid": -2 * A_},
        "fig2_stability": {"stable_for_all_k1o_in": (0.0, 5.5)},
        "micro_spectrum_equation": {"sign_of_D": -1, "closed_form_drag": "gamma"},
        "elastodynamics_fourier": {"sign": -1},
        "bond_torque_handedness": {"ko_sign": 1, "extension": "counterclockwise", "compression": "clockwise"},
        "fig1b_rotation_sense": {**dynamics_claims._printed_fig1b(), "caption_sense": "clockwise"},
        "isoform_factor": {"factor": 1},
        "mateq_strain_vector": {**continuum_claims._printed_mateq(), "u1": continuum_claims._u3,
                                "uyx_from_tau": (continuum_claims._u1 + continuum_claims._u3) / 2},
        "dissipation_balance": {**dynamics_claims._printed_dissipation(),
                                "dissipation": 2 * sp.pi * dynamics_claims._eta * dynamics_claims._w * dynamics_claims._R**2},
        "eigvecs_normalisation": {**dynamics_claims._printed_eigvecs_movie2(),
                                  "vector": lambda B, mu, A, Ko, sign: dynamics_claims._eigvec_limit(B, A, Ko, sign)},
        "fig2_numbers": {**dynamics_claims._printed_fig2_numbers(), "t_final": 1000.0},
        "fig_panel_references": {**dynamics_claims._printed_panels(), "references": [
            r if r[0] != "2" or r[1] in "ab" else ("2", "c") for r in dynamics_claims._printed_panels()["references"]]},
    }
    for cid, data in fixes.items():
        if data is None:
            continue
        (res,) = checks.check([cid], printed={cid: data})
        assert res["verdict"] == "agrees", (cid, res["detail"])
    # η = nγ/V: with the printed η = γ/V the triangular lattice (n = 1) agrees, only n > 1 fails
    (res,) = checks.check(["eta_relation"])
    assert "triangular (n = 1): η V/γ = 1.000000" in res["detail"] and "η V/γ = 2.000000" in res["detail"]


def test_unknown_ids_are_refused():
    with pytest.raises(ValueError, match="unknown claim"):
        checks.check(["no_such_claim"])


def test_cli_json_and_report(tmp_path, capsys):
    report = tmp_path / "checks.md"
    cli.main(["check", "--json", "--only", "tri_moduli", "--only", "ep_line", "--report", str(report)])
    doc = json.loads(capsys.readouterr().out)
    assert [d["id"] for d in doc] == ["tri_moduli", "ep_line"]
    assert all(set(d) == {"id", "reference", "verdict", "reading", "detail"} for d in doc)
    text = report.read_text()
    assert "| `tri_moduli` |" in text and "**agrees**" in text



def test_the_disagreeing_new_claims_still_catch_a_wrong_value_in_their_right_parts():
    # the parts of a disagreeing claim that hold are checked too: break one and the corrected form fails
    fixed = {**continuum_claims._printed_mateq(), "u1": continuum_claims._u3, "uyx_from_tau": (continuum_claims._u1 + continuum_claims._u3) / 2}
    cases = {
        "mateq_strain_vector": {**fixed, "uxx": 2 * fixed["uxx"]},
        "fig1b_rotation_sense": {**dynamics_claims._printed_fig1b(), "caption_sense": "clockwise", "S1_strain_to_S2_stress": +1},
        "dissipation_balance": {**dynamics_claims._printed_dissipation(), "omega": 2 * checks.Ko_ * dynamics_claims._q**2 / dynamics_claims._eta,
                                "dissipation": 2 * sp.pi * dynamics_claims._eta * dynamics_claims._w * dynamics_claims._R**2},
        "fig2_numbers": {**dynamics_claims._printed_fig2_numbers(), "t_final": 1000.0, "dt": 0.1},
        "micro_spectrum_equation": {"sign_of_D": -1, "closed_form_drag": "eta"},
    }
    for cid, data in cases.items():
        (res,) = checks.check([cid], printed={cid: data})
        assert res["verdict"] == "disagrees", cid


def test_panel_transcription_matches_the_paper_source():
    """The panel references and caption labels are transcribed as data; re-derive them from the LaTeX."""
    import re
    from pathlib import Path

    tex = Path("/work/shared/paper/odd_elasticity.tex")
    if not tex.exists():
        pytest.skip("paper source not available")
    text = tex.read_text()
    body = text.split("\\section{Methods}")[0]
    captions = {}
    for block in re.findall(r"\\caption\{(.*?)\\label\{(fig\d|fig:Sup2)\}", text, flags=re.S):
        name = {"fig:Sup2": "S1"}.get(block[1], block[1][3:])
        labels = set()
        for spec in re.findall(r"\{\\bf ([a-g](?:\.?-[a-g])?)\.~\}", block[0]):
            labels |= dynamics_claims._panel_set(spec.replace(".", ""))
        captions[name] = "".join(sorted(labels))
    # references outside the captions, in the main text
    outside = re.sub(r"\\caption\{.*?\\label\{[^}]*\}", "", body, flags=re.S)
    refs = set(re.findall(r"Fig(?:ure|\.)~([1-4])([a-g](?:-[a-g])?)", outside))
    printed = dynamics_claims._printed_panels()
    assert captions == printed["captions"]
    assert refs == set(printed["references"])


def test_no_detail_contradicts_its_verdict(results):
    # a "disagrees" whose detail says it agrees under some reading is a verdict nobody can act on:
    # an ambiguous text gets the verdict "agrees" with a named reading instead
    for r in results.values():
        if r["verdict"] == "disagrees":
            assert "agrees under" not in r["detail"].lower(), r["id"]
    assert results["isoform_factor"]["reading"] == ""  # not ambiguous: Kab and isoform name the same K^{αβ}


def test_numerics_initial_strain_agrees_only_under_the_symmetric_reading(results):
    """Independently of the claim's code: the printed initial strain, with ν, ν^o from Eqs. Pois, Oddrat, must
    give a uniaxial stress (σ_yy only) up to a stress-free rotation. As the symmetric strain (u_xy = u_yx) it
    does; as the displacement gradient with u_xy = 0 it leaves a shear stress."""
    import numpy as np
    from oddbands import continuum as cont

    r = results["numerics_initial_strain"]
    assert r["verdict"] == "agrees" and "u_xy = u_yx" in r["reading"]
    assert "under reading: u_xy = u_yx" in checks.report_markdown([r])
    B, mu, Ko = 2 * np.sqrt(3), np.sqrt(3) / 5, -np.sqrt(3) / 4  # Fig. 2 at k1^o = 3
    nu, nu_o = ((B * mu - Ko**2 - mu**2) / (Ko**2 + mu**2 + B * mu), Ko * B / (Ko**2 + mu**2 + B * mu))
    K = np.asarray(cont.stiffness_tensor(B, mu, 0.0, Ko), float)
    eps = 0.01

    def stress(uxy):
        u = np.array([[-nu * eps, uxy], [-nu_o * eps, eps]])  # u_ij = ∂_i u_j: u[1, 0] is u_yx
        return np.einsum("ijmn,mn->ij", K, u)

    s_sym, s_grad = stress(-nu_o * eps), stress(0.0)
    scale = abs(s_sym[1, 1])
    assert s_sym[1, 1] > 0 and np.allclose([s_sym[0, 0], s_sym[0, 1], s_sym[1, 0]], 0, atol=1e-12 * scale)
    assert abs(s_grad[0, 1]) > 1e-2 * scale  # the other reading is not uniaxial
    (other,) = checks.check(["numerics_initial_strain"],
                            printed={"numerics_initial_strain": {**dynamics_claims._printed_numerics_strain(), "uxy_coef": 0}})
    assert other["verdict"] == "disagrees" and other["difference"] > 0
    # and the gradient reading with the relaxed u_yx = −2ν^oε is right
    (fixed,) = checks.check(["numerics_initial_strain"], printed={"numerics_initial_strain": {
        "uxx_coef": -1, "uyx_coef": -2, "uxy_coef": 0}})
    assert fixed["verdict"] == "agrees"


def test_fig_s1_torque_cancellation_in_real_space():
    """The Fig. S1 sub-check of bond_torque_handedness computes something that can fail: the torque
    density of the relaxed honeycomb cell cancels at k1^o = −6k2^o only. Independent reference: the
    Cauchy–Born A (σ^1 = 2Au^0, Eq. isoform2 with the corrected factor) of the symbolic D(q)."""
    from oddbands.moduli import cauchy_born
    from oddbands.library import honeycomb

    A = cauchy_born(honeycomb()).moduli["A"]
    for ko1_, ko2_ in ((1.0, 0.0), (0.0, -1 / 6), (1.0, -1 / 3), (0.4, 0.9)):
        ref = 2 * float(A.subs({ko1: ko1_, ko2: ko2_, k1: 1.0, k2: 0.4}))
        # central difference with h = 1e-5: O(h²) ~ 1e-10 plus round-off/h ~ 1e-11
        assert lattice_claims._hc_torque_density(ko1_, ko2_, 0) == pytest.approx(ref, abs=1e-8)
        assert abs(ref) > 0.1
    assert all(abs(lattice_claims._hc_torque_density(1.0, -1 / 6, a)) < 1e-8 for a in range(4))
    (r,) = checks.check(["bond_torque_handedness"])
    assert "cancel for every linear deformation" in r["detail"]


def test_checks_load_only_when_used():
    """``import oddbands`` must not import the claims (sympy derivations, ~1 s): the package is
    reached lazily, through ``oddbands.check`` or ``oddbands.checks``."""
    import subprocess
    import sys

    code = ("import sys, oddbands; before = any(m.startswith('oddbands.checks') for m in sys.modules); "
            "from oddbands.checks import check; print(before, callable(check))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True"]


def test_an_identically_zero_difference_of_large_terms_is_not_a_discrepancy():
    # 1/(√(k²+1) − k) = √(k²+1) + k exactly; times 1e9 the double rounding of the terms is
    # ~1e-6, above the 1e-8 "nonzero" threshold, but at 50 digits the value is ~1e-40 of them
    from oddbands.checks.claim import _differs

    kk = sp.Symbol("k", positive=True)
    zero = 10**9 * (1 / (sp.sqrt(kk**2 + 1) - kk) - (sp.sqrt(kk**2 + 1) + kk))
    assert sp.simplify(zero) == 0  # the independent verdict
    assert _differs(zero) == (False, 0.0)
    # a true difference of the same terms is still found, and its size reported
    nonzero, size = _differs(zero + kk / 10**6)
    assert nonzero and size > 1e-7


def test_the_coarse_graining_two_jet_keeps_every_derivative_the_formula_uses():
    # the slow reference: D's own entries differentiated, at q = 0, to second order, for both
    # gauges of the triangular and honeycomb lattices (the claim's lattices)
    from oddbands.library import honeycomb, triangular
    from oddbands.symbolic import dynamical_matrix

    for lat in (triangular(), honeycomb()):
        for gauge in ("site", "cell"):
            D = dynamical_matrix(lat, gauge)
            J = lattice_claims._two_jet(D)
            assert not any(e.atoms(sp.exp, sp.sin) for e in J)
            for d in ((), (qx,), (qy,), (qx, qx), (qx, qy), (qy, qy)):
                diff = (D.diff(*d) - J.diff(*d)).subs({qx: 0, qy: 0}) if d else (D - J).subs({qx: 0, qy: 0})
                assert all(sp.simplify(e) == 0 for e in diff), (lat.name, gauge, d)


def test_the_coarse_graining_two_jet_refuses_q_dependence_it_has_no_rule_for():
    t = sp.Symbol("t")
    refused = (
        sp.cos(qx), sp.exp(sp.I * qx + 1), sp.sin(qy + 2), sp.exp(qx**2), sp.exp(sp.I * sp.sin(qx)),
        # review 7 F3: division and roots, which a check of the function atoms alone let through
        # (sin(qx)/qx has ∂²/∂qx² = -1/3 at 0; its naive jet qx/qx = 1 has 0)
        sp.sin(qx) / qx, sp.sqrt(qx**2 + qy**2), 1 / (2 - sp.exp(sp.I * qx)),
        # a quotient whose jet cancels to a polynomial (0) while its value at 0 is 1/6
        (sp.exp(qx) - 1 - qx - qx**2 / 2) / qx**3, sp.exp(t * qx) ** sp.Rational(1, 2),
    )
    for bad in refused:
        # in D[1, 0], beside well-formed entries: the error names the entry
        D = sp.Matrix([[sp.exp(sp.I * qx), 0], [1 + bad, sp.sin(qy) ** 2]])
        with pytest.raises(ValueError, match=r"D\[1, 0\] = .*no second-order rule"):
            lattice_claims._two_jet(D)


def test_the_coarse_graining_two_jet_leaves_q_free_factors_alone_and_stays_exact():
    # review 7 F3: exp(iπ/7)·exp(iqx) (sympy keeps the product) became (1 + iπ/7 - π²/98)(...),
    # and sin(t)·qx became t·qx. The reference: sympy's own derivatives of the unexpanded entries
    t = sp.Symbol("t")
    entries = [sp.exp(sp.I * sp.pi / 7) * sp.exp(sp.I * qx), sp.sin(t) * qx, sp.exp(t) * sp.sin(qx - 2 * qy) ** 2,
               sp.sin(t) * sp.exp(sp.I * t * qx) / sp.exp(sp.I * qy) + sp.cos(t) * sp.sin(qy) ** 3]
    D = sp.Matrix(2, 2, entries)
    J = lattice_claims._two_jet(D)
    at0 = {qx: 0, qy: 0}
    for e, j in zip(D, J):
        assert j.is_polynomial(qx, qy) and not j.has(sp.exp(sp.I * qx), sp.sin(qx))
        assert e.atoms(sp.Function) - j.atoms(sp.Function) == {f for f in e.atoms(sp.Function) if f.has(qx, qy)}
        for d in ((), (qx,), (qy,), (qx, qx), (qx, qy), (qy, qy)):
            ref, jet = (e.diff(*d), j.diff(*d)) if d else (e, j)
            assert sp.expand(ref.subs(at0) - jet.subs(at0)) == 0, (e, d)


def test_the_coarse_graining_two_jet_gives_the_claims_K_entry_by_entry(monkeypatch):
    # the slow reference: the SI formula on D itself, not on its two-jet
    from oddbands.library import honeycomb, triangular

    fast = {}
    for lat in (triangular(), honeycomb()):
        for gauge in ("site", "cell"):
            fast[lat.name, gauge] = lattice_claims._coarse_graining_K(lat, gauge, lat.n_sites / lat.area)
    monkeypatch.setattr(lattice_claims, "_two_jet", lambda D: D)
    for lat in (triangular(), honeycomb()):
        for gauge in ("site", "cell"):
            slow = lattice_claims._coarse_graining_K(lat, gauge, lat.n_sites / lat.area)
            # both are cancel()'s normal form of the same rational function: equal as trees
            assert list(slow) == list(fast[lat.name, gauge]), (lat.name, gauge)


