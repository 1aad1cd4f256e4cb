r"""Every sign, phase, index order and normalisation used by oddbands.

This module is the formalism. Nothing else in the package restates a convention; it
imports it from here. Each item is pinned by ``tests/test_conventions.py``. Equation
labels refer to the LaTeX source of Scheibner *et al.*, "Odd elasticity", Nat. Phys. 16,
475 (2020) (``shared/paper/odd_elasticity.tex``); where the printed paper is inconsistent
this says so and states what we use.

1. Levi-Civita symbol
---------------------
:math:`\epsilon_{xy} = +1,\ \epsilon_{yx} = -1,\ \epsilon_{xx} = \epsilon_{yy} = 0`
(``EPSILON``). Then :math:`\Delta x^*_i = \epsilon_{ij}\Delta x_j = (\Delta y, -\Delta x)`
is :math:`\Delta\mathbf x` turned *clockwise* by 90 degrees.

2. Pair force law (SI Eq. ``Force``)
------------------------------------
A bond of rest length :math:`\ell` joins particles at :math:`\mathbf x` and
:math:`\mathbf y`; with :math:`\Delta\mathbf x = \mathbf y - \mathbf x` the force on
:math:`\mathbf y` is

.. math:: \mathbf F(\Delta\mathbf x) = -\Big(k\,\frac{\Delta\mathbf x}{|\Delta\mathbf x|}
          + k^o\,\frac{\Delta\mathbf x^*}{|\Delta\mathbf x|}\Big)(|\Delta\mathbf x| - \ell),

and the force on :math:`\mathbf x` is :math:`\mathbf F(-\Delta\mathbf x) = -\mathbf F
(\Delta\mathbf x)` (equal and opposite, but not collinear: the pair feels a torque).
With item 1, :math:`-\hat{\Delta\mathbf x}^* = \hat z\times\hat{\mathbf r} = \hat\phi`, so
this equals the main-text Eq. (2), :math:`\mathbf F = (-k\hat{\mathbf r} +
k^o\hat\phi)\,\mathbf u\cdot\hat{\mathbf r}`: a stretched bond with :math:`k^o>0` pushes
:math:`\mathbf y` counter-clockwise about :math:`\mathbf x` (``bond_force``).

Linearised about the rest state (:math:`\mathbf u = \mathbf u_y - \mathbf u_x`,
:math:`\mathbf d` the rest bond vector) the force on :math:`\mathbf y` is
:math:`-K\mathbf u` with the bond stiffness (``bond_stiffness``)

.. math:: K_{ij} = (k\,\delta_{il} + k^o\,\epsilon_{il})\,\frac{d_l d_j}{\mathbf d\cdot\mathbf d},

and the force on :math:`\mathbf x` is :math:`-K(\mathbf u_x - \mathbf u_y)`.

3. Dynamical matrix, Fourier sign and Bloch phase (SI Eq. ``dynamical``)
------------------------------------------------------------------------
Overdamped motion :math:`\gamma\,\dot{\mathbf u} = \mathbf F = -D\,\mathbf u`. Bloch waves
are :math:`\mathbf u_\alpha(\mathbf R) = \mathbf u_\alpha(\mathbf q)\,e^{+i\mathbf q\cdot
\mathbf r_\alpha(\mathbf R)}` (``BLOCH_SIGN = +1``), so
:math:`D(\mathbf q) = \sum_{\Delta\mathbf R} D(\Delta\mathbf R)\, e^{-i\mathbf q\cdot
\Delta\mathbf R}` and a bond from site :math:`\alpha` (cell 0) to site :math:`\beta`
(cell :math:`\mathbf n`) adds :math:`K` to the blocks :math:`D^{\alpha\alpha}` and
:math:`D^{\beta\beta}`, :math:`-K e^{+i\mathbf q\cdot\boldsymbol\varphi}` to
:math:`D^{\alpha\beta}` and :math:`-K e^{-i\mathbf q\cdot\boldsymbol\varphi}` to
:math:`D^{\beta\alpha}`. The phase vector :math:`\boldsymbol\varphi` depends on the
gauge (``GAUGES``):

* ``"cell"`` (default): :math:`\mathbf r_\alpha(\mathbf R) = \mathbf R`, so
  :math:`\boldsymbol\varphi = \mathbf n\cdot(\mathbf a_1, \mathbf a_2)` and
  :math:`D(\mathbf q + \mathbf G) = D(\mathbf q)`. This is the gauge of the paper's printed
  honeycomb blocks.
* ``"site"``: :math:`\mathbf r_\alpha(\mathbf R) = \mathbf R + \boldsymbol\tau_\alpha`,
  so :math:`\boldsymbol\varphi = \mathbf d` (the bond vector). Natural for the
  long-wavelength expansion; :math:`D` differs from the cell gauge by the unitary
  :math:`\mathrm{diag}(e^{i\mathbf q\cdot\boldsymbol\tau_\alpha})`, so the spectrum is the
  same.

The matrix index is :math:`2\alpha + i` (site major, Cartesian :math:`i \in \{x, y\}`
minor). Wavevectors are Cartesian and include :math:`2\pi` (``q·a_j = 2π`` across a zone).

4. Time dependence and frequencies
----------------------------------
Eigenvalues :math:`\lambda` of :math:`D` give modes :math:`\propto e^{-\lambda t/\gamma}
= e^{-i\omega t}`, so :math:`\omega = -i\lambda/\gamma` (``omega_from_eigenvalue``):
:math:`\mathrm{Re}\,\lambda > 0` decays, :math:`\mathrm{Re}\,\lambda < 0` is an
instability, :math:`\mathrm{Im}\,\lambda \neq 0` is a propagating (oscillating) wave.
The paper writes the microscopic equation of motion as
:math:`-i\gamma\omega\,\mathbf u = D\mathbf u` (Methods, "Microscopic spectrum"); that
sign would make every stable mode grow. Its printed spectrum
:math:`\omega = -i(\ldots)` agrees with ours, so the printed equation has a sign slip.

5. Eigenvalue order and eigenvector gauge
-----------------------------------------
Bands are sorted by ascending :math:`\mathrm{Re}\,\lambda`, ties (to ``SORT_RTOL`` of the
largest :math:`|\lambda|` at that point) broken by ascending :math:`\mathrm{Im}\,\lambda`
(``sort_order``). Right eigenvectors :math:`v_n` (columns: ``right[..., :, n]``) have unit
2-norm and their largest-modulus component (the first, among those within
``GAUGE_RTOL`` of the largest) real and positive. Left eigenvectors :math:`w_n` are
biorthonormal, :math:`w_n^\dagger v_m = \delta_{nm}`, i.e. ``left = inv(right)^H``. ``D`` is
non-Hermitian; it is never symmetrised, and ``eigh`` is used only to check the
:math:`k^o = 0` limit.

6. Continuum: stress index order and the τ basis (Methods, "Classification")
------------------------------------------------------------------------------
Displacement gradient :math:`u_{mn} = \partial_m u_n`; Hooke's law
:math:`\sigma_{ij} = K_{ijmn}u_{mn}` (Methods Eq. ``elastdef``); the force density is
:math:`\partial_i\sigma_{ij}` (Eq. ``bulkeqom``), so :math:`j` is the force component.
The τ basis (``TAU``) is :math:`\tau^0 = 1`, :math:`\tau^1 = \begin{pmatrix}0&-1\\1&0
\end{pmatrix}`, :math:`\tau^2 = \sigma_z`, :math:`\tau^3 = \sigma_x`, with components
:math:`u^\alpha = \tau^\alpha_{ij}u_{ij}` and :math:`\sigma^\alpha = \tau^\alpha_{ij}
\sigma_{ij}`; :math:`\tau^\alpha_{ij}\tau^\beta_{ij} = 2\delta^{\alpha\beta}`, so
:math:`u_{ij} = \tfrac12\tau^\alpha_{ij}u^\alpha`. Note :math:`\tau^1_{ij} =
-\epsilon_{ij}`: a counter-clockwise rotation by θ has :math:`u^1 = -2\theta`.

7. Moduli normalisation (Methods Eqs. ``Kab``, ``isoform2``, ``Kgeneral``)
---------------------------------------------------------------------------
The 4x4 moduli matrix is :math:`M^{\alpha\beta} = \tfrac14\tau^\alpha_{ij}K_{ijmn}
\tau^\beta_{mn}` (``MODULI_FACTOR = 1/4``), so that :math:`\sigma^\alpha =
2M^{\alpha\beta}u^\beta` (the explicit 2 of Eq. ``Kab``) and the isotropic odd solid has
:math:`M = \begin{pmatrix}B&0&0&0\\A&0&0&0\\0&0&\mu&K^o\\0&0&-K^o&\mu\end{pmatrix}`,
equivalent to Eq. ``Kgeneral``: :math:`K_{ijmn} = B\delta_{ij}\delta_{mn} +
\mu(\delta_{in}\delta_{jm} + \delta_{im}\delta_{jn} - \delta_{ij}\delta_{mn}) + K^o
E_{ijmn} - A\epsilon_{ij}\delta_{mn}`. (The paper's written definition
:math:`K^{\alpha\beta} = (\tau^\beta)^{-1}_{ij}K_{ijmn}\tau^\alpha_{mn}` does not
reproduce its own Eq. ``isoform2``; the definition above does.)

8. Work and drag
----------------
Work done *on* the material per unit area: :math:`dw = \sigma_{ij}\,du_{ij} =
\tfrac12\sigma^\alpha du^\alpha = M^{\alpha\beta}u^\beta du^\alpha`. Continuum
overdamped dynamics :math:`\eta\dot u_j = \partial_i\sigma_{ij}`; with drag γ on each of
the n particles of a cell of area V, :math:`\eta = n\gamma/V` (``eta_from_gamma``).

9. Work over a lattice cycle and the sense of travel
-----------------------------------------------------
A periodic cell driven quasi-statically by deformation gradients :math:`F(s)`
(:math:`\mathbf x\mapsto F\mathbf x`, :math:`F_{ij} = \delta_{ij} + u_{ji}`) around a
closed path receives, per unit *reference* area, the work

.. math:: w = -\frac1{V_0}\oint\sum_b\mathbf f_b\cdot d\mathbf d_b = \oint P_{ij}\,dF_{ij},

:math:`\mathbf f_b` the force on the head of bond :math:`b` (item 2), :math:`\mathbf d_b`
its current vector, :math:`P_{ij} = -\frac1{V_0}\sum_b f_{b,i}d^0_{b,j}`. :math:`w > 0`:
the surroundings do work *on* the lattice (its active bonds absorb it); :math:`w < 0`: the
lattice does work on its surroundings. To linear order this is item 8's
:math:`\oint\sigma_{ij}du_{ij}`. Travelling the same loop the other way flips the sign.
A loop is *counter-clockwise* in the plane :math:`(u^\alpha, u^\beta)` (first component
horizontal) when its signed area :math:`\tfrac12\oint(u^\alpha du^\beta - u^\beta
du^\alpha)` is positive; then :math:`w = A\,\mathcal A_{01} - 2K^o\mathcal A_{23}` to
second order (``oddbands.work.work_cycle``).

10. Inertia: exponents, frequencies and order (``oddbands.inertia``)
--------------------------------------------------------------------
With masses :math:`M = \mathrm{diag}(m_\alpha)` and drags :math:`\Gamma =
\mathrm{diag}(\gamma_\alpha)` (each repeated over x, y), :math:`M\ddot{\mathbf u} +
\Gamma\dot{\mathbf u} = -D\mathbf u`. Bloch modes are :math:`\propto e^{st}` (``s`` the
complex exponent, not the path coordinate), solving

.. math:: (s^2 M + s\Gamma + D(\mathbf q))\,\mathbf v = 0,\qquad
          \omega = i s\ \ (e^{st} = e^{-i\omega t}),

so :math:`\mathrm{Re}\,s > 0` grows, :math:`\mathrm{Re}\,\omega = -\mathrm{Im}\,s` is the
frequency and :math:`-\mathrm{Re}\,s` the decay rate (``omega_from_exponent``). Units:
:math:`[s] = [\omega] = 1/[t]` for :math:`[k] = [F]/[L]`, :math:`[\gamma] = [F][t]/[L]`,
:math:`[m] = [F][t]^2/[L]`. For uniform :math:`m, \gamma`, every eigenvalue λ of D gives
the two roots of :math:`m s^2 + \gamma s + \lambda = 0` (``inertial_exponents``); as
:math:`m\to 0` one tends to :math:`-\lambda/\gamma` (item 4, :math:`\omega \to
-i\lambda/\gamma`) and the other to :math:`-\gamma/m` (the velocity relaxing). Modes are
ordered by ``sort_order(-s)`` (``inertial_sort_order``): as :math:`m\to0` the first
``2n`` are the bands of item 5 in their order, then the fast ones. The continuum
density is :math:`\rho = \sum_\alpha m_\alpha/V` (``rho_from_mass``), as η in item 8.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np

#: Version of this set of conventions; recorded in every result's attrs.
CONVENTIONS_VERSION = "1"

#: Levi-Civita symbol, item 1: ``EPSILON[i, j] = ε_ij`` with ``ε_xy = +1``.
EPSILON = np.array([[0, 1], [-1, 0]])

#: Bloch phase sign, item 3: ``u(R) ∝ exp(BLOCH_SIGN · i q·r(R))``.
BLOCH_SIGN = +1

#: Bloch gauges, item 3; the first is the default.
GAUGES = ("cell", "site")
DEFAULT_GAUGE = GAUGES[0]

#: Relative tolerance for ties in the band sort, item 5.
SORT_RTOL = 1e-10
#: Relative tolerance for "largest component" in the eigenvector phase gauge, item 5.
GAUGE_RTOL = 1e-8

#: Item 7: ``M^{αβ} = MODULI_FACTOR τ^α_ij K_ijmn τ^β_mn``, with ``σ^α = 2 M^{αβ} u^β``.
MODULI_FACTOR = Fraction(1, 4)

#: τ basis of 2x2 matrices, item 6: ``TAU[alpha, i, j] = τ^α_ij``.
TAU = np.array(
    [
        [[1, 0], [0, 1]],
        [[0, -1], [1, 0]],
        [[1, 0], [0, -1]],
        [[0, 1], [1, 0]],
    ]
)


def bond_force(dx, k, ko, rest):
    r"""Nonlinear pair force on the particle at the head of a bond (item 2).

    Parameters
    ----------
    dx : array_like, shape (..., 2)
        Separation :math:`\Delta\mathbf x = \mathbf y - \mathbf x`.
    k, ko : array_like, broadcastable to ``dx[..., 0]``
        Spring constant and odd spring constant.
    rest : array_like, broadcastable to ``dx[..., 0]``
        Rest length :math:`\ell`.

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        :math:`\mathbf F = -(k\,\hat{\Delta\mathbf x} + k^o\,\hat{\Delta\mathbf x}^*)
        (|\Delta\mathbf x| - \ell)` on :math:`\mathbf y`; the tail feels its negative.
    """
    dx = np.asarray(dx, dtype=float)
    r = np.sqrt(dx[..., 0] ** 2 + dx[..., 1] ** 2)
    stretch = (r - rest) / r
    star = dx @ EPSILON.T  # (ε Δx)_i = ε_ij Δx_j
    return -(np.asarray(k)[..., None] * dx + np.asarray(ko)[..., None] * star) * stretch[..., None]


def bond_stiffness(d, k, ko):
    r"""Linearised bond stiffness :math:`K = (k\,1 + k^o\epsilon)\,\mathbf d\mathbf d^T/d^2`.

    Generic over number types: works for sympy expressions (exact) and for numpy arrays
    (then ``d`` has shape (..., 2) and the result (..., 2, 2)).

    Parameters
    ----------
    d : sequence of two numbers or array_like, shape (..., 2)
        Rest bond vector (its length drops out).
    k, ko : number, sympy expression or array_like
        Spring constants.

    Returns
    -------
    list of lists (sympy input) or numpy.ndarray, shape (..., 2, 2)
        ``K[i][j]``: the force on the head is ``-K @ (u_head - u_tail)`` (item 2).
    """
    array = isinstance(d, np.ndarray)
    dx, dy = (d[..., 0], d[..., 1]) if array else (d[0], d[1])
    dd = dx * dx + dy * dy
    # rows of (k 1 + ko ε) d:  (k dx + ko dy, k dy - ko dx), by item 1
    rx = (k * dx + ko * dy) / dd
    ry = (k * dy - ko * dx) / dd
    rows = [[rx * dx, rx * dy], [ry * dx, ry * dy]]
    if array:
        return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)
    return rows


def bloch_phase(q, r):
    r"""Bloch factor :math:`e^{\,\mathrm{BLOCH\_SIGN}\, i\,\mathbf q\cdot\mathbf r}` (item 3).

    ``q`` and ``r`` are array_like with a trailing axis of length 2 (Cartesian).
    """
    q = np.asarray(q, dtype=float)
    r = np.asarray(r, dtype=float)
    return np.exp(BLOCH_SIGN * 1j * (q[..., 0] * r[..., 0] + q[..., 1] * r[..., 1]))


def eta_from_gamma(gamma, n_sites, area):
    """Continuum drag η = n γ / V for n particles of drag γ per cell of area V (item 8)."""
    return n_sites * gamma / area


def omega_from_eigenvalue(lam, gamma=1.0):
    r"""Complex frequency :math:`\omega = -i\lambda/\gamma` of a mode of eigenvalue λ (item 4)."""
    return -1j * np.asarray(lam) / gamma


def omega_into(lam, gamma, out=None):
    r"""ω = -iλ/γ (item 4), as :func:`omega_from_eigenvalue`, written part by part, by a multiply with 1/γ:
    :math:`(\mathrm{Im}\,\lambda/\gamma, -\mathrm{Re}\,\lambda/\gamma)`, no full-size temporaries."""
    gi = 1.0 / float(gamma)
    out = np.empty_like(lam) if out is None else out
    np.multiply(lam.imag, gi, out=out.real)
    np.multiply(lam.real, -gi, out=out.imag)
    return out


def omega_scalar(z, gi):
    """ω = -iλ/γ (item 4) of one complex ``z`` = λ with ``gi`` = 1/γ: the multiplies of
    :func:`omega_into` (the same bits), plain arithmetic so that compiled kernels call it."""
    return complex(z.imag * gi, z.real * -gi)


def sort_order(lam):
    """Indices that put eigenvalues in the band order of item 5.

    Parameters
    ----------
    lam : numpy.ndarray, shape (..., n), complex
        Eigenvalues, last axis the band axis.

    Returns
    -------
    numpy.ndarray of int, shape (..., n)
        ``np.take_along_axis(lam, order, -1)`` is sorted by ascending Re λ; two real
        parts within ``SORT_RTOL`` of the larger modulus of the pair count as tied and are
        ordered by ascending Im λ (so a conjugate pair whose real parts differ by
        round-off sorts by Im λ, not by noise).
    """
    lam = np.asarray(lam)
    order = np.argsort(lam.real, axis=-1, kind="stable")
    s = np.take_along_axis(lam, order, axis=-1)
    n = lam.shape[-1]
    for _ in range(n):  # odd-even transposition: n passes sort any tie group
        changed = False
        for j in range(n - 1):
            swap = band_swap(s[..., j], s[..., j + 1])
            a, b = s[..., j], s[..., j + 1]
            if np.any(swap):
                changed = True
                s[..., j], s[..., j + 1] = np.where(swap, b, a), np.where(swap, a, b)
                oj, ok = order[..., j].copy(), order[..., j + 1].copy()
                order[..., j], order[..., j + 1] = np.where(swap, ok, oj), np.where(swap, oj, ok)
        if not changed:
            break
    return order


def band_swap(a, b):
    """Whether ``b``, right of its neighbour ``a`` after the sort by Re λ, goes first (item 5):
    real parts tied within ``SORT_RTOL`` of the larger modulus, and Im a > Im b. Elementwise
    on arrays, and plain arithmetic on scalars, so that compiled kernels call the same rule."""
    return (abs(a.real - b.real) <= SORT_RTOL * np.maximum(abs(a), abs(b))) & (a.imag > b.imag)


def sort_row(lam, order):
    """:func:`sort_order` of one row of eigenvalues ``lam`` (n,), written into ``order`` (n,)
    int, by scalar steps (compiled kernels call it per point): the same stable sort by
    Re λ (insertion) and the same odd-even passes of :func:`band_swap`."""
    n = lam.shape[0]
    for j in range(n):
        order[j] = j
    for j in range(1, n):
        o = order[j]
        k = j
        while k > 0 and lam[order[k - 1]].real > lam[o].real:
            order[k] = order[k - 1]
            k -= 1
        order[k] = o
    for _ in range(n):
        changed = False
        for j in range(n - 1):
            a, b = lam[order[j]], lam[order[j + 1]]
            if a.imag > b.imag and band_swap(a, b):  # the cheap half of the rule first
                order[j], order[j + 1] = order[j + 1], order[j]
                changed = True
        if not changed:
            break


def fix_gauge(vectors):
    """Normalise right eigenvectors and fix their phase (item 5).

    Parameters
    ----------
    vectors : numpy.ndarray, shape (..., m, n), complex
        Columns are eigenvectors.

    Returns
    -------
    numpy.ndarray, shape (..., m, n)
        Unit-norm columns whose first component within ``GAUGE_RTOL`` of the largest
        modulus is real and positive.
    """
    v = np.asarray(vectors, dtype=complex)
    v = v / np.linalg.norm(v, axis=-2, keepdims=True)
    mag = np.abs(v)
    big = mag >= (1 - GAUGE_RTOL) * mag.max(axis=-2, keepdims=True)
    first = np.argmax(big, axis=-2)[..., None, :]
    pivot = np.take_along_axis(v, first, axis=-2)
    return v * (np.abs(pivot) / pivot)


def omega_from_exponent(s):
    r"""Complex frequency :math:`\omega = i s` of a mode :math:`e^{st} = e^{-i\omega t}` (item 10)."""
    return 1j * np.asarray(s)


def rho_from_mass(mass, n_sites, area):
    """Continuum mass density ρ = n m / V for n particles of mass m per cell of area V (item 10)."""
    return n_sites * mass / area


def inertial_exponents(lam, mass, gamma):
    r"""The two roots of :math:`m s^2 + \gamma s + \lambda = 0` for each λ (item 10).

    Computed without cancellation: with :math:`r = \sqrt{\gamma^2 - 4m\lambda}` on the
    branch :math:`\mathrm{Re}\,r \ge 0`, :math:`s_{\rm slow} = -2\lambda/(\gamma + r)`
    (:math:`\to -\lambda/\gamma` as :math:`m \to 0`) and :math:`s_{\rm fast} =
    -(\gamma + r)/(2m)`.

    Parameters
    ----------
    lam : array_like, complex, shape (...)
    mass : float > 0
    gamma : float >= 0

    Returns
    -------
    numpy.ndarray, complex, shape (..., 2)
        ``[..., 0]`` the slow root, ``[..., 1]`` the fast one.
    """
    lam = np.asarray(lam, dtype=complex)
    r = np.sqrt(gamma**2 - 4 * mass * lam)  # principal branch: Re r >= 0
    big = gamma + r  # |gamma + r| >= |gamma - r| as gamma >= 0, Re r >= 0
    slow = np.divide(-2 * lam, big, out=np.zeros_like(big), where=big != 0)
    return np.stack([slow, -big / (2 * mass)], axis=-1)


def inertial_sort_order(s):
    """Indices putting inertial exponents (..., 2m) in the order of item 10: ``sort_order(-s)``."""
    return sort_order(-np.asarray(s))
