"""The sweep spec: :class:`Axis` and :class:`SweepSpec`, and their parsing from Python values
(:func:`make_spec`) or a sweep TOML file (:func:`load_spec`): axes as lists or ranges, seeds,
the base scene and the overrides, every error a :class:`SweepError` naming the field."""

from __future__ import annotations

import copy
import itertools
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from sandstir import _core
from sandstir.exceptions import SweepError

_TOP_KEYS = {"description", "base", "axes", "seeds", "set", "run"}
_RANGE_KEYS = {"start", "stop", "num", "log"}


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


def _anchor(table: dict[str, Any], folder: Path) -> dict[str, Any]:
    """A gridded flow's relative ``flow.file`` made absolute against ``folder`` (the scene
    file's, or the sweep file's for a [base] table), so that workers in other folders find the
    field (docs/gridded.md)."""
    flow = table.get("flow")
    if isinstance(flow, dict) and isinstance(flow.get("file"), str) and flow["file"]:
        if not Path(flow["file"]).is_absolute():
            flow["file"] = str((folder / flow["file"]).resolve())
    return table


def _base(base: Any, folder: Path) -> str | dict[str, Any]:
    """A bundled name stays a name (so run files record it); a path becomes its scene dict
    (workers on other machines need not see the file); a dict is copied. A relative field
    file of a gridded flow is made absolute."""
    if isinstance(base, Mapping):
        return _anchor(copy.deepcopy(dict(base)), folder)
    if isinstance(base, (str, os.PathLike)):
        name = os.fspath(base)
        if name in _core.scenes():
            return name
        path = Path(name) if Path(name).is_absolute() else folder / name
        if not path.is_file():
            raise SweepError(f"base = {name!r}: no such scene file, and not a bundled scene ({', '.join(_core.scenes())})")
        return _anchor(_toml_load(path), path.parent)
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
