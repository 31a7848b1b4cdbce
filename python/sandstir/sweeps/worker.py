"""What runs on a Dask worker: the task pickled to it (:class:`_Task`) and :func:`run_task`,
which builds the run's scene, checks its hash against the client's, runs it, saves the run file
and returns its summary row. Dask pickles both by module path (``sandstir.sweeps.worker``)."""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass
from typing import Any

from sandstir import _core
from sandstir.exceptions import SandstirError, SweepError
from sandstir.sweeps.points import scene_hash
from sandstir.sweeps.rows import _failed_row, _summary_row


@dataclass(frozen=True)


class _Task:
    """What a worker needs for one run (pickled to it)."""

    base: str | dict[str, Any]
    overrides: dict[str, Any]
    run_id: str
    path: str


def run_task(task: _Task) -> dict[str, Any]:
    """Runs one sweep run (on a worker): builds the scene, runs it to t_end on one engine
    thread, saves the run file and returns its summary row. Errors of sandstir (a parameter,
    a collapse, a file) are returned as a failed row, never raised."""
    # One engine thread per worker; must be set before the process's first parallel step.
    os.environ.setdefault("RAYON_NUM_THREADS", "1")
    start = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sim = _core.Simulation(task.base, task.overrides)
        got = scene_hash(sim.to_toml())
        if got != task.run_id:
            raise SweepError(
                f"the worker resolves this run's scene to {got}, the client to {task.run_id}: "
                f"are client and workers on the same sandstir version (worker: {_core.__version__})?"
            )
        sim.run()
        sim.save(task.path, force=True)
        row = _summary_row(sim.series, sim.n, sim.dispersion().sd_null, sim.t, sim.scene)
        row["warnings"] = "\n".join(str(w.message) for w in caught)
    except (SandstirError, ValueError) as e:
        row = _failed_row(f"{type(e).__name__}: {e}")
    row["wall_time"] = time.perf_counter() - start
    return row
