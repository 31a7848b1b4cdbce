"""Parameter sweeps on Dask (sandstir.sweep, `sandstir sweep`, plot.phase): a real LocalCluster
with two worker processes, resume after a kill, failed runs recorded, results bit-identical to
the same runs done one by one, a worker that dies retried."""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time
from typing import Any, Iterator

import numpy as np
import pytest

import sandstir
from sandstir import sweeps

from conftest import HANG_GUARD

distributed = pytest.importorskip("distributed")
pd = pytest.importorskip("pandas")
xr = pytest.importorskip("xarray")

# 200 grains trip the plan's accuracy warnings (radius against the mean free path); the
# sweep records them in its table, and the one-by-one runs here may ignore them.
pytestmark = pytest.mark.filterwarnings("ignore::sandstir.SandstirWarning")

#: Dask's timeouts, as config keys and as the environment of a `sandstir sweep` subprocess.
DASK_TIMEOUTS = {"distributed.comm.timeouts.connect": f"{HANG_GUARD:.0f}s",
                 "distributed.comm.timeouts.tcp": f"{HANG_GUARD:.0f}s",
                 "distributed.scheduler.worker-ttl": f"{HANG_GUARD:.0f}s"}
DASK_ENV = {"DASK_" + k.upper().replace(".", "__").replace("-", "_"): v for k, v in DASK_TIMEOUTS.items()}

#: 200 grains of fig. 1b for a short time: about 0.1 s a run.
TINY = {"particles.count": 200, "run.t_end": 2.0}


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    """A LocalCluster of two worker processes, one thread each, shared by this module."""
    import dask

    # Dask's own connect and heartbeat timeouts (30 s by default) raised to the hang guard: on a
    # machine whose cores are busy with another load, starting worker processes can take longer.
    with dask.config.set({"distributed.nanny.pre-spawn-environ.RAYON_NUM_THREADS": "1",
                          **DASK_TIMEOUTS}):
        cluster = distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )
    c = distributed.Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


def contents(path: pathlib.Path) -> dict[str, tuple[str, bytes]]:
    """Every dataset and attribute of an HDF5 file, as (dtype, raw bytes): NaN equals NaN."""
    h5py = pytest.importorskip("h5py")
    out: dict[str, tuple[str, bytes]] = {}

    def put(name: str, v: Any) -> None:
        a = np.asarray(v)
        out[name] = (a.dtype.str, a.tobytes() if a.dtype.kind != "O" else repr(a.tolist()).encode())

    with h5py.File(path, "r") as f:
        for k, v in f.attrs.items():
            put(f"/@{k}", v)

        def visit(name: str, obj: Any) -> None:
            for k, v in obj.attrs.items():
                # The dimension-scale bookkeeping holds object references, which h5py reads as
                # in-memory handles (different at every read): compared below by the names of
                # the scales each axis has.
                if k not in ("REFERENCE_LIST", "DIMENSION_LIST"):
                    put(f"/{name}@{k}", v)
            if isinstance(obj, h5py.Dataset):
                put(f"/{name}", obj[()])
                scales = [[s.name for s in axis.values()] for axis in obj.dims]
                out[f"/{name}#dims"] = ("dims", repr(scales).encode())

        f.visititems(visit)
    return out


def one_by_one(path: pathlib.Path, overrides: dict[str, Any]) -> None:
    sim = sandstir.Simulation("paper/fig1b", overrides)
    sim.run()
    sim.save(path)


def small_sweep(out: pathlib.Path, client: Any, **kw: Any) -> sweeps.SweepResult:
    return sandstir.sweep(
        "paper/fig1b",
        {"collisions.restitution": [0.5, 0.9, -0.1], "drag.tau": {"start": 0.05, "stop": 0.2, "num": 2, "log": True}},
        out, client, seeds=[1, 2], overrides=TINY, progress=False, **kw,
    )


@pytest.mark.slow
def test_sweep_on_a_local_cluster(tmp_path: pathlib.Path, client: Any) -> None:
    r = small_sweep(tmp_path / "s", client)
    t = r.table
    assert len(t) == 12 and r.meta["runs"] == 12
    # restitution = -0.1 is out of range: those four runs fail with the engine's message, the
    # other eight finish.
    failed = t[t["status"] == "failed"]
    assert len(failed) == 4 and set(failed["collisions.restitution"]) == {-0.1}
    assert all("collisions.restitution = -0.1" in e and "[0, 1]" in e for e in failed["error"])
    done = t[t["status"] == "done"]
    assert len(done) == 8 and not r.complete
    assert np.all(np.isfinite(done["dispersion"])) and np.all(done["dispersion_se"] > 0)
    assert np.all(done["energy"] > 0) and np.all(done["collision_rate"] > 0) and np.all(done["wall_time"] > 0)
    # The log range's values are rounded to what one would type.
    assert sorted(set(t["drag.tau"])) == [0.05, 0.2]
    # Each run file is named by the hash of its resolved scene and is complete.
    for row in done.itertuples():
        over = {**TINY, "collisions.restitution": row[1], "drag.tau": row[2], "run.seed": row.seed}
        toml = sandstir.Simulation("paper/fig1b", over).to_toml()
        rid = hashlib.sha256(toml.encode()).hexdigest()[:16]
        assert row.run_id == rid and row.file == f"runs/{rid}.h5"
        f = sandstir.open(tmp_path / "s" / row.file)
        assert f.complete and f.n == 200 and f.scene["run"]["seed"] == row.seed
    # The same table from the directory, and as xarray over (axes..., seed).
    again = sweeps.load(tmp_path / "s")
    assert len(again.table) == 12 and list(again.table.columns) == list(t.columns)
    ds = r.to_xarray()
    assert dict(ds.sizes) == {"collisions.restitution": 3, "drag.tau": 2, "seed": 2}
    assert list(ds["collisions.restitution"].values) == [0.5, 0.9, -0.1]
    assert ds["drag.tau"].attrs["log"] == 1
    assert np.all(ds["status"].sel({"collisions.restitution": -0.1}).values == "failed")
    assert np.isnan(ds["dispersion"].sel({"collisions.restitution": -0.1})).all()
    picked = ds["dispersion"].sel({"collisions.restitution": 0.9, "drag.tau": 0.2, "seed": 2}).item()
    row = done[(done["collisions.restitution"] == 0.9) & (done["drag.tau"] == 0.2) & (done["seed"] == 2)]
    assert picked == row["dispersion"].item()
    # Seed averages per grid point (stats.combine_seeds): the four points with done runs, two
    # seeds each; the mean is the mean of the seed values, the error the larger of the
    # propagated block error and the seed-to-seed standard error.
    avg = r.seed_average()
    assert len(avg) == 4 and set(avg["n_seeds"]) == {2}
    for _, a in avg.iterrows():
        runs = done[(done["collisions.restitution"] == a["collisions.restitution"]) & (done["drag.tau"] == a["drag.tau"])]
        d, se = runs["dispersion"].to_numpy(), runs["dispersion_se"].to_numpy()
        block, seed = np.sqrt(np.sum(se**2)) / 2, np.std(d, ddof=1) / np.sqrt(2)
        assert a["mean"] == pytest.approx(d.mean(), rel=1e-12)
        assert a["se"] == pytest.approx(max(block, seed), rel=1e-12)
        assert a["error_from"] == ("blocks" if block >= seed else "seeds") and not a["bimodal"]
    with pytest.raises(ValueError, match="no_such_column"):
        r.seed_average("no_such_column")


@pytest.mark.slow
def test_results_equal_runs_done_one_by_one(tmp_path: pathlib.Path, client: Any) -> None:
    r = sandstir.sweep("paper/fig1b", {"collisions.restitution": [0.5, 0.9]}, tmp_path / "s", client,
                       seeds=2, overrides=TINY, progress=False)
    assert r.complete
    for row in r.table.itertuples():
        mine = tmp_path / f"mine-{row.Index}.h5"
        one_by_one(mine, {**TINY, "collisions.restitution": row[1], "run.seed": row.seed})
        # Same scene and seed: every dataset and attribute bit for bit (results do not depend
        # on the thread count: the worker used one, this process the default). Compared by
        # content, since provenance attributes (scene_name) may differ between the two paths.
        theirs = contents(tmp_path / "s" / row.file)
        assert theirs == contents(mine)
        assert len(theirs) > 50 and "/final/positions" in theirs and "/@scene_toml" in theirs
        f = sandstir.open(mine)
        # A sine flow: the row is summarized with its period (t_end = 2 holds no whole period of
        # T = 10, so the records are averaged plainly and there is no stroboscopic value).
        summary = sandstir.stats.summarize(f.series, 200, period=sandstir.stats.flow_period(f.scene))
        assert summary.periods == row.periods == 0
        assert summary.dispersion.mean == row.dispersion and summary.energy.mean == row.energy
        assert summary.dispersion_stroboscopic is None and np.isnan(row.dispersion_stroboscopic)


@pytest.mark.slow
def test_resume_keeps_complete_runs_and_redoes_partial_ones(tmp_path: pathlib.Path, client: Any) -> None:
    out = tmp_path / "s"
    first = sandstir.sweep("paper/fig1b", {"collisions.restitution": [0.5, 0.7, 0.9]}, out, client,
                           overrides=TINY, progress=False)
    files = [out / f for f in first.table["file"]]
    before = {f: (f.stat().st_ino, f.stat().st_mtime_ns) for f in files}
    # Make the middle run partial: its state halfway, saved with complete = 0.
    sim = sandstir.Simulation("paper/fig1b", {**TINY, "collisions.restitution": 0.7, "run.seed": 1})
    sim.run(1.0)
    sim.save(files[1], force=True)
    assert not sandstir.open(files[1]).complete
    partial = (files[1].stat().st_ino, files[1].stat().st_mtime_ns)
    second = sandstir.sweep("paper/fig1b", {"collisions.restitution": [0.5, 0.7, 0.9]}, out, client,
                            overrides=TINY, progress=False)
    assert second.complete
    for f in (files[0], files[2]):
        assert (f.stat().st_ino, f.stat().st_mtime_ns) == before[f]
    assert (files[1].stat().st_ino, files[1].stat().st_mtime_ns) != partial
    assert sandstir.open(files[1]).complete
    # Kept runs keep their wall time from the first table.
    w1 = first.table.set_index("run_id")["wall_time"]
    w2 = second.table.set_index("run_id")["wall_time"]
    for rid in (first.table["run_id"][0], first.table["run_id"][2]):
        assert w2[rid] == pytest.approx(w1[rid], rel=1e-12)
    # force redoes everything.
    sandstir.sweep("paper/fig1b", {"collisions.restitution": [0.5, 0.7, 0.9]}, out, client,
                   overrides=TINY, progress=False, force=True)
    assert files[0].stat().st_mtime_ns != before[files[0]][1] or files[0].stat().st_ino != before[files[0]][0]


class _DieOnce(distributed.WorkerPlugin):  # type: ignore[misc]
    """Ends its worker process the first time any worker starts a task (marker file)."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def transition(self, key: Any, start: str, finish: str, **kwargs: Any) -> None:
        if finish == "executing":
            try:
                fd = os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                return
            os.close(fd)
            os._exit(1)


@pytest.mark.slow
def test_a_worker_that_dies_has_its_run_retried(tmp_path: pathlib.Path, client: Any) -> None:
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    marker = tmp_path / "died"
    client.register_plugin(_DieOnce(str(marker)), name="die-once")
    try:
        r = sandstir.sweep("paper/fig1b", {"collisions.restitution": [0.5, 0.9]}, tmp_path / "s", client,
                           seeds=2, overrides=TINY, progress=False)
    finally:
        client.unregister_worker_plugin("die-once")
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert marker.exists(), "no worker died: the test did not test anything"
    assert r.complete and len(r.table) == 4
    client.wait_for_workers(2, timeout=HANG_GUARD)


@pytest.mark.slow
def test_phase_diagram_png(tmp_path: pathlib.Path, client: Any) -> None:
    pytest.importorskip("matplotlib")
    from sandstir import plot

    r = small_sweep(tmp_path / "s", client)
    fig = plot.phase(r)
    png = tmp_path / "phase.png"
    fig.savefig(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ax = fig.axes[0]
    assert ax.get_xlabel() == "collisions.restitution" and ax.get_ylabel() == "drag.tau"
    assert ax.get_yscale() == "log"  # drag.tau was a log range
    # The CLI draws the same from the directory.
    out = subprocess.run([sys.executable, "-m", "sandstir", "plot", str(tmp_path / "s")],
                         capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "s" / "phase.png").read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ValueError, match="two axes"):
        plot.phase(r, x="drag.tau", y="drag.tau")


def sweep_file(tmp_path: pathlib.Path, body: str) -> pathlib.Path:
    p = tmp_path / "sweep.toml"
    p.write_text(textwrap.dedent(body))
    return p


def cli(*args: object, **kw: Any) -> subprocess.CompletedProcess[str]:
    kw.setdefault("timeout", HANG_GUARD)
    return subprocess.run([sys.executable, "-m", "sandstir", *map(str, args)], capture_output=True,
                          text=True, env={**os.environ, **DASK_ENV}, **kw)


@pytest.mark.slow
def test_cli_sweep_killed_and_restarted(tmp_path: pathlib.Path) -> None:
    # Four runs of about a second each on one worker, one after another. The test kills the
    # sweep as soon as the first run file appears (it polls every millisecond), so three runs
    # are still to do: for the kill to come after the last of them, the machine would have to
    # finish three runs within one poll, a thousand times faster than it runs them. A slower
    # or loaded machine only makes each run longer. The wait for the first file guards against
    # a hang only.
    spec = sweep_file(tmp_path, """\
        base = "paper/fig1b"
        seeds = 4
        [set]
        "particles.count" = 200
        [run]
        t_end = 40.0
        [axes]
        "collisions.restitution" = [0.9]
    """)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "sandstir", "sweep", str(spec), "--out", str(out),
                             "--workers", "1", "--quiet"], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, **DASK_ENV})
    runs = out / "runs"
    deadline = time.monotonic() + HANG_GUARD
    try:
        while time.monotonic() < deadline:
            if runs.is_dir() and list(runs.glob("*.h5")):
                break
            time.sleep(0.001)
        else:
            pytest.fail(f"no run finished within {HANG_GUARD:.0f} s (a hang)")
    finally:
        # The sweep and its cluster (its own session): killed at once, no clean-up.
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    finished = {f: (f.stat().st_ino, f.stat().st_mtime_ns) for f in runs.glob("*.h5")}
    assert 1 <= len(finished) < 4
    again = cli("sweep", spec, "--out", out, "--workers", "1", "--quiet")
    assert again.returncode == 0, again.stderr
    assert "4 of 4 runs done, 0 failed" in again.stdout
    for f, stamp in finished.items():
        assert (f.stat().st_ino, f.stat().st_mtime_ns) == stamp, f"{f.name} was redone"
    table = pd.read_csv(out / "summary.csv")
    assert sorted(table["seed"]) == [1, 2, 3, 4] and set(table["status"]) == {"done"}
    assert len(list(runs.glob("*.h5"))) == 4 and not list(runs.glob(".*.tmp"))


@pytest.mark.slow
def test_cli_reports_failed_runs(tmp_path: pathlib.Path) -> None:
    spec = sweep_file(tmp_path, """\
        base = "paper/fig1b"
        [set]
        "particles.count" = 200
        "run.t_end" = 1.0
        [axes]
        "collisions.restitution" = [0.8, 1.5]
    """)
    out = cli("sweep", spec, "--out", tmp_path / "out", "--workers", "1")
    assert out.returncode == 1, out.stderr
    assert "1 of 2 runs done, 1 failed" in out.stdout
    assert "collisions.restitution = 1.5" in out.stderr and "Traceback" not in out.stderr
    meta = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert meta["axes"] == [{"key": "collisions.restitution", "values": [0.8, 1.5], "log": False}]


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('base = "paper/fig1b"\n[axes]\n"collisions.tau_cc" = [1, 2]\n', "tau_cc"),
        ('base = "paper/fig1b"\n[axes]\n"drag.tau" = {start = 1, stop = 2}\n', "num"),
        ('base = "paper/fig1b"\n[axes]\n"drag.tau" = {start = 0, stop = 2, num = 3, log = true}\n', "start > 0"),
        ('base = "paper/fig1b"\nseeds = 0\n[axes]\n"drag.tau" = [1]\n', "seeds = 0"),
        ('base = "paper/fig1b"\n[axes]\n"drag.tau" = [0.1, 0.1]\n', "twice"),
        ('base = "paper/fig1b"\nworkers = 2\n[axes]\n"drag.tau" = [0.1]\n', "unknown key `workers`"),
        ('base = "nope/none"\n[axes]\n"drag.tau" = [0.1]\n', "nope/none"),
        ('base = "paper/fig1b"\n[axes]\n"run.seed" = [1, 2]\n', "seeds"),
        ('base = "paper/fig1b"\n[axes]\n"drag.tau" = 0.1\n', "list of values"),
        ('base = "paper/fig1b"\naxes = 3\n', "axes"),
    ],
)
def test_bad_sweep_files_name_the_field(tmp_path: pathlib.Path, body: str, message: str) -> None:
    spec = sweep_file(tmp_path, body)
    with pytest.raises(sandstir.SweepError, match=message.replace("(", r"\(")) as e:
        sweeps.run_spec(sweeps.load_spec(spec), tmp_path / "out", progress=False)
    assert isinstance(e.value, ValueError)


def test_cli_bad_input_is_one_line_and_exit_2(tmp_path: pathlib.Path) -> None:
    spec = sweep_file(tmp_path, 'base = "paper/fig1b"\n[axes]\n"collisions.tau_cc" = [1, 2]\n')
    out = cli("sweep", spec, "--out", tmp_path / "out")
    assert out.returncode == 2
    assert out.stderr.startswith("error: ") and len(out.stderr.splitlines()) == 1
    assert "tau_cc" in out.stderr
    missing = cli("sweep", tmp_path / "absent.toml")
    assert missing.returncode == 2 and "absent.toml" in missing.stderr
    assert cli("sweep").returncode == 2


def test_spec_from_toml(tmp_path: pathlib.Path) -> None:
    (tmp_path / "scene.toml").write_text('[particles]\ncount = 100\n[run]\nseed = 7\n')
    spec = sweeps.load_spec(sweep_file(tmp_path, """\
        base = "scene.toml"
        [run]
        t_end = 3.0
        [axes]
        "drag.tau" = {start = 0.01, stop = 1, num = 3, log = true}
        collisions = {restitution = [0.5, 1.0]}
        "particles.count" = {start = 100, stop = 300, num = 3}
    """))
    assert isinstance(spec.base, dict) and spec.base["particles"]["count"] == 100
    assert [a.key for a in spec.axes] == ["drag.tau", "collisions.restitution", "particles.count"]
    assert spec.axes[0].values == (0.01, 0.1, 1.0) and spec.axes[0].log
    assert spec.axes[2].values == (100, 200, 300)  # integer ends, integer values
    assert spec.seeds == (7,)  # the scene's own seed
    assert spec.overrides == {"run.t_end": 3.0}
    assert spec.shape == (3, 2, 3, 1)


def test_core_works_without_dask(tmp_path: pathlib.Path) -> None:
    # `import sandstir` and the CLI's `run` need neither dask nor pandas; `sweep` says what
    # to install.
    block = "import sys; sys.modules.update(dask=None, distributed=None, pandas=None, xarray=None); "
    code = block + "import sandstir, sandstir.sweeps, sandstir.plot; print(sandstir.sweep.__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "sweep", out.stderr
    run = block + ("sys.argv = ['sandstir', 'run', 'paper/fig1b', '--set', 'run.t_end=0.1', '--set', "
                   "'particles.count=100', '--out', 'f.h5', '--quiet']; from sandstir._cli import main; main()")
    out = subprocess.run([sys.executable, "-c", run], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert sandstir.open(tmp_path / "f.h5").complete
    spec = sweep_file(tmp_path, 'base = "paper/fig1b"\n[axes]\n"drag.tau" = [0.1]\n')
    cmd = block + f"sys.argv = ['sandstir', 'sweep', {str(spec)!r}]; from sandstir._cli import main; main()"
    out = subprocess.run([sys.executable, "-c", cmd], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 2 and "pip install 'sandstir[sweep]'" in out.stderr
    assert "Traceback" not in out.stderr


def test_missing_dask_is_a_clear_error(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ImportError, match=r"pip install 'sandstir\[sweep\]'"):
        sandstir.sweep("paper/fig1b", {"drag.tau": [0.1]}, tmp_path / "s")
    assert not (tmp_path / "s").exists()


def test_example_sweep_file_parses() -> None:
    root = pathlib.Path(__file__).resolve().parents[2]
    spec = sweeps.load_spec(root / "examples" / "sweep_fig1b.toml")
    assert spec.shape == (3, 3, 2) and spec.base == "paper/fig1b"
    assert all(a.log for a in spec.axes) and spec.overrides["particles.count"] == 500


def test_a_sweep_over_a_gridded_flow_finds_its_field(tmp_path: pathlib.Path, client: Any) -> None:
    # The base scene names its field file relative to itself; the workers (other processes, in
    # another working directory) find it, and every run file records the field's checksum.
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    n = 32
    x = np.arange(n) / n
    k = 2.0 * np.pi
    field = sandstir.GriddedFlow(x=x, y=x, psi=np.sin(k * x)[None, :] * np.sin(k * x)[:, None] / k)
    field.save(scenes / "cells.h5")
    (scenes / "grains.toml").write_text(textwrap.dedent("""
        [particles]
        count = 200
        [flow]
        kind = "gridded"
        file = "cells.h5"
        [collisions]
        model = "paper"
        tau_c = 0.1
        [run]
        t_end = 1.0
    """))
    r = sandstir.sweep(scenes / "grains.toml", {"drag.tau": [0.05, 0.2]}, tmp_path / "s", client,
                       progress=False)
    assert r.complete and len(r.table) == 2
    for row in r.table.itertuples():
        f = sandstir.open(tmp_path / "s" / row.file)
        assert f.attributes["flow_checksum"] == field.checksum
        assert f.attributes["flow_file"] == str((scenes / "cells.h5").resolve())
