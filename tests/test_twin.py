"""oddbands._twin: what it twins gives numba's bits; what it cannot reproduce is refused when
the twin is built (so the caller takes the compiled route), never computed differently.

The reference is numba itself (``error_model="numpy"``, as the package's kernels), on a
scratch module written to a temporary directory."""
import importlib.util
import math
import textwrap

import numpy as np
import pytest

from oddbands import _nearkernel, _twin


def _module(tmp_path, src, name="twin_scratch"):
    path = tmp_path / f"{name}.py"
    path.write_text("import math\nimport cmath\n\n" + textwrap.dedent(src))
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod, path


# each diverges between Python and numba (review 5, F5): numba's value first
REFUSED = {
    "x ** -2": "1 / (x * x)",
    "x ** n": "numba's integer powering loop for an int n, C pow in Python",
    "math.log(x)": "log(0) = -inf in numba, ValueError in Python",
    "math.exp(x)": "exp(1000) = inf in numba, OverflowError in Python",
    "x // n": "inf / NaN in numba for n = 0, ZeroDivisionError in Python",
    "x % n": "NaN in numba for n = 0, ZeroDivisionError in Python",
}


@pytest.mark.parametrize("expr", sorted(REFUSED))
def test_a_construct_the_twin_does_not_reproduce_is_refused_when_it_is_built(tmp_path, expr):
    mod, _ = _module(tmp_path, f"def f(x, n):\n    return {expr}\n")
    with pytest.raises(_twin.TwinError, match="not reproduced"):
        _twin.python_twins(mod, ["f"])


@pytest.mark.parametrize("stmt", ["x **= n", "x //= n", "x %= n"])
def test_an_augmented_assignment_the_twin_does_not_reproduce_is_refused(tmp_path, stmt):
    mod, _ = _module(tmp_path, f"def f(x, n):\n    {stmt}\n    return x\n")
    with pytest.raises(_twin.TwinError, match="not reproduced"):
        _twin.python_twins(mod, ["f"])

def test_what_the_twin_keeps_gives_numbas_bits(tmp_path):
    """Squares and cubes of floats, the square of a complex number (z·z in numba, also at
    z = inf + 1j where 1·z·z would give NaN), a float power, division by zero, sqrt of a
    negative number, cmath.sqrt, hypot: bit for bit the compiled function's."""
    numba = pytest.importorskip("numba")
    src = """
    def real(x, m):
        return x ** 2 + x ** 3 * (1.0 + abs(x)) ** (0.5 * (m - 1)) + math.sqrt(x - 2.0) + math.hypot(x, 0.3)

    def div(x, y):
        return x / y

    def sq(z):
        return z ** 2 + cmath.sqrt(z)
    """
    mod, _ = _module(tmp_path, src)
    tw = _twin.python_twins(mod, ["real", "div", "sq"])
    comp = {n: numba.njit(error_model="numpy")(getattr(mod, n)) for n in tw}
    rng = np.random.default_rng(5)

    def same(a, b):  # bit for bit, but any NaN matches any NaN (its sign is not specified)
        a, b = np.asarray(a), np.asarray(b)
        return a.tobytes() == b.tobytes() or bool(np.all(np.isnan(a) == np.isnan(b)) and np.all(np.isnan(a)))

    for x in [*rng.uniform(-5, 5, 200), 0.0, -0.0, math.inf]:
        with np.errstate(all="ignore"):
            assert same(tw["real"](float(x), 3), comp["real"](float(x), 3)), x
            for y in (0.0, -0.0, float(x)):
                assert same(tw["div"](float(x), y), comp["div"](float(x), y)), (x, y)
    for z in [*(complex(a, b) for a, b in rng.normal(size=(200, 2))), complex(math.inf, 1.0), complex(-0.0, 0.0)]:
        assert same(tw["sq"](z), comp["sq"](z)), z


def test_a_complex_power_other_than_the_square_is_refused():
    # numba computes z ** 3 with numba_cpow (the general power), not binary powering
    assert _twin.ipow(1.5, 3) == 1.5 * 1.5 * 1.5
    with pytest.raises(_twin.TwinError, match="cpow"):
        _twin.ipow(complex(0.3, 0.7), 3)


def test_a_source_file_edited_after_import_is_refused(tmp_path):
    # inspect.getsource reads the file now: the twin would be of other code than numba compiles
    mod, path = _module(tmp_path, "def f(x):\n    return x * 2.0\n")
    assert _twin.python_twins(mod, ["f"])["f"](1.5) == 3.0
    path.write_text(path.read_text().replace("x * 2.0", "x * 3.0"))
    with pytest.raises(_twin.TwinError, match="changed since import"):
        _twin.python_twins(mod, ["f"])


def test_the_near_gamma_route_takes_the_compiled_kernel_when_its_twin_is_refused(monkeypatch):
    pytest.importorskip("numba")

    def refuse(*args, **kwargs):
        raise _twin.TwinError("refused")

    monkeypatch.setattr(_twin, "python_twins", refuse)
    monkeypatch.setattr(_nearkernel, "_KERNELS", {k: v for k, v in _nearkernel._KERNELS.items() if k != "python"})
    monkeypatch.setattr(_nearkernel, "_SPENT", [0])
    assert _nearkernel._kernel(1) is _nearkernel._compiled()
    assert _nearkernel._SPENT == [0]
