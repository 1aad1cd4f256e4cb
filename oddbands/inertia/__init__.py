r"""Inertial spectra of odd lattices: underdamped waves, their stability and their EPs.

With masses and drags on the sites (``conventions`` item 10),
:math:`M\ddot{\mathbf u} + \Gamma\dot{\mathbf u} = -D\mathbf u`, a Bloch mode
:math:`\mathbf v e^{st}` solves the quadratic eigenproblem

.. math:: P(s)\,\mathbf v \equiv (s^2 M + s\Gamma + D(\mathbf q))\,\mathbf v = 0,

:math:`2m` exponents per wavevector for a :math:`m\times m` matrix D (``m = 2 n_sites``).

Two solvers, each tested against the other:

* **general** (any masses and drags): the scaled first companion form
  :math:`\hat L = \begin{pmatrix}0 & 1\\ -M^{-1}D/\sigma^2 & -M^{-1}\Gamma/\sigma\end{pmatrix}`,
  :math:`s = \sigma\hat s`, with :math:`\sigma = \|M^{-1}D\|_F^{1/2}` (so both blocks are
  O(1): Fan, Lin and Van Dooren's scaling), solved in batch by ``numpy.linalg.eig``. The
  eigenvectors are :math:`(\mathbf v, \hat s\mathbf v)`; the left ones, biorthonormal to
  them, give :math:`\mathbf w = M^{-1}\hat{\mathbf y}_2` with
  :math:`\mathbf w^\dagger P(s) = 0`.
* **fast** (uniform m and γ): each eigenvalue λ of D (from :func:`oddbands.spectrum`, with
  its accurate acoustic branches near Γ) gives :math:`m s^2 + \gamma s + \lambda = 0`
  (``conventions.inertial_exponents``), with the same right vector and
  :math:`\mathbf w = \mathbf w_D/\overline{(2ms + \gamma)}`.

Left vectors are normalised by :math:`\mathbf w^\dagger P'(s)\mathbf v = \mathbf
w^\dagger(2sM + \Gamma)\mathbf v = 1`, which is the biorthonormality of the companion
pencil; then the first-order change of s is :math:`\delta s = -\mathbf w^\dagger\,\delta P\,
\mathbf v`.

**Error bound** (``error_bound``), first order, per exponent: general path
:math:`\sigma\,p\,\epsilon\,\|\hat L\|_F\,\kappa(\hat s)` with the Wilkinson condition
number :math:`\kappa = \|\hat{\mathbf x}\|\|\hat{\mathbf y}\|/|\hat{\mathbf y}^\dagger
\hat{\mathbf x}|` of the scaled companion matrix and :math:`p = 2m` its dimension (LAPACK
Users' Guide §4.8 gives ``EPSMCH*ABNRM/RCONDE`` without the factor p, the modest
polynomial of the QR algorithm's backward error; without it the bound was exceeded by
2x against a 60-digit reference); fast path :math:`m\,\epsilon\|D\|_F\,\kappa_D(\lambda)/
|2ms + \gamma| + 4\epsilon|s|` (the error of λ through :math:`ds/d\lambda = -1/(2ms+\gamma)`,
plus the rounding of the root formula). Both diverge at an exceptional point, where first
order fails (the true error there is :math:`\sim\sqrt{\epsilon}`).

**Stability** (uniform m > 0, γ >= 0; derived in :func:`stability_condition` by
Routh–Hurwitz on the real quartic :math:`p\bar p`): both roots of
:math:`m s^2 + \gamma s + a + ib` have :math:`\mathrm{Re}\,s < 0` iff

.. math:: \gamma^2 a > m\,b^2

(which implies a > 0). So any mode with :math:`b \neq 0` (a wave of the overdamped
problem) grows once :math:`m > m_c = \gamma^2 a/b^2`: inertia destabilises odd waves.

**Mode kinds** (``MODE_KINDS``): overdamped (real s <= 0), underdamped (Im s != 0,
Re s <= 0), growing (Re s > 0). **Exceptional points** of the quadratic problem (two s
coalesce): for uniform m, γ they are :math:`\gamma^2 = 4m\lambda` with λ real, and the EPs
of D itself (each then a double root twice); :func:`inertial_exceptional_points` locates
them in any one parameter on the companion matrix with the machinery of
:mod:`oddbands.exceptional` (a sign change of a real pair indicator refined by Brent,
kept where the pair coalesces within its error bound, judged diabolic or exceptional as
every EP of the package, and measured by :func:`oddbands.exceptional.ep_signatures`).

Modules, one job each: :mod:`.companion` (masses, drags, the two solvers),
:mod:`.modes` (:func:`inertial_spectrum`, :func:`inertial_bands`), :mod:`.stability`
(Routh–Hurwitz and :func:`inertial_stability`), :mod:`.points` (point kinds and EPs),
:mod:`.tools` (the overdamped EP tools with ``mass=``), :mod:`.phases` (the phase
diagram).
"""
from __future__ import annotations

from .companion import (_EPS, MODE_KINDS, MODE_RTOL, _diagonals, _flat_points, _kinds, _normalise_left,
                        _site_values, _solve_general, _solve_uniform, companion_matrix)
from .modes import inertial_bands, inertial_spectrum
from .phases import PHASES, inertial_phase_diagram
from .points import PAIR_RTOL, POINT_KINDS, _ep_indicator, inertial_classify, inertial_exceptional_points
from .stability import (RESOLVED_RTOL, _resolved, critical_mass, growth_rate_closed_form, inertial_stability,
                        stability_condition, stable_closed_form)
from .tools import _exponents, _wave_indicator, inertial_critical_ratio, inertial_ep_charge, inertial_ep_contour, \
    needs_mass

__all__ = [
    "MODE_KINDS", "inertial_spectrum", "inertial_bands", "inertial_stability", "stability_condition",
    "stable_closed_form", "growth_rate_closed_form", "critical_mass", "companion_matrix",
    "inertial_classify", "inertial_exceptional_points", "inertial_phase_diagram", "PHASES",
    "inertial_critical_ratio", "inertial_ep_contour", "inertial_ep_charge",
]
