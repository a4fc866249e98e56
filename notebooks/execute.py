"""Execute the notebooks in place, so that the committed copies show today's figures.

    python notebooks/execute.py                # every notebook in notebooks/
    python notebooks/execute.py 01_*.ipynb     # some of them
    python notebooks/execute.py --quick        # at the test suite's reduced resolution (a quick look)

Each notebook runs top to bottom in a fresh kernel (from the notebooks/ folder, at the notebook's own
full resolution unless ``--quick``; the figures are PNGs, so each file stays well under 1 MB) and is
written back with its outputs and, in its metadata, ``cagejax.source_sha256``: the hash of its code
cells' sources at the time it ran. ``tests/test_notebooks.py`` recomputes that hash and refuses a notebook whose code changed after
its outputs were stored (run this script again after editing a notebook).
"""

from __future__ import annotations

import glob
import hashlib
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def source_hash(nb) -> str:
    """SHA-256 of the notebook's code cells' sources, in order (markdown edits don't make it stale)."""
    h = hashlib.sha256()
    for cell in nb.cells:
        if cell.cell_type == "code":
            h.update(cell.source.encode("utf-8"))
            h.update(b"\0")
    return h.hexdigest()


def _commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True,
                              text=True, check=True).stdout.strip() or None
    except (OSError, subprocess.CalledProcessError):
        return None


def execute(path: str, quick: bool = False) -> float:
    """Run one notebook in place; returns the seconds it took."""
    import nbformat
    from nbclient import NotebookClient

    if quick:
        os.environ["CAGEJAX_QUICK"] = "1"
    else:
        os.environ.pop("CAGEJAX_QUICK", None)
    os.environ.pop("MPLBACKEND", None)          # the kernel's inline backend stores the figures
    nb = nbformat.read(path, as_version=4)
    t0 = time.perf_counter()
    NotebookClient(nb, timeout=900, kernel_name="python3",
                   resources={"metadata": {"path": os.path.dirname(os.path.abspath(path))}}).execute()
    seconds = time.perf_counter() - t0
    nb.metadata["cagejax"] = {"source_sha256": source_hash(nb), "quick": quick, "commit": _commit()}
    nbformat.write(nb, path)
    return seconds


def main(argv: list[str]) -> int:
    quick = "--quick" in argv
    argv = [a for a in argv if a != "--quick"]
    paths = [os.path.join(HERE, a) if not os.path.exists(a) else a for a in argv] or \
        sorted(glob.glob(os.path.join(HERE, "*.ipynb")))
    for path in paths:
        seconds = execute(path, quick)
        print(f"{os.path.basename(path)}: {seconds:.0f} s, {os.path.getsize(path) / 1e3:.0f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
