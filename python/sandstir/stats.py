"""Steady-state statistics of a run's time series: where the steady state starts, block
averages with standard errors, and the summary numbers (D, E, collision rate) that sweeps and
the paper reproduction report.

Why block averages: records a few flow periods apart are correlated (docs/model.md 7), so the naive
standard error of their mean is too small. Cutting the steady part of the series into ``blocks``
contiguous blocks, each longer than the correlation time, and taking the spread of the block
means gives an honest error bar; with too few records per block it is flagged, not hidden.

The steady-state rule (the paper's, made precise): the run is steady from the first time t0
such that, over every window of ``window`` records from t0 on, the energy's relative
fluctuation (standard deviation / mean of the window) stays below ``rel`` and the window mean
differs from the mean over [t0, end] by less than ``rel``. The paper calls a state steady when
"energy fluctuations are a small percentage of E"; 5 % is the default here.

Under periodic forcing (the sine flow, an oscillating cellular flow) E oscillates within each
flow period, by about 9 % in the paper's series 1 and panels 1d and 3d, so the rule on the raw
records never declares those runs steady. With ``period`` given, the rule runs on the means of
E over whole periods [k T, (k + 1) T) instead (``window`` then counts periods), and the steady
state starts at the first record of the first steady period.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Mapping

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["Estimate", "Summary", "block_average", "regime", "steady_start", "summarize"]

#: Relative energy fluctuation below which a window counts as steady (the paper's "a small
#: percentage of E").
STEADY_REL = 0.05


@dataclass(frozen=True)
class Estimate:
    """A mean with its standard error from ``blocks`` block means (``se`` is NaN with fewer
    than two blocks)."""

    mean: float
    se: float
    blocks: int

    def __str__(self) -> str:
        return f"{self.mean:.4g} ± {self.se:.2g}"


def block_average(x: ArrayLike, blocks: int = 10) -> Estimate:
    """Mean of ``x`` and its standard error from ``blocks`` equal contiguous blocks.

    Records that do not fill a whole block are dropped from the end. Fewer records than blocks
    uses one block per record. Raises ValueError for an empty series or ``blocks`` < 1.
    """
    a = np.asarray(x, dtype=float).ravel()
    if blocks < 1:
        raise ValueError(f"blocks = {blocks}: must be at least 1")
    if a.size == 0:
        raise ValueError("block_average: the series is empty")
    k = min(blocks, a.size)
    per = a.size // k
    means = a[: k * per].reshape(k, per).mean(axis=1)
    se = float(means.std(ddof=1) / np.sqrt(k)) if k > 1 else float("nan")
    return Estimate(float(means.mean()), se, k)


def steady_start(
    t: ArrayLike, energy: ArrayLike, *, rel: float = STEADY_REL, window: int = 10, period: float | None = None
) -> int | None:
    """Index of the first record of the steady state, or None if the series never settles.

    The rule is the module docstring's: from this record on, every run of ``window`` records has
    relative energy fluctuation below ``rel`` and a mean within ``rel`` of the steady mean. At
    least ``2 * window`` records must remain, so a steady state is never declared on the last
    few records alone. A series with zero mean energy (tracers at rest, say) is steady from 0.

    ``period`` (the flow period T, same units as ``t``): apply the rule to the means of E over
    the whole periods the records cover (a last, incomplete period is left out), with
    ``window`` in periods.
    """
    tt = np.asarray(t, dtype=float).ravel()
    e = np.asarray(energy, dtype=float).ravel()
    if tt.shape != e.shape:
        raise ValueError(f"t has {tt.size} records but energy has {e.size}")
    if not 0.0 < rel < 1.0:
        raise ValueError(f"rel = {rel}: must be in (0, 1)")
    if window < 2:
        raise ValueError(f"window = {window}: must be at least 2")
    if period is not None:
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period = {period}: must be a finite number > 0")
        if tt.size == 0 or not np.all(np.isfinite(tt)):
            return None
        if np.any(np.diff(tt) < 0):
            raise ValueError("t must be non-decreasing to be cut into periods")
        k = np.floor(tt / period).astype(np.int64)
        last_whole = int(np.floor(tt[-1] / period)) - 1  # the period holding t[-1] may be cut short
        periods = np.arange(int(k[0]), last_whole + 1)
        if periods.size == 0:
            return None
        first_rec = np.searchsorted(k, periods)
        counts = np.searchsorted(k, periods, side="right") - first_rec
        filled = counts > 0
        periods, first_rec, counts = periods[filled], first_rec[filled], counts[filled]
        means = np.array([e[a : a + c].mean() for a, c in zip(first_rec, counts)])
        j = steady_start(periods * period, means, rel=rel, window=window)
        return None if j is None else int(first_rec[j])
    n = e.size
    if n < 2 * window:
        return None
    if not np.all(np.isfinite(e)):
        return None
    if np.all(e == 0.0):
        return 0
    # Rolling mean and standard deviation over windows starting at each record.
    c1 = np.concatenate(([0.0], np.cumsum(e)))
    c2 = np.concatenate(([0.0], np.cumsum(e * e)))
    m = (c1[window:] - c1[:-window]) / window
    var = np.maximum((c2[window:] - c2[:-window]) / window - m * m, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        quiet = np.sqrt(var) <= rel * np.abs(m)
    # Last window start that is noisy: the steady state starts after it.
    starts = n - window + 1
    noisy = np.flatnonzero(~quiet)
    first = int(noisy[-1]) + 1 if noisy.size else 0
    while first <= n - 2 * window:
        mean = e[first:].mean()
        ok = np.abs(m[first:starts] - mean) <= rel * abs(mean)
        if np.all(ok):
            return first
        first = first + int(np.flatnonzero(~ok)[-1]) + 1
    return None


@dataclass(frozen=True)
class Summary:
    """Steady-state numbers of one run. ``steady_from`` is the time the steady state starts
    (NaN if it never does; then the averages are over the second half of the series and
    ``steady`` is False)."""

    steady: bool
    steady_from: float
    dispersion: Estimate
    energy: Estimate
    #: Collisions per particle per unit time over the averaging window.
    collision_rate: float
    records: int

    def as_row(self) -> dict[str, Any]:
        """Flat dict for a table row (``dispersion``, ``dispersion_se``, ...)."""
        row: dict[str, Any] = {}
        for k, v in asdict(self).items():
            if isinstance(v, dict):
                row[k] = v["mean"]
                row[f"{k}_se"] = v["se"]
            else:
                row[k] = v
        return row


def summarize(
    series: Mapping[str, ArrayLike],
    n: int,
    *,
    blocks: int = 10,
    rel: float = STEADY_REL,
    period: float | None = None,
) -> Summary:
    """Steady-state summary of a run's series (``Simulation.series`` or ``RunFile.series``)
    for ``n`` particles. ``period``: detect the steady state on period means of E (see
    :func:`steady_start`).

    D and E are block averages over the steady part; the collision rate is the number of
    collisions in that window divided by ``n`` and its duration (each collision involves two
    particles, so the per-particle collision frequency is twice this).
    """
    if n < 1:
        raise ValueError(f"n = {n}: must be at least 1")
    t = np.asarray(series["t"], dtype=float)
    e = np.asarray(series["energy"], dtype=float)
    d = np.asarray(series["dispersion"], dtype=float)
    c = np.asarray(series["collisions"], dtype=float)
    if t.size < 2:
        raise ValueError(f"the series has {t.size} records: at least 2 are needed")
    i0 = steady_start(t, e, rel=rel, period=period)
    steady = i0 is not None
    if i0 is None:
        i0 = t.size // 2
    i0 = min(i0, t.size - 2)
    span = t[-1] - t[i0]
    rate = float((c[-1] - c[i0]) / (n * span)) if span > 0 else float("nan")
    return Summary(
        steady=steady,
        steady_from=float(t[i0]) if steady else float("nan"),
        dispersion=block_average(d[i0:], blocks),
        energy=block_average(e[i0:], blocks),
        collision_rate=rate,
        records=int(t.size - i0),
    )


def regime(d: float, se: float) -> str:
    """The clustering regime of a mean index of dispersion ``d`` with standard error ``se``
    (docs/model.md 7): "clustered" when D exceeds the null value 1 by more than 3 se,
    "sub-Poisson" when it falls below by as much, "homogeneous" in between, "undetermined"
    when either number is not finite."""
    if not (np.isfinite(d) and np.isfinite(se)):
        return "undetermined"
    if d - 1.0 > 3.0 * se:
        return "clustered"
    if 1.0 - d > 3.0 * se:
        return "sub-Poisson"
    return "homogeneous"
