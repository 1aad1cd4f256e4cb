r"""Symbolic Cauchy–Born elasticity from forces (odd springs have no energy to minimise).

Impose a homogeneous displacement gradient :math:`u_{mn}` on every site,
:math:`\mathbf u_\alpha = \mathbf r_\alpha\cdot u + \mathbf w_\alpha`, with internal
(sublattice) displacements :math:`\mathbf w_\alpha` (:math:`\mathbf w_0 = 0` fixes the
translation). A bond of rest vector :math:`\mathbf d` then has relative displacement
:math:`\Delta\mathbf u = \mathbf d\cdot u + \mathbf w_{\rm head} - \mathbf w_{\rm tail}`
and, by the linearised force law (``conventions`` item 2), pushes its head with
:math:`-K\Delta\mathbf u` and its tail with :math:`+K\Delta\mathbf u`.

1. *Relaxation*: the net force on every basis site vanishes; a linear solve for
   :math:`\mathbf w`.
2. *Stress*: the virial of the bond forces per unit cell area V,
   :math:`\sigma_{ij} = \frac1V\sum_b d_i\,(K_b\Delta\mathbf u_b)_j`
   (so that :math:`\partial_i\sigma_{ij}` is the force density, ``conventions`` item 6).
3. :math:`K_{ijmn} = \partial\sigma_{ij}/\partial u_{mn}`, exact in the lattice's symbols.

Cross-check (``long_wavelength_matrix``): expand the site-gauge D(q) to second order in
the centre-of-mass basis and take the Schur complement over the internal modes,
:math:`S(\mathbf q) = D^{(2)}_{TT} - D^{(1)}_{TO}(D^{(0)}_{OO})^{-1}D^{(1)}_{OT}`. The
acoustic rates match the continuum, :math:`\lambda/\gamma = \lambda_c/\eta` with
:math:`\eta = n\gamma/V` (``conventions`` item 8), iff
:math:`S = \frac Vn\,q_iq_mK_{ijmn}`.
"""
from __future__ import annotations

import math
import numbers
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import sympy as sp

from . import conventions
from ._cache import cached, freeze
from .continuum import continuum_matrix, isotropic_moduli
from .lattice import Lattice
from .numeric import ParameterError
from .symbolic import dynamical_matrix, parameter_symbol, qx, qy, translation_basis

__all__ = ["cauchy_born", "CauchyBorn", "CauchyBornError", "moduli_function", "long_wavelength_matrix",
           "numeric_stiffness"]

_U = sp.Matrix(2, 2, lambda m, n: sp.Symbol(f"u_{'xy'[m]}{'xy'[n]}", real=True))


class CauchyBornError(ValueError):
    """The internal relaxation has no static solution (a zero mode the strain drives)."""


@dataclass(frozen=True)
class CauchyBorn:
    """Result of :func:`cauchy_born`.

    Attributes
    ----------
    K : sympy.ImmutableDenseNDimArray, shape (2, 2, 2, 2)
        Stiffness tensor, exact.
    moduli : mapping
        ``B``, ``mu``, ``A``, ``Ko`` and the ``remainder``/``anisotropy`` of
        :func:`oddbands.continuum.isotropic_moduli` (read-only: results are cached).
    relaxation : mapping
        Internal displacement of each site (name -> 2-tuple) in the strain symbols
        ``u_xx, u_xy, u_yx, u_yy``.
    zero_modes : tuple of mapping
        Internal modes that stretch no bond (site -> displacement). They leave the stress
        unique; they are listed, not hidden.
    fixed : mapping
        The parameters fixed before solving (name -> value).
    """

    lattice: Lattice
    K: object = field(repr=False)
    moduli: Mapping = field(repr=False)
    relaxation: Mapping = field(repr=False)
    zero_modes: tuple = field(default=(), repr=False)
    fixed: Mapping = field(default_factory=dict)

    def latex(self):
        """The isotropic moduli as a LaTeX ``aligned`` block (``ko1`` printed as ``k^o_{1}``)."""
        names = {"B": "B", "mu": r"\mu", "A": "A", "Ko": "K^o"}
        symbols = {}
        for p in self.lattice.parameters:
            # only the library's k, ko, k1, ko1, k_2, ... get k^o notation; any other name
            # (alpha, kappa, ...) is left to sympy, which knows Greek letters
            m = re.fullmatch(r"k(o?)_?([0-9]*)", p)
            if m:
                base = "k^o" if m.group(1) else "k"
                symbols[parameter_symbol(p)] = f"{base}_{{{m.group(2)}}}" if m.group(2) else base
        rows = [f"{names[n]} &= {sp.latex(sp.together(self.moduli[n]), symbol_names=symbols)}" for n in names]
        return "\\begin{aligned}\n" + " \\\\\n".join(rows) + "\n\\end{aligned}"


def _fixed_values(lattice, fixed):
    unknown = sorted(set(fixed) - set(lattice.parameters))
    if unknown:
        raise ParameterError(f"lattice {lattice.name!r} has no parameter(s) {unknown}; "
                             f"its parameters are {list(lattice.parameters)}")
    return {parameter_symbol(name): _exact(value, name) for name, value in fixed.items()}


def _exact(value, name):
    """A sympy number from a sympy object or a real number; text is never parsed."""
    if isinstance(value, sp.Basic):
        if value.has(sp.nan, sp.oo, -sp.oo, sp.zoo):
            raise ParameterError(f"{name}: parameter values must be finite, got {value!r}")
        return value
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "biuf":
        value = value.item()
    if isinstance(value, (str, bytes)):
        raise ParameterError(f"{name}: give a number or a sympy expression, not the string {value!r}")
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name}: give a real number or a sympy expression, not "
                             f"{type(value).__name__} {value!r}")
    if isinstance(value, numbers.Integral):
        return sp.Integer(int(value))
    if isinstance(value, Fraction):
        return sp.Rational(value.numerator, value.denominator)
    x = float(value)
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    simple = sp.nsimplify(sp.Float(x))  # 0.1 -> 1/10
    if float(simple) == x:
        return simple
    # nsimplify rounds tiny and huge floats (1e-300 -> 0): take the shortest decimal exactly
    exact = Fraction(repr(x))
    return sp.Rational(exact.numerator, exact.denominator)


def _generic_values(syms, seed=7):
    rng = np.random.default_rng(seed)
    return {s: sp.Rational(int(rng.integers(3, 97)), int(rng.integers(5, 89))) for s in syms}


def _describe(lattice, vec):
    names = [s.name for s in lattice.sites]
    parts = []
    for i, name in enumerate(names):
        x, y = (sp.nsimplify(sp.N(vec[2 * i + c], 12), [sp.sqrt(3)]) for c in range(2))
        parts.append(f"{name}: ({x}, {y})")
    return ", ".join(parts)


def _solve_internal(lattice, C, r, unknowns, what):
    """Solve C w = r (symbolic); handle singular C as the physics dictates."""
    if not unknowns:
        return {}, []
    sol = sp.linsolve((C, r), unknowns)
    syms = sorted((C.free_symbols | r.free_symbols) - set(unknowns) - set(_U), key=str)
    Cg = np.array(C.subs(_generic_values(syms)).evalf(), dtype=float)
    _, sv, Vh = np.linalg.svd(Cg)
    null = Vh[np.sum(sv > 1e-10 * sv.max()):] if sv.size else Vh
    modes = [np.concatenate([np.zeros(2), v]) for v in null]  # site 0 is pinned
    if sol == sp.EmptySet:
        described = "; ".join(_describe(lattice, m) for m in modes) or "(none found numerically)"
        raise CauchyBornError(
            f"{what}: the internal relaxation of lattice {lattice.name!r} has a zero mode "
            f"[{described}] that the homogeneous strain drives with a force it cannot balance, so "
            "no static relaxed state exists. The long-wavelength limit then has an extra slow "
            "internal mode and is not a 2-component elastic continuum. (For k^o = 0 the forcing "
            "lies in the matrix's range and the stress is unique: try fixing the odd constants.)"
        )
    (values,) = sol
    # free unknowns (zero modes) are set to zero: the caller checks the stress ignores them
    free = set().union(*(v.free_symbols for v in values)) & set(unknowns)
    values = [v.subs({f: 0 for f in free}) for v in values]
    return dict(zip(unknowns, values)), modes if free else []


@cached(maxsize=64)  # one exact solve per (lattice, fixed values); results are immutable
def _cauchy_born(lattice, fixed_items):
    fixed = dict(fixed_items)
    n = lattice.n_sites
    w = {s.name: sp.Matrix([0, 0]) if i == 0 else
         sp.Matrix(sp.symbols(f"w_{s.name}_x w_{s.name}_y", real=True)) for i, s in enumerate(lattice.sites)}
    unknowns = [c for s in lattice.sites[1:] for c in w[s.name]]
    forces = {s.name: sp.zeros(2, 1) for s in lattice.sites}
    stress = sp.zeros(2, 2)
    for bond in lattice.bonds:
        d = lattice.bond_vector(bond)
        K = sp.Matrix(conventions.bond_stiffness(d, parameter_symbol(bond.k), parameter_symbol(bond.ko))).subs(fixed)
        du = _U.T * sp.Matrix(d) + w[bond.head] - w[bond.tail]  # (d·u)_n = d_m u_mn
        f = K * du  # minus the force on the head
        forces[bond.head] -= f
        forces[bond.tail] += f
        stress += sp.Matrix(d) * f.T  # σ_ij += d_i f_j
    eqs = [e for s in lattice.sites[1:] for e in forces[s.name]]
    if unknowns:
        C, r = sp.linear_eq_to_matrix([sp.expand(e) for e in eqs], unknowns)
    else:
        C, r = sp.zeros(0, 0), sp.zeros(0, 1)
    solution, modes = _solve_internal(lattice, C, r, unknowns, "Cauchy–Born")
    stress = (stress / lattice.area).subs(solution)
    # a zero mode must not change the stress: check, do not assume
    if modes and any(sp.simplify(sp.diff(stress, x)) != sp.zeros(2, 2) for x in unknowns):
        raise CauchyBornError(f"the zero modes of {lattice.name!r} change the stress; the moduli are not unique")
    Kt = sp.ImmutableDenseNDimArray([[[[sp.simplify(sp.expand(stress[i, j]).coeff(_U[m, nn]))
                                        for nn in range(2)] for m in range(2)] for j in range(2)] for i in range(2)])
    relaxation = {s.name: tuple(sp.simplify(c.subs(solution)) for c in w[s.name]) for s in lattice.sites}
    zero = [{s.name: tuple(float(x) for x in m[2 * i:2 * i + 2]) for i, s in enumerate(lattice.sites)} for m in modes]
    # the result is shared by every later call: its mappings and lists are frozen
    return CauchyBorn(lattice, Kt, freeze(isotropic_moduli(Kt)), freeze(relaxation), freeze(zero),
                      freeze({str(k): v for k, v in fixed.items()}))


def cauchy_born(lattice: Lattice, **fixed) -> CauchyBorn:
    """Exact stiffness tensor and moduli of ``lattice`` by symbolic Cauchy–Born.

    Parameters
    ----------
    lattice : Lattice
    **fixed : number or sympy expression
        Parameters to fix before solving (others stay symbols), e.g. ``ko=0``.

    Returns
    -------
    CauchyBorn

    Raises
    ------
    CauchyBornError
        When the internal relaxation is singular *and* the strain drives the zero mode
        (no static state: e.g. the kagome twist with k^o ≠ 0). A singular relaxation
        whose forcing lies in the matrix's range gives a unique stress and is returned.

    Examples
    --------
    >>> import oddbands as ob
    >>> m = ob.cauchy_born(ob.triangular()).moduli
    >>> m["B"], m["mu"], m["A"], m["Ko"]
    (sqrt(3)*k/2, sqrt(3)*k/4, sqrt(3)*ko/2, sqrt(3)*ko/4)
    """
    values = _fixed_values(lattice, fixed)
    return _cauchy_born(lattice, tuple(sorted(values.items(), key=lambda kv: str(kv[0]))))


def moduli_function(lattice: Lattice, names, over, **fixed):
    r"""Cauchy–Born moduli along a line in parameter space, as a numeric function.

    The parameters in ``over`` are :math:`p = c_p\,x` (exact coefficients), those in
    ``fixed`` numbers; the exact moduli of :func:`cauchy_born` are then functions of the one
    number x, compiled once (``sympy.lambdify``).

    Parameters
    ----------
    lattice : Lattice
    names : sequence of str
        Moduli to return, from ``B``, ``mu``, ``A``, ``Ko``.
    over : dict
        Parameter name -> its coefficient ``c_p`` (int, Fraction or sympy number).
    **fixed : number
        Every other parameter of the lattice that the moduli depend on.

    Returns
    -------
    callable
        ``x -> tuple`` of float arrays shaped like ``x``, one per name.

    Examples
    --------
    >>> import oddbands as ob
    >>> f = moduli_function(ob.triangular(), ("B", "Ko"), {"ko": 1}, k=2)   # k^o = x, k = 2
    >>> [round(float(v), 12) for v in f(0.5)]                              # √3 k/2, √3 k^o/4
    [1.732050807569, 0.216506350946]
    """
    unknown = sorted(set(names) - {"B", "mu", "A", "Ko"})
    if unknown:
        raise ValueError(f"unknown moduli {unknown}; choose from B, mu, A, Ko")
    both = sorted(set(over) & set(fixed))
    if both:
        raise ParameterError(f"parameter(s) {both} are both on the line (over) and fixed")
    x = sp.Dummy("x", real=True)  # not a Symbol: a lattice may have a parameter named x
    subs = _fixed_values(lattice, fixed)
    subs.update({s: v * x for s, v in _fixed_values(lattice, over).items()})
    moduli = cauchy_born(lattice).moduli
    exprs = [moduli[n].subs(subs) for n in names]
    free = sorted(set().union(*(e.free_symbols for e in exprs)) - {x}, key=str)
    if free:
        raise ParameterError(f"the moduli still depend on {[str(s) for s in free]}: fix them or put them in over")
    funcs = [sp.lambdify(x, e, modules="numpy") for e in exprs]
    return lambda v: tuple(np.broadcast_to(np.asarray(f(v), float), np.shape(v)).copy() for f in funcs)


def long_wavelength_matrix(lattice: Lattice, **fixed):
    r"""Acoustic Schur complement :math:`S(\hat{\mathbf q})` of D to order q², symbolically.

    Returns a 2x2 ``sympy.Matrix`` in the direction symbols ``qx, qy`` (homogeneous of
    degree 2): the effective matrix of the centre-of-mass motion (orthonormal
    centre-of-mass basis, site gauge). Compare with ``(V/n) q_i q_m K_ijmn``.
    """
    values = _fixed_values(lattice, fixed)
    t = sp.Symbol("t", real=True)
    D = dynamical_matrix(lattice, "site").subs(values)
    Dt = D.xreplace({qx: t * qx, qy: t * qy})
    n = lattice.n_sites
    P = sp.kronecker_product(translation_basis(n), sp.eye(2))
    D0 = P.T * Dt.subs(t, 0) * P
    D1 = P.T * sp.diff(Dt, t).subs(t, 0) * P
    D2 = P.T * (sp.diff(Dt, t, 2) / 2).subs(t, 0) * P
    D0, D1, D2 = (M.applyfunc(lambda e: sp.expand(sp.simplify(e))) for M in (D0, D1, D2))
    if n == 1:
        return D2.applyfunc(sp.simplify)
    O = D0[2:, 2:]
    syms = sorted(O.free_symbols, key=str)
    Og = np.array(O.subs(_generic_values(syms)).evalf(), dtype=float)
    _, sv, Vh = np.linalg.svd(Og)
    rank = int(np.sum(sv > 1e-10 * sv.max()))
    if rank < O.rows:
        U = np.kron(np.array(translation_basis(n).evalf(), dtype=float), np.eye(2))
        modes = "; ".join(_describe(lattice, U @ np.concatenate([np.zeros(2), v])) for v in Vh[rank:])
        raise CauchyBornError(
            f"lattice {lattice.name!r} has an internal zero mode at q = 0 [{modes}]: it is slow near Γ "
            "(its rate vanishes as q -> 0 like the acoustic ones), so the acoustic branches are not the "
            "2x2 Schur complement and the long-wavelength dynamics is not q q K / η"
        )
    X = O.LUsolve(D1[2:, :2])
    return (D2[:2, :2] - D1[:2, 2:] * X).applyfunc(lambda e: sp.simplify(sp.expand(e)))


def long_wavelength_agrees(lattice: Lattice, **fixed):
    """True iff :func:`long_wavelength_matrix` equals ``(V/n) q_i q_m K_ijmn`` exactly."""
    cb = cauchy_born(lattice, **fixed)
    S = long_wavelength_matrix(lattice, **fixed)
    Q = continuum_matrix(cb.K, (qx, qy))
    diff = (S - lattice.area / lattice.n_sites * Q).applyfunc(lambda e: sp.simplify(sp.expand(e)))
    return diff == sp.zeros(2, 2)


def numeric_stiffness(lattice: Lattice, *, h=1e-5, **params):
    r"""Stiffness tensor by the slow, obvious route (a reference for :func:`cauchy_born`).

    Uses the *nonlinear* force law on a finitely strained cell: map positions by
    :math:`x_n \to x_m(\delta_{mn} + u_{mn})`, relax the internal sites by solving force
    balance numerically (Levenberg–Marquardt, which tolerates zero modes), take the virial
    stress :math:`-\frac1{V'}\sum_b d'_i F^{\rm head}_j` in the deformed cell, and
    differentiate by central differences. Error O(h²) from the nonlinearity plus
    O(ε/h) round-off: ~1e-10 at h = 1e-5.

    Returns
    -------
    numpy.ndarray, shape (2, 2, 2, 2)
    """
    from scipy.optimize import least_squares

    from .numeric import check_parameters

    values = {p: float(v) for p, v in check_parameters(lattice, params).items()}
    A0 = lattice.float_vectors()
    tau0 = lattice.float_positions()
    bonds = [(lattice.site_index(b.tail), lattice.site_index(b.head), np.array(b.cell), values[b.k], values[b.ko],
              float(np.linalg.norm([float(c) for c in lattice.bond_vector(b)]))) for b in lattice.bonds]
    n = lattice.n_sites

    def stress(u):
        F = np.eye(2) + u
        A = A0 @ F

        def bond_forces(w):
            tau = tau0 @ F + np.vstack([np.zeros(2), w.reshape(n - 1, 2)])
            return [(t, hd, tau[hd] + cell @ A - tau[t]) for t, hd, cell, _, _, _ in bonds]

        def forces(w):
            out = []
            for (t, hd, d), (_, _, _, k, ko, rest) in zip(bond_forces(w), bonds):
                out.append((t, hd, d, conventions.bond_force(d, k, ko, rest)))
            return out

        def residual(w):
            net = np.zeros((n, 2))
            for t, hd, _, f in forces(w):
                net[hd] += f
                net[t] -= f
            return net[1:].ravel()

        w = np.zeros(2 * (n - 1))
        if n > 1:
            w = least_squares(residual, w, xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm").x
        return -sum(np.outer(d, f) for _, _, d, f in forces(w)) / abs(np.linalg.det(A))

    K = np.zeros((2, 2, 2, 2))
    for m in range(2):
        for nn in range(2):
            e = np.zeros((2, 2))
            e[m, nn] = h
            K[:, :, m, nn] = (stress(e) - stress(-e)) / (2 * h)
    return K
