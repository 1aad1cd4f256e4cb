"""Deprecated alias of :mod:`oddbands.storage` (renamed: ``io`` shadowed the standard library).

Importing it warns; it re-exports the public names of :mod:`oddbands.storage` for one release.
"""
import warnings

warnings.warn("oddbands.io is deprecated; use oddbands.storage", DeprecationWarning, stacklevel=2)

from .storage import *  # noqa: E402,F401,F403  (the whole public API, unchanged)
from .storage import __all__  # noqa: E402,F401
