"""The example notebooks (examples/*.ipynb) run top to bottom in a fresh kernel, each in
seconds (tiny strips), and are the ones examples/make_notebooks.py writes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "examples").glob("*.ipynb"))

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")


def test_there_are_notebooks():
    assert {p.name for p in NOTEBOOKS} >= {"quickstart.ipynb", "custom_scene.ipynb", "dask_ensemble.ipynb"}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit notebooks without outputs"
    client = nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    if path.stem == "quickstart":
        shown = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "execute_result"]
        assert "image/png" in shown[0]["data"]  # the Tissue's rich display
        assert sum("image/png" in o["data"] for o in shown) >= 3  # ... and the figures, with no %matplotlib
        assert any("StretchResult(" in o["data"]["text/plain"] and len(o["data"]["text/plain"]) < 600 for o in shown)


def test_notebooks_are_generated_from_make_notebooks(tmp_path):
    """The committed notebooks are exactly what examples/make_notebooks.py writes (edit the
    script, then run it)."""
    subprocess.run(
        [sys.executable, str(ROOT / "examples" / "make_notebooks.py"), "--out", str(tmp_path)],
        check=True,
        capture_output=True,
    )
    fresh = {p.name: p.read_text() for p in sorted(tmp_path.glob("*.ipynb"))}
    assert fresh == {p.name: p.read_text() for p in NOTEBOOKS}
