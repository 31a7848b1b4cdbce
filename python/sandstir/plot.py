"""Figures of a simulation with matplotlib (``pip install sandstir[plot]``).

Each function returns a :class:`matplotlib.figure.Figure` built without pyplot, so it works
headless and in notebooks alike (a returned figure displays itself in Jupyter); save it with
``fig.savefig(path)``. Pass ``ax`` to draw into an existing axes instead (the figure of that
axes is returned).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from sandstir._core import Simulation

__all__ = ["snapshot", "pm", "series"]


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


def _length(sim: Simulation) -> float:
    return float(sim.scene["box"]["length"])


def snapshot(sim: Simulation, *, ax: Axes | None = None, size: float = 2.0) -> Figure:
    """The particle positions in the periodic box at the current time."""
    fig, ax = _figure(ax, figsize=(5, 5))
    length = _length(sim)
    ax.scatter(sim.x, sim.y, s=size, c="k", linewidths=0)
    ax.set_xlim(0, length)
    ax.set_ylim(0, length)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"{sim.source}: t = {sim.t:.4g}, N = {sim.n}")
    return fig


def pm(sim: Simulation, *, ax: Axes | None = None, per_box: float | None = None, log: bool = True) -> Figure:
    """The box occupation histogram P(m) of the current positions, with the Poisson law of
    uniformly scattered particles for reference."""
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


def series(sim: Simulation) -> Figure:
    """The recorded time series: the energy E = <|v|^2> (log scale) and the index of
    dispersion D, with the band 1 +- 2 sd of uniformly scattered particles."""
    try:
        from matplotlib.figure import Figure
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("sandstir.plot needs matplotlib: pip install 'sandstir[plot]'") from e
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
