"""Claims about the continuum theory (Methods): the stiffness-matrix definitions, the equations
of motion and their Fourier form, the spectrum, the exceptional and instability lines, the
eigenvectors, Poisson and odd ratios and the strain bookkeeping of the SI (checked through
:mod:`oddbands.continuum` and independent sympy algebra)."""
from __future__ import annotations

import numpy as np
import sympy as sp

from .. import continuum as cont
from ..moduli import cauchy_born
from ..library import triangular
from ..spectra import spectrum
from ..symbolic import qx, qy

from .claim import A_, B_, Claim, Ko_, S3, _is_zero, _result, _size, k, ko, mu_


# -- the continuum --------------------------------------------------------------------
def _Kgen():
    return cont.stiffness_tensor(B_, mu_, A_, Ko_)


def _printed_definition():
    # K^{αβ} = (τ^β)^{-1}_{ij} K_ijmn τ^α_mn, with σ^α = 2 K^{αβ} u^β (Eq. Kab)
    return {"definition": "printed", "isoform2": sp.Matrix([[B_, 0, 0, 0], [A_, 0, 0, 0], [0, 0, mu_, Ko_], [0, 0, -Ko_, mu_]])}


def _verify_definition(printed):
    from ..conventions import TAU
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


STIFFNESS_MATRIX_DEFINITION = Claim(
    "stiffness_matrix_definition", "Methods Eqs. Kab, isoform2, Kgeneral",
    "K^{αβ} = (τ^β)⁻¹_ij K_ijmn τ^α_mn with σ^α = 2K^{αβ}u^β; Eq. Kgeneral ⇔ Eq. isoform2",
    _printed_definition, _verify_definition)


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


CONTINUUM_EOM_COMPONENTS = Claim(
    "continuum_eom_components", "Methods Eq. bulkeqomB", "K^o- and A-dependent parts of η u̇ = ∂_iσ_ij",
    _printed_eom, _verify_eom)


def _printed_matrix():
    return sp.Matrix([[B_ + mu_, Ko_], [-Ko_ - A_, mu_]])


def _verify_matrix(printed):
    t = sp.Symbol("theta", real=True)
    qh = (sp.cos(t), sp.sin(t))
    Q = cont.continuum_matrix(_Kgen(), qh)
    par = sp.Matrix(qh)
    perp = sp.Matrix([-qh[1], qh[0]])  # u_⊥ = ε_ij q̂_i u_j  =>  e_⊥ = (-q̂_y, q̂_x)
    R = sp.Matrix.hstack(par, perp)
    # sin² = 1 - cos² after expansion leaves the moduli (trigsimp gave the same, 100x slower)
    derived = (R.T * Q * R).applyfunc(lambda e: sp.simplify(sp.expand(sp.expand(e).subs(sp.sin(t)**2, 1 - sp.cos(t)**2))))
    diff = printed - derived
    ok = all(_is_zero(e) for e in diff)
    diff = diff if ok else diff.applyfunc(sp.simplify)
    return _result(ok, f"q̂·Q·q̂ basis (u_∥ = q̂·u, u_⊥ = ε_ij q̂_i u_j) gives {derived.tolist()}",
                   "" if ok else str(derived.tolist()), 0 if ok else _size(sum(sp.Abs(e) for e in diff), None))


CONTINUUM_MATRIX = Claim(
    "continuum_matrix", "Methods Eq. matrix", "q_iq_mK_ijmn = q²[[B+μ, K^o], [−K^o−A, μ]] in (u_∥, u_⊥)",
    _printed_matrix, _verify_matrix, "u_∥ = q̂_iũ_i, u_⊥ = ε_ij q̂_i ũ_j")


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


CONTINUUM_SPECTRUM = Claim(
    "continuum_spectrum", "Methods Eq. Spec", "ω = −i[B/2 + μ ± sqrt((B/2)² − K^oA − (K^o)²)]q²/η",
    _printed_spec, _verify_spec)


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


EP_LINE = Claim(
    "ep_line", "Methods Eq. exceptional", "waves set in on Ã = 1/K̃^o − K̃^o (moduli over B/2)",
    _printed_ep, _verify_ep)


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


INSTABILITY_LINE = Claim(
    "instability_line", "Methods 'Elastodynamics'", "Ã = −(2μ̃ + μ̃² + (K̃^o)²)/K̃^o",
    _printed_instability, _verify_instability, "B/2 + μ > 0, K̃^o > 0")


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


EIGENVECTORS = Claim(
    "eigenvectors", "Methods Eq. eigvecs", "u_i = [(1 ± s)q̂_i − (Ã + K̃^o)ε_ji q̂_j]/sqrt(2(1 ± s) + K̃^oÃ + Ã²)",
    _printed_eigvecs, _verify_eigvecs, "± paired with λ = B/2 + μ ± sqrt(Δ)")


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


CRITICAL_RATIO = Claim(
    "critical_ratio", "main text, Fig. 4b", "waves of the triangular lattice need |k^o/k| > 1/√3",
    _printed_critical, _verify_critical, "long-wavelength (continuum) threshold")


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


POISSON_ODD_YOUNG = Claim(
    "poisson_odd_young", "Methods Eqs. uxx–uyx, Pois, Oddrat, young", "ν, ν^o and E of a torque-free (A = 0) solid",
    _printed_poisson, _verify_poisson)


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


ELASTODYNAMICS_FOURIER = Claim(
    "elastodynamics_fourier", "Methods 'Elastodynamics', Fourier transform of Eq. bulkeqom",
    "−iωη ũ_j = q_i q_m K_ijmn ũ_n", _printed_elastodynamics, _verify_elastodynamics)


def _printed_isoform():
    return {"factor": 2}  # Eqs. isoform, isoform2: "K^{αβ} = 2(B 0 0 0; ...)"


def _verify_isoform(printed):
    from ..conventions import TAU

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


ISOFORM_FACTOR = Claim(
    "isoform_factor", "Methods Eqs. isoform, isoform2 against Eq. Kab",
    "K^{αβ} = 2(B 0 0 0; A 0 0 0; 0 0 μ K^o; 0 0 −K^o μ)", _printed_isoform, _verify_isoform)


_u1, _u3, _p = sp.Symbol("u1", real=True), sp.Symbol("u3", real=True), sp.Symbol("p", real=True)


def _printed_mateq():
    den = Ko_**2 + mu_**2
    return {"u1": -_u3, "uyx_from_tau": (_u3 - _u1) / 2,
            "uxx": _p / 4 * (den - B_ * mu_) / (B_ * den), "uyy": _p / 4 * (den + B_ * mu_) / (B_ * den),
            "uyx": _p / 2 * (-Ko_) / den}


def _verify_mateq(printed):
    from ..conventions import TAU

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


MATEQ_STRAIN_VECTOR = Claim(
    "mateq_strain_vector", "SI 'Derivation of Poisson and odd ratios', Eqs. mateq, uxx–uyx",
    "strain vector (u^0, −u^3, u^2, u^3), u_yx = ½(u^3 − u^1), and the final u_xx, u_yy, u_yx",
    _printed_mateq, _verify_mateq)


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


NU_ODD_DEFINITIONS = Claim(
    "nu_odd_definitions", "main text 'ν^0 ≡ −u_yx/(2u_yy)'; Methods Eq. Oddrat 'ν^o = −u^s_yx/u^s_yy'",
    "the two definitions of ν^o agree", _printed_nu_odd, _verify_nu_odd, "gauge u_xy = 0")


#: The claims of this part, in the order of the report.
CLAIMS = (STIFFNESS_MATRIX_DEFINITION, CONTINUUM_EOM_COMPONENTS, CONTINUUM_MATRIX, CONTINUUM_SPECTRUM,
          EP_LINE, INSTABILITY_LINE, EIGENVECTORS, CRITICAL_RATIO, POISSON_ODD_YOUNG, ELASTODYNAMICS_FOURIER,
          ISOFORM_FACTOR, MATEQ_STRAIN_VECTOR, NU_ODD_DEFINITIONS)
