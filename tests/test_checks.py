"""Derivation checks: every id runs, and each verdict follows from the printed data."""
import json

import pytest
import sympy as sp

from oddbands import checks, cli
from oddbands.checks import A_, B_, Ko_, k1, k2, ko, ko1, ko2, mu_, qx, qy

IDS = ["tri_A_matrix", "tri_closed_form_spectrum", "tri_moduli", "hc_dynamical_matrix", "hc_moduli", "hc_A_zero",
       "coarse_graining_formula", "eta_relation", "stiffness_matrix_definition", "continuum_eom_components",
       "continuum_matrix", "continuum_spectrum", "ep_line", "instability_line", "eigenvectors", "critical_ratio",
       "poisson_odd_young", "work_cycle", "fig1c_caption_work", "fig2_parameters", "fig2_stability"]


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
            "continuum_eom_components", "work_cycle", "fig1c_caption_work", "fig2_parameters", "fig2_stability"}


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
    }[claim_id]
    return wrong(data) if wrong else None


@pytest.mark.parametrize("claim_id", sorted(set(IDS) - DISAGREE - {"coarse_graining_formula"}))
def test_a_wrong_transcription_of_an_agreeing_claim_is_caught(claim_id):
    (res,) = checks.check([claim_id], printed={claim_id: _perturb(claim_id)})
    assert res["verdict"] == "disagrees" and res["difference"] > 0


def test_the_corrected_forms_of_disagreeing_claims_agree():
    fixes = {
        "tri_A_matrix": {**checks._printed_tri_A(), "yy": 3 - 3 * sp.cos(qx / 2) * sp.cos(sp.sqrt(3) * qy / 2)},
        "eta_relation": None,  # checked per lattice below
        "continuum_eom_components": {
            c: {v: e.subs(A_, -A_) for v, e in d.items()} for c, d in checks._printed_eom().items()},
        "work_cycle": {"coef01": A_, "coef23": -2 * Ko_},
        "fig1c_caption_work": {"torque_density": 2 * A_, "work_by_solid": -2 * A_},
        "fig2_stability": {"stable_for_all_k1o_in": (0.0, 5.5)},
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
    assert all(set(d) == {"id", "reference", "verdict", "detail"} for d in doc)
    text = report.read_text()
    assert "| `tri_moduli` |" in text and "**agrees**" in text

