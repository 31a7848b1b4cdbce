"""examples/tour.ipynb runs from top to bottom in a fresh kernel (nbclient), and shows what it
says: figures, the statistics, an inline film and an xarray Dataset."""

from __future__ import annotations

import pathlib

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("matplotlib")
pytest.importorskip("xarray")

NOTEBOOK = pathlib.Path(__file__).resolve().parents[2] / "examples" / "tour.ipynb"


def test_the_tour_notebook_runs(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The kernel's own backend (inline), as in Jupyter: MPLBACKEND=Agg would stop figures
    # from showing as images.
    monkeypatch.delenv("MPLBACKEND", raising=False)
    nb = nbformat.read(NOTEBOOK, as_version=4)
    # A timeout per cell guards against a hang only (the whole notebook takes about a minute).
    client = nbclient.NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    pngs = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(pngs) >= 4, "the snapshot, series, P(m) and clustering figures"
    html = [o.data["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    assert any("<script" in h and "Animation" in h for h in html), "the inline film"
    assert any("xarray.Dataset" in h or "xr-wrap" in h for h in html), "the Dataset"
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "Summary(" in text or "dispersion" in text
