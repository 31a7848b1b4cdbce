"""Running a sweep: the Dask client (given, a scheduler address, or a LocalCluster of one-thread
workers), the directory lock, :func:`run_spec` (resolve, keep complete run files, submit the
rest, grow the table as runs finish) and :func:`sweep`, its Python entry point."""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Any, Iterator, Mapping

from sandstir._progress import Progress
from sandstir.exceptions import SweepError
from sandstir.sweeps.points import _Point, _resolve
from sandstir.sweeps.result import SweepResult, load
from sandstir.sweeps.rows import _failed_row, _row_from_file
from sandstir.sweeps.spec import SweepSpec, make_spec
from sandstir.sweeps.table import _atomic, _metadata, _previous_rows, _Table
from sandstir.sweeps.worker import _Task, run_task

_DASK_MISSING = "sandstir sweeps need dask and distributed: pip install 'sandstir[sweep]'"


def _dask() -> Any:
    try:
        import distributed
    except ImportError as e:
        raise ImportError(_DASK_MISSING) from e
    return distributed


@contextlib.contextmanager


def _lock(out: Path) -> Iterator[None]:
    """One sweep at a time per directory (the OS releases the lock if the process dies)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    with open(out / ".lock", "w") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise SweepError(f"`{out}`: another sweep is writing this directory") from None
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


@contextlib.contextmanager


def _client(client: Any, scheduler: str | None, workers: int | None) -> Iterator[Any]:
    distributed = _dask()
    if client is not None:
        yield client
        return
    if scheduler is not None:
        c = distributed.Client(scheduler)
        try:
            yield c
        finally:
            c.close()
        return
    import dask

    n = workers or os.cpu_count() or 1
    # One engine thread per worker process (the engine's pool reads RAYON_NUM_THREADS).
    with dask.config.set({"distributed.nanny.pre-spawn-environ.RAYON_NUM_THREADS": "1"}):
        cluster = distributed.LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )
    try:
        c = distributed.Client(cluster)
        try:
            yield c
        finally:
            c.close()
    finally:
        cluster.close()


def _note(p: _Point, row: Mapping[str, Any]) -> str:
    params = " ".join(f"{k}={v}" for k, v in p.params.items())
    if row["status"] == "done":
        return f"[{params}] D = {row['dispersion']:.4g} ± {row['dispersion_se']:.2g}"
    return f"[{params}] failed: {row['error']}"


def run_spec(
    spec: SweepSpec,
    out: str | os.PathLike[str],
    *,
    client: Any = None,
    scheduler: str | None = None,
    workers: int | None = None,
    force: bool = False,
    progress: bool | None = None,
    retries: int = 2,
) -> SweepResult:
    """Runs a :class:`SweepSpec` into the directory ``out`` (see :func:`sweep`)."""
    _dask()  # a clear error before any work if dask is missing
    import pandas  # type: ignore[import-untyped, unused-ignore]  # noqa: F401

    d = Path(out)
    if d.exists() and not d.is_dir():
        raise SweepError(f"--out `{d}` exists and is not a directory")
    points = _resolve(spec)
    runs = d / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    with _lock(d):
        # Temporary files of saves that a killed sweep left behind.
        for tmp in runs.glob(".*.h5.*.tmp"):
            with contextlib.suppress(OSError):
                tmp.unlink()
        meta = _metadata(spec, points)
        _atomic(d / "sweep.json", lambda p: p.write_text(json.dumps(meta, indent=1) + "\n"))
        table = _Table(d, spec, points)
        previous = {} if force else _previous_rows(d)
        todo: list[_Point] = []
        for p in points:
            if p.error is not None:
                table.set(p, _failed_row(p.error))
                continue
            path = runs / f"{p.run_id}.h5"
            row = None if force or not path.exists() else _row_from_file(path)
            if row is None:
                todo.append(p)
                continue
            old = previous.get(p.run_id)
            if old is not None and isinstance(old.get("wall_time"), float):
                row["wall_time"] = old["wall_time"]
                row["warnings"] = old.get("warnings") or ""
            table.set(p, row)
        table.write()
        bar = Progress(len(points), enabled=progress)
        bar.done = sum(r["status"] == "done" for r in table.rows.values())
        bar.failed = sum(r["status"] == "failed" for r in table.rows.values())
        bar.skipped = bar.done
        bar.show()
        if todo:
            _execute(spec, todo, runs, table, bar, client, scheduler, workers, retries)
        table.write()
        bar.running = 0
        bar.close()
    return load(d)


def _execute(spec: SweepSpec, todo: list[_Point], runs: Path, table: _Table, bar: Progress,
             client: Any, scheduler: str | None, workers: int | None, retries: int) -> None:
    distributed = _dask()
    with _client(client, scheduler, workers) as c:
        futures = {}
        for p in todo:
            task = _Task(spec.base, p.overrides, p.run_id, str((runs / f"{p.run_id}.h5").resolve()))
            f = c.submit(run_task, task, retries=retries, pure=False, key=f"sandstir-run-{p.index}-{p.run_id}")
            futures[f] = p
        pending = set(futures)
        try:
            while pending:
                threads = sum(c.nthreads().values()) or 1
                bar.running = min(threads, len(pending))
                bar.show()
                try:
                    done, pending = distributed.wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    continue
                for f in done:
                    p = futures[f]
                    if f.status == "finished":
                        row = f.result()
                    else:
                        exc = f.exception()
                        row = _failed_row(f"{type(exc).__name__}: {exc}")
                    table.set(p, row)
                    bar.running = min(threads, len(pending))
                    bar.finished(row["status"] == "done", _note(p, row))
                table.write(every=2.0)
        finally:
            for f in pending:
                f.cancel()


def sweep(
    base: Any,
    axes: Mapping[str, Any],
    out: str | os.PathLike[str],
    client: Any = None,
    *,
    seeds: Any = None,
    overrides: Mapping[str, Any] | None = None,
    workers: int | None = None,
    force: bool = False,
    progress: bool | None = None,
    retries: int = 2,
) -> SweepResult:
    """Runs every combination of ``axes`` and ``seeds`` on ``base`` into the directory ``out``
    and returns the summary.

    ``base``: a bundled scene name, a scene file or a scene dict. ``axes`` maps dotted scene
    keys to a list of values or a range ``{"start": a, "stop": b, "num": n}`` (add
    ``"log": True`` for a log range); it may hold ``"seeds"``. ``seeds``: a count N (seeds 1 to
    N) or a list (default: the scene's seed). ``overrides``: dotted keys applied to every run
    (``{"run.t_end": 50}``).

    ``client``: a ``distributed.Client`` to run on; by default a ``LocalCluster`` of
    ``workers`` processes (default: one per core) with one engine thread each is started and
    stopped. Complete run files already in ``out`` are kept unless ``force``. A run that fails
    (a parameter out of range, a collapse stop) is recorded with its error and the others go on;
    a run whose worker dies is retried (Dask's ``retries`` and allowed failures).
    ``progress``: show done/running/failed and an ETA (default: in a terminal or notebook).
    Bad arguments raise :class:`sandstir.SweepError` (a ``ValueError``); a missing dask
    ``ImportError``.
    """
    spec = make_spec(base, axes, seeds=seeds, overrides=overrides)
    return run_spec(spec, out, client=client, workers=workers, force=force, progress=progress, retries=retries)
