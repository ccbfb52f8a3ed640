"""The example notebook runs from top to bottom, and agrees with the library."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_explore_notebook_executes(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(ROOT / "notebooks" / "explore.ipynb", as_version=4)
    # Run in a scratch copy of the layout so the test never touches the user's results/.
    (tmp_path / "sweeps").mkdir()
    (tmp_path / "sweeps" / "m2.yaml").write_text((ROOT / "sweeps" / "m2.yaml").read_text())
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    outputs = "".join(
        o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )
    assert "floor sigma_d_max" in outputs
    assert (tmp_path / "results" / "m2" / "manifest.json").exists()
    errors = [
        o
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if o.get("output_type") == "error"
    ]
    assert not errors
