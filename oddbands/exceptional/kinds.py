"""Classification of wavevectors: overdamped, waves, exceptional, diabolic, unstable."""
from __future__ import annotations

import json

import numpy as np
import xarray as xr

from .. import conventions
from .._scale import scale_free
from ..lattice import Lattice
from ..numeric import as_wavevectors, check_parameters, numeric_dynamical_matrix
from .polynomial import _dims, _disc2, _pair_block, real_characteristic_polynomial
from .judge import KINDS, _judge

__all__ = ["classify"]


@scale_free({"pair_discriminant": 2, "splitting": 1, "splitting_error": 1})
def classify(lattice: Lattice, q, *, mass=None, **params):
    """Classify wavevectors as overdamped, waves, exceptional, diabolic or unstable.

    Eigenvalues and their error bounds come from :func:`oddbands.spectrum` (so the slow
    modes near Γ are the refined ones), and every verdict is judged against those bounds
    (:func:`_judge`): a pair is coalescent when its splitting is below its own error, not
    below a fraction of the largest eigenvalue, so the slow pair near Γ (splitting
    O(q²)) is judged on its own scale.

    With ``mass`` (and optionally ``gamma``) the inertial problem is classified instead:
    :func:`oddbands.inertia.inertial_classify`.

    Parameters
    ----------
    lattice : Lattice
    q : array_like (..., 2)
    **params : float
        Scalar parameter values.

    Returns
    -------
    xarray.Dataset
        ``kind`` (int codes of ``KINDS``; attrs ``flag_values``/``flag_meanings``), the
        boolean flags ``waves``, ``exceptional``, ``diabolic``, ``unstable`` (a point can be
        unstable and carry waves), ``marginal`` (not unstable, but some Re λ is zero within
        its error), the stable pair discriminant ``pair_discriminant`` and the closest
        pair's ``splitting`` and its error ``splitting_error``. attrs record
        ``real_characteristic_polynomial``.
    """
    from ..inertia import needs_mass
    needs_mass("classify", mass, params)
    if mass is not None:
        from ..inertia import inertial_classify
        return inertial_classify(lattice, q, mass=mass, **params)
    from ..spectra import spectrum

    q = as_wavevectors(q)
    values = check_parameters(lattice, params)
    for p, v in values.items():
        if v.ndim:
            raise ValueError(f"classify takes scalar parameters; {p} has shape {v.shape}")
    flat = q.reshape(-1, 2)
    ds = spectrum(lattice, flat, omega=False, **params)
    lams = ds.eigenvalue.values.reshape(-1, lattice.dim)
    bounds = ds.error_bound.values.reshape(-1, lattice.dim)
    D = numeric_dynamical_matrix(lattice)(flat, **params).reshape(-1, lattice.dim, lattice.dim)
    names = ("waves", "exceptional", "diabolic", "unstable", "marginal")
    codes, flags, discs, split, split_err = [], {k: [] for k in names}, [], [], []
    for n, M in enumerate(D):
        lam, bound = lams[n], bounds[n]
        block_of = _block_finder(lattice, flat[n], values, M, lam)
        c, fl, (i, j) = _judge(lam, bound, block_of)
        codes.append(c)
        blk = block_of(i, j)
        discs.append(complex(_disc2(blk)) if blk is not None else complex((lam[i] - lam[j]) ** 2))
        split.append(abs(lam[i] - lam[j]))
        split_err.append(bound[i] + bound[j])
        for k in flags:
            flags[k].append(fl[k])
    shape = q.shape[:-1]
    dims = _dims(len(shape))
    data = {"kind": (dims, np.array(codes, np.int8).reshape(shape),
                     {"flag_values": np.arange(5, dtype=np.int8), "flag_meanings": " ".join(KINDS.values())})}
    for k, v in flags.items():
        data[k] = (dims, np.array(v, bool).reshape(shape))
    data["pair_discriminant"] = (dims, np.array(discs).reshape(shape))
    data["splitting"] = (dims, np.array(split).reshape(shape))
    data["splitting_error"] = (dims, np.array(split_err).reshape(shape))
    return xr.Dataset(data, coords={"qx": (dims, q[..., 0]), "qy": (dims, q[..., 1])},
                      attrs={"lattice": lattice.name, "parameters": json.dumps({p: float(v) for p, v in values.items()}),
                             "real_characteristic_polynomial": int(real_characteristic_polynomial(lattice)),
                             "conventions": conventions.CONVENTIONS_VERSION})


def _block_finder(lattice, q, values, M, lam):
    """``block_of(i, j)`` for :func:`_judge` at one wavevector: the pair's 2x2 compression,
    taken from spectrum's slow-subspace matrix where the pair is a slow one (near Γ, where
    the plain D resolves its splitting only to ε‖D‖), else from D itself."""
    from ..accuracy import slow_matrix

    def block_of(i, j):
        S = slow_matrix(lattice, q, values, 0.5 * (lam[i] + lam[j]), lam)
        if S is not None and S[1] is not None and {i, j} <= set(S[1]):
            Sm, _ = S
            sub = np.linalg.eigvals(Sm)
            a = int(np.argmin(np.abs(sub - lam[i])))
            b = int(np.argmin(np.abs(sub - lam[j]) + np.where(np.arange(len(sub)) == a, np.inf, 0)))
            return _pair_block(Sm, sub, a, b)
        return _pair_block(M, lam, i, j)

    return block_of
