"""Lines of a search plane on which the discriminant is real, and the EPs on them.

A symmetry (a mirror line of the zone) can make a complex characteristic polynomial real
on a line. There the EPs have winding 0 (Im Disc vanishes to second order across the
line), so neither the winding search nor Newton on (Re, Im) finds them reliably: they
are the sign changes of the real Disc along the line, found by a scan and Brent's method.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np


def _snap_to_real_line(u, pair_disc, floor, denominators=(2, 3, 4, 6, 12)):
    """Refine a zero that lies on a line of the plane where the discriminant is real.

    A symmetry (e.g. a mirror line of the zone) can make the characteristic polynomial
    real on a line; there Im Disc vanishes *quadratically* across the line, the zero is
    not simple (winding 0) and Newton stalls ~sqrt(ε) off the line. If a coordinate
    (in the unit box) is within 1e-5 of a simple fraction and Im Disc vanishes to
    round-off along that line, solve Re Disc = 0 on the line by Brent's method instead."""
    from scipy import optimize  # here, not at import: scipy.optimize costs ~0.4 s to load
    for axis in (0, 1):
        for den in denominators:
            c = np.round(u[axis] * den) / den
            if abs(c - u[axis]) > 1e-5:
                continue
            v = u.copy()
            v[axis] = c
            other = 1 - axis

            def on_line(t, v=v, other=other):
                w = v.copy()
                w[other] = v[other] + t
                return pair_disc(w)

            probes = [on_line(t) for t in (-1e-3, 0.0, 1e-3)]
            if max(abs(z.imag) for z in probes) > 1e3 * floor:
                continue
            a, b = -1e-3, 1e-3
            ga, gb = on_line(a).real, on_line(b).real
            if ga * gb > 0:
                continue
            t = optimize.brentq(lambda t: on_line(t).real, a, b, xtol=1e-16, rtol=4 * np.finfo(float).eps)
            v[other] += t
            return v
    return u


#: A grid cell is searched further when the linear model's zero lies within this many

def _real_lines(F, denominators=(2, 3, 4, 6, 12)):
    """Lines u[axis] = c (c a simple fraction, the candidates of :func:`_snap_to_real_line`)
    of the unit box on which F is real: |Im F| <= 1e-9 |F| at five points of the line
    (on a line where it is complex, Im F / |F| is O(1) at generic points)."""
    cs = sorted({Fraction(m, d) for d in denominators for m in range(d + 1)})
    probes = (0.0731, 0.2419, 0.4877, 0.6613, 0.9137)
    lines = []
    for axis in (0, 1):
        for c in cs:
            U = np.zeros((len(probes), 2))
            U[:, axis], U[:, 1 - axis] = float(c), probes
            vals = F(U)
            if all(abs(v.imag) <= 1e-9 * abs(v) for v in vals):
                lines.append((axis, float(c)))
    return lines


def _line_roots(F_many, F, lines, n):
    """Sign changes of the real F along each real line (``n`` steps of the batched
    ``F_many``), refined by Brent's method on the stable ``F``: the EPs on those lines,
    where F does not wind (Im F vanishes there to second order across the line)."""
    from scipy import optimize  # here, not at import: scipy.optimize costs ~0.4 s to load
    out = []
    for axis, c in lines:
        def g(t, axis=axis, c=c):
            u = [0.0, 0.0]
            u[axis], u[1 - axis] = c, t
            return float(F(tuple(u)).real)

        ts = np.linspace(0.0, 1.0, n + 1)
        U = np.zeros((n + 1, 2))
        U[:, axis], U[:, 1 - axis] = c, ts
        vals = F_many(U).real
        for a, b, ga, gb in zip(ts[:-1], ts[1:], vals[:-1], vals[1:]):
            if ga * gb < 0:
                # the batched values' sign can be off right next to the EP: bracket with the
                # stable F, on a finer grid of the neighbourhood if need be
                sub = np.linspace(max(a - (b - a), 0.0), min(b + (b - a), 1.0), 13)
                gs = [g(x) for x in sub]
                k = next((k for k in range(12) if gs[k] * gs[k + 1] <= 0), None)
                if k is None:
                    continue
                t = sub[k] if gs[k] == 0 else optimize.brentq(g, sub[k], sub[k + 1], xtol=1e-16,
                                                              rtol=4 * np.finfo(float).eps, maxiter=200)
                u = np.zeros(2)
                u[axis], u[1 - axis] = c, t
                out.append(u)
    return out
