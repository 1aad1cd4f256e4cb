"""Compiled evaluators: the one numeric seam between the symbolic physics and the sweeps.

* :mod:`oddbands.evaluator.bloch`: D(q) of a lattice (:class:`BlochEvaluator`, one per
  lattice and gauge, printable; the closed-form 2x2 kernel, the real form, the general
  lambdified matrix).
* :mod:`oddbands.evaluator.realspace`: the forces of a finite sample (one CSR product for
  the linear law, one compiled loop over springs for the nonlinear one), imported on use
  (it loads scipy.sparse and numba).

Public entry points validate their input once (:mod:`oddbands.validation`) and hand plain
float arrays to an evaluator; nothing below re-validates.
"""
from .bloch import BlochEvaluator, evaluator

__all__ = ["BlochEvaluator", "evaluator"]
