"""Atomic output files: a result is either absent, the old version, or complete.

Every writer in the package goes through :func:`atomic_path`: it writes to a temporary
file in the *same directory* as the target (so the final rename never crosses a file
system), flushes it to disk with ``fsync``, and only then renames it over the target with
``os.replace`` (atomic on POSIX and Windows). An exception at any point — a full disk, an
unwritable directory, Ctrl-C halfway through — removes the temporary file and leaves the
target untouched. Operating-system failures are re-raised as :class:`OutputError`, whose
message is one line naming the file.
"""
from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

__all__ = ["OutputError", "atomic_path", "write_text", "write_bytes", "savefig", "replace"]


class OutputError(OSError):
    """An output file could not be written; nothing was left behind."""


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()


def _describe(path, err):
    reason = err.strerror or str(err) if isinstance(err, OSError) else str(err)
    return f"cannot write {path}: {reason}".replace("\n", " ")


def _fsync_dir(directory):
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # e.g. Windows: directories cannot be opened; the rename is still atomic
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def replace(tmp, path):
    """fsync ``tmp`` and rename it over ``path`` (both in the same directory)."""
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.chmod(tmp, _MODE)  # mkstemp makes 0600 files; give the usual umask permissions
    os.replace(tmp, path)
    _fsync_dir(os.path.dirname(os.path.abspath(path)))


@contextmanager
def atomic_path(path):
    """Yield a temporary path to write; on success it becomes ``path`` atomically.

    The temporary name keeps the target's suffix (writers such as matplotlib and Pillow
    choose the format from it) and starts with a dot, so a crash that kills the process
    outright leaves at most a hidden ``.name.*.tmp.suffix`` file, never a short target.

    Raises
    ------
    OutputError
        The directory does not exist or is not writable, or the disk is full; the
        temporary file is removed and ``path`` is unchanged.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise OutputError(f"cannot write {path}: directory {directory} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=f".tmp{path.suffix}")
    except OSError as e:
        raise OutputError(_describe(path, e)) from None
    os.close(fd)
    try:
        yield Path(tmp)
        replace(tmp, path)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise OutputError(_describe(path, e)) from None
        raise


def write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def write_text(path, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def savefig(fig, path, **kwargs) -> None:
    """``fig.savefig`` to ``path`` atomically (format from the suffix of ``path``)."""
    path = Path(path)
    kwargs.setdefault("format", path.suffix.lstrip(".") or None)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **kwargs)
