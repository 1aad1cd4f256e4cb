"""Claims about the lattices: the printed D(q) of the triangular and honeycomb lattices, their
Cauchy–Born moduli, the coarse-graining formula, the microscopic equation of motion, bond
torques and the Fig. 2 honeycomb family (checked through the symbolic D(q), Cauchy–Born and
the spectrum)."""
from __future__ import annotations

import numpy as np
import sympy as sp

from .. import continuum as cont
from ..bz import high_symmetry_points
from ..moduli import cauchy_born
from ..library import honeycomb, triangular
from ..numeric import numeric_dynamical_matrix
from ..spectra import spectrum, stability
from ..symbolic import dynamical_matrix, parameter_symbol, qx, qy

from ._jet import _two_jet
from .claim import Claim, EPS, S3, _compare_entries, _differs, _is_zero, _result, _size, _zero, k, k1, k2, ko, ko1, ko2, r_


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


TRI_A_MATRIX = Claim(
    "tri_A_matrix", "SI 'Microscopic model', Eq. trydyn and A_xx, A_yy, A_xy",
    "D = (kδ + k^oε)A with the printed A(q)", _printed_tri_A, _verify_tri_A)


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


TRI_CLOSED_FORM_SPECTRUM = Claim(
    "tri_closed_form_spectrum", "Methods 'Microscopic spectrum' (closed-form ω(q))",
    "closed-form triangular spectrum, k = γ = a = 1, r = k^o/k", _printed_tri_spectrum, _verify_tri_spectrum,
    "the printed ω = -i(centre ± (1/√2){P + 3r²Q}^{1/2}); η there read as the microscopic γ")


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


TRI_MODULI = Claim(
    "tri_moduli", "SI 'Microscopic model'; main text", "B = 2μ = √3k/2, A = 2K^o = √3k^o/2",
    _printed_tri_moduli, _verify_moduli(triangular(), ["B", "mu", "A", "Ko"]), "lattice spacing ℓ = 1")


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
                nonzero, d_size = _differs(printed[name][i, j] - derived[name][i, j])
                if nonzero:
                    notes.append(f"{name}[{'xy'[i]}{'xy'[j]}]")
                    size = max(size, d_size)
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


HC_DYNAMICAL_MATRIX = Claim(
    "hc_dynamical_matrix", "SI Eq. hondyn, blocks B^{αβ}, C^{αβ}",
    "honeycomb D = (k1δ + k1^oε)B + (k2δ + k2^oε)C with the printed blocks", _printed_hc_blocks, _verify_hc_blocks,
    "a1 = (0, 1), a2 = (√3/2, −1/2), site B at (√3/6, −1/2), cell-gauge phases (the reading under which the "
    "printed B^01 phases e^{iq_y}, e^{-i(√3q_x/2 − q_y/2)} arise); C^00 read with A(q_x, q_y) unswapped")


def _printed_hc_moduli():
    return {"B": (k1 + 6 * k2) / (2 * S3), "A": (ko1 + 6 * ko2) / (2 * S3), "mu": S3 * k2 / 2, "Ko": S3 * ko2 / 2}


HC_MODULI = Claim(
    "hc_moduli", "SI Eqs. HexB–HexK", "B = (k1 + 6k2)/(2√3), A = (k1^o + 6k2^o)/(2√3), μ = √3k2/2, K^o = √3k2^o/2",
    _printed_hc_moduli, _verify_moduli(honeycomb(), ["B", "mu", "A", "Ko"]), "NNN distance 1 (the printed D(q)'s scale)")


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


HC_A_ZERO = Claim(
    "hc_A_zero", "SI 'Microscopic model', Fig. S1", "k1^o = −6k2^o ⇒ A = 0", _printed_hc_A_zero, _verify_hc_A_zero)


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
    Pinv = P.inv()
    D = _two_jet(dynamical_matrix(lattice, gauge))
    qs = (qx, qy)

    def tilde_at_0(M):
        """U M U^-1 at q = 0: D~ = U D U^-1 with U constant, so its q-derivatives are
        U (∂D) U^-1 (differentiating D's entries, not the products)."""
        return P * M.subs({qx: 0, qy: 0}) * Pinv

    # entrywise: Matrix.diff goes through sympy's array-derivative machinery, ~3x slower for
    # the same derivatives
    dD = [D.applyfunc(lambda e, q=q: e.diff(q)) for q in qs]
    K = {}
    C = tilde_at_0(D)[2:, 2:]
    Cinv = C.inv() if n > 1 else None
    for m in range(2):
        for nn in range(2):
            A = tilde_at_0(dD[m].applyfunc(lambda e: e.diff(qs[nn])))[0:2, 0:2] / 2
            if n > 1:
                T = sp.I * tilde_at_0(dD[m])[0:2, 2:]
                S = -sp.I * tilde_at_0(dD[nn])[2:, 0:2]
                A = A - T * Cinv * S
            K[m, nn] = A  # K_{m i n j} as the 2x2 (i, j) matrix
    # at q = 0 the entries are rational functions of the constants: cancel is their exact normal form
    return sp.ImmutableDenseNDimArray([[[[sp.cancel(prefactor * K[m, nn][i, j]) for j in range(2)]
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
            diff = Qf - Qr
            agree = all(_is_zero(e) for e in diff)
            if not agree:
                diff = diff.applyfunc(sp.simplify)
            if gauge == "site":
                ok &= agree
            if not agree:
                size = max(size, max(_size(e, None) for e in diff))
            lines.append(f"{lat.name}/{gauge} gauge: {'equals' if agree else 'differs from'} Cauchy–Born")
    return _result(ok, "q_m q_n K_minj from (n/V)(A - T C^-1 S), with D~ = U D U^-1: " + "; ".join(lines),
                   "" if ok else "K = (n/V)(A − T C⁻¹ S) fails in the site gauge", size if not ok else 0.0)


COARSE_GRAINING_FORMULA = Claim(
    "coarse_graining_formula", "SI Eqs. Mat1, kminj-lat", "K_minj = (n/V)(A_minj − T C⁻¹ S)",
    _printed_coarse_graining, _verify_coarse_graining,
    "D~ = U D U⁻¹ with the printed U (mean and deviations); checked as the quadratic form q_m q_n K_minj")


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


ETA_RELATION = Claim(
    "eta_relation", "Methods 'Microscopic spectrum'", "η = γ/V", _printed_eta, _verify_eta,
    "γ the drag on each particle")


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


FIG2_PARAMETERS = Claim(
    "fig2_parameters", "SI 'Numerics', uniaxial compression; Fig. 2a",
    "k1 = 9.6, k2 = 0.4 give B = 10μ = 3.5; with k1^o = −6k2^o, k1^o ∈ [0, 6], K^o > 0",
    _printed_fig2_params, _verify_fig2_params)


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


FIG2_STABILITY = Claim(
    "fig2_stability", "SI 'Numerics'; Fig. 2c", "the Fig. 2 honeycomb family is a stable solid throughout",
    _printed_fig2_stability, _verify_fig2_stability, "linear stability of the infinite lattice over the zone")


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


MICRO_SPECTRUM_EQUATION = Claim(
    "micro_spectrum_equation", "Methods 'Microscopic spectrum', first equation and the closed form's 'η = 1'",
    "−iγω ũ = D ũ, with γ the microscopic drag", _printed_micro_eq, _verify_micro_eq)


def _printed_torque():
    # main text after Eq. (2): "extension (compression) of a bond results in a clockwise (counterclockwise) torque"
    return {"ko_sign": +1, "extension": "clockwise", "compression": "counterclockwise"}


def _bond_torque(ko, stretch, theta=0.7):
    from ..conventions import bond_force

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
    from ..work import _Cell

    cell = _Cell(honeycomb(), {"k1": 1.0, "ko1": ko1, "k2": 0.4, "ko2": ko2})
    out = []
    for sgn in (1, -1):
        F = cont.deformation_gradient(cont.gradient_from_tau(sgn * h * np.eye(4)[alpha]))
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


BOND_TORQUE_HANDEDNESS = Claim(
    "bond_torque_handedness", "main text after Eq. (2); SI 'Microscopic model', Eq. Force; Fig. S1",
    "extension (compression) of a bond gives a clockwise (counter-clockwise) torque", _printed_torque,
    _verify_torque, "k^o > 0 (the sign of every example: A = √3k^o/2 > 0), ε_xy = +1")


#: The claims of this part, in the order of the report.
CLAIMS = (TRI_A_MATRIX, TRI_CLOSED_FORM_SPECTRUM, TRI_MODULI, HC_DYNAMICAL_MATRIX, HC_MODULI, HC_A_ZERO,
          COARSE_GRAINING_FORMULA, ETA_RELATION, FIG2_PARAMETERS, FIG2_STABILITY, MICRO_SPECTRUM_EQUATION,
          BOND_TORQUE_HANDEDNESS)
