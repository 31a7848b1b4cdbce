"""The scripts in examples/ run (shortened) and write their figures."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import pytest

from conftest import HANG_GUARD

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"

pytestmark = pytest.mark.examples


def run(args: list[str], cwd: pathlib.Path) -> str:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONWARNINGS="error")
    result = subprocess.run(
        [sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=HANG_GUARD,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


def test_examples_folder_is_covered() -> None:
    # reproduce.py has its own test (test_reproduce.py); phase_diagram.py needs sandstir.sweep
    # and is exercised by its --help only.
    assert {p.name for p in EXAMPLES.glob("*.py")} == {
        "paper_panel.py",
        "quickstart.py",
        "reproduce.py",
        "phase_diagram.py",
        "fig3c_states.py",
    }


def test_fig3c_states(tmp_path: pathlib.Path) -> None:
    # Four seeds of fig. 3c, shortened to t = 30 (about 1 s each): the seed average and its split
    # are printed, and the windows of D (10 time units from t = 5) are put in states.
    args = ["--seeds", "1-4", "--run", "--t-end", "30", "--skip", "5", "--window", "10"]
    out = run([str(EXAMPLES / "fig3c_states.py"), str(tmp_path / "runs"), *args], tmp_path)
    assert "D over 4 seeds" in out and "best split" in out
    assert out.count("changes)") == 4
    assert (tmp_path / "runs" / "seed4.h5").stat().st_size > 1000


def test_phase_diagram_help(tmp_path: pathlib.Path) -> None:
    out = run([str(EXAMPLES / "phase_diagram.py"), "--help"], tmp_path)
    assert "sandstir.sweep" in out


def test_quickstart(tmp_path: pathlib.Path) -> None:
    out = run([str(EXAMPLES / "quickstart.py")], tmp_path)
    assert "tracer Lyapunov exponent" in out


def test_paper_panel(tmp_path: pathlib.Path) -> None:
    pytest.importorskip("matplotlib")
    out = run([str(EXAMPLES / "paper_panel.py"), "paper/fig1b", "--t-end", "2", "--out", str(tmp_path)], tmp_path)
    assert "D = " in out
    for name in ("snapshot", "pm", "series"):
        png = tmp_path / f"paper-fig1b-{name}.png"
        assert png.stat().st_size > 1000, png
