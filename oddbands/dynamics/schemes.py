r"""Integration schemes of the steppers and their exact action on a linear mode.

For :math:`\dot y = g(y)` with step :math:`h`:

* ``"rk2"``, the explicit midpoint rule exactly as printed in Methods "Numerics":
  :math:`y_{1/2} = y + \tfrac h2 g(y)`, :math:`y' = y + h\,g(y_{1/2})`. On a linear mode
  :math:`\dot y = -(\lambda/\gamma) y` one step multiplies by :math:`G_2(z) = 1 - z +
  z^2/2`, :math:`z = \lambda h/\gamma`. For a purely oscillating mode (:math:`z = i\theta`)
  :math:`|G_2|^2 = 1 + \theta^4/4 > 1`: RK2 slowly *amplifies* an undamped wave.
* ``"rk4"``, the classical fourth-order scheme, :math:`G_4(z) = \sum_{j\le4}(-z)^j/j!`.
* ``"dopri5"``, the Dormand–Prince 5(4) embedded pair (:data:`DOPRI5_TABLEAU`), and
  ``"dop853"``, Hairer's 8(5,3) pair (the coefficients of ``scipy.integrate.DOP853``),
  both compiled in :mod:`oddbands.dynamics.adaptive` (:func:`tableau`).

A mode :math:`\propto e^{-\lambda t/\gamma}` has :math:`\omega = -i\lambda/\gamma`
(``conventions.omega_from_eigenvalue``); after :math:`n` RK steps it has been multiplied
by :math:`G^n = e^{-i\omega_h nh}`, so the scheme's own frequency is
:math:`\omega_h = i\ln G(z)/h` (:func:`discrete_frequency`).
"""
from __future__ import annotations

import numpy as np

__all__ = ["METHODS", "ORDER", "ADAPTIVE", "PAIRS", "DOPRI5_TABLEAU", "check_method", "amplification_factor",
           "discrete_frequency", "STEPS", "tableau"]

#: Fixed-step integrators of :func:`run`.
METHODS = ("rk2", "rk4")
#: order of each fixed-step scheme: its one-step factor is the Taylor polynomial of e^{-z} to this degree
ORDER = {"rk2": 2, "rk4": 4}

#: Tolerance-driven integrators of :func:`run` (with ``rtol``): the embedded pairs (any law)
#: the Krylov exponential (the linear law only, :mod:`oddbands.dynamics.krylov`) and ETDRK4 over
#: Bloch blocks (periodic overdamped samples, :mod:`oddbands.dynamics.exponential`).
ADAPTIVE = ("dop853", "dopri5", "krylov", "etdrk4", "etdab5")
#: the embedded Runge–Kutta pairs among them
PAIRS = ("dop853", "dopri5")


#: Dormand & Prince (1980), RK5(4)7M: nodes c, matrix a, weights b (5th order) and
#: e = b - b* (b* the embedded 4th order weights).
DOPRI5_TABLEAU = {
    "c": (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0),
    "a": ((), (1 / 5,), (3 / 40, 9 / 40), (44 / 45, -56 / 15, 32 / 9),
          (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
          (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
          (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)),
    "b": (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0),
    "e": (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40),
}



def check_method(method):
    """A ValueError naming the choices unless ``method`` is a fixed-step scheme of ``METHODS``."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of {METHODS}")


def amplification_factor(z, method="rk2"):
    r"""One-step factor :math:`G(z)` of a scheme on :math:`\dot y = -(\lambda/\gamma)y`, :math:`z = \lambda h/\gamma`.

    ``"rk2"``: :math:`1 - z + z^2/2`; ``"rk4"``: :math:`1 - z + z^2/2 - z^3/6 + z^4/24`.
    """
    check_method(method)
    z = np.asarray(z, dtype=complex)
    order = ORDER[method]
    out = np.zeros_like(z)
    term = np.ones_like(z)
    for j in range(order + 1):
        out = out + term
        term = term * (-z) / (j + 1)
    return out


def discrete_frequency(lam, dt, method="rk2", gamma=1.0):
    r"""Frequency :math:`\omega_h = i\ln G(\lambda h/\gamma)/h` that a scheme gives a mode of eigenvalue λ.

    Principal logarithm: valid while :math:`|\mathrm{Re}\,\omega_h h| < \pi`.
    """
    G = amplification_factor(np.asarray(lam) * dt / gamma, method)
    return 1j * np.log(G) / dt


def _rk2(rhs, y, dt):
    # Methods "Numerics": x(t + dt/2) = x + dt/2 F(x); x(t + dt) = x + dt F(x(t + dt/2))
    return y + dt * rhs(y + (0.5 * dt) * rhs(y))


def _rk4(rhs, y, dt):
    k1 = rhs(y)
    k2 = rhs(y + (0.5 * dt) * k1)
    k3 = rhs(y + (0.5 * dt) * k2)
    k4 = rhs(y + dt * k3)
    return y + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)



#: one step of each fixed-step scheme, ``step(g, y, h) -> y'``
_STEPS = {"rk2": _rk2, "rk4": _rk4}

STEPS = _STEPS


def tableau(method):
    """Arrays of an embedded explicit pair for the compiled integrator.

    Returns
    -------
    dict
        ``A`` (s, s), ``b`` (s,), ``c`` (s,): the stages; ``e5``, ``e3`` (s + 1,): error
        weights on the s stages and the first-same-as-last stage f(y_new) (``e3`` zero
        for a single estimator, else Hairer's combined DOP853 estimate);
        ``order``: the order of the error estimate (the step scales as err^(-1/(order+1))).
    """
    if method == "dopri5":
        T = DOPRI5_TABLEAU
        A = np.zeros((6, 6))
        for i, row in enumerate(T["a"][:6]):
            A[i, :len(row)] = row
        return {"A": A, "b": np.array(T["b"][:6]), "c": np.array(T["c"][:6]), "e5": np.array(T["e"]),
                "e3": np.zeros(7), "order": 4}
    if method == "dop853":
        # Hairer's coefficients as scipy ships them (E. Hairer, S. P. Nørsett, G. Wanner,
        # Solving ODEs I, II.10; dop853.f): 12 stages, 8th order, errors of 5th and 3rd
        from scipy.integrate._ivp import dop853_coefficients as d

        s = d.N_STAGES
        return {"A": np.ascontiguousarray(d.A[:s, :s]), "b": np.array(d.B), "c": np.array(d.C[:s]),
                "e5": np.array(d.E5), "e3": np.array(d.E3), "order": 7}
    raise ValueError(f"unknown embedded pair {method!r}; choose one of {PAIRS}")
