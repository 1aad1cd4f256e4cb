"""What a claim is (:class:`Claim`), the symbols the transcriptions share, and the helpers
that compare a transcription with a derivation; text is refused, never parsed."""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Callable

import numpy as np
import sympy as sp

from ..symbolic import parameter_symbol


S3 = sp.sqrt(3)
EPS = sp.Matrix([[0, 1], [-1, 0]])
B_, mu_, A_, Ko_ = sp.symbols("B mu A K_o", real=True)
k, ko = parameter_symbol("k"), parameter_symbol("ko")
k1, ko1, k2, ko2 = (parameter_symbol(n) for n in ("k1", "ko1", "k2", "ko2"))
r_ = sp.Symbol("r", real=True)


@dataclass(frozen=True)
class Claim:
    """One printed claim of the paper.

    Attributes
    ----------
    id, reference, statement : str
    reading : str
        Which reading of an ambiguous text is checked ("" if unambiguous).
    printed : callable () -> object
        Builds the printed expression(s), transcribed from the paper.
    verify : callable (printed) -> dict
        Independent derivation; returns ``agrees`` (bool), ``detail``, ``corrected``,
        ``difference`` (a float: the size of the discrepancy, 0 when it agrees).
    """

    id: str
    reference: str
    statement: str
    printed: Callable
    verify: Callable
    reading: str = ""


# -- helpers ------------------------------------------------------------------------
#: A plain word: what a claim that records a reading as a label ("clockwise", "gamma", a panel
#: letter) may be given. It holds no brackets, quotes, dots or underscores, so it cannot be code.
_LABEL = re.compile(r"[A-Za-z0-9 \-]{1,40}")


def _refuse_text(x, where, labels=False):
    """Transcriptions must be sympy objects or numbers: text would be parsed by sympify.

    With ``labels`` (a claim whose printed data holds label fields, compared as labels and
    never parsed) a plain word (:data:`_LABEL`) is accepted; any other text is refused."""
    from ..numeric import ParameterError

    if isinstance(x, (str, bytes)):
        if labels and isinstance(x, str) and _LABEL.fullmatch(x):
            return
        raise ParameterError(f"{where}: give sympy expressions or numbers, not the string {x!r}")
    if isinstance(x, dict):
        for k, v in x.items():
            _refuse_text(v, f"{where}[{k!r}]", labels)
    elif isinstance(x, (list, tuple, set)) or (isinstance(x, np.ndarray) and x.dtype.kind in "USVO"):
        for v in (x.ravel() if isinstance(x, np.ndarray) else x):
            _refuse_text(v, where, labels)


def _has_text(x):
    if isinstance(x, str):
        return True
    if isinstance(x, dict):
        return any(_has_text(v) for v in x.values())
    if isinstance(x, (list, tuple, set)):
        return any(_has_text(v) for v in x)
    return False


def _expr(expr):
    """A sympy object from a sympy object or a number; text is never parsed."""
    from ..numeric import ParameterError

    if isinstance(expr, (str, bytes)):
        raise ParameterError(f"expected a sympy expression or a number, got the string {expr!r}")
    return sp.sympify(expr, strict=True)


def _zero(expr):
    return sp.expand(_expr(expr).rewrite(sp.exp)) == 0


def _is_zero(expr):
    """Whether ``expr`` is identically zero: exact expansion and rational normal form first
    (cheap; a zero they find is a zero), :func:`sympy.simplify` only where they leave something. The verdict
    is that of ``simplify(expr) == 0`` whenever expansion does not settle it."""
    expr = _expr(expr)
    return sp.expand(expr) == 0 or sp.cancel(expr) == 0 or _zero(expr) or sp.simplify(expr) == 0


def _size(expr, symbols, seed=0):
    """Max |expr| over random values of its symbols (a number for 'the size of the difference')."""
    expr = _expr(expr)
    free = sorted(expr.free_symbols, key=str)
    if not free:
        return abs(complex(sp.N(expr)))
    f = sp.lambdify(free, expr, modules=[{"sqrt": np.emath.sqrt}, "numpy"])
    with np.errstate(all="ignore"):  # a pole or overflow at a sample is a size, not a warning
        return float(max(abs(complex(f(*x))) for x in _points(len(free), seed)))


def _points(n, seed=0):
    """The 20 random points in [-2, 2]^n at which :func:`_size` samples (the same every call)."""
    rng = np.random.default_rng(seed)
    return [rng.uniform(-2, 2, n) for _ in range(20)]


#: Digits at which a double-precision "nonzero" is confirmed, and the fraction of the terms'
#: magnitude the high-precision value must exceed to count as nonzero: 50 digits leave a
#: rounding error ~1e-50 of the terms (times a modest cancellation factor), far below 1e-30.
_CONFIRM_DPS, _CONFIRM_REL = 50, 1e-30


def _confirmed_nonzero(d):
    """Whether ``d`` is clearly nonzero at one of :func:`_points` where its double value is
    above :data:`_NONZERO`, evaluated with mpmath at :data:`_CONFIRM_DPS` digits: an identically
    zero difference of large terms rounds to a double "nonzero" (1e9·(1/(√(k²+1)−k) − √(k²+1) − k)
    is ~1e-6 in doubles), never to one larger than 1e-30 of its terms at 50 digits."""
    import mpmath

    free = sorted(d.free_symbols, key=str)
    terms = sp.Add.make_args(sp.expand(d))  # expanded: a product's cancelling factors show
    f = sp.lambdify(free, d, modules=[{"sqrt": np.emath.sqrt}, "numpy"])
    fm = sp.lambdify(free, [d, *terms], modules="mpmath")
    with np.errstate(all="ignore"):
        candidates = [x for x in _points(len(free)) if abs(complex(f(*x))) > _NONZERO]
    with mpmath.workdps(_CONFIRM_DPS):
        for x in candidates:
            try:
                value, *parts = fm(*(mpmath.mpf(float(v)) for v in x))
            except (ZeroDivisionError, ValueError, TypeError):
                return True  # mpmath cannot evaluate it there: keep the double's verdict
            if abs(value) > 0 and abs(value) > _CONFIRM_REL * sum(abs(t) for t in parts):
                return True
    return False


def _result(agrees, detail, corrected="", difference=0.0):
    return {"agrees": bool(agrees), "detail": detail, "corrected": corrected, "difference": float(difference)}


def _compare_entries(printed, derived, labels):
    """Entry-wise comparison of dicts of expressions: (all agree, per-entry text, max size)."""
    bad, size = [], 0.0
    for key in labels:
        nonzero, d_size = _differs(printed[key] - derived[key])
        if nonzero:
            bad.append(key)
            size = max(size, d_size)
    return bad, size


#: A difference this large at random values of its symbols proves it is not identically zero.
_NONZERO = 1e-8


def _differs(d):
    """(d is not identically zero, its size :func:`_size`): zero after exact expansion, or
    nonzero at random values of its symbols (an analytic function vanishing identically
    cannot), settle it; only a difference that is neither is simplified, as before."""
    d = _expr(d)
    if _zero(d):
        return False, 0.0
    size = _size(d, None)
    if size > _NONZERO and (not d.free_symbols or _confirmed_nonzero(d)):
        return True, size
    d = sp.simplify(sp.expand(d))
    return (False, 0.0) if _zero(d) else (True, _size(d, None))
