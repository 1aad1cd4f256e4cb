r"""Plain-Python twins of numba kernels: the same source run by Python with numba's arithmetic,
bit for bit, so that a fresh process's few small calls need not import numba (~0.5-1 s).

Run as Python, numba source differs from its compiled self in a few operations; the twin
rewrites them (in the function's syntax tree) or binds shims, so each gives numba's bits:

- ``a / b``: numba (``error_model="numpy"``) gives IEEE inf/NaN for a real division by zero
  where Python raises, and divides complex numbers by CPython's algorithm (``_Py_c_quot``)
  where numpy scalars use Smith's with a reciprocal: :func:`div`;
- ``x ** n`` with a literal integer n: numba multiplies (binary powering, ``1 * x * x`` for
  n = 2), Python calls the C library's ``pow``: :func:`ipow`; other powers are ``pow`` in
  both (:func:`fpow`, NaN where Python would return a complex number);
- ``math.hypot``: numba calls the C library's ``hypot`` (as numpy's), Python rounds its own
  way; ``math.sqrt``/``sin``/``cos`` of a bad argument: NaN in numba, ValueError in Python;
- ``cmath.sqrt``: numba uses NumPy's ``npy_csqrt`` algorithm (Algorithm 312), CPython its own:
  :func:`csqrt`, a transcription of numba's ``cmathimpl.sqrt_impl``.

Sums, products and comparisons of floats and complex numbers (numpy scalars or Python's) are
the same IEEE operations in the same order (no fastmath, so no fused multiply-add), and
``min``/``max`` follow Python's rule in numba too. Tests compare each twin with the compiled
kernel bit for bit (tests/test_realkernel.py); a construct outside this list is not covered.
"""
from __future__ import annotations

import ast
import inspect
import math
import sys
import textwrap
import types

import numpy as np

__all__ = ["python_twins", "div", "ipow", "fpow", "csqrt"]


def div(a, b):
    """``a / b`` as numba computes it (module docstring)."""
    if isinstance(a, complex) or isinstance(b, complex):  # np.complex128 is a complex too
        a, b = complex(a), complex(b)
        abr, abi = abs(b.real), abs(b.imag)
        if abr >= abi:
            if abr == 0.0:
                raise ZeroDivisionError("complex division by zero")  # numba raises too
            ratio = b.imag / b.real
            denom = b.real + b.imag * ratio
            return complex((a.real + a.imag * ratio) / denom, (a.imag - a.real * ratio) / denom)
        if abi >= abr:
            ratio = b.real / b.imag
            denom = b.real * ratio + b.imag
            return complex((a.real * ratio + a.imag) / denom, (a.imag * ratio - a.real) / denom)
        return complex(math.nan, math.nan)
    a, b = float(a), float(b)
    if b != 0.0:
        return a / b
    with np.errstate(all="ignore"):
        return float(np.float64(a) / b)  # IEEE: ±inf, or NaN for 0/0


def ipow(x, n):
    """``x ** n`` for a literal integer ``n`` >= 0: numba's unrolled binary powering."""
    res, val = 1.0 if isinstance(x, float) else 1, x
    while n:
        if n & 1:
            res = res * val
        n >>= 1
        val = val * val
    return res


def fpow(x, y):
    """``x ** y`` otherwise: the C library's ``pow`` (numba and Python), NaN for a negative
    base and a non-integer exponent (Python would give a complex number)."""
    x, y = float(x), float(y)
    if x < 0.0 and y != math.floor(y):
        return math.nan
    try:
        return x ** y
    except (OverflowError, ZeroDivisionError):
        with np.errstate(all="ignore"):
            return float(np.float64(x) ** y)


_THRES = sys.float_info.max / (1.0 + 1.414213562373095048801688724209698079E0)


def csqrt(z):
    """``cmath.sqrt`` as numba computes it (``cmathimpl.sqrt_impl``, NumPy's algorithm)."""
    z = complex(z)
    a, b = z.real, z.imag
    if a == 0.0 and b == 0.0:
        return complex(abs(b), b)
    if math.isinf(b):
        return complex(abs(b), b)
    if math.isnan(a):
        return complex(a, a)
    if math.isinf(a):
        return complex(abs(b - b), math.copysign(a, b)) if a < 0.0 else complex(a, math.copysign(b - b, b))
    scale = abs(a) >= _THRES or abs(b) >= _THRES
    if scale:
        a *= 0.25
        b *= 0.25
    if a >= 0:
        t = _sqrt((a + _hypot(a, b)) * 0.5)
        real, imag = t, div(b, 2 * t)
    else:
        t = _sqrt((-a + _hypot(a, b)) * 0.5)
        real, imag = div(abs(b), 2 * t), math.copysign(t, b)
    return complex(real * 2, imag) if scale else complex(real, imag)


def _hypot(a, b):
    return float(np.hypot(float(a), float(b)))  # the C library's, as numba's


def _nan_on_domain_error(f):
    def g(x):
        try:
            return f(x)
        except ValueError:
            return math.nan
    return g


_sqrt = _nan_on_domain_error(math.sqrt)
MATH = types.SimpleNamespace(**{k: getattr(math, k) for k in dir(math) if not k.startswith("_")})
MATH.hypot = _hypot
for _name in ("sqrt", "sin", "cos", "tan", "log", "acos", "asin"):
    setattr(MATH, _name, _nan_on_domain_error(getattr(math, _name)))
CMATH = types.SimpleNamespace(sqrt=csqrt)


class _Rewrite(ast.NodeTransformer):
    """``a / b`` -> ``_div(a, b)``, ``a ** n`` -> ``_ipow(a, n)`` (literal int n) or
    ``_fpow(a, b)``, augmented assignments alike."""

    @staticmethod
    def _call(op, left, right):
        if isinstance(op, ast.Div):
            name = "_div"
        elif isinstance(op, ast.Pow):
            literal = isinstance(right, ast.Constant) and type(right.value) is int and right.value >= 0
            name = "_ipow" if literal else "_fpow"
        else:
            return None
        return ast.Call(ast.Name(name, ast.Load()), [left, right], [])

    def visit_BinOp(self, node):
        self.generic_visit(node)
        return self._call(node.op, node.left, node.right) or node

    def visit_AugAssign(self, node):
        self.generic_visit(node)
        load = ast.parse(ast.unparse(node.target), mode="eval").body  # the target, read
        call = self._call(node.op, load, node.value)
        return node if call is None else ast.Assign([node.target], call)


def python_twins(module, names, **overrides):
    """{name: twin} of the functions ``names`` of ``module`` (compiled dispatchers: their
    ``py_func``), rewritten as in the module docstring, calling one another's twins; the
    module's other globals as they are, with ``math``, ``cmath`` and ``overrides`` replaced."""
    glob = {**vars(module), "math": MATH, "cmath": CMATH, "_div": div, "_ipow": ipow, "_fpow": fpow,
            **overrides}
    for name in names:
        fn = getattr(module, name)
        fn = getattr(fn, "py_func", fn)
        tree = _Rewrite().visit(ast.parse(textwrap.dedent(inspect.getsource(fn))))
        exec(compile(ast.fix_missing_locations(tree), f"<python twin of {module.__name__}.{name}>", "exec"), glob)
    return {name: glob[name] for name in names}
