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
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Callable

import numpy as np
import sympy as sp

from . import continuum as cont
from .bz import high_symmetry_points
from .moduli import cauchy_born
from .library import honeycomb, triangular
from .numeric import numeric_dynamical_matrix
from .spectra import spectrum, stability
from .symbolic import dynamical_matrix, parameter_symbol, qx, qy

__all__ = ["Claim", "CLAIMS", "check", "report_markdown"]

S3 = sp.sqrt(3)
EPS = sp.Matrix([[0, 1], [-1, 0]])
B_, mu_, A_, Ko_ = sp.symbols("B mu A K_o", real=True)
k, ko = parameter_symbol("k"), parameter_symbol("ko")
k1, ko1, k2, ko2 = (parameter_symbol(n) for n in ("k1", "ko1", "k2", "ko2"))
r_ = sp.Symbol("r", real=True)


@dataclass(frozen=True)
class Claim:
    """One printed claim of the paper.

    Attributes
    ----------
    id, reference, statement : str
    reading : str
        Which reading of an ambiguous text is checked ("" if unambiguous).
    printed : callable () -> object
        Builds the printed expression(s), transcribed from the paper.
    verify : callable (printed) -> dict
        Independent derivation; returns ``agrees`` (bool), ``detail``, ``corrected``,
        ``difference`` (a float: the size of the discrepancy, 0 when it agrees).
    """

    id: str
    reference: str
    statement: str
    printed: Callable
    verify: Callable
    reading: str = ""


# -- helpers ------------------------------------------------------------------------
#: A plain word: what a claim that records a reading as a label ("clockwise", "gamma", a panel
#: letter) may be given. It holds no brackets, quotes, dots or underscores, so it cannot be code.
_LABEL = re.compile(r"[A-Za-z0-9 \-]{1,40}")


def _refuse_text(x, where, labels=False):
    """Transcriptions must be sympy objects or numbers: text would be parsed by sympify.

    With ``labels`` (a claim whose printed data holds label fields, compared as labels and
    never parsed) a plain word (:data:`_LABEL`) is accepted; any other text is refused."""
    from .numeric import ParameterError

    if isinstance(x, (str, bytes)):
        if labels and isinstance(x, str) and _LABEL.fullmatch(x):
            return
        raise ParameterError(f"{where}: give sympy expressions or numbers, not the string {x!r}")
    if isinstance(x, dict):
        for k, v in x.items():
            _refuse_text(v, f"{where}[{k!r}]", labels)
    elif isinstance(x, (list, tuple, set)) or (isinstance(x, np.ndarray) and x.dtype.kind in "USVO"):
        for v in (x.ravel() if isinstance(x, np.ndarray) else x):
            _refuse_text(v, where, labels)


def _has_text(x):
    if isinstance(x, str):
        return True
    if isinstance(x, dict):
        return any(_has_text(v) for v in x.values())
    if isinstance(x, (list, tuple, set)):
        return any(_has_text(v) for v in x)
    return False


def _expr(expr):
    """A sympy object from a sympy object or a number; text is never parsed."""
    from .numeric import ParameterError

    if isinstance(expr, (str, bytes)):
        raise ParameterError(f"expected a sympy expression or a number, got the string {expr!r}")
    return sp.sympify(expr, strict=True)


def _zero(expr):
    return sp.expand(_expr(expr).rewrite(sp.exp)) == 0


def _size(expr, symbols, seed=0):
    """Max |expr| over random values of its symbols (a number for 'the size of the difference')."""
    expr = _expr(expr)
    free = sorted(expr.free_symbols, key=str)
    if not free:
        return abs(complex(sp.N(expr)))
    f = sp.lambdify(free, expr, modules=[{"sqrt": np.emath.sqrt}, "numpy"])
    rng = np.random.default_rng(seed)
    return float(max(abs(complex(f(*rng.uniform(-2, 2, len(free))))) for _ in range(20)))


def _result(agrees, detail, corrected="", difference=0.0):
    return {"agrees": bool(agrees), "detail": detail, "corrected": corrected, "difference": float(difference)}


def _compare_entries(printed, derived, labels):
    """Entry-wise comparison of dicts of expressions: (all agree, per-entry text, max size)."""
    bad, size = [], 0.0
    for key in labels:
        d = sp.simplify(sp.expand(printed[key] - derived[key]))
        if not _zero(d):
            bad.append(key)
            size = max(size, _size(d, None))
    return bad, size


# -- the triangular lattice -----------------------------------------------------------
_C = sp.cos(qx / 2) * sp.cos(S3 * qy / 2)


def _tri_A():
    D = dynamical_matrix(triangular()).subs({k: 1, ko: 0})
    return {"xx": D[0, 0], "yy": D[1, 1], "xy": D[0, 1]}


def _printed_tri_A():
    return {"xx": 3 - 2 * sp.cos(qx) - _C, "yy": 2 - 3 * _C, "xy": S3 * sp.sin(qx / 2) * sp.sin(S3 * qy / 2)}


def _verify_tri_A(printed):
    D = dynamical_matrix(triangular())
    structure = _zero_matrix(D - (k * sp.eye(2) + ko * EPS) * D.subs({k: 1, ko: 0}))
    derived = _tri_A()
    bad, size = _compare_entries(printed, derived, ["xx", "yy", "xy"])
    detail = ("D = (k δ + k^o ε) A holds" if structure else "D is NOT (k δ + k^o ε) A") + "; "
    if not bad:
        return _result(structure, detail + "A_xx, A_yy, A_xy as printed")
    corr = ", ".join(f"A_{b} = {sp.simplify(sp.expand_trig(derived[b].rewrite(sp.cos)))}" for b in bad)
    good = [e for e in ("xx", "yy", "xy") if e not in bad]
    return _result(False, detail + f"printed {', '.join('A_' + g for g in good)} right; "
                   f"A_{', A_'.join(bad)} wrong (printed A_yy(0) = -1 would not annihilate translations)",
                   corr, size)


def _zero_matrix(M):
    return all(_zero(e) for e in M)


def _printed_tri_spectrum():
    P = (3 - sp.cos(qx) + sp.cos(2 * qx) - 2 * _C - 2 * sp.cos(3 * qx / 2) * sp.cos(S3 * qy / 2)
         - sp.cos(S3 * qy) + 2 * sp.cos(qx) * sp.cos(S3 * qy))
    Q = -6 + 3 * sp.cos(qx) + 6 * _C - 2 * sp.cos(3 * qx / 2) * sp.cos(S3 * qy / 2) - sp.cos(S3 * qy)
    return {"centre": 3 - sp.cos(qx) - 2 * _C, "discriminant": (P + 3 * r_**2 * Q) / 2}


def _verify_tri_spectrum(printed):
    D = dynamical_matrix(triangular()).subs({k: 1, ko: r_})
    half = D.trace() / 2
    derived = {"centre": half, "discriminant": half**2 - D.det()}
    bad, size = _compare_entries(printed, derived, ["centre", "discriminant"])
    # and numerically against the eigenvalues, the branch of the root included
    lat = triangular()
    rng = np.random.default_rng(1)
    fc = sp.lambdify((qx, qy, r_), printed["centre"])
    fd = sp.lambdify((qx, qy, r_), printed["discriminant"])
    worst = 0.0
    for _ in range(50):
        x, y, rr = rng.uniform(-4, 4), rng.uniform(-4, 4), rng.uniform(-2, 2)
        c, d = fc(x, y, rr), fd(x, y, rr)
        lam = np.array([c - np.emath.sqrt(d), c + np.emath.sqrt(d)], dtype=complex)
        ref = spectrum(lat, [x, y], k=1.0, ko=rr).eigenvalue.values
        # match the pairs both ways (sorting is fragile for conjugate pairs)
        worst = max(worst, float(min(np.abs(lam - ref).max(), np.abs(lam[::-1] - ref).max())))
    ok = not bad and worst < 1e-10
    detail = (f"ω = -i(centre ± sqrt(discriminant)); centre and discriminant {'agree' if not bad else 'differ in ' + str(bad)}"
              f" exactly; max |λ_printed - λ_numeric| = {worst:.1e} over 50 random (q, r)")
    return _result(ok, detail, "" if ok else f"discriminant = {sp.simplify(derived['discriminant'])}", max(size, worst))


def _printed_tri_moduli():
    return {"B": S3 * k / 2, "mu": S3 * k / 4, "A": S3 * ko / 2, "Ko": S3 * ko / 4}


def _verify_moduli(lattice, names):
    def verify(printed):
        m = cauchy_born(lattice).moduli
        bad, size = _compare_entries(printed, m, names)
        iso = sp.simplify(m["anisotropy"]) == 0
        text = ", ".join(f"{n} = {m[n]}" for n in names)
        if bad or not iso:
            return _result(False, f"Cauchy–Born gives {text}; printed {bad} differ"
                           + ("" if iso else f"; anisotropic remainder {m['anisotropy']}"), text, size)
        return _result(True, f"Cauchy–Born (forces, internal relaxation, virial stress) gives {text}")
    return verify


# -- the honeycomb lattice ------------------------------------------------------------
def _printed_hc_blocks():
    e = sp.exp(sp.I * qy)
    f = sp.exp(-sp.I * (S3 * qx / 2 - qy / 2))
    A = _printed_tri_A()
    return {
        "B00": sp.Rational(3, 2) * sp.eye(2),
        "B01": sp.Matrix([[-1 - e - 4 * f, S3 * (1 - e)], [S3 * (1 - e), -3 * (1 - e)]]) / 4,
        "C00": sp.Matrix([[A["yy"], A["xy"]], [A["xy"], A["xx"]]]),
        "C01": sp.zeros(2, 2),
    }


def _verify_hc_blocks(printed):
    D = dynamical_matrix(honeycomb())
    Bg = D.subs({k1: 1, ko1: 0, k2: 0, ko2: 0})
    Cg = D.subs({k1: 0, ko1: 0, k2: 1, ko2: 0})
    M = lambda kk, kko: sp.kronecker_product(sp.eye(2), kk * sp.eye(2) + kko * EPS)  # noqa: E731
    structure = _zero_matrix(D - M(k1, ko1) * Bg - M(k2, ko2) * Cg)
    derived = {"B00": Bg[0:2, 0:2], "B01": Bg[0:2, 2:4], "C00": Cg[0:2, 0:2], "C01": Cg[0:2, 2:4]}
    notes, size = [], 0.0
    for name in ("B00", "B01", "C00", "C01"):
        for i in range(2):
            for j in range(2):
                d = sp.simplify(printed[name][i, j] - derived[name][i, j])
                if not _zero(d):
                    notes.append(f"{name}[{'xy'[i]}{'xy'[j]}]")
                    size = max(size, _size(d, None))
    hermitian = _zero_matrix(Bg[2:4, 0:2] - Bg[0:2, 2:4].H) and _zero_matrix(Cg[2:4, 2:4] - Cg[0:2, 0:2])
    A = _tri_A()
    C00_swapped = sp.Matrix([[A["yy"], A["xy"]], [A["xy"], A["xx"]]]).xreplace({qx: qy, qy: qx})
    swapped_ok = _zero_matrix(derived["C00"] - C00_swapped)
    if not notes and structure and hermitian:
        return _result(True, "structure (k δ + k^o ε)B + (k2 δ + k2^o ε)C, B^00, B^01, B^10 = (B^01)^†, C^00 = C^11, C^01 = 0 as printed")
    corr = []
    if any(n.startswith("B01[yy") for n in notes):
        corr.append(f"B^01_yy = {sp.simplify(derived['B01'][1, 1])}")
    if any(n.startswith("C00") for n in notes) and swapped_ok:
        corr.append("C^00 = C^11 = [[A_yy, A_yx], [A_xy, A_xx]] with q_x <-> q_y in the arguments "
                    "(the NNN sublattice is the triangular lattice turned by 90°) and the corrected A_yy")
    detail = (f"structure {'holds' if structure else 'fails'}; B^10 = (B^01)^†, C^11 = C^00 {'hold' if hermitian else 'fail'}; "
              f"entries differing from the derived matrix: {', '.join(notes) or 'none'}")
    return _result(False, detail, "; ".join(corr), size)


def _printed_hc_moduli():
    return {"B": (k1 + 6 * k2) / (2 * S3), "A": (ko1 + 6 * ko2) / (2 * S3), "mu": S3 * k2 / 2, "Ko": S3 * ko2 / 2}


def _printed_hc_A_zero():
    return sp.Eq(ko1, -6 * ko2)


def _verify_hc_A_zero(printed):
    A = cauchy_born(honeycomb()).moduli["A"]
    sol = sp.solve(sp.Eq(A, 0), ko1)
    cond = sp.Eq(ko1, sol[0]) if sol else None
    ok = cond is not None and sp.simplify(cond.rhs - printed.rhs) == 0
    Ko = cauchy_born(honeycomb()).moduli["Ko"]
    return _result(ok, f"A = {A} vanishes iff k1^o = {sol[0] if sol else '?'}; K^o = {Ko} stays free",
                   "" if ok else f"k1^o = {sol[0] if sol else '?'}", 0 if ok else _size(printed.rhs - sol[0], None))


def _printed_coarse_graining():
    return {"prefactor": "n/V", "formula": "K_minj = (n/V)(A_minj - T^B_mik [C^AB_pk]^-1 S^A_pnj)"}


def _coarse_graining_K(lattice, gauge, prefactor):
    """The SI formula applied literally: basis U (mean + deviations), D~ = U D U^-1."""
    n = lattice.n_sites
    U = sp.zeros(n, n)
    for j in range(n):
        U[0, j] = sp.Rational(1, n)
    for a in range(1, n):
        for j in range(n):
            U[a, j] = sp.Rational(n - 1 if a == j else -1, n)
    P = sp.kronecker_product(U, sp.eye(2))
    D = dynamical_matrix(lattice, gauge)
    Dt = P * D * P.inv()
    qs = (qx, qy)
    at0 = {qx: 0, qy: 0}
    K = {}
    C = Dt[2:, 2:].subs(at0)
    Cinv = C.inv() if n > 1 else None
    for m in range(2):
        for nn in range(2):
            A = sp.diff(Dt[0:2, 0:2], qs[m], qs[nn]).subs(at0) / 2
            if n > 1:
                T = sp.I * sp.diff(Dt[0:2, 2:], qs[m]).subs(at0)
                S = -sp.I * sp.diff(Dt[2:, 0:2], qs[nn]).subs(at0)
                A = A - T * Cinv * S
            K[m, nn] = A  # K_{m i n j} as the 2x2 (i, j) matrix
    return sp.ImmutableDenseNDimArray([[[[sp.simplify(prefactor * K[m, nn][i, j]) for j in range(2)]
                                         for nn in range(2)] for i in range(2)] for m in range(2)])


def _verify_coarse_graining(printed):
    lines, size, ok = [], 0.0, True
    for lat in (triangular(), honeycomb()):
        ref = cauchy_born(lat).K
        pref = lat.n_sites / lat.area
        for gauge in ("site", "cell"):
            Kf = _coarse_graining_K(lat, gauge, pref)
            # symmetric in the (m, n) pair only as a quadratic form: compare q q K
            Qf = cont.continuum_matrix(Kf, (qx, qy))
            Qr = cont.continuum_matrix(ref, (qx, qy))
            diff = (Qf - Qr).applyfunc(sp.simplify)
            agree = diff == sp.zeros(2, 2)
            if gauge == "site":
                ok &= agree
            if not agree:
                size = max(size, max(_size(e, None) for e in diff))
            lines.append(f"{lat.name}/{gauge} gauge: {'equals' if agree else 'differs from'} Cauchy–Born")
    return _result(ok, "q_m q_n K_minj from (n/V)(A - T C^-1 S), with D~ = U D U^-1: " + "; ".join(lines),
                   "" if ok else "K = (n/V)(A − T C⁻¹ S) fails in the site gauge", size if not ok else 0.0)


def _printed_eta():
    return {"eta_V_over_gamma": 1}


def _verify_eta(printed):
    """Measure η from the acoustic rates: λ_micro/γ = λ_cont/η at small q."""
    out, size, ok = [], 0.0, True
    for lat, params in ((triangular(), {"k": 1.0, "ko": 0.3}),
                        (honeycomb(), {"k1": 1.0, "ko1": 0.2, "k2": 0.3, "ko2": -0.1})):
        cb = cauchy_born(lat)
        subs = {parameter_symbol(p): v for p, v in params.items()}
        K = np.array(sp.Array(cb.K).subs(subs).tolist(), dtype=float)
        qhat = np.array([0.6, 0.8])
        q = 1e-4 * qhat
        lam_c = np.sort(np.linalg.eigvals(cont.continuum_matrix(K, q)).real)
        lam_m = np.sort(np.sort_complex(spectrum(lat, q, **params).eigenvalue.values)[:2].real)
        eta_V_over_gamma = float(np.mean(lam_c / lam_m)) * float(lat.area)  # η = γ λ_c/λ_m
        out.append(f"{lat.name} (n = {lat.n_sites}): η V/γ = {eta_V_over_gamma:.6f}")
        expected = printed["eta_V_over_gamma"]
        if abs(eta_V_over_gamma - expected) > 1e-6:
            ok = False
            size = max(size, abs(eta_V_over_gamma - expected))
    return _result(ok, "matching acoustic rates λ/γ = λ_c/η at |q| = 1e-4: " + "; ".join(out),
                   "η = nγ/V for n particles of drag γ per cell (η = γ/V only for one site per cell)", size)


# -- the continuum --------------------------------------------------------------------
def _Kgen():
    return cont.stiffness_tensor(B_, mu_, A_, Ko_)


def _printed_definition():
    # K^{αβ} = (τ^β)^{-1}_{ij} K_ijmn τ^α_mn, with σ^α = 2 K^{αβ} u^β (Eq. Kab)
    return {"definition": "printed", "isoform2": sp.Matrix([[B_, 0, 0, 0], [A_, 0, 0, 0], [0, 0, mu_, Ko_], [0, 0, -Ko_, mu_]])}


def _verify_definition(printed):
    from .conventions import TAU
    K = _Kgen()
    tinv = [sp.Matrix(TAU[b].tolist()).inv() for b in range(4)]
    lit = sp.Matrix(4, 4, lambda a, b: sp.expand(sum(tinv[b][i, j] * K[i, j, m, n] * int(TAU[a, m, n])
                                                    for i in range(2) for j in range(2) for m in range(2) for n in range(2))))
    ours = cont.tau_matrix(K)
    iso_ok = (ours - printed["isoform2"]).applyfunc(sp.simplify) == sp.zeros(4, 4)
    lit_ok = (lit - printed["isoform2"]).applyfunc(sp.simplify) == sp.zeros(4, 4)
    # does σ = 2 K^{αβ} u^β hold with the literal definition? it must return isoform2 for Eq. Kgeneral
    detail = (f"Eq. Kgeneral and Eq. isoform2 are {'consistent' if iso_ok else 'INCONSISTENT'} under "
              "M^{αβ} = ¼ τ^α_ij K_ijmn τ^β_mn with σ^α = 2 M^{αβ} u^β; the written definition "
              f"(τ^β)^-1_ij K_ijmn τ^α_mn gives {lit.tolist()}")
    size = _size(sum(sp.Abs(e) for e in (lit - printed["isoform2"])), None)
    return _result(lit_ok and iso_ok, detail, "K^{αβ} = ¼ τ^α_ij K_ijmn τ^β_mn (then σ^α = 2 K^{αβ} u^β)",
                   0.0 if lit_ok else size)


def _printed_eom():
    # η u̇_x = K^o ∇² u_y - A(∂_y² u_y + ∂_y∂_x u_x);  η u̇_y = -K^o ∇² u_x + A(∂_x² u_x + ∂_x∂_y u_y)
    # as symbols of -Q(q) (∂ -> i q): coefficients of the odd part
    return {"x": {"ux": -A_ * (-qx * qy), "uy": Ko_ * (-(qx**2 + qy**2)) - A_ * (-qy**2)},
            "y": {"ux": -Ko_ * (-(qx**2 + qy**2)) + A_ * (-qx**2), "uy": A_ * (-qx * qy)}}


def _verify_eom(printed):
    Q = cont.continuum_matrix(_Kgen(), (qx, qy))
    rhs = (-Q).subs({B_: 0, mu_: 0})  # the K^o- and A-dependent parts of η u̇ = -Q u
    derived = {"x": {"ux": rhs[0, 0], "uy": rhs[0, 1]}, "y": {"ux": rhs[1, 0], "uy": rhs[1, 1]}}
    bad, size = [], 0.0
    for c in ("x", "y"):
        for v in ("ux", "uy"):
            d = sp.expand(printed[c][v] - derived[c][v])
            if d != 0:
                bad.append(f"u̇_{c} <- {v}: printed - derived = {d}")
                size = max(size, _size(d, None))
    ko_ok = all(sp.expand((printed[c][v] - derived[c][v]).subs(A_, 0)) == 0 for c in ("x", "y") for v in ("ux", "uy"))
    if not bad:
        return _result(True, "K^o and A terms as printed")
    return _result(False, f"K^o terms {'right' if ko_ok else 'wrong'}; A terms have the opposite sign to "
                   "Eq. Kgeneral (−Aε_ijδ_mn): " + "; ".join(bad),
                   "η u̇_x = K^o∇²u_y + A ∂_y(∂_x u_x + ∂_y u_y),  η u̇_y = −K^o∇²u_x − A ∂_x(∂_x u_x + ∂_y u_y)", size)


def _printed_matrix():
    return sp.Matrix([[B_ + mu_, Ko_], [-Ko_ - A_, mu_]])


def _verify_matrix(printed):
    t = sp.Symbol("theta", real=True)
    qh = (sp.cos(t), sp.sin(t))
    Q = cont.continuum_matrix(_Kgen(), qh)
    par = sp.Matrix(qh)
    perp = sp.Matrix([-qh[1], qh[0]])  # u_⊥ = ε_ij q̂_i u_j  =>  e_⊥ = (-q̂_y, q̂_x)
    R = sp.Matrix.hstack(par, perp)
    derived = (R.T * Q * R).applyfunc(lambda e: sp.simplify(sp.trigsimp(e)))
    diff = (printed - derived).applyfunc(sp.simplify)
    ok = diff == sp.zeros(2, 2)
    return _result(ok, f"q̂·Q·q̂ basis (u_∥ = q̂·u, u_⊥ = ε_ij q̂_i u_j) gives {derived.tolist()}",
                   "" if ok else str(derived.tolist()), 0 if ok else _size(sum(sp.Abs(e) for e in diff), None))


def _printed_spec():
    return (B_ / 2 + mu_, (B_ / 2) ** 2 - Ko_ * A_ - Ko_**2)  # ω = -i[centre ± sqrt(disc)] q²/η


def _verify_spec(printed):
    Q = cont.continuum_matrix(_Kgen(), (1, 0))  # along x: u_∥ = u_x, u_⊥ = u_y
    centre = Q.trace() / 2
    disc = sp.expand(centre**2 - Q.det())
    d1, d2 = sp.simplify(printed[0] - centre), sp.simplify(printed[1] - disc)
    ok = d1 == 0 and d2 == 0
    return _result(ok, f"eigenvalues of Q/q²: {centre} ± sqrt({disc}); with ω = -iλ/η",
                   "" if ok else f"λ = {centre} ± sqrt({disc})", 0 if ok else _size(sp.Abs(d1) + sp.Abs(d2), None))


def _printed_ep():
    Kt = sp.Symbol("Kt", positive=True)
    return Kt, 1 / Kt - Kt


def _verify_ep(printed):
    Kt, At = printed[0], sp.Symbol("At", real=True)
    disc = cont.discriminant(sp.Integer(2), sp.Symbol("mut"), At, Kt)  # B/2 = 1
    sol = sp.solve(sp.Eq(disc, 0), At)
    ok = len(sol) == 1 and sp.simplify(sol[0] - printed[1]) == 0
    # and numerically: the spectrum is degenerate on the line and splits across it
    x = 0.7
    lam_on = cont.continuum_eigenvalues(2.0, 0.3, float(sol[0].subs(Kt, x)), x)
    degenerate = abs(lam_on[1] - lam_on[0]) < 1e-7
    return _result(ok and degenerate, f"Δ = 0 gives Ã = {sol}; eigenvalue splitting on the line = "
                   f"{abs(lam_on[1] - lam_on[0]):.1e}", "" if ok else f"Ã = {sol}", 0 if ok else 1.0)


def _printed_instability():
    Kt, mt = sp.Symbol("Kt", positive=True), sp.Symbol("mut", positive=True)
    return Kt, mt, -(2 * mt + mt**2 + Kt**2) / Kt


def _verify_instability(printed):
    Kt, mt, line = printed
    At = sp.Symbol("At", real=True)
    # λ_- = 1 + μ̃ - sqrt(Δ̃) (B/2 = 1) vanishes
    disc = cont.discriminant(sp.Integer(2), mt, At, Kt)
    sol = sp.solve(sp.Eq(disc, (1 + mt) ** 2), At)
    ok = len(sol) == 1 and sp.simplify(sol[0] - line) == 0
    # numerically: λ_- changes sign across the line
    x, m = 0.8, 0.4
    a = float(line.subs({Kt: x, mt: m}))
    lo = cont.continuum_eigenvalues(2.0, m, a + 1e-6, x)[0].real
    hi = cont.continuum_eigenvalues(2.0, m, a - 1e-6, x)[0].real
    crosses = lo > 0 > hi
    return _result(ok and crosses, f"λ_- = 0 gives Ã = {sol}; min Re λ just above/below the line: {lo:.2e}, {hi:.2e}",
                   "" if ok else f"Ã = {sol}", 0 if ok else 1.0)


def _printed_eigvecs():
    Kt, At = sp.symbols("Kt At", real=True)
    s = sp.sqrt(1 - Kt * At - Kt**2)
    return Kt, At, [(1 + s, -(At + Kt), 2 * (1 + s) + Kt * At + At**2),
                    (1 - s, -(At + Kt), 2 * (1 - s) + Kt * At + At**2)]


def _verify_eigvecs(printed):
    Kt, At, vecs = printed
    mt = sp.Symbol("mut", real=True)
    Q = sp.Matrix([[2 + mt, Kt], [-Kt - At, mt]])  # Eq. matrix with B/2 = 1, in (∥, ⊥)
    lam = [1 + mt + sp.sqrt(1 - Kt * At - Kt**2), 1 + mt - sp.sqrt(1 - Kt * At - Kt**2)]
    ok, worst = True, 0.0
    for (a, b, norm2), l in zip(vecs, lam):
        v = sp.Matrix([a, b])  # components along q̂ and ε_ji q̂_j (= ẑ × q̂)
        res = (Q * v - l * v).applyfunc(sp.simplify)
        nrm = sp.simplify(a**2 + b**2 - norm2)
        if res != sp.zeros(2, 1) or nrm != 0:
            ok = False
            worst = max(worst, _size(sp.Abs(res[0]) + sp.Abs(res[1]) + sp.Abs(nrm), None))
    return _result(ok, "numerators are eigenvectors of Eq. matrix for λ = B/2 + μ ± sqrt(Δ) (same ± order); "
                   "the denominator is sqrt(u·u) (bilinear, equal to |u| where Δ ≥ 0, i.e. overdamped)",
                   "" if ok else "see derivation", worst)


def _printed_critical():
    return 1 / S3


def _verify_critical(printed):
    m = cauchy_born(triangular()).moduli
    r = sp.Symbol("r", positive=True)
    disc = cont.discriminant(m["B"], m["mu"], m["A"], m["Ko"]).subs(ko, r * k)
    sol = [s for s in sp.solve(sp.Eq(sp.simplify(disc / k**2), 0), r) if s.is_positive]
    ok = len(sol) == 1 and sp.simplify(sol[0] - printed) == 0
    # microscopic check: the small-q triangular eigenvalues turn complex at r_c
    lat = triangular()
    q = 1e-3 * np.array([0.6, 0.8])
    below = spectrum(lat, q, k=1.0, ko=float(sol[0]) * 0.99).eigenvalue.values
    above = spectrum(lat, q, k=1.0, ko=float(sol[0]) * 1.01).eigenvalue.values
    micro = np.all(np.abs(below.imag) < 1e-15) and np.all(np.abs(above.imag) > 0)
    return _result(ok and micro, f"with the triangular moduli, Δ = 0 at |k^o/k| = {sol}; at |q| = 1e-3 the "
                   f"eigenvalues are real at 0.99 r_c and complex at 1.01 r_c: {bool(micro)}",
                   "" if ok else str(sol), 0 if ok else _size(printed - sol[0], None) if sol else 1.0)


def _printed_poisson():
    return cont.poisson_ratios(B_, mu_, Ko_)


def _verify_poisson(printed):
    res = cont.uniaxial_response(cont.stiffness_tensor(B_, mu_, 0, Ko_))
    bad = [n for n in ("nu", "nu_odd", "E") if sp.simplify(printed[n] - res[n]) != 0]
    try:
        cont.uniaxial_response(cont.stiffness_tensor(B_, mu_, A_, Ko_))
        a_note = "a solution exists even with A ≠ 0 (unexpected)"
    except cont.NoUniaxialState:
        a_note = "with A ≠ 0 no torque-free uniaxial state exists"
    size = max([_size(printed[n] - res[n], None) for n in bad], default=0.0)
    detail = (f"solving σ_yy = p, other σ = 0, u_xy = 0 with Eq. Kgeneral (A = 0): ν = {sp.simplify(res['nu'])}, "
              f"ν^o = {sp.simplify(res['nu_odd'])}, E = {sp.simplify(res['E'])}; {a_note}. (The printed Eq. mateq "
              "writes u^1 = -u^3 for u_xy = 0; with τ^1 as printed u^1 = +u^3. Column 1 of K is zero, so "
              "the ratios do not depend on it.)")
    return _result(not bad, detail, "" if not bad else str({n: res[n] for n in bad}), size)


def _printed_work():
    # w = C area(A_c) + D area(A_d), C = K^o_01 = -A, D = K^o_23 = 2K^o (Eqs. Kiso, K-as)
    return {"coef01": -A_, "coef23": 2 * Ko_}


def _verify_work(printed):
    rng = np.random.default_rng(3)
    Bn, mn, An, Kn = 1.3, 0.7, 0.45, -0.8
    K = cont.stiffness_tensor(Bn, mn, An, Kn)
    worst, ok_all = 0.0, True
    for _ in range(5):
        path = rng.normal(size=(7, 2, 2)) * 0.01
        w = cont.work(K, path)
        u4 = cont.tau_components(path)
        a01 = cont._signed_area(u4[:, 0], u4[:, 1])
        a23 = cont._signed_area(u4[:, 2], u4[:, 3])
        f = sp.lambdify((A_, Ko_), [printed["coef01"], printed["coef23"]])
        c01, c23 = f(An, Kn)
        claimed = c01 * a01 + c23 * a23
        worst = max(worst, abs(claimed - w))
        ok_all &= abs(claimed - w) < 1e-12 * max(1.0, abs(w)) + 1e-16
    even = cont.work(cont.stiffness_tensor(Bn, mn, 0, 0), rng.normal(size=(7, 2, 2)))
    # second method: the triangular lattice itself (nonlinear forces) round the Fig. 1c and Fig. 1d loops
    from .work import dilation_rotation_cycle, shear_cycle, work_cycle

    f = sp.lambdify((A_, Ko_), [printed["coef01"], printed["coef23"]])
    c01, c23 = f(np.sqrt(3) / 2 * 0.8, np.sqrt(3) / 4 * 0.8)  # A, K^o of k^o = 0.8 (tri_moduli)
    lattice_rows = []
    for name, path in (("Fig. 1c", dilation_rotation_cycle(2e-3, 2e-3)), ("Fig. 1d", shear_cycle(2e-3, 2e-3))):
        u4 = cont.tau_components(np.swapaxes(path, -1, -2) - np.eye(2))
        claimed = c01 * cont._signed_area(u4[:, 0], u4[:, 1]) + c23 * cont._signed_area(u4[:, 2], u4[:, 3])
        w_lat = float(work_cycle(triangular(), path, continuum=False, k=1.0, ko=0.8).work)
        rel = abs(claimed - w_lat) / abs(w_lat)
        ok_all &= rel < 1e-2  # the lattice differs from the continuum at O(amplitude) = 2e-3 relative
        lattice_rows.append(f"{name} loop (counter-clockwise, 2e-3): lattice {w_lat:.6e}, printed formula {claimed:.6e}")
    detail = (f"w = ∮σ_ij du_ij (work on the material) over random closed polygons equals A·area(u^0,u^1) − "
              f"2K^o·area(u^2,u^3), counter-clockwise areas; printed C·area + D·area {'matches' if ok_all else 'has the opposite sign'}"
              f" (max deviation {worst:.2e}); even part gives {even:.1e}. The printed dw = ½K_αβ u^α du^β transposes K: "
              "with σ^α = K_αβ u^β, dw = ½σ^α du^α = ½K_αβ u^β du^α. Triangular lattice (k = 1, k^o = 0.8) by "
              "work_cycle: " + "; ".join(lattice_rows))
    return _result(ok_all, detail, "w = A·area(u^0,u^1) − 2K^o·area(u^2,u^3) = −(C·area(A_c) + D·area(A_d))",
                   0 if ok_all else worst)


def _printed_fig1c():
    return {"torque_density": A_, "work_by_solid": A_}  # in units of ε_V and ε_V ε_θ


def _verify_fig1c(printed):
    An, ev, th = 0.37, 1e-3, 2e-3
    K = cont.stiffness_tensor(1.0, 0.5, An, 0.2)
    sigma = np.einsum("ijmn,mn->ij", K, cont.dilation(ev))
    torque = sigma[0, 1] - sigma[1, 0]  # ε_ij σ_ij: antisymmetric stress
    path = cont.cycle(cont.rotation(th), cont.dilation(ev), cont.rotation(-th), cont.dilation(-ev))
    w_on = cont.work(K, path)
    torque_coef = abs(torque) / ev
    # the same loop on the triangular lattice (nonlinear forces), A = √3k^o/2
    from .work import dilation_rotation_cycle, work_cycle

    ko_n = 2 * An / np.sqrt(3)
    w_lat = float(work_cycle(triangular(), dilation_rotation_cycle(ev, th), continuum=False, k=1.0, ko=ko_n).work)
    lattice_agrees = abs(w_lat - w_on) < 1e-2 * abs(w_on)
    by_solid = -w_on / (ev * th)
    f = sp.lambdify(A_, [printed["torque_density"], printed["work_by_solid"]])
    pt, pw = f(An)
    ok = abs(pt - torque_coef) < 1e-9 and abs(pw - by_solid) < 1e-9 and lattice_agrees
    detail = (f"cycle ccw rotation ε_θ, dilation ε_V, cw rotation, compression: |σ_xy − σ_yx| = {torque_coef / An:.6g} A ε_V; "
              f"work done on the material = {w_on / (An * ev * th):.6g} A ε_V ε_θ, so the solid does {by_solid / An:.6g} A ε_V ε_θ "
              "(for A > 0 the surroundings do work on it). In the (u^0, u^1) plane the loop encloses 2ε_Vε_θ "
              "(u^1 = −2θ), so 'A times the area' holds there. The triangular lattice driven round the same loop "
              f"(work_cycle, k^o = {ko_n:.4f}) receives {w_lat / (An * ev * th):.6g} Aε_Vε_θ")
    return _result(ok, detail, f"torque density {torque_coef / An:.3g}Aε_V, work on the material "
                   f"{w_on / (An * ev * th):.3g}Aε_Vε_θ", 0 if ok else max(abs(pt - torque_coef), abs(pw - by_solid)) / An)


def _printed_fig2_params():
    return {"B": 3.5, "B_over_mu": 10, "Ko_sign": +1}  # Fig. 2a: K^o > 0


def _verify_fig2_params(printed):
    m = cauchy_born(honeycomb()).moduli
    vals = {k1: 9.6, k2: 0.4}
    B = float(m["B"].subs(vals))
    mu = float(m["mu"].subs(vals))
    x = sp.Symbol("x", positive=True)
    Ko = sp.simplify(m["Ko"].subs({ko1: x, ko2: -x / 6}))  # k1^o = x in (0, 6], k2^o = -x/6
    Ko_sign = int(sp.sign(Ko.subs(x, 1)))
    ok_B = abs(B - printed["B"]) <= 0.05 * printed["B"] and abs(B / mu - printed["B_over_mu"]) < 1e-12
    ok_sign = Ko_sign == printed["Ko_sign"]
    detail = (f"B = {B:.6f} (2√3; printed 3.5 to two figures), B/μ = {B / mu:.12g}; with k1^o = −6k2^o and "
              f"k1^o = x ∈ [0, 6], K^o = {Ko} {'≥' if Ko_sign > 0 else '≤'} 0, "
              f"{'as' if ok_sign else 'opposite to'} the K^o > 0 of Fig. 2a (K^o > 0 needs k1^o < 0)")
    return _result(ok_B and ok_sign, detail, f"K^o = {Ko}", 0 if ok_sign else float(abs(Ko.subs(x, 6))))


def _printed_fig2_stability():
    return {"stable_for_all_k1o_in": (0.0, 6.0)}


def _fig2_min_re(x):
    lat = honeycomb()
    K = np.array(high_symmetry_points(lat)["K"])
    lam = np.linalg.eigvals(numeric_dynamical_matrix(lat)(K, k1=9.6, k2=0.4, ko1=x, ko2=-x / 6))
    return float(lam.real.min())


def _verify_fig2_stability(printed):
    from scipy.optimize import brentq

    lo, hi = printed["stable_for_all_k1o_in"]
    grid = np.arange(lo, hi + 1e-9, 0.5)
    unstable = []
    for x in grid:
        res = stability(honeycomb(), n=24, k1=9.6, k2=0.4, ko1=float(x), ko2=-float(x) / 6)
        if not bool(res.stable):
            unstable.append((float(x), float(res.min_re), float(res.qx), float(res.qy)))
    if not unstable:
        return _result(True, f"stable (min Re λ ≥ 0 over the zone) for k1^o = {grid.tolist()}")
    first = unstable[0][0]
    xc = brentq(_fig2_min_re, first - 0.5, first, xtol=1e-13)
    where = ", ".join(f"{x:g} (min Re λ = {m:.3g} at q = ({a:.3f}, {b:.3f}))" for x, m, a, b in unstable)
    return _result(False, f"unstable at k1^o = {where}: the least stable mode sits at the zone corner K, "
                   f"where Re λ crosses 0 at k1^o = {xc:.10f}. The continuum (A = 0) is stable for every K^o, "
                   "so this instability is microscopic", f"stable only for k1^o < {xc:.6f}", -unstable[-1][1])


# -- issue 13: further checkable statements -------------------------------------------
def _printed_micro_eq():
    # Methods "Microscopic spectrum": "−iγω u = D ũ"; the closed form is stated for "drag coefficient η" = 1
    return {"sign_of_D": +1, "closed_form_drag": "eta"}


def _verify_micro_eq(printed):
    from scipy.linalg import expm

    lat, gamma, t = triangular(), 1.7, 0.4
    q = np.array([1.1, -0.6])
    D = numeric_dynamical_matrix(lat)(q, k=1.0, ko=0.3)
    lam, V = np.linalg.eig(D)
    worst = 0.0
    for n in range(2):
        # SI Eq. dynamical (F = −D u) with the Numerics' γ dx/dt = F: u(t) = exp(−Dt/γ) u(0)
        evolved = expm(-D * t / gamma) @ V[:, n]
        omega = 1j * printed["sign_of_D"] * lam[n] / gamma  # −iγω v = s D v
        worst = max(worst, float(np.abs(evolved - np.exp(-1j * omega * t) * V[:, n]).max()))
    sign_ok = worst < 1e-12
    # which drag: the printed closed-form centre against tr D/2 at k = 1 over the implied γ
    x, y = q
    centre = float(sp.lambdify((qx, qy), _printed_tri_spectrum()["centre"])(x, y))
    area = float(lat.area)
    implied = {"gamma": 1.0, "eta": area / lat.n_sites}[printed["closed_form_drag"]]  # η = nγ/V = 1 -> γ = V/n
    rate = float(np.trace(D).real) / 2 / implied
    drag_ok = abs(centre - rate) < 1e-12
    detail = (f"u(t) = exp(−Dt/γ)u(0) (SI Eq. dynamical F = −Du, Numerics γẋ = F) is e^(−iωt) with ω = −iλ/γ; "
              f"the printed sign gives ω = {'−' if printed['sign_of_D'] < 0 else '+'}iλ/γ "
              f"(max mismatch on a mode after t = {t}: {worst:.2e}{'' if sign_ok else ': every decaying mode would grow'}). "
              f"The printed closed form equals −iλ/γ with γ = 1 (centre {centre:.12g} = tr D/2); "
              f"with drag '{printed['closed_form_drag']}' = 1 the rate is {rate:.12g}. The drag in the "
              f"microscopic equation is the per-particle γ; η = nγ/V = {lat.n_sites / area:.6g}γ (eta_relation)")
    return _result(sign_ok and drag_ok, detail,
                   "−iγω ũ = −D ũ (i.e. iγωũ = Dũ); the closed form is at γ = 1 (η = nγ/V = 2/√3), not η = 1",
                   0.0 if sign_ok and drag_ok else max(worst, abs(centre - rate)))


def _printed_elastodynamics():
    return {"sign": +1}  # "−iωη ũ_j = (sign) q_i q_m K_ijmn ũ_n"


def _verify_elastodynamics(printed):
    x, y, t, w, eta = sp.symbols("x y t omega eta", real=True)
    U = sp.symbols("U_x U_y")
    K = sp.MutableDenseNDimArray.zeros(2, 2, 2, 2)
    for idx in np.ndindex(2, 2, 2, 2):  # a fully general K: nothing assumed about its symmetries
        K[idx] = sp.Symbol("K_" + "".join("xy"[i] for i in idx), real=True)
    X, q = (x, y), (qx, qy)
    phase = sp.exp(sp.I * (qx * x + qy * y - w * t))
    u = [U[n] * phase for n in range(2)]
    size, bad = 0.0, []
    for j in range(2):
        # Eq. bulkeqom: η u̇_j = K_ijmn ∂_i ∂_m u_n, divided by the plane-wave factor
        real_space = sp.simplify((eta * sp.diff(u[j], t)
                                  - sum(K[i, j, m, n] * sp.diff(u[n], X[i], X[m])
                                        for i in range(2) for m in range(2) for n in range(2))) / phase)
        fourier = -sp.I * w * eta * U[j] - printed["sign"] * sum(q[i] * q[m] * K[i, j, m, n] * U[n]
                                                                  for i in range(2) for m in range(2) for n in range(2))
        d = sp.expand(real_space - fourier)
        if d != 0:
            bad.append(j)
            size = max(size, _size(d, None))
    ok = not bad
    # and the printed Spec follows from the corrected sign: −iωη = −λ, ω = −iλ/η with λ the eigenvalues of Eq. matrix
    detail = (f"substituting u = ũe^(i(q·x−ωt)) into η u̇_j = K_ijmn∂_i∂_m u_n (general K) gives −iωηũ_j = "
              f"−q_iq_mK_ijmnũ_n (∂_i∂_m → −q_iq_m); the printed sign {'matches' if ok else 'is flipped'}. "
              "Eq. Spec, ω = −i[B/2 + μ ± √Δ]q²/η, follows from the corrected form (with the printed one it "
              "would be +i[…], every mode growing)")
    return _result(ok, detail, "−iωη ũ_j = −q_i q_m K_ijmn ũ_n", size)


def _printed_torque():
    # main text after Eq. (2): "extension (compression) of a bond results in a clockwise (counterclockwise) torque"
    return {"ko_sign": +1, "extension": "clockwise", "compression": "counterclockwise"}


def _bond_torque(ko, stretch, theta=0.7):
    from .conventions import bond_force

    d = (1 + stretch) * np.array([np.cos(theta), np.sin(theta)])
    f_head = bond_force(d, 0.8, ko, 1.0)
    # torque about the midpoint: head at +d/2 feels f, tail at −d/2 feels −f
    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    return float(cross(d / 2, f_head) + cross(-d / 2, -f_head))


def _hc_torque_density(ko1, ko2, alpha, h=1e-5):
    """dσ^1/du^α of the honeycomb cell (k1 = 1, k2 = 0.4), nonlinear force law, sites relaxed.

    Central difference in ±h: the O(h) nonlinear remainder cancels, leaving O(h²) + round-off/h.
    """
    from .work import _Cell

    cell = _Cell(honeycomb(), {"k1": 1.0, "ko1": ko1, "k2": 0.4, "ko2": ko2})
    out = []
    for sgn in (1, -1):
        F = np.eye(2) + cont.gradient_from_tau(sgn * h * np.eye(4)[alpha]).T
        w = cell.relax(F, np.zeros(2))
        sigma = F @ cell.piola(F, w).T / np.linalg.det(F)  # Cauchy stress σ = F Pᵀ / det F
        out.append(cont.tau_components(sigma)[1])
    return (out[0] - out[1]) / (2 * h)


def _verify_torque(printed):
    ko_n = 0.5 * printed["ko_sign"]
    sense = {}
    for name, s in (("extension", 0.05), ("compression", -0.05)):
        tz = _bond_torque(ko_n, s)
        sense[name] = "counterclockwise" if tz > 0 else "clockwise"
    expected = abs(ko_n) * 1.05 * 0.05
    magnitude_ok = abs(abs(_bond_torque(ko_n, 0.05)) - expected) < 1e-14
    ok = sense["extension"] == printed["extension"] and sense["compression"] == printed["compression"]
    # Fig. S1: k1^o = −6k2^o makes the NN and NNN torque densities cancel. The sign of each bond's torque
    # follows from the sign of its k^o alone; the cancellation is a number of the lattice: the real-space
    # torque density σ^1 of the relaxed, nonlinear honeycomb cell, per unit strain, for each family
    t_nn, t_nnn = (_hc_torque_density(1.0, 0.0, 0), _hc_torque_density(0.0, -1 / 6, 0))
    t_all = [_hc_torque_density(1.0, -1 / 6, a) for a in range(4)]
    s1 = max(abs(t) for t in t_all) < 1e-7 * abs(t_nn) and t_nn * t_nnn < 0
    detail = (f"Eq. Force with ε_xy = +1, k^o {'>' if printed['ko_sign'] > 0 else '<'} 0: the pair torque about the "
              f"bond's midpoint is τ_z = k^o|Δx|(|Δx| − ℓ) ({'checked' if magnitude_ok else 'NOT'} to 1e-14), so "
              f"extension gives a {sense['extension']} and compression a {sense['compression']} torque "
              f"(printed: {printed['extension']}, {printed['compression']}). Fig. S1 (honeycomb, k1^o = −6k2^o, "
              f"k1 = 1, k2 = 0.4, real-space virial stress): under dilation the NN bonds (k1^o = 1) give a torque "
              f"density σ^1/u^0 = {t_nn:+.6f}, the NNN bonds (k2^o = −1/6) {t_nnn:+.6f}; together, per unit u^0, "
              f"u^1, u^2, u^3: {', '.join(f'{t:+.1e}' for t in t_all)}, so the torques "
              f"{'cancel for every linear deformation, as the caption says' if s1 else 'do NOT cancel'}")
    return _result(ok and magnitude_ok, detail,
                   "for k^o > 0 extension gives a counter-clockwise torque and compression a clockwise one "
                   "(the printed sense holds for k^o < 0)", 0.0 if ok else 2 * expected)


def _printed_fig1b():
    # Fig. 1b caption: "always rotated 45° counter-clockwise"; main text: S2 strain -> positive S1 stress,
    # S1 strain -> negative S2 stress
    return {"caption_sense": "counterclockwise", "S2_strain_to_S1_stress": +1, "S1_strain_to_S2_stress": -1}


def _odd_stress(ko, u4):
    """Odd part of the real-space virial stress of the strained triangular lattice, τ components."""
    from .work import _Cell

    F = np.eye(2) + cont.gradient_from_tau(u4).T
    out = []
    for k_o in (ko, 0.0):
        cell = _Cell(triangular(), {"k": 1.0, "ko": k_o})
        sigma = F @ cell.piola(F, np.zeros(0)).T / np.linalg.det(F)  # Cauchy stress σ = F Pᵀ / det F
        out.append(cont.tau_components(sigma))
    return out[0] - out[1]


def _axis_rotation(ko, u4):
    s = _odd_stress(ko, u4)
    theta_u = 0.5 * np.degrees(np.arctan2(u4[3], u4[2]))
    theta_s = 0.5 * np.degrees(np.arctan2(s[3], s[2]))  # principal tension axis of the shear stress
    return (theta_s - theta_u + 90) % 180 - 90, s


def _verify_fig1b(printed):
    h = 1e-6
    rot1, s_from_S1 = _axis_rotation(0.6, np.array([0, 0, h, 0]))
    rot2, s_from_S2 = _axis_rotation(0.6, np.array([0, 0, 0, h]))
    rot_neg, _ = _axis_rotation(-0.6, np.array([0, 0, h, 0]))
    sense = "counterclockwise" if rot1 > 0 else "clockwise"
    Ko = np.sqrt(3) / 4 * 0.6
    signs = {"S2_strain_to_S1_stress": int(np.sign(s_from_S2[2])), "S1_strain_to_S2_stress": int(np.sign(s_from_S1[3]))}
    sign_ok = all(signs[n] == printed[n] for n in signs)
    sense_ok = sense == printed["caption_sense"] and abs(abs(rot1) - 45) < 1e-3 and abs(rot2 - rot1) < 1e-3
    detail = (f"real-space virial stress of the strained triangular lattice (k = 1, k^o = 0.6, K^o = {Ko:.4f} > 0), "
              f"odd part (k^o minus k^o = 0): S1 strain u^2 = h gives σ^3 = {s_from_S1[3] / h:.6f}h (−2K^o h = "
              f"{-2 * Ko:.6f}h), S2 strain gives σ^2 = {s_from_S2[2] / h:.6f}h; the principal tension axis of the "
              f"odd stress is at {rot1:+.4f}° (S1) and {rot2:+.4f}° (S2) from the strain's extension axis, i.e. "
              f"45° {sense}; for k^o < 0 it is {rot_neg:+.4f}°, so the sense is not 'always' the same. Main text "
              f"(S2 strain -> {'positive' if signs['S2_strain_to_S1_stress'] > 0 else 'negative'} S1 stress, S1 strain -> "
              f"{'positive' if signs['S1_strain_to_S2_stress'] > 0 else 'negative'} S2 stress): "
              f"{'agrees' if sign_ok else 'disagrees'}")
    return _result(sign_ok and sense_ok, detail,
                   "the odd stress is rotated 45° clockwise from the applied shear strain for K^o > 0 "
                   "(counter-clockwise for K^o < 0); the main-text signs stand",
                   0.0 if sign_ok and sense_ok else abs(rot1 - 45 * (1 if printed["caption_sense"] == "counterclockwise" else -1)))


def _printed_isoform():
    return {"factor": 2}  # Eqs. isoform, isoform2: "K^{αβ} = 2(B 0 0 0; ...)"


def _verify_isoform(printed):
    from .conventions import TAU

    K = _Kgen()
    u4 = sp.symbols("u0:4", real=True)
    u = [[sum(sp.Rational(1, 2) * int(TAU[b, i, j]) * u4[b] for b in range(4)) for j in range(2)] for i in range(2)]
    sigma = [[sum(K[i, j, m, n] * u[m][n] for m in range(2) for n in range(2)) for j in range(2)] for i in range(2)]
    s4 = sp.Matrix([sp.expand(sum(int(TAU[a, i, j]) * sigma[i][j] for i in range(2) for j in range(2)))
                    for a in range(4)])
    iso = sp.Matrix([[B_, 0, 0, 0], [A_, 0, 0, 0], [0, 0, mu_, Ko_], [0, 0, -Ko_, mu_]])
    # Eq. Kab: σ^α = 2 K^{αβ} u^β with K^{αβ} = factor · iso
    d = (s4 - 2 * printed["factor"] * iso * sp.Matrix(u4)).applyfunc(sp.expand)
    ok = d == sp.zeros(4, 1)
    f = sp.Symbol("f")
    derived = sp.solve((s4 - 2 * f * iso * sp.Matrix(u4))[0], f)
    detail = (f"from Eq. Kgeneral, σ^α = τ^α_ijK_ijmn u_mn with u_mn = ½τ^β_mn u^β gives σ = {s4.T.tolist()}; "
              f"Eq. Kab (σ^α = 2K^{{αβ}}u^β) then needs K^{{αβ}} = {derived[0]}·(B 0 0 0; A 0 0 0; 0 0 μ K^o; 0 0 −K^o μ); "
              f"the printed factor {printed['factor']} gives σ^0 = {2 * printed['factor']}Bu^0. The text is not "
              "ambiguous: both equations name the same K^{αβ}, so read together they count the 2 twice; the SI's "
              "Eq. mateq ('σ^α = K^{αβ}u^β' with the 2(…) matrix) silently drops one of them")
    return _result(ok, detail, "K^{αβ} = (B 0 0 0; A 0 0 0; 0 0 μ K^o; 0 0 −K^o μ), no factor 2 (σ^α = 2K^{αβ}u^β)",
                   0.0 if ok else _size(sum(sp.Abs(e) for e in d), None))


_u1, _u3, _p = sp.Symbol("u1", real=True), sp.Symbol("u3", real=True), sp.Symbol("p", real=True)


def _printed_mateq():
    den = Ko_**2 + mu_**2
    return {"u1": -_u3, "uyx_from_tau": (_u3 - _u1) / 2,
            "uxx": _p / 4 * (den - B_ * mu_) / (B_ * den), "uyy": _p / 4 * (den + B_ * mu_) / (B_ * den),
            "uyx": _p / 2 * (-Ko_) / den}


def _verify_mateq(printed):
    from .conventions import TAU

    uyx = sp.Symbol("u_yx", real=True)
    grad = [[0, 0], [uyx, 0]]  # u_xy = 0 fixes the orientation; only the u_yx dependence matters here
    comp = [sum(int(TAU[a, i, j]) * grad[i][j] for i in range(2) for j in range(2)) for a in range(4)]
    u1_true = comp[1].subs(uyx, _u3 / comp[3].coeff(uyx))  # u^1 in terms of u^3
    uyx_true = sp.Rational(1, 2) * (int(TAU[1, 1, 0]) * _u1 + int(TAU[3, 1, 0]) * _u3)  # u_yx = ½τ^α_yx u^α
    vec_ok = sp.simplify(printed["u1"] - u1_true) == 0
    rel_ok = sp.simplify(printed["uyx_from_tau"] - uyx_true) == 0
    cancel = sp.simplify(printed["uyx_from_tau"].subs(_u1, printed["u1"]) - uyx_true.subs(_u1, u1_true)) == 0
    res = cont.uniaxial_response(cont.stiffness_tensor(B_, mu_, 0, Ko_), p=1)
    (uxx, _), (uyx_d, uyy) = res["u"]
    derived = {"uxx": _p * uxx, "uyy": _p * uyy, "uyx": _p * uyx_d}
    final_bad = [n for n in derived if sp.simplify(printed[n] - derived[n]) != 0]
    pr = cont.poisson_ratios(B_, mu_, Ko_)
    from_printed = {"nu": -printed["uxx"] / printed["uyy"], "nu_odd": -printed["uyx"] / (2 * printed["uyy"]),
                    "E": _p / printed["uyy"]}
    ratios_ok = all(sp.simplify(from_printed[n] - pr[n]) == 0 for n in pr)
    ok = vec_ok and rel_ok and not final_bad and ratios_ok
    size = max([_size(printed[n] - derived[n], None) for n in final_bad] +
               [_size(printed["u1"] - u1_true, None) if not vec_ok else 0.0,
                _size(printed["uyx_from_tau"] - uyx_true, None) if not rel_ok else 0.0])
    detail = (f"with u_xy = 0 and τ^1 as printed, u^1 = τ^1_ij u_ij = u_yx = u^3, so u^1 = {u1_true} "
              f"(printed {printed['u1']}: {'right' if vec_ok else 'wrong'}); u_yx = ½τ^α_yx u^α = {uyx_true} "
              f"(printed {printed['uyx_from_tau']}: {'right' if rel_ok else 'wrong'}); the two slips "
              f"{'cancel' if cancel else 'do not cancel'} (u_yx = u^3 either way), and column 1 of K is zero. "
              f"Final u_xx, u_yy, u_yx: {'all as printed' if not final_bad else 'differ in ' + str(final_bad)}; "
              f"ν, ν^o = −u^s_yx/u^s_yy, E from them {'equal' if ratios_ok else 'differ from'} Eqs. Pois, Oddrat, young")
    return _result(ok, detail, "strain vector (u^0, +u^3, u^2, u^3) and u_yx = ½(u^1 + u^3); the slips cancel, "
                   "so Eqs. uxx–uyx, Pois, Oddrat and young stand", size)


def _printed_numerics_strain():
    # "u_yy = ε, u_xx = −νε, u_yx = −ν^0 ε": the text does not say what u_xy is. "Affine strain" with three
    # components reads as the symmetric strain (u_xy = u_yx); u_ij ≡ ∂_iu_j elsewhere in the SI reads as the
    # displacement gradient with the unnamed u_xy = 0 (the SI derivation's gauge). "uxy_coef" records the
    # reading as u_xy = uxy_coef·u_yx: 1 the symmetric strain, 0 the gradient (a number: printed values are
    # never text, which would have to be parsed).
    return {"uxx_coef": -1, "uyx_coef": -1, "uxy_coef": 1}


def _numerics_initial_symmetric(printed, nu, nu_o):
    """u^s (per ε) of the printed initial strain under the reading u_xy = ``printed["uxy_coef"]``·u_yx."""
    uyx = printed["uyx_coef"] * nu_o
    uxy = printed["uxy_coef"] * uyx
    return sp.Matrix([[printed["uxx_coef"] * nu, (uxy + uyx) / 2], [(uxy + uyx) / 2, 1]])


def _verify_numerics_strain(printed):
    res = cont.uniaxial_response(cont.stiffness_tensor(B_, mu_, 0, Ko_), p=1)
    (uxx, uxy), (uyx, uyy) = res["u"]
    # relaxed state per ε (u^s_yy = ε); an initial state with the same symmetric part differs from it by a
    # rigid rotation, which is stress-free (K^{α1} = 0), so it is the equilibrium the run should start from
    relaxed = sp.Matrix([[uxx, (uxy + uyx) / 2], [(uxy + uyx) / 2, uyy]]) / uyy
    diffs = {}
    for reading in (1, 0):
        d = (_numerics_initial_symmetric({**printed, "uxy_coef": reading}, res["nu"], res["nu_odd"]) - relaxed)
        diffs[reading] = d.applyfunc(sp.simplify)
    ok = diffs.get(printed["uxy_coef"]) == sp.zeros(2, 2)
    E_ok = sp.simplify(res["E"] * uyy - 1) == 0
    name = {1: "symmetric strain, u_xy = u_yx", 0: "displacement gradient, u_xy = 0"}
    verdicts = {r: "agrees" if diffs[r] == sp.zeros(2, 2) else
                f"disagrees (u^s_yx off by ({sp.simplify(diffs[r][0, 1] / res['nu_odd'])})ν^oε)" for r in diffs}
    nu_o = float(res["nu_odd"].subs({B_: 2 * np.sqrt(3), mu_: np.sqrt(3) / 5, Ko_: -np.sqrt(3) / 4}))
    cy = sp.simplify(uyx / uyy / res["nu_odd"])
    detail = (f"the relaxed uniaxial state with ν, ν^o of Eqs. Pois, Oddrat has u^s_xx = ({sp.simplify(relaxed[0, 0] / res['nu'])})νε, "
              f"u^s_yx = ({sp.simplify(relaxed[0, 1] / res['nu_odd'])})ν^oε (u_yx = ({cy})ν^oε in the gauge u_xy = 0); "
              f"the printed u_xx = ({printed['uxx_coef']})νε, u_yx = ({printed['uyx_coef']})ν^oε, compared up to a "
              f"stress-free rotation: as {name[1]}: {verdicts[1]}; as {name[0]}: {verdicts[0]}. "
              f"The load εE matches u^s_yy = ε: {E_ok}. E.g. Fig. 2 at k1^o = 3 (K^o = −√3/4): ν^o = {nu_o:.4f}")
    size = float(max(abs(_size(e, None)) for e in diffs.get(printed["uxy_coef"], diffs[0]))) if not ok else 0.0
    return _result(ok and E_ok, detail, f"u_yx = ({cy})ν^o ε with u_xy = 0 (or u_xy = u_yx = −ν^o ε)", size)


_uxx, _uxy, _uyx, _uyy = sp.symbols("u_xx u_xy u_yx u_yy", real=True)


def _printed_nu_odd():
    return {"main": -_uyx / (2 * _uyy),  # main text: ν^0 ≡ −u_yx/(2u_yy)
            "methods": -((_uyx + _uxy) / 2) / _uyy}  # Eq. Oddrat: −u^s_yx/u^s_yy (u_yy = u^s_yy)


def _verify_nu_odd(printed):
    res = cont.uniaxial_response(cont.stiffness_tensor(B_, mu_, 0, Ko_), p=1)
    (uxx, uxy), (uyx, uyy) = res["u"]
    th = sp.Symbol("theta", real=True)
    state = {_uxx: uxx, _uxy: uxy + th, _uyx: uyx - th, _uyy: uyy}  # plus a rigid rotation by θ (u_xy = θ)
    main = sp.simplify(printed["main"].subs(state))
    meth = sp.simplify(printed["methods"].subs(state))
    target = sp.simplify(cont.poisson_ratios(B_, mu_, Ko_)["nu_odd"])
    at0 = sp.simplify(main.subs(th, 0) - target) == 0 and sp.simplify(meth.subs(th, 0) - target) == 0
    meth_inv = sp.simplify(sp.diff(meth, th)) == 0
    main_dep = sp.simplify(sp.diff(main, th))
    detail = (f"on the relaxed uniaxial state both give ν^o = {target} in the gauge u_xy = 0 "
              f"({'both' if at0 else 'NOT both'}); turning the solid rigidly by θ changes the main-text one by "
              f"∂ν^o/∂θ = {main_dep} while Eq. Oddrat's (symmetrised) one is {'invariant' if meth_inv else 'not invariant'}: "
              "consistent in the gauge u_xy = 0 (SI 'Derivation of Poisson and odd ratios'), and only the "
              "Methods' form is independent of the gauge")
    return _result(at0 and meth_inv, detail, f"ν^o = −u^s_yx/u^s_yy = {target} (= −u_yx/(2u_yy) when u_xy = 0)",
                   0.0 if at0 else _size(main.subs(th, 0) - target, None) + _size(meth.subs(th, 0) - target, None))


_q, _R, _eta, _w = sp.symbols("q R eta omega", positive=True)


def _printed_dissipation():
    return {"radius": _q * _R, "work_by_material": 2 * sp.pi * Ko_ * _q**2 * _R**2,
            "dissipation": 2 * sp.pi * _w * _R**2,  # Methods: "η|u̇|²T = 2πωR²"
            "omega": Ko_ * _q**2 / _eta}


def _wave_cycle(Kn, eta, qn, n=256):
    """One period of the continuum K^o-only plane wave along x: R, ω, shear circle, work, dissipation."""
    K = cont.stiffness_tensor(0.0, 0.0, 0.0, Kn)
    lam = cont.plane_wave(K, (qn, 0.0), eta=eta).eigenvalue.item()
    omega = abs(lam.imag) / eta
    t = np.arange(n + 1) * (2 * np.pi / omega) / n
    ds = cont.plane_wave(K, (qn, 0.0), t=t, eta=eta, amplitude=0.01)
    # d/dt of Re[a v e^(iq·x − λt/η)] is the same wave with amplitude a(−λ/η): exact rates, and the
    # periodic trapezoid rule on them is spectrally accurate
    rate = cont.plane_wave(K, (qn, 0.0), t=t, eta=eta, amplitude=0.01 * (-lam / eta))
    vel = rate.displacement.values[:, 0]
    R = float(np.linalg.norm(ds.displacement.values[:, 0], axis=-1).mean())
    u4 = ds.strain_tau.values[:, 0]
    r = float(np.hypot(u4[:, 2], u4[:, 3]).mean())
    w_on = float(np.einsum("tij,tij->", ds.stress.values[:-1, 0], rate.strain.values[:-1, 0]) * (t[1] - t[0]))
    diss = eta * float(np.sum((vel[:-1] ** 2).sum(-1)) * (t[1] - t[0]))  # periodic: trapezoid = spectral
    area23 = cont._signed_area(u4[:-1, 2], u4[:-1, 3])
    return {"R": R, "omega": omega, "radius": r, "work_by_material": -w_on, "dissipation": diss, "area23": area23,
            "circular": float(np.ptp(np.hypot(u4[:, 2], u4[:, 3]))) < 1e-12}


def _verify_dissipation(printed):
    Kn, eta, qn = 0.8, 1.6, 0.7
    m = _wave_cycle(Kn, eta, qn)
    vals = {_q: qn, _R: m["R"], _eta: eta, _w: m["omega"], Ko_: Kn}
    rows, size = [], 0.0
    for key in ("radius", "work_by_material", "dissipation", "omega"):
        claimed = float(printed[key].subs(vals))
        rel = abs(claimed - m[key]) / abs(m[key])
        rows.append((key, claimed, m[key], rel < 1e-9))  # exact rates + periodic trapezoid: ~1e-15
        size = max(size, rel if rel >= 1e-9 else 0.0)
    balance = abs(m["work_by_material"] - m["dissipation"]) / m["dissipation"]
    ok = all(r[3] for r in rows) and balance < 1e-9
    detail = (f"continuum wave with B = μ = A = 0, K^o = {Kn}, η = {eta}, q = {qn} (one period, 256 steps): "
              + "; ".join(f"{k}: printed {c:.6g}, measured {v:.6g}" for k, c, v, _ in rows)
              + f"; the material's work equals the dissipation to {balance:.1e} (the shear circle is run "
              f"{'counter-' if m['area23'] > 0 else ''}clockwise, w_on = −2K^o·area < 0). Main text has 2πηωR²")
    return _result(ok, detail, "η|u̇|²T = 2πηωR² (the Methods drop η); then 2πηωR² = 2πK^oq²R² gives ω = K^oq²/η",
                   size)


def _printed_eigvecs_movie2():
    return {"moduli": {"B": 0, "mu": 0, "A": S3 / 2, "Ko": S3 / 4},  # SI Numerics, 'Plane waves': k = 0, k^o = 1
            "vector": lambda B, mu, A, Ko, sign: _eigvec_tilde(B, A, Ko, sign)}


def _eigvec_tilde(B, A, Ko, sign):
    """Eq. eigvecs with the moduli over B/2: (∥, ⊥) components."""
    Kt, At = Ko / (B / 2), A / (B / 2)
    s = sp.sqrt(1 - Kt * At - Kt**2)
    den = sp.sqrt(2 * (1 + sign * s) + Kt * At + At**2)
    return (1 + sign * s) / den, -(At + Kt) / den


def _eigvec_limit(B, A, Ko, sign):
    """The same direction multiplied through by B/2, normalised by the Euclidean norm (finite at B = 0)."""
    c = B / 2
    par, perp = c + sign * sp.sqrt(c**2 - Ko * A - Ko**2), -(A + Ko)
    nrm = sp.sqrt(sp.Abs(par) ** 2 + sp.Abs(perp) ** 2)
    return par / nrm, perp / nrm


def _verify_eigvecs_movie2(printed):
    mod = cauchy_born(triangular()).moduli
    derived = {n: sp.simplify(mod[n].subs({k: 0, ko: 1})) for n in ("B", "mu", "A", "Ko")}
    mod_ok = all(sp.simplify(printed["moduli"][n] - derived[n]) == 0 for n in derived)
    Bv, mv, Av, Kv = (derived[n] for n in ("B", "mu", "A", "Ko"))
    Q = sp.Matrix([[Bv + mv, Kv], [-Kv - Av, mv]])
    usable, worst = True, 0.0
    for sign in (+1, -1):
        vec = [sp.nsimplify(sp.simplify(e)) for e in printed["vector"](Bv, mv, Av, Kv, sign)]
        if any(e.has(sp.zoo, sp.nan, sp.oo) for e in vec):
            usable = False
            continue
        v = sp.Matrix(vec)
        lam = Bv / 2 + mv + sign * sp.sqrt((Bv / 2) ** 2 - Kv * Av - Kv**2)
        res = (Q * v - lam * v).applyfunc(sp.simplify)
        nrm = sp.simplify(sp.Abs(v[0]) ** 2 + sp.Abs(v[1]) ** 2 - 1)
        worst = max(worst, float(sp.N(sp.Abs(res[0]) + sp.Abs(res[1]) + sp.Abs(nrm))))
    ok = mod_ok and usable and worst < 1e-12
    b = sp.Symbol("b", positive=True)
    lim = [sp.limit(e * 1, b, 0) for e in _eigvec_tilde(b, Av, Kv, +1)]
    ratio = sp.sqrt(sum(sp.Abs(e) ** 2 for e in lim))  # Euclidean norm of the B -> 0 limit of Eq. eigvecs
    detail = (f"Movie 2 (k = 0, k^o = 1): Cauchy–Born gives B = {derived['B']}, μ = {derived['mu']}, "
              f"A = {derived['A']}, K^o = {derived['Ko']} ({'as printed' if mod_ok else 'NOT as printed'}). "
              f"Eq. eigvecs divides every modulus by B/2 = 0: {'undefined there' if not usable else 'defined'}. "
              f"Its B -> 0 limit is finite, (∥, ⊥) = ({sp.simplify(lim[0])}, {sp.simplify(lim[1])}), but the "
              f"denominator is the bilinear sqrt(u·u), not |u|: |u| = {sp.nsimplify(sp.simplify(ratio))} "
              f"(√((A + 2K^o)/A)), so 'displacement amplitude 0.2' would be {float(0.2 * ratio):.4f}")
    return _result(ok, detail, "u ∝ [(B/2 ± √((B/2)² − K^oA − (K^o)²)) q̂_i − (A + K^o) ε_ji q̂_j], divided by its "
                   "Euclidean norm: at B = μ = 0, u = (±i√(K^o(A + K^o)) q̂ − (A + K^o) ε q̂)/√((A + K^o)(A + 2K^o))",
                   0.0 if ok else (1.0 if not usable else worst))


def _printed_fig2_numbers():
    return {"B": 3.5, "B_over_mu": 10, "dt": 1e-3, "t_final": 1.0, "height_cells": 30, "equilibrated": True}


def _fig2_slowest_rate(height):
    """Slowest relaxation rate (γ = 1) of the Fig. 2 honeycomb at the longest wavelength along y."""
    lat = honeycomb()
    q = np.array([[0.0, 2 * np.pi / height], [2 * np.pi / height, 0.0]])
    rates = []
    for x in (0.0, 3.0):
        # |q| = 0.21 is not small enough for round-off to matter (λ ~ 1e-2, ε‖D‖ ~ 1e-14): plain eig
        lam = np.linalg.eigvals(numeric_dynamical_matrix(lat)(q, k1=9.6, k2=0.4, ko1=x, ko2=-x / 6))
        rates.append(float(np.sort(lam.real, axis=-1)[:, :2].min()))
    return min(rates)


def _verify_fig2_numbers(printed):
    from .bz import bz_grid
    from .dynamics import amplification_factor

    m = cauchy_born(honeycomb()).moduli
    vals = {k1: 9.6, k2: 0.4}
    B, mu = float(m["B"].subs(vals)), float(m["mu"].subs(vals))
    B_ok = float(f"{B:.2g}") == printed["B"] and abs(B / mu - printed["B_over_mu"]) < 1e-12
    q = bz_grid(honeycomb(), n=16).values.reshape(-1, 2)
    gmax = 0.0
    for x in np.arange(0, 5.51, 0.5):  # the linearly stable part of the family (fig2_stability)
        lam = np.linalg.eigvals(numeric_dynamical_matrix(honeycomb())(q, k1=9.6, k2=0.4, ko1=x, ko2=-x / 6))
        gmax = max(gmax, float(np.abs(amplification_factor(lam * printed["dt"], "rk2")).max()))
    dt_ok = gmax <= 1 + 1e-12
    rate = _fig2_slowest_rate(printed["height_cells"])
    need = np.log(100) / rate  # time for the slowest long-wave error to fall to 1%
    eq = printed["t_final"] >= need
    ok = B_ok and dt_ok and eq == printed["equilibrated"]
    detail = (f"k1 = 9.6, k2 = 0.4: B = {B:.6f} (3.5 to two figures: {B_ok}), B/μ = {B / mu:.12g}; RK2 with "
              f"Δt = {printed['dt']}: max |G(λΔt)| over the zone for k1^o = 0…5.5 is {gmax:.12f} (stable: {dt_ok}); "
              f"the slowest mode at wavelength {printed['height_cells']} (the sample's height) relaxes at "
              f"λ/γ = {rate:.4g}, e-folding time {1 / rate:.4g}: after t_f = {printed['t_final']} it keeps "
              f"{np.exp(-rate * printed['t_final']):.1%} of its initial error, so the run "
              f"{'has' if eq else 'has not'} equilibrated (1% needs t ≥ {need:.0f} γ/k)")
    return _result(ok, detail, f"t_f ≥ {need:.0f} (γ/k units) for a sample 30 cells high, or a smaller sample",
                   0.0 if ok else float(need - printed["t_final"]))


def _printed_fig3_circle():
    return {"radius": _q * _R, "work_by_material": 2 * sp.pi * Ko_ * _q**2 * _R**2}


def _verify_fig3_circle(printed):
    from .work import work_cycle

    Kn, eta, qn = 0.8, 1.6, 0.7
    m = _wave_cycle(Kn, eta, qn)
    radius = float(printed["radius"].subs({_q: qn, _R: m["R"]}))
    r_ok = abs(radius - m["radius"]) < 1e-9 * m["radius"] and m["circular"]
    # the lattice run: the triangular lattice driven round a circle of radius qR in (u^2, u^3), the wave's sense
    r, sense = 1e-3, np.sign(m["area23"])

    def F(s):
        return np.eye(2) + cont.shear(r * np.cos(2 * np.pi * s), sense * r * np.sin(2 * np.pi * s)).T

    Ko_tri = np.sqrt(3) / 4 * 0.9  # K^o = √3k^o/4 (tri_moduli)
    w = work_cycle(triangular(), F, panels=16, k=1.0, ko=0.9)
    by_lattice = -float(w.work)
    claimed = float(printed["work_by_material"].subs({Ko_: Ko_tri, _q: 1, _R: r}))
    rel = abs(claimed - by_lattice) / abs(by_lattice)
    ok = r_ok and rel < 1e-4
    detail = (f"continuum K^o-only wave (K^o = {Kn}, q = {qn}): displacement circle R = {m['R']:.6g}, shear-space "
              f"circle radius {m['radius']:.8g} = {m['radius'] / (qn * m['R']):.10f} qR (printed {printed['radius']}), "
              f"run {'counter-' if sense > 0 else ''}clockwise in (u^2, u^3). Lattice run (triangular, k = 1, k^o = 0.9, "
              f"nonlinear forces) round a circle of radius qR = {r:g} in that sense: the lattice does work "
              f"{by_lattice:.6e} per cycle, printed 2πK^oq²R² = {claimed:.6e} (relative difference {rel:.1e}, O(qR)); "
              "so in the wave the material does work on its surroundings, which the dissipation takes up")
    return _result(ok, detail, f"work by the material {by_lattice / (np.pi * r**2 * Ko_tri):.4f}πK^o(qR)²",
                   0.0 if ok else max(rel, abs(radius - m["radius"])))


def _printed_panels():
    # transcribed from the LaTeX: panels referred to in the text, and the panels each caption has
    refs = [("1", "a-b"), ("1", "c"), ("1", "d"), ("1", "f"), ("1", "g"), ("2", "a"), ("2", "b"), ("2", "d-e"),
            ("2", "d"), ("3", "a"), ("3", "b"), ("4", "a"), ("4", "b"), ("4", "c")]
    captions = {"1": "abcdefg", "2": "abc", "3": "ab", "4": "abc", "S1": "abcd"}
    return {"references": refs, "captions": captions}


def _panel_set(spec):
    if "-" in spec:
        a, b = spec.split("-")
        return {chr(c) for c in range(ord(a), ord(b) + 1)}
    return set(spec)


def _verify_panels(printed):
    missing = []
    for fig, spec in printed["references"]:
        have = set(printed["captions"].get(fig, ""))
        lost = sorted(_panel_set(spec) - have)
        if lost:
            missing.append(f"Fig. {fig}{spec} (caption has {', '.join(sorted(have))})")
    ok = not missing
    detail = (f"{len(printed['references'])} panel references checked against the captions' panel labels; "
              + ("all exist" if ok else "missing: " + "; ".join(missing)
                 + ". The analytical ν, ν^o with numerical validation are Fig. 2c"))
    return _result(ok, detail, "'Fig. 2d-e' and 'Fig. 2d' should read Fig. 2c", float(len(missing)))


CLAIMS = [
    Claim("tri_A_matrix", "SI 'Microscopic model', Eq. trydyn and A_xx, A_yy, A_xy",
          "D = (kδ + k^oε)A with the printed A(q)", _printed_tri_A, _verify_tri_A),
    Claim("tri_closed_form_spectrum", "Methods 'Microscopic spectrum' (closed-form ω(q))",
          "closed-form triangular spectrum, k = γ = a = 1, r = k^o/k", _printed_tri_spectrum, _verify_tri_spectrum,
          "the printed ω = -i(centre ± (1/√2){P + 3r²Q}^{1/2}); η there read as the microscopic γ"),
    Claim("tri_moduli", "SI 'Microscopic model'; main text", "B = 2μ = √3k/2, A = 2K^o = √3k^o/2",
          _printed_tri_moduli, _verify_moduli(triangular(), ["B", "mu", "A", "Ko"]), "lattice spacing ℓ = 1"),
    Claim("hc_dynamical_matrix", "SI Eq. hondyn, blocks B^{αβ}, C^{αβ}",
          "honeycomb D = (k1δ + k1^oε)B + (k2δ + k2^oε)C with the printed blocks", _printed_hc_blocks, _verify_hc_blocks,
          "a1 = (0, 1), a2 = (√3/2, −1/2), site B at (√3/6, −1/2), cell-gauge phases (the reading under which the "
          "printed B^01 phases e^{iq_y}, e^{-i(√3q_x/2 − q_y/2)} arise); C^00 read with A(q_x, q_y) unswapped"),
    Claim("hc_moduli", "SI Eqs. HexB–HexK", "B = (k1 + 6k2)/(2√3), A = (k1^o + 6k2^o)/(2√3), μ = √3k2/2, K^o = √3k2^o/2",
          _printed_hc_moduli, _verify_moduli(honeycomb(), ["B", "mu", "A", "Ko"]), "NNN distance 1 (the printed D(q)'s scale)"),
    Claim("hc_A_zero", "SI 'Microscopic model', Fig. S1", "k1^o = −6k2^o ⇒ A = 0", _printed_hc_A_zero, _verify_hc_A_zero),
    Claim("coarse_graining_formula", "SI Eqs. Mat1, kminj-lat", "K_minj = (n/V)(A_minj − T C⁻¹ S)",
          _printed_coarse_graining, _verify_coarse_graining,
          "D~ = U D U⁻¹ with the printed U (mean and deviations); checked as the quadratic form q_m q_n K_minj"),
    Claim("eta_relation", "Methods 'Microscopic spectrum'", "η = γ/V", _printed_eta, _verify_eta,
          "γ the drag on each particle"),
    Claim("stiffness_matrix_definition", "Methods Eqs. Kab, isoform2, Kgeneral",
          "K^{αβ} = (τ^β)⁻¹_ij K_ijmn τ^α_mn with σ^α = 2K^{αβ}u^β; Eq. Kgeneral ⇔ Eq. isoform2",
          _printed_definition, _verify_definition),
    Claim("continuum_eom_components", "Methods Eq. bulkeqomB", "K^o- and A-dependent parts of η u̇ = ∂_iσ_ij",
          _printed_eom, _verify_eom),
    Claim("continuum_matrix", "Methods Eq. matrix", "q_iq_mK_ijmn = q²[[B+μ, K^o], [−K^o−A, μ]] in (u_∥, u_⊥)",
          _printed_matrix, _verify_matrix, "u_∥ = q̂_iũ_i, u_⊥ = ε_ij q̂_i ũ_j"),
    Claim("continuum_spectrum", "Methods Eq. Spec", "ω = −i[B/2 + μ ± sqrt((B/2)² − K^oA − (K^o)²)]q²/η",
          _printed_spec, _verify_spec),
    Claim("ep_line", "Methods Eq. exceptional", "waves set in on Ã = 1/K̃^o − K̃^o (moduli over B/2)",
          _printed_ep, _verify_ep),
    Claim("instability_line", "Methods 'Elastodynamics'", "Ã = −(2μ̃ + μ̃² + (K̃^o)²)/K̃^o",
          _printed_instability, _verify_instability, "B/2 + μ > 0, K̃^o > 0"),
    Claim("eigenvectors", "Methods Eq. eigvecs", "u_i = [(1 ± s)q̂_i − (Ã + K̃^o)ε_ji q̂_j]/sqrt(2(1 ± s) + K̃^oÃ + Ã²)",
          _printed_eigvecs, _verify_eigvecs, "± paired with λ = B/2 + μ ± sqrt(Δ)"),
    Claim("critical_ratio", "main text, Fig. 4b", "waves of the triangular lattice need |k^o/k| > 1/√3",
          _printed_critical, _verify_critical, "long-wavelength (continuum) threshold"),
    Claim("poisson_odd_young", "Methods Eqs. uxx–uyx, Pois, Oddrat, young", "ν, ν^o and E of a torque-free (A = 0) solid",
          _printed_poisson, _verify_poisson),
    Claim("work_cycle", "SI 'Elastic energy cycle', Eqs. Kiso, K-as", "w = C·area(A_c) + D·area(A_d)",
          _printed_work, _verify_work, "C = K^o_01 = −A, D = K^o_23 = 2K^o (Eq. Kiso); areas counter-clockwise"),
    Claim("fig1c_caption_work", "main text, Fig. 1c caption", "torque density Aε_V; the solid does work Aε_Vε_θ",
          _printed_fig1c, _verify_fig1c, "ε_V the area strain u^0, ε_θ the rotation angle; the stated cycle"),
    Claim("fig2_parameters", "SI 'Numerics', uniaxial compression; Fig. 2a",
          "k1 = 9.6, k2 = 0.4 give B = 10μ = 3.5; with k1^o = −6k2^o, k1^o ∈ [0, 6], K^o > 0",
          _printed_fig2_params, _verify_fig2_params),
    Claim("fig2_stability", "SI 'Numerics'; Fig. 2c", "the Fig. 2 honeycomb family is a stable solid throughout",
          _printed_fig2_stability, _verify_fig2_stability, "linear stability of the infinite lattice over the zone"),
]


CLAIMS += [
    Claim("micro_spectrum_equation", "Methods 'Microscopic spectrum', first equation and the closed form's 'η = 1'",
          "−iγω ũ = D ũ, with γ the microscopic drag", _printed_micro_eq, _verify_micro_eq),
    Claim("elastodynamics_fourier", "Methods 'Elastodynamics', Fourier transform of Eq. bulkeqom",
          "−iωη ũ_j = q_i q_m K_ijmn ũ_n", _printed_elastodynamics, _verify_elastodynamics),
    Claim("bond_torque_handedness", "main text after Eq. (2); SI 'Microscopic model', Eq. Force; Fig. S1",
          "extension (compression) of a bond gives a clockwise (counter-clockwise) torque", _printed_torque,
          _verify_torque, "k^o > 0 (the sign of every example: A = √3k^o/2 > 0), ε_xy = +1"),
    Claim("fig1b_rotation_sense", "Fig. 1b caption; main text 'S_2 strain induces positive S_1 stress…'",
          "the odd stress is rotated 45° counter-clockwise from the strain; S2 -> +S1, S1 -> −S2",
          _printed_fig1b, _verify_fig1b, "K^o > 0; rotation of the principal tension axis from the extension axis"),
    Claim("isoform_factor", "Methods Eqs. isoform, isoform2 against Eq. Kab",
          "K^{αβ} = 2(B 0 0 0; A 0 0 0; 0 0 μ K^o; 0 0 −K^o μ)", _printed_isoform, _verify_isoform),
    Claim("mateq_strain_vector", "SI 'Derivation of Poisson and odd ratios', Eqs. mateq, uxx–uyx",
          "strain vector (u^0, −u^3, u^2, u^3), u_yx = ½(u^3 − u^1), and the final u_xx, u_yy, u_yx",
          _printed_mateq, _verify_mateq),
    Claim("numerics_initial_strain", "SI 'Numerics', uniaxial compression: initial affine strain",
          "u_yy = ε, u_xx = −νε, u_yx = −ν^o ε", _printed_numerics_strain, _verify_numerics_strain,
          "u_xy = u_yx (the initial strain is the symmetric strain; the text leaves u_xy unstated)"),
    Claim("nu_odd_definitions", "main text 'ν^0 ≡ −u_yx/(2u_yy)'; Methods Eq. Oddrat 'ν^o = −u^s_yx/u^s_yy'",
          "the two definitions of ν^o agree", _printed_nu_odd, _verify_nu_odd, "gauge u_xy = 0"),
    Claim("dissipation_balance", "Methods 'Elastodynamics', last paragraph; main text (Fig. 3 discussion)",
          "K^o ≫ B, μ, A: radius qR, work 2πK^oq²R², dissipation η|u̇|²T = 2πωR², ω = K^oq²/η",
          _printed_dissipation, _verify_dissipation, "R the radius of the displacement circle"),
    Claim("eigvecs_normalisation", "Methods Eq. eigvecs; SI 'Numerics', plane waves (Movie 2)",
          "Eq. eigvecs gives the unit eigenvectors, usable for Movie 2 (k = 0, k^o = 1: B = μ = 0, A = 2K^o = √3/2)",
          _printed_eigvecs_movie2, _verify_eigvecs_movie2, "'displacement amplitude' = Euclidean |u|"),
    Claim("fig2_numbers", "SI 'Numerics', uniaxial compression (Fig. 2)",
          "B = 10μ = 3.5; Δt = 0.001 and t_f = 1 on 60 × 30 cells, 'once the system has equilibrated'",
          _printed_fig2_numbers, _verify_fig2_numbers, "γ = 1, times in γ/k; 1% residual for 'equilibrated'"),
    Claim("fig3_circle", "main text (Fig. 3b discussion); Fig. 3 caption",
          "a wave of amplitude R traces a circle of radius qR in shear space; the material does 2πK^oq²R² per cycle",
          _printed_fig3_circle, _verify_fig3_circle, "K^o ≫ B, μ, A; work in the wave's own sense of travel"),
    Claim("fig_panel_references", "main text: every 'Fig. Nx' against the panels of caption N",
          "every panel referred to exists", _printed_panels, _verify_panels),
]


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
    known = {c.id for c in CLAIMS}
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
    return json.dumps([{k: r[k] for k in ("id", "reference", "verdict", "reading", "detail")} for r in results], ensure_ascii=False)
