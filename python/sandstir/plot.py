"""Figures of a simulation or a run file with matplotlib (``pip install sandstir[plot]``).

Each function takes a :class:`~sandstir.Simulation`, an open :class:`~sandstir.RunFile`, or
the path of an HDF5 run file (the output of ``sandstir run`` or :meth:`Simulation.save`, read
by the Rust reader: h5py is not needed). A file is drawn at its final state, like the CLI's
``sandstir plot``; :func:`snapshot` can also pick the stored snapshot nearest a time.

Each function returns a :class:`matplotlib.figure.Figure` built without pyplot, so it works
headless and in notebooks alike (a returned figure displays itself in Jupyter); save it with
``fig.savefig(path)``. Pass ``ax`` to draw into an existing axes instead (the figure of that
axes is returned).
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np

from sandstir._core import RunFile, Simulation, open as open_run

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["snapshot", "pm", "series", "Source"]

#: What the functions draw: a simulation, an open run file, or a run file's path.
Source: TypeAlias = Simulation | RunFile | str | os.PathLike[str]


def _resolve(source: Source) -> Simulation | RunFile:
    if isinstance(source, (Simulation, RunFile)):
        return source
    if isinstance(source, (str, os.PathLike)):
        return open_run(source)
    raise TypeError(
        f"expected a Simulation, a RunFile or the path of a run file, not {type(source).__name__}"
    )


def _figure(ax: Axes | None, **kwargs: Any) -> tuple[Figure, Axes]:
    if ax is not None:
        fig = ax.get_figure()
        if fig is None:
            raise ValueError("ax does not belong to a figure")
        return fig, ax  # type: ignore[return-value]
    try:
        from matplotlib.figure import Figure
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("sandstir.plot needs matplotlib: pip install 'sandstir[plot]'") from e
    fig = Figure(layout="constrained", **kwargs)
    return fig, fig.add_subplot()


def _length(sim: Simulation | RunFile) -> float:
    return float(sim.scene["box"]["length"])


def snapshot(
    source: Source, *, t: float | None = None, ax: Axes | None = None, size: float = 2.0
) -> Figure:
    """The particle positions in the periodic box: a simulation's at the current time; a run
    file's at its final state, or, given ``t``, those of its stored snapshot nearest ``t``
    (as ``sandstir plot --times``)."""
    sim = _resolve(source)
    fig, ax = _figure(ax, figsize=(5, 5))
    length = _length(sim)
    if t is None:
        x, y, time = sim.x, sim.y, sim.t
    elif isinstance(sim, RunFile):
        times = sim.snapshot_times
        if times.size == 0:
            raise ValueError(f"{sim.path} holds no snapshot of the positions")
        snap = sim.snapshot(int(np.argmin(np.abs(times - t))))
        x, y, time = snap.positions[:, 0], snap.positions[:, 1], snap.t
    else:
        raise ValueError("t picks a snapshot of a run file; a Simulation is drawn at its current time")
    ax.scatter(x, y, s=size, c="k", linewidths=0)
    ax.set_xlim(0, length)
    ax.set_ylim(0, length)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"{sim.source}: t = {time:.4g}, N = {sim.n}")
    return fig


def pm(source: Source, *, ax: Axes | None = None, per_box: float | None = None, log: bool = True) -> Figure:
    """The box occupation histogram P(m) of the current (or final) positions, with the
    Poisson law of uniformly scattered particles for reference."""
    sim = _resolve(source)
    fig, ax = _figure(ax, figsize=(5, 4))
    h = sim.pm(per_box)
    occupied = h.fraction > 0
    ax.plot(h.m[occupied], h.fraction[occupied], "o", label="simulation")
    ax.plot(h.m, h.poisson, "-", label=f"Poisson({h.mean_per_box:.3g})")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("m (particles in a box)")
    ax.set_ylabel("P(m)")
    d = sim.dispersion(per_box)
    ax.set_title(f"{sim.source}: t = {sim.t:.4g}, D = {d.d:.3g}, M = {h.boxes}")
    ax.legend()
    return fig


def series(source: Source) -> Figure:
    """The recorded time series: the energy E = <|v|^2> (log scale) and the index of
    dispersion D, with the band 1 +- 2 sd of uniformly scattered particles."""
    try:
        from matplotlib.figure import Figure
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("sandstir.plot needs matplotlib: pip install 'sandstir[plot]'") from e
    sim = _resolve(source)
    s = sim.series
    fig = Figure(figsize=(6, 6), layout="constrained")
    ax_e, ax_d = fig.subplots(2, 1, sharex=True)
    energy = s["energy"]
    ax_e.plot(s["t"], energy)
    if np.all(energy > 0):
        ax_e.set_yscale("log")
    ax_e.set_ylabel("E = <|v|²>")
    ax_e.set_title(sim.source)
    ax_d.plot(s["t"], s["dispersion"])
    boxes = sim.box_counts().size
    if boxes > 1 and sim.n > 0:
        sd = math.sqrt(2.0 * (1.0 - 1.0 / sim.n) / (boxes - 1))
        ax_d.axhspan(1 - 2 * sd, 1 + 2 * sd, color="0.85", label="uniform, ±2 sd")
        ax_d.legend()
    ax_d.set_xlabel("t")
    ax_d.set_ylabel("D")
    return fig
