"""examples/tour.ipynb runs from top to bottom without an error, as CI runs it (nbclient).

The notebook is executed in a temporary folder (what it writes stays there) by a kernel
running this test's own interpreter: a kernel spec written for the test (``JUPYTER_PATH``)
points at ``sys.executable``, so neither a user's ``python3`` kernel of another environment
nor a missing one matters. The notebook is also kept clean in git: no outputs, no
execution counts.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("matplotlib")
pytest.importorskip("meshcat")

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "tour.ipynb"
KERNEL = "snake-pin-test-python"
CELL_TIMEOUT_S = 300


@pytest.fixture
def kernel_name(tmp_path, monkeypatch) -> str:
    """A kernel spec that starts this interpreter, found first on ``JUPYTER_PATH``."""
    spec_dir = tmp_path / "jupyter" / "kernels" / KERNEL
    spec_dir.mkdir(parents=True)
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": f"snake_pin tests ({sys.executable})",
        "language": "python",
    }
    (spec_dir / "kernel.json").write_text(json.dumps(spec), encoding="utf-8")
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the notebook uses %matplotlib inline
    return KERNEL


def test_the_notebook_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, "no code cells"
    for cell in code:
        assert cell.outputs == [] and cell.execution_count is None, cell.source[:60]


@pytest.mark.slow
def test_the_notebook_runs(kernel_name, tmp_path):
    work = tmp_path / "run"
    work.mkdir()
    shutil.copy(NOTEBOOK, work / NOTEBOOK.name)
    nb = nbformat.read(work / NOTEBOOK.name, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        kernel_name=kernel_name,
        timeout=CELL_TIMEOUT_S,
        resources={"metadata": {"path": str(work)}},
        allow_errors=False,
    )
    client.execute()  # CellExecutionError on the first cell that raises

    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    errors = [o for o in outputs if o.output_type == "error"]
    assert not errors, errors
    # what the tour promises to show: inline figures, the replay, the DataFrame
    assert any("image/png" in o.get("data", {}) for o in outputs)
    html = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    assert any('<iframe srcdoc="' in h for h in html), "no inline replay"
    assert any("dataframe" in h and "k_theta_p" in h for h in html), "no DataFrame"
    assert (work / "tour_replay.html").stat().st_size > 0
    assert len(list((work / "tour_figures").glob("*.png"))) == 5
    assert not (NOTEBOOK.parent / "tour_replay.html").exists()  # nothing in the repository
