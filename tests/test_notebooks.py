"""The notebooks: committed executed with today's code, and runnable top to bottom.

A notebook's stored outputs must come from its current code cells (``notebooks/execute.py`` writes the
hash of their sources into the metadata when it runs them; editing a cell without running the script
again makes the notebook stale, and this suite fails). Each opens with its figures visible and stays
under 1 MB. Executing them again here (``CAGEJAX_QUICK=1``) checks they still run with today's package.
"""

import glob
import importlib.util
import os

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOKS = sorted(glob.glob(os.path.join(ROOT, "notebooks", "*.ipynb")))

_spec = importlib.util.spec_from_file_location("notebook_execute", os.path.join(ROOT, "notebooks", "execute.py"))
execute_script = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(execute_script)


def _code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=os.path.basename)
def test_stored_outputs_are_from_the_current_code(path):
    nb = nbformat.read(path, as_version=4)
    stored = nb.metadata.get("cagejax", {}).get("source_sha256")
    assert stored is not None, f"{os.path.basename(path)} was never executed: run python notebooks/execute.py"
    assert stored == execute_script.source_hash(nb), (
        f"{os.path.basename(path)}: its code changed after its outputs were stored: run "
        f"python notebooks/execute.py {os.path.basename(path)}")
    counts = [c.get("execution_count") for c in _code_cells(nb)]
    assert counts == list(range(1, len(counts) + 1)), f"cells not run top to bottom in one kernel: {counts}"
    errors = [o for c in _code_cells(nb) for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    images = [o for c in _code_cells(nb) for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert images, f"{os.path.basename(path)} shows no figure"
    assert os.path.getsize(path) < 1_000_000


def test_a_stale_notebook_is_detected():
    """Editing a code cell changes the hash the staleness check compares; editing prose does not."""
    nb = nbformat.read(NOTEBOOKS[0], as_version=4)
    before = execute_script.source_hash(nb)
    for c in nb.cells:
        if c.cell_type == "markdown":
            c.source += " (edited)"
    assert execute_script.source_hash(nb) == before
    _code_cells(nb)[0].source += "\n# edited"
    assert execute_script.source_hash(nb) != before


def _share_compilation_cache(monkeypatch, path):
    """The kernel uses the compilation cache ``path`` through JAX's own environment variables (the
    notebooks do not open one themselves): it loads the kernels the other notebooks and tests compiled."""
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", path)
    monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "-1")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=os.path.basename)
def test_notebook_executes(path, monkeypatch, session_cache_dir):
    monkeypatch.setenv("CAGEJAX_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    _share_compilation_cache(monkeypatch, session_cache_dir)
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": os.path.dirname(path)}}).execute()
    errors = [o for c in _code_cells(nb) for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors


def test_there_are_notebooks():
    assert NOTEBOOKS
