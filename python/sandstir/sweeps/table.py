"""The sweep directory's files: the summary table (:class:`_Table`, rows by run, written
atomically to ``summary.csv`` and ``summary.parquet``), the rows of an existing table (to keep
the wall times of runs already done) and the ``sweep.json`` metadata."""

from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from sandstir import _core
from sandstir.sweeps.points import _Point
from sandstir.sweeps.rows import RESULT_COLUMNS
from sandstir.sweeps.spec import SweepSpec

if TYPE_CHECKING:
    import pandas as pd  # type: ignore[import-untyped, unused-ignore]

#: Version of the layout of a sweep directory (``sweep.json``, ``summary.csv``).
FORMAT = 1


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
