r"""Point kinds and exceptional points of the inertial problem.

Two exponents s coalesce where the companion matrix has a defective pair. Sign changes of
a pair indicator along one parameter locate them (:func:`inertial_exceptional_points`);
each is judged, like every EP of the package, against the pair's own error bound
(:func:`oddbands.exceptional.judge._judge`), and its signatures measured by
:func:`oddbands.exceptional.ep_signatures`.
"""
from __future__ import annotations

import json

import numpy as np
import xarray as xr

from .. import conventions
from ..bz import bz_path
from ..lattice import Lattice
from ..numeric import ParameterError, as_wavevectors, bracket_numbers, check_parameters, numeric_dynamical_matrix
from .companion import _diagonals, _site_values, companion_matrix
from .modes import inertial_spectrum

__all__ = ["POINT_KINDS", "inertial_classify", "inertial_exceptional_points"]

#: Point kinds of :func:`inertial_classify`, in priority order growing > exceptional > ...
POINT_KINDS = {0: "overdamped", 1: "underdamped", 2: "exceptional", 3: "growing"}

#: Exponents are real, or conjugate to each other, to this × max|s| (:func:`_ep_indicator`).
PAIR_RTOL = 1e-6


def _ep_indicator(L):
    r"""Re :math:`(s_i - s_j)^2` of the closest *admissible* pair of exponents of one matrix.

    Admissible pairs can coalesce in a real characteristic polynomial: two real exponents
    or a conjugate pair (each to ``PAIR_RTOL`` max|s|).
    The value is positive for a real pair, :math:`-4(\mathrm{Im}\,s)^2` for a conjugate
    one, and passes through zero at *every* EP, also where two pairs coalesce at once (an
    EP of D with uniform m, γ, which the sign of the whole discriminant misses). Near an
    EP it is the pair's discriminant, accurate to :math:`O(\epsilon\|L\|^2)` although each
    s is only accurate to :math:`\sqrt\epsilon`. A sign change can also be a switch of
    which pair is closest; such jumps are rejected after refinement (no coalescence).
    Returns (value, max|s|).
    """
    s = np.linalg.eigvals(L).astype(complex)
    scale = float(np.abs(s).max())
    i, j = np.triu_indices(len(s), 1)
    tol = PAIR_RTOL * max(scale, 1e-300)
    real = np.abs(s.imag) <= tol
    # only pairs that can coalesce: two real exponents or a conjugate pair (two unrelated
    # complex exponents would cross zero where |ΔRe| = |ΔIm|, without meeting)
    ok = (real[i] & real[j]) | (np.abs(s[i] - np.conj(s[j])) <= tol)
    if not ok.any():
        return np.inf, scale
    v = ((s[i] - s[j]) ** 2).real[ok]
    return float(v[np.argmin(np.abs(v))]), scale


def inertial_classify(lattice: Lattice, q, *, mass, gamma=1.0, **params):
    """Classify wavevectors of the inertial problem: overdamped, underdamped, exceptional, growing.

    A point is ``exceptional`` where two exponents coalesce into a non-diagonalisable pair
    (the closest pair of the companion matrix's eigenvalues meets within its error bound and
    its 2x2 block is not diagonal, as judged by ``oddbands.exceptional``), ``growing`` where some
    Re s > 0 (Γ's translations excluded), ``underdamped`` where some mode oscillates.

    Returns
    -------
    xarray.Dataset
        ``kind`` (codes of ``POINT_KINDS``) and ``pair_discriminant`` (in units of σ²).
    """
    from ..exceptional import _classify_matrix

    qa = as_wavevectors(q)
    values = check_parameters(lattice, params)
    m_diag, g_diag, _ = _diagonals(lattice, mass, gamma)
    ds = inertial_spectrum(lattice, qa.reshape(-1, 2), mass=mass, gamma=gamma, **params)
    D = numeric_dynamical_matrix(lattice)(qa.reshape(-1, 2), **params).reshape(-1, lattice.dim, lattice.dim)
    L, sigma = companion_matrix(D, m_diag, g_diag)
    kinds, discs = [], []
    for Lk, kk in zip(L, ds.kind.values):
        # coalescence and diagonalisability judged against the pair's own error bound,
        # as for the overdamped problem (exceptional._judge)
        _, flags, info = _classify_matrix(Lk)
        code = 3 if np.any(kk == 2) else 2 if flags["exceptional"] else 1 if np.any(kk == 1) else 0
        kinds.append(code)
        discs.append(info["disc"])
    shape = qa.shape[:-1]
    dims = ("q",) if len(shape) == 1 else () if not shape else tuple(f"q{i + 1}" for i in range(len(shape)))
    return xr.Dataset(
        {"kind": (dims, np.array(kinds, np.int8).reshape(shape),
                  {"flag_values": np.arange(4, dtype=np.int8), "flag_meanings": " ".join(POINT_KINDS.values())}),
         "pair_discriminant": (dims, np.array(discs).reshape(shape))},
        coords={"qx": (dims, qa[..., 0]), "qy": (dims, qa[..., 1])},
        attrs={"lattice": lattice.name, "parameters": json.dumps({p: float(v) for p, v in values.items()}),
               "conventions": conventions.CONVENTIONS_VERSION})


def inertial_exceptional_points(lattice: Lattice, vary, q, bracket, n_scan=400, *, mass=None, gamma=1.0,
                                **fixed):
    r"""Values of one parameter in ``bracket`` where two inertial exponents s coalesce.

    Parameters
    ----------
    lattice : Lattice
    vary : str
        A lattice parameter (``q`` one wavevector), ``"s"`` (the path coordinate, ``q`` a
        path as in :func:`oddbands.find_exceptional_points`), or ``"mass"`` / ``"gamma"``
        (uniform, ``q`` one wavevector; the other one given).
    q, bracket, n_scan
        As :func:`oddbands.find_exceptional_points`.
    mass, gamma : float or dict
        Masses and drags (``mass`` ignored when ``vary="mass"``).
    **fixed : float
        Lattice parameters.

    Returns
    -------
    xarray.Dataset
        On dim ``ep``: ``value``, ``s`` (the coalesced exponent: the mean of the pair from
        its Schur compression), ``kind`` ("exceptional" or "diabolic"), and the signatures
        of :func:`oddbands.exceptional.ep_signatures` on the companion matrix
        (``splitting_exponent`` 1/2 at an EP, ``petermann``, ``phase_rigidity``,
        ``condition``).

    Notes
    -----
    For uniform m, γ the EPs are where :math:`\gamma^2 = 4m\lambda` for a real eigenvalue λ
    of D, and the EPs of D itself. Sign changes of :func:`_ep_indicator` locate a real
    pair turning complex (or back); one where the closest pair does not coalesce within its
    error bound (:func:`oddbands.exceptional.judge._judge`) is a switch of which pair is
    closest, not an EP, and is dropped. For a lattice with a complex characteristic polynomial (no
    inversion symmetry) EPs are not met in a generic one-parameter scan.
    """
    from ..exceptional import _classify_matrix, ep_signatures, sign_change_roots

    lo, hi = bracket_numbers(bracket, "bracket")
    matrix_of = _inertial_family(lattice, vary, q, lo, bracket, mass, gamma, fixed)

    def g(x):
        return _ep_indicator(matrix_of(x))[0]

    records = []
    for r in sign_change_roots(g, lo, hi, n_scan):
        L = matrix_of(r)
        # coalescent or not, diabolic or not: judged against the pair's own error bound, as
        # every EP of the package (a closest-pair switch is a jump of g, not a coalescence)
        _, flags, info = _classify_matrix(L)
        if not (flags["exceptional"] or flags["diabolic"]):
            continue
        block = info["block"] if info["block"] is not None else np.diag(info["lam"][list(info["pair"])])
        diabolic = flags["diabolic"]
        sig = ep_signatures(matrix_of, r, scale=max(abs(r), hi - lo))
        records.append((r, 0.5 * np.trace(block), "diabolic" if diabolic else "exceptional", sig))
    return xr.Dataset(
        {"value": ("ep", np.array([r[0] for r in records], float)),
         "s": ("ep", np.array([r[1] for r in records], complex)),
         "kind": ("ep", np.array([r[2] for r in records], dtype="<U11")),
         **{k: ("ep", np.array([r[3][k] for r in records], float))
            for k in ("splitting_exponent", "petermann", "phase_rigidity", "condition")}},
        coords={"ep": np.arange(len(records))},
        attrs={"lattice": lattice.name, "vary": vary, "bracket": [lo, hi], "problem": "inertial",
               "mass": json.dumps(mass) if vary != "mass" else "varied",
               "gamma": json.dumps(gamma) if vary != "gamma" else "varied",
               "fixed": json.dumps({k: float(v) for k, v in fixed.items()}),
               "conventions": conventions.CONVENTIONS_VERSION},
    )


def _inertial_family(lattice, vary, q, lo, bracket, mass, gamma, fixed):
    """Validate a 1-D inertial search and return ``matrix_of(x)``: the unscaled companion
    matrix (eigenvalues s) at coordinate x of ``vary`` (the path coordinate, the mass,
    the drag, or a constant)."""
    from ..exceptional.scan import _path_point

    f = numeric_dynamical_matrix(lattice)
    if vary == "s":
        path_q = bz_path(lattice, q, 2000) if isinstance(q, (str, list, tuple)) else q
        check_parameters(lattice, fixed)

        def parts(x):
            return _path_point(path_q, x), fixed, mass, gamma
    elif vary in ("mass", "gamma"):
        qq0 = as_wavevectors(q)
        check_parameters(lattice, fixed)
        if vary == "mass":
            _site_values(lattice, gamma, "gamma", zero_ok=True)
        else:
            _site_values(lattice, mass, "mass", zero_ok=False)
        if lo < 0 or (vary == "mass" and lo <= 0):
            raise ParameterError(f"a bracket of {vary} must be positive, got {bracket!r}")

        def parts(x):
            return (qq0, fixed, x, gamma) if vary == "mass" else (qq0, fixed, mass, x)
    else:
        if vary not in lattice.parameters:
            raise ValueError(f"vary must be 's', 'mass', 'gamma' or one of {list(lattice.parameters)}, got {vary!r}")
        qq0 = as_wavevectors(q)
        check_parameters(lattice, {**fixed, vary: 0.0})

        def parts(x):
            return qq0, {**fixed, vary: x}, mass, gamma
    if vary != "mass":
        _site_values(lattice, mass, "mass", zero_ok=False)

    def matrix_of(x):
        qq, pp, mm, gg = parts(x)
        md, gd, _ = _diagonals(lattice, mm, gg)
        L, sigma = companion_matrix(f(qq, **pp), md, gd)
        return L * sigma  # unscaled eigenvalues s, O(1) entries are not needed here

    return matrix_of
