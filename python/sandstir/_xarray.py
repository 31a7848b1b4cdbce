"""``RunFile.to_xarray``: a whole run file as one ``xarray.Dataset`` (xarray is optional).

Dimensions:

- ``t``: the records of the series (``/series``),
- ``t_snapshot``: the snapshots, with coordinate ``step_snapshot`` beside it,
- ``particle`` (the particle ids 0..N-1) and ``component`` ("x", "y"),
- ``m``: particles in a box, for P(m) of the last checkpoint,
- one bin dimension per clustering measure stored with the snapshots (``scales_side``,
  ``pair_correlation_r``, ``correlation_dimension_r``).

Every variable carries the ``units`` and ``long_name`` the file gives its dataset
(docs/output.md); the root attributes of the file become the Dataset's attributes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from . import _core

if TYPE_CHECKING:
    import xarray

# The bin coordinate of each clustering measure's arrays; a measure not named here stores
# arrays with one entry per particle.
_BINS = {"scales": "side", "pair_correlation": "r", "correlation_dimension": "r"}


# Their coordinate variables in the Dataset (`scales_side`, ...).
_BIN_COORDS = {f"{measure}_{bins}" for measure, bins in _BINS.items()}


def _attrs(name: str) -> dict[str, str]:
    units, long_name = _core._units(name)
    return {"units": units, "long_name": long_name or name}


def _clustering(snaps: list[Any], n: int) -> dict[str, Any]:
    """The clustering measures of every snapshot, stacked on ``t_snapshot`` (NaN where a
    snapshot lacks a measure or the measure failed, its note saying why)."""
    out: dict[str, Any] = {}
    names = sorted({m for s in snaps for m in s.clustering})
    k = len(snaps)
    for measure in names:
        per = [s.clustering.get(measure) for s in snaps]
        # A mixture's per-species measures are NAME.SPECIES, binned as NAME.
        bin_name = _BINS.get(measure.split(".")[0])
        cols = sorted({c for d in per if d for c, v in d.items() if isinstance(v, np.ndarray)})
        scalars = sorted({c for d in per if d for c, v in d.items() if isinstance(v, float)})
        dim = f"{measure}_{bin_name}" if bin_name else "particle"
        width = max((len(d[c]) for d in per if d for c in cols if c in d), default=0)
        if bin_name:
            # The bins are the same at every snapshot of a run (they depend on N and L only);
            # the first stored ones are the coordinate.
            first = next((d[bin_name] for d in per if d and bin_name in d), None)
            if first is not None:
                out[dim] = ((dim,), np.asarray(first), _attrs(bin_name))
        elif width and width != n:
            dim = f"{measure}_index"
        for c in cols:
            if c == bin_name:
                continue
            a = np.full((k, width), np.nan)
            for i, d in enumerate(per):
                if d and c in d:
                    a[i, : len(d[c])] = d[c]
            out[f"{measure}_{c}"] = (("t_snapshot", dim), a, _attrs(c))
        for c in scalars:
            v = np.array([d[c] if d and c in d else np.nan for d in per], dtype=float)
            out[f"{measure}_{c}"] = (("t_snapshot",), v, {"long_name": f"{measure} {c}"})
        notes = [(d or {}).get("note") or "" for d in per]
        out[f"{measure}_note"] = (("t_snapshot",), np.array(notes, dtype=object), {"long_name": f"why a {measure} number is missing"})
    return out


def to_xarray(run: _core.RunFile) -> xarray.Dataset:
    try:
        import xarray as xr
    except ImportError as e:  # pragma: no cover - exercised where xarray is absent
        raise ImportError(
            "RunFile.to_xarray needs xarray: pip install 'sandstir[xarray]' (or pip install xarray)"
        ) from e
    series = run.series
    t = np.asarray(series["t"])
    data: dict[str, Any] = {}
    coords: dict[str, Any] = {"t": (("t",), t, _attrs("t"))}
    for name, col in series.items():
        if name != "t":
            data[name] = (("t",), np.asarray(col), _attrs(name))
    k = len(run.snapshot_times)
    snaps = [run.snapshot(i) for i in range(k)]
    n = run.n
    coords["t_snapshot"] = (("t_snapshot",), np.asarray(run.snapshot_times), _attrs("t") | {"long_name": "time of the snapshot"})
    coords["step_snapshot"] = (("t_snapshot",), np.array([s.step for s in snaps], dtype=np.uint64), _attrs("step"))
    coords["particle"] = (("particle",), np.arange(n, dtype=np.uint32), _attrs("particle"))
    coords["component"] = (("component",), np.array(["x", "y"]), _attrs("component"))
    if snaps:
        data["positions"] = (("t_snapshot", "particle", "component"), np.stack([s.positions for s in snaps]), _attrs("positions"))
        if all(s.velocities is not None for s in snaps):
            data["velocities"] = (
                ("t_snapshot", "particle", "component"),
                np.stack([s.velocities for s in snaps]),
                _attrs("velocities"),
            )
    for name, value in _clustering(snaps, n).items():
        (coords if name in _BIN_COORDS else data)[name] = value
    hist = run.pm()
    m = np.arange(len(hist.fraction))
    coords["m"] = (("m",), m, _attrs("m"))
    for name in ("fraction", "poisson", "binomial"):
        data[f"pm_{name}"] = (("m",), np.asarray(getattr(hist, name)), _attrs(name))
    attrs = dict(run.attributes)
    attrs["sandstir_source"] = str(run.path)
    return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)
