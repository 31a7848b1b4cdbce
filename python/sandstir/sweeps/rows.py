"""The summary row of one run: the table's columns (:data:`RESULT_COLUMNS`), the row of a
finished run (from its series, through :func:`sandstir.stats.summarize`), the row of a failed
run, and the row of a complete run file already on disk."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

from sandstir import _core, stats
from sandstir.exceptions import SandstirError

#: Summary columns after the axes and the seed, in order.
RESULT_COLUMNS = [
    "status",
    "dispersion",
    "dispersion_se",
    "dispersion_stroboscopic",
    "dispersion_stroboscopic_se",
    "periods",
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
_NUMERIC = ["dispersion", "dispersion_se", "dispersion_stroboscopic", "dispersion_stroboscopic_se",
            "energy", "energy_se", "collision_rate", "steady_from", "dispersion_sd_null", "t", "wall_time"]


def _failed_row(error: str) -> dict[str, Any]:
    row: dict[str, Any] = {k: math.nan for k in _NUMERIC}
    row.update(status="failed", error=error, steady=False, records=0, periods=0, particles=0, warnings="")
    return row


def _summary_row(
    series: Mapping[str, Any], n: int, sd_null: float, t: float, scene: Mapping[str, Any]
) -> dict[str, Any]:
    # A periodic flow: D and E phase-uniform over whole periods, with the stroboscopic D.
    row = stats.summarize(series, n, period=stats.flow_period(scene)).as_row()
    for k in ("energy_stroboscopic", "energy_stroboscopic_se"):
        row.pop(k, None)
    row.update(status="done", error="", dispersion_sd_null=sd_null, particles=n, t=t)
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
        row = _summary_row(f.series, f.n, f.dispersion().sd_null, f.t, f.scene)
    except ValueError as e:
        row = _failed_row(f"ValueError: {e}")
    row["wall_time"] = math.nan
    row["warnings"] = ""
    return row
