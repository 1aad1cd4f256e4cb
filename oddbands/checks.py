r"""Checks of the paper's printed derivations, each claim transcribed once as data.

Every :class:`Claim` carries the printed expression(s) (``printed``, a function building
them from the paper's text, with its section/equation reference and the reading checked
where the text is ambiguous) and a ``verify`` function that derives the same object
independently through the package — the symbolic D(q), Cauchy–Born, the continuum module,
the spectrum — and compares. :func:`check` runs them; ``oddbands check`` prints the table,
writes ``figures/derivation_checks.md`` and, with ``--json``, a list of
``{"id", "reference", "verdict", "detail"}``.

A claim's verdict depends on its printed data: :func:`check` takes ``printed=`` overrides,
so a deliberately wrong transcription of an agreeing claim must come out ``disagrees``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Callable

import numpy as np
import sympy as sp

from . import continuum as cont
from .bz import high_symmetry_points
from .cauchy_born import cauchy_born
from .library import honeycomb, triangular
from .numeric import numeric_dynamical_matrix
from .spectrum import spectrum, stability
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
def _refuse_text(x, where):
    """Transcriptions must be sympy objects or numbers: text would be parsed by sympify."""
    from .numeric import ParameterError

    if isinstance(x, (str, bytes)):
        raise ParameterError(f"{where}: give sympy expressions or numbers, not the string {x!r}")
    if isinstance(x, dict):
        for k, v in x.items():
            _refuse_text(v, f"{where}[{k!r}]")
    elif isinstance(x, (list, tuple, set)) or (isinstance(x, np.ndarray) and x.dtype.kind in "USVO"):
        for v in (x.ravel() if isinstance(x, np.ndarray) else x):
            _refuse_text(v, where)


def _zero(expr):
    return sp.expand(sp.sympify(expr).rewrite(sp.exp)) == 0


def _size(expr, symbols, seed=0):
    """Max |expr| over random values of its symbols (a number for 'the size of the difference')."""
    expr = sp.sympify(expr)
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
    detail = (f"w = ∮σ_ij du_ij (work on the material) over random closed polygons equals A·area(u^0,u^1) − "
              f"2K^o·area(u^2,u^3), counter-clockwise areas; printed C·area + D·area {'matches' if ok_all else 'has the opposite sign'}"
              f" (max deviation {worst:.2e}); even part gives {even:.1e}. The printed dw = ½K_αβ u^α du^β transposes K: "
              "with σ^α = K_αβ u^β, dw = ½σ^α du^α = ½K_αβ u^β du^α")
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
    by_solid = -w_on / (ev * th)
    f = sp.lambdify(A_, [printed["torque_density"], printed["work_by_solid"]])
    pt, pw = f(An)
    ok = abs(pt - torque_coef) < 1e-9 and abs(pw - by_solid) < 1e-9
    detail = (f"cycle ccw rotation ε_θ, dilation ε_V, cw rotation, compression: |σ_xy − σ_yx| = {torque_coef / An:.6g} A ε_V; "
              f"work done on the material = {w_on / (An * ev * th):.6g} A ε_V ε_θ, so the solid does {by_solid / An:.6g} A ε_V ε_θ "
              "(for A > 0 the surroundings do work on it). In the (u^0, u^1) plane the loop encloses 2ε_Vε_θ "
              "(u^1 = −2θ), so 'A times the area' holds there")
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


def check(ids=None, printed=None):
    """Run the claims (all, or those in ``ids``); ``printed`` overrides transcriptions by id.

    Returns
    -------
    list of dict
        ``id``, ``reference``, ``verdict`` ("agrees"/"disagrees"), ``detail`` (with the
        corrected expression and the size of the difference), plus ``corrected``,
        ``difference`` and ``reading``.
    """
    printed = printed or {}
    for cid, data in printed.items():
        _refuse_text(data, f"printed[{cid!r}]")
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
        if c.reading:
            detail = f"[reading: {c.reading}] " + detail
        if not res["agrees"]:
            detail += f". Corrected: {res['corrected']}. Size of the difference: {res['difference']:.3g}"
        out.append({"id": c.id, "reference": c.reference, "verdict": "agrees" if res["agrees"] else "disagrees",
                    "detail": detail, "corrected": res["corrected"], "difference": res["difference"],
                    "reading": c.reading})
    return out


def report_markdown(results):
    """The results as a Markdown table (``figures/derivation_checks.md``)."""
    lines = ["# Derivation checks of \"Odd elasticity\" (Scheibner et al. 2020)", "",
             "Each printed claim is derived independently by oddbands (`oddbands check`).", "",
             "| id | reference | verdict | difference | detail |", "| --- | --- | --- | --- | --- |"]
    for r in results:
        detail = r["detail"].replace("|", "\\|").replace("\n", " ")
        lines.append(f"| `{r['id']}` | {r['reference']} | **{r['verdict']}** | {r['difference']:.3g} | {detail} |")
    n = sum(r["verdict"] == "agrees" for r in results)
    lines += ["", f"{n} of {len(results)} claims agree."]
    return "\n".join(lines) + "\n"


def to_json(results):
    return json.dumps([{k: r[k] for k in ("id", "reference", "verdict", "detail")} for r in results], ensure_ascii=False)
