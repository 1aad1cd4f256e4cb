r"""The exact reference: linear-law evolution of a periodic sample, Bloch block by Bloch block.

Every Bloch block :math:`\mathbf u(\mathbf q)` evolves as :math:`V e^{-\Lambda t/\gamma}W^\dagger`
with the right and biorthonormal left eigenvectors of :func:`oddbands.spectrum` (or, with
``method``, as :math:`V G(\Lambda h/\gamma)^n W^\dagger`: the exact propagator of the
discrete scheme, :mod:`oddbands.dynamics.schemes`). It is the reference the steppers are
tested against.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import xarray as xr

from .. import conventions
from ..geometry import SampleError, allowed_wavevectors, check_displacement
from ..numeric import numeric_dynamical_matrix
from ..spectra import spectrum
from ._common import attrs, coords, positive, setup
from .schemes import ORDER, amplification_factor, check_method

__all__ = ["propagate_exact", "EIG_RTOL"]

#: Relative reconstruction error of :math:`V\Lambda W^\dagger` above which
#: :func:`propagate_exact` uses a matrix exponential for that Bloch block instead.
EIG_RTOL = 1e-9


def _phases(sample, q):
    r"""(Nq, n_cells) complex :math:`e^{-i\mathbf q\cdot\mathbf R_c}` (cell gauge), cell-major order."""
    ns = sample.lattice.n_sites
    R = sample.cell_index[::ns] @ sample.lattice.float_vectors()
    return np.conj(conventions.bloch_phase(q[:, None, :], R[None, :, :]))


def _block_propagator(A, t, dt, method):
    """exp(A t) or the n-th power of the scheme's one-step matrix polynomial in h A."""
    if method is None:
        return sla.expm(A * t)
    n = int(round(t / dt))
    hA = A * dt
    G = np.eye(len(A), dtype=complex)
    term = np.eye(len(A), dtype=complex)
    for j in range(ORDER[method]):
        term = term @ hA / (j + 1)
        G = G + term
    return np.linalg.matrix_power(G, n)


def _check_times(times, method, dt):
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if times.ndim != 1 or not np.all(np.isfinite(times)) or np.any(times < 0):
        raise ValueError("times must be a 1-D array of finite non-negative numbers")
    if method is not None:
        check_method(method)
        dt = positive(dt, "dt")
        n = np.round(times / dt)
        if np.any(np.abs(n * dt - times) > 1e-9 * np.maximum(times, dt)):
            raise ValueError("with a method, times must be whole numbers of steps dt")
    return times, dt


def propagate_exact(sample, u0, times, *, gamma=1.0, mass=None, v0=None, method=None,
                    dt=None, **params) -> xr.Dataset:
    r"""Exact linear-law evolution of a periodic sample, Bloch block by Bloch block.

    Overdamped: :math:`\mathbf u(\mathbf q, t) = V e^{-\Lambda t/\gamma} W^\dagger
    \mathbf u(\mathbf q, 0)` with the eigenvalues Λ, right V and biorthonormal left W
    eigenvectors of :func:`oddbands.spectrum` (cell gauge) at each wavevector the box
    allows, :math:`\mathbf u(\mathbf q) = \sum_{\mathbf R}\mathbf u(\mathbf R)e^{-i\mathbf q
    \cdot\mathbf R}`. Where :math:`V\Lambda W^\dagger` reproduces D(q) worse than
    ``EIG_RTOL``, or :math:`W^\dagger V \neq 1` (near an exceptional point, or a degenerate
    eigenbasis), that block uses ``scipy.linalg.expm`` instead.
    With ``method`` (``"rk2"``/``"rk4"``) and ``dt``, :math:`e^{-\lambda t/\gamma}` is
    replaced by :math:`G(\lambda h/\gamma)^{t/h}`: the exact result of the discrete scheme.
    With ``mass``, each block is :math:`\exp` of :math:`\begin{pmatrix}0&1\\-D/m&-\gamma/m
    \end{pmatrix}` (or its scheme polynomial).

    Parameters
    ----------
    sample : Sample
        Fully periodic.
    u0 : array_like, shape (N, 2)
    times : array_like, shape (T,)
        Non-negative; multiples of ``dt`` when ``method`` is given.

    Returns
    -------
    xarray.Dataset
        Like :func:`run`: ``u`` (time, site, xy) (and ``v`` with mass); attr
        ``expm_blocks`` counts the blocks that needed the matrix exponential.
    """
    if not sample.fully_periodic:
        raise SampleError("the exact propagator needs a fully periodic sample")
    st = setup(sample, params, gamma=gamma, mass=mass)
    u0 = check_displacement(sample, u0, "u0")
    times, dt = _check_times(times, method, dt)
    m = sample.lattice.dim
    _, q = allowed_wavevectors(sample)
    Phi = _phases(sample, q)  # (Nq, Nc)
    Nc = Phi.shape[1]
    uhat = Phi @ u0.reshape(Nc, m)  # (Nq, m)
    Dq = numeric_dynamical_matrix(sample.lattice)(q, **st.values)
    if mass is None:
        out_u, expm_blocks = _overdamped(st, q, Dq, uhat, times, dt, method)
        out_v = None
    else:
        v0 = np.zeros_like(u0) if v0 is None else check_displacement(sample, v0, "v0")
        out_u, out_v = _inertial(st, Dq, uhat, Phi @ v0.reshape(Nc, m), times, dt, method)
        expm_blocks = len(q)
    back = [None if o is None else np.einsum("kc,tki->tci", Phi.conj(), o) / Nc for o in (out_u, out_v)]
    return _result(st, times, *back, expm_blocks=expm_blocks, method=method, dt=dt)


def _overdamped(st, q, Dq, uhat, times, dt, method):
    """(T, Nq, m) Bloch components at ``times`` from the eigen-decomposition, expm where it is poor."""
    m = Dq.shape[-1]
    ds = spectrum(st.sample.lattice, q, vectors=True, gauge="cell", **st.values)
    lam, V, W = ds.eigenvalue.values, ds.right.values, ds.left.values
    recon = np.einsum("kij,kj,klj->kil", V, lam, W.conj())
    scale = np.maximum(np.abs(Dq).max(axis=(1, 2)), 1e-300)
    bad = np.abs(recon - Dq).max(axis=(1, 2)) > EIG_RTOL * scale
    # and where W^H V = 1 fails (a defective or degenerate eigenbasis; e.g. the two
    # translations at Γ when the eigensolver returns them parallel)
    bior = np.einsum("kji,kjl->kil", W.conj(), V) - np.eye(m)
    bad |= np.abs(bior).max(axis=(1, 2)) > EIG_RTOL
    c = np.einsum("kji,kj->ki", W.conj(), uhat)  # mode amplitudes W^H u
    out = np.empty((len(times),) + uhat.shape, dtype=complex)
    for it, t in enumerate(times):
        if method is None:
            f = np.exp(-lam * t / st.gamma)
        else:
            f = amplification_factor(lam * dt / st.gamma, method) ** int(round(t / dt))
        out[it] = np.einsum("kij,kj->ki", V, f * c)
        for kq in np.flatnonzero(bad):
            out[it, kq] = _block_propagator(-Dq[kq] / st.gamma, t, dt, method) @ uhat[kq]
    return out, int(bad.sum())


def _inertial(st, Dq, uhat, vhat, times, dt, method):
    """(T, Nq, m) Bloch components of u and v: the matrix exponential of each 2m x 2m block."""
    m = Dq.shape[-1]
    I, Z = np.eye(m), np.zeros((m, m))
    out_u = np.empty((len(times),) + uhat.shape, dtype=complex)
    out_v = np.empty_like(out_u)
    for kq in range(len(Dq)):
        A = np.block([[Z, I], [-Dq[kq] / st.mass, -st.gamma / st.mass * I]])
        y = np.concatenate([uhat[kq], vhat[kq]])
        for it, t in enumerate(times):
            yt = _block_propagator(A, t, dt, method) @ y
            out_u[it, kq], out_v[it, kq] = yt[:m], yt[m:]
    return out_u, out_v


def _result(st, times, out_u, out_v, *, expm_blocks, method, dt):
    """The real displacement (and velocity) Dataset; a real field must come back real."""
    N = st.sample.n_particles
    imag = max(float(np.abs(out_u.imag).max()), float(np.abs(out_v.imag).max()) if out_v is not None else 0.0)
    size = max(float(np.abs(out_u.real).max()), 1e-300)
    if imag > 1e-8 * size:  # a real field has Hermitian Bloch components
        raise RuntimeError(f"exact propagation lost reality: imaginary part {imag:.3g} of {size:.3g}")
    data = {"u": (("time", "site", "xy"), out_u.real.reshape(len(times), N, 2), {"long_name": "displacement"})}
    if out_v is not None:
        data["v"] = (("time", "site", "xy"), out_v.real.reshape(len(times), N, 2), {"long_name": "velocity"})
    c = coords(st.sample)
    c["time"] = times
    labels = attrs(st.sample, st.values, law="linear", method="exact" if method is None else f"exact-{method}",
                   gamma=st.gamma, dynamics=st.dynamics, expm_blocks=expm_blocks)
    if method is not None:
        labels["dt"] = dt
    if st.mass is not None:
        labels["mass"] = st.mass
    return xr.Dataset(data, coords=c, attrs=labels)
