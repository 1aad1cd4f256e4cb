"""The registry of claims and :func:`check`, which runs them.

:data:`CLAIMS` lists every claim once, grouped by the part of the paper it checks (lattices,
continuum, dynamics/work/figures); the order is the order of the report.
"""
from __future__ import annotations

from . import continuum_claims, dynamics_claims, lattice_claims
from .claim import _has_text, _refuse_text

#: Report order: the claims as the derivation-check issue listed them, then issue 13's additions.
ORDER = ("tri_A_matrix", "tri_closed_form_spectrum", "tri_moduli", "hc_dynamical_matrix", "hc_moduli",
         "hc_A_zero", "coarse_graining_formula", "eta_relation", "stiffness_matrix_definition",
         "continuum_eom_components", "continuum_matrix", "continuum_spectrum", "ep_line", "instability_line",
         "eigenvectors", "critical_ratio", "poisson_odd_young", "work_cycle", "fig1c_caption_work",
         "fig2_parameters", "fig2_stability", "micro_spectrum_equation", "elastodynamics_fourier",
         "bond_torque_handedness", "fig1b_rotation_sense", "isoform_factor", "mateq_strain_vector",
         "numerics_initial_strain", "nu_odd_definitions", "dissipation_balance", "eigvecs_normalisation",
         "fig2_numbers", "fig3_circle", "fig_panel_references")
_ALL = {c.id: c for c in (*lattice_claims.CLAIMS, *continuum_claims.CLAIMS, *dynamics_claims.CLAIMS)}
if sorted(_ALL) != sorted(ORDER):  # a claim added to a part but not to ORDER (or the reverse)
    raise ImportError(f"checks.registry.ORDER and the parts' claims differ: {sorted(set(_ALL) ^ set(ORDER))}")
#: Every claim, in report order.
CLAIMS = [_ALL[cid] for cid in ORDER]


def check(ids=None, printed=None):
    """Run the claims (all, or those in ``ids``); ``printed`` overrides transcriptions by id.

    Returns
    -------
    list of dict
        ``id``, ``reference``, ``verdict`` ("agrees"/"disagrees", under ``reading`` if that is
        not ""), ``detail`` (with the
        corrected expression and the size of the difference), plus ``corrected``,
        ``difference`` and ``reading``.
    """
    printed = printed or {}
    by_id = {c.id: c for c in CLAIMS}
    for cid, data in printed.items():
        labels = cid in by_id and _has_text(by_id[cid].printed())
        _refuse_text(data, f"printed[{cid!r}]", labels)
    known = set(by_id)
    unknown = sorted(set(ids or []) - known) + sorted(set(printed) - known)
    if unknown:
        raise ValueError(f"unknown claim id(s) {unknown}; known: {sorted(known)}")
    out = []
    for c in CLAIMS:
        if ids is not None and c.id not in ids:
            continue
        data = printed[c.id] if c.id in printed else c.printed()
        res = c.verify(data)
        detail = res["detail"]
        if not res["agrees"]:
            detail += f". Corrected: {res['corrected']}. Size of the difference: {res['difference']:.3g}"
        out.append({"id": c.id, "reference": c.reference, "verdict": "agrees" if res["agrees"] else "disagrees",
                    "detail": detail, "corrected": res["corrected"], "difference": res["difference"],
                    "reading": c.reading})
    return out
