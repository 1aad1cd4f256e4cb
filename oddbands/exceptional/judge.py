r"""Judging and certifying exceptional points against error bounds.

:func:`_judge` turns eigenvalues, their error bounds and the closest pair's 2x2
compression into a point kind (``KINDS``) and flags; :func:`_classify_matrix` does it
for one bare matrix. :func:`ep_signatures` measures what makes an EP an EP, not a
crossing: the splitting :math:`|\lambda_1 - \lambda_2| \propto \delta^{1/2}` along the
family, a diverging Petermann factor and eigenvector condition number. :func:`_certify`
combines both: a candidate is reported only when it passes.
"""
from __future__ import annotations

import numpy as np

from .._cache import cached
from ..bz import reciprocal_vectors
from ..numeric import numeric_dynamical_matrix
from .polynomial import _disc2, _pair_block, pair_discriminant

#: Classification codes, in order of priority (a point gets the highest that applies).
KINDS = {0: "overdamped", 1: "waves", 2: "exceptional", 3: "diabolic", 4: "unstable"}
_PRIORITY = [4, 2, 3, 1, 0]



@cached(maxsize=128)
def generic_wavevector(lattice):
    """The wavevector 0.31 b1 + 0.17 b2 (2,), where D is far from zero (no symmetry point)."""
    b = reciprocal_vectors(lattice)
    return 0.31 * b[0] + 0.17 * b[1]


def _reference_scale(lattice, params):
    """‖D‖ at a generic wavevector: the scale against which "D ≈ 0" is judged (at Γ and its
    images D vanishes only to round-off, ~1e-32, which must not set the tolerances)."""
    return float(np.abs(numeric_dynamical_matrix(lattice)(generic_wavevector(lattice), **params)).max())


def _matrix_bounds(D, lam, eta=None):
    """Error bounds of the eigenvalues ``lam`` of one bare matrix (no lattice known):
    backward error 4mε‖D‖_F and κ from the left and right vectors
    (:func:`oddbands.accuracy.error_bound` documents the formula)."""
    from ..accuracy import _general_bound

    m = D.shape[-1]
    if eta is None:
        eta = 4 * m * np.finfo(float).eps * np.linalg.norm(D)
    return _general_bound(D[None], lam[None], np.full((1, 1), eta))[0]


def _judge(lam, bound, block_of):
    r"""Kind code and flags from eigenvalues, their error bounds and the closest pair's block.

    Every verdict is judged against the error bound (pair-relative, not against max|λ|):

    * the closest pair (i, j) is *coalescent* when its splitting is within the error,
      :math:`|\lambda_i - \lambda_j| \le b_i + b_j`; then *diabolic* when its 2x2
      compression B is :math:`\mu 1` within the error,
      :math:`\|B - \mu 1\|_F \le 4(b_i + b_j)` (at an EP it is the coupling t, far above
      the :math:`\sqrt{t\eta}` error), else *exceptional*;
    * *unstable* when some :math:`\mathrm{Re}\,\lambda < -b`; *marginal* when not unstable
      and some :math:`\mathrm{Re}\,\lambda \le b` (neutral within the error: zero modes,
      purely odd lattices);
    * *waves* when some :math:`|\mathrm{Im}\,\lambda| > b`.
    """
    m = len(lam)
    gaps = np.abs(lam[:, None] - lam[None, :]) + np.diag(np.full(m, np.inf))
    i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
    tol = bound[i] + bound[j]
    coalescent = bool(abs(lam[i] - lam[j]) <= tol)
    diag = False
    if coalescent:
        B = block_of(int(i), int(j))
        if B is not None:
            mu = 0.5 * np.trace(B)
            diag = bool(np.linalg.norm(B - mu * np.eye(2)) <= 4 * tol)
    flags = {"unstable": bool(np.any(lam.real < -bound)),
             "exceptional": coalescent and not diag, "diabolic": coalescent and diag,
             "waves": bool(np.any(np.abs(lam.imag) > bound))}
    flags["marginal"] = (not flags["unstable"]) and bool(np.any(lam.real <= bound))
    code = 0
    for c in _PRIORITY:
        if c == 0 or flags.get(KINDS[c], False):
            code = c
            break
    return code, flags, (int(i), int(j))


def _classify_matrix(D, ref=0.0):
    """Kind code, flags and pair diagnostics of one bare matrix (see :func:`_judge`)."""
    info = pair_discriminant(D)
    lam = info["lam"]
    eta = 4 * D.shape[-1] * np.finfo(float).eps * max(np.linalg.norm(D), ref)
    bound = _matrix_bounds(np.asarray(D, complex), lam, eta)

    def block_of(i, j):
        if {i, j} == set(info["pair"]):
            return info["block"]
        return _pair_block(D, lam, i, j)

    code, flags, _ = _judge(lam, bound, block_of)
    return code, flags, info


#: Certification of an EP: the measured splitting exponent within this of 1/2.
EXPONENT_TOL = 0.05


def _certify(matrix_of, x0, scale, lattice_ref):
    """Signatures of a candidate EP at ``x0`` of a 1-parameter family, or the reason it fails.

    Certified when the pair is coalescent within its error bound and not diabolic
    (:func:`_judge`), and the splitting grows like δ^(1/2 ± EXPONENT_TOL)."""
    M = matrix_of(x0)
    code, flags, info = _classify_matrix(M, lattice_ref)
    if not flags["exceptional"]:
        return None, "diabolic" if flags["diabolic"] else "gap does not close"
    sig = ep_signatures(matrix_of, x0, scale=scale)
    if not abs(sig["splitting_exponent"] - 0.5) <= EXPONENT_TOL:
        return None, f"splitting exponent {sig['splitting_exponent']:.3g}"
    block = info["block"] if info["block"] is not None else np.diag(info["lam"][list(info["pair"])])
    return {**sig, "eigenvalue": complex(0.5 * np.trace(block))}, None


def ep_signatures(matrix_of, x0, scale=1.0, deltas=None):
    r"""Confirm an EP at ``x0`` of a one-parameter family ``matrix_of(x)``.

    Measures, on whichever side of ``x0`` the pair splits, the splitting
    :math:`|\lambda_1 - \lambda_2|` at offsets δ (default ``scale * 10^-10 … 10^-4``) and fits
    its power law (1/2 at an EP, 1 at a diabolic crossing); and, at the smallest δ, the
    Petermann factor :math:`K = \|w\|^2\|v\|^2/|w^\dagger v|^2` of the pair (diverges as
    1/δ at an EP), the phase rigidity :math:`|w^\dagger v|/(\|w\|\|v\|) = K^{-1/2}` and the
    eigenvector condition number.

    Returns
    -------
    dict with ``splitting_exponent``, ``petermann``, ``phase_rigidity``, ``condition``.
    """
    deltas = scale * np.logspace(-10, -4, 7) if deltas is None else np.asarray(deltas)
    best = None
    for side in (+1, -1):
        split = []
        for d in deltas:
            info = pair_discriminant(matrix_of(x0 + side * d))
            split.append(np.sqrt(abs(info["disc"])))
        split = np.array(split)
        if np.all(split > 0):
            slope = np.polyfit(np.log(deltas), np.log(split), 1)[0]
            if best is None or split[-1] > best[1]:
                best = (slope, split[-1], side)
    slope = best[0] if best else np.nan
    side = best[2] if best else 1
    M = matrix_of(x0 + side * deltas[0])
    lam, V = np.linalg.eig(M)
    W = np.conj(np.linalg.inv(V)).T
    info = pair_discriminant(M)
    i, _ = info["pair"]
    # eig's order may differ from pair_discriminant's: match by value
    k = int(np.argmin(np.abs(lam - info["lam"][i])))
    v, w = V[:, k], W[:, k]
    pet = float(np.linalg.norm(w) ** 2 * np.linalg.norm(v) ** 2 / abs(np.vdot(w, v)) ** 2)
    return {"splitting_exponent": float(slope), "petermann": pet, "phase_rigidity": float(pet ** -0.5),
            "condition": float(np.linalg.cond(V))}


# -- the same judgement and signatures for 2x2 families, in closed form and batched ------
def _judge_2x2(M, ref=0.0):
    r"""``(exceptional, diabolic)`` boolean arrays (...) for 2x2 matrices M (..., 2, 2):
    :func:`_judge`'s coalescence and diagonalisability tests with the closed-form bounds
    of :func:`oddbands.accuracy.condition_2x2` (κ exact for 2x2, from the stable
    discriminant) instead of a fresh eig per matrix; tested against :func:`_classify_matrix`.

    Both eigenvalues :math:`\mu \pm \sqrt{\mathrm{Disc}}/2` share the bound b, so the
    pair is coalescent when :math:`|\mathrm{Disc}|^{1/2} \le 2b` and diabolic when also
    :math:`\|M - \mu 1\|_F \le 8b`."""
    from ..accuracy import _cap, condition_2x2

    M = np.asarray(M, complex)
    norm = np.sqrt(np.sum(np.abs(M) ** 2, axis=(-2, -1)))
    eta = 8 * np.finfo(float).eps * np.maximum(norm, ref)
    kappa, kg = condition_2x2(M)
    bound = _cap(kappa, kg, eta)
    disc = _disc2(M)
    coalescent = np.sqrt(np.abs(disc)) <= 2 * bound
    off = np.sqrt(0.5 * np.abs(M[..., 0, 0] - M[..., 1, 1]) ** 2 + np.abs(M[..., 0, 1]) ** 2
                  + np.abs(M[..., 1, 0]) ** 2)  # ‖M - μ1‖_F
    diag = off <= 8 * bound
    return coalescent & ~diag, coalescent & diag


def _slopes(deltas, split):
    """Least-squares slopes of log split against log deltas over the last axis (the
    straight-line fit of :func:`ep_signatures`, in closed form)."""
    x = np.log(deltas)
    x = x - x.mean(axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.log(split)
    y = y - y.mean(axis=-1, keepdims=True)
    return np.sum(x * y, axis=-1) / np.sum(x * x, axis=-1)


def _signatures_2x2(matrices, x0, scale):
    r""":func:`ep_signatures` at many points x0 (N,) of one 2x2 family at once.

    ``matrices(xs)`` maps an array of family coordinates to matrices (..., 2, 2). The
    splittings at both sides' offsets are one batched evaluation; at the smallest offset
    of the chosen side the Petermann factor is κ² (κ of :func:`oddbands.accuracy.condition_2x2`,
    the same for both eigenvalues of a 2x2 matrix), the phase rigidity 1/κ, and the
    eigenvector condition number of unit columns with overlap c = (1 - 1/κ²)^{1/2},
    :math:`\sqrt{(1+c)/(1-c)} = (1 + c)\kappa`. Returns a dict of (N,) arrays."""
    from ..accuracy import condition_2x2

    deltas = scale[:, None] * np.logspace(-10, -4, 7)  # (N, 7)
    sides = np.array([1.0, -1.0])
    xs = x0[:, None, None] + sides[None, :, None] * deltas[:, None, :]  # (N, 2, 7)
    split = np.sqrt(np.abs(_disc2(matrices(xs))))
    ok = np.all(split > 0, axis=-1)  # (N, 2)
    slope = np.where(ok, _slopes(deltas[:, None, :], np.where(ok[..., None], split, 1.0)), np.nan)
    # the side that splits more (the first on a tie), as ep_signatures picks it
    minus = ok[:, 1] & (~ok[:, 0] | (split[:, 1, -1] > split[:, 0, -1]))
    exponent = np.where(minus, slope[:, 1], np.where(ok[:, 0], slope[:, 0], np.nan))
    side = np.where(minus, -1.0, 1.0)
    kappa, _ = condition_2x2(matrices(x0 + side * deltas[:, 0]))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        c = np.sqrt(np.maximum(1 - 1 / kappa**2, 0.0))
        return {"splitting_exponent": exponent, "petermann": kappa**2, "phase_rigidity": 1 / kappa,
                "condition": (1 + c) * kappa}


def _certify_many(matrices, x0, scale, ref):
    """:func:`_certify` at every candidate x0 (N,) of one family, batched for 2x2.

    ``matrices(xs)`` maps family coordinates (any shape) to matrices (..., m, m);
    ``scale`` (N,) the offset scale of each; ``ref`` (N,) the reference norm. Returns a
    list of (signatures or None, reason or None), one per candidate."""
    x0, scale, ref = (np.asarray(v, float).reshape(-1) for v in (x0, scale, ref))
    if x0.size == 0:
        return []
    M = matrices(x0)
    if M.shape[-1] != 2:
        return [_certify(lambda x: matrices(np.asarray(x, float)), x, s, r) for x, s, r in zip(x0, scale, ref)]
    exceptional, diabolic = _judge_2x2(M, ref)
    sig = _signatures_2x2(matrices, x0, scale)
    mu = 0.5 * (M[:, 0, 0] + M[:, 1, 1])
    out = []
    for k in range(x0.size):
        if not exceptional[k]:
            out.append((None, "diabolic" if diabolic[k] else "gap does not close"))
        elif not abs(sig["splitting_exponent"][k] - 0.5) <= EXPONENT_TOL:
            out.append((None, f"splitting exponent {sig['splitting_exponent'][k]:.3g}"))
        else:
            out.append(({**{n: float(v[k]) for n, v in sig.items()}, "eigenvalue": complex(mu[k])}, None))
    return out
