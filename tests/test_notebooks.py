"""Every notebook of ``notebooks/`` runs from top to bottom (slow: the CI's ``-m slow`` step).

Each notebook is executed with nbclient in a fresh ``python3`` kernel, with its working directory
and ``TMPDIR`` set to the test's ``tmp_path`` (so nothing is written into the checkout). A first
cell, added to the in-memory copy only, checks that the kernel is this interpreter's: the venv's
ipykernel installs the ``python3`` kernel spec into the venv (which jupyter_core searches first
inside a venv), and jupyter_client starts a spec's ``python`` as ``sys.executable``.
"""

import os
import sys
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
CELL_TIMEOUT_S = 300  #: per cell; a whole notebook takes under a minute on 2 CPU cores


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 4, NOTEBOOKS


def test_notebooks_are_saved_without_outputs():
    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        for cell in nb.cells:
            if cell.cell_type == "code":
                assert not cell.outputs and cell.execution_count is None, f"{path.name}: clear the outputs"
        assert nb.cells[0].cell_type == "markdown", f"{path.name}: start with a markdown cell saying what it shows"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    check = f"import sys\nassert sys.prefix == {sys.prefix!r}, (sys.executable, sys.prefix)"
    nb.cells.insert(0, nbformat.v4.new_code_cell(check))
    env = {**os.environ, "TMPDIR": str(tmp_path), "MPLBACKEND": "module://matplotlib_inline.backend_inline"}
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    start = time.perf_counter()
    client.execute(env=env)
    print(f"\n{path.name}: {time.perf_counter() - start:.1f} s")
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors, errors
