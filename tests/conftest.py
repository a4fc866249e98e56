"""Test-wide setup: JAX's persistent compilation cache (the suite compiles many small kernels; a
second run reuses them). ``CAGEJAX_CACHE_DIR`` overrides the location, ``off`` disables it."""

import pytest

from cagejax.cli import enable_compilation_cache

#: this session's cache directory (None: disabled). JAX keeps the directory it first opened: a later
#: ``enable_compilation_cache`` (a test's ``cli.main`` with its own ``CAGEJAX_CACHE_DIR``) changes
#: ``jax.config`` but not where this process reads and writes.
CACHE_DIR = enable_compilation_cache()


@pytest.fixture
def session_cache_dir(tmp_path) -> str:
    """The compilation cache for a child process (a `cagejax` command, a notebook kernel): this
    session's, so the child loads the kernels the tests before it compiled (a cold compile is most of
    a small run's time); ``tmp_path / "cache"`` when the session has none."""
    return CACHE_DIR or str(tmp_path / "cache")
