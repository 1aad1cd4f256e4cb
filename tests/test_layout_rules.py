"""Rules of the package layout that a reader relies on without checking."""
import ast
import importlib
import pkgutil
import sys
import types
import warnings

import oddbands as ob


def _is_shim(module_info):
    """A deprecated alias (its docstring says so): importing it warns, and it defines nothing."""
    spec = module_info.module_finder.find_spec(module_info.name.rsplit(".", 1)[-1])
    path = spec.origin
    with open(path, encoding="utf-8") as f:
        return (ast.get_docstring(ast.parse(f.read())) or "").startswith("Deprecated")


def _packages():
    """oddbands and every subpackage, each with the names of its direct submodules."""
    out = {}
    todo = [ob]
    while todo:
        pkg = todo.pop()
        subs = []
        for info in pkgutil.iter_modules(pkg.__path__, prefix=f"{pkg.__name__}."):
            if _is_shim(info):
                continue
            subs.append(info.name.rsplit(".", 1)[-1])
            if info.ispkg:
                todo.append(importlib.import_module(info.name))
        out[pkg.__name__] = sorted(subs)
    return out


def test_no_public_name_of_a_package_shadows_one_of_its_submodules():
    # `from .x import x` in a package's __init__ rebinds the attribute `x` from the submodule to
    # the function, so `import pkg.x as m` then gives the function (m.helper -> AttributeError)
    # and the module can only be reached through sys.modules
    packages = _packages()
    assert {"oddbands", "oddbands.exceptional", "oddbands.dynamics", "oddbands.inertia", "oddbands.checks",
            "oddbands.evaluator"} <= set(packages)
    clashes = {}
    for name, subs in packages.items():
        pkg = sys.modules[name]
        public = {n for n in vars(pkg) if not n.startswith("_")} | set(getattr(pkg, "__all__", ()))
        if pkg is ob:
            public |= set(ob._FRONT) | set(ob._DEPRECATED)  # the lazy top-level names
        for sub in sorted(public & set(subs)):
            module = importlib.import_module(f"{name}.{sub}")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                value = getattr(pkg, sub)
            if value is not module:
                clashes[f"{name}.{sub}"] = type(value).__name__
    assert not clashes, f"public names that shadow a submodule of the same name: {clashes}"


def test_every_submodule_imported_by_its_dotted_name_is_the_module():
    # the user-facing form of the rule above: `import a.b.c as m` is the module a/b/c.py
    for name, subs in _packages().items():
        for sub in subs:
            full = f"{name}.{sub}"
            ns = {}
            exec(f"import {full} as m", ns)
            assert isinstance(ns["m"], types.ModuleType) and ns["m"] is sys.modules[full], full


def test_the_polynomial_module_is_reachable_by_its_dotted_name():
    import oddbands.exceptional.polynomial as poly

    assert callable(poly.compiled_matrices) and poly.discriminant is ob.exceptional.discriminant


def test_no_assert_statement_guards_the_library_at_run_time():
    # python -O strips assert statements: a guard written as one vanishes, so invariants are
    # explicit checks raising a named error (doctest strings are not code and are not seen)
    import pathlib

    found = []
    for path in sorted(pathlib.Path(ob.__file__).parent.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        found += [f"{path.name}:{node.lineno}" for node in ast.walk(tree) if isinstance(node, ast.Assert)]
    assert not found, f"assert statements in the library: {found}"
