"""examples/reproduce.py --quick runs end to end and writes every output (the full run is the
documented reproduction, docs/REPRODUCTION.md; this keeps the script working)."""

from __future__ import annotations

import csv
import math
import os
import pathlib
import subprocess
import sys

import pytest

from conftest import HANG_GUARD

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"
PANELS = ["1a", "1b", "1c", "1d", "3a", "3b", "3c", "3d"]

pytestmark = [pytest.mark.examples, pytest.mark.slow]


def test_reproduce_quick(tmp_path: pathlib.Path) -> None:
    pytest.importorskip("matplotlib")
    out = tmp_path / "repro"
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONWARNINGS="error")
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / "reproduce.py"), "--out", str(out), "--quick", "--jobs", "2"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=4 * HANG_GUARD, check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "finished in" in result.stderr
    for name in [f"fig{p}.png" for p in PANELS] + ["fig2.png", "sensitivity.png", "elastic.png",
                                                  "fig3c_diagnostics.png", "phase.png"]:
        assert (out / name).stat().st_size > 1000, name
    for name in ("table.md", "sensitivity.md", "elastic.md", "fig3c.md", "phase.md", "summary.json"):
        assert (out / name).read_text().count("|") > 10 or name == "summary.json", name
    with open(out / "table.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["panel"] for r in rows] == PANELS
    for r in rows:
        d, se = float(r["D"]), float(r["D_se"])
        assert math.isfinite(d) and d > 0, r
        assert math.isfinite(se) and se > 0, r
        assert r["regime"] in {"clustered", "homogeneous", "sub-Poisson"}, r
        assert float(r["wall_s"]) > 0, r
    # Panel 1b clusters strongly already at t = 50 (D ~ 5; the null is 1 with sd 0.14 per snapshot).
    d1b = next(r for r in rows if r["panel"] == "1b")
    assert float(d1b["D"]) > 2.0, d1b
