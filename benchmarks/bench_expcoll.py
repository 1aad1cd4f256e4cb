r"""Prototype (session 8, H1): exponential collocation by Picard sweeps, and Lawson (integrating-factor) RK.

Not part of the package; kept with its measurements (``benchmarks/stepper_report.md``, "Session 8"), because
both were candidates for floor 6 (Movie 2's nonlinear run >= 3x the best solve_ivp, which needs <= ~143
right-hand-side evaluations at the Methods RK2's error from a scheme stable at those steps; the report's
"What 3x needs" has the arithmetic).

*Exponential collocation* on a step of length H with nodes :math:`c_1..c_M` (Gauss-Legendre on [0, 1]):
N(u(t)) is replaced by its Lagrange interpolant through the nodes, the linear flow is exact,

.. math::

    \hat u(c_iH) = e^{c_iH\hat L}\hat u_n + H\sum_j A_{ij}(H\hat L)\hat N_j, \quad
    A_{ij}(Z) = \int_0^{c_i} e^{(c_i-\tau)Z}\ell_j(\tau)\,d\tau
             = \sum_p a_{pj}\,p!\,c_i^{p+1}\varphi_{p+1}(c_iZ),

(:math:`\ell_j(\tau) = \sum_p a_{pj}\tau^p`), block by block on the Bloch blocks of the route
(:mod:`oddbands.dynamics.exponential`); the end point is the same formula at c = 1. The implicit node values
are found by Picard sweeps (evaluate N at the node states, update all node states), from either the
previous step's interpolant extrapolated (``predictor="history"``: no evaluation, but a multistep method) or
the constant N(u_n) (``"start"``: one evaluation, a one-step method). Evaluations: steps x nodes x sweeps
(+ one per step for "start"). The φ's come from scipy's expm of the augmented matrix (slow, exact: a prototype).

*Lawson*: :math:`u = e^{tL}v`, any explicit RK tableau on :math:`v' = e^{-tL}N(e^{tL}v)`; stage i is
:math:`e^{c_ihL}(u_n + h\sum_j a_{ij}e^{-c_jhL}N_j)`.

*Real fields*: N̂ is F(g(F^{-1}û)) - L̂û on the half spectrum. A û that no real field has (the parts of the
self-conjugate modes that F^{-1} drops) is seen by L̂û only, so N̂ then has a spurious linear part -L̂;
``Problem(project=True)`` evaluates N̂ at F(F^{-1}û) instead. The report's session-8 tables were measured
without it (the default); ``projected()`` repeats the history-predicted runs with it.

Run: ``python -m benchmarks.bench_expcoll`` (single thread, ~20 s): Movie 2's evaluations and final errors
(against solve_ivp DOP853 at rtol 1e-13 on the package's RHS), the Picard increments of one step, the
spectral radius of the linearised Picard map (two seeds), |N'(u_0)|, the stability runs of
tests/test_etdab.py's hard cases (a 6 x 6 torus wave at Movie 2's strain for t_f = 1000, and the same with
1e-3 noise; ETDRK4 at fixed h for comparison; 4 Gauss or Lobatto nodes), and the projected runs.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import scipy.integrate._ivp.dop853_coefficients as dop
import scipy.linalg as sla
from numpy.polynomial import legendre
from scipy.integrate import solve_ivp

import oddbands as ob
from oddbands import dynamics as dyn
from oddbands import sample as smp
from oddbands.dynamics._common import setup
from oddbands.dynamics._prepared import prepared
from oddbands.dynamics.exponential import _Stepper
from oddbands.evaluator.realspace import overdamped_kernel

TARGET = 6.24e-9  # the Methods RK2's final error on Movie 2 at dt = 0.005 (stepper_report.md)


class Problem:
    """A triangular torus with a plane wave (Movie 2's constants k = 0, k^o = 1), its blocks, g and a reference."""

    def __init__(self, n=30, amp=0.2, noise=0.0, t_final=100.0, project=False):
        s = smp.finite_sample(ob.triangular(), (n, n))
        P = dict(k=0.0, ko=1.0)
        u0 = dyn.plane_wave(s, (0, -1), 1, amp, **P).u.values
        if noise:
            u0 = u0 + noise * np.random.default_rng(5).standard_normal(u0.shape)
        prep = prepared(setup(s, P, law="nonlinear"))
        self.op, self.blocks, self.t_final, self.prep_args = prep.op, prep.op.blocks, t_final, prep.args
        self.rhs, self.args = overdamped_kernel(prep.args)
        self.u0 = u0.ravel().copy()
        self.amp = float(np.abs(self.u0).max())
        self.ref = solve_ivp(lambda t, y: self.g(y), (0.0, t_final), self.u0, method="DOP853", rtol=1e-13,
                             atol=1e-13 * amp).y[:, -1]
        self.nfev, self.project = 0, project

    def g(self, y):
        out = np.empty_like(y)
        self.rhs(*self.args, y, out)
        return out

    def N(self, uh):
        """N̂ = F(g(u)) - L̂ û at the state with transform uh (one evaluation)."""
        self.nfev += 1
        if self.project:  # drop the half-spectrum components no real field has (they are kept by L̂ û only)
            uh = self.op.fwd(self.op.bwd(uh))
        return self.op.fwd(self.g(self.op.bwd(uh))) - _mv(self.blocks, uh)

    def error(self, uh):
        return float(np.abs(self.op.bwd(uh) - self.ref).max())


def _mv(B, x):
    return np.einsum("kab,kb->ka", B, x)


def gauss(M):
    return (legendre.leggauss(M)[0] + 1.0) / 2.0


def lobatto(M):
    """Gauss-Lobatto nodes on [0, 1]: the end points and the roots of P'_{M-1}."""
    inner = np.sort(legendre.Legendre.basis(M - 1).deriv().roots().real)
    return (np.concatenate(([-1.0], inner, [1.0])) + 1.0) / 2.0


def _phis(Z, kmax):
    """φ_0..φ_kmax of every block of Z (K, m, m): expm of the augmented block matrix."""
    K, m, _ = Z.shape
    A = np.zeros((K, m * (kmax + 1), m * (kmax + 1)), complex)
    A[:, :m, :m] = Z
    for j in range(kmax):
        A[:, j * m:(j + 1) * m, (j + 1) * m:(j + 2) * m] = np.eye(m)
    X = sla.expm(A)
    return [X[:, :m, j * m:(j + 1) * m] for j in range(kmax + 1)]


def collocation_weights(blocks, H, c):
    """E (M+1, K, m, m) = e^{c_i H L̂} and W (M+1, M, K, m, m) = H A_ij(H L̂); row M is the end point c = 1."""
    M = len(c)
    a = np.linalg.inv(np.vander(c, M, increasing=True))  # a[p, j]: monomial coefficients of ℓ_j
    E, W = [], []
    for ci in np.append(c, 1.0):
        ph = _phis(ci * H * blocks, M)
        E.append(ph[0])
        W.append([H * sum(a[p, j] * math.factorial(p) * ci ** (p + 1) * ph[p + 1] for p in range(M))
                  for j in range(M)])
    return np.array(E), np.array(W)


def picard(pb, M, steps, sweeps, predictor="history", increments=False, nodes=gauss):
    """Exponential collocation on ``nodes(M)`` (Gauss by default), ``sweeps`` Picard sweeps per step.

    Returns (final error, evaluations[, increments]); a run whose state turns non-finite stops there
    (error nan).
    """
    c = nodes(M)
    H = pb.t_final / steps
    E, W = collocation_weights(pb.blocks, H, c)
    extrap = np.vander(c + 1.0, M, increasing=True) @ np.linalg.inv(np.vander(c, M, increasing=True))
    pb.nfev = 0
    uh, prev, inc = pb.op.fwd(pb.u0), None, []
    for _ in range(steps):
        if predictor == "history" and prev is not None:
            Nn, k = np.einsum("ij,jka->ika", extrap, prev), sweeps
        else:  # the constant N(u_n); the history predictor's first step takes two sweeps more
            Nn, k = np.array([pb.N(uh)] * M), sweeps + (2 if predictor == "history" else 0)
        last = None
        for _ in range(k):
            U = np.einsum("ikab,kb->ika", E[:M], uh) + np.einsum("ijkab,jkb->ika", W[:M], Nn)
            if increments and last is not None:
                inc.append(float(np.abs(U - last).max()))
            last = U
            Nn = np.array([pb.N(U[i]) for i in range(M)])
        uh = _mv(E[M], uh) + np.einsum("jkab,jkb->ka", W[M], Nn)
        prev = Nn
        if increments:
            return inc
        if not np.all(np.isfinite(uh)):
            return math.nan, pb.nfev
    return pb.error(uh), pb.nfev


def etdrk4_fixed(pb, h):
    """The route's ETDRK4 stepper (oddbands.dynamics.exponential._Stepper) at the fixed step h: final error."""
    y = _Stepper(pb.op, pb.prep_args).advance(pb.u0.copy(), h, int(round(pb.t_final / h)))
    return float(np.abs(y - pb.ref).max())


def nprime_radius(pb, rounds=40, seed=3):
    """|N'(u_0)|'s dominant eigenvalue: power iteration with central differences of N̂ around u_0."""
    op = pb.op
    uh = op.fwd(pb.u0)
    d = op.fwd(np.random.default_rng(seed).standard_normal(pb.u0.shape))
    norm = lambda x: math.sqrt(float(np.sum(op.bwd(x) ** 2)))  # noqa: E731 (real-space 2-norm)
    eps, growth = 1e-7, []
    for _ in range(rounds):
        nxt = op.fwd(op.bwd((pb.N(uh + eps * d) - pb.N(uh - eps * d)) / (2 * eps)))  # real fields only
        growth.append(norm(nxt) / norm(d))
        d = nxt / norm(nxt)
    return float(np.mean(growth[-10:]))


def picard_growth(pb, M, H, sweeps=6, rounds=40, seed=3):
    """Spectral radius of the linearised Picard map δU_i -> Σ_j W_ij N̂'(U_j) δU_j on Movie 2's first step.

    Power iteration with central differences of N̂ around the node states after ``sweeps`` sweeps: (growth
    factor per sweep, the three Bloch blocks carrying most of the dominant direction).
    """
    op, c = pb.op, gauss(M)
    E, W = collocation_weights(pb.blocks, H, c)
    uh = op.fwd(pb.u0)
    Nn = np.array([pb.N(uh)] * M)
    for _ in range(sweeps):
        U = np.einsum("ikab,kb->ika", E[:M], uh) + np.einsum("ijkab,jkb->ika", W[:M], Nn)
        Nn = np.array([pb.N(U[i]) for i in range(M)])
    rng = np.random.default_rng(seed)
    d = np.array([op.fwd(rng.standard_normal(pb.u0.shape)) for _ in range(M)])
    norm = lambda X: math.sqrt(sum(float(np.sum(op.bwd(x) ** 2)) for x in X))  # noqa: E731 (real-space 2-norm)
    eps, growth = 1e-7, []
    for _ in range(rounds):
        dN = np.array([(pb.N(U[j] + eps * d[j]) - pb.N(U[j] - eps * d[j])) / (2 * eps) for j in range(M)])
        nxt = np.einsum("ijkab,jkb->ika", W[:M], dN)
        growth.append(norm(nxt) / norm(d))
        d = nxt / norm(nxt)
    return float(np.mean(growth[-10:])), np.argsort(np.abs(d).sum(axis=(0, 2)))[::-1][:3]


def lawson(pb, tableau, steps):
    """Lawson RK with a Butcher tableau (A, b, c): (final error, evaluations)."""
    A, b, c = tableau
    h = pb.t_final / steps
    ex = {x: sla.expm(x * h * pb.blocks) for x in set(c) | {1.0}}
    back = {x: sla.expm(-x * h * pb.blocks) for x in set(c)}
    pb.nfev = 0
    uh = pb.op.fwd(pb.u0)
    for _ in range(steps):
        V = []
        for i in range(len(b)):
            w = uh + h * sum(A[i, j] * V[j] for j in range(i)) if i else uh
            Ui = _mv(ex[c[i]], w)
            V.append(_mv(back[c[i]], pb.N(Ui)))
        uh = _mv(ex[1.0], uh + h * sum(b[j] * V[j] for j in range(len(b))))
    return pb.error(uh), pb.nfev


RK4 = (np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1, 0]]), np.array([1, 2, 2, 1]) / 6,
       [0.0, 0.5, 0.5, 1.0])
DOP853 = (dop.A[:dop.N_STAGES, :dop.N_STAGES], dop.B, list(dop.C[:dop.N_STAGES]))


def movie2_tables(pb):
    """Movie 2's evaluations and final errors: collocation (the report's table and section 3's extra H), Lawson."""
    print(f"Movie 2 (30 x 30, t_f = 100), target {TARGET:.3g}; ETDRK4 (the route): 192 evaluations, 5.23e-9\n")
    print("| scheme | steps | H | sweeps | evaluations | final error |\n| --- | --- | --- | --- | --- | --- |")
    rows = [("history", 3, 20, 2), ("history", 3, 22, 2), ("history", 4, 14, 2), ("history", 3, 20, 3),
            ("history", 4, 10, 5), ("history", 3, 20, 5), ("start", 3, 20, 3), ("start", 2, 45, 2),
            ("start", 3, 17, 4),
            # section 3 of the report: how small H must be for the target with 3 or 4 nodes
            ("history", 3, 15, 2), ("history", 3, 10, 2), ("history", 4, 12, 2), ("history", 4, 12, 3)]
    for pred, M, n, K in rows:
        e, nf = picard(pb, M, n, K, pred)
        print(f"| Gauss M = {M}, {pred} | {n} | {100 / n:.3g} | {K} | {nf} | {e:.2e} |")
    for name, tab, ns in (("RK4", RK4, (45, 200, 400)), ("DOP853", DOP853, (10, 40, 80))):
        for n in ns:
            e, nf = lawson(pb, tab, n)
            print(f"| Lawson {name} | {n} | {100 / n:.3g} | - | {nf} | {e:.2e} |")


def picard_diagnostics(pb):
    """One step's Picard increments; the linearised map's radius (two seeds); |N'(u_0)|."""
    for H in (5.0, 10.0):
        inc = picard(pb, 3, int(100 / H), 14, "start", increments=True)
        print(f"\nPicard increments max|U^(k+1) - U^(k)|, one step H = {H:g}, Gauss M = 3: "
              + " ".join(f"{x:.1e}" for x in inc))
    lam = np.abs(np.linalg.eigvals(pb.blocks)).max(axis=1)
    for H in (1.0, 100 / 45, 5.0, 10.0):
        for seed in (3, 4):
            rho, where = picard_growth(pb, 3, H, seed=seed)
            print(f"Linearised Picard map, Gauss M = 3, H = {H:.3g}, seed {seed}: growth per sweep {rho:.3g}, "
                  f"in blocks {[int(k) for k in where]} (|λ| = {', '.join(f'{lam[k]:.3g}' for k in where)})")
    print(f"|N'(u_0)| (dominant eigenvalue, power iteration), Movie 2: {nprime_radius(pb):.3g}")


def stability_tables():
    """tests/test_etdab.py's hard cases: the report's table (Gauss M = 3, ETDRK4) and the M = 4 runs."""
    Hs = (0.5, 2.0, 8.0)
    print("\n6 x 6 torus wave (amplitude 0.04 = Movie 2's strain), t_f = 1000: final error / amplitude\n")
    print("| noise | scheme | H = 0.5 | H = 2 | H = 8 |\n| --- | --- | --- | --- | --- |")
    extra, radii = [], []
    for noise in (0.0, 1e-3):
        small = Problem(n=6, amp=0.04, noise=noise, t_final=1000.0)
        radii.append(nprime_radius(small))
        for pred, K in (("history", 2), ("start", 3)):
            errs = [picard(small, 3, int(1000 / H), K, pred)[0] / small.amp for H in Hs]
            print(f"| {noise:g} | Gauss M = 3, {pred}, {K} sweeps | " + " | ".join(f"{e:.2e}" for e in errs) + " |")
        errs = [etdrk4_fixed(small, H) / small.amp for H in Hs]
        print(f"| {noise:g} | ETDRK4 (the route's stepper, fixed h) | " + " | ".join(f"{e:.2e}" for e in errs) + " |")
        for name, nodes in (("Gauss", gauss), ("Lobatto", lobatto)):
            for K in (2, 3):
                errs = [picard(small, 4, int(1000 / H), K, "history", nodes=nodes)[0] / small.amp for H in Hs]
                extra.append(f"| {noise:g} | {name} M = 4, history, {K} sweeps | "
                             + " | ".join(f"{e:.2e}" for e in errs) + " |")
    print("\nThe same with 4 nodes and the history predictor:\n")
    print("| noise | scheme | H = 0.5 | H = 2 | H = 8 |\n| --- | --- | --- | --- | --- |\n" + "\n".join(extra))
    print(f"\n|N'(u_0)| (dominant eigenvalue, power iteration), 6 x 6 wave, noise 0 / 1e-3: "
          f"{radii[0]:.3g} / {radii[1]:.3g}")


def projected():
    """The same history-predicted runs with N evaluated on real fields (``project=True``; fix round F2)."""
    pb = Problem(project=True)
    print("\nWith N on real fields (node states projected by F(F^-1 U)), Movie 2:")
    for M, n, K in ((3, 20, 2), (4, 14, 2), (3, 20, 5), (4, 10, 5)):
        e, nf = picard(pb, M, n, K, "history")
        print(f"| Gauss M = {M}, history, projected | {n} | {100 / n:.3g} | {K} | {nf} | {e:.2e} |")
    print("Picard increments, H = 5: " + " ".join(f"{x:.1e}" for x in picard(pb, 3, 20, 14, "start", increments=True)))
    for H in (100 / 45, 5.0):
        print(f"Linearised Picard map, projected, H = {H:.3g}: growth per sweep {picard_growth(pb, 3, H)[0]:.3g}")
    for noise in (0.0, 1e-3):
        small = Problem(n=6, amp=0.04, noise=noise, t_final=1000.0, project=True)
        for M, K in ((3, 2), (4, 2)):
            errs = [picard(small, M, int(1000 / H), K, "history")[0] / small.amp for H in (0.5, 2.0, 8.0)]
            print(f"| {noise:g} | Gauss M = {M}, history, {K} sweeps, projected | " + " | ".join(f"{e:.2e}" for e in errs) + " |")


def main():
    warnings.simplefilter("ignore", RuntimeWarning)  # the unstable runs overflow, by design of the table
    pb = Problem()
    movie2_tables(pb)
    picard_diagnostics(pb)
    stability_tables()
    projected()


if __name__ == "__main__":
    main()
