r"""Edge instabilities, open-boundary spectra and the non-Hermitian skin effect of strips.

**Edge threshold.** A strip is linearly unstable when some mode grows,
:math:`\min_{q_\parallel, n}\mathrm{Re}\,\lambda_n(q_\parallel) < 0` (``conventions`` item 4;
with both edges free the two translations at :math:`q_\parallel = 0` are exact zeros and
excluded; a clamped edge removes them, and then nothing is excluded).
:func:`edge_threshold` finds the smallest value of a scalar t along a parameter family at
which that happens, the unstable :math:`q_\parallel`, and whether the mode lives at the
edges; ``width=None`` extrapolates to the semi-infinite edge.

The open-boundary spectra and the skin effect of strips are in :mod:`oddbands.skin`
(:func:`open_spectrum`, :func:`spectral_winding` are re-exported here).
"""
from __future__ import annotations

import json

import numpy as np
import xarray as xr
from scipy import optimize

from . import conventions
from .lattice import Lattice
from .skin import open_spectrum, spectral_winding  # noqa: F401 (re-exported: their home was here)
from .strips import Strip, edge_weights, strip, strip_eigvals, strip_matrix

__all__ = ["edge_threshold", "bulk_threshold", "strip_min_re", "spectral_winding", "open_spectrum", "WIDTHS",
           "STABLE_RTOL"]

#: Widths (cells) for the extrapolation to the semi-infinite edge.
WIDTHS = (6, 12, 24)
#: Unstable when min Re λ < -STABLE_RTOL max|λ| (the translations are zero to round-off).
STABLE_RTOL = 1e-10
#: A mode is edge-localised when this fraction of its weight is within the edge depth.
LOCALISED = 0.5


def _symmetric_zone(s, params):
    """True when the spectrum is even in q_par (real characteristic polynomial), checked at
    two generic points to round-off: then [0, π/|T|] covers the zone."""
    q = np.array([0.37, 1.91]) / s.period
    a = strip_eigvals(s, q, **params)
    b = strip_eigvals(s, -q, **params)
    scale = np.abs(a).max()
    for x, y in zip(a, b):
        d = np.abs(x[:, None] - y[None, :])
        r, c = optimize.linear_sum_assignment(d)
        if d[r, c].max() > 1e-8 * scale:
            return False
    return True


def _translations(s):
    """Exact zero modes at q_par = 0: the two rigid translations, present only when both edges
    are free (a clamped edge pins the strip: every q_par = 0 mode is a real mode)."""
    return 2 if tuple(s.edges) == ("free", "free") else 0


def _drop_translations(s, ev):
    """The eigenvalues ``ev`` at q_par = 0 without the translations (the smallest |λ|)."""
    return ev[np.argsort(np.abs(ev))[_translations(s):]]


def strip_min_re(s: Strip, n_q=64, *, q_hint=None, q_min=0.0, **params):
    r"""Least-stable mode of a strip: :math:`\min_{q_\parallel,n}\mathrm{Re}\,\lambda_n`.

    A grid of ``n_q`` points on the zone (half of it when the spectrum is even in
    q_par) plus ``q_hint``, then a bounded scalar minimisation around the best point.
    The two translations at q_par = 0 are excluded (free edges only: a clamped strip has
    none), and so is ``|q_par| < q_min``.

    Returns
    -------
    dict
        ``min_re``, ``q_par``, ``scale`` (max |λ|), ``eigenvalue``.
    """
    X = np.pi / s.period
    half = _symmetric_zone(s, params)
    q = np.linspace(0 if half else -X, X, n_q if half else 2 * n_q - 1)
    if q_hint is not None:
        q = np.unique(np.concatenate([q, np.atleast_1d(np.asarray(q_hint, float))]))
    if q_min > 0:
        q = np.unique(np.concatenate([q[np.abs(q) >= q_min], [q_min, X] if half else [-X, -q_min, q_min, X]]))
    lam = strip_eigvals(s, q, **params)
    scale = float(np.abs(lam).max())
    re = lam.real.copy()
    z = np.flatnonzero(q == 0)
    for k in z:
        re[k, np.argsort(np.abs(lam[k]))[:_translations(s)]] = np.inf
    i = int(np.argmin(re.min(axis=1)))
    best, qb = float(re[i].min()), float(q[i])

    def f(x):
        ev = strip_eigvals(s, [x], **params)[0]
        if x == 0:
            ev = _drop_translations(s, ev)
        return float(ev.real.min())

    step = 2 * X / n_q
    lo, hi = max(q[0], qb - step), min(q[-1], qb + step)
    if q_min > 0 and lo < q_min <= qb:
        lo = q_min
    if q_min > 0 and qb <= -q_min < hi:
        hi = -q_min
    if hi > lo:
        res = optimize.minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6 * X})
        if res.fun < best:
            best, qb = float(res.fun), float(res.x)
    ev = strip_eigvals(s, [qb], **params)[0]
    if qb == 0:
        ev = _drop_translations(s, ev)
    return {"min_re": best, "q_par": qb, "scale": scale, "eigenvalue": complex(ev[np.argmin(ev.real)])}


def _check_family(family, t):
    p = family(t)
    if not isinstance(p, dict):
        raise TypeError(f"family must map a number to a dict of parameters, got {type(p).__name__}")
    return p


def _bracket(bracket):
    """(low, high) as floats: two finite real numbers with low < high, else a ValueError."""
    what = f"bracket must be a pair (low, high) of real numbers, got {bracket!r}"
    if isinstance(bracket, (str, bytes)) or not hasattr(bracket, "__len__") or len(bracket) != 2:
        raise ValueError(what)
    if any(isinstance(v, (str, bytes, bool, np.bool_)) for v in bracket):
        raise ValueError(what)  # True is not a number of the activity, and "3" is never parsed
    try:
        a, b = (float(v) for v in bracket)
    except (TypeError, ValueError):
        raise ValueError(what) from None
    if not (np.isfinite(a) and np.isfinite(b)):
        raise ValueError(f"bracket must be finite, got {bracket!r}")
    if not b > a:
        raise ValueError(f"bracket must be (low, high) with low < high, got {bracket!r}")
    return a, b


def _first_crossing(g, bracket, n_scan, xtol):
    """Smallest root of a continuous g on [a, b] with g(a) >= 0: a scan, then Brent."""
    a, b = _bracket(bracket)
    ts = np.linspace(a, b, n_scan)
    prev_t, prev_g = ts[0], g(ts[0])
    if prev_g < 0:
        raise ValueError(f"already linearly unstable at the bracket's lower end t = {a}: lower it")
    for t in ts[1:]:
        gt = g(t)
        if gt < 0:
            return optimize.brentq(g, prev_t, t, xtol=xtol, rtol=4 * np.finfo(float).eps)
        prev_t, prev_g = t, gt
    raise ValueError(f"linearly stable throughout the bracket {bracket!r}: raise its upper end")


def bulk_threshold(lattice: Lattice, family, bracket, *, n_scan=9, xtol=1e-10, n=48):
    r"""Smallest t in ``bracket`` at which the infinite lattice (:func:`oddbands.stability`)
    is linearly unstable along ``family``; a dict with ``value``, ``qx``, ``qy``."""
    from .spectra import stability

    def g(t):
        st = stability(lattice, n=n, **_check_family(family, t))
        return float(st.min_re) + STABLE_RTOL * float(st.max_abs)

    t = _first_crossing(g, bracket, n_scan, xtol)
    st = stability(lattice, n=n, **family(t + 10 * xtol))
    return {"value": t, "error": xtol, "qx": float(st.qx), "qy": float(st.qy)}


def _local_min_re(s, q0, step, params, q_min=0.0):
    """min Re λ over q_par in [q0 - step, q0 + step] (bounded scalar search), and where."""
    X = np.pi / s.period

    def f(x):
        ev = strip_eigvals(s, [x], **params)[0]
        if abs(x) < 1e-12 * X:
            ev = _drop_translations(s, ev)
        return float(ev.real.min())

    lo, hi = max(-X, q0 - step), min(X, q0 + step)
    if q_min > 0:
        lo, hi = (max(lo, q_min), hi) if q0 > 0 else (lo, min(hi, -q_min))
    res = optimize.minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6 * X})
    best = min((f(q0), q0), (float(res.fun), float(res.x)))
    return best


def _threshold_at(s, family, bracket, n_q, n_scan, xtol, q_hint=None, q_min=0.0):
    def g(t):
        r = strip_min_re(s, n_q, q_hint=q_hint, q_min=q_min, **_check_family(family, t))
        return r["min_re"] + STABLE_RTOL * r["scale"]

    a, b = _bracket(bracket)
    for _ in range(3):
        # the scan finds the first unstable sample and its mode; Brent then follows that
        # mode only (a local search in q_par); a full check below t* guards against another
        # mode going unstable first (then the bracket shrinks and it repeats)
        ts = np.linspace(a, b, n_scan)
        if g(ts[0]) < 0:
            raise ValueError(f"already linearly unstable at the bracket's lower end t = {a}: lower it")
        hit = None
        for t0, t1 in zip(ts, ts[1:]):
            r = strip_min_re(s, n_q, q_hint=q_hint, q_min=q_min, **_check_family(family, t1))
            if r["min_re"] + STABLE_RTOL * r["scale"] < 0:
                hit = (t0, t1, r)
                break
        if hit is None:
            raise ValueError(f"linearly stable throughout the bracket {bracket!r}: raise its upper end")
        t0, t1, r = hit
        step = 2 * np.pi / s.period / n_q
        state = {"q": r["q_par"]}

        def h(t):
            m, q = _local_min_re(s, state["q"], step, family(t), q_min)
            state["q"] = q
            return m + STABLE_RTOL * r["scale"]

        if h(t1) >= 0 or h(t0) < 0:
            t = _first_crossing(g, (t0, t1), 3, xtol)  # the mode moved: fall back to full scans
        else:
            t = optimize.brentq(h, t0, t1, xtol=xtol, rtol=4 * np.finfo(float).eps)
        if g(t - 2 * xtol) >= 0:
            break
        a, b = t0, t
    # just above the threshold the growing mode is resolved; report where and what it is
    params = family(t + 10 * xtol)
    r = strip_min_re(s, n_q, q_hint=q_hint, q_min=q_min, **params)
    lam, right, _ = _eig_vectors(s, r["q_par"], params)
    zero = np.abs(lam) <= 1e-12 * r["scale"] if _translations(s) else np.zeros(lam.shape, bool)
    band = int(np.argmin(np.where(zero, np.inf, lam.real)))
    weight, xi = edge_weights(s, right[None])
    # the criterion's tolerance moves t* by STABLE_RTOL max|λ| / |d min Re λ / dt|
    dt = 1e-4 * max(1.0, abs(t))
    m1 = _local_min_re(s, r["q_par"], 2 * np.pi / s.period / n_q, family(t + dt))[0]
    slope = abs(m1 + STABLE_RTOL * r["scale"]) / dt
    r["offset"] = STABLE_RTOL * r["scale"] / slope if slope > 0 else dt
    return t, r, weight[0, :, band], float(xi[0, band])


def _eig_vectors(s, q, params):
    from .spectra import eig_sorted

    lam, right, left = eig_sorted(strip_matrix(s, [q], **params), vectors=True)
    return lam[0], right[0], left[0]


def edge_threshold(lattice: Lattice, direction, family, bracket, width=None, *, edges="free", widths=None,
                   beam_cut=True, n_q=48, n_scan=9, xtol=1e-9):
    r"""Smallest activity at which a strip of ``lattice`` becomes linearly unstable.

    Parameters
    ----------
    lattice : Lattice
    direction : {"zigzag", "armchair"} or pair of int
        As for :func:`oddbands.strip`.
    family : callable
        ``t -> {parameter: value}``, e.g. ``lambda t: dict(k1=9.6, k2=0.4, ko1=t, ko2=-t/6)``.
    bracket : (float, float)
        The strip must be stable at the lower end; the smallest crossing above it is found
        (a scan of ``n_scan`` points, then Brent's method to ``xtol``). The error adds the
        shift of t* by the instability criterion's tolerance (``STABLE_RTOL``).
    width : int or None
        A strip of that many cells, or None: the semi-infinite edge, extrapolated from
        the strips of ``widths`` cells.
    edges : {"free", "clamped"} or pair
    widths : three increasing ints, optional
        Widths for ``width=None``; default ``(w0, 2 w0, 4 w0)`` with w0 the smallest width
        (at least ``WIDTHS[0]``) whose beam cut leaves half of the zone.
    beam_cut : bool
        For ``width=None``: ignore modes with wavelengths longer than the strip's width,
        :math:`|q_\parallel| < 2\pi/(W w)`. Those are whole-strip (beam) modes, which a
        long strip of any width can have (its bending couples to stretching through the
        odd moduli) but a semi-infinite edge cannot: the limit W → ∞ at fixed q_par removes
        them. A fixed ``width`` keeps every mode.

    Returns
    -------
    xarray.Dataset
        ``value`` (the threshold t*), ``error``, ``q_par`` (the unstable wavevector along
        T̂, in [−π/|T|, π/|T|]), ``edge_weight`` (edge: lower, upper; of the growing mode
        just above t*), ``edge_localised`` (total edge weight ≥ ``LOCALISED``),
        ``localisation_length``, ``eigenvalue``; for ``width=None`` also
        ``value_by_width`` and ``q_par_by_width`` on dim ``width``.

    Notes
    -----
    Extrapolation: with widths W1 < W2 < W3 and thresholds t1, t2, t3, a geometric
    sequence (ratio r = (t3 - t2)/(t2 - t1) in (0, 1)) is extrapolated by Aitken's formula,
    error the size of the correction. An edge mode at fixed q_par converges exponentially
    (the edges couple through :math:`e^{-Ww/\xi}`: r ≪ 1); a long-wavelength edge mode
    whose threshold falls as q_par → 0 is limited by the beam cut and converges slowly
    (r ~ 1/2: a larger error). Anything else returns t3 with the spread as its error.
    When the widest strip's minimum sits at the beam cut (the threshold still falling
    toward long wavelengths), the limit q_par -> 0 of the edge-localised mode itself is
    taken instead (:func:`_long_wave_limit`: fixed-q_par thresholds at ``LONG_WAVE_Q`` on
    the widest strip, a fit in q²; ``value_by_q`` on dim ``q_sample``; ``q_par`` = 0).
    """
    if width is not None:
        s = strip(lattice, direction, width, edges)
        t, r, w, xi = _threshold_at(s, family, bracket, n_q, n_scan, xtol)
        return _result(s, t, xtol + r["offset"], r, w, xi, {})
    ws = _widths(lattice, direction, edges, widths)
    vals, qs, last = [], [], None
    for wdt in ws:
        s = strip(lattice, direction, wdt, edges)
        q_min = 2 * np.pi / (wdt * s.cell_width) if beam_cut else 0.0
        if q_min >= np.pi / s.period:
            raise ValueError(f"width {wdt} is too narrow for the beam cut (wavelengths up to the width "
                             f"{wdt * s.cell_width:.3g} fill the zone): use wider strips")
        t, r, w, xi = _threshold_at(s, family, bracket, n_q, n_scan, xtol,
                                    q_hint=None if last is None else [last, -last], q_min=q_min)
        vals.append(t), qs.append(r["q_par"])
        last = r["q_par"]
    xtol = xtol + r["offset"]  # the widest strip's criterion offset joins the bisection tolerance
    value, err, how = _extrapolate(vals, xtol)
    long_wave = None
    if beam_cut and abs(abs(qs[-1]) - q_min) <= 1e-3 * q_min:
        # the widest strip's least-stable mode sits at the beam cut: the edge's threshold falls
        # toward long wavelengths, where a strip's own (beam) modes hide it; follow the
        # edge-localised mode itself at a few fixed q_par below the cut and take q_par -> 0
        s_mid = strip(lattice, direction, ws[1], edges)
        value, err, q_lw, t_lw, (_, lam_last, w, xi) = _long_wave_limit(s, s_mid, family, bracket, n_scan, xtol)
        how = ("long-wavelength limit: fixed-q_par thresholds of the edge-localised mode on the widest strip, "
               "t0 + c q^2 + d q^4 at q_par -> 0; error: the quartic term's effect, the next narrower strip, xtol")
        r = {**r, "q_par": 0.0, "eigenvalue": lam_last}
        long_wave = (q_lw, t_lw)
    ds = _result(s, value, err, r, w, xi, {"extrapolation": how, "beam_cut": int(bool(beam_cut))})
    ds["value_by_width"] = ("width", np.array(vals))
    ds["q_par_by_width"] = ("width", np.array(qs))
    if long_wave is not None:
        ds["value_by_q"] = ("q_sample", long_wave[1], {"long_name": "edge-mode threshold at fixed q_par"})
        ds = ds.assign_coords(q_sample=long_wave[0])
    return ds.assign_coords(width=np.array(ws))


def _widths(lattice, direction, edges, widths):
    """Three increasing widths (cells) for the extrapolation: ``widths`` checked, or by default
    the smallest width whose beam cut leaves half the zone (at least ``WIDTHS[0]``), doubled twice."""
    if widths is None:
        s0 = strip(lattice, direction, 1, edges)
        w0 = max(WIDTHS[0], int(np.ceil(2 * np.pi / (0.5 * np.pi / s0.period) / s0.cell_width)))
        return (w0, 2 * w0, 4 * w0)
    try:
        items = tuple(widths)
    except TypeError:
        raise ValueError(f"widths must be three increasing integers, got {widths!r}") from None
    if not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 1 for v in items):
        # a float width is not rounded silently: 4.5 cells is no strip
        raise ValueError(f"widths must be positive integers (cells across), got {widths!r}")
    ws = tuple(int(v) for v in items)
    if len(ws) != 3 or not all(b > a for a, b in zip(ws, ws[1:])):
        raise ValueError(f"widths must be three increasing integers, got {widths!r}")
    return ws


def _extrapolate(vals, xtol):
    """(value, error, how) of the semi-infinite edge from thresholds at three widths (Notes of
    :func:`edge_threshold`)."""
    t1, t2, t3 = vals
    d21, d32 = t2 - t1, t3 - t2
    ratio = d32 / d21 if d21 != 0 else 0.0
    if abs(d32) <= xtol:
        return t3, 2 * xtol, "converged: the two widest strips agree to xtol"
    if 0 < ratio < 1:
        # geometric convergence (exponential in W for an edge mode): Aitken's limit, error the
        # size of its correction (at least the next term of the series)
        corr = d32 * ratio / (1 - ratio)
        return (t3 + corr, max(abs(corr), abs(d32) * ratio) + xtol,
                f"Aitken (geometric ratio {ratio:.3g} between successive widths); error the correction")
    return t3, max(abs(d32), abs(d21)) + xtol, "not monotone in width: the widest strip, error the spread"


#: q_par / (π/|T|) of the fixed-wavevector thresholds extrapolated to q_par -> 0. Small:
#: for the Fig. 2 armchair edge t(q) - t(0) follows c q² only below q ~ 0.01 π/|T| (at
#: q = π/(32|T|)..π/(128|T|) a quartic fit is off by 2e-5).
LONG_WAVE_Q = (1 / 256, 1 / 512, 1 / 1024)


def _edge_threshold_at_q(s, family, bracket, q, n_scan, xtol):
    r"""Smallest t at which an edge-localised mode (edge weight ≥ ``LOCALISED``) at the
    fixed wavevector ``q`` has Re λ < 0 (a scan, then Brent); and that mode's weights."""
    def modes(t):
        lam, right, _ = _eig_vectors(s, q, family(t))
        w, xi = edge_weights(s, right[None])
        loc = w[0].sum(axis=0) >= LOCALISED
        return lam, loc, w[0], xi[0]

    def g(t):
        lam, loc, _, _ = modes(t)
        if not loc.any():
            return np.inf
        return float(lam.real[loc].min()) + STABLE_RTOL * float(np.abs(lam).max())

    a, b = _bracket(bracket)
    ts = np.linspace(a, b, 4 * n_scan)
    prev = ts[0]
    for t in ts[1:]:
        if g(t) < 0:
            t = optimize.brentq(g, prev, t, xtol=xtol, rtol=4 * np.finfo(float).eps)
            lam, loc, w, xi = modes(t + 10 * xtol)
            band = int(np.argmin(np.where(loc, lam.real, np.inf)))
            return t, complex(lam[band]), w[:, band], float(xi[band])
        prev = t
    raise ValueError(f"no edge-localised mode at q_par = {q:.4g} goes unstable in the bracket {bracket!r}")


def _long_wave_limit(s_wide, s_mid, family, bracket, n_scan, xtol):
    r"""The edge-mode threshold as q_par -> 0: fixed-q thresholds t(q) of the edge-localised
    mode on the widest strip at ``LONG_WAVE_Q``, fitted by :math:`t_0 + c q^2 + d q^4` (t is
    even in q and smooth at an edge mode's q -> 0). Error: the change of t_0 when the
    quartic term is dropped (the two smallest q, a quadratic), plus the change from the
    next narrower strip at the smallest q, plus the root tolerance."""
    X = np.pi / s_wide.period
    qs = X * np.array(LONG_WAVE_Q)
    res = [_edge_threshold_at_q(s_wide, family, bracket, q, n_scan, xtol) for q in qs]
    ts = np.array([r[0] for r in res])
    q2 = qs ** 2
    t0 = np.linalg.solve(np.stack([np.ones(3), q2, q2 ** 2], axis=1), ts)[0]
    t0_quad = ts[2] - (ts[1] - ts[2]) / (q2[1] - q2[2]) * q2[2]
    t_mid = _edge_threshold_at_q(s_mid, family, bracket, qs[-1], n_scan, xtol)[0]
    err = abs(t0 - t0_quad) + abs(ts[-1] - t_mid) + 2 * xtol
    return t0, err, qs, ts, res[-1]


def _result(s, t, err, r, w, xi, extra):
    attrs = {"strip": json.dumps(s.describe()), "lattice": s.lattice.name, "direction": list(s.direction),
             "edges": " ".join(s.edges), "conventions": conventions.CONVENTIONS_VERSION,
             "criterion": f"min Re λ < -{STABLE_RTOL} max|λ| over q_par"
                          + (", translations at q_par = 0 excluded" if _translations(s) else ""),
             **extra}
    return xr.Dataset(
        {"value": ((), float(t), {"long_name": "threshold t*"}),
         "error": ((), float(err)),
         "q_par": ((), float(r["q_par"]), {"long_name": "unstable wavevector along T", "units": "1/a"}),
         "period": ((), s.period),
         "edge_weight": (("edge",), np.asarray(w, float)),
         "edge_localised": ((), bool(np.sum(w) >= LOCALISED)),
         "localisation_length": ((), float(xi), {"units": "a"}),
         "eigenvalue": ((), complex(r["eigenvalue"]), {"long_name": "least-stable λ just above t*"})},
        coords={"edge": ["lower", "upper"]}, attrs=attrs)


#: names that moved to :mod:`oddbands.skin`; importable from here for one release
_MOVED_TO_SKIN = ("open_matrix", "winding_by_roots", "DENSE_LIMIT")


def __getattr__(name):
    if name in _MOVED_TO_SKIN:
        import warnings

        from . import skin

        warnings.warn(f"oddbands.edges.{name} moved to oddbands.skin.{name}; the old name goes in the next release",
                      DeprecationWarning, stacklevel=2)
        return getattr(skin, name)
    raise AttributeError(f"module 'oddbands.edges' has no attribute {name!r}")
