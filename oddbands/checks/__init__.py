r"""Checks of the paper's printed derivations, each claim transcribed once as data.

Every :class:`Claim` carries the printed expression(s) (``printed``, a function building
them from the paper's text, with its section/equation reference and the reading checked
where the text is ambiguous) and a ``verify`` function that derives the same object
independently through the package — the symbolic D(q), Cauchy–Born, the continuum module,
the spectrum — and compares. :func:`check` runs them; ``oddbands check`` prints the table,
writes ``figures/derivation_checks.md`` and, with ``--json``, a list of
``{"id", "reference", "verdict", "reading", "detail"}``. ``verdict`` is "agrees" or "disagrees";
``reading`` names the reading of an ambiguous text under which it holds ("" if the text is
unambiguous), so "agrees" with reading X is the verdict "agrees under reading X" (the
Markdown report and the CLI table print it so).

A claim's verdict depends on its printed data: :func:`check` takes ``printed=`` overrides,
so a deliberately wrong transcription of an agreeing claim must come out ``disagrees``.

Layout: :mod:`.claim` (what a claim is, shared symbols, comparison helpers), one module per
part of the paper (:mod:`.lattice_claims`, :mod:`.continuum_claims`, :mod:`.dynamics_claims`:
work cycles, numerics and figures), :mod:`.registry` (:data:`CLAIMS`, :func:`check`) and
:mod:`.report` (Markdown and JSON). A new claim goes into the module of its part, as a
``Claim`` constant beside its ``_printed_``/``_verify_`` functions, and into that module's
``CLAIMS`` tuple, and its id into :data:`.registry.ORDER`.
"""
from ..symbolic import qx, qy  # noqa: F401 (re-exported for transcriptions)
from .claim import A_, B_, EPS, S3, Claim, Ko_, k, k1, k2, ko, ko1, ko2, mu_, r_  # noqa: F401 (the shared symbols)
from .registry import CLAIMS, check
from .report import report_markdown, to_json, verdict_text

__all__ = ["Claim", "CLAIMS", "check", "report_markdown", "to_json", "verdict_text"]
