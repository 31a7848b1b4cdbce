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

# One module per concept (each module's docstring says what it holds):
#   spec     Axis, SweepSpec, make_spec, load_spec: axes, ranges, seeds, base and overrides
#   points   the runs resolved on the client (scene and plan, no particles): scene_hash, _Point
#   rows     the summary row: RESULT_COLUMNS, done and failed rows, the row of a run file
#   worker   what Dask runs on a worker: _Task and run_task (pickled by this module path)
#   table    the directory's files: _Table (summary.csv/.parquet, atomic writes), sweep.json
#   result   SweepResult and load: the table read back, to_xarray
#   execute  the Dask client, the directory lock, run_spec and sweep
# This module re-exports every name of the former single module (sandstir/sweeps.py).

from __future__ import annotations

# `name as name`: explicit re-exports (mypy --strict), the old module's names unchanged.
from sandstir.exceptions import (
    SweepError as SweepError,
)
from sandstir.sweeps.spec import (
    _RANGE_KEYS as _RANGE_KEYS,
    _TOP_KEYS as _TOP_KEYS,
    Axis as Axis,
    SweepSpec as SweepSpec,
    _axis as _axis,
    _base as _base,
    _clean as _clean,
    _default_seed as _default_seed,
    _flatten as _flatten,
    _parse_axes as _parse_axes,
    _parse_seeds as _parse_seeds,
    _range as _range,
    _toml_load as _toml_load,
    _toml_loads as _toml_loads,
    load_spec as load_spec,
    make_spec as make_spec,
)
from sandstir.sweeps.points import (
    HASH_DIGITS as HASH_DIGITS,
    _Point as _Point,
    _resolve as _resolve,
    scene_hash as scene_hash,
)
from sandstir.sweeps.rows import (
    _NUMERIC as _NUMERIC,
    RESULT_COLUMNS as RESULT_COLUMNS,
    _failed_row as _failed_row,
    _row_from_file as _row_from_file,
    _summary_row as _summary_row,
)
from sandstir.sweeps.worker import (
    _Task as _Task,
    run_task as run_task,
)
from sandstir.sweeps.table import (
    FORMAT as FORMAT,
    _atomic as _atomic,
    _metadata as _metadata,
    _previous_rows as _previous_rows,
    _Table as _Table,
)
from sandstir.sweeps.result import (
    SweepResult as SweepResult,
    _key as _key,
    load as load,
)
from sandstir.sweeps.execute import (
    _DASK_MISSING as _DASK_MISSING,
    _client as _client,
    _dask as _dask,
    _execute as _execute,
    _lock as _lock,
    _note as _note,
    run_spec as run_spec,
    sweep as sweep,
)

__all__ = ["Axis", "SweepSpec", "SweepResult", "sweep", "load", "load_spec", "SweepError"]
