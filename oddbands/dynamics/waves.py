r"""Plane waves on periodic samples: the initial condition of one mode, and its measured frequency.

A mode :math:`\propto e^{-\lambda t/\gamma}` of D(q) has :math:`\omega = -i\lambda/\gamma`
(``conventions.omega_from_eigenvalue``); a scheme gives it :math:`\omega_h = i\ln G(z)/h`
(:func:`oddbands.dynamics.schemes.discrete_frequency`). :func:`plane_wave_frequency` runs
the stepper on one mode and measures which of the two it follows (Supplementary Movie 2).
"""
from __future__ import annotations

import json

import numpy as np
import xarray as xr

from .. import conventions
from ..forces import scalar_parameters
from ..geometry import SampleError, finite_sample, wavevector
from ..spectra import spectrum
from ._common import attrs, coords, positive, steps
from .schemes import METHODS, amplification_factor, check_method, discrete_frequency
from .stepper import run

__all__ = ["plane_wave", "plane_wave_frequency"]


def _semi_major(v):
    r"""Largest semi-axis of the ellipses :math:`\mathrm{Re}(\mathbf v_s e^{i\phi})`, per site: (..., n_sites)."""
    v = np.asarray(v).reshape(-1, 2)
    return np.sqrt(0.5 * (np.sum(np.abs(v) ** 2, axis=-1) + np.abs(np.sum(v * v, axis=-1))))



def plane_wave(sample, q_index, band, amplitude, *, gamma=1.0, **params) -> xr.Dataset:
    r"""A real plane-wave initial condition carrying one mode of D(q), and its projector.

    The displacement is :math:`\mathbf u_p = \mathrm{Re}[c\,\mathbf v_{s(p)}e^{i\mathbf q
    \cdot\mathbf R_p}]`, with :math:`\mathbf v` the unit-norm right eigenvector of band
    ``band`` of :math:`D(\mathbf q)` (cell gauge, ``conventions`` item 5) and :math:`c>0`
    fixed by ``amplitude``: **the largest semi-axis of the polarisation ellipses**
    :math:`\mathrm{Re}[c\,\mathbf v_s e^{i\phi}]` over the basis sites, i.e. the largest
    displacement any particle reaches during one period of the linear wave, in the
    lattice's length unit (the lattice spacing for :func:`~oddbands.triangular`).

    The mode amplitude of any state is :math:`a = \sum_p \tfrac{2}{N_c}\,\mathbf
    w_{s(p)}^\dagger\mathbf u_p e^{-i\mathbf q\cdot\mathbf R_p}` with the *left*
    eigenvector :math:`\mathbf w` (:math:`\mathbf w^\dagger\mathbf v = 1`; D is not
    normal, so the right one would mix in the other bands); :math:`a(0) = c`.

    Raises
    ------
    SampleError
        The sample is not periodic, ``q_index`` is not a pair of integers, or
        :math:`2\mathbf q` is a reciprocal lattice vector (then :math:`-\mathbf q \equiv
        \mathbf q` and a real field cannot carry one complex mode alone).

    Returns
    -------
    xarray.Dataset
        ``u`` (site, xy) real, ``projector`` (site, xy) complex; scalars ``eigenvalue``,
        ``omega``, ``qx``, ``qy``, ``c``.
    """
    q = wavevector(sample, q_index)
    lat = sample.lattice
    amplitude = positive(amplitude, "amplitude")
    if isinstance(band, bool) or not isinstance(band, (int, np.integer)) or not 0 <= band < lat.dim:
        raise SampleError(f"band must be an integer in [0, {lat.dim}), got {band!r}")
    kappa = lat.float_vectors() @ q / np.pi  # 2 q·a_j / 2π
    if np.allclose(kappa, np.round(kappa), atol=1e-9):
        raise SampleError(f"q_index {tuple(q_index)} gives 2q in the reciprocal lattice (q ≡ -q): "
                          "a real displacement cannot carry a single complex mode there")
    values = scalar_parameters(sample, params)
    ds = spectrum(lat, q[None, :], vectors=True, gauge="cell", gamma=gamma, **values)
    lam = complex(ds.eigenvalue.values[0, band])
    v = ds.right.values[0, :, band]
    w = ds.left.values[0, :, band]
    c = amplitude / float(_semi_major(v).max())
    R = sample.cell_index @ lat.float_vectors()
    phase = conventions.bloch_phase(q, R)
    u = (c * v.reshape(-1, 2)[sample.basis] * phase[:, None]).real
    proj = (2.0 / sample.n_cells) * np.conj(w.reshape(-1, 2))[sample.basis] * np.conj(phase)[:, None]
    cs = coords(sample)
    out = xr.Dataset(
        {"u": (("site", "xy"), u, {"long_name": "initial displacement Re[c v e^{iq·R}]"}),
         "projector": (("site", "xy"), proj, {"long_name": "mode amplitude a = sum projector * u"}),
         "eigenvalue": ((), lam), "omega": ((), complex(conventions.omega_from_eigenvalue(lam, gamma))),
         "c": ((), c)},
        coords={**cs, "qx": float(q[0]), "qy": float(q[1]), "band": int(band),
                "m1": int(q_index[0]), "m2": int(q_index[1])},
        attrs=attrs(sample, values, gamma=gamma, amplitude=amplitude,
                     amplitude_definition="largest semi-axis of the polarisation ellipses of the linear mode"),
    )
    return out



def _fit_frequency(t, a):
    r"""ω from :math:`\ln a(t) = \ln a_0 - i\omega t` by least squares (unwrapped phase, log modulus)."""
    if np.any(a == 0) or not np.all(np.isfinite(a)):
        raise RuntimeError("mode amplitude vanished or became non-finite; no frequency to measure")
    phase = np.unwrap(np.angle(a))
    slope_phase = np.polyfit(t, phase, 1)[0]
    slope_log = np.polyfit(t, np.log(np.abs(a)), 1)[0]
    return complex(-slope_phase, slope_log)



def plane_wave_frequency(lattice, cells, q_index, band, dt, t_final, amplitude, law="linear", *,
                         method="rk2", gamma=1.0, cell="primitive", progress="auto", **params) -> xr.Dataset:
    r"""Measure the complex frequency of a plane wave on a periodic sample and predict it twice.

    A :func:`plane_wave` of band ``band`` at :math:`\mathbf q = m_1\mathbf B_1 + m_2\mathbf
    B_2` (``q_index``) is evolved by :func:`run`; after every step its mode amplitude
    :math:`a(t)` is read with the left eigenvector, and ω is the least-squares slope of
    :math:`\ln a = \ln a_0 - i\omega t` (:math:`\mathrm{Re}\,\omega` from the unwrapped
    phase, :math:`\mathrm{Im}\,\omega` from :math:`\ln|a|`). Predictions:

    * ``predicted_continuous``: :math:`\omega = -i\lambda/\gamma`, λ from :func:`oddbands.spectrum`;
    * ``predicted_rk2`` / ``predicted_rk4``: :math:`\omega_h = i\ln G(\lambda h/\gamma)/h`,
      what the scheme does to that mode exactly (:func:`discrete_frequency`).

    For the linear law the measured value equals the prediction of the scheme used to
    round-off; the nonlinear law shifts it by :math:`O(\text{amplitude}^2)`.

    Supplementary Movie 2 is ``plane_wave_frequency(triangular(), (30, 30), (0, -1), 1,
    0.005, 100, 0.2, "nonlinear", k=0, ko=1)``: a 30 x 30 torus of primitive cells
    (:math:`\mathbf q = -\mathbf b_2/30`, along :math:`-\hat y`, the longest wave the
    box allows in that direction; band 1 has :math:`\mathrm{Re}\,\omega > 0`, so its
    phase moves along :math:`-\hat y`). "Amplitude 0.2" is read as in :func:`plane_wave`:
    the largest displacement of any particle, 0.2 lattice spacings (here the x
    semi-axis; the ellipse is 0.2 x 0.115). With k = 0, D = k^o ε A(q) has eigenvalues
    :math:`\pm i k^o\sqrt{\det A}`: the linear wave neither grows nor decays, and RK2
    multiplies it by :math:`|G_2| = (1 + \theta^4/4)^{1/2} > 1` per step.

    Parameters
    ----------
    lattice : Lattice
    cells : pair of int
    q_index : pair of int
    band : int
        Band index in the order of ``conventions`` item 5.
    dt, t_final : float
    amplitude : float
        See :func:`plane_wave`.
    law : {"linear", "nonlinear"}
    method : {"rk2", "rk4"}
    gamma : float
    cell : {"primitive", "rectangular"}
    **params : float

    Returns
    -------
    xarray.Dataset
        Complex scalars ``measured``, ``predicted_continuous``, ``predicted_rk2``,
        ``predicted_rk4``, ``error_continuous`` (measured − continuous), ``error_discrete``
        (measured − the prediction of ``method``), real ``relative_error_continuous``;
        the time series ``mode`` (obs_time); coords ``qx``, ``qy``, ``band``; attrs.

    Examples
    --------
    >>> import oddbands as ob
    >>> from oddbands.dynamics import plane_wave_frequency
    >>> r = plane_wave_frequency(ob.triangular(), (6, 6), (0, -1), 1, 0.05, 5.0, 0.1, k=0.0, ko=1.0)
    >>> bool(abs(complex(r.error_discrete)) < 1e-12), bool(complex(r.measured).real > 0)
    (True, True)
    """
    check_method(method)
    sample = finite_sample(lattice, cells, periodic=True, cell=cell)
    pw = plane_wave(sample, q_index, band, amplitude, gamma=gamma, **params)
    lam = complex(pw.eigenvalue)
    dt, n_steps = steps(dt, t_final, None)
    omega = complex(pw.omega)
    if abs(omega.real) * dt >= np.pi / 2:
        raise ValueError(f"|Re ω| dt = {abs(omega.real) * dt:.3g}: the phase per step is too large to unwrap")
    res = run(sample, pw.u.values, dt=dt, n_steps=n_steps, law=law, method=method, gamma=gamma,
              record_every=n_steps, observe={"mode": pw.projector.values}, progress=progress, **params)
    a = res["mode"].values
    t = res.obs_time.values
    measured = _fit_frequency(t, a)
    pred = {m_: complex(discrete_frequency(lam, dt, m_, gamma)) for m_ in METHODS}
    err_c = measured - omega
    err_d = measured - pred[method]
    data = {
        "measured": ((), measured, {"long_name": "measured ω (fit of ln a = ln a0 - iωt)"}),
        "predicted_continuous": ((), omega, {"long_name": "ω = -iλ/γ from the spectrum"}),
        "predicted_rk2": ((), pred["rk2"], {"long_name": "ω_h = i ln(1 - z + z²/2)/dt, z = λ dt/γ"}),
        "predicted_rk4": ((), pred["rk4"], {"long_name": "ω_h = i ln G4(z)/dt"}),
        "error_continuous": ((), err_c),
        "error_discrete": ((), err_d, {"long_name": f"measured - predicted_{method}"}),
        "relative_error_continuous": ((), abs(err_c) / abs(omega) if omega != 0 else abs(err_c)),
        "rk2_growth_per_step": ((), float(abs(amplification_factor(lam * dt / gamma, "rk2")))),
        "eigenvalue": ((), lam),
        "mode": ("obs_time", a, {"long_name": "mode amplitude a(t) (left-eigenvector projection)"}),
    }
    labels = dict(res.attrs)
    labels.update(amplitude=float(amplitude), amplitude_definition=pw.attrs["amplitude_definition"],
                 t_final=n_steps * dt, q_index=json.dumps([int(x) for x in q_index]))
    return xr.Dataset(data, coords={"obs_time": t, "qx": float(pw.qx), "qy": float(pw.qy), "band": int(band)},
                      attrs=labels)
