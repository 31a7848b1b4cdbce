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

The rule also watches D (when the series has a ``dispersion`` column): E can settle long before
the grains' arrangement does (fig. 1c), and D fluctuates too much record to record (about 14 %
at N = 500) for E's relative test. The steady part [i0, end] is cut into 10 blocks, and three
comparisons of the block means must pass: the two halves agree (errors from each half's
scatter about a straight line, so a ramp does not widen its own error bar), the first block
agrees with the rest (a lingering relaxation), and no split into an earlier and a later group
separates them (a switch between two levels). Each comparison's threshold is the 99.5 % point
of its law for a stationary series with independent Gaussian block means, so a stationary
series fails at a given start with probability at most 1.5 % (measured 1.55 %); a failure only
delays the start. The steady part must also be at least half the series: a short tail cannot
tell a plateau from the end of a slow climb. The derivations are in the core's documentation
(``sandstir::analysis::stats``) and docs/model.md 7.1.

Over seeds, :func:`combine_seeds` averages per-seed estimates with an error bar that is the
larger of the propagated block error and the seed-to-seed standard error, and flags seeds that
fall into two groups (``sandstir::analysis::seeds``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, Mapping

import numpy as np
from numpy.typing import ArrayLike

from sandstir import _core

__all__ = [
    "Estimate",
    "PhaseProfile",
    "SeedAverage",
    "Summary",
    "block_average",
    "combine_seeds",
    "flow_period",
    "phase_profile",
    "regime",
    "steady_start",
    "summarize",
]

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
    t: ArrayLike,
    energy: ArrayLike,
    *,
    dispersion: ArrayLike | None = None,
    rel: float = STEADY_REL,
    window: int = STEADY_WINDOW,
    period: float | None = None,
) -> int | None:
    """Index of the first record of the steady state, or None if the series never settles.

    The rule is the module docstring's: from this record on, every run of ``window`` records has
    relative energy fluctuation below ``rel`` and a mean within ``rel`` of the steady mean, and
    the two halves of the steady part have means within ``rel`` of each other; with
    ``dispersion`` (D at the same records), D's drift test passes as well. At least
    ``2 * window`` records must remain and the steady part must hold at least half of the
    series, so a steady state is never declared on the last few records alone. A series with
    zero energy (tracers at rest, say) passes E's rule from 0.

    ``period`` (the flow period T, same units as ``t``): apply the rule to the means of E (and
    D) over the whole periods the records cover (a last, incomplete period is left out), with
    ``window`` in periods.
    """
    if window < 2:
        raise ValueError(f"window = {window}: must be at least 2")
    p = None if period is None else float(period)
    d = None if dispersion is None else _column(dispersion)
    return _core._steady_start(_column(t), _column(energy), d, float(rel), int(window), p)


@dataclass(frozen=True)
class Summary:
    """Steady-state numbers of one run. ``steady_from`` is the time the steady state starts
    (NaN if it never does; then the averages are over the second half of the series and
    ``steady`` is False)."""

    steady: bool
    steady_from: float
    #: D over the steady part: with a flow ``period`` its phase-uniform average over whole
    #: periods (every phase weighs the same), else the block average of the records.
    dispersion: Estimate
    #: E, averaged as D is.
    energy: Estimate
    #: Collisions per particle per unit time over the averaging window.
    collision_rate: float
    records: int
    #: With a flow ``period``: D at phase 0 (the switch of the sine flow, what the paper's
    #: snapshots show); None without one.
    dispersion_stroboscopic: Estimate | None = None
    #: With a flow ``period``: E at phase 0.
    energy_stroboscopic: Estimate | None = None
    #: Whole periods the phase averages use (0: the records were averaged plainly).
    periods: int = 0

    def as_row(self) -> dict[str, Any]:
        """Flat dict for a table row (``dispersion``, ``dispersion_se``, ...; the stroboscopic
        columns are NaN without a period)."""
        row: dict[str, Any] = {}
        values = asdict(self)
        for f in fields(self):
            v = values[f.name]
            if isinstance(v, dict) or f.name.endswith("_stroboscopic"):
                row[f.name] = v["mean"] if v is not None else float("nan")
                row[f"{f.name}_se"] = v["se"] if v is not None else float("nan")
            else:
                row[f.name] = v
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
    for ``n`` particles.

    The steady part is where E's rule and D's drift test both pass (:func:`steady_start`).
    Without ``period``, D and E are block averages of the records over the steady part. With the
    flow ``period`` T (``Simulation.timescales["period"]``), the steady state is detected on
    period means of E (see :func:`steady_start`), D and E are phase-uniform averages over the
    whole steady periods with block errors over periods, and their stroboscopic values at phase
    0 come with them (see :func:`phase_profile`; docs/model.md 7.1). The collision rate is the
    number of collisions in the window divided by ``n`` and its duration (each collision
    involves two particles, so the per-particle collision frequency is twice this).
    """
    if n < 1:
        raise ValueError(f"n = {n}: must be at least 1")
    if blocks < 1:
        raise ValueError(f"blocks = {blocks}: must be at least 1")
    t, energy, dispersion, collisions = (_column(series[k]) for k in ("t", "energy", "dispersion", "collisions"))
    p = None if period is None else float(period)
    steady, t0, d, e, rate, records, ds, es, periods = _core._summarize(
        t, energy, dispersion, collisions, int(n), int(blocks), float(rel), STEADY_WINDOW, p
    )
    return Summary(
        steady,
        t0,
        Estimate(*d),
        Estimate(*e),
        rate,
        records,
        None if ds is None else Estimate(*ds),
        None if es is None else Estimate(*es),
        periods,
    )


@dataclass(frozen=True)
class PhaseProfile:
    """A recorded statistic over the phase of a periodic flow (docs/model.md 7.1).

    ``phase[j]`` = j / bins are the bin centres (phase 0: t = 0 mod T, a switch of the sine
    flow); ``mean[j]`` and ``se[j]`` the statistic in bin j over the whole periods used, with
    block errors over periods. ``uniform`` is the phase-uniform average (each period's mean over
    the bins, averaged over periods), ``stroboscopic`` the bin holding ``strobe_phase``.
    """

    period: float
    phase: np.ndarray
    mean: np.ndarray
    se: np.ndarray
    periods: int
    #: Time the first period used starts.
    start: float
    uniform: Estimate
    strobe_phase: float
    stroboscopic: Estimate


def phase_profile(
    series: Mapping[str, ArrayLike],
    period: float,
    *,
    key: str = "dispersion",
    start: float | None = None,
    bins: int | None = None,
    strobe_phase: float = 0.0,
    blocks: int = 10,
) -> PhaseProfile:
    """The profile of ``series[key]`` over the phase of a flow of period ``period``.

    ``start``: the time from which whole periods count (default: where :func:`summarize`
    starts averaging, the steady state's start on period means of E and D, or the second half
    of the run if it never settles). ``bins``: phase bins (default: the record phases, T over the record spacing;
    with records at fixed phases every bin holds one record per period). ``strobe_phase`` in
    [0, 1): where the stroboscopic value is taken. Raises ValueError for bad arguments or when
    no whole period lies between ``start`` and the last record.
    """
    if key not in series:
        raise ValueError(f"key = {key!r}: not in the series (it has {', '.join(series)})")
    if bins is not None and bins < 1:
        raise ValueError(f"bins = {bins}: must be at least 1")
    if blocks < 1:
        raise ValueError(f"blocks = {blocks}: must be at least 1")
    t = _column(series["t"])
    if start is None:
        if "energy" not in series:
            raise ValueError("start: give it, or a series with 'energy' to find the steady state from")
        d = _column(series["dispersion"]) if "dispersion" in series else None
        i0, _ = _core._window_start(t, _column(series["energy"]), d, STEADY_REL, STEADY_WINDOW, float(period))
        start = float(t[i0])
    phase, mean, se, periods, first, uniform, strobe = _core._phase_profile(
        t, _column(series[key]), float(period), float(start), bins, float(strobe_phase), int(blocks)
    )
    return PhaseProfile(
        float(period),
        np.asarray(phase),
        np.asarray(mean),
        np.asarray(se),
        int(periods),
        float(first),
        Estimate(*uniform),
        float(strobe_phase),
        Estimate(*strobe),
    )


@dataclass(frozen=True)
class SeedAverage:
    """A number averaged over independent seeds (docs/model.md 7.1; ``sandstir::analysis::seeds``).

    ``mean`` is the mean of the seed means and ``se`` its error bar, the larger of
    ``block_se`` (the seeds' block errors propagated, sqrt(sum se_i^2) / n) and ``seed_se``
    (the scatter of the seed means, ``seed_sd`` / sqrt(n)); ``error_from`` says which
    ("blocks" or "seeds"). With at least 4 seeds, ``low`` and ``high`` are the indices of the
    best split of the seed means into two groups of at least 2, ``separation`` the gap between
    the group means over their within-group spread (at least the rms block error), and
    ``p_bimodal`` the probability that as many Gaussian seeds split at least as well;
    ``bimodal`` is ``p_bimodal < 0.01``. With fewer seeds the split fields are empty or NaN and
    ``bimodal`` is False.
    """

    n: int
    mean: float
    se: float
    error_from: str
    block_se: float
    seed_sd: float
    seed_se: float
    means: np.ndarray
    ses: np.ndarray
    bimodal: bool
    p_bimodal: float
    separation: float
    low: tuple[int, ...]
    high: tuple[int, ...]
    low_mean: float
    high_mean: float

    def __str__(self) -> str:
        state = ", bimodal" if self.bimodal else ""
        return f"{self.mean:.4g} ± {self.se:.2g} ({self.n} seeds, error from {self.error_from}{state})"


def combine_seeds(means: ArrayLike, ses: ArrayLike) -> SeedAverage:
    """Averages per-seed estimates, ``means[i]`` with block standard error ``ses[i]`` (NaN
    where unknown), over the seeds (see :class:`SeedAverage`). Raises ValueError for no seeds,
    lengths that differ, a non-finite mean or a negative or infinite error, naming the entry.

    The first call for a given number of seeds draws the Monte Carlo law of the best split
    (20000 Gaussian sets, a fixed seed; milliseconds for tens of seeds), later calls reuse it.
    """
    m, s = _column(means), _column(ses)
    n, mean, se, source, block_se, seed_sd, seed_se, bimodal, split = _core._combine_seeds(m, s)
    nan = float("nan")
    low, high, low_mean, high_mean, separation, p = split if split is not None else ([], [], nan, nan, nan, nan)
    return SeedAverage(
        int(n), mean, se, source, block_se, seed_sd, seed_se, m.copy(), s.copy(), bool(bimodal), p, separation,
        tuple(int(i) for i in low), tuple(int(i) for i in high), low_mean, high_mean,
    )


def flow_period(scene: Mapping[str, Any]) -> float | None:
    """The period T of a scene's flow when its statistics are periodic in time (the sine flow;
    the cellular flow when it oscillates: ``oscillation`` != 0 and ``omega`` > 0, T = 2 pi /
    omega), else None. ``scene``: a scene dict (``Simulation.scene``, ``RunFile.scene``)."""
    flow = scene.get("flow", {})
    kind = flow.get("kind")
    if kind == "sine":
        return float(flow.get("period", 10.0))
    if kind == "cellular":
        omega = float(flow.get("omega", 2.0))
        if float(flow.get("oscillation", 0.1)) != 0.0 and omega > 0.0:
            return 2.0 * float(np.pi) / omega
    return None


def regime(d: float, se: float) -> str:
    """The clustering regime of a mean index of dispersion ``d`` with standard error ``se``
    (docs/model.md 7): "clustered" when D exceeds the null value 1 by more than 3 se,
    "sub-Poisson" when it falls below by as much, "homogeneous" in between, "undetermined"
    when either number is not finite."""
    return str(_core._verdict(float(d), float(se)))


def _column(x: ArrayLike) -> np.ndarray:
    """A contiguous float64 copy-if-needed of ``x`` as one dimension (what the core reads)."""
    return np.ascontiguousarray(np.asarray(x, dtype=float).ravel())
