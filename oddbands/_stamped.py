"""Generated source files stamped with their digest, so that none runs unchecked.

The disk cache of generated code (:func:`oddbands.fast.generated_module`) stores Python
source and executes it in later processes. A stored file whose text is not the generator's
(truncated, emptied, edited by hand or by another program) must not run: each file's first
line is the sha256 of the rest, written with the text (:func:`write`, atomically: a temporary
file renamed over the target), and :func:`read` returns the text only if it matches.
"""
from __future__ import annotations

import hashlib
import os

__all__ = ["write", "read"]

_HEAD = "# oddbands sha256 "


def _digest(body):
    return hashlib.sha256(body.encode()).hexdigest()


def write(path, text):
    """Write ``_HEAD + sha256(text)``, a newline and ``text`` to ``path`` (a pathlib.Path),
    atomically (its directory created on demand)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(f"{_HEAD}{_digest(text)}\n{text}")
    os.replace(tmp, path)  # concurrent processes never read half a file


def read(path):
    """The whole text of ``path`` (digest line included, so line numbers are the file's) if
    its digest line matches the rest, else None. OSError if it cannot be read."""
    text = path.read_text()
    head, _, body = text.partition("\n")
    return text if head == _HEAD + _digest(body) else None
