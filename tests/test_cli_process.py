"""The process-wide settings every `cagejax` command makes before it runs (cagejax.cli.tune_host_memory):
glibc's malloc keeps the memory the host side frees for reuse and NumPy's large arrays are not backed by
transparent huge pages, unless CAGEJAX_TUNE_MEMORY=0 says not to."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

from cagejax.cli import tune_host_memory


def test_tune_host_memory_is_set_on_glibc_and_can_be_turned_off(monkeypatch):
    monkeypatch.setenv("CAGEJAX_TUNE_MEMORY", "0")
    assert tune_host_memory() is False
    monkeypatch.delenv("CAGEJAX_TUNE_MEMORY")
    on_glibc = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"
    assert tune_host_memory() is on_glibc


def test_large_arrays_come_from_the_heap_once_set():
    # glibc reports mmapped bytes in mallinfo2().hblkhd: a 256 MB array freed and made again is mapped
    # afresh by default, and taken from the heap (no mapping) once tune_host_memory() ran
    if not (sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"):
        pytest.skip("mallinfo2 and mallopt are glibc's")
    code = """
import ctypes, numpy as np
from cagejax.cli import tune_host_memory
class M(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                               "fsmblks", "uordblks", "fordblks", "keepcost")]
libc = ctypes.CDLL("libc.so.6")
libc.mallinfo2.restype = M
def mapped_while_held():
    a = np.ones(1 << 25)             # 256 MB
    return libc.mallinfo2().hblkhd >= a.nbytes
print(mapped_while_held(), tune_host_memory(), mapped_while_held())
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "True", "False"]


def test_numpy_huge_pages_are_turned_off_once_set():
    # numpy's _set_madvise_hugepage returns the setting it replaces: on as set first, off after
    code = """
import numpy as np
from cagejax.cli import tune_host_memory
multiarray = np._core.multiarray if hasattr(np, "_core") else np.core.multiarray
multiarray._set_madvise_hugepage(True)
tune_host_memory()
print(multiarray._set_madvise_hugepage(True), multiarray._set_madvise_hugepage(True))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "CAGEJAX_TUNE_MEMORY": "1"}).stdout.split()
    assert out == ["False", "True"]
