"""``GriddedFlow.from_xarray``: the arrays of an ``xarray.Dataset`` in sandstir's field layout.

The Dataset holds, like a field file (docs/gridded.md), either ``psi`` or both ``u`` and
``v``, with dimensions named ``x``, ``y`` and (for several frames) ``time``, in any order:
they are transposed to (time, y, x). Coordinates must be numbers; a ``datetime64`` time axis
is refused (sandstir's time has the flow's units, not dates: convert it, e.g. to seconds
since the first frame, and scale it to the scene's time unit).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .exceptions import FieldError


def _coordinate(ds: Any, name: str) -> np.ndarray:
    if name not in ds.coords and name not in ds.variables:
        raise FieldError(f"the Dataset has no coordinate `{name}` (it has: {', '.join(map(str, ds.coords)) or 'none'})")
    values = np.asarray(ds[name].values)
    if values.dtype.kind in "mM":
        raise FieldError(
            f"coordinate `{name}` holds {values.dtype} values; give numbers in the flow's units "
            "(for dates: seconds since the first frame, scaled to the scene's time unit)"
        )
    if values.dtype.kind not in "iuf":
        raise FieldError(f"coordinate `{name}` holds {values.dtype} values, not numbers")
    return values.astype(np.float64)


def gridded_arrays(ds: Any) -> dict[str, Any]:
    """The keyword arguments of ``GriddedFlow`` for Dataset ``ds``."""
    names = ["psi"] if "psi" in ds.data_vars else ["u", "v"] if {"u", "v"} <= set(ds.data_vars) else []
    if not names:
        raise FieldError(
            "the Dataset holds neither a streamfunction `psi` nor velocity components `u` and `v` "
            f"(it has: {', '.join(map(str, ds.data_vars)) or 'nothing'})"
        )
    dims = tuple(ds[names[0]].dims)
    order = ("time", "y", "x") if "time" in dims else ("y", "x")
    if sorted(map(str, dims)) != sorted(order):
        raise FieldError(
            f"`{names[0]}` has dimensions {dims}; sandstir needs (time, y, x) or (y, x), in any order"
        )
    out: dict[str, Any] = {n: np.asarray(ds[n].transpose(*order).values, dtype=np.float64) for n in names}
    out["x"] = _coordinate(ds, "x")
    out["y"] = _coordinate(ds, "y")
    if "time" in dims:
        out["times"] = _coordinate(ds, "time")
    return out
