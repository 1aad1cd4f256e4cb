"""Session-wide test settings.

The disk cache of generated kernels (``$ODDBANDS_CACHE_DIR``, else ``~/.cache/oddbands``) is a
pytest temporary directory for the whole session: no test writes into the user's cache, and
no outcome depends on what an earlier run left there. It is one directory per session, so
the in-process tests and the subprocesses that inherit ``os.environ`` (those not about a
cold cache: a warm second process is the point of several) share what the session
generated; a test about a cold cache sets a ``tmp_path`` of its own.
"""
import pytest


@pytest.fixture(scope="session", autouse=True)
def session_kernel_cache(tmp_path_factory):
    """The session's kernel cache directory, set as ``ODDBANDS_CACHE_DIR`` for every test."""
    path = tmp_path_factory.mktemp("oddbands-cache")
    patch = pytest.MonkeyPatch()
    patch.setenv("ODDBANDS_CACHE_DIR", str(path))
    yield path
    patch.undo()
