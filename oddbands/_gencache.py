r"""The disk cache of generated kernel source (:mod:`oddbands.fast` writes the text, this module stores it).

Generated Python source (the fused 2x2 kernel and its numpy twin, the real-form kernels of
:mod:`oddbands._realkernel`) is written once to a cache directory (``$ODDBANDS_CACHE_DIR``,
else ``$XDG_CACHE_HOME/oddbands`` or ``~/.cache/oddbands``), keyed by the lattice's exact
geometry, the package version, ``conventions.CONVENTIONS_VERSION``, the generator's own
source (``fast``, ``_roots2x2``, ``_fastsin``, ``_passes2x2``, ``symbolic``, ``lattice``,
``_exact``, ``accuracy``), the compiler's (``evaluator/bloch``: numba's options and what it
compiles; :func:`_generator_fingerprint`) and sympy's version. Only source is stored, never a pickle, each file stamped with its sha256
(:mod:`oddbands._stamped`) and checked before it runs; an unwritable cache directory falls back
to in-memory compilation. numba's ``cache=True`` keys the machine code by the stored file.
The names are re-exported by :mod:`oddbands.fast` (``fast.generated_module``, ``fast.cache_key``...).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path

from . import _stamped, conventions
from ._cache import cached
from .lattice import Lattice

__all__ = ["cache_dir", "cache_key", "lattice_key", "generated_module", "stored_module"]


def cache_dir():
    """Directory of generated kernels (created on demand); see the module docstring."""
    env = os.environ.get("ODDBANDS_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "oddbands"


@cached(maxsize=1)
def _generator_fingerprint():
    # the generated text, and the constants written into it (the inversion permutation and
    # S of the real form), depend on the generator (fast), on how D(q) is built (symbolic) and
    # on the lattice's geometry helpers (lattice, and _exact where lattice's exact-number
    # helpers live once split out), and on accuracy (PHASE_C of the 2x2 η); the machine code
    # numba caches next to the text also depends on how evaluator/bloch compiles it (its
    # options: error_model, fastmath; which functions are jitted), which numba's own index
    # key (signature, codegen, bytecode) does not hold: all are hashed into every key (a file
    # that does not exist contributes its name only)
    here = Path(__file__).parent
    files = ("fast.py", "_roots2x2.py", "_fastsin.py", "_passes2x2.py", "symbolic.py", "lattice.py", "_exact.py",
             "accuracy.py", "evaluator/bloch.py")
    return hashlib.sha256(b"".join(f.encode() + ((here / f).read_bytes() if (here / f).is_file() else b"")
                                   for f in files)).hexdigest()


def lattice_key(lattice: Lattice):
    """Exact text of a lattice's geometry and constant names (:meth:`Lattice.exact_text`: a library
    lattice's factory call, without sympy; else ``srepr``, floats to all bits)."""
    return lattice.exact_text()


@cached(maxsize=1)
def _sympy_version():
    """sympy's release file (its version), read without importing sympy (~0.3 s): a process whose
    kernels are all on disk never loads it."""
    spec = importlib.util.find_spec("sympy")
    release = Path(spec.origin).with_name("release.py") if spec and spec.origin else None
    if release is not None and release.is_file():
        return hashlib.sha256(release.read_bytes()).hexdigest()[:16]
    import sympy

    return sympy.__version__


def _cache_key(kind, lattice):
    from . import __version__

    # the generated text depends on this module (its printers) and on sympy's cse and
    # printers: both are in the key, so a changed generator never loads a stale file
    text = "\n".join([kind, lattice_key(lattice), __version__, conventions.CONVENTIONS_VERSION,
                      _generator_fingerprint(), _sympy_version()])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _module_path(kind, lattice):
    name = f"oddbands_{kind}_{_cache_key(kind, lattice)}"
    return name, cache_dir() / f"{name}.py"


def _load(name, path):
    """The module of the stored file ``path``; None if its digest fails or it does not run."""
    if name in sys.modules:  # loaded already in this process (the file is only ever written once)
        return sys.modules[name]
    text = _stamped.read(path)
    if text is None:
        return None
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    try:  # the checked text itself, compiled under the file's name (numba's cache stamps that file)
        exec(compile(text, str(path), "exec"), mod.__dict__)  # noqa: S102 (the generator's own text)
    except Exception:  # noqa: BLE001 (a file that matches its digest but fails: regenerated)
        return None
    sys.modules[name] = mod  # numba's cache re-imports a kernel's module by name
    return mod


def generated_module(kind, lattice, generate):
    """The module of generated source ``generate()`` for (kind, lattice), from the disk cache.

    Returns ``(module, on_disk)``. The file is written atomically, its sha256 as its first line
    (:mod:`oddbands._stamped`). A stored file whose digest fails is never run: it is regenerated
    with a RuntimeWarning naming it (a damaged cache directory is worth knowing about; the
    result is the fresh code's either way)."""
    name, path = _module_path(kind, lattice)
    try:
        if not path.exists():
            _stamped.write(path, generate())
        mod = _load(name, path)
        if mod is None:
            import warnings

            warnings.warn(f"oddbands cache file {path} does not match its digest (or fails to run): "
                          "regenerated", RuntimeWarning, stacklevel=2)
            _stamped.write(path, generate())
            mod = _load(name, path)
        if mod is not None:
            return mod, True
    except OSError:
        pass
    import types

    mod = types.ModuleType(name)
    exec(compile(generate(), f"<oddbands {kind} {lattice.name}>", "exec"), mod.__dict__)  # noqa: S102
    return mod, False


def stored_module(kind, lattice):
    """The generated module of (kind, lattice) if its file is in the disk cache and matches its
    digest, else None (nothing is generated: the warm path's way to read constants without
    sympy; a bad file is regenerated by the next :func:`generated_module`)."""
    name, path = _module_path(kind, lattice)
    try:
        return _load(name, path) if path.is_file() else None
    except OSError:
        return None


def cache_key(kind, lattice):
    """The on-disk key of generated source ``kind`` for ``lattice`` (see the module docstring)."""
    return _cache_key(kind, lattice)
