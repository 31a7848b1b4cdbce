"""Parameter sweeps on Dask: a base scene, axes over any scene key and seeds, one run file per
run and one summary table (``pip install sandstir[sweep]``; docs/sweeps.md).

>>> import sandstir
>>> result = sandstir.sweep("paper/fig1b", {"collisions.tau_c": [0.01, 0.1, 1.0],
...                                         "drag.tau": {"start": 0.01, "stop": 1, "num": 4, "log": True}},
...                         out="tau_sweep", seeds=2, overrides={"run.t_end": 50, "particles.count": 500})
>>> result.table                 # pandas DataFrame: one row per finished run
>>> result.to_xarray()           # Dataset with dims (collisions.tau_c, drag.tau, seed)

Every run is the Cartesian product of one value per axis and one seed; it writes
``OUT/runs/<hash>.h5`` (the format of ``sandstir run``, through :meth:`Simulation.save`),
where the hash is the SHA-256 of the run's resolved scene (``Simulation.to_toml()``, which
includes the seed). A run whose file exists and is complete is never redone (unless
``force``); so a sweep that was killed resumes where it stopped. ``OUT/summary.csv`` (and
``summary.parquet`` when pyarrow is installed) grows as runs finish, and ``OUT/sweep.json``
records the axes, so :func:`load` and :func:`sandstir.plot.phase` can read the directory.

Dask and pandas are imported only when a sweep runs or a table is built, so ``import
sandstir`` works without them.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import importlib.util
import itertools
import json
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, Mapping, Sequence

import numpy as np

from sandstir import _core, stats
from sandstir._progress import Progress
from sandstir.exceptions import SandstirError, SceneError, SweepError

if TYPE_CHECKING:
    import pandas as pd  # type: ignore[import-untyped, unused-ignore]
    import xarray as xr

__all__ = ["Axis", "SweepSpec", "SweepResult", "sweep", "load", "load_spec", "SweepError"]

#: Version of the layout of a sweep directory (``sweep.json``, ``summary.csv``).
FORMAT = 1
#: Hex digits of the scene hash used in run file names (64 bits).
HASH_DIGITS = 16
#: Summary columns after the axes and the seed, in order.
RESULT_COLUMNS = [
    "status",
    "dispersion",
    "dispersion_se",
    "energy",
    "energy_se",
    "collision_rate",
    "steady",
    "steady_from",
    "records",
    "dispersion_sd_null",
    "particles",
    "t",
    "wall_time",
    "error",
    "warnings",
    "run_id",
    "file",
]
_NUMERIC = ["dispersion", "dispersion_se", "energy", "energy_se", "collision_rate", "steady_from",
            "dispersion_sd_null", "t", "wall_time"]
_TOP_KEYS = {"description", "base", "axes", "seeds", "set", "run"}
_RANGE_KEYS = {"start", "stop", "num", "log"}
_DASK_MISSING = "sandstir sweeps need dask and distributed: pip install 'sandstir[sweep]'"


# --------------------------------------------------------------------------- the spec


@dataclass(frozen=True)
class Axis:
    """One swept scene key (dotted, as for ``--set``) and its values; ``log`` records that the
    values came from a log-range (plots then use a log axis)."""

    key: str
    values: tuple[Any, ...]
    log: bool = False


@dataclass(frozen=True)
class SweepSpec:
    """A base scene (a bundled name or a scene dict), overrides applied to every run, the axes
    and the seeds."""

    base: str | dict[str, Any]
    axes: tuple[Axis, ...]
    seeds: tuple[int, ...]
    overrides: dict[str, Any] = field(default_factory=dict)
    description: str = ""

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a.values) for a in self.axes) + (len(self.seeds),)

    @property
    def label(self) -> str:
        return self.base if isinstance(self.base, str) else "<dict>"

    def points(self) -> Iterator[tuple[dict[str, Any], dict[str, Any]]]:
        """(parameters, overrides) of every run, in grid order (the last axis is the seed)."""
        for combo in itertools.product(*(a.values for a in self.axes), self.seeds):
            params = {a.key: v for a, v in zip(self.axes, combo)}
            seed = int(combo[-1])
            params["seed"] = seed
            over = {**self.overrides, **{a.key: v for a, v in zip(self.axes, combo)}, "run.seed": seed}
            yield params, over


def _toml_load(path: Path) -> dict[str, Any]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        try:
            import tomli as tomllib
        except ImportError as e:
            raise ImportError("reading TOML on Python 3.10 needs tomli: pip install 'sandstir[sweep]'") from e
    try:
        with open(path, "rb") as f:
            return dict(tomllib.load(f))
    except FileNotFoundError:
        raise
    except tomllib.TOMLDecodeError as e:
        raise SweepError(f"`{path}`: not valid TOML: {e}") from e


def _toml_loads(text: str) -> dict[str, Any]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    return dict(tomllib.loads(text))


def _flatten(table: Mapping[str, Any], where: str, prefix: str = "") -> dict[str, Any]:
    """Nested tables to dotted keys (``{"run": {"t_end": 5}}`` -> ``{"run.t_end": 5}``)."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        if not isinstance(k, str) or not k:
            raise SweepError(f"{where}: key {k!r} is not a scene key")
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, where, key + "."))
        else:
            out[key] = v
    return out


def _clean(v: float) -> float:
    """A range value rounded to 12 significant digits (0.30000000000000004 -> 0.3), so the
    scene, its hash and the table show the number one would have typed."""
    return float(f"{v:.12g}")


def _range(key: str, spec: Mapping[str, Any]) -> Axis:
    where = f"axes.{key}"
    unknown = set(spec) - _RANGE_KEYS
    if unknown:
        raise SweepError(f"{where}: unknown range key `{sorted(unknown)[0]}`; a range has start, stop, num and optionally log")
    missing = [k for k in ("start", "stop", "num") if k not in spec]
    if missing:
        raise SweepError(f"{where}: a range needs start, stop and num (missing: {', '.join(missing)})")
    start, stop, num, log = spec["start"], spec["stop"], spec["num"], spec.get("log", False)
    for name, v in (("start", start), ("stop", stop)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise SweepError(f"{where}.{name} = {v!r} is invalid: must be a finite number")
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        raise SweepError(f"{where}.num = {num!r} is invalid: must be an integer >= 1")
    if not isinstance(log, bool):
        raise SweepError(f"{where}.log = {log!r} is invalid: must be true or false")
    if log and not (start > 0 and stop > 0):
        raise SweepError(f"{where}: a log range needs start > 0 and stop > 0 (start = {start}, stop = {stop})")
    if num == 1:
        raw = np.array([float(start)])
    elif log:
        raw = np.geomspace(float(start), float(stop), num)
    else:
        raw = np.linspace(float(start), float(stop), num)
    values: list[Any]
    if isinstance(start, int) and isinstance(stop, int):
        # Integer ends give integer values (particles.count, flow.cells, ...).
        values = [int(round(v)) for v in raw]
    else:
        values = [_clean(v) for v in raw]
    return _axis(key, values, log)


def _axis(key: str, values: Sequence[Any], log: bool = False) -> Axis:
    where = f"axes.{key}"
    if key in ("run.seed", "seed"):
        raise SweepError(f"{where}: sweep seeds with `seeds = [1, 2, 3]` (or `seeds = N`), not as an axis")
    if len(values) == 0:
        raise SweepError(f"{where}: the list of values is empty")
    out: list[Any] = []
    for v in values:
        if isinstance(v, np.generic):
            v = v.item()
        if not isinstance(v, (bool, int, float, str)):
            raise SweepError(f"{where}: value {v!r} is invalid: axis values must be numbers, strings or booleans")
        if isinstance(v, float) and not math.isfinite(v) and not math.isinf(v):
            raise SweepError(f"{where}: value {v!r} is not a number")
        if any(type(v) is type(w) and v == w for w in out):
            raise SweepError(f"{where}: value {v!r} appears twice")
        out.append(v)
    return Axis(key, tuple(out), log)


def _parse_axes(axes: Mapping[str, Any]) -> tuple[list[Axis], Any]:
    """The axes of a mapping (TOML [axes] or Python), and its `seeds` entry if any."""
    result: list[Axis] = []
    seeds = None

    def visit(table: Mapping[str, Any], prefix: str) -> None:
        nonlocal seeds
        for k, v in table.items():
            key = f"{prefix}{k}"
            if key == "seeds":
                seeds = v
            elif isinstance(v, Mapping):
                if _RANGE_KEYS & set(v):
                    result.append(_range(key, v))
                else:
                    visit(v, key + ".")
            elif isinstance(v, (list, tuple, np.ndarray, range)):
                result.append(_axis(key, list(v)))
            else:
                raise SweepError(
                    f"axes.{key} = {v!r} is invalid: give a list of values or a range "
                    "{start, stop, num} (add log = true for a log range)"
                )

    if not isinstance(axes, Mapping):
        raise SweepError(f"axes must be a table of scene keys, not {type(axes).__name__}")
    visit(axes, "")
    keys = [a.key for a in result]
    if len(set(keys)) != len(keys):
        raise SweepError(f"axes: a key is given twice ({keys})")
    return result, seeds


def _parse_seeds(seeds: Any, default: int) -> tuple[int, ...]:
    if seeds is None:
        return (default,)
    if isinstance(seeds, bool):
        raise SweepError(f"seeds = {seeds!r} is invalid: give a count N (seeds 1..N) or a list of seeds")
    if isinstance(seeds, int):
        if seeds < 1:
            raise SweepError(f"seeds = {seeds} is invalid: a count of seeds must be >= 1")
        return tuple(range(1, seeds + 1))
    if isinstance(seeds, (list, tuple, range, np.ndarray)):
        out = []
        for s in seeds:
            if isinstance(s, np.integer):
                s = int(s)
            if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**64:
                raise SweepError(f"seeds: {s!r} is invalid: a seed is an integer in [0, 2^64)")
            if s in out:
                raise SweepError(f"seeds: {s} appears twice")
            out.append(s)
        if not out:
            raise SweepError("seeds: the list is empty")
        return tuple(out)
    raise SweepError(f"seeds = {seeds!r} is invalid: give a count N (seeds 1..N) or a list of seeds")


def _base(base: Any, folder: Path) -> str | dict[str, Any]:
    """A bundled name stays a name (so run files record it); a path becomes its scene dict
    (workers on other machines need not see the file); a dict is copied."""
    if isinstance(base, Mapping):
        return copy.deepcopy(dict(base))
    if isinstance(base, (str, os.PathLike)):
        name = os.fspath(base)
        if name in _core.scenes():
            return name
        path = Path(name) if Path(name).is_absolute() else folder / name
        if not path.is_file():
            raise SweepError(f"base = {name!r}: no such scene file, and not a bundled scene ({', '.join(_core.scenes())})")
        return _toml_load(path)
    raise SweepError(f"base must be a bundled scene name, a scene file or a table, not {type(base).__name__}")


def _default_seed(base: str | dict[str, Any], overrides: Mapping[str, Any]) -> int:
    if "run.seed" in overrides:
        return int(overrides["run.seed"])
    table = _toml_loads(_core.scene_text(base)) if isinstance(base, str) else base
    run = table.get("run", {})
    seed = run.get("seed", 1) if isinstance(run, Mapping) else 1
    return int(seed)


def make_spec(
    base: Any,
    axes: Mapping[str, Any],
    *,
    seeds: Any = None,
    overrides: Mapping[str, Any] | None = None,
    description: str = "",
    folder: Path | None = None,
) -> SweepSpec:
    """A :class:`SweepSpec` from Python values (what :func:`sweep` and :func:`load_spec`
    build). Raises :class:`SweepError` naming the field and the value."""
    folder = folder or Path.cwd()
    b = _base(base, folder)
    axis_list, axis_seeds = _parse_axes(axes)
    if axis_seeds is not None:
        if seeds is not None:
            raise SweepError("seeds given twice (in axes and as seeds)")
        seeds = axis_seeds
    over = _flatten(overrides or {}, "set")
    if "run.seed" in over and seeds is not None:
        raise SweepError("run.seed is set while seeds are swept: give one or the other")
    swept = {a.key for a in axis_list}
    both = sorted(swept & set(over))
    if both:
        raise SweepError(f"{both[0]} is both swept (axes) and fixed (set/run)")
    return SweepSpec(b, tuple(axis_list), _parse_seeds(seeds, _default_seed(b, over)), over, description)


def load_spec(path: str | os.PathLike[str]) -> SweepSpec:
    """Reads a sweep TOML file (format in docs/sweeps.md). A relative ``base`` path is relative
    to the file's folder."""
    p = Path(path)
    if not p.is_file():
        raise SweepError(f"`{p}`: no such sweep file")
    doc = _toml_load(p)
    unknown = sorted(set(doc) - _TOP_KEYS)
    if unknown:
        raise SweepError(f"`{p}`: unknown key `{unknown[0]}`; a sweep file has {', '.join(sorted(_TOP_KEYS))}")
    if "base" not in doc:
        raise SweepError(f"`{p}`: no base scene: give base = \"paper/fig1b\" (a bundled name or a path) or a [base] table")
    if "axes" not in doc:
        raise SweepError(f"`{p}`: no [axes] table")
    over: dict[str, Any] = {}
    if "set" in doc:
        if not isinstance(doc["set"], Mapping):
            raise SweepError(f"`{p}`: set must be a table of scene keys")
        over.update(_flatten(doc["set"], "set"))
    if "run" in doc:
        if not isinstance(doc["run"], Mapping):
            raise SweepError(f"`{p}`: run must be a table (run.t_end, ...)")
        for k, v in _flatten(doc["run"], "run").items():
            over[f"run.{k}"] = v
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise SweepError(f"`{p}`: description must be a string")
    try:
        return make_spec(doc["base"], doc["axes"], seeds=doc.get("seeds"), overrides=over,
                         description=description, folder=p.parent)
    except SweepError as e:
        raise SweepError(f"`{p}`: {e}") from None


# --------------------------------------------------------------------------- planning


def scene_hash(toml_text: str) -> str:
    """The run id: the first hex digits of SHA-256 of the resolved scene's TOML."""
    return hashlib.sha256(toml_text.encode()).hexdigest()[:HASH_DIGITS]


@dataclass
class _Point:
    index: int
    params: dict[str, Any]
    overrides: dict[str, Any]
    run_id: str
    error: str | None = None
    warnings: str = ""


@dataclass(frozen=True)
class _Task:
    """What a worker needs for one run (pickled to it)."""

    base: str | dict[str, Any]
    overrides: dict[str, Any]
    run_id: str
    path: str


def _resolve(spec: SweepSpec) -> list[_Point]:
    """Resolves every run's scene in this process: its hash names the file. A scene error (an
    unknown key, a wrong type) is the sweep's fault and raised; a parameter out of range is
    that run's failure."""
    points: list[_Point] = []
    for i, (params, over) in enumerate(spec.points()):
        try:
            # The scene and its plan only: no particles are built on the client.
            resolved = _core.resolve(spec.base, over)
        except SceneError as e:
            bad = [k for k in over if k.rsplit(".", 1)[-1] in str(e)]
            where = f" ({bad[0]} = {over[bad[0]]!r})" if bad else ""
            raise SweepError(f"run {i}{where}: {e}") from None
        except SandstirError as e:
            blob = json.dumps({"base": spec.base, "overrides": over}, sort_keys=True, default=str)
            rid = "invalid-" + hashlib.sha256(blob.encode()).hexdigest()[:HASH_DIGITS]
            points.append(_Point(i, params, over, rid, error=f"{type(e).__name__}: {e}"))
            continue
        msgs = "\n".join(f"{resolved.source}: {w}" for w in resolved.warnings)
        points.append(_Point(i, params, over, scene_hash(resolved.to_toml()), warnings=msgs))
    return points


def _failed_row(error: str) -> dict[str, Any]:
    row: dict[str, Any] = {k: math.nan for k in _NUMERIC}
    row.update(status="failed", error=error, steady=False, records=0, particles=0, warnings="")
    return row


def _summary_row(series: Mapping[str, Any], n: int, sd_null: float, t: float) -> dict[str, Any]:
    row = stats.summarize(series, n).as_row()
    row.update(status="done", error="", dispersion_sd_null=sd_null, particles=n, t=t)
    return row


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
        row = _summary_row(sim.series, sim.n, sim.dispersion().sd_null, sim.t)
        row["warnings"] = "\n".join(str(w.message) for w in caught)
    except (SandstirError, ValueError) as e:
        row = _failed_row(f"{type(e).__name__}: {e}")
    row["wall_time"] = time.perf_counter() - start
    return row


def _row_from_file(path: Path) -> dict[str, Any] | None:
    """The summary row of a complete run file, or None if it is partial or unreadable."""
    try:
        f = _core.open(path)
    except (SandstirError, OSError):
        return None
    if not f.complete:
        return None
    try:
        row = _summary_row(f.series, f.n, f.dispersion().sd_null, f.t)
    except ValueError as e:
        row = _failed_row(f"ValueError: {e}")
    row["wall_time"] = math.nan
    row["warnings"] = ""
    return row


# --------------------------------------------------------------------------- the table


class _Table:
    """The summary rows by run index, written atomically to summary.csv (and .parquet)."""

    def __init__(self, out: Path, spec: SweepSpec, points: list[_Point]) -> None:
        self.out = out
        self.spec = spec
        self.points = points
        self.rows: dict[int, dict[str, Any]] = {}
        self._written = 0.0

    def set(self, p: _Point, row: Mapping[str, Any]) -> None:
        full = dict(p.params)
        full.update({k: row.get(k, math.nan) for k in RESULT_COLUMNS})
        full["run_id"] = p.run_id
        full["file"] = f"runs/{p.run_id}.h5" if full["status"] == "done" else ""
        if p.warnings and not full.get("warnings"):
            full["warnings"] = p.warnings
        self.rows[p.index] = full

    def frame(self) -> pd.DataFrame:
        import pandas as pd

        columns = [a.key for a in self.spec.axes] + ["seed"] + RESULT_COLUMNS
        rows = [self.rows[i] for i in sorted(self.rows)]
        return pd.DataFrame(rows, columns=columns)

    def write(self, *, every: float = 0.0) -> None:
        now = time.monotonic()
        if every and now - self._written < every:
            return
        self._written = now
        df = self.frame()
        _atomic(self.out / "summary.csv", lambda p: df.to_csv(p, index=False))
        if importlib.util.find_spec("pyarrow") is None:
            return
        _atomic(self.out / "summary.parquet", lambda p: df.to_parquet(p, index=False))


def _atomic(path: Path, write: Any) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _previous_rows(out: Path) -> dict[str, dict[str, Any]]:
    """Rows of done runs in an existing summary.csv, by run id (to keep their wall time)."""
    path = out / "summary.csv"
    if not path.is_file():
        return {}
    import pandas as pd

    try:
        df = pd.read_csv(path, keep_default_na=False, na_values=[""])
    except (ValueError, OSError):
        return {}
    if "run_id" not in df or "status" not in df:
        return {}
    done = df[df["status"] == "done"]
    return {str(r["run_id"]): r for r in done.to_dict("records")}


def _metadata(spec: SweepSpec, points: list[_Point]) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "sandstir_version": _core.__version__,
        "description": spec.description,
        "base": spec.base,
        "overrides": spec.overrides,
        "axes": [{"key": a.key, "values": list(a.values), "log": a.log} for a in spec.axes],
        "seeds": list(spec.seeds),
        "runs": len(points),
    }


# --------------------------------------------------------------------------- results


class SweepResult:
    """The outcome of a sweep: the summary :attr:`table` and the axes, read back from its
    directory by :func:`load`."""

    def __init__(self, out: Path, meta: Mapping[str, Any], table: pd.DataFrame) -> None:
        self.out = out
        self.meta = dict(meta)
        #: One row per finished run (done or failed): the axis values, seed, status, D with its
        #: standard error, E, collision rate, wall time (s), error message, run id and file.
        self.table = table

    @property
    def axes(self) -> list[Axis]:
        return [Axis(a["key"], tuple(a["values"]), bool(a["log"])) for a in self.meta["axes"]]

    @property
    def seeds(self) -> list[int]:
        return [int(s) for s in self.meta["seeds"]]

    @property
    def failed(self) -> pd.DataFrame:
        """The rows of failed runs, with their error messages."""
        return self.table[self.table["status"] == "failed"]

    @property
    def complete(self) -> bool:
        """Whether every run of the sweep is done (none failed or missing)."""
        return int((self.table["status"] == "done").sum()) == int(self.meta["runs"])

    def to_xarray(self) -> xr.Dataset:
        """The table as an xarray Dataset with one dimension per axis and ``seed``; runs not
        finished are NaN (status "")."""
        import xarray as xr

        dims = [a.key for a in self.axes] + ["seed"]
        coords = [list(a.values) for a in self.axes] + [self.seeds]
        shape = tuple(len(c) for c in coords)
        # Position of each row in the grid (the table's values are the axes' own values).
        lookup = [{_key(v): i for i, v in enumerate(c)} for c in coords]
        where: list[tuple[int, ...]] = []
        keep: list[int] = []
        for r, rec in enumerate(self.table[dims].itertuples(index=False)):
            try:
                where.append(tuple(lk[_key(v)] for lk, v in zip(lookup, rec)))
                keep.append(r)
            except KeyError:
                continue  # a row of another sweep's axes
        data: dict[str, Any] = {}
        for col in RESULT_COLUMNS:
            if col not in self.table:
                continue
            src = self.table[col].to_numpy()
            text = col in ("status", "error", "warnings", "run_id", "file")
            arr = np.full(shape, "" if text else np.nan, dtype=object if text else float)
            for r, pos in zip(keep, where):
                arr[pos] = src[r]
            data[col] = (dims, arr)
        ds = xr.Dataset(data, coords={d: c for d, c in zip(dims, coords)})
        for a in self.axes:
            ds[a.key].attrs["log"] = int(a.log)
        ds.attrs.update(description=self.meta.get("description", ""), base=json.dumps(self.meta["base"]),
                        sandstir_version=self.meta.get("sandstir_version", ""))
        return ds

    def __repr__(self) -> str:
        n = len(self.table)
        bad = len(self.failed)
        shape = " x ".join(f"{a.key}[{len(a.values)}]" for a in self.axes)
        return f"<SweepResult {self.out}: {shape} x seed[{len(self.seeds)}], {n - bad} done, {bad} failed of {self.meta['runs']}>"


def _key(v: Any) -> tuple[str, Any]:
    """An axis value as a lookup key that a table read back from CSV also gives (1 and 1.0
    are one key, NumPy scalars are Python ones)."""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool):
        return ("b", v)
    if isinstance(v, (int, float)):
        return ("n", float(v))
    return ("s", str(v))


def load(out: str | os.PathLike[str]) -> SweepResult:
    """Reads a sweep directory (``sweep.json`` and ``summary.csv``)."""
    import pandas as pd

    d = Path(out)
    meta_path = d / "sweep.json"
    if not meta_path.is_file():
        raise SweepError(f"`{d}` is not a sweep directory (no sweep.json)")
    meta = json.loads(meta_path.read_text())
    dims = [a["key"] for a in meta["axes"]] + ["seed"]
    table_path = d / "summary.csv"
    if table_path.is_file():
        table = pd.read_csv(table_path, keep_default_na=False, na_values=[""])
        for c in ("error", "warnings", "file", "status", "run_id"):
            if c in table:
                table[c] = ["" if isinstance(v, float) and math.isnan(v) else str(v) for v in table[c]]
    else:
        table = pd.DataFrame(columns=dims + RESULT_COLUMNS)
    return SweepResult(d, meta, table)


# --------------------------------------------------------------------------- running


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
    import pandas  # noqa: F401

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
