"""Test-wide setup: JAX's persistent compilation cache (the suite compiles many small kernels; a
second run reuses them). ``CAGEJAX_CACHE_DIR`` overrides the location, ``off`` disables it."""

from cagejax.cli import enable_compilation_cache

enable_compilation_cache()
