"""Run files: Simulation.save / Simulation.load / sandstir.open through the CLI's HDF5 writer
and reader; bit-identical resume; the overwrite rule; errors for missing and damaged files."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

import sandstir

from conftest import small_scene

COUNTERS = ["collisions", "initiations", "lonely", "still", "tc_elastic", "dissipated"]


def console() -> pathlib.Path:
    """The `sandstir` console script installed beside this interpreter."""
    p = pathlib.Path(sys.executable).parent / "sandstir"
    if not p.exists():
        pytest.fail(f"no console script at {p}: `pip install .` should have installed it")
    return p


def state(sim: sandstir.Simulation | sandstir.RunFile) -> dict[str, Any]:
    out: dict[str, Any] = {"x": sim.x, "y": sim.y, "ids": sim.ids, "vx": sim.vx, "vy": sim.vy}
    return {k: None if v is None else np.array(v, copy=True) for k, v in out.items()}


def assert_same_state(a: sandstir.Simulation | sandstir.RunFile, b: sandstir.Simulation | sandstir.RunFile) -> None:
    sa, sb = state(a), state(b)
    for key in sa:
        if sa[key] is None or sb[key] is None:
            assert sa[key] is None and sb[key] is None, key
        else:
            # Exact equality: a resumed run is the same sequence of floating-point operations.
            np.testing.assert_array_equal(sa[key], sb[key], err_msg=key)
    assert a.t == b.t and a.steps == b.steps
    assert a.totals == b.totals


def assert_same_series(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


SCENES = {
    "paper": small_scene(),
    "tc": small_scene(collisions={"model": "paper", "tau_c": 0.05, "restitution": 0.5, "tc": 0.01}),
    "tracers": small_scene(drag={"tau": 0.0}, collisions={"model": "none"}),
    # A mixture (docs/model.md 3.8): the species' slots, their reorder within each species and
    # the per-species series columns survive the file.
    "mixture": small_scene(
        particles={"count": 300},
        species=[
            {"name": "fine", "count": 200},
            {"name": "coarse", "count": 100, "tau": 0.4, "mass": 8.0, "beta": 0.2, "restitution": [0.9, 0.7]},
        ],
    ),
    "mixture-ntc": small_scene(
        particles={"count": 300},
        collisions={"model": "hard-disk", "diameter": 0.002, "restitution": 0.8, "cells": 4},
        species=[{"name": "a", "count": 150}, {"name": "b", "count": 150, "mass": 2.0, "diameter": 0.004}],
    ),
}


@pytest.mark.parametrize("how", ["run", "step"])
@pytest.mark.parametrize("name", sorted(SCENES))
def test_save_load_resume_is_bit_identical(tmp_path: pathlib.Path, name: str, how: str) -> None:
    scene = SCENES[name]
    whole = sandstir.Simulation(scene)
    whole.run()
    part = sandstir.Simulation(scene)
    if how == "run":
        part.run(0.5)  # records its last step, as `sandstir run` does when stopped
    else:
        part.step(37)  # off the record grid, no record at the end
    path = tmp_path / "half.h5"
    part.save(path)
    again = sandstir.Simulation.load(path)
    assert_same_state(again, part)
    assert again.dt == part.dt and again.scene["collisions"] == part.scene["collisions"]
    again.run()
    assert_same_state(again, whole)
    assert_same_series(again.series, whole.series)
    assert again.t == whole.t_end


def test_a_resume_that_differs_is_detected(tmp_path: pathlib.Path) -> None:
    # The comparison above bites: a different seed after the save gives another state.
    part = sandstir.Simulation(SCENES["paper"])
    part.run(0.5)
    part.save(tmp_path / "half.h5")
    whole = sandstir.Simulation(SCENES["paper"])
    whole.run()
    other = sandstir.Simulation.load(tmp_path / "half.h5", run__seed=4)
    other.run()
    with pytest.raises(AssertionError):
        assert_same_state(other, whole)


def test_load_reads_a_file_written_by_the_cli(tmp_path: pathlib.Path) -> None:
    def run(out: str, t_end: float) -> None:
        subprocess.run(
            # ETD4 at dt = T/180 (the automatic scheme, docs/model.md 1.2.2) with records every
            # 4 steps (output.every = 0.004 on the phase grid), so that t_end = 0.5 (450 steps)
            # is off the record grid and the run ends with an extra record.
            [console(), "run", "paper/fig1d", "--out", out, "--quiet", "--set", "output.every=0.004",
             "--set", f"run.t_end={t_end}", "--set", "output.velocities=true"],
            check=True, cwd=tmp_path, capture_output=True,
        )

    run("half.h5", 0.5)
    half = sandstir.open(tmp_path / "half.h5")
    sim = sandstir.Simulation.load(tmp_path / "half.h5", run__t_end=1.0)
    assert sim.source == "paper/fig1d" and sim.n == 200
    assert_same_state(sim, half)
    # The file's series is the loaded simulation's past, but for a last record that the run
    # took only because it ended there, off the record grid (an uninterrupted run has none).
    past, stored = sim.series, half.series
    k = len(past["t"])
    assert k == len(stored["t"]) - 1
    on_grid = stored["t"][-1] / sim.plan["record_every"]
    assert abs(on_grid - round(on_grid)) > 1e-6
    assert_same_series(past, {key: col[:k] for key, col in stored.items()})
    sim.run()
    # The automatic time step depends on t_end; the continuation keeps the file's, and its
    # scheme (with dt given, "auto" would take ETD2).
    assert sim.plan["scheme"] == "etd4"
    whole = sandstir.Simulation(
        "paper/fig1d", run__t_end=1.0, run__dt=half.dt, drag__scheme="etd4", output__velocities=True
    )
    whole.run()
    assert_same_state(sim, whole)


def test_cli_resumes_a_saved_file(tmp_path: pathlib.Path) -> None:
    scene = SCENES["paper"]
    part = sandstir.Simulation(scene)
    part.run(0.4)
    path = tmp_path / "part.h5"
    part.save(path)
    assert not sandstir.open(path).complete
    done = subprocess.run([console(), "run", "--resume", path, "--quiet"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    whole = sandstir.Simulation(scene)
    whole.run()
    resumed = sandstir.open(path)
    assert resumed.complete
    assert_same_state(resumed, whole)
    assert_same_series(resumed.series, whole.series)


def test_save_never_overwrites_without_force(tmp_path: pathlib.Path) -> None:
    sim = sandstir.Simulation(SCENES["paper"])
    path = tmp_path / "run.h5"
    sim.save(path)
    before = path.read_bytes()
    sim.step(10)
    with pytest.raises(sandstir.RunFileExistsError, match=r"run\.h5.*force=True") as info:
        sim.save(path)
    assert isinstance(info.value, FileExistsError) and isinstance(info.value, sandstir.SandstirError)
    assert path.read_bytes() == before
    sim.save(str(path), force=True)
    assert sandstir.open(path).steps == 10
    # Nothing is left beside the file: no temporary names.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5", "run.xmf"]


def test_the_sidecar_names_the_final_file(tmp_path: pathlib.Path) -> None:
    sim = sandstir.Simulation(SCENES["paper"])
    sim.save(tmp_path / "a.h5")
    xmf = (tmp_path / "a.xmf").read_text()
    assert "a.h5:/snapshots/0000/positions" in xmf and ".tmp" not in xmf


def test_missing_files(tmp_path: pathlib.Path) -> None:
    absent = tmp_path / "absent.h5"
    for call in (lambda: sandstir.Simulation.load(absent), lambda: sandstir.open(absent)):
        with pytest.raises(sandstir.RunFileNotFoundError, match="absent.h5") as info:
            call()
        assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, sandstir.SandstirError)
    sim = sandstir.Simulation(SCENES["paper"])
    with pytest.raises(FileNotFoundError, match="no folder"):
        sim.save(tmp_path / "nowhere" / "run.h5")
    with pytest.raises(sandstir.RunFileError, match="is a directory"):
        sim.save(tmp_path, force=True)


def damaged_files(tmp_path: pathlib.Path) -> dict[str, tuple[pathlib.Path, str]]:
    import h5py

    good = tmp_path / "good.h5"
    sandstir.Simulation(SCENES["paper"]).save(good)
    text = tmp_path / "text.h5"
    text.write_text("not an HDF5 file\n")
    cut = tmp_path / "cut.h5"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["data"] = np.arange(3)
    no_final = tmp_path / "no_final.h5"
    no_final.write_bytes(good.read_bytes())
    with h5py.File(no_final, "a") as f:
        del f["final"]
    future = tmp_path / "future.h5"
    future.write_bytes(good.read_bytes())
    with h5py.File(future, "a") as f:
        f.attrs["sandstir_format"] = np.uint32(99)
    return {
        "text": (text, "not a readable HDF5 file"),
        "cut": (cut, "not a readable HDF5 file"),
        "foreign": (foreign, "not a sandstir output file"),
        "no_final": (no_final, "/final"),
        "future": (future, "layout 99"),
        "directory": (tmp_path, "is a directory"),
    }


@pytest.mark.parametrize("kind", ["text", "cut", "foreign", "no_final", "future", "directory"])
def test_damaged_files_raise_run_file_errors(tmp_path: pathlib.Path, kind: str) -> None:
    path, why = damaged_files(tmp_path)[kind]
    for call in (sandstir.Simulation.load, sandstir.open):
        with pytest.raises(sandstir.RunFileError, match=why) as info:
            call(path)
        assert str(path) in str(info.value)
        assert not isinstance(info.value, FileNotFoundError)


def test_bad_overrides_on_load_are_scene_errors(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "run.h5"
    sandstir.Simulation(SCENES["paper"]).save(path)
    with pytest.raises(sandstir.SceneError, match="restitutoin"):
        sandstir.Simulation.load(path, collisions__restitutoin=0.5)
    with pytest.raises(sandstir.ParameterError, match="run.t_end"):
        sandstir.Simulation.load(path, {"run.t_end": -1.0})
    assert sandstir.Simulation.load(path, run__t_end=2.0).t_end == 2.0


def test_open_reads_final_state_series_and_snapshots(tmp_path: pathlib.Path) -> None:
    sim = sandstir.Simulation(small_scene(output={"velocities": True}))
    sim.run(0.3)
    path = tmp_path / "run.h5"
    sim.save(path)
    f = sandstir.open(path)
    assert f.path == path and f.source == "<dict>" and f.n == sim.n == 200
    assert f.scene == sim.scene and f.to_toml() == sim.to_toml()
    assert (f.t, f.steps, f.dt, f.t_end, f.complete) == (sim.t, sim.steps, sim.dt, 1.0, False)
    assert_same_state(f, sim)
    np.testing.assert_array_equal(f.positions, sim.positions)
    assert_same_series(f.series, sim.series)
    np.testing.assert_array_equal(f.box_counts(), sim.box_counts())
    assert f.dispersion(10).d == sim.dispersion(10).d
    np.testing.assert_array_equal(f.pm().fraction, sim.pm().fraction)
    np.testing.assert_array_equal(f.snapshot_times, [sim.t])
    snap = f.snapshot(-1)
    assert (snap.index, snap.t, snap.step) == (0, sim.t, sim.steps)
    order = np.argsort(sim.ids)  # snapshots are in particle-id order
    np.testing.assert_array_equal(snap.positions, sim.positions[order])
    assert snap.velocities is not None and sim.velocities is not None
    np.testing.assert_array_equal(snap.velocities, sim.velocities[order])
    with pytest.raises(IndexError, match="holds 1 snapshots"):
        f.snapshot(1)
    assert "run.h5" in repr(f) and "Snapshot(index=0" in repr(snap)


def test_reading_files_does_not_need_h5py(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "run.h5"
    sandstir.Simulation(SCENES["paper"]).save(path)
    code = (
        "import sys, sandstir; f = sandstir.open(sys.argv[1]); "
        "sandstir.Simulation.load(sys.argv[1]); assert f.n == 200; "
        "assert 'h5py' not in sys.modules, 'h5py was imported'"
    )
    done = subprocess.run([sys.executable, "-c", code, path], capture_output=True, text=True,
                          env={**os.environ, "PYTHONWARNINGS": "error"})
    assert done.returncode == 0, done.stderr
