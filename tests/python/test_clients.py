"""Run files in the clients scientists use, for real: xarray with h5netcdf and with netCDF4,
h5py, ParaView's XDMF readers (headless pvpython), on a finished run and on a run that is
still being written (docs/output.md, "Reading with xarray and netCDF", "Watching a run").

The binary is $SANDSTIR_BIN (scripts/test.sh), else target/debug/sandstir. ParaView comes from
Debian (`apt-get install paraview python3-paraview xvfb`, which .ci/run does); where pvpython
is missing the ParaView tests fail when SANDSTIR_REQUIRE_CLIENTS=1 (CI) and skip otherwise.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import sandstir
from conftest import sandstir_binary

h5py = pytest.importorskip("h5py")
xr = pytest.importorskip("xarray")

ROOT = Path(__file__).resolve().parents[2]
ENGINES = ["h5netcdf", "netcdf4"]
READERS = ["XDMFReader", "Xdmf3ReaderS", "Xdmf3ReaderT"]
N = 300


def binary() -> Path:
    return sandstir_binary()


def scene_args(t_end: float, snapshot_every: float) -> list[str]:
    return [
        "paper/fig1c", "--quiet",
        "--set", f"particles.count={N}", "--set", f"run.t_end={t_end}",
        "--set", f"output.snapshot_every={snapshot_every}", "--set", "output.velocities=true",
    ]


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("clients") / "run.h5"
    subprocess.run([binary(), "run", *scene_args(2.0, 0.5), "--out", out], check=True, capture_output=True, timeout=600)
    return out


class Live:
    """A `sandstir run` that goes on until stopped, and its file once the first checkpoint is in
    place. Nothing here depends on timing: the run is far longer than any check (t_end = 1e6),
    and each check asserts afterwards that the run was still going."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / "live.h5"
        self.proc = subprocess.Popen(
            [binary(), "run", *scene_args(1e6, 0.5), "--out", self.path],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + 300  # a guard against a hang only
        while not (self.path.exists() and self.path.with_suffix(".xmf").exists()):
            assert self.proc.poll() is None, self.proc.stderr.read().decode() if self.proc.stderr else ""
            assert time.monotonic() < deadline, "the run wrote no file"
            time.sleep(0.05)

    def assert_running(self) -> None:
        assert self.proc.poll() is None, "the run ended during the check, which then proves nothing"

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        code = self.proc.wait(timeout=300)
        if self.proc.stderr is not None:
            self.proc.stderr.close()
        return code


@pytest.fixture
def live(tmp_path: Path):
    run = Live(tmp_path)
    yield run
    run.stop()


def open_quietly(path: Path, group: str, engine: str) -> tuple[Any, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = xr.open_dataset(path, group=group, engine=engine).load()
    return ds, [str(w.message) for w in caught]


@pytest.mark.parametrize("engine", ENGINES)
def test_xarray_opens_every_group_with_named_dimensions_coordinates_and_units(finished, engine):
    with h5py.File(finished, "r") as f:
        names = sorted(k for k in f["snapshots"] if k.isdigit())
        stacked = np.stack([f["snapshots"][k]["positions"][:] for k in names])
        times = [f["snapshots"][k].attrs["t"] for k in names]
        series_t = f["series/t"][:]
        typed = dict(f["scene"].attrs)
    series, w1 = open_quietly(finished, "series", engine)
    assert w1 == [], w1  # no phony dimensions
    assert list(series.sizes) == ["t"] and "t" in series.coords
    assert np.array_equal(series.t.values, series_t)
    assert series.energy.dims == ("t",) and series.energy.attrs["units"] == "L^2/T^2"
    assert series.dispersion.attrs["long_name"].startswith("index of dispersion")
    snaps, w2 = open_quietly(finished, "snapshots", engine)
    assert w2 == [], w2
    assert snaps.positions.dims == ("t", "particle", "component")
    assert snaps.positions.shape == (len(names), N, 2)
    assert np.array_equal(snaps.positions.values, stacked)
    assert list(snaps.t.values) == times and snaps.t.attrs["units"] == "T"
    assert list(snaps.component.values) == ["x", "y"]
    assert np.array_equal(snaps.particle.values, np.arange(N))
    assert snaps.velocities.attrs["units"] == "L/T"
    final, w3 = open_quietly(finished, "final", engine)
    assert w3 == [] and final.positions.dims == ("slot", "component") and final.ids.dims == ("slot",)
    pm, w4 = open_quietly(finished, "pm", engine)
    assert w4 == [] and pm.fraction.dims == ("m",) and abs(float(pm.fraction.sum()) - 1) < 1e-12
    scene, w5 = open_quietly(finished, "scene", engine)
    assert w5 == []
    # Every scene attribute survives, the booleans included (netCDF drops HDF5 enums).
    assert set(scene.attrs) == set(typed)
    assert int(scene.attrs["output.velocities"]) == 1 and int(scene.attrs["output.positions"]) == 1


def test_to_xarray_is_the_whole_run(finished):
    run = sandstir.open(finished)
    ds = run.to_xarray()
    s = run.series
    assert np.array_equal(ds.t.values, s["t"]) and np.array_equal(ds.energy.values, s["energy"])
    assert ds.positions.dims == ("t_snapshot", "particle", "component")
    for i in range(len(run.snapshot_times)):
        snap = run.snapshot(i)
        assert np.array_equal(ds.positions.values[i], snap.positions)
        assert np.array_equal(ds.velocities.values[i], snap.velocities)
        assert ds.t_snapshot.values[i] == snap.t and ds.step_snapshot.values[i] == snap.step
    assert ds.positions.attrs["units"] == "L" and ds.energy.attrs["units"] == "L^2/T^2"
    assert abs(float(ds.pm_fraction.sum()) - 1) < 1e-12
    assert ds.attrs["seed"] == run.attributes["seed"] and ds.attrs["sandstir_format"] == 2
    assert run.format == 2 and run.running is False
    # It round-trips through netCDF (what a user does next with it).
    back = finished.with_name("roundtrip.nc")
    ds.to_netcdf(back, engine="h5netcdf")
    assert np.array_equal(xr.open_dataset(back, engine="h5netcdf").positions.values, ds.positions.values)


def test_to_xarray_stacks_the_clustering_measures(tmp_path):
    out = tmp_path / "c.h5"
    subprocess.run(
        [binary(), "run", *scene_args(1.0, 0.5), "--out", out,
         "--set", 'analysis.snapshots=["scales", "pair_correlation", "voronoi"]'],
        check=True, capture_output=True, timeout=600,
    )
    run = sandstir.open(out)
    ds = run.to_xarray()
    k = len(run.snapshot_times)
    last = run.snapshot(-1).clustering
    assert ds.pair_correlation_g.dims == ("t_snapshot", "pair_correlation_r")
    assert np.array_equal(ds.pair_correlation_g.values[-1], last["pair_correlation"]["g"])
    assert np.array_equal(ds.pair_correlation_r.values, last["pair_correlation"]["r"])
    assert ds.scales_d.shape == (k, len(last["scales"]["side"]))
    assert ds.voronoi_areas.dims == ("t_snapshot", "particle")
    # The areas of each snapshot sum to L^2 (L = 1 here), to round-off of N terms.
    assert np.allclose(ds.voronoi_areas.sum("particle").values, 1.0, rtol=0, atol=1e-12 * N)
    assert ds.voronoi_sd.dims == ("t_snapshot",)


def pvpython(reader: str, xmf: Path) -> dict[str, Any]:
    exe = shutil.which("pvpython")
    xvfb = shutil.which("xvfb-run")
    if exe is None or xvfb is None:
        if os.environ.get("SANDSTIR_REQUIRE_CLIENTS") == "1":
            pytest.fail("pvpython or xvfb-run missing (apt-get install paraview python3-paraview xvfb)")
        pytest.skip("ParaView (pvpython) is not installed")
    r = subprocess.run(
        [xvfb, "-a", exe, str(ROOT / "tests" / "paraview" / "check_run.py"), reader, str(xmf)],
        capture_output=True, text=True, timeout=600,
    )
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    assert r.returncode == 0 and lines, f"{reader} failed (exit {r.returncode}):\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    return json.loads(lines[-1][len("RESULT "):])


def check_paraview(result: dict[str, Any], h5: Path) -> None:
    """Points, cells, times and values that the reader loaded, against the file."""
    with h5py.File(h5, "r") as f:
        names = sorted(k for k in f["snapshots"] if k.isdigit())
        times = [float(f["snapshots"][k].attrs["t"]) for k in names]
        # A file still being written may hold more snapshots than the sidecar ParaView read.
        assert 1 <= len(result["times"]) <= len(times)
        assert result["times"] == times[: len(result["times"])]
        for step, name in zip(result["steps"], names):
            assert step["points"] == N and step["cells"] == N, step
            assert step["arrays"] == {"velocity": 3}, step
            g = f["snapshots"][name]
            k = len(step["first_points"])
            assert np.array_equal(np.array(step["first_points"])[:, :2], g["positions"][:k])
            assert np.array_equal(np.array(step["first_velocities"])[:, :2], g["velocities"][:k])


@pytest.mark.parametrize("reader", READERS)
def test_paraview_reads_a_finished_run(finished, reader):
    check_paraview(pvpython(reader, finished.with_suffix(".xmf")), finished)


@pytest.mark.parametrize("reader", READERS)
def test_paraview_reads_a_run_that_is_being_written(live, reader):
    result = pvpython(reader, live.path.with_suffix(".xmf"))
    live.assert_running()
    check_paraview(result, live.path)


def test_clients_with_default_settings_read_a_run_that_is_being_written(live):
    # h5py and netCDF with HDF5's default file locking: the run must not hold the lock.
    env_lock = os.environ.get("HDF5_USE_FILE_LOCKING")
    assert env_lock in (None, "TRUE", "1"), "this test is about the default locking"
    with h5py.File(live.path, "r") as f:
        k = len([n for n in f["snapshots"] if n.isdigit()])
        assert f["snapshots/positions"].shape == (k, N, 2)
        assert f.attrs["complete"] == 0
    for engine in ENGINES:
        ds, caught = open_quietly(live.path, "snapshots", engine)
        assert caught == [] and ds.positions.shape[1:] == (N, 2)
    run = sandstir.open(live.path)
    assert run.running is True and run.complete is False
    info = subprocess.run([binary(), "info", live.path], capture_output=True, text=True, timeout=300)
    assert info.returncode == 0, info.stderr
    assert "running: a sandstir run is writing it" in info.stdout and "stopped early" not in info.stdout
    live.assert_running()
    assert live.stop() == 130
    assert sandstir.open(live.path).running is False
    after = subprocess.run([binary(), "info", live.path], capture_output=True, text=True, timeout=300)
    assert "stopped early" in after.stdout and "running" not in after.stdout


def test_a_reader_that_keeps_the_file_open_keeps_its_checkpoint(live):
    # h5py holds the file (and HDF5's shared lock) while the run checkpoints many times; the
    # run must not write into the copy under it (swap::SafeWriter::claim).
    with h5py.File(live.path, "r") as f:
        k = len([n for n in f["snapshots"] if n.isdigit()])
        t0 = f["final"].attrs["t"]
        before = f["final/positions"][:]
        # Wait until the file was replaced three times: by the other copy, then by the copy we
        # hold (which the run had to renew first), then by the other again.
        inode = live.path.stat().st_ino
        changes = 0
        deadline = time.monotonic() + 300  # a guard against a hang only
        while changes < 3:
            now = live.path.stat().st_ino
            if now != inode:
                changes, inode = changes + 1, now
            assert time.monotonic() < deadline, "the run made no new checkpoint"
            time.sleep(0.002)
        live.assert_running()
        assert len([n for n in f["snapshots"] if n.isdigit()]) == k
        assert f["final"].attrs["t"] == t0 and np.array_equal(f["final/positions"][:], before)
        assert f["snapshots/positions"].shape[0] == k
        assert np.array_equal(f["snapshots/positions"][k - 1], f["snapshots"][f"{k - 1:04}"]["positions"][:])
    # The live file is a later checkpoint.
    with h5py.File(live.path, "r") as g:
        assert g["final"].attrs["t"] > t0


def test_a_layout_1_file_still_opens(tmp_path):
    # Written by sandstir at 207f807, the last commit of layout 1 (crates/sandstir-cli/tests/format1.rs).
    old = ROOT / "crates" / "sandstir-cli" / "tests" / "data" / "format1.h5"
    run = sandstir.open(old)
    assert run.format == 1 and run.complete and len(run.snapshot_times) == 11
    snap = run.snapshot(-1)
    with h5py.File(old, "r") as f:
        assert np.array_equal(snap.positions, f["snapshots/0010/positions"][:])
        assert f.attrs["sandstir_format"] == 1
    ds = run.to_xarray()
    assert ds.positions.shape == (11, run.n, 2) and "pair_correlation_g" in ds
