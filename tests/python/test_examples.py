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
    }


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
