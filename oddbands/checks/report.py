"""The results of :func:`~oddbands.checks.check` as text: the verdict with its reading, the
Markdown report (``figures/derivation_checks.md``) and the JSON of ``oddbands check --json``."""
from __future__ import annotations

import json


def verdict_text(result, mark=""):
    """"agrees" / "disagrees", followed by "under reading: X" when the claim names a reading."""
    text = f"{mark}{result['verdict']}{mark}"
    return f"{text} under reading: {result['reading']}" if result["reading"] else text


def report_markdown(results):
    """The results as a Markdown table (``figures/derivation_checks.md``)."""
    lines = ["# Derivation checks of \"Odd elasticity\" (Scheibner et al. 2020)", "",
             "Each printed claim is derived independently by oddbands (`oddbands check`).", "",
             "| id | reference | verdict | difference | detail |", "| --- | --- | --- | --- | --- |"]
    for r in results:
        detail = r["detail"].replace("|", "\\|").replace("\n", " ")
        lines.append(f"| `{r['id']}` | {r['reference']} | {verdict_text(r, '**')} | {r['difference']:.3g} | {detail} |")
    n = sum(r["verdict"] == "agrees" for r in results)
    lines += ["", f"{n} of {len(results)} claims agree."]
    return "\n".join(lines) + "\n"


def to_json(results):
    """A JSON list of ``{"id", "reference", "verdict", "reading", "detail"}``, one per result."""
    return json.dumps([{k: r[k] for k in ("id", "reference", "verdict", "reading", "detail")} for r in results],
                      ensure_ascii=False)
