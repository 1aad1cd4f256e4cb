"""Claims about work cycles, dissipation, the numerics of the SI and the figures: the work per
cycle (Fig. 1c, SI), the initial strain and equilibration of the uniaxial compression
(Fig. 2), the Fig. 3 circle in shear space and the panel references (checked through
:mod:`oddbands.work`, :mod:`oddbands.dynamics` and the continuum plane wave)."""
from __future__ import annotations

import numpy as np
import sympy as sp

from .. import continuum as cont
from ..moduli import cauchy_born
from ..library import honeycomb, triangular
from ..numeric import numeric_dynamical_matrix

from .claim import A_, B_, Claim, Ko_, S3, _result, _size, k, k1, k2, ko, mu_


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
    from ..work import dilation_rotation_cycle, shear_cycle, work_cycle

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


WORK_CYCLE = Claim(
    "work_cycle", "SI 'Elastic energy cycle', Eqs. Kiso, K-as", "w = C·area(A_c) + D·area(A_d)",
    _printed_work, _verify_work, "C = K^o_01 = −A, D = K^o_23 = 2K^o (Eq. Kiso); areas counter-clockwise")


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
    from ..work import dilation_rotation_cycle, work_cycle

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


FIG1C_CAPTION_WORK = Claim(
    "fig1c_caption_work", "main text, Fig. 1c caption", "torque density Aε_V; the solid does work Aε_Vε_θ",
    _printed_fig1c, _verify_fig1c, "ε_V the area strain u^0, ε_θ the rotation angle; the stated cycle")


def _printed_fig1b():
    # Fig. 1b caption: "always rotated 45° counter-clockwise"; main text: S2 strain -> positive S1 stress,
    # S1 strain -> negative S2 stress
    return {"caption_sense": "counterclockwise", "S2_strain_to_S1_stress": +1, "S1_strain_to_S2_stress": -1}


def _odd_stress(ko, u4):
    """Odd part of the real-space virial stress of the strained triangular lattice, τ components."""
    from ..work import _Cell

    F = cont.deformation_gradient(cont.gradient_from_tau(u4))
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


FIG1B_ROTATION_SENSE = Claim(
    "fig1b_rotation_sense", "Fig. 1b caption; main text 'S_2 strain induces positive S_1 stress…'",
    "the odd stress is rotated 45° counter-clockwise from the strain; S2 -> +S1, S1 -> −S2",
    _printed_fig1b, _verify_fig1b, "K^o > 0; rotation of the principal tension axis from the extension axis")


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


NUMERICS_INITIAL_STRAIN = Claim(
    "numerics_initial_strain", "SI 'Numerics', uniaxial compression: initial affine strain",
    "u_yy = ε, u_xx = −νε, u_yx = −ν^o ε", _printed_numerics_strain, _verify_numerics_strain,
    "u_xy = u_yx (the initial strain is the symmetric strain; the text leaves u_xy unstated)")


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


DISSIPATION_BALANCE = Claim(
    "dissipation_balance", "Methods 'Elastodynamics', last paragraph; main text (Fig. 3 discussion)",
    "K^o ≫ B, μ, A: radius qR, work 2πK^oq²R², dissipation η|u̇|²T = 2πωR², ω = K^oq²/η",
    _printed_dissipation, _verify_dissipation, "R the radius of the displacement circle")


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


EIGVECS_NORMALISATION = Claim(
    "eigvecs_normalisation", "Methods Eq. eigvecs; SI 'Numerics', plane waves (Movie 2)",
    "Eq. eigvecs gives the unit eigenvectors, usable for Movie 2 (k = 0, k^o = 1: B = μ = 0, A = 2K^o = √3/2)",
    _printed_eigvecs_movie2, _verify_eigvecs_movie2, "'displacement amplitude' = Euclidean |u|")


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
    from ..bz import bz_grid
    from ..dynamics import amplification_factor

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


FIG2_NUMBERS = Claim(
    "fig2_numbers", "SI 'Numerics', uniaxial compression (Fig. 2)",
    "B = 10μ = 3.5; Δt = 0.001 and t_f = 1 on 60 × 30 cells, 'once the system has equilibrated'",
    _printed_fig2_numbers, _verify_fig2_numbers, "γ = 1, times in γ/k; 1% residual for 'equilibrated'")


def _printed_fig3_circle():
    return {"radius": _q * _R, "work_by_material": 2 * sp.pi * Ko_ * _q**2 * _R**2}


def _verify_fig3_circle(printed):
    from ..work import work_cycle

    Kn, eta, qn = 0.8, 1.6, 0.7
    m = _wave_cycle(Kn, eta, qn)
    radius = float(printed["radius"].subs({_q: qn, _R: m["R"]}))
    r_ok = abs(radius - m["radius"]) < 1e-9 * m["radius"] and m["circular"]
    # the lattice run: the triangular lattice driven round a circle of radius qR in (u^2, u^3), the wave's sense
    r, sense = 1e-3, np.sign(m["area23"])

    def F(s):
        return cont.deformation_gradient(cont.shear(r * np.cos(2 * np.pi * s), sense * r * np.sin(2 * np.pi * s)))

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


FIG3_CIRCLE = Claim(
    "fig3_circle", "main text (Fig. 3b discussion); Fig. 3 caption",
    "a wave of amplitude R traces a circle of radius qR in shear space; the material does 2πK^oq²R² per cycle",
    _printed_fig3_circle, _verify_fig3_circle, "K^o ≫ B, μ, A; work in the wave's own sense of travel")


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


FIG_PANEL_REFERENCES = Claim(
    "fig_panel_references", "main text: every 'Fig. Nx' against the panels of caption N",
    "every panel referred to exists", _printed_panels, _verify_panels)


#: The claims of this part, in the order of the report.
CLAIMS = (WORK_CYCLE, FIG1C_CAPTION_WORK, FIG1B_ROTATION_SENSE, NUMERICS_INITIAL_STRAIN, DISSIPATION_BALANCE,
          EIGVECS_NORMALISATION, FIG2_NUMBERS, FIG3_CIRCLE, FIG_PANEL_REFERENCES)
