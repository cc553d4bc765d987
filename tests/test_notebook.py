"""The example notebook (examples/what-makes-a-throw-skip.ipynb) executed headless with
nbclient, every cell, its runs written to a temporary folder; the notebook is kept in git
without outputs."""

import json
import os

import nbformat
from nbclient import NotebookClient

from conftest import ROOT

NOTEBOOK = ROOT / "examples" / "what-makes-a-throw-skip.ipynb"


def test_the_notebook_is_stored_without_outputs():
    nb = json.loads(NOTEBOOK.read_text())
    for cell in nb["cells"]:
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [] and cell["execution_count"] is None, cell["source"][:60]


def test_the_notebook_runs_headless(tmp_path):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    os.environ["SKIPSIM_NOTEBOOK_OUT"] = str(tmp_path)
    try:
        NotebookClient(
            nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}
        ).execute()
    finally:
        del os.environ["SKIPSIM_NOTEBOOK_OUT"]
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = json.dumps([o for o in outputs])
    assert "skips" in text and "image/png" in text
    assert (tmp_path / "default" / "replay.html").is_file()
    assert (tmp_path / "sweep" / "sweep.csv").is_file()
