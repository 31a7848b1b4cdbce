"""Films of runs: `sandstir animate` (GIF; MP4 when ffmpeg is on the PATH) and
`sandstir.plot.animate` (inline HTML in notebooks, GIF). Frame counts and sizes are checked on
the written files, read back with Pillow (and ffprobe for MP4)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import sandstir
from sandstir import plot
from conftest import sandstir_binary

Image = pytest.importorskip("PIL.Image")
pytest.importorskip("matplotlib")

ROOT = Path(__file__).resolve().parents[2]


def binary() -> Path:
    return sandstir_binary()


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    # A bundled scene with 13 snapshots (t = 0, 0.1, ..., 1.2) and velocities.
    out = tmp_path_factory.mktemp("animate") / "fig1c.h5"
    subprocess.run(
        [binary(), "run", "paper/fig1c", "--out", out, "--quiet", "--set", "particles.count=400",
         "--set", "run.t_end=1.2", "--set", "output.snapshot_every=0.1", "--set", "output.velocities=true"],
        check=True, capture_output=True, timeout=600,
    )
    return out


def frames_of(path: Path) -> tuple[int, tuple[int, int]]:
    with Image.open(path) as im:
        return im.n_frames, im.size


def test_cli_gif_has_one_frame_per_snapshot(run_file, tmp_path):
    k = len(sandstir.open(run_file).snapshot_times)
    assert k == 13
    film = tmp_path / "film.gif"
    r = subprocess.run([binary(), "animate", run_file, "--out", film], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert f"{k} frames of 600 x 656 pixels" in r.stdout
    assert frames_of(film) == (k, (600, 656))
    # Every other snapshot, a smaller frame; no temporary file is left beside it.
    small = tmp_path / "small.gif"
    r = subprocess.run([binary(), "animate", run_file, "--out", small, "--every", "2", "--size", "300"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert frames_of(small) == ((k + 1) // 2, (300, 356))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["film.gif", "small.gif"]


def test_cli_mp4_with_ffmpeg(run_file, tmp_path):
    if shutil.which("ffmpeg") is None or shutil.which("ffprobe") is None:
        if os.environ.get("SANDSTIR_REQUIRE_CLIENTS") == "1":
            pytest.fail("ffmpeg missing in CI (.ci/run installs it)")
        pytest.skip("ffmpeg is not installed")
    film = tmp_path / "film.mp4"
    r = subprocess.run([binary(), "animate", run_file, "--out", film, "--fps", "5"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    probe = subprocess.run(
        ["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
         "-show_entries", "stream=nb_read_frames,width,height", "-of", "csv=p=0", film],
        capture_output=True, text=True, check=True,
    )
    width, height, frames = (int(v) for v in probe.stdout.strip().split(","))
    assert (width, height, frames) == (600, 656, 13)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--fps", "0"], "--fps: 0 is out of range (1 to 60"),
        (["--size", "50"], "--size: 50 is out of range (200 to 2000"),
        (["--every", "0"], "--every: 0 is out of range"),
        (["--out", "film.avi"], "must end in .gif or .mp4"),
    ],
)
def test_cli_bad_input_is_one_line(run_file, tmp_path, args, needle):
    r = subprocess.run([binary(), "animate", run_file, *args], capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 2 and r.stderr.startswith("error: ") and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert needle in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_cli_refuses_a_file_without_positions(tmp_path):
    out = tmp_path / "nopos.h5"
    subprocess.run([binary(), "run", "paper/fig1d", "--out", out, "--quiet", "--set", "run.t_end=0.1",
                    "--set", "output.positions=false"], check=True, capture_output=True, timeout=600)
    r = subprocess.run([binary(), "animate", out], capture_output=True, text=True, timeout=600)
    assert r.returncode == 2 and "holds no stored positions" in r.stderr, r.stderr


def test_python_animation_of_a_file_and_of_a_simulation(run_file, tmp_path):
    film = plot.animate(run_file, fps=5)
    run = sandstir.open(run_file)
    assert len(film) == 13
    assert film.frames[-1][0] == run.snapshot_times[-1]
    assert film.frames[-1][1] == run.snapshot(-1).dispersion
    html = film._repr_html_()
    assert "<script" in html and "animation" in html.lower()
    film.save(tmp_path / "f.gif")
    assert frames_of(tmp_path / "f.gif")[0] == 13
    sim = sandstir.Simulation("paper/fig1d", {"run": {"t_end": 0.4}})
    film = plot.animate(sim, frames=5)
    assert len(film) == 5
    times = [f[0] for f in film.frames]
    assert times[0] == 0.0 and np.all(np.diff(times) > 0) and sim.t == times[-1]
    assert abs(times[-1] - 0.4) < 1e-9
    # Frames are copies: the first frame is not the state at the end.
    assert not np.array_equal(film.frames[0][2], film.frames[-1][2])
    with pytest.raises(ValueError, match="fps = 0 is out of range"):
        plot.animate(sim, fps=0)
    with pytest.raises(ValueError, match="must end in .gif or .mp4"):
        film.save(tmp_path / "f.avi")
