"""Locating exceptional points: the one entry point, which dispatches by codimension.

A real characteristic polynomial gives EPs of codimension 1 (a 1-D scan,
:mod:`oddbands.exceptional.scan`), a complex one codimension 2 (a plane search,
:mod:`oddbands.exceptional.plane`); a search of the wrong dimension returns an empty,
explained result with a :class:`CodimensionWarning`.
"""
from __future__ import annotations

import warnings

from .._layout import _EXACT_INT, _PLAIN
from .._scale import scale_free
from ..lattice import Lattice
from ..validation import ParameterError
from .affine import lattice_facts
from .plane import _find_2d
from .results import CodimensionWarning, _ep_dataset
from .scan import _find_1d, one_point

__all__ = ["find_exceptional_points"]


def _refuse_scanned_values(over, params):
    """A value given for a coordinate that is being scanned would be silently replaced by
    the scan (``over="ko", ko=0.3``): refuse it, naming it."""
    if type(over) is str and over not in params:  # the one-name call: nothing to refuse
        return
    names = (over,) if isinstance(over, str) else tuple(over)
    both = [n for n in names if isinstance(n, str) and n in params]
    if both:
        given = ", ".join(f"{n}={params[n]!r}" for n in both)
        raise ParameterError(f"{given}: {' and '.join(repr(n) for n in both)} is scanned (over={over!r}), so its "
                             f"value comes from region; do not also pass it")


def find_exceptional_points(lattice: Lattice, over, q=None, region=None, *, n_scan=400, n_grid=40,
                            mass=None, **params):
    r"""Every exceptional point (EP) of D in a bracket (one coordinate) or a box (two).

    Coordinates are ``"qx"``, ``"qy"``, any lattice parameter, or (alone) ``"s"``, the path
    coordinate of ``q`` (a label string like ``"GMKG"`` or a :func:`oddbands.bz_path`).

    *Which search applies* is decided by :func:`real_characteristic_polynomial`:

    * real characteristic polynomial (every library lattice): the discriminant is real,
      EPs have codimension 1 and form lines in a plane, so ``over`` is one name and EPs
      are the sign changes of the wave indicator along it (scan of ``n_scan`` steps,
      Brent's method to round-off). A pair of names is refused with a
      :class:`CodimensionWarning` and an empty result (use :func:`ep_contour`).
    * complex characteristic polynomial (no inversion symmetry): EPs are the common zeros
      of the real and imaginary parts of the pair discriminant, codimension 2, so ``over``
      is a pair. The box is covered by an ``n_grid`` x ``n_grid`` grid; each cell whose
      boundary the discriminant's phase winds around (edges refined until each step turns
      the phase by < π/4), each grid minimum of |Disc|, and each leaf of the cells where
      |Disc| is small against its change across the cell (subdivided ``SUBDIVIDE`` levels:
      a zero winding does not mean no zero, an opposite-charge pair in one cell cancels)
      seeds a Newton solve of the two real equations, converged to round-off (≲ 1e-13
      relative). On the lines of the box where the polynomial is real (a mirror line of
      the zone; found by probing), the EPs have winding 0 and are the sign changes of the
      real Disc along the line, found by a 1-D scan and Brent's method. The grid is
      doubled until the certified set is the same on n and 2n (``attrs["n_grid"]``,
      ``attrs["stable"]``; a :class:`ConvergenceWarning` if not by 8 ``n_grid``). A
      1-parameter scan returns no EP, with a :class:`CodimensionWarning` saying so.

    A candidate is reported only when certified: the pair coalesces within its error
    bound and is not diabolic, and the splitting grows like δ^(0.5 ± 0.05) along
    ``over[0]``. Rejected candidates are counted in ``attrs["rejected"]`` with reasons.

    With ``mass`` (and optionally ``gamma``), or ``vary="mass"``, the EPs of the inertial
    problem instead: :func:`oddbands.inertia.inertial_exceptional_points`.

    Parameters
    ----------
    over : str or (str, str)
    q : array_like (2,), path, or None
        The wavevector when neither coordinate is a q component; the other component when
        one is; the path for ``"s"``.
    region : (lo, hi) or ((x0, x1), (y0, y1)) or None
        Bracket or box. ``None``: the whole path for ``"s"``, the reciprocal cell (every
        EP of the zone once, folded into the first zone) for ``("qx", "qy")``. Path
        brackets are clipped to the path.
    **params : float
        Every parameter not in ``over``.

    Returns
    -------
    xarray.Dataset
        On dim ``ep`` (length 0 when there is none): one variable per coordinate named as
        in ``over`` (and ``value`` for one coordinate), ``eigenvalue`` (the coalesced λ,
        the pair's mean), ``splitting_exponent``, ``petermann``, ``phase_rigidity``,
        ``condition``, ``charge`` (winding of the discriminant's phase around the EP in
        the ``over`` plane; 0 for a 1-D search), ``kind`` ("exceptional"). attrs:
        ``real_characteristic_polynomial``, ``rejected``, ``message``.
    """
    # The hot call (one constant of a one-site lattice at one q, plain numbers already O(1),
    # so that scale_free would pass it through unchanged) goes straight to its search: the
    # wrapper's binding and the dispatch below were a tenth of it (issue 11). Anything else,
    # and anything the search does not take, goes the whole way.
    if mass is None and type(over) is str and over not in params and "gamma" not in params \
            and isinstance(lattice, Lattice) and _unit_scale(lattice, params):
        found = one_point(lattice, over, q, region, n_scan, params)
        if found is not None:
            return found
    return _search(lattice, over, q, region, n_scan=n_scan, n_grid=n_grid, mass=mass, **params)


def _unit_scale(lattice, params):
    """Whether :func:`~oddbands._scale.scale_free` would run this call as given: a real
    characteristic polynomial (the 1-D search), the lattice in O(1) units, and plain
    numbers whose largest modulus is in [1, 2) (or all zero), so that the constants' scale
    is 1. Anything else: False (the wrapper decides)."""
    facts = lattice_facts(lattice)
    if not facts.real or facts.unit_length != 1:
        return False
    m = 0.0
    for v in params.values():
        if type(v) in _PLAIN:
            a = abs(v)
        elif type(v) is int and abs(v) <= _EXACT_INT:
            a = abs(float(v))
        else:
            return False
        if a > m:
            m = a
    return m == 0 or 1 <= m < 2


@scale_free({"eigenvalue": 1}, vary_param_rates=True)
def _search(lattice: Lattice, over, q=None, region=None, *, n_scan=400, n_grid=40, mass=None, **params):
    """:func:`find_exceptional_points` in scaled units (:func:`~oddbands._scale.scale_free`)."""
    _refuse_scanned_values(over, params)
    if over != "mass" and (over == "gamma" or "gamma" in params):  # varying the mass needs no mass=; gamma does
        from ..inertia import needs_mass  # (only where it can object: the one-point call skips the import)
        needs_mass("find_exceptional_points", mass, {**params, "gamma": 0} if over == "gamma" else params)
    if mass is not None or over == "mass":
        from ..inertia import inertial_exceptional_points
        return inertial_exceptional_points(lattice, over, q, region, n_scan, mass=mass, **params)
    names = (over,) if isinstance(over, str) else tuple(over)
    real = lattice_facts(lattice).real  # by identity: no hash of the lattice per call
    if len(names) == 1:
        if real:
            return _find_1d(lattice, names[0], q, region, n_scan, params)
        # complex in general, but maybe real all along this scan (a mirror line of the zone):
        # then its EPs have codimension 1 there and the sign-change scan finds them
        found = _find_1d(lattice, names[0], q, region, n_scan, params, only_if_real=True)
        if found is not None:
            return found
        msg = (f"the characteristic polynomial of {lattice.name!r} is complex (no inversion symmetry): its EPs "
               f"have codimension 2, so a scan of the single coordinate {names[0]!r} crosses none "
               f"generically. Search a plane: find_exceptional_points(lattice, ('qx', 'qy'), ...) over the "
               f"zone, or a pair of constants, e.g. ({names[0]!r}, '<another constant>') with a box region.")
        warnings.warn(msg, CodimensionWarning, stacklevel=2)
        return _ep_dataset(lattice, names, [], {"message": msg, "rejected": "[]"})
    if len(names) != 2:
        raise ValueError(f"over must be one name or a pair of names, got {over!r}")
    if real:
        msg = (f"the characteristic polynomial of {lattice.name!r} is real (single site or inversion "
               f"symmetric): its EPs have codimension 1 and form lines in the {names} plane, not points. "
               f"Use ep_contour for the lines in (qx, qy), or scan one coordinate.")
        warnings.warn(msg, CodimensionWarning, stacklevel=2)
        return _ep_dataset(lattice, names, [], {"message": msg, "rejected": "[]"})
    return _find_2d(lattice, names, q, region, n_grid, params)


# the search itself, unscaled, as functools.wraps would expose it (inspect.signature and
# the tests read it): the front door above is the scale_free wrapper's shortcut
find_exceptional_points.__wrapped__ = _search.__wrapped__
