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
    # and is exercised by its --help only; peer_check.py needs the Numba peer, so its analysis
    # is tested on a synthetic file.
    assert {p.name for p in EXAMPLES.glob("*.py")} == {
        "paper_panel.py",
        "quickstart.py",
        "reproduce.py",
        "phase_diagram.py",
        "fig3c_states.py",
        "plot_haff_cells.py",
        "peer_check.py",
        "maxey_riley.py",
        "mixture.py",
        "turbulence.py",
    }


def test_maxey_riley_pictures(tmp_path: pathlib.Path) -> None:
    # The pictures of docs/maxey-riley.md from shortened runs of the three bundled scenes.
    out = run([str(EXAMPLES / "maxey_riley.py"), "--out", str(tmp_path), "--t-end", "2", "--count", "500"], tmp_path)
    assert "maxey-riley/bubbles: <|omega|>" in out and "maxey-riley/settling: <v_y>" in out
    for name in ("sorting.png", "settling.png"):
        assert (tmp_path / name).stat().st_size > 1000


def test_mixture_picture(tmp_path: pathlib.Path) -> None:
    # The picture of docs/mixtures.md from a shortened run of mixture/bidisperse (a quarter of
    # the grains, a tenth of the time).
    out = run([str(EXAMPLES / "mixture.py"), "--out", str(tmp_path), "--t-end", "20", "--scale", "0.25"], tmp_path)
    assert "mixture/bidisperse: D all = " in out and "D coarse = " in out
    assert (tmp_path / "bidisperse.png").stat().st_size > 1000


def test_plot_haff_cells(tmp_path: pathlib.Path) -> None:
    # Draws docs/images/haff_cells.png from the committed tables (docs/model.md 3.5).
    out = run([str(EXAMPLES / "plot_haff_cells.py"), "--out", str(tmp_path / "haff.png")], tmp_path)
    assert "wrote" in out and (tmp_path / "haff.png").stat().st_size > 1000


def test_peer_check_analysis(tmp_path: pathlib.Path) -> None:
    # The Numba peer itself is not installed here; its analysis is checked on a synthetic
    # record file of case 3a (T = 1, a record every 0.1, t = 0.1 ... 500): D = 2 everywhere but
    # at phase 0, where it is 3, so the phase-uniform D is 2.1 and the stroboscopic 3, exactly,
    # with zero block errors; E = 1 + phase.
    import importlib.util

    spec = importlib.util.spec_from_file_location("peer_check", EXAMPLES / "peer_check.py")
    assert spec is not None and spec.loader is not None
    pc = importlib.util.module_from_spec(spec)
    sys.modules["peer_check"] = pc
    spec.loader.exec_module(pc)
    pc.RULE = "preset"
    pc.RAW_DIRS["preset"] = tmp_path
    case = next(c for c in pc.CASES if c.name == "3a")
    lines = ["# numba_paper N=500 case=3a T=1.0 dt=0.01 steps=50000"]
    for k in range(1, 5001):
        phase = k % 10
        d = 3.0 if phase == 0 else 2.0
        lines.append(f"# series t={k / 10:g} E={1 + phase / 10:.6e} T=1.0 D={d:.4f} ncoll=0 dncoll=0")
    lines.append("particle_steps_per_s=1")
    pc.raw_path(case, 1).write_text("\n".join(lines) + "\n")
    r = pc.analyse_run(case, 1)
    assert abs(r.d_uniform.value - 2.1) < 1e-12 and abs(r.d_strobe.value - 3.0) < 1e-12
    assert r.d_uniform.se < 1e-12 and abs(r.e_uniform.value - 1.45) < 1e-12
    assert list(r.profile_mean[:2]) == [3.0, 2.0]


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
