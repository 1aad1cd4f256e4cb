"""The second-order Taylor polynomial of D(q) at q = 0 that the coarse-graining claim
differentiates (``lattice_claims``): exact for what it accepts, an error for the rest."""
from __future__ import annotations

import sympy as sp

from ..symbolic import qx, qy


def _two_jet(D):
    r"""D(q), shape (2n, 2n), with each q-dependent factor replaced by its Taylor polynomial to
    second order at q = 0: :math:`e^{a} \to 1 + a + a^2/2`, :math:`\sin a \to a`, for ``a``
    linear in q with no constant term (``symbolic.dynamical_matrix``: Bloch phases, the sin² form);
    q-free factors (``exp(iπ/7)``, ``sin(t)``) are left alone. Each entry must be a polynomial in q
    and those factors: then what is dropped is O(q^3), in products too, so the values and first
    and second q-derivatives at q = 0, all the formula uses, are exactly D's. Differentiating the
    polynomials instead of D's exponentials cut the K's CPU by ~25% (best of 9: 0.93-1.17 s ->
    0.70-0.84 s; K identical, entry by entry). Anything else raises ``ValueError`` naming the entry: another
    function of q (cos, sqrt), a shifted argument (``exp(iq_x + 1)``), division (``sin(q_x)/q_x``)."""
    return sp.Matrix(D.rows, D.cols, lambda i, j: _entry_two_jet(D[i, j], (i, j)))


def _entry_two_jet(e, ij):
    """The two-jet of the entry ``e = D[ij]`` (see ``_two_jet``); an error names it."""
    q = (qx, qy)
    name = lambda: f"D[{ij[0]}, {ij[1]}] = {e}"  # noqa: E731 -- printed only on error (printing is most of the cost)
    jets, marks = {}, {}
    for f in e.atoms(sp.Function):
        if not f.free_symbols & set(q):
            continue  # a constant factor: exact as it stands
        a = f.args[0] if f.func in (sp.exp, sp.sin) else None
        if a is None or not a.is_polynomial(*q) or any(sum(m) != 1 for m in sp.Poly(a, *q).monoms()):
            raise ValueError(f"{name()} depends on q through {f}: no second-order rule for it "
                             "(only exp and sin of arguments linear in q with no constant term)")
        jets[f], marks[f] = (1 + a + a**2 / 2 if f.func is sp.exp else a), sp.Dummy()
    # checked on e, not on its jet: a quotient can cancel to a polynomial ((e^x - 1 - x - x²/2)/x³ -> 0, value 1/6)
    if not e.xreplace(marks).is_polynomial(*q, *marks.values()):
        raise ValueError(f"{name()} is not a polynomial in q and its exp/sin factors: no second-order rule for it")
    J = e.xreplace(jets)
    if not J.is_polynomial(*q):  # implied by the checks above; the result's contract
        raise ValueError(f"{name()}: its two-jet {J} is not a polynomial in q")
    return J
