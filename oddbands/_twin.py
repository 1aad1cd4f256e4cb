r"""Plain-Python twins of numba kernels: the same source run by Python with numba's arithmetic,
bit for bit, so that a fresh process's few small calls need not import numba (~0.5-1 s).

Run as Python, numba source differs from its compiled self in a few operations; the twin
rewrites them (in the function's syntax tree) or binds shims, so each gives numba's bits:

- ``a / b``: numba (``error_model="numpy"``) gives IEEE inf/NaN for a real division by zero
  where Python raises, and divides complex numbers by CPython's algorithm (``_Py_c_quot``)
  where numpy scalars use Smith's with a reciprocal: :func:`div`;
- ``x ** n`` with a literal integer n >= 0: numba multiplies (binary powering, ``1 * x * x``
  for n = 2) for a real x, Python calls the C library's ``pow``: :func:`ipow`; a complex x
  only for n = 2 (numba: ``z * z``; any other complex power is ``numba_cpow``, not reproduced:
  :func:`ipow` raises);
- ``x ** y`` with an exponent that is a float by its syntax (a float literal, a ``/``, or an
  arithmetic expression with a float literal, e.g. ``0.5 * (m - 1)``): the C library's
  ``pow`` in both (:func:`fpow`, NaN where Python would return a complex number);
- ``math.hypot``: numba calls the C library's ``hypot`` (as numpy's), Python rounds its own
  way; ``math.sqrt``/``sin``/``cos`` of a bad argument: NaN in numba, ValueError in Python;
- ``cmath.sqrt``: numba uses NumPy's ``npy_csqrt`` algorithm (Algorithm 312), CPython its own:
  :func:`csqrt`, a transcription of numba's ``cmathimpl.sqrt_impl``.

Sums, products and comparisons of floats and complex numbers (numpy scalars or Python's) are
the same IEEE operations in the same order (no fastmath, so no fused multiply-add), and
``min``/``max`` follow Python's rule in numba too. Tests compare each twin with the compiled
kernel bit for bit (tests/test_realkernel.py).

These the twin refuses when it is built (:class:`TwinError`, so the caller takes the
compiled route), because Python and numba differ there: ``//`` and ``%`` (inf/NaN against
ZeroDivisionError), a power with a negative or an integer-variable exponent (numba's
``1 / x**n`` and its integer powering loop against ``pow``), ``math``/``cmath`` functions
other than the ones above (``log(0)`` is -inf in numba, ``exp(1000)`` inf: Python raises),
and a function whose source file no longer compiles to the code it runs (edited on disk
after import: the twin would be of other code than numba compiles). Builtins (``int``,
``round``, ``abs``, ``min``…) and numpy calls are not checked: a kernel that uses a new one
needs a case in the bit-for-bit tests (tests/test_realkernel.py, tests/test_twin.py).
"""
from __future__ import annotations

import ast
import inspect
import math
import sys
import textwrap
import types
from pathlib import Path

import numpy as np

__all__ = ["python_twins", "TwinError", "div", "ipow", "fpow", "csqrt"]


class TwinError(ValueError):
    """A construct the twin would not compute with numba's bits (module docstring)."""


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
    """``x ** n`` for a literal integer ``n`` >= 0: numba's unrolled binary powering for a real
    x; ``z * z`` for a complex z and n = 2 (numba's square), any other complex power raises
    :class:`TwinError` (numba calls ``numba_cpow``)."""
    if isinstance(x, complex):  # np.complex128 is a complex too
        if n == 2:
            return x * x
        raise TwinError(f"complex ** {n}: numba's numba_cpow is not reproduced by the Python twin")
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
for _name in ("sqrt", "sin", "cos"):  # the others are refused (MATH_NAMES)
    setattr(MATH, _name, _nan_on_domain_error(getattr(math, _name)))
CMATH = types.SimpleNamespace(sqrt=csqrt)
#: the ``math``/``cmath`` names a twin may use: their Python form above gives numba's values
#: (the C library's, IEEE constants, NaN for a bad argument); any other name is refused
MATH_NAMES = frozenset({"sqrt", "sin", "cos", "hypot", "isfinite", "isnan", "isinf", "inf", "nan", "pi",
                        "copysign", "fabs"})
CMATH_NAMES = frozenset({"sqrt"})


def _surely_float(node):
    """True if the expression is a float by its syntax alone: a float literal, a true
    division, or +, -, * with such an operand (then numba's ``**`` is the C library's pow)."""
    if isinstance(node, ast.Constant):
        return type(node.value) is float
    if isinstance(node, ast.BinOp):
        if isinstance(node.op, ast.Div):
            return True
        if isinstance(node.op, (ast.Add, ast.Sub, ast.Mult)):
            return _surely_float(node.left) or _surely_float(node.right)
    return False


class _Rewrite(ast.NodeTransformer):
    """``a / b`` -> ``_div(a, b)``, ``a ** n`` -> ``_ipow(a, n)`` (literal int n >= 0) or
    ``_fpow(a, b)`` (a float exponent), augmented assignments alike; raises :class:`TwinError`
    for what the module docstring lists as refused."""

    def __init__(self, where):
        self.where = where

    def _refuse(self, node, what):
        raise TwinError(f"{self.where}, line {getattr(node, 'lineno', '?')}: {what} is not reproduced "
                        f"bit for bit by the Python twin (oddbands._twin); use the compiled kernel")

    def _call(self, op, left, right):
        if isinstance(op, ast.Div):
            name = "_div"
        elif isinstance(op, ast.Pow):
            if isinstance(right, ast.Constant) and type(right.value) is int and right.value >= 0:
                name = "_ipow"
            elif _surely_float(right):
                name = "_fpow"
            else:
                self._refuse(right, f"the power ** {ast.unparse(right)} (negative or not a float by its syntax)")
        elif isinstance(op, (ast.FloorDiv, ast.Mod)):
            self._refuse(left, "'//' or '%'")
        else:
            return None
        return ast.Call(ast.Name(name, ast.Load()), [left, right], [])

    def visit_Attribute(self, node):
        self.generic_visit(node)
        if isinstance(node.value, ast.Name) and node.value.id in ("math", "cmath"):
            allowed = MATH_NAMES if node.value.id == "math" else CMATH_NAMES
            if node.attr not in allowed:
                self._refuse(node, f"{node.value.id}.{node.attr}")
        return node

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
    compiled = {}
    for name in names:
        fn = getattr(module, name)
        fn = getattr(fn, "py_func", fn)
        where = f"{module.__name__}.{name}"
        _check_same_code(fn, where, compiled)
        tree = _Rewrite(where).visit(ast.parse(textwrap.dedent(inspect.getsource(fn))))
        exec(compile(ast.fix_missing_locations(tree), f"<python twin of {where}>", "exec"), glob)
    return {name: glob[name] for name in names}


def _check_same_code(fn, where, compiled):
    """Refuse a function whose source file (read now, as :func:`inspect.getsource` does) no
    longer compiles to ``fn``'s code (what numba compiles, from import): the file was edited
    or reinstalled since. The whole file is compiled (``compiled``: per file, once), as
    CPython compiles a call on an imported module's name differently from one in a fragment."""
    code = fn.__code__
    path = code.co_filename
    if path not in compiled:
        compiled[path] = compile(Path(path).read_text(), path, "exec")
    stack = [compiled[path]]
    while stack:
        c = stack.pop()
        if c.co_qualname == code.co_qualname and c.co_firstlineno == code.co_firstlineno:
            if all(getattr(c, a) == getattr(code, a) for a in ("co_code", "co_consts", "co_names", "co_varnames")):
                return
            break
        stack += [k for k in c.co_consts if isinstance(k, types.CodeType)]
    raise TwinError(f"{where}: its source file changed since import; no Python twin")
