"""Steady-state statistics of a run's time series: where the steady state starts, block
averages with standard errors, and the summary numbers (D, E, collision rate) that sweeps and
the paper reproduction report.

The computations are the core's (``sandstir::analysis::stats`` in Rust), which ``sandstir
plot`` uses too: one steady-state rule, whichever tool prints the number.

Why block averages: records a few flow periods apart are correlated (docs/model.md 7), so the naive
standard error of their mean is too small. Cutting the steady part of the series into ``blocks``
contiguous blocks, each longer than the correlation time, and taking the spread of the block
means gives an honest error bar; with too few records per block it is flagged, not hidden.

The steady-state rule (the paper's, made precise): the run is steady from the first record i0
such that, over every window of ``window`` records from i0 on, the energy's relative
fluctuation (standard deviation / mean of the window) stays below ``rel``, the window mean
differs from the mean over [i0, end] by less than ``rel``, and so do the means of the two
halves of [i0, end] (a slow drift whose every window looks steady is not a steady state). The
paper calls a state steady when "energy fluctuations are a small percentage of E"; 5 % is the
default here.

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

from sandstir import _core

__all__ = ["Estimate", "Summary", "block_average", "regime", "steady_start", "summarize"]

#: Relative energy fluctuation below which a window counts as steady (the paper's "a small
#: percentage of E").
STEADY_REL = 0.05

#: Records (or periods) per window of the steady-state rule.
STEADY_WINDOW = 10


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
    if blocks < 1:
        raise ValueError(f"blocks = {blocks}: must be at least 1")
    return Estimate(*_core._block_average(_column(x), int(blocks)))


def steady_start(
    t: ArrayLike, energy: ArrayLike, *, rel: float = STEADY_REL, window: int = STEADY_WINDOW, period: float | None = None
) -> int | None:
    """Index of the first record of the steady state, or None if the series never settles.

    The rule is the module docstring's: from this record on, every run of ``window`` records has
    relative energy fluctuation below ``rel`` and a mean within ``rel`` of the steady mean, and
    the two halves of the steady part have means within ``rel`` of each other. At
    least ``2 * window`` records must remain, so a steady state is never declared on the last
    few records alone. A series with zero mean energy (tracers at rest, say) is steady from 0.

    ``period`` (the flow period T, same units as ``t``): apply the rule to the means of E over
    the whole periods the records cover (a last, incomplete period is left out), with
    ``window`` in periods.
    """
    if window < 2:
        raise ValueError(f"window = {window}: must be at least 2")
    p = None if period is None else float(period)
    return _core._steady_start(_column(t), _column(energy), float(rel), int(window), p)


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
    if blocks < 1:
        raise ValueError(f"blocks = {blocks}: must be at least 1")
    t, energy, dispersion, collisions = (_column(series[k]) for k in ("t", "energy", "dispersion", "collisions"))
    p = None if period is None else float(period)
    steady, t0, d, e, rate, records = _core._summarize(
        t, energy, dispersion, collisions, int(n), int(blocks), float(rel), STEADY_WINDOW, p
    )
    return Summary(steady, t0, Estimate(*d), Estimate(*e), rate, records)


def regime(d: float, se: float) -> str:
    """The clustering regime of a mean index of dispersion ``d`` with standard error ``se``
    (docs/model.md 7): "clustered" when D exceeds the null value 1 by more than 3 se,
    "sub-Poisson" when it falls below by as much, "homogeneous" in between, "undetermined"
    when either number is not finite."""
    return str(_core._verdict(float(d), float(se)))


def _column(x: ArrayLike) -> np.ndarray:
    """A contiguous float64 copy-if-needed of ``x`` as one dimension (what the core reads)."""
    return np.ascontiguousarray(np.asarray(x, dtype=float).ravel())
