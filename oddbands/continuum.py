r"""Continuum odd elasticity: the stiffness tensor, its moduli, waves, statics and work.

Definitions (signs and factors from :mod:`oddbands.conventions`, items 6–8):

* Hooke's law :math:`\sigma_{ij} = K_{ijmn}u_{mn}`, :math:`u_{mn} = \partial_m u_n`.
* Moduli matrix :math:`M^{\alpha\beta} = \tfrac14\tau^\alpha_{ij}K_{ijmn}\tau^\beta_{mn}`,
  :math:`\sigma^\alpha = 2M^{\alpha\beta}u^\beta`. Each isotropic modulus is the response
  to the strain that measures it: :math:`B = \sigma^0/2u^0` under dilation,
  :math:`A = \sigma^1/2u^0` (torque density per dilation), :math:`\mu = \sigma^2/2u^2`
  under shear 1, :math:`K^o = \sigma^2/2u^3` (shear stress 1 per shear strain 2).
* Overdamped dynamics :math:`\eta\dot{\mathbf u} = -Q(\mathbf q)\mathbf u` with
  :math:`Q_{jn} = q_iq_mK_{ijmn}`; modes :math:`e^{-\lambda t/\eta}`, λ the eigenvalues of Q.

The tensor, moduli and closed-form functions accept numbers (numpy) or sympy expressions
(exact results); the maps over grids and times (phase diagram, plane waves, deformation
gradients) are numeric.
"""
from __future__ import annotations

import numpy as np
import sympy as sp
import xarray as xr

from . import conventions
from .numeric import ParameterError, real_array

__all__ = [
    "stiffness_tensor", "tau_matrix", "from_tau_matrix", "even_part", "odd_part",
    "isotropic_moduli", "tau_components", "gradient_from_tau", "deformation_gradient", "continuum_matrix",
    "continuum_eigenvalues", "discriminant", "exceptional_line", "instability_line",
    "phase_diagram", "uniaxial_response", "poisson_ratios", "work", "work_closed_form",
    "rotation", "dilation", "shear", "cycle", "plane_wave", "NoUniaxialState",
    "inertial_exponents",
]


class NoUniaxialState(ValueError):
    """No torque-free uniaxial-stress state exists (e.g. A ≠ 0)."""


def _symbolic(*xs):
    """True if any input is symbolic. Text anywhere in the inputs is refused here, before
    it can reach sympy (which would parse, i.e. evaluate, it)."""
    def walk(x):
        if isinstance(x, (str, bytes)):
            raise ParameterError(f"give numbers or sympy expressions, not the string {x!r}")
        if isinstance(x, np.ndarray):
            if x.dtype.kind in "USV":
                raise ParameterError(f"give numbers or sympy expressions, not the text array {x!r}")
            if x.dtype.kind == "O":
                return any([walk(y) for y in x.ravel()])
            return False
        if isinstance(x, (sp.Basic, sp.NDimArray, sp.MatrixBase)):
            return True
        if isinstance(x, (list, tuple)):
            return any([walk(y) for y in x])  # a list, not a generator: check every item
        return False

    return any([walk(x) for x in xs])


def _tensor(fn, symbolic):
    nested = [[[[fn(i, j, m, n) for n in range(2)] for m in range(2)] for j in range(2)] for i in range(2)]
    if symbolic:
        return sp.ImmutableDenseNDimArray(nested)
    return np.array(nested, dtype=float)


def _delta(i, j):
    return 1 if i == j else 0


def _eps(i, j):
    return int(conventions.EPSILON[i, j])


def stiffness_tensor(B, mu, A, Ko):
    r"""Isotropic odd stiffness tensor (Methods Eq. ``Kgeneral``).

    .. math:: K_{ijmn} = B\delta_{ij}\delta_{mn} + \mu(\delta_{in}\delta_{jm} +
              \delta_{im}\delta_{jn} - \delta_{ij}\delta_{mn}) + K^oE_{ijmn}
              - A\epsilon_{ij}\delta_{mn},

    :math:`E_{ijmn} = \tfrac12(\epsilon_{im}\delta_{jn} + \epsilon_{in}\delta_{jm} +
    \epsilon_{jm}\delta_{in} + \epsilon_{jn}\delta_{im})`.

    Returns
    -------
    numpy.ndarray (2, 2, 2, 2) or sympy Array
    """
    d, e = _delta, _eps

    def entry(i, j, m, n):
        E = sp.Rational(1, 2) * (e(i, m) * d(j, n) + e(i, n) * d(j, m) + e(j, m) * d(i, n) + e(j, n) * d(i, m))
        return (B * d(i, j) * d(m, n) + mu * (d(i, n) * d(j, m) + d(i, m) * d(j, n) - d(i, j) * d(m, n))
                + Ko * E - A * e(i, j) * d(m, n))

    return _tensor(entry, _symbolic(B, mu, A, Ko))


def tau_matrix(K):
    r"""The 4x4 moduli matrix :math:`M^{\alpha\beta} = \tfrac14\tau^\alpha_{ij}K_{ijmn}\tau^\beta_{mn}`.

    Returns a ``sympy.Matrix`` for symbolic K, else a numpy array, shape (4, 4).
    """
    T = conventions.TAU
    if _symbolic(K):
        f = sp.Rational(conventions.MODULI_FACTOR.numerator, conventions.MODULI_FACTOR.denominator)
        return sp.Matrix(4, 4, lambda a, b: sp.expand(f * sum(
            int(T[a, i, j]) * K[i, j, m, n] * int(T[b, m, n])
            for i in range(2) for j in range(2) for m in range(2) for n in range(2))))
    return float(conventions.MODULI_FACTOR) * np.einsum("aij,ijmn,bmn->ab", T, np.asarray(K, float), T)


def from_tau_matrix(M):
    r"""Inverse of :func:`tau_matrix`: :math:`K_{ijmn} = \sum_{\alpha\beta}\tau^\alpha_{ij}
    M^{\alpha\beta}\tau^\beta_{mn}` (with the factor 1/4 of item 7 and the τ norm 2)."""
    T = conventions.TAU
    c = 1 / (4 * conventions.MODULI_FACTOR)  # = 1: the τ norm (2 x 2) cancels the 1/4
    if _symbolic(M):
        M = sp.Matrix(M)
        return _tensor(lambda i, j, m, n: sp.expand(int(c) * sum(
            int(T[a, i, j]) * M[a, b] * int(T[b, m, n]) for a in range(4) for b in range(4))), True)
    return float(c) * np.einsum("aij,ab,bmn->ijmn", T, np.asarray(M, float), T)


def even_part(K):
    r""":math:`K^e_{ijmn} = \tfrac12(K_{ijmn} + K_{mnij})` (major-symmetric, conservative)."""
    if _symbolic(K):
        return _tensor(lambda i, j, m, n: sp.expand((K[i, j, m, n] + K[m, n, i, j]) / 2), True)
    K = np.asarray(K, float)
    return 0.5 * (K + K.transpose(2, 3, 0, 1))


def odd_part(K):
    r""":math:`K^o_{ijmn} = \tfrac12(K_{ijmn} - K_{mnij})` (the part forbidden by energy)."""
    if _symbolic(K):
        return _tensor(lambda i, j, m, n: sp.expand((K[i, j, m, n] - K[m, n, i, j]) / 2), True)
    K = np.asarray(K, float)
    return 0.5 * (K - K.transpose(2, 3, 0, 1))


def isotropic_moduli(K):
    r"""B, μ, A, K^o of any stiffness tensor, and what isotropy leaves out.

    Projects the moduli matrix onto the isotropic form of item 7:
    :math:`B = M^{00}`, :math:`A = M^{10}`, :math:`\mu = (M^{22} + M^{33})/2`,
    :math:`K^o = (M^{23} - M^{32})/2`.

    Returns
    -------
    dict
        ``B``, ``mu``, ``A``, ``Ko``; ``remainder`` (the 4x4 ``M - M_iso``: anisotropy and
        any coupling to rotation, never silently dropped) and ``anisotropy`` (its
        Frobenius norm; for symbolic K a sympy expression, zero iff isotropic).
    """
    M = tau_matrix(K)
    B, A = M[0, 0], M[1, 0]
    mu = (M[2, 2] + M[3, 3]) / 2
    Ko = (M[2, 3] - M[3, 2]) / 2
    iso = tau_matrix(stiffness_tensor(B, mu, A, Ko))
    if isinstance(M, sp.MatrixBase):
        B, A, mu, Ko = (sp.simplify(x) for x in (B, A, mu, Ko))
        rem = (M - iso).applyfunc(sp.simplify)
        norm = sp.sqrt(sum(sp.Abs(x) ** 2 for x in rem))
    else:
        rem = M - iso
        norm = float(np.linalg.norm(rem))
    return {"B": B, "mu": mu, "A": A, "Ko": Ko, "remainder": rem, "anisotropy": norm}


def tau_components(u):
    r""":math:`u^\alpha = \tau^\alpha_{ij}u_{ij}` of displacement gradients (..., 2, 2) -> (..., 4)."""
    return np.einsum("aij,...ij->...a", conventions.TAU, np.asarray(u, float))


def gradient_from_tau(u4):
    r""":math:`u_{ij} = \tfrac12\tau^\alpha_{ij}u^\alpha`: (..., 4) -> (..., 2, 2)."""
    return 0.5 * np.einsum("aij,...a->...ij", conventions.TAU, np.asarray(u4, float))


def deformation_gradient(u):
    r"""Deformation gradient :math:`F_{nm} = \delta_{nm} + u_{mn}` of a displacement gradient.

    With :math:`u_{mn} = \partial_m u_n`, a material point moves as
    :math:`x_n \to x_n + x_m u_{mn} = F_{nm}x_m`, so ``F @ x`` maps rest positions (and a
    circle to the strain ellipse). Shapes (..., 2, 2) -> (..., 2, 2).
    """
    u = np.asarray(u, float)
    return np.eye(2) + np.swapaxes(u, -1, -2)


def rotation(theta):
    r"""Displacement gradient of a counter-clockwise rotation by θ: :math:`u = \theta(-y, x)`."""
    return np.array([[0.0, theta], [-theta, 0.0]])


def dilation(eps_v):
    r"""Isotropic dilation with area strain :math:`\epsilon_V = u_{xx} + u_{yy}` (:math:`u^0 = \epsilon_V`)."""
    return 0.5 * eps_v * np.eye(2)


def shear(s1=0.0, s2=0.0):
    r"""Shear strain with :math:`u^2 = s_1` (extension along x) and :math:`u^3 = s_2` (at 45°)."""
    return gradient_from_tau([0.0, 0.0, s1, s2])


def continuum_matrix(K, q):
    r""":math:`Q_{jn}(\mathbf q) = q_iq_mK_{ijmn}`; the force density on a wave is :math:`-Q\tilde{\mathbf u}`.

    Parameters
    ----------
    K : (2, 2, 2, 2) array or sympy Array
    q : array_like (..., 2) or a pair of sympy expressions

    Returns
    -------
    numpy.ndarray (..., 2, 2) or sympy.Matrix
    """
    if _symbolic(K, q if isinstance(q, np.ndarray) else list(q)):
        return sp.Matrix(2, 2, lambda j, n: sp.expand(sum(q[i] * q[m] * K[i, j, m, n]
                                                          for i in range(2) for m in range(2))))
    return np.einsum("...i,...m,ijmn->...jn", np.asarray(q, float), np.asarray(q, float), np.asarray(K, float))


def discriminant(B, mu, A, Ko):
    r""":math:`\Delta = (B/2)^2 - K^oA - (K^o)^2`: waves where Δ < 0, exceptional where Δ = 0."""
    _symbolic(B, mu, A, Ko)  # refuses text before sympy arithmetic could parse it
    return (B / 2) ** 2 - Ko * A - Ko**2


def continuum_eigenvalues(B, mu, A, Ko, q=1.0):
    r"""Eigenvalues of Q for the isotropic solid, :math:`\lambda_\pm = q^2[B/2 + \mu \pm \sqrt\Delta]`.

    Derived from Q in the basis (:math:`\hat q`, :math:`\hat z\times\hat q`):
    :math:`Q = q^2\begin{pmatrix}B+\mu & K^o\\ -K^o-A & \mu\end{pmatrix}`. ``q`` is |q|.
    Returns an array (..., 2) ordered (minus, plus) root, complex.
    """
    _symbolic(q)
    d = np.asarray(discriminant(B, mu, A, Ko), dtype=complex)
    root = np.sqrt(d)
    centre = np.asarray(B / 2 + mu, dtype=complex)
    q2 = np.asarray(q, float) ** 2
    return np.stack([q2 * (centre - root), q2 * (centre + root)], axis=-1)


def inertial_exponents(rho, eta, B, mu, A, Ko, q=1.0):
    r"""Exponents s of the inertial continuum :math:`\rho\ddot{\mathbf u} + \eta\dot{\mathbf u} = -Q\mathbf u`.

    Modes :math:`e^{st}` (``conventions`` item 10): :math:`\rho s^2 + \eta s + \kappa_\pm =
    0` for each eigenvalue :math:`\kappa_\pm` of Q (:func:`continuum_eigenvalues`), so
    :math:`\rho` (= Σm/V, ``conventions.rho_from_mass``) and η (= Σγ/V) play m and γ of
    the lattice. ``q`` is |q|.

    Returns
    -------
    numpy.ndarray, complex, shape (..., 4)
        (κ_-, slow), (κ_-, fast), (κ_+, slow), (κ_+, fast).
    """
    kappa = continuum_eigenvalues(B, mu, A, Ko, q)
    s = conventions.inertial_exponents(kappa, np.asarray(rho, float)[..., None], np.asarray(eta, float)[..., None])
    return s.reshape(s.shape[:-2] + (4,))


def exceptional_line(Ko_t):
    r"""The exceptional-point line :math:`\tilde A = 1/\tilde K^o - \tilde K^o` (moduli over B/2).

    Δ = 0 divided by :math:`(B/2)^2` reads :math:`1 - \tilde K^o\tilde A - (\tilde K^o)^2 = 0`.
    """
    Ko_t = np.asarray(Ko_t, float)
    return 1 / Ko_t - Ko_t


def instability_line(Ko_t, mu_t):
    r"""The boundary where :math:`\lambda_-` changes sign (for :math:`B/2 + \mu > 0`):
    :math:`\tilde A = -(2\tilde\mu + \tilde\mu^2 + (\tilde K^o)^2)/\tilde K^o`.

    :math:`\lambda_- < 0` iff :math:`\sqrt\Delta > B/2 + \mu`, i.e.
    :math:`-K^oA - (K^o)^2 > B\mu + \mu^2`; divide by :math:`(B/2)^2`.
    """
    Ko_t = np.asarray(Ko_t, float)
    return -(2 * mu_t + mu_t**2 + Ko_t**2) / Ko_t


def phase_diagram(Ko_t, A_t, mu_t=0.0):
    r"""Regions of the overdamped isotropic solid on a grid of (K^o, A)/(B/2) at fixed μ/(B/2).

    Parameters
    ----------
    Ko_t, A_t : 1-D array_like
        :math:`\tilde K^o = 2K^o/B`, :math:`\tilde A = 2A/B` (B > 0).
    mu_t : float
        :math:`\tilde\mu = 2\mu/B`.

    Returns
    -------
    xarray.Dataset
        On dims (``A``, ``Ko``): ``region`` (0 overdamped, 1 waves, 2 unstable; attrs
        ``flag_values``/``flag_meanings``), the normalised ``discriminant`` and
        ``min_re`` (smallest Re λ for |q| = 1, B = 2).
    """
    Ko_t = np.asarray(Ko_t, float)
    A_t = np.asarray(A_t, float)
    K, A = np.meshgrid(Ko_t, A_t)
    lam = continuum_eigenvalues(2.0, mu_t, A, K)  # B = 2: moduli are already normalised
    disc = discriminant(2.0, mu_t, A, K)
    region = np.where(lam.real.min(axis=-1) < 0, 2, np.where(disc < 0, 1, 0))
    return xr.Dataset(
        {"region": (("A", "Ko"), region.astype(np.int8),
                    {"flag_values": np.array([0, 1, 2], np.int8), "flag_meanings": "overdamped waves unstable"}),
         "discriminant": (("A", "Ko"), disc), "min_re": (("A", "Ko"), lam.real.min(axis=-1))},
        coords={"Ko": Ko_t, "A": A_t, "mu": float(mu_t)},
        attrs={"normalisation": "moduli divided by B/2", "conventions": conventions.CONVENTIONS_VERSION},
    )


def uniaxial_response(K, p=1):
    r"""Strain of a torque-free solid under uniaxial stress :math:`\sigma_{yy} = p` (Methods SI).

    Solves :math:`\sigma = (p\text{ in } yy,\ 0 \text{ elsewhere})` with the orientation fixed
    by :math:`u_{xy} = 0`, for any K (anisotropic allowed). Returns
    :math:`\nu = -u^s_{xx}/u^s_{yy}`, :math:`\nu^o = -u^s_{yx}/u^s_{yy}` and
    :math:`E = p/u^s_{yy}` with the strain.

    Raises
    ------
    NoUniaxialState
        When no displacement gradient gives that stress (e.g. A ≠ 0: dilation then
        produces a torque density that a free, torque-free boundary cannot balance).
    """
    symbolic = _symbolic(K, p)
    # unknowns u_xx, u_yx, u_yy (u_xy = 0); four stress equations
    cols = [(0, 0), (1, 0), (1, 1)]
    if symbolic and not isinstance(p, sp.Basic):
        from .moduli import _exact

        p = _exact(p, "p")
    target = [0, 0, 0, p if symbolic else float(real_array(p, "p"))]  # σ_xx, σ_xy, σ_yx, σ_yy
    rows = [(0, 0), (0, 1), (1, 0), (1, 1)]
    if symbolic:
        L = sp.Matrix(4, 3, lambda r, c: K[rows[r][0], rows[r][1], cols[c][0], cols[c][1]])
        sol = sp.linsolve((L, sp.Matrix(target)))
        if sol == sp.EmptySet:
            raise NoUniaxialState("no torque-free uniaxial state: the stress equations are inconsistent "
                                  "(A ≠ 0 couples dilation to a torque density)")
        uxx, uyx, uyy = (sp.simplify(x) for x in next(iter(sol)))
    else:
        K = np.asarray(K, float)
        L = np.array([[K[r[0], r[1], c[0], c[1]] for c in cols] for r in rows])
        x, *_ = np.linalg.lstsq(L, np.array(target, float), rcond=None)
        resid = np.linalg.norm(L @ x - target)
        if resid > 1e-9 * max(abs(p), 1e-300) or not np.all(np.isfinite(x)):
            raise NoUniaxialState(f"no torque-free uniaxial state (residual {resid:.3g} of p = {p}); "
                                  "A ≠ 0 couples dilation to a torque density")
        uxx, uyx, uyy = x
    sym_yx = uyx / 2  # u^s_yx = (u_yx + u_xy)/2 with u_xy = 0
    return {"nu": -uxx / uyy, "nu_odd": -sym_yx / uyy, "E": p / uyy,
            "u": ((uxx, 0), (uyx, uyy))}


def poisson_ratios(B, mu, Ko):
    r"""Closed forms for a torque-free (A = 0) isotropic solid (Methods Eqs. Pois, Oddrat, young).

    :math:`\nu = \frac{B\mu - (K^o)^2 - \mu^2}{(K^o)^2 + \mu^2 + B\mu}`,
    :math:`\nu^o = \frac{K^oB}{(K^o)^2 + \mu^2 + B\mu}`,
    :math:`E = \frac{4B[(K^o)^2 + \mu^2]}{(K^o)^2 + \mu^2 + B\mu}`.
    """
    _symbolic(B, mu, Ko)
    den = Ko**2 + mu**2 + B * mu
    return {"nu": (B * mu - Ko**2 - mu**2) / den, "nu_odd": Ko * B / den, "E": 4 * B * (Ko**2 + mu**2) / den}


def work(K, path):
    r"""Work done *on* the material per unit area along a strain path, :math:`\int\sigma_{ij}du_{ij}`.

    Parameters
    ----------
    K : (2, 2, 2, 2) array
    path : array_like (N, 2, 2)
        Displacement gradients at the vertices. The path is closed back to its first
        point if it does not end there.

    Returns
    -------
    float
        Exact for the polygon through the vertices (σ is linear along each straight
        segment, so the trapezoid rule is exact); for a sampled smooth path the error
        is O(h²) in the sample spacing.
    """
    u = np.asarray(path, float)
    if not np.allclose(u[0], u[-1]):
        u = np.concatenate([u, u[:1]])
    K = np.asarray(K, float)
    sigma = np.einsum("ijmn,kmn->kij", K, u)
    du = np.diff(u, axis=0)
    return float(np.einsum("kij,kij->", 0.5 * (sigma[1:] + sigma[:-1]), du))


def _signed_area(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def work_closed_form(A, Ko, path):
    r"""Closed form for an isotropic solid: :math:`w = A\,\mathcal A_{01} - 2K^o\,\mathcal A_{23}`.

    :math:`\mathcal A_{01}` and :math:`\mathcal A_{23}` are the signed areas (positive
    counter-clockwise) enclosed by the path projected on the :math:`(u^0, u^1)` and
    :math:`(u^2, u^3)` planes. From item 8, :math:`w = \oint M^{\alpha\beta}u^\beta
    du^\alpha`; the even part integrates to zero and the odd part of M has entries
    :math:`M^{10} - M^{01} = A` and :math:`M^{23} - M^{32} = 2K^o`.
    """
    u4 = tau_components(path)
    return A * _signed_area(u4[:, 0], u4[:, 1]) - 2 * Ko * _signed_area(u4[:, 2], u4[:, 3])


def cycle(*legs, n=1):
    """A closed strain path through the partial sums of ``legs`` (each a (2, 2) gradient).

    Starts at zero strain, adds each leg in turn and returns to zero; ``n`` points per
    leg (straight segments, so ``n = 1`` is exact for :func:`work`).
    """
    pts = [np.zeros((2, 2))]
    for leg in legs:
        start = pts[-1]
        for t in np.arange(1, n + 1) / n:
            pts.append(start + t * np.asarray(leg, float))
    return np.array(pts)


def plane_wave(K, q, *, mode=0, t=(0.0,), x=None, eta=1.0, amplitude=1.0):
    r"""An overdamped plane wave of the continuum and its strain and stress.

    .. math:: \mathbf u(\mathbf x, t) = \mathrm{Re}\,[a\,\mathbf v\,e^{i\mathbf q\cdot\mathbf x}
              e^{-\lambda t/\eta}],\qquad Q(\mathbf q)\mathbf v = \lambda\mathbf v,

    with the eigenvector ``v`` of band ``mode`` (ascending Re λ; unit norm, its largest
    component real positive) and :math:`u_{ij} = \partial_iu_j = \mathrm{Re}[iq_i a v_j
    e^{\dots}]`, :math:`\sigma_{ij} = K_{ijmn}u_{mn}`.

    Parameters
    ----------
    K : (2, 2, 2, 2) array
    q : (2,) wavevector
    t : 1-D array of times
    x : array (..., 2) of positions, optional (default: the origin)
    amplitude : complex
        a; its phase sets where in its cycle the wave starts.

    Returns
    -------
    xarray.Dataset
        ``displacement`` (time, point, xy), ``strain`` and ``stress`` (time, point, i, j),
        their τ components ``strain_tau``/``stress_tau`` (…, alpha: u^0…u^3, σ^0…σ^3; the
        shear plane is alpha = 2, 3), and the complex ``eigenvalue`` λ.
    """
    K = np.asarray(K, float)
    q = np.asarray(q, float)
    Q = continuum_matrix(K, q)
    lam, V = np.linalg.eig(Q.astype(complex))
    order = conventions.sort_order(lam)
    lam, V = lam[order], conventions.fix_gauge(V[:, order])
    lam_m, v = lam[mode], V[:, mode]
    t = np.atleast_1d(np.asarray(t, float))
    x = np.zeros((1, 2)) if x is None else np.asarray(x, float).reshape(-1, 2)
    phase = conventions.bloch_phase(q, x)[None, :] * np.exp(-lam_m * t / eta)[:, None]  # (time, point)
    disp = (amplitude * phase[..., None] * v).real
    grad = (conventions.BLOCH_SIGN * 1j * amplitude * phase[..., None, None] * q[:, None] * v[None, :]).real  # u_ij = ∂_i u_j
    stress = np.einsum("ijmn,tpmn->tpij", K, grad)
    return xr.Dataset(
        {"displacement": (("time", "point", "xy"), disp),
         "strain": (("time", "point", "i", "j"), grad), "stress": (("time", "point", "i", "j"), stress),
         "strain_tau": (("time", "point", "alpha"), tau_components(grad)),
         "stress_tau": (("time", "point", "alpha"), tau_components(stress)),
         "eigenvalue": lam_m},
        coords={"time": t, "x": (("point",), x[:, 0]), "y": (("point",), x[:, 1])},
        attrs={"definition": "u = Re[a v exp(i q.x - λ t/η)]", "band": mode, "eta": eta,
               "conventions": conventions.CONVENTIONS_VERSION},
    )
