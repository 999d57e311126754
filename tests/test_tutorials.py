"""The tutorials run top to bottom as notebooks.

Each ``tutorials/NN_*.py`` (jupytext's percent format, the tutorials'
only committed form) is turned into a notebook and executed by nbclient in
a fresh kernel, as a reader would run it; any error, including a failed
``assert`` of the tutorial's own checks, fails the test. The kernel runs
headless (``CI`` set: no Meshcat server; matplotlib's Agg backend) in a
temporary folder, which receives the executed notebook.
"""

import pathlib

import jupytext
import nbformat
import pytest
from nbclient import NotebookClient

ROOT = pathlib.Path(__file__).resolve().parents[1]
TUTORIALS = sorted((ROOT / "tutorials").glob("[0-9][0-9]_*.py"))

# The longest a cell may run [s]; each tutorial takes well under a minute.
CELL_TIMEOUT = 600


def test_the_five_tutorials_are_there():
    assert [path.stem for path in TUTORIALS] == [
        "01_image_features",
        "02_composing_a_diagram",
        "03_nmpc_and_barriers",
        "04_verification_study",
        "05_pixels_to_polygon",
    ]


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda path: path.stem)
def test_tutorial_runs_top_to_bottom(path, tmp_path, monkeypatch):
    monkeypatch.setenv("CI", "true")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    notebook = jupytext.read(path)
    code_cells = [cell for cell in notebook.cells if cell.cell_type == "code"]
    markdown_cells = [cell for cell in notebook.cells if cell.cell_type == "markdown"]
    assert len(code_cells) >= 5 and len(markdown_cells) >= 5, "prose and code"
    client = NotebookClient(
        notebook,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()
    nbformat.write(notebook, tmp_path / f"{path.stem}.ipynb")
    assert all(cell.get("execution_count") for cell in code_cells)
