"""The flagged points of the fused real-form route (:func:`oddbands.spectra._fused_real`):
near-Γ refinement and error bound in one pass over them, sharing one set of slow-subspace
blocks (:mod:`oddbands.accuracy` documents the refinement and the bound).

Two routes: :func:`near_gamma`, compiled (:mod:`oddbands._nearkernel`), for the near-Γ and
large-κ points of two-site lattices with a two-dimensional slow subspace (honeycomb); and
:func:`refine_and_bound`, the numpy reference (:mod:`oddbands._slow` and
:func:`oddbands.accuracy.error_bound`), for every other point and lattice, and for all of them
with ``COMPILED = False`` (tests/test_realkernel.py compares the two)."""
from __future__ import annotations

import numpy as np

from ._cache import cached_by_identity
from ._slow import _groups, _slow_points, refine_slow
from .accuracy import CHUNK, KAPPA_CHEAP, SLOW_RTOL, _bound, _plain_bound, _rows

__all__ = ["refine_and_bound", "near_gamma", "rows_at"]


def refine_and_bound(lattice, q, params, lam, refine, bound, finish):
    r"""The near-Γ work on a few flagged points in one pass: :func:`refine_slow` on the
    points ``refine``, then :func:`error_bound` on the points ``bound``, the slow-subspace
    blocks (and the parameter groups and bases) computed once and shared by the two.

    The numbers are those of the two calls made separately, bit for bit: each point's
    blocks, fixed point and bound depend on that point only (tests/test_accuracy.py).

    Parameters
    ----------
    q : numpy.ndarray (n, 2); params : {name: float array (n,) or scalar}
    lam : numpy.ndarray, complex (n, m), band-sorted; modified in place
    refine, bound : numpy.ndarray of bool (n,)
    finish : callable
        The band sort of refined rows (``spectra._finish``).

    Returns
    -------
    numpy.ndarray, float (n, m)
        The bound at the points ``bound`` (other rows unspecified).
    """
    n = q.shape[0]
    out = np.empty(lam.shape)
    for start in range(0, n, CHUNK):  # chunks bound the temporaries, as in error_bound
        sl = slice(start, start + CHUNK)
        qs, ls = q[sl], lam[sl]
        ps = {k: _rows(v, n)[sl] for k, v in params.items()}
        groups = _groups(lattice, ps, qs.shape[0]) if lattice.n_sites > 1 else None
        blocks = {}
        r = np.flatnonzero(refine[sl])
        if r.size:
            if lattice.n_sites > 1:  # one site: D(q) itself is stable, nothing to refine
                # the blocks of every point either pass needs: refinement changes only points
                # already slow, so the bound's slow points are among these
                need = np.flatnonzero(refine[sl] | bound[sl])
                for _ in _slow_points(lattice, qs, ps, ls, _restrict(groups, need), blocks):
                    pass
                raw = ls[r]
                refine_slow(lattice, qs[r], {k: v[r] for k, v in ps.items()}, raw, None, None,
                            groups=_local(groups, r), blocks=_local_blocks(blocks, r))
            else:
                raw = ls[r]
            ls[r] = finish(raw)
        b = np.flatnonzero(bound[sl])
        if b.size:
            pb = {k: v[b] for k, v in ps.items()}
            if lattice.n_sites > 1:
                out[start + b] = _bound(lattice, qs[b], pb, ls[b], _local(groups, b), _local_blocks(blocks, b))
            else:
                out[start + b] = _plain_bound(lattice, qs[b], pb, ls[b])
    return out


def _restrict(groups, sel):
    """Parameter groups (:func:`_groups`) cut to the sorted points ``sel`` (same numbering)."""
    if len(groups) == 1 and len(groups[0][0]) and groups[0][0][-1] == len(groups[0][0]) - 1:
        return [(sel, groups[0][1])]  # one group of all points (one set of constants)
    return [(pts[_member(pts, sel)], basis) for pts, basis in groups]


def _local(groups, sel):
    """Parameter groups cut to the sorted points ``sel``, renumbered as positions in ``sel``."""
    if len(groups) == 1 and len(groups[0][0]) and groups[0][0][-1] == len(groups[0][0]) - 1:
        return [(np.arange(len(sel)), groups[0][1])]
    return [(np.searchsorted(sel, pts[_member(pts, sel)]), basis) for pts, basis in groups]


def _local_blocks(blocks, sel):
    """Shared blocks (:func:`_slow_points`) cut to the sorted points ``sel`` and renumbered."""
    out = {}
    for u, (rows, qf, blk) in blocks.items():
        keep = _member(rows, sel)
        out[u] = (np.searchsorted(sel, rows[keep]), qf[keep], tuple(x[keep] for x in blk))
    return out


def _member(a, sel):
    """Which of the indices ``a`` are among the sorted indices ``sel`` (np.isin costs ~10x more)."""
    if not len(sel):
        return np.zeros(len(a), dtype=bool)
    pos = np.minimum(np.searchsorted(sel, a), len(sel) - 1)
    return sel[pos] == a


#: The compiled near-Γ route (:mod:`oddbands._nearkernel`) for the lattices and points it
#: covers; False sends every flagged point through the numpy reference (tests compare the two)
COMPILED = True


def near_gamma(lattice, q, params, lam, bnd, refine, bound):
    r"""The near-Γ (``SLOW``) and large-κ (``HARD``) flagged points through the compiled route,
    where it applies: two sites (m = 4) and a slow basis with z = 2 at the point's parameter
    row (refinement and slow bound where the point is slow, the plain bound everywhere).

    Parameters
    ----------
    q : numpy.ndarray (n, 2); params : {name: float array (n,)}
    lam : numpy.ndarray, complex (n, 4), band-sorted; refined (with ``refine``) and re-sorted
        in place on the points done
    bnd : numpy.ndarray, float (n, 4)
        The bound (with ``bound``) written on the points done, in the same band order.
    refine, bound : bool

    Returns
    -------
    numpy.ndarray of bool (n,)
        The points done (the others are left to :func:`refine_and_bound`).
    """
    from . import _nearkernel

    n = q.shape[0]
    done = np.zeros(n, dtype=bool)
    if not COMPILED or lattice.dim != 4 or n == 0:
        return done
    if all(type(v) is np.ndarray and v.ndim == 1 and v.strides == (0,) for v in params.values()):
        groups = [(np.arange(n), {k: v[0] for k, v in params.items()})]  # one row (the usual case)
    else:
        groups = [(pts, None) for pts, _ in _groups(lattice, params, n)]
    for pts, row in groups:
        row = row or {k: v[pts[0]] for k, v in params.items()}
        args = _row_arguments(lattice, tuple(sorted((name, float(v)) for name, v in row.items())))
        if args is None:
            continue
        part = lam[pts]
        b, status = _nearkernel.near_gamma_points(q[pts], part, args, refine=refine, bound=bound)
        ok = status == 0
        rows = pts[ok]
        lam[rows] = part[ok]
        if bound:
            bnd[rows] = b[ok]
        done[rows] = True
    return done


@cached_by_identity(maxsize=4096)
def _row_arguments(lattice, key):
    """The compiled route's constants at one parameter row (``key``: sorted (name, value)
    pairs), or None where it does not apply (no slow basis, z != 2); once per (lattice, row)."""
    from . import _nearkernel, conventions
    from ._slow import _basis, _basis_norm
    from .accuracy import FOLD_C, PHASE_C, _EPS, bond_arrays
    from .bz import _fold_vectors

    value = dict(key)
    basis = _basis(lattice, tuple(value[name] for name in lattice.parameters))
    if basis is None or basis[0] != 2:
        return None
    tails, heads, d, ks, kos = bond_arrays(lattice)
    k = np.array([value[name] for name in ks], float)
    ko = np.array([value[name] for name in kos], float)
    c_w = 4 * lattice.dim * _EPS  # η's and the slow bound's 4mε (accuracy.backward_error)
    return _nearkernel.row_arguments((tails, heads, d), conventions.bond_stiffness(d, k, ko), np.hypot(k, ko),
                                     basis, c_w * _basis_norm(basis), _fold_vectors(lattice), c_w=c_w,
                                     c_phase=PHASE_C * _EPS, c_fold=FOLD_C * _EPS, slow_rtol=SLOW_RTOL,
                                     kappa_cheap=KAPPA_CHEAP)


def rows_at(v, rows, N):
    """Parameter ``v`` (scalar, or broadcastable to (N,)) at the points ``rows``; a scalar or a
    stride-0 view stays a stride-0 view (one parameter row: _flagged.near_gamma needs no grouping)."""
    if type(v) is np.ndarray and v.ndim == 1 and v.strides == (0,) and v.dtype == np.float64:
        return v[:rows.size]
    v = np.asarray(v, float)
    if v.size == 1:
        return np.broadcast_to(v.reshape(-1), rows.shape)
    return np.broadcast_to(v, (N,))[rows]
